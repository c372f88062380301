"""Compiled contact resolution: the rounds of :mod:`stt_env.dynamics.contacts`, one env at a time.

Every function takes plain arrays: ``p``, ``v`` (S, M, dim) centres (m) and velocities
(m/s), ``code`` / ``partner`` (S, M) the step's contacts, and the static geometry of
:class:`~stt_env.dynamics.contacts.ArenaGeometry` (free-space corners ``lo``/``hi`` (dim,),
radius ``r`` (m), per task slot box corners and velocities (T, K, dim), activity windows
(T, K) (s), and ``slots`` (S,): each env's task slot, or empty when every env plays slot 0).
Each env is resolved on its own, with the same floating-point operations in the same order as the
numpy reference kept in ``tests/oracle_contacts.py``, so an env's contacts never depend on
the batch. Arrays are changed in place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "resolve_env",
    "resolve_envs",
    "task_of",
    "workspace",
    "in_contact",
    "sort_by_x",
    "box_corners",
    "NONE",
    "WALL",
    "FLOOR",
    "OBSTACLE",
    "AGENT",
]

NONE, WALL, FLOOR, OBSTACLE, AGENT = 0, 1, 2, 3, 4
#: From this many agent pairs (M = 16) on, pairs are found by sort and sweep on x (the same
#: result: pairs further apart than 2r in x cannot touch) instead of testing all M (M - 1) / 2.
SWEEP_MIN_PAIRS = 120


@njit(cache=True, inline="always")
def box_corners(lo, hi, vel, any_moving, t):
    """A box's corners (lo, hi) on one axis at time ``t`` (s), from those at 0 and its velocity
    (scalars: a helper taking arrays would cost reference counts per call)."""
    if any_moving:
        return lo + vel * t, hi + vel * t
    return lo, hi


@njit(cache=True, inline="always")
def task_of(slots, b):
    """Env ``b``'s task slot: ``slots[b]``, or 0 when ``slots`` is empty (one task for all)."""
    return slots[b] if slots.shape[0] else 0


@njit(cache=True, inline="always")
def sort_by_x(p, b, order):
    """``order`` (M,) := env ``b``'s agents sorted by x (an insertion sort in place: the kernels
    run without NRT, so without np.argsort's allocation; ties in any order, which no sweep
    depends on)."""
    for i in range(p.shape[1]):
        order[i] = i
    for a in range(1, p.shape[1]):
        i = order[a]
        x = p[b, i, 0]
        c = a - 1
        while c >= 0 and p[b, order[c], 0] > x:
            order[c + 1] = order[c]
            c -= 1
        order[c + 1] = i


@njit(cache=True, inline="always")
def _zero(a):
    """Zero a 2-D scratch array in place (loops: a slice would make a view, with refcounts)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            a[i, j] = 0.0


@njit(cache=True, inline="always")
def _into_arena(p, v, has_v, b, lo, hi, floor, tol, code, partner):
    """Clamp env ``b``'s centres into [lo, hi] when one is out by more than ``tol``."""
    M, D = p.shape[1], p.shape[2]
    any_hit = False
    for i in range(M):
        for d in range(D):
            if p[b, i, d] < lo[d] - tol or p[b, i, d] > hi[d] + tol:
                any_hit = True
    if not any_hit:
        return
    for i in range(M):
        hit = False
        on_floor = False
        for d in range(D):
            x = p[b, i, d]
            below = x < lo[d] - tol
            above = x > hi[d] + tol
            hit = hit or below or above
            if floor and d == 2:
                on_floor = below
            p[b, i, d] = min(max(x, lo[d]), hi[d])
            if has_v:
                if below:
                    v[b, i, d] = max(v[b, i, d], 0.0)
                elif above:
                    v[b, i, d] = min(v[b, i, d], 0.0)
        c = FLOOR if floor and on_floor else (WALL if hit else NONE)
        if c > code[b, i]:  # a higher code wins (written out: a call taking arrays costs refcounts)
            code[b, i] = c
            partner[b, i] = -1


