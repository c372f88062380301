"""The numpy contact resolver that :mod:`stt_env.kernels.contacts` replaced: the test oracle.

The same rounds as :func:`stt_env.dynamics.contacts.resolve` (see that module's docstring),
vectorised over envs with numpy; the compiled kernel must give the same results.
"""

from __future__ import annotations

import numpy as np

from stt_env.dynamics import contacts
from stt_env.dynamics.contacts import AGENT, FLOOR, OBSTACLE, WALL, ArenaGeometry
from stt_env.geometry import last_axis_clip, last_axis_norm

CONTACT_TOLERANCE = contacts.CONTACT_TOLERANCE


def _mark(code, partner, mask, new_code, new_partner) -> None:
    """Where ``mask`` and ``new_code`` outranks ``code``, record the new contact (in place)."""
    better = mask & (new_code > code)
    code[better] = new_code
    np.copyto(partner, new_partner, casting="unsafe", where=better)


def _out_of_boxes(geom, p, v, boxes, code, partner, deepest):
    """Push every agent out of each active box in turn (``boxes`` from
    :meth:`ArenaGeometry.boxes_at`); returns p, v (copies when changed). The push is worked
    out only for the envs with an agent in the box."""
    if not geom.n_boxes:
        return p, v
    lo, hi, active = boxes
    r = geom.radius
    for k in range(geom.n_boxes):
        lk, hk = lo[:, None, k], hi[:, None, k]  # (S or 1, 1, dim)
        q = last_axis_clip(p, lk, hk)
        diff = p - q
        dist = last_axis_norm(diff)  # (S, M)
        overlap = r - dist
        hit = (overlap > CONTACT_TOLERANCE) & active[:, k, None]
        rows = np.flatnonzero(hit.any(axis=1))
        if not rows.size:
            continue
        ps, q, diff, dist, overlap, hit = (
            p[rows],
            q[rows],
            diff[rows],
            dist[rows],
            overlap[rows],
            hit[rows],
        )
        if lk.shape[0] > 1:  # moving boxes: per-env corners
            lk, hk = lk[rows], hk[rows]
        outside = dist > 0.0
        n = diff / np.where(outside, dist, np.inf)[..., None]  # zero for a centre inside the box
        new_p = q + n * r
        inside = hit & ~outside
        if inside.any():  # a centre inside the box leaves through the nearest face
            lk_b, hk_b = np.broadcast_to(lk, ps.shape), np.broadcast_to(hk, ps.shape)
            depth = np.concatenate([ps - lk_b, hk_b - ps], axis=-1)  # (n, M, 2 dim)
            face = np.argmin(depth, axis=-1)[..., None]
            axis, to_low = face % ps.shape[-1], face < ps.shape[-1]
            exit_at = np.where(
                to_low,
                np.take_along_axis(lk_b, axis, -1) - r,
                np.take_along_axis(hk_b, axis, -1) + r,
            )
            p_in, n_in = ps.copy(), np.zeros_like(ps)
            np.put_along_axis(p_in, axis, exit_at, axis=-1)
            np.put_along_axis(n_in, axis, np.where(to_low, -1.0, 1.0), axis=-1)
            new_p = np.where(inside[..., None], p_in, new_p)
            n = np.where(inside[..., None], n_in, n)
            overlap = np.where(inside, r + depth.min(axis=-1), overlap)
        p = p.copy()
        p[rows] = np.where(hit[..., None], new_p, ps)
        if v is not None:
            vs = v[rows]
            vn = np.sum((vs - geom.box_vel[k]) * n, axis=-1)
            v = v.copy()
            v[rows] = np.where((hit & (vn < 0.0))[..., None], vs - vn[..., None] * n, vs)
        deepest[rows] = np.maximum(deepest[rows], np.where(hit, overlap, 0.0).max(axis=1))
        cs, ws = code[rows], partner[rows]
        _mark(cs, ws, hit, OBSTACLE, k)
        code[rows], partner[rows] = cs, ws
    return p, v


