"""Compiled action clipping and effort: the first work of :meth:`stt_env.core.BatchCore.step`.

The kernel takes the caller's float32 or float64 actions as they are (numba compiles one
version per dtype), so a step converts nothing before it clips, and it finds a non-finite
action in the same pass.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["clip_actions"]


@njit(cache=True, _nrt=False)
def clip_actions(actions, low, high, dt, out, effort):
    """``out`` (B, M, A) := ``actions`` clipped to [low, high] (A,), in float64; ``effort``
    (B, M) := the effort |u|^2 dt (s) of the clipped actions. Returns the first agent (in C
    order, ``b * M + i``) with a NaN or infinite entry, whose out and effort are then
    meaningless, or -1 when every entry is finite."""
    B, M, A = actions.shape
    finite = True
    for b in range(B):
        for i in range(M):
            e = 0.0
            zero = 0.0  # the sum of raw * 0: 0 when the agent's entries are finite, else NaN
            for k in range(A):
                raw = float(actions[b, i, k])
                zero += raw * 0.0
                x = min(max(raw, low[k]), high[k])
                out[b, i, k] = x
                e = x * x if k == 0 else e + x * x
            effort[b, i] = e * dt
            finite &= zero == 0.0
    if finite:
        return -1
    for b in range(B):
        for i in range(M):
            for k in range(A):
                if not math.isfinite(actions[b, i, k]):
                    return b * M + i
    return -1
