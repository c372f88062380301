"""Shared machinery of the reactive baselines: reading observations, producing actions.

Every baseline in this package decides a *desired world-frame velocity* per agent and
lets :class:`ReactivePolicy` turn it into an action of the environment's model through the
model's spec (:meth:`~stt_env.dynamics.DynamicsSpec.command_from_velocity`):

- velocity input (omni, ``xdot = R(theta) v + w``, action ``[v1, v2, omega]``): the body-frame
  input ``R(theta)^T v_world`` from the observed heading, ``omega = 0``;
- acceleration or force input (drone, rigid): a proportional velocity loop
  ``u = k_v (v_world - v)`` (times the model's nominal mass for forces, in the body frame for
  heading models). With the go-to-goal reference ``v_world = g (c - y) / T_rem`` this is a PD
  law on position and velocity with position gain ``k_v g / T_rem`` and velocity gain ``k_v``.

The vector is scaled down uniformly (direction kept) until every component is within the bounds.

Observations are read by field name through ``env.observation_layout(agent)``, so the
baselines depend only on the documented observation fields, never on their order.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stt_env.dynamics import DYNAMICS

__all__ = ["ReactivePolicy", "saturate", "DEFAULT_BOUNDS"]

#: Action bounds of each model's spec, used when the env has no action spaces.
DEFAULT_BOUNDS = {name: spec.action_bound for name, spec in DYNAMICS.items()}


def saturate(vector: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """``vector`` scaled by the largest factor in (0, 1] that puts every ``|vector_i| <= bound_i``.

    Parameters
    ----------
    vector, bound : ndarray, shape (n,)
        Bound entries must be > 0.
    """
    v = np.asarray(vector, dtype=float)
    ratio = np.max(np.abs(v) / np.asarray(bound, dtype=float))
    return v / ratio if ratio > 1.0 else v


class ReactivePolicy:
    """Base class: subclasses implement :meth:`desired_velocity` for one agent.

    Parameters
    ----------
    velocity_gain : float
        k_v (1/s) of the drone velocity loop; unused for omni robots.
    """

    def __init__(self, velocity_gain: float = 3.0) -> None:
        if not np.isfinite(velocity_gain) or velocity_gain <= 0:
            raise ValueError(
                f"velocity_gain must be a positive number (1/s), got {velocity_gain!r}"
            )
        self.velocity_gain = float(velocity_gain)
        self.scenario: Any = None
        self._layout: dict[str, dict[str, slice]] = {}
        self._bounds: dict[str, np.ndarray] = {}

    # -- Policy protocol --------------------------------------------------------------
    def reset(self, env: Any) -> None:
        """Read the scenario, the observation layout and the action bounds of ``env``."""
        self.scenario = env.scenario
        self._spec = DYNAMICS[self.scenario.dynamics]
        default = DEFAULT_BOUNDS[self.scenario.dynamics]
        self._layout, self._bounds = {}, {}
        for agent in self.scenario.agent_names:
            self._layout[agent] = dict(env.observation_layout(agent))
            space = env.action_space(agent) if hasattr(env, "action_space") else None
            high = getattr(space, "high", None)
            self._bounds[agent] = np.asarray(high, dtype=float) if high is not None else default

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One action per observed agent (float32, within the action bounds)."""
        if self.scenario is None:
            raise RuntimeError(f"{type(self).__name__}.act called before reset(env)")
        return {
            agent: self.action_from_velocity(agent, obs, self.desired_velocity(agent, obs))
            for agent, obs in observations.items()
        }

    # -- for subclasses ---------------------------------------------------------------
    def desired_velocity(self, agent: str, obs: np.ndarray) -> np.ndarray:
        """Desired world-frame velocity (m/s), shape (dim,)."""
        raise NotImplementedError

    def field(self, agent: str, obs: np.ndarray, name: str) -> np.ndarray:
        """The observation field ``name`` of ``agent`` as float64; ``KeyError`` if the env lacks
        it."""
        try:
            return np.asarray(obs[self._layout[agent][name]], dtype=float)
        except KeyError:
            raise KeyError(
                f"{type(self).__name__} needs observation field {name!r} for agent {agent!r}; "
                f"the env provides {sorted(self._layout.get(agent, {}))}"
            ) from None

    def time(self, agent: str, obs: np.ndarray) -> float:
        """Current time t (s) from the normalised ``time`` field t / t_c."""
        return float(self.field(agent, obs, "time")[0]) * self.scenario.horizon

    def speed_limit(self, agent: str) -> np.ndarray:
        """Per-axis world-frame speed (m/s) that is always realisable, shape (dim,) (the spec's
        :meth:`~stt_env.dynamics.DynamicsSpec.cruise_speed`)."""
        return self._spec.cruise_speed(self._bounds[agent])

    def action_from_velocity(self, agent: str, obs: np.ndarray, v_world: np.ndarray) -> np.ndarray:
        """The action realising world velocity ``v_world`` (m/s, shape (dim,)) for ``agent``."""
        v_world = np.nan_to_num(np.asarray(v_world, dtype=float))
        fields = {f: self.field(agent, obs, f) for f in self._spec.state_fields}
        action = self._spec.command_from_velocity(
            v_world, fields, self._bounds[agent], self.velocity_gain
        )
        return action.astype(np.float32)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