@njit(cache=True, inline="always")
def _out_of_boxes(
    p,
    v,
    has_v,
    b,
    tk,
    t,
    r,
    box_lo,
    box_hi,
    box_vel,
    box_on,
    box_off,
    any_moving,
    tol,
    code,
    partner,
    q,
    nrm,
):
    """Push env ``b``'s agents out of each active box of task slot ``tk`` in turn; returns the
    deepest overlap (m)."""
    M, D = p.shape[1], p.shape[2]
    deepest = 0.0
    for k in range(box_lo.shape[1]):
        if not (box_on[tk, k] <= t and t <= box_off[tk, k]):
            continue
        for i in range(M):
            ss = 0.0
            for d in range(D):
                lk, hk = box_corners(
                    box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, t
                )
                q[d] = min(max(p[b, i, d], lk), hk)
                diff = p[b, i, d] - q[d]
                ss = diff * diff if d == 0 else ss + diff * diff
            dist = math.sqrt(ss)
            overlap = r - dist
            if not overlap > tol:
                continue
            if dist > 0.0:
                for d in range(D):
                    nrm[d] = (p[b, i, d] - q[d]) / dist
                    p[b, i, d] = q[d] + nrm[d] * r
            else:  # the centre is inside: leave through the nearest face
                best, face = np.inf, 0
                for f in range(2 * D):
                    d = f % D
                    lk, hk = box_corners(
                        box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, t
                    )
                    depth = p[b, i, d] - lk if f < D else hk - p[b, i, d]
                    if depth < best:
                        best, face = depth, f
                axis = face % D
                lk, hk = box_corners(
                    box_lo[tk, k, axis], box_hi[tk, k, axis], box_vel[tk, k, axis], any_moving, t
                )
                for d in range(D):
                    nrm[d] = 0.0
                if face < D:
                    p[b, i, axis] = lk - r
                    nrm[axis] = -1.0
                else:
                    p[b, i, axis] = hk + r
                    nrm[axis] = 1.0
                overlap = r + best
            if has_v:
                vn = 0.0
                for d in range(D):
                    x = (v[b, i, d] - box_vel[tk, k, d]) * nrm[d]
                    vn = x if d == 0 else vn + x
                if vn < 0.0:
                    for d in range(D):
                        v[b, i, d] = v[b, i, d] - vn * nrm[d]
            deepest = max(deepest, overlap)
            if OBSTACLE > code[b, i]:
                code[b, i] = OBSTACLE
                partner[b, i] = k
    return deepest


@njit(cache=True, inline="always")
def _pair(p, b, k, i, j, r, tol, n, half, hit):
    """Pair k = (i, j), i < j, of env b: its overlap 2r - distance (m); when deeper than ``tol``,
    marks ``hit[k]`` and sets ``half[k]`` and the unit normal ``n[k]`` from i to j."""
    D = p.shape[2]
    ss = 0.0
    for d in range(D):
        x = p[b, j, d] - p[b, i, d]
        n[k, d] = x
        ss = x * x if d == 0 else ss + x * x
    dist = math.sqrt(ss)
    overlap = 2.0 * r - dist
    if overlap > tol:
        hit[k] = True
        half[k] = 0.5 * overlap
        if dist > 0.0:
            for d in range(D):
                n[k, d] = n[k, d] / dist
        else:  # same centre: the first agent to -x, the second to +x
            for d in range(D):
                n[k, d] = 1.0 if d == 0 else 0.0
    return overlap