def _apart(geom, p, v, boxes, code, partner, deepest):
    """Push overlapping agents apart, all pairs at once (each pair once, i < j, in a fixed
    order)."""
    pairs = geom.agent_pairs
    if not pairs.size:
        return p, v
    d = pairs.differences(p)  # (S, P, dim): from the pair's first agent to its second
    dist = last_axis_norm(d)
    overlap = 2.0 * geom.radius - dist
    hit = overlap > CONTACT_TOLERANCE
    rows = np.flatnonzero(
        hit.any(axis=1)
    )  # the envs with an overlap: the rest is done on them only
    if not rows.size:
        return p, v
    d, dist, overlap, hit, ps = d[rows], dist[rows], overlap[rows], hit[rows], p[rows]
    n = d / np.where(dist > 0.0, dist, 1.0)[..., None]
    coincident = hit & (dist == 0.0)
    if coincident.any():  # same centre: the first agent to -x, the second to +x
        n[coincident] = np.eye(p.shape[-1])[0]
    half = np.where(hit, 0.5 * overlap, 0.0)  # each agent of a pair moves by half the overlap
    shift = half[..., None] * n  # the second agent moves by +shift, the first by -shift
    push = pairs.gather(ps, -shift, shift)
    boxes = tuple(
        x[rows] if x.shape[0] > 1 else x for x in boxes
    )  # static corners stay (1, K, dim)
    push = push + _transfer_pinned(geom, ps, push, half, n, boxes)
    p = p.copy()
    p[rows] = ps + push
    if v is not None:
        vs = v[rows]
        rel = np.sum(pairs.differences(vs) * n, axis=-1)  # (v_j - v_i) . n, < 0 when approaching
        dv = np.where(hit & (rel < 0.0), 0.5 * rel, 0.0)[..., None] * n
        v = v.copy()
        v[rows] = vs + pairs.gather(vs, dv, -dv)
    deepest[rows] = np.maximum(deepest[rows], np.where(hit, overlap, 0.0).max(axis=1))
    touching = np.zeros(ps.shape[:2] + (ps.shape[1],), dtype=bool)  # (n, M, M)
    touching[:, pairs.first, pairs.second] = hit
    touching[:, pairs.second, pairs.first] = hit
    cs, ws = code[rows], partner[rows]
    _mark(cs, ws, touching.any(axis=2), AGENT, np.argmax(touching, axis=2))  # lowest-index partner
    code[rows], partner[rows] = cs, ws
    return p, v


def _transfer_pinned(geom, p, push, half, n, boxes):
    """The pushes that agents held by an arena face or a box cannot take, handed to their partners.

    An agent pushed into a face by its partners would be pushed back by the next round,
    leaving half of every such overlap to it (a crowd against a wall converges at 1/2 per
    round). The part of its push that the arena and the active boxes would undo (the pushed
    position minus its projection onto the free space, one box after the other) is found per
    axis and shared among the pairs that pushed it in proportion to their pushes on that
    axis; each partner takes the normal component of its pair's share on top of its own
    push, so a pair against a face separates in one round. Returns the extra displacement
    (S, M, dim); rounds go on until no overlap is left, so this only speeds them up.
    """
    target = p + push
    free = last_axis_clip(target, geom.lo, geom.hi)
    lo, hi, active = boxes
    r = geom.radius
    for k in range(geom.n_boxes):
        q = last_axis_clip(free, lo[:, None, k], hi[:, None, k])
        diff = free - q
        dist = last_axis_norm(diff)
        inside = (r - dist > CONTACT_TOLERANCE) & (dist > 0.0) & active[:, k, None]
        if inside.any():
            free = np.where(
                inside[..., None], q + diff * (r / np.where(inside, dist, 1.0))[..., None], free
            )
    lost = target - free  # (S, M, dim), zero for free agents
    if not lost.any():
        return np.zeros_like(p)
    moved = push != 0.0
    share = np.where(
        moved, np.clip(lost / np.where(moved, push, 1.0), 0.0, 1.0), 0.0
    )  # per axis, in [0, 1]
    n2 = n * n
    first_share, second_share = geom.agent_pairs.members(share)
    first_lost = half * np.sum(
        n2 * first_share, axis=-1
    )  # normal length of the first agent's lost push
    second_lost = half * np.sum(n2 * second_share, axis=-1)
    return geom.agent_pairs.gather(p, -second_lost[..., None] * n, first_lost[..., None] * n)


