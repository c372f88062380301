"""Compiled disturbance sampling: the per-step work of :class:`stt_env.dynamics.Disturbance`."""

from __future__ import annotations

import math

from numba import njit

from .bitgen import next_double

__all__ = ["uniform_draws", "sine"]


@njit(cache=True, _nrt=False)
def uniform_draws(functions, states, low, high, out):
    """Env b's ``uniform(low, high, size=(M, k))`` from its own bit generator into ``out[b]``
    (B, M, k), for every b; ``functions``, ``states`` (B,) int64: its ``next_double`` and state
    addresses (:func:`stt_env.kernels.bitgen.addresses`).

    numpy's formula ``low + (high - low) * random()``, the doubles drawn in ``out[b]``'s C order:
    the same numbers as ``Generator.uniform``, which the generators' states advance by."""
    B, M, K = out.shape
    span = high - low
    for b in range(B):
        f, s = functions[b], states[b]
        for i in range(M):
            for k in range(K):
                out[b, i, k] = low + span * next_double(f, s)


@njit(cache=True, _nrt=False)
def sine(omega, phase, t, bound, out):
    """``bound * sin(omega * t + phase)`` (B, M, k) at per-env times ``t`` (B,) (s) into
    ``out`` (B, M, k)."""
    B, M, K = omega.shape
    for b in range(B):
        for i in range(M):
            for k in range(K):
                out[b, i, k] = bound * math.sin(omega[b, i, k] * t[b] + phase[b, i, k])
