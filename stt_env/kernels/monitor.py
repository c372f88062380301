"""Compiled T-RAS part of the online STL monitor (:class:`stt_env.stl.monitor.SpecMonitor`).

Per env and agent: the running minimum, over the samples in the stay window [t_c, end], of
the signed depth (m) of the centre in the target and of its +-1 code -- the same operations
as the monitor's numpy form (``tests/oracle_monitor.py``), so the values are bit-identical.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["tras_update"]


@njit(cache=True)
def tras_update(idx, pos, t, target_lo, target_hi, t_lo, t_hi, tras):
    """Add the samples ``pos`` (S, M, dim) at times ``t`` (S,) of envs ``idx`` (S,).

    ``target_lo``, ``target_hi`` (M, dim) the targets' corners (m); samples with
    ``t_lo <= t <= t_hi`` (s) count. ``tras`` (2, B, M), the running depth and code (-inf
    before the window), is updated in place. Returns its rows ``idx``: depth and code (S, M).
    """
    S, M, D = pos.shape
    rob = np.empty((S, M))
    code = np.empty((S, M))
    for s in range(S):
        b = idx[s]
        started = t[s] >= t_lo and t[s] <= t_hi
        for i in range(M):
            if started:
                d = 0.0
                for k in range(D):
                    e = min(pos[s, i, k] - target_lo[i, k], target_hi[i, k] - pos[s, i, k])
                    d = e if k == 0 else min(d, e)
                c = 1.0 if d >= 0 else -1.0
                first = tras[0, b, i] == -np.inf  # the window's first sample
                tras[0, b, i] = d if first else min(tras[0, b, i], d)
                first = tras[1, b, i] == -np.inf
                tras[1, b, i] = c if first else min(tras[1, b, i], c)
            rob[s, i] = tras[0, b, i]
            code[s, i] = tras[1, b, i]
    return rob, code