def _into_arena(geom, p, v, code, partner):
    """Clamp centres into the arena shrunk by r; zero the velocity into a face.

    Works per axis (an (S, M) column against a scalar bound: one flat loop, where
    broadcasting against a (dim,) bound would loop over inner axes of length dim).
    """
    tol = CONTACT_TOLERANCE
    below = [p[..., k] < geom.lo[k] - tol for k in range(p.shape[-1])]
    above = [p[..., k] > geom.hi[k] + tol for k in range(p.shape[-1])]
    hit = np.logical_or.reduce(below + above)
    if not hit.any():
        return p, v
    p = p.copy()
    for k in range(p.shape[-1]):
        np.maximum(p[..., k], geom.lo[k], out=p[..., k])
        np.minimum(p[..., k], geom.hi[k], out=p[..., k])
    if v is not None:
        v = v.copy()
        for k in range(v.shape[-1]):
            vk = v[..., k]
            v[..., k] = np.where(
                below[k], np.maximum(vk, 0.0), np.where(above[k], np.minimum(vk, 0.0), vk)
            )
    if geom.floor:
        floor = below[2]
        _mark(code, partner, floor, FLOOR, -1)
        _mark(code, partner, hit & ~floor, WALL, -1)
    else:
        _mark(code, partner, hit, WALL, -1)
    return p, v


def resolve(
    geom: ArenaGeometry,
    p: np.ndarray,
    v: np.ndarray | None,
    t: np.ndarray,
    code: np.ndarray,
    partner: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """End every overlap of S envs: rounds of box, agent and arena projection.

    Parameters
    ----------
    geom : ArenaGeometry
    p : ndarray, shape (S, M, dim)
        Agent centres (m) after the free motion.
    v : ndarray, shape (S, M, dim), or None
        Velocities (m/s) of second-order agents, changed by contacts; None for first order.
    t : ndarray, shape (S,)
        Each env's time (s): where the boxes are and which are active.
    code, partner : ndarray of int, shape (S, M)
        The step's contacts so far, updated in place (see the module docstring).

    Returns
    -------
    (p, v)
        Positions and velocities with every overlap ended (new arrays).
    """
    p = p.copy()
    v = None if v is None else v.copy()
    live = slice(None)  # every env in the first round; then those still in contact
    for _ in range(contacts.CONTACT_ITERATIONS):
        ps, vs = p[live], None if v is None else v[live]
        cs, ws = code[live], partner[live]
        deepest = np.zeros(ps.shape[0])
        # the arena first: the box and agent steps that follow check its result in the same
        # round, so an env whose only contact is a face needs no second round
        ps, vs = _into_arena(geom, ps, vs, cs, ws)
        boxes = geom.boxes_at(t[live])
        ps, vs = _out_of_boxes(geom, ps, vs, boxes, cs, ws, deepest)
        ps, vs = _apart(geom, ps, vs, boxes, cs, ws, deepest)
        p[live], code[live], partner[live] = ps, cs, ws
        if v is not None:
            v[live] = vs
        live = np.arange(p.shape[0])[live][deepest > CONTACT_TOLERANCE]
        if not live.size:
            break
    else:  # rounds exhausted (not seen in practice): at least end inside the arena
        cs, ws = code[live], partner[live]
        p[live], vs = _into_arena(geom, p[live], None if v is None else v[live], cs, ws)
        code[live], partner[live] = cs, ws
        if v is not None:
            v[live] = vs
    return p, v
