"""Compiled disturbance sampling: the per-step work of :class:`stt_env.dynamics.Disturbance`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["take_chunk_rows", "sine"]


@njit(cache=True, _nrt=False)
def take_chunk_rows(chunk, cursor, out):
    """Env b's pre-drawn sample ``chunk[cursor[b], b]`` (chunk (CHUNK, B, M, k)) into ``out``
    (B, M, k), advancing ``cursor`` (B,)."""
    _, B, M, K = chunk.shape
    for b in range(B):
        c = cursor[b]
        for i in range(M):
            for k in range(K):
                out[b, i, k] = chunk[c, b, i, k]
        cursor[b] = c + 1


@njit(cache=True)
def sine(omega, phase, t, bound):
    """``bound * sin(omega * t + phase)`` (B, M, k) at per-env times ``t`` (B,) (s)."""
    B, M, K = omega.shape
    out = np.empty((B, M, K))
    for b in range(B):
        for i in range(M):
            for k in range(K):
                out[b, i, k] = bound * math.sin(omega[b, i, k] * t[b] + phase[b, i, k])
    return out
