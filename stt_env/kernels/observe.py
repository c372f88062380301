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
from .trig import sin_cos_f32, sin_cos_f32_many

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
def _observe(
    ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
    tubes, box_lo, box_hi, box_vel, box_on, box_off, any_moving, slots,
    bounds, rows, boxes, heads, out, D, BOXES,
):  # fmt: skip
    """:func:`observe_envs` with a literal dimension ``D`` (unrolls the loops over axes) and
    ``BOXES`` (False: the tube and box fields are absent, and so is their code, which keeps
    the loop's state in registers)."""
    o_pos, o_head, o_vel, o_time = offsets[0], offsets[1], offsets[2], offsets[3]
    o_rpos, o_rvel, o_clear = offsets[4], offsets[5], offsets[6]
    o_tlo, o_thi, o_ovec, o_ovel = offsets[7], offsets[8], offsets[9], offsets[10]
    M, n_cols, K = template.shape[1], template.shape[2], clearance.shape[2]
    n_row = M * n_cols
    flat_rows, flat_out = rows.reshape(n_row), out.reshape(out.shape[0], n_row)
    held = -1  # the slot whose template ``rows`` holds
    every = ids.shape[0] == headings.shape[0]  # all envs: their headings' sin, cos in one pass
    if o_head >= 0 and every:
        sin_cos_f32_many(headings.reshape(headings.size), heads[0], heads[1])
    for s in range(ids.shape[0]):
        b = ids[s]
        tk = task_of(slots, b)
        if tk != held:
            for i in range(M):
                for c in range(n_cols):
                    rows[i, c] = template[tk, i, c]
            held = tk
        ts = steps[b] * dt
        t_obs = ts / horizon
        if BOXES and o_ovec >= 0:  # the boxes at ts, the same for all agents
            for k in range(K):
                on = box_on[tk, k] <= ts and ts <= box_off[tk, k]
                for d in range(D):
                    lk, hk = box_corners(
                        box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, ts
                    )
                    boxes[k, 0, d], boxes[k, 1, d] = lk, hk
                    boxes[k, 2, d] = 1.0 if on else 0.0
                    boxes[k, 3, d] = box_vel[tk, k, d] if on else 0.0
        for i in range(M):
            for d in range(D):
                rows[i, o_pos + d] = pos[b, i, d]
                rows[i, o_vel + d] = vel[b, i, d]
            if o_head >= 0:
                if every:
                    rows[i, o_head], rows[i, o_head + 1] = heads[0, b * M + i], heads[1, b * M + i]
                else:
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
            if BOXES and o_tlo >= 0:
                for d in range(D):
                    rows[i, o_tlo + d] = tubes[b, 0, i, d]
                    rows[i, o_thi + d] = tubes[b, 1, i, d]
            if BOXES and o_ovec >= 0:
                for k in range(K):
                    for d in range(D):
                        p = pos[b, i, d]
                        near = min(max(p, boxes[k, 0, d]), boxes[k, 1, d]) - p
                        rows[i, o_ovec + k * D + d] = near if boxes[k, 2, d] else 0.0
                        rows[i, o_ovel + k * D + d] = boxes[k, 3, d]
        for q in range(n_row):  # one loop over the env's agents and columns: ~7 % faster
            flat_out[s, q] = _clip(flat_rows[q], bounds[0, q], bounds[1, q])


def _variant(D: int, boxes: bool):
    """The compiled :func:`_observe` for a literal dimension ``D`` and presence of the tube and
    box fields ``boxes``: a module-level name of its own (numba caches a kernel by its name)."""

    def kernel(
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        tubes, box_lo, box_hi, box_vel, box_on, box_off, any_moving, slots,
        bounds, rows, boxes_at, heads, out,
    ):  # fmt: skip
        _observe(
            ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active,
            diag, tubes, box_lo, box_hi, box_vel, box_on, box_off, any_moving, slots,
            bounds, rows, boxes_at, heads, out, D, boxes,
        )  # fmt: skip

    kernel.__name__ = kernel.__qualname__ = f"_observe_{D}d{'_boxes' if boxes else ''}"
    return njit(cache=True, _nrt=False)(kernel)


#: The kernel per (dimension, tube or box fields present), made on first use.
_KERNELS: dict = {}

#: The last offsets array and dimension :func:`observe_envs` saw and the kernel it picked.
_chosen: tuple = (None, 0, None)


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
    bounds,
    rows,
    boxes,
    heads,
    out,
):
    """Write the observations of envs ``ids`` (n,) into ``out`` (n, M, obs_dim), float32.

    ``pos``, ``vel`` (B, M, dim); ``headings`` (B, M) (read when the heading field is
    present); ``steps`` (B,); ``clearance`` (B, M, K) and ``active`` (B, K) the scorer's
    cached box clearances (m); ``tubes`` (B, 2, M, dim) the cached tubes' lower and upper
    corners (m);
    ``template`` (T, M, obs_dim) the constant fields of each task slot, the boxes (T, K, dim)
    and windows (T, K) per slot, ``slots`` (B,) each env's slot (empty: slot 0 for all);
    ``bounds`` (2, M * obs_dim) float32 the observation space's low and high, once per agent
    (``np.tile(low, M)``). Scratch: ``rows`` (M, obs_dim) float64, an env's rows before rounding;
    ``boxes`` (K, 4, dim) float64, an env's boxes at its time (corners, whether active,
    velocity or 0); ``heads`` (2, B M) float32, the headings' sin and cos when all B envs are
    observed (one vectorised pass, :func:`~stt_env.kernels.trig.sin_cos_f32_many`).

    An env's rows are built in ``rows`` (the slot's template, copied when the slot changes,
    then the step's fields), then rounded to float32, clipped and stored in one flat loop: the
    bits of a float32 store followed by a clip. Dispatched here to a kernel per dimension and
    presence of the tube and box fields, so that only the kernels in use are compiled. The
    scratch arrays make a call not re-entrant: one core's observations are not to be taken by
    two threads at once.
    """
    global _chosen
    chosen = _chosen  # one read: a triple another thread may replace, never part of it
    D = pos.shape[2]
    if chosen[0] is not offsets or chosen[1] != D:  # a core passes one offsets array always
        key = (D, bool(offsets[7] >= 0 or offsets[9] >= 0))
        if key not in _KERNELS:
            _KERNELS[key] = _variant(*key)
        chosen = _chosen = (offsets, D, _KERNELS[key])
    chosen[2](
        ids, pos, vel, headings, steps, dt, horizon, template, offsets, clearance, active, diag,
        tubes, box_lo, box_hi, box_vel, box_on, box_off, any_moving, slots,
        bounds, rows, boxes, heads, out,
    )  # fmt: skip