@njit(cache=True, inline="always")
def _apart(
    p,
    v,
    has_v,
    b,
    tk,
    t,
    lo,
    hi,
    r,
    box_lo,
    box_hi,
    box_vel,
    box_on,
    box_off,
    any_moving,
    tol,
    code,
    partner,
    first,
    second,
    scratch,
):
    """Push env ``b``'s overlapping agents apart, all pairs at once; returns the deepest overlap
    (m). ``scratch``: the arrays ``n, half, hit, push, share, extra, dv, lowest, q, target, free``
    of :func:`workspace` (one argument: a call of more than 30 is compiled as ``f(*args)``,
    which numba cannot inline)."""
    n, half, hit, push, share, extra, dv, lowest, q, target, free = scratch
    M, D = p.shape[1], p.shape[2]
    P = first.shape[0]
    for k in range(P):
        hit[k] = False
    deepest = 0.0
    any_hit = False
    if P >= SWEEP_MIN_PAIRS:  # sort and sweep on x: only pairs closer than 2r in x can touch
        order = lowest  # scratch until the partner scan below
        sort_by_x(p, b, order)
        for a in range(M):
            for c in range(a + 1, M):
                ia, jc = order[a], order[c]
                if p[b, jc, 0] - p[b, ia, 0] >= 2.0 * r:
                    break
                i, j = min(ia, jc), max(ia, jc)
                k = i * (2 * M - i - 1) // 2 + (j - i - 1)
                overlap = _pair(p, b, k, i, j, r, tol, n, half, hit)
                if overlap > tol:
                    any_hit = True
                    deepest = max(deepest, overlap)
    else:
        for k in range(P):
            overlap = _pair(p, b, k, first[k], second[k], r, tol, n, half, hit)
            if overlap > tol:
                any_hit = True
                deepest = max(deepest, overlap)
    if not any_hit:
        return 0.0
    _zero(push)
    for k in range(P):
        if hit[k]:
            for d in range(D):
                s = half[k] * n[k, d]
                push[first[k], d] += -s
                push[second[k], d] += s
    # the pushes that the arena or a box would undo go to the partners
    _zero(share)
    lost_any = False
    for i in range(M):
        for d in range(D):
            target[d] = p[b, i, d] + push[i, d]
        # the projection of the target onto the free space: the arena, then each active box
        for d in range(D):
            free[d] = min(max(target[d], lo[d]), hi[d])
        for k in range(box_lo.shape[1]):
            ss = 0.0
            for d in range(D):
                lk, hk = box_corners(
                    box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, t
                )
                q[d] = min(max(free[d], lk), hk)
                diff = free[d] - q[d]
                ss = diff * diff if d == 0 else ss + diff * diff
            dist = math.sqrt(ss)
            if r - dist > tol and dist > 0.0 and box_on[tk, k] <= t and t <= box_off[tk, k]:
                s = r / dist
                for d in range(D):
                    free[d] = q[d] + (free[d] - q[d]) * s
        for d in range(D):
            lost = target[d] - free[d]
            if lost != 0.0:
                lost_any = True
            if push[i, d] != 0.0:
                share[i, d] = min(max(lost / push[i, d], 0.0), 1.0)
    _zero(extra)
    if lost_any:
        for k in range(P):
            if hit[k]:
                fl, sl = 0.0, 0.0
                for d in range(D):
                    n2 = n[k, d] * n[k, d]
                    a, c = n2 * share[first[k], d], n2 * share[second[k], d]
                    fl = a if d == 0 else fl + a
                    sl = c if d == 0 else sl + c
                fl, sl = half[k] * fl, half[k] * sl
                for d in range(D):
                    extra[first[k], d] += -sl * n[k, d]
                    extra[second[k], d] += fl * n[k, d]
    if has_v:
        _zero(dv)
        for k in range(P):
            if hit[k]:
                i, j = first[k], second[k]
                rel = 0.0
                for d in range(D):
                    x = (v[b, j, d] - v[b, i, d]) * n[k, d]
                    rel = x if d == 0 else rel + x
                if rel < 0.0:
                    for d in range(D):
                        s = 0.5 * rel * n[k, d]
                        dv[i, d] += s
                        dv[j, d] += -s
        for i in range(M):
            for d in range(D):
                v[b, i, d] = v[b, i, d] + dv[i, d]
    for i in range(M):
        for d in range(D):
            p[b, i, d] = p[b, i, d] + (push[i, d] + extra[i, d])
    for i in range(M):  # each agent's lowest-index partner
        lowest[i] = M
    for k in range(P):
        if hit[k]:
            lowest[first[k]] = min(lowest[first[k]], second[k])
            lowest[second[k]] = min(lowest[second[k]], first[k])
    for i in range(M):
        if lowest[i] < M and AGENT > code[b, i]:
            code[b, i] = AGENT
            partner[b, i] = lowest[i]
    return deepest


@njit(cache=True, inline="always")
def _overlap(p, b, i, j, r):
    """2r minus the distance (m) between agents i < j of env b."""
    ss = 0.0
    for d in range(p.shape[2]):
        x = p[b, j, d] - p[b, i, d]
        ss = x * x if d == 0 else ss + x * x
    return 2.0 * r - math.sqrt(ss)


@njit(cache=True, inline="always")
def in_contact(
    p,
    b,
    tk,
    t,
    lo,
    hi,
    r,
    box_lo,
    box_hi,
    box_vel,
    box_on,
    box_off,
    any_moving,
    first,
    second,
    tol,
    order,
):
    """Whether a round of :func:`resolve_env` would find anything in env ``b`` of task slot
    ``tk`` (an agent out of
    the arena, in an active box or overlapping another by more than ``tol``); when not, the
    resolution leaves the env as it is and need not run. ``order`` (M,) int64 is scratch."""
    M, D = p.shape[1], p.shape[2]
    for i in range(M):
        for d in range(D):
            if p[b, i, d] < lo[d] - tol or p[b, i, d] > hi[d] + tol:
                return True
    for k in range(box_lo.shape[1]):
        if box_on[tk, k] <= t and t <= box_off[tk, k]:
            for i in range(M):
                ss = 0.0
                for d in range(D):
                    lk, hk = box_corners(
                        box_lo[tk, k, d], box_hi[tk, k, d], box_vel[tk, k, d], any_moving, t
                    )
                    diff = p[b, i, d] - min(max(p[b, i, d], lk), hk)
                    ss = diff * diff if d == 0 else ss + diff * diff
                if r - math.sqrt(ss) > tol:
                    return True
    if first.shape[0] >= SWEEP_MIN_PAIRS:  # sort and sweep on x, as in _apart
        sort_by_x(p, b, order)
        for a in range(M):
            for c in range(a + 1, M):
                ia, jc = order[a], order[c]
                if p[b, jc, 0] - p[b, ia, 0] >= 2.0 * r:
                    break
                if _overlap(p, b, min(ia, jc), max(ia, jc), r) > tol:
                    return True
        return False
    for k in range(first.shape[0]):
        if _overlap(p, b, first[k], second[k], r) > tol:
            return True
    return False


