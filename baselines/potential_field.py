"""Artificial potential field: attraction to the target, repulsion from everything unsafe."""

from __future__ import annotations

import numpy as np

from .base import saturate
from .geometry_terms import clearances
from .go_to_goal import GoToGoal

__all__ = ["PotentialField"]


class PotentialField(GoToGoal):
    """Khatib-style potential field on top of the paced go-to-goal attraction.

    Desired velocity = paced attraction of :class:`GoToGoal` + sum over unsafe boxes
    (inflated by r), arena walls and other agents (at 2r) within the influence distance
    ``d0`` of ``k * (1/d - 1/d0) * n``, where ``d`` is the clearance (floored at 1 mm)
    and ``n`` the unit normal away from the set. Obstacle geometry comes from
    ``env.scenario`` (moving boxes at the current time), other agents from the observed
    ``others_rel_pos``. Known weakness, kept on purpose: local minima where attraction
    and repulsion cancel (e.g. a wall straight between an agent and its target).

    Parameters
    ----------
    repulsion : float
        k (m^2/s) for unsafe boxes and walls.
    agent_repulsion : float
        k (m^2/s) for other agents.
    influence : float
        d0 (m): sets farther than this exert no force.
    gain, min_time, velocity_gain
        As in :class:`GoToGoal`.
    """

    def __init__(
        self,
        repulsion: float = 0.08,
        agent_repulsion: float = 0.08,
        influence: float = 0.5,
        gain: float = 1.5,
        min_time: float = 0.5,
        velocity_gain: float = 3.0,
    ) -> None:
        super().__init__(gain=gain, min_time=min_time, velocity_gain=velocity_gain)
        for name, value in (
            ("repulsion", repulsion),
            ("agent_repulsion", agent_repulsion),
            ("influence", influence),
        ):
            if not np.isfinite(value) or value < 0 or (name == "influence" and value == 0):
                raise ValueError(
                    f"{name} must be a {'positive' if name == 'influence' else 'non-negative'} "
                    f"number, got {value!r}"
                )
        self.repulsion, self.agent_repulsion, self.influence = (
            float(repulsion),
            float(agent_repulsion),
            float(influence),
        )

    def desired_velocity(self, agent: str, obs: np.ndarray) -> np.ndarray:
        v = self.goal_velocity(agent, obs)
        terms = clearances(
            self.scenario,
            self.field(agent, obs, "position"),
            self.time(agent, obs),
            self.field(agent, obs, "others_rel_pos"),
        )
        for term in terms:
            if term.h >= self.influence:
                continue
            d = max(term.h, 1e-3)
            k = self.agent_repulsion if term.kind == "agent" else self.repulsion
            v = v + k * (1.0 / d - 1.0 / self.influence) * term.n
        return saturate(v, self.speed_limit(agent))

    def __repr__(self) -> str:
        return (
            f"PotentialField(repulsion={self.repulsion}, "
            f"agent_repulsion={self.agent_repulsion}, influence={self.influence})"
        )
