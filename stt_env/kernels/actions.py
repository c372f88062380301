"""Compiled action clipping and effort: the first work of :meth:`stt_env.core.BatchCore.step`.

The kernel takes the caller's float32 or float64 actions as they are (numba compiles one
version per dtype), so a step converts nothing before it clips, and it finds a non-finite
action in the same pass.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["clip_actions"]


@njit(cache=True, inline="always")
def _clip_agents(a, low, high, dt, out, effort, A):
    """:func:`clip_actions` on the agents' rows ``a`` (N, A) into ``out`` (N, A) and ``effort``
    (N,); whether every entry is finite (a literal ``A`` unrolls the inner loop)."""
    zero = 0.0  # the sum of raw * 0: 0 when every entry is finite, else NaN
    for n in range(a.shape[0]):
        e = 0.0
        for k in range(A):
            raw = float(a[n, k])
            zero += raw * 0.0
            x = min(max(raw, low[k]), high[k])
            out[n, k] = x
            e = x * x if k == 0 else e + x * x
        effort[n] = e * dt
    return zero == 0.0


@njit(cache=True, _nrt=False)
def clip_actions(actions, low, high, dt, out, effort):
    """``out`` (B, M, A) := ``actions`` (C-contiguous) clipped to [low, high] (A,), in float64;
    ``effort`` (B, M) := the effort |u|^2 dt (s) of the clipped actions. Returns the first
    agent (in C order, ``b * M + i``) with a NaN or infinite entry, whose out and effort are
    then meaningless, or -1 when every entry is finite. One flat loop over the B M agents, unrolled
    for the shipped models' three action components."""
    B, M, A = actions.shape
    rows, clipped = actions.reshape(B * M, A), out.reshape(B * M, A)
    if A == 3:
        finite = _clip_agents(rows, low, high, dt, clipped, effort.reshape(B * M), 3)
    else:
        finite = _clip_agents(rows, low, high, dt, clipped, effort.reshape(B * M), A)
    if finite:
        return -1
    for b in range(B):
        for i in range(M):
            for k in range(A):
                if not math.isfinite(actions[b, i, k]):
                    return b * M + i
    return -1
