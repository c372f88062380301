"""The numpy T-RAS update that :mod:`stt_env.kernels.monitor` replaced: the test oracle.

``tras_update(monitor, ids, pos, t)`` is the former first half of ``SpecMonitor.update``:
it updates ``monitor.tras`` in place and returns the rows ``ids`` (robustness, +-1 code).
"""

from __future__ import annotations

import numpy as np

from stt_env.stl.semantics import window_mask


def tras_update(monitor, ids, pos, t):
    t = np.asarray(t, dtype=float)
    d = np.minimum(pos - monitor.target_lo, monitor.target_hi - pos).min(axis=-1)  # (S, M)
    tras_now = np.stack([d, np.where(d >= 0, 1.0, -1.0)])
    started = window_mask(t, monitor.t_c, monitor.end)[None, :, None]
    prev = monitor.tras[:, ids]
    first = np.isneginf(prev) & started
    monitor.tras[:, ids] = np.where(
        first, tras_now, np.where(started, np.minimum(prev, tras_now), prev)
    )
    return monitor.tras[0, ids].copy(), monitor.tras[1, ids].copy()
