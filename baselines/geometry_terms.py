"""Distances and outward normals from an agent's centre to the sets it must avoid.

Shared by the potential field and the CBF filter: for one agent at ``position`` and time
``t`` it lists, per unsafe box (inflated by the radius r), per arena wall (shrunk by r)
and per other agent (at 2r), the clearance ``h`` (m, < 0 when violated), the unit normal
``n`` pointing away from the set, and the set's own velocity ``u`` (m/s) along which
it moves. ``n . (v - u)`` is then the rate at which the clearance grows when the agent
moves at ``v``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["Clearance", "clearances"]


class Clearance(NamedTuple):
    """One avoidance term: clearance ``h`` (m), unit normal ``n`` (dim,), set velocity ``u`` (dim,),
    ``kind``."""

    h: float
    n: np.ndarray
    u: np.ndarray
    kind: str


def _box_term(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
    """Euclidean distance from ``p`` to box [lo, hi] (negative depth inside) and the outward
    normal."""
    outside = np.maximum(0.0, np.maximum(lo - p, p - hi))
    d = float(np.linalg.norm(outside))
    if d > 1e-12:
        return d, np.where(p < lo, -1.0, np.where(p > hi, 1.0, 0.0)) * outside / d
    # inside: leave through the nearest face
    depth = np.concatenate([p - lo, hi - p])
    k = int(np.argmin(depth))
    n = np.zeros_like(p)
    n[k % p.size] = -1.0 if k < p.size else 1.0
    return -float(depth[k]), n


def clearances(
    scenario: Any, position: np.ndarray, t: float, others_rel_pos: np.ndarray
) -> list[Clearance]:
    """All avoidance terms of one agent.

    Parameters
    ----------
    scenario : Scenario
        Supplies the unsafe boxes U(t), the arena and the radius r.
    position : ndarray, shape (dim,)
        The agent's centre (m).
    t : float
        Time (s); boxes outside their active window are skipped.
    others_rel_pos : ndarray, shape (M-1, dim)
        Other agents' centres minus this agent's centre (m).
    """
    p = np.asarray(position, dtype=float)
    r = scenario.agent_radius
    dim = p.size
    zero = np.zeros(dim)
    out: list[Clearance] = []
    for ob in scenario.obstacles:
        if not ob.is_active(t):
            continue
        box = ob.box_at(t)
        h, n = _box_term(p, box.lo_array - r, box.hi_array + r)
        out.append(Clearance(h, n, np.asarray(ob.velocity, dtype=float), "obstacle"))
    lo, hi = scenario.arena.lo_array + r, scenario.arena.hi_array - r
    for k in range(dim):
        e = np.zeros(dim)
        e[k] = 1.0
        out.append(Clearance(float(p[k] - lo[k]), e, zero, "wall"))
        out.append(Clearance(float(hi[k] - p[k]), -e, zero, "wall"))
    for rel in np.asarray(others_rel_pos, dtype=float).reshape(-1, dim):
        d = float(np.linalg.norm(rel))
        n = -rel / d if d > 1e-12 else np.eye(dim)[0]
        out.append(Clearance(d - 2.0 * r, n, zero, "agent"))
    return out