@njit(cache=True)
def workspace(M, D, P):
    """Scratch arrays of :func:`resolve_env` (and, its ``lowest``, of :func:`in_contact`) for M
    agents in D dimensions with P pairs, allocated once per integrator: the kernels that use
    them are compiled without NRT (see :mod:`stt_env.kernels`)."""
    return (
        np.zeros((P, D)),
        np.zeros(P),
        np.zeros(P, np.bool_),
        np.zeros((M, D)),
        np.zeros((M, D)),
        np.zeros((M, D)),
        np.zeros((M, D)),
        np.zeros(M, np.int64),
        np.zeros(D),
        np.zeros(D),
        np.zeros(D),
        np.zeros(D),
    )


@njit(cache=True, inline="always")
def resolve_env(p, v, has_v, b, t, geom, iterations, tol, code, partner, ws):
    """End every overlap of env ``b`` at time ``t`` (s): rounds of arena, box and agent projection
    (``geom``: :attr:`~stt_env.dynamics.contacts.ArenaGeometry.kernel_args`, ``ws``:
    :func:`workspace`)."""
    lo, hi, r, floor, box_lo, box_hi, box_vel, box_on, box_off, any_moving, first, second, slots = (
        geom
    )
    n, half, hit, push, share, extra, dv, lowest, q, nrm, target, free = ws
    tk = task_of(slots, b)
    for _ in range(iterations):
        _into_arena(p, v, has_v, b, lo, hi, floor, tol, code, partner)
        deepest = _out_of_boxes(
            p,
            v,
            has_v,
            b,
            tk,
            t,
            r,
            box_lo,
            box_hi,
            box_vel,
            box_on,
            box_off,
            any_moving,
            tol,
            code,
            partner,
            q,
            nrm,
        )
        deepest = max(
            deepest,
            _apart(
                p,
                v,
                has_v,
                b,
                tk,
                t,
                lo,
                hi,
                r,
                box_lo,
                box_hi,
                box_vel,
                box_on,
                box_off,
                any_moving,
                tol,
                code,
                partner,
                first,
                second,
                (n, half, hit, push, share, extra, dv, lowest, q, target, free),
            ),
        )
        if not deepest > tol:
            return
    _into_arena(p, v, has_v, b, lo, hi, floor, tol, code, partner)  # rounds exhausted


@njit(cache=True, inline="always")
def settle_env(p, v, has_v, b, t, geom, iterations, tol, code, partner, ws):
    """Env ``b`` at time ``t`` (s): :func:`resolve_env` if :func:`in_contact` finds anything
    (``geom``: the geometry tuple, ``ws``: :func:`workspace`)."""
    lo, hi, r, floor, box_lo, box_hi, box_vel, box_on, box_off, any_moving, first, second, slots = (
        geom
    )
    lowest = ws[7]  # the workspace's (M,) int64 scratch
    if in_contact(
        p,
        b,
        task_of(slots, b),
        t,
        lo,
        hi,
        r,
        box_lo,
        box_hi,
        box_vel,
        box_on,
        box_off,
        any_moving,
        first,
        second,
        tol,
        lowest,
    ):
        resolve_env(p, v, has_v, b, t, geom, iterations, tol, code, partner, ws)


@njit(cache=True, _nrt=False)
def resolve_envs(p, v, has_v, t, mask, geom, iterations, tol, code, partner, ws):
    """:func:`resolve_env` for every env b with ``mask[b]``, at its time ``t[b]`` (S,); ``ws`` is
    :func:`workspace`."""
    for b in range(p.shape[0]):
        if mask[b]:
            settle_env(p, v, has_v, b, t[b], geom, iterations, tol, code, partner, ws)
