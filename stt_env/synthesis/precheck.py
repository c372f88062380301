"""A fast geometric proof of infeasibility, run before any solver.

A tube keeps ``min_width`` in every dimension and its box stays r clear of the unsafe
boxes, so the centre of the tube moves, continuously, through the arena shrunk by
``r + min_width / 2`` outside the unsafe boxes grown by as much. If no path there joins
an agent's start box to its target box, no tube set exists. Only boxes that are static
and active over all of [0, t_c] are used (dropping the others only adds paths), so the
check is sound; it is exact for static walls (:func:`stt_env.geometry.connected`).
"""

from __future__ import annotations

from ..geometry import connected
from ..scenarios import Scenario
from .errors import InfeasibleSpecError

__all__ = ["check_connected"]

#: Blocking boxes are named one by one (which box, removed, opens a path) up to this many walls.
NAME_LIMIT = 30


def check_connected(scenario: Scenario) -> None:
    """``InfeasibleSpecError`` naming each agent whose start and target are separated, and the boxes
    that do it."""
    r, w = scenario.agent_radius, scenario.min_width
    grow = (
        r + w / 2 - 1e-9 * max(1.0, float(max(scenario.arena.size)))
    )  # a hair less: exact touching still passes
    walls = {
        k: ob.box.inflated(grow)
        for k, ob in enumerate(scenario.obstacles)
        if not ob.moving and ob.active[0] <= 0.0 and ob.active[1] >= scenario.horizon
    }
    if not walls:
        return
    region = scenario.arena.inflated(-grow)
    conflicts, details = [], []
    for spec in scenario.agents:
        if connected(region, list(walls.values()), spec.start, spec.target):
            continue
        blocking = [
            k
            for k in walls
            if len(walls) <= NAME_LIMIT
            and connected(
                region, [b for kk, b in walls.items() if kk != k], spec.start, spec.target
            )
        ]
        blocking = blocking or sorted(walls)
        conflicts.append(f"{spec.name} vs unsafe boxes {blocking}")
        details.append(
            f"agent {spec.name!r}: every path from its start box {spec.start} to its target box "
            f"{spec.target} crosses unsafe box(es) {blocking} (static, active throughout [0, "
            f"{scenario.horizon:g}] s; a tube "
            f"{w:g} m wide with radius {r:g} m needs {2 * r + w:g} m of free space to pass)"
        )
    if conflicts:
        raise InfeasibleSpecError(
            f"no tubes for scenario {scenario.name!r} (geometric check, before any solver): "
            + "; ".join(details)
            + ". Move or shrink the boxes, or open a passage.",
            conflicts=conflicts,
        )
