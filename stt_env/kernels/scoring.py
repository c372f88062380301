"""Compiled scoring of S envs: tube, target, unsafe boxes, separations, episode statistics.

:func:`score_envs` does per env and agent what :meth:`stt_env.scoring.Scorer.score`
specifies (the numpy reference is ``tests/oracle_scoring.py``) and writes the step's score
into three blocks, one column per field, env and agent first so that an agent's fields are
adjacent in memory (the column orders are :data:`FLOAT_ROWS`, :data:`INT_ROWS` and
:data:`BOOL_ROWS` of :mod:`stt_env.scoring`): ``fb`` float (S, M, F), ``ib`` int64
(S, M, I), ``bb`` bool (S, M, Bo); ``t`` and ``steps`` are repeated over agents. It also
advances the T-RAS part of the STL monitor and writes its rows (the last float and bool rows).
From ``SWEEP_MIN_PAIRS`` pairs on, separations come from a sort and sweep on x. Each dimension
compiles a kernel of its own (the type of the ``axes`` argument), its per-axis loops unrolled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contacts import AGENT, NONE, OBSTACLE, SWEEP_MIN_PAIRS, box_corners, sort_by_x, task_of

__all__ = ["score_envs", "dense_reward", "shaped_reward", "sparse_reward"]

# float rows
_T, _MARGIN, _REACH_T, _SEP, _COST, _C_COL, _C_UNS, _C_TUB, _EFF, _EP_SEP, _EP_EFF = range(11)
_DIST, _PROG, _D0, _ROB = 11, 12, 13, 14
# int rows
_CODE, _WITH, _VIOL, _COLL, _A_COLL, _UNS_N, _STEPS = range(7)
# bool rows
_IN_TUBE, _OUT_TUBE, _IN_TGT, _REACHED, _UNSAFE, _TRAS, _SAT = range(7)
_N_FLOAT, _N_INT, _N_BOOL = 15, 7, 7  # fields per block


@njit(cache=True, inline="always")
def _f(x):
    """A bool as 1.0 or 0.0."""
    return 1.0 if x else 0.0


@njit(cache=True, inline="always")
def _distance(pos, s, i, j):
    """Distance (m) between the centres of agents i and j of env row s."""
    D = pos.shape[2]
    if D == 2 or D == 3:  # unrolled, the same operations (~8 and ~6 % of a call faster)
        x, y = pos[s, j, 0] - pos[s, i, 0], pos[s, j, 1] - pos[s, i, 1]
        if D == 2:
            return math.sqrt(x * x + y * y)
        z = pos[s, j, 2] - pos[s, i, 2]
        return math.sqrt(x * x + y * y + z * z)
    ss = 0.0
    for d in range(D):
        x = pos[s, j, d] - pos[s, i, d]
        ss = x * x if d == 0 else ss + x * x
    return math.sqrt(ss)


@njit(cache=True, inline="always")
def _nearest_by_sweep(pos, s, sep, order):
    """``sep`` (M,): each agent's distance (m) to its nearest neighbour in env row s, the values
    of the all-pairs loop: agents sorted on x, each scans outwards until the x gap alone
    exceeds its best distance (the margin covers the rounding of the distance, which is never
    below the x gap by more than a few ulps, so every pruned pair is farther); ``order`` (M,)
    int64 scratch."""
    M = pos.shape[1]
    sort_by_x(pos, s, order)
    for a in range(M):
        i = order[a]
        for c in range(a + 1, M):
            j = order[c]
            if pos[s, j, 0] - pos[s, i, 0] > sep[i] * _PRUNE:
                break
            sep[i] = min(sep[i], _distance(pos, s, i, j))
        for c in range(a - 1, -1, -1):
            j = order[c]
            if pos[s, i, 0] - pos[s, j, 0] > sep[i] * _PRUNE:
                break
            sep[i] = min(sep[i], _distance(pos, s, i, j))


#: Relative margin of the sweep's pruning test (far above the distance's rounding error).
_PRUNE = 1.0 + 1e-12


@njit(cache=True, _nrt=False)
def score_envs(
    idx,
    pos,
    t,
    steps,
    tubes,
    contact,
    contact_with,
    effort,
    first,
    targets,
    r,
    tol,
    box_lo,
    box_hi,
    box_vel,
    box_on,
    box_off,
    any_moving,
    pair_first,
    pair_second,
    slots,
    horizon_steps,
    task_steps,
    sf,
    si,
    sb,
    fb,
    ib,
    bb,
    at_horizon,
    at_end,
    clearance,
    active,
    tras,
    tras_from,
    tras_to,
    per_step,
    dense,
    sep,
    order,
    corners,
    near_box,
    axes,
):
    """Score envs ``idx`` (S,) after a step (or a reset, ``first``); ``sep`` (M,) float,
    ``order`` (M,) int64, ``corners`` (2 * dim,) float and ``near_box`` (M,) bool are scratch
    (the kernel runs without NRT: no allocation). ``axes`` is any array of ``ndim`` dim (e.g.
    empty): its type tells the compiler the dimension, so each dimension compiles a kernel of
    its own on first use, its per-axis loops unrolled.

    ``pos`` (S, M, dim) centres (m); ``t``, ``steps`` (S,) time (s) and steps after the step;
    ``tubes`` (S, 2, M, dim) the tubes' lower and upper corners at t; ``contact``,
    ``contact_with``, ``effort`` (S, M); ``targets`` (T, 3, M, dim) per task slot the target
    boxes' lower and upper corners and centres, the boxes (T, K, dim) and windows (T, K) per
    slot, ``slots`` (B,) each env's slot (empty: slot 0 for all). The episode statistics are
    rows ``idx`` of the blocks ``sf`` (float), ``si`` (int64) and ``sb`` (bool), (rows, B, M)
    in the orders of :data:`stt_env.scoring.STAT_ROWS`, updated in place. ``dense`` (S, M)
    receives the dense reward with penalty ``per_step`` (:func:`dense_reward` of the blocks).

    ``tras`` (2, B, M) is the STL monitor's T-RAS part (:class:`stt_env.stl.monitor.SpecMonitor`,
    its numpy form ``tests/oracle_monitor.py``): the running minimum of the signed depth (m) in
    the target and of its +-1 code over the samples with ``tras_from <= t <= tras_to`` (s),
    -inf before the first; updated in place, and the monitor rows (spec robustness, spec
    verdict with the safety counters) written from it. An empty ``tras`` (0, 0, 0) (no
    monitor) writes them as for no sample seen: -inf and False.
    """
    D = axes.ndim  # a constant of the compiled kernel
    # the shapes the kernel assumes: past this test the compiler knows the inner sizes, so the
    # rows of pos, tubes, targets and the score blocks are reached with constant offsets
    if pos.shape[2] != D or tubes.shape[3] != D or targets.shape[3] != D:
        raise ValueError("score_envs: pos, tubes and targets must have axes.ndim axes")
    if fb.shape[2] != _N_FLOAT or ib.shape[2] != _N_INT or bb.shape[2] != _N_BOOL:
        raise ValueError("score_envs: the score blocks must have 15, 7 and 7 fields")
    B, M = sf.shape[1], pos.shape[1]  # and every per-agent array has M columns, each block B rows
    if si.shape[1] != B or sb.shape[1] != B or (tras.shape[0] != 0 and tras.shape[1] != B):
        raise ValueError("score_envs: the statistics blocks must have the same number of envs")
    if (
        sf.shape[2] != M
        or si.shape[2] != M
        or sb.shape[2] != M
        or (tras.shape[0] != 0 and tras.shape[2] != M)
        or tubes.shape[2] != M
        or contact.shape[1] != M
        or contact_with.shape[1] != M
        or effort.shape[1] != M
        or fb.shape[1] != M
        or ib.shape[1] != M
        or bb.shape[1] != M
        or dense.shape[1] != M
        or clearance.shape[1] != M
    ):
        raise ValueError("score_envs: every per-agent array must have pos.shape[1] agents")
    sweep = pair_first.shape[0] >= SWEEP_MIN_PAIRS
    S = pos.shape[0]
    K = box_lo.shape[1]
    monitored = tras.shape[0] != 0
    advance = not first
    for s in range(S):
        b = idx[s]
        tk = task_of(slots, b)
        ts = t[s]
        n_steps = steps[s]
        at_h = n_steps == horizon_steps
        after = n_steps > horizon_steps
        at_horizon[s] = at_h
        at_end[s] = n_steps == task_steps
        in_window = monitored and tras_from <= ts and ts <= tras_to
        # the boxes at ts, and each agent's clearance to them: whether within r of an active one
        for k in range(K):
            on = box_on[tk, k] <= ts and ts <= box_off[tk, k]
            active[s, k] = on
            for d in range(D):
                lk, hk = box_corners(
                    box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, ts
                )
                corners[d] = lk
                corners[D + d] = hk
            for i in range(M):
                outside, deepest = 0.0, 0.0
                for d in range(D):
                    x = pos[s, i, d]
                    per = max(corners[d] - x, x - corners[D + d])
                    gap = max(per, 0.0)
                    outside = gap * gap if d == 0 else outside + gap * gap
                    deepest = per if d == 0 else max(deepest, per)
                c = (math.sqrt(outside) if deepest > 0.0 else deepest) - r
                clearance[s, i, k] = c
                hit = c < -tol and on
                if k == 0:
                    near_box[i] = hit
                elif hit:
                    near_box[i] = True
        # each agent's distance to its nearest neighbour (m)
        if sweep:
            for i in range(M):
                sep[i] = np.inf
            _nearest_by_sweep(pos, s, sep, order)
        else:  # the smallest squared distance, then its root: the same value (sqrt is monotone)
            for i in range(M):
                near = np.inf if i == 0 else sep[i]
                for j in range(i + 1, M):
                    ss = 0.0
                    for d in range(D):
                        x = pos[s, j, d] - pos[s, i, d]
                        ss = x * x if d == 0 else ss + x * x
                    near = min(near, ss)
                    sep[j] = min(np.inf if i == 0 else sep[j], ss)
                sep[i] = math.sqrt(near)
        for i in range(M):
            # the largest per-axis excess over the tube and the target (m), > 0 outside
            tube_depth, target_depth, ss = 0.0, 0.0, 0.0
            for d in range(D):
                x = pos[s, i, d]
                e = max(tubes[s, 0, i, d] - x, x - tubes[s, 1, i, d])
                tube_depth = e if d == 0 else max(tube_depth, e)
                e = max(targets[tk, 0, i, d] - x, x - targets[tk, 1, i, d])
                target_depth = e if d == 0 else max(target_depth, e)
                x = x - targets[tk, 2, i, d]
                ss = x * x if d == 0 else ss + x * x
            in_tube = tube_depth < 0.0
            in_target = target_depth <= 0.0
            code = contact[s, i]
            unsafe = code == OBSTACLE or (K != 0 and near_box[i])
            touched = code != NONE
            sep_i = sep[i] - 2.0 * r
            # this env's statistics, read once and written once
            n_viol, n_coll = si[0, b, i], si[1, b, i]
            n_acoll, n_uns = si[2, b, i], si[3, b, i]
            eff = effort[s, i]
            total_effort = sf[2, b, i]
            if advance:
                n_viol += 0 if in_tube else 1
                n_coll += 1 if touched else 0
                n_acoll += 1 if code == AGENT else 0
                n_uns += 1 if unsafe else 0
                total_effort += eff
                si[0, b, i], si[1, b, i], si[2, b, i], si[3, b, i] = n_viol, n_coll, n_acoll, n_uns
                sf[2, b, i] = total_effort
            # min_sep, reach time, reached and target_ok written only when they change (rarely)
            min_sep = sf[1, b, i]
            if sep_i < min_sep:  # min(min_sep, sep_i), exactly
                min_sep = sep_i
                sf[1, b, i] = sep_i
            is_reached = sb[0, b, i]
            if in_target and not is_reached:
                reach_time = ts
                sf[0, b, i] = ts
                sb[0, b, i] = is_reached = True
            else:
                reach_time = sf[0, b, i]
            target_ok = sb[1, b, i]
            if at_h:
                target_ok = in_target
                sb[1, b, i] = target_ok
            elif after:
                target_ok = target_ok and in_target
                sb[1, b, i] = target_ok
            dist_target = math.sqrt(ss)
            progress = sf[3, b, i] - dist_target
            sf[3, b, i] = dist_target
            d0 = sf[4, b, i]
            c_col, c_uns, c_tub = _f(touched), _f(unsafe), _f(not in_tube)
            cost = _f(touched or unsafe or not in_tube)  # max(c_col, c_uns, c_tub)
            safe = n_uns == 0 and n_acoll == 0
            if monitored:
                if in_window:
                    dep = -target_depth  # the monitor's depth in the target, exactly
                    sign = 1.0 if dep >= 0 else -1.0
                    rob, rc = tras[0, b, i], tras[1, b, i]
                    rob = dep if rob == -np.inf else min(rob, dep)
                    rc = sign if rc == -np.inf else min(rc, sign)
                    tras[0, b, i], tras[1, b, i] = rob, rc
                robustness, satisfied = tras[0, b, i], tras[1, b, i] > 0 and safe
            else:  # no monitor: no sample seen
                robustness, satisfied = -np.inf, False
            row = fb[s, i]
            row[_T] = ts
            row[_MARGIN] = -tube_depth
            row[_REACH_T] = reach_time
            row[_SEP] = sep_i
            row[_COST] = cost
            row[_C_COL] = c_col
            row[_C_UNS] = c_uns
            row[_C_TUB] = c_tub
            row[_EFF] = eff
            row[_EP_SEP] = min_sep
            row[_EP_EFF] = total_effort
            row[_DIST] = dist_target
            row[_PROG] = progress
            row[_D0] = d0
            row[_ROB] = robustness
            irow = ib[s, i]
            irow[_CODE] = code
            irow[_WITH] = contact_with[s, i]
            irow[_VIOL] = n_viol
            irow[_COLL] = n_coll
            irow[_A_COLL] = n_acoll
            irow[_UNS_N] = n_uns
            irow[_STEPS] = n_steps
            brow = bb[s, i]
            brow[_IN_TUBE] = in_tube
            brow[_OUT_TUBE] = not in_tube
            brow[_IN_TGT] = in_target
            brow[_REACHED] = is_reached
            brow[_UNSAFE] = unsafe
            brow[_TRAS] = target_ok and safe
            brow[_SAT] = satisfied
            # the dense reward (dense_reward below), the same operations on the same values
            rew = progress / max(d0, 1e-9)
            rew = rew - per_step * cost
            dense[s, i] = rew + 1.0 * _f(at_h and in_target)


@njit(cache=True, _nrt=False)
def dense_reward(fb, ib, bb, at_horizon, per_step, out):
    """``out`` (S, M) := the dense reward (:func:`stt_env.scoring.dense_reward`) from a score's
    blocks."""
    S, M = fb.shape[0], fb.shape[1]
    for s in range(S):
        for i in range(M):
            r = fb[s, i, _PROG] / max(fb[s, i, _D0], 1e-9)
            penalised = ib[s, i, _CODE] != NONE or bb[s, i, _UNSAFE] or not bb[s, i, _IN_TUBE]
            r = r - per_step * _f(penalised)
            out[s, i] = r + 1.0 * _f(at_horizon[s] and bb[s, i, _IN_TGT])


@njit(cache=True, _nrt=False)
def shaped_reward(fb, ib, bb, at_horizon, weight, collision, unsafe_penalty, bonus, out):
    """``out`` (S, M) := the shaped reward (:func:`stt_env.scoring.shaped_reward`) from a
    score's blocks."""
    S, M = fb.shape[0], fb.shape[1]
    for s in range(S):
        for i in range(M):
            r = weight * fb[s, i, _PROG]
            r = r - collision * _f(ib[s, i, _CODE] != NONE)
            r = r - unsafe_penalty * _f(bb[s, i, _UNSAFE])
            out[s, i] = r + bonus * _f(at_horizon[s] and bb[s, i, _IN_TGT])


@njit(cache=True, _nrt=False)
def sparse_reward(bb, at_end, out):
    """``out`` (S, M) := the T-RAS reward (:func:`stt_env.scoring.sparse_reward`) from a
    score's blocks."""
    S, M = bb.shape[0], bb.shape[1]
    for s in range(S):
        for i in range(M):
            out[s, i] = _f(at_end[s] and bb[s, i, _TRAS])
