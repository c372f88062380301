"""Go-to-goal: a proportional controller towards the target centre, paced to arrive by t_c."""

from __future__ import annotations

import numpy as np

from .base import ReactivePolicy, saturate

__all__ = ["GoToGoal"]


class GoToGoal(ReactivePolicy):
    """Head straight for the target centre, ignoring obstacles and other agents.

    The desired world velocity is ``gain * (c - y) / max(t_c - t, min_time)``: with
    ``gain = 1`` the agent covers the remaining distance exactly by t_c; with ``gain > 1``
    it decelerates as it approaches and arrives at t_c. It is saturated (direction kept)
    to a speed every heading can realise, then converted to the model's action (see
    :mod:`stt_env.baselines.base`). Works for omni and drone scenarios.

    Parameters
    ----------
    gain : float
        Pacing gain (dimensionless, > 0).
    min_time : float
        Floor on the remaining time (s); after t_c the law is ``gain / min_time * (c - y)``.
    velocity_gain : float
        Drone velocity-loop gain (1/s).
    """

    def __init__(
        self, gain: float = 1.5, min_time: float = 0.5, velocity_gain: float = 3.0
    ) -> None:
        super().__init__(velocity_gain)
        if not np.isfinite(gain) or gain <= 0:
            raise ValueError(f"gain must be a positive number, got {gain!r}")
        if not np.isfinite(min_time) or min_time <= 0:
            raise ValueError(f"min_time must be a positive number of seconds, got {min_time!r}")
        self.gain, self.min_time = float(gain), float(min_time)

    def goal_velocity(self, agent: str, obs: np.ndarray) -> np.ndarray:
        """The paced, saturated velocity towards the target centre (m/s), shape (dim,).

        With STL clauses (an observed ``goal_center``) it heads for the active goal instead,
        paced to arrive by the start of the goal's window."""
        if "goal_center" in self._layout[agent]:
            goal = self.field(agent, obs, "goal_center")
            deadline = float(self.field(agent, obs, "goal_window")[0]) * self.scenario.horizon
        else:
            goal, deadline = self.field(agent, obs, "target_center"), self.scenario.horizon
        error = goal - self.field(agent, obs, "position")
        remaining = max(deadline - self.time(agent, obs), self.min_time)
        return saturate(self.gain * error / remaining, self.speed_limit(agent))

    def desired_velocity(self, agent: str, obs: np.ndarray) -> np.ndarray:
        return self.goal_velocity(agent, obs)

    def __repr__(self) -> str:
        return f"GoToGoal(gain={self.gain}, min_time={self.min_time})"
