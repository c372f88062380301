"""A fast geometric proof that an agent's STL clause cannot hold, run before any solver.

A tube starts exactly on the start box and each boundary moves at most at the tube speed
cap, so the tube cannot be inside a box B before ``max_i max(B_lo_i - S_lo_i,
S_hi_i - B_hi_i, 0) / speed`` seconds; and, as in :mod:`stt_env.synthesis.precheck`, not
at all when static walls always active separate B from the start. A reach whose window
ends earlier (or an until whose key cannot be reached by t_c, or an either whose every
branch is such) is named by agent and clause.
"""

from __future__ import annotations

from ..dynamics.spec import DYNAMICS
from ..geometry import Box, connected
from ..scenarios import Scenario
from ..stl.clauses import AvoidUntil, Either, Reach, kind_of
from .errors import InfeasibleSpecError

__all__ = ["check_spec_reachable"]


def _earliest(start: Box, box: Box, speed: float) -> float:
    need = max(
        0.0,
        float(max((box.lo_array - start.lo_array).max(), (start.hi_array - box.hi_array).max())),
    )
    return need / speed


def check_spec_reachable(scenario: Scenario, speed: float | None = None) -> None:
    """``InfeasibleSpecError`` naming every (agent, clause) that no tube can meet; ``speed``
    (m/s) is the tube speed cap (default: the dynamics' ``tube_limits``)."""
    speed = float(speed if speed is not None else DYNAMICS[scenario.dynamics].tube_limits["speed"])
    r, w = scenario.agent_radius, scenario.min_width
    grow = r + w / 2 - 1e-9 * max(1.0, float(max(scenario.arena.size)))
    walls = [
        ob.box.inflated(grow)
        for ob in scenario.obstacles
        if not ob.moving and ob.active[0] <= 0.0 and ob.active[1] >= scenario.horizon
    ]
    region = scenario.arena.inflated(-grow)
    conflicts, details = [], []

    def why(agent, c) -> str | None:
        boxes, deadline = None, None
        if isinstance(c, Reach):
            boxes, deadline = c.boxes, c.window[1]
        elif isinstance(c, AvoidUntil):
            boxes, deadline = (c.key,), scenario.horizon
        elif isinstance(c, Either):
            reasons = [why(agent, sub) for sub in c.clauses]
            return (
                None if any(x is None for x in reasons) else "every branch: " + "; ".join(reasons)
            )
        if boxes is None:
            return None
        shut = (
            [not connected(region, walls, agent.start, b) for b in boxes]
            if walls
            else [False] * len(boxes)
        )
        if all(shut):
            return (
                f"static unsafe boxes separate its start box {agent.start} from "
                f"{list(map(str, boxes))}"
            )
        times = [_earliest(agent.start, b, speed) for b, s in zip(boxes, shut) if not s]
        if min(times) > deadline + 1e-9:
            return (
                f"its tube needs at least {min(times):.4g} s to get inside {kind_of(c)} box(es) "
                f"{[str(b) for b, s in zip(boxes, shut) if not s]} at the tube speed cap "
                f"{speed:g} m/s "
                f"from its start box {agent.start}, but the clause needs it by {deadline:g} s"
            )
        return None

    for agent in scenario.agents:
        for i, c in enumerate(agent.spec):
            reason = why(agent, c)
            if reason:
                conflicts.append(f"{agent.name} spec[{i}]")
                details.append(f"agent {agent.name!r}: spec[{i}] {kind_of(c)}: {reason}")
    if conflicts:
        raise InfeasibleSpecError(
            f"no tubes for scenario {scenario.name!r} (geometric check, before any solver): "
            + "; ".join(details)
            + ". Widen the window, move the box or raise the speed cap.",
            conflicts=conflicts,
        )
