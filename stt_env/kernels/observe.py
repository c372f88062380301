"""Compiled observations: :meth:`stt_env.core.BatchCore.observe` per env and agent.

Fields and layout are the core's (see :class:`~stt_env.environment.STTParallelEnv`);
``offsets`` gives each field's first column in the order of :data:`FIELDS` (-1 when the
field is absent). Values are computed in float64 as the numpy reference
(``tests/oracle_observe.py``) does, then rounded to float32 and clipped to the space.
"""

from __future__ import annotations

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
def _pair_terms(out, s, i, b, pos, vel, o_rpos, o_rvel, D):
    """Agent i's positions and velocities relative to the others' in ``out[s, i]`` (a literal
    ``D`` unrolls the loop for it)."""
    for j in range(pos.shape[1]):
        if j != i:
            c = (j if j < i else j - 1) * D
            for d in range(D):
                out[s, i, o_rpos + c + d] = pos[b, j, d] - pos[b, i, d]
                out[s, i, o_rvel + c + d] = vel[b, j, d] - vel[b, i, d]


@njit(cache=True, _nrt=False)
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
    out,
):
    """Write the observations of envs ``ids`` (n,) into ``out`` (n, M, obs_dim), float32.

    ``pos``, ``vel`` (B, M, dim); ``headings`` (B, M) (read when the heading field is
    present); ``steps`` (B,); ``clearance`` (B, M, K) and ``active`` (B, K) the scorer's
    cached box clearances (m); ``tubes`` (B, 2, M, dim) the cached tubes' lower and upper
    corners (m);
    ``template`` (T, M, obs_dim) the constant fields of each task slot, the boxes (T, K, dim)
    and windows (T, K) per slot, ``slots`` (B,) each env's slot (empty: slot 0 for all);
    ``low`` / ``high`` (obs_dim,) the bounds.
    """
    o_pos, o_head, o_vel, o_time, o_rpos, o_rvel, o_clear, o_tlo, o_thi, o_ovec, o_ovel = (
        offsets[0],
        offsets[1],
        offsets[2],
        offsets[3],
        offsets[4],
        offsets[5],
        offsets[6],
        offsets[7],
        offsets[8],
        offsets[9],
        offsets[10],
    )
    M, n_cols = template.shape[1], template.shape[2]
    D = pos.shape[2]
    K = box_lo.shape[1]
    for s in range(ids.shape[0]):
        b = ids[s]
        tk = task_of(slots, b)
        ts = steps[b] * dt
        t_obs = ts / horizon
        for i in range(M):
            for c in range(n_cols):
                out[s, i, c] = template[tk, i, c]
            for d in range(D):
                out[s, i, o_pos + d] = pos[b, i, d]
                out[s, i, o_vel + d] = vel[b, i, d]
            if o_head >= 0:
                out[s, i, o_head], out[s, i, o_head + 1] = sin_cos_f32(headings[b, i])
            out[s, i, o_time] = t_obs
            if D == 2:  # planar: the pair terms unrolled, agent i's values held (~10 % faster)
                px, py, vx, vy = pos[b, i, 0], pos[b, i, 1], vel[b, i, 0], vel[b, i, 1]
                for j in range(M):
                    if j != i:
                        c = 2 * j if j < i else 2 * j - 2
                        out[s, i, o_rpos + c] = pos[b, j, 0] - px
                        out[s, i, o_rpos + c + 1] = pos[b, j, 1] - py
                        out[s, i, o_rvel + c] = vel[b, j, 0] - vx
                        out[s, i, o_rvel + c + 1] = vel[b, j, 1] - vy
            elif D == 3:  # unrolled for 3-D (~8 % faster), any other dim as it is
                _pair_terms(out, s, i, b, pos, vel, o_rpos, o_rvel, 3)
            else:
                _pair_terms(out, s, i, b, pos, vel, o_rpos, o_rvel, D)
            for k in range(K):
                out[s, i, o_clear + k] = clearance[b, i, k] if active[b, k] else diag
            if o_tlo >= 0:
                for d in range(D):
                    out[s, i, o_tlo + d] = tubes[b, 0, i, d]
                    out[s, i, o_thi + d] = tubes[b, 1, i, d]
            if o_ovec >= 0:
                for k in range(K):
                    on = box_on[tk, k] <= ts and ts <= box_off[tk, k]
                    for d in range(D):
                        lk, hk = box_corners(
                            box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, ts
                        )
                        near = min(max(pos[b, i, d], lk), hk) - pos[b, i, d]
                        out[s, i, o_ovec + k * D + d] = near if on else 0.0
                        out[s, i, o_ovel + k * D + d] = box_vel[tk, k, d] if on else 0.0
            for c in range(n_cols):
                out[s, i, c] = max(min(out[s, i, c], high[c]), low[c])
