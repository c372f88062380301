"""Compiled observations: :meth:`stt_env.core.BatchCore.observe` per env and agent.

Fields and layout are the core's (see :class:`~stt_env.environment.STTParallelEnv`);
``offsets`` gives each field's first column in the order of :data:`FIELDS` (-1 when the
field is absent). Values are computed in float64 as the numpy reference
(``tests/oracle_observe.py``) does, then rounded to float32 and clipped to the space.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .contacts import box_corners, task_of
from .trig import sin_cos_f32

__all__ = ["observe_envs", "FIELDS"]

#: The fields whose first column :func:`observe_envs` takes, in order.
FIELDS = (
    "position",
    "heading",
    "velocity",
    "time",
    "others_rel_pos",
    "others_rel_vel",
    "obstacle_clearance",
    "tube_lower",
    "tube_upper",
    "obstacle_vector",
    "obstacle_velocity",
)


@njit(cache=True, inline="always")
def _clip(v, lo, hi):
    """``v`` rounded to float32 and clipped to ``[lo, hi]`` (float32): the same bits as storing
    ``v`` into a float32 array and clipping it there."""
    return max(min(np.float32(v), hi), lo)


@njit(cache=True, inline="always")
def _pair_terms(rows, i, b, pos, vel, o_rpos, o_rvel, D):
    """Agent i's positions and velocities relative to the others' in ``rows[i]``."""
    for j in range(pos.shape[1]):
        if j != i:
            c = (j if j < i else j - 1) * D
            for d in range(D):
                rows[i, o_rpos + c + d] = pos[b, j, d] - pos[b, i, d]
                rows[i, o_rvel + c + d] = vel[b, j, d] - vel[b, i, d]


@njit(cache=True, inline="always")
def _agent_fields(
    ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
    slots, low, high, rows, bounds, out, D,
):  # fmt: skip
    """Every column of ``out`` (n, M, obs_dim) but the box fields', clipped: an env's agents'
    rows are built in ``rows`` (M, obs_dim) float64 (the slot's template, copied when the slot
    changes, then the step's fields), then rounded, clipped to ``bounds`` (2, M * obs_dim)
    (``low``, ``high`` once per agent, written here) and stored in one flat loop. A literal
    ``D`` unrolls the loops over axes."""
    o_pos, o_head, o_vel, o_time = offsets[0], offsets[1], offsets[2], offsets[3]
    o_rpos, o_rvel, o_clear = offsets[4], offsets[5], offsets[6]
    M, n_cols, K = template.shape[1], template.shape[2], clearance.shape[2]
    n_row = M * n_cols
    flat_rows, flat_out = rows.reshape(n_row), out.reshape(out.shape[0], n_row)
    for i in range(M):
        for c in range(n_cols):
            bounds[0, i * n_cols + c], bounds[1, i * n_cols + c] = low[c], high[c]
    held = -1  # the slot whose template ``rows`` holds
    for s in range(ids.shape[0]):
        b = ids[s]
        tk = task_of(slots, b)
        if tk != held:
            for i in range(M):
                for c in range(n_cols):
                    rows[i, c] = template[tk, i, c]
            held = tk
        t_obs = steps[b] * dt / horizon
        for i in range(M):
            for d in range(D):
                rows[i, o_pos + d] = pos[b, i, d]
                rows[i, o_vel + d] = vel[b, i, d]
            if o_head >= 0:
                rows[i, o_head], rows[i, o_head + 1] = sin_cos_f32(headings[b, i])
            rows[i, o_time] = t_obs
            if D == 2:  # agent i's values held (~10 % faster)
                px, py, vx, vy = pos[b, i, 0], pos[b, i, 1], vel[b, i, 0], vel[b, i, 1]
                for j in range(M):
                    if j != i:
                        c = 2 * j if j < i else 2 * j - 2
                        rows[i, o_rpos + c] = pos[b, j, 0] - px
                        rows[i, o_rpos + c + 1] = pos[b, j, 1] - py
                        rows[i, o_rvel + c] = vel[b, j, 0] - vx
                        rows[i, o_rvel + c + 1] = vel[b, j, 1] - vy
            else:
                _pair_terms(rows, i, b, pos, vel, o_rpos, o_rvel, D)
            cl = rows[i, o_clear:]  # a view: its index k needs no wraparound (~4 % faster)
            for k in range(K):
                cl[k] = clearance[b, i, k] if active[b, k] else diag
        for q in range(n_row):  # one loop over the env's agents and columns: ~7 % faster
            flat_out[s, q] = _clip(flat_rows[q], bounds[0, q], bounds[1, q])


@njit(cache=True, _nrt=False)
def _agent_fields_2d(
    ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
    slots, low, high, rows, bounds, out,
):  # fmt: skip
    """:func:`_agent_fields` of planar agents."""
    _agent_fields(
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        slots, low, high, rows, bounds, out, 2,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _agent_fields_3d(
    ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
    slots, low, high, rows, bounds, out,
):  # fmt: skip
    """:func:`_agent_fields` of agents in 3-D."""
    _agent_fields(
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        slots, low, high, rows, bounds, out, 3,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _agent_fields_nd(
    ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
    slots, low, high, rows, bounds, out,
):  # fmt: skip
    """:func:`_agent_fields` of agents in any dimension."""
    _agent_fields(
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        slots, low, high, rows, bounds, out, pos.shape[2],
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _box_fields(
    ids, pos, steps, dt, offsets, tubes, box_lo, box_hi, box_vel, box_on, box_off, any_moving,
    slots, low, high, out,
):  # fmt: skip
    """The tube and obstacle fields of ``out`` (those present), each column rounded, clipped
    and stored; a box's corners at the env's time are computed once for all its agents."""
    o_tlo, o_thi, o_ovec, o_ovel = offsets[7], offsets[8], offsets[9], offsets[10]
    M, D, K = pos.shape[1], pos.shape[2], box_lo.shape[1]
    for s in range(ids.shape[0]):
        b = ids[s]
        if o_tlo >= 0:
            for i in range(M):
                for d in range(D):
                    c = o_tlo + d
                    out[s, i, c] = _clip(tubes[b, 0, i, d], low[c], high[c])
                    c = o_thi + d
                    out[s, i, c] = _clip(tubes[b, 1, i, d], low[c], high[c])
        if o_ovec >= 0:
            tk = task_of(slots, b)
            ts = steps[b] * dt
            for k in range(K):
                on = box_on[tk, k] <= ts and ts <= box_off[tk, k]
                for d in range(D):
                    lk, hk = box_corners(
                        box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, ts
                    )
                    cv, cw = o_ovec + k * D + d, o_ovel + k * D + d
                    w = _clip(box_vel[tk, k, d] if on else 0.0, low[cw], high[cw])
                    for i in range(M):
                        p = pos[b, i, d]
                        near = min(max(p, lk), hk) - p
                        out[s, i, cv] = _clip(near if on else 0.0, low[cv], high[cv])
                        out[s, i, cw] = w


#: The agent-field kernel per dimension; any other dimension takes ``_agent_fields_nd``.
_AGENT_FIELDS = {2: _agent_fields_2d, 3: _agent_fields_3d}


def observe_envs(
    ids,
    pos,
    vel,
    headings,
    steps,
    dt,
    horizon,
    template,
    offsets,
    clearance,
    active,
    diag,
    tubes,
    box_lo,
    box_hi,
    box_vel,
    box_on,
    box_off,
    any_moving,
    slots,
    low,
    high,
    rows,
    bounds,
    out,
):
    """Write the observations of envs ``ids`` (n,) into ``out`` (n, M, obs_dim), float32.

    ``pos``, ``vel`` (B, M, dim); ``headings`` (B, M) (read when the heading field is
    present); ``steps`` (B,); ``clearance`` (B, M, K) and ``active`` (B, K) the scorer's
    cached box clearances (m); ``tubes`` (B, 2, M, dim) the cached tubes' lower and upper
    corners (m);
    ``template`` (T, M, obs_dim) the constant fields of each task slot, the boxes (T, K, dim)
    and windows (T, K) per slot, ``slots`` (B,) each env's slot (empty: slot 0 for all);
    ``low`` / ``high`` (obs_dim,) the bounds; scratch: ``rows`` (M, obs_dim) float64 and
    ``bounds`` (2, M * obs_dim) float32.

    Every value is rounded to float32 and then clipped (the bits of a float32 store followed by
    a clip; the template's columns are clipped with the rest). The agent fields run in a
    kernel per dimension (literal loop bounds), the tube and box fields in a pass of their own
    when present: smaller loop nests whose state stays in registers. Dispatched here, so that
    only the kernels a model uses are compiled.
    """
    agent_fields = _AGENT_FIELDS.get(pos.shape[2], _agent_fields_nd)
    agent_fields(
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        slots, low, high, rows, bounds, out,
    )  # fmt: skip
    if offsets[7] >= 0 or offsets[9] >= 0:
        _box_fields(
            ids, pos, steps, dt, offsets, tubes, box_lo, box_hi, box_vel, box_on, box_off,
            any_moving, slots, low, high, out,
        )  # fmt: skip
