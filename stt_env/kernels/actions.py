"""Compiled action clipping and effort: the first work of :meth:`stt_env.core.BatchCore.step`."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["clip_actions"]


@njit(cache=True)
def clip_actions(actions, low, high, dt):
    """``actions`` (B, M, A) clipped to [low, high] (A,) and the effort |u|^2 dt (B, M)."""
    B, M, A = actions.shape
    out = np.empty((B, M, A))
    effort = np.empty((B, M))
    for b in range(B):
        for i in range(M):
            e = 0.0
            for k in range(A):
                x = min(max(actions[b, i, k], low[k]), high[k])
                out[b, i, k] = x
                e = x * x if k == 0 else e + x * x
            effort[b, i] = e * dt
    return out, effort
