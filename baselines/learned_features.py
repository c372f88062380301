"""The learned policies' input: portable features of the default observation, batch-shaped.

:class:`FeatureMap` turns observations ``(B, M, obs_dim)`` of the DEFAULT env options (no
``obs_tube``, no ``obs_obstacles``) into features ``(B, M, F)`` in [-1, 1], using only what a
policy may read in ``reset(env)``: ``env.scenario``, ``env.tubes`` and
``env.observation_layout``. Training (``benchmarks/train_ppo.py``) and inference
(:class:`stt_env.baselines.learned.LearnedPolicy`) both call it, so the two cannot drift apart;
:data:`FEATURE_VERSION` is stored with the weights and checked on load.

Per agent j at time t (read from the ``time`` field, t = time * t_c), in this order
(``names()`` lists them):

=====================  ======  =============================================================
feature                size    value (each clipped to [-1, 1])
=====================  ======  =============================================================
``goal``               dim     (target centre - position) / arena size
``tube_offset``        dim     (position - tube centre(t)) / tube half-width(t) / 2 (inside: |.| <
                               0.5)
``tube_velocity``      dim     (centre(t + dt) - centre(t)) / dt / v_ref: the tube's motion
``tube_half_width``    dim     half-width(t) / 1 m
``time``               1       2 t / (t_c + stay) - 1
``velocity``           dim     world velocity / v_ref
``heading``            2       (sin, cos) of the heading (models with a heading only)
``turn_rate``          1       turn rate / the model's bound (models observing it only)
``others_rel_pos``     (M-1)d  other agents' positions minus own / arena size
``others_proximity``   M-1     1 - (distance - 2 r) / 1 m: 1 at contact, 0 beyond 1 m of gap
``others_rel_vel``     (M-1)d  relative velocities / (2 v_ref)
``obstacle_vector``    K dim   nearest point of unsafe box k at t minus position, / 1 m, scaled to
                               norm <= 1
``obstacle_clearance`` K       the observation's clearance / 1 m (1 while inactive)
=====================  ======  =============================================================

``v_ref`` (m/s, per axis) is the model's velocity bound (:meth:`DynamicsSpec.velocity_bound`).
The unsafe boxes' positions at t come from ``scenario.obstacles`` (box, constant velocity,
active window), so moving boxes are seen without the ``obs_obstacles`` option.

On a vector env over a task bank (``tubes`` a :class:`~stt_env.tube_batch.TubeBatch`, row b
of ``obs`` env b's current task), :meth:`FeatureMap.use_tasks` gives each env its own
unsafe boxes; the tubes are read from the batch.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stt_env.dynamics import DYNAMICS

__all__ = ["FeatureMap", "FEATURE_VERSION", "REQUIRED_FIELDS"]

#: Version of the feature definition; weights trained on another version are refused.
FEATURE_VERSION = 1

#: Observation fields the features read (all in the default observation).
REQUIRED_FIELDS = (
    "position",
    "velocity",
    "target_center",
    "time",
    "others_rel_pos",
    "others_rel_vel",
    "obstacle_clearance",
)

PROXIMITY_RANGE = 1.0  # m of gap over which others_proximity falls from 1 to 0
OBSTACLE_SCALE = 1.0  # m
WIDTH_SCALE = 1.0  # m


class FeatureMap:
    """Features of one scenario's observations (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The task (arena, agents, obstacles, horizon, dynamics).
    tubes : TubeSet
        One tube per agent, in the scenario's agent order.
    layout : mapping of str to slice
        The env's observation layout (``env.observation_layout()``).

    Raises
    ------
    KeyError
        If the layout lacks a field the features need.
    ValueError
        If the tubes do not match the scenario's agents.
    """

    def __init__(self, scenario: Any, tubes: Any, layout: dict[str, slice]) -> None:
        missing = [f for f in REQUIRED_FIELDS if f not in layout]
        spec = DYNAMICS[scenario.dynamics]
        self.state_extra = [
            f for f in spec.state_fields if f != "velocity"
        ]  # e.g. heading, turn_rate
        missing += [f for f in self.state_extra if f not in layout]
        if missing:
            raise KeyError(
                f"the learned features need observation field(s) {missing}; "
                f"the env provides {sorted(layout)}"
            )
        if list(tubes) != list(scenario.agent_names):
            raise ValueError(
                f"tubes are for agents {list(tubes)}, the scenario {scenario.name!r} has "
                f"{list(scenario.agent_names)}"
            )
        self.scenario, self.tubes, self.layout = scenario, tubes, dict(layout)
        self.dim, self.M = int(scenario.dim), len(scenario.agent_names)
        self.turn_scale = max(float(spec.turn_rate_bound), 1e-9)
        self.size = scenario.arena.size.astype(float)
        self.v_ref = np.asarray(spec.velocity_bound(scenario), dtype=float)
        self.radius = float(scenario.agent_radius)
        self.horizon, self.dt = float(scenario.horizon), float(scenario.dt)
        self.end_time = float(scenario.horizon + scenario.stay_time)
        obstacles = list(scenario.obstacles)
        self.K = len(obstacles)
        self.use_tasks([scenario])
        self._others = np.array(
            [[k for k in range(self.M) if k != j] for j in range(self.M)], int
        ).reshape(self.M, -1)

    def use_tasks(self, scenarios: list) -> None:
        """Unsafe boxes per env: row b of the observations is a task ``scenarios[b]`` (a list of
        B, each with this scenario's box count); one scenario for every row by default."""
        if any(len(sc.obstacles) != self.K for sc in scenarios):
            raise ValueError(
                f"every task must have {self.K} unsafe boxes, as {self.scenario.name!r}"
            )
        shape = (len(scenarios), self.K, self.dim)
        per = [list(sc.obstacles) for sc in scenarios]
        self._box_lo = np.array([[o.box.lo for o in obs] for obs in per], float).reshape(shape)
        self._box_hi = np.array([[o.box.hi for o in obs] for obs in per], float).reshape(shape)
        self._box_vel = np.array([[o.velocity for o in obs] for obs in per], float).reshape(shape)
        self._box_on = np.array([[o.active for o in obs] for obs in per], float)
        self._box_on = self._box_on.reshape(len(scenarios), self.K, 2)

    @property
    def size_out(self) -> int:
        """F, the number of features per agent."""
        return sum(n for _, n in self.names())

    def names(self) -> list[tuple[str, int]]:
        """(feature name, size) in output order."""
        d, m, k = self.dim, self.M - 1, self.K
        out = [
            ("goal", d),
            ("tube_offset", d),
            ("tube_velocity", d),
            ("tube_half_width", d),
            ("time", 1),
            ("velocity", d),
        ]
        out += [(f, 2 if f == "heading" else 1) for f in self.state_extra]
        out += [
            ("others_rel_pos", m * d),
            ("others_proximity", m),
            ("others_rel_vel", m * d),
            ("obstacle_vector", k * d),
            ("obstacle_clearance", k),
        ]
        return out

    def _field(self, obs: np.ndarray, name: str) -> np.ndarray:
        return obs[..., self.layout[name]].astype(np.float64)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Features of observations ``obs``.

        Parameters
        ----------
        obs : ndarray, shape (B, M, obs_dim)
            Raw (SI, not normalised) observations of the default env options; row (b, j) is
            agent j (scenario order) of env b.

        Returns
        -------
        ndarray, shape (B, M, F), float32, every entry in [-1, 1].
        """
        obs = np.asarray(obs)
        width = max(s.stop for s in self.layout.values())
        if obs.ndim != 3 or obs.shape[1] != self.M or obs.shape[2] != width:
            raise ValueError(
                f"observations must have shape (B, {self.M}, {width}) for scenario "
                f"{self.scenario.name!r}, got {obs.shape}"
            )
        B, d = obs.shape[0], self.dim
        pos = self._field(obs, "position")  # (B, M, d) m
        vel = self._field(obs, "velocity")
        t = (
            self._field(obs, "time")[:, 0, 0] * self.horizon
        )  # (B,) s; every agent of an env shares it
        lo, hi = self.tubes.bounds_grid(t)  # (B, M, d)
        lo1, hi1 = self.tubes.bounds_grid(t + self.dt)
        centre, half = (lo + hi) / 2.0, np.maximum((hi - lo) / 2.0, 1e-9)
        parts = [
            (self._field(obs, "target_center") - pos) / self.size,
            (pos - centre) / half / 2.0,
            ((lo1 + hi1) / 2.0 - centre) / self.dt / self.v_ref,
            half / WIDTH_SCALE,
            np.broadcast_to((2.0 * t / self.end_time - 1.0)[:, None, None], (B, self.M, 1)),
            vel / self.v_ref,
        ]
        for f in self.state_extra:  # heading (sin, cos) as it is; turn rate over its bound
            parts.append(self._field(obs, f) / (1.0 if f == "heading" else self.turn_scale))
        m = self.M - 1
        rel = self._field(obs, "others_rel_pos").reshape(B, self.M, m, d)
        gap = np.linalg.norm(rel, axis=-1) - 2.0 * self.radius
        parts += [
            (rel / self.size).reshape(B, self.M, m * d),
            1.0 - gap / PROXIMITY_RANGE,
            (self._field(obs, "others_rel_vel") / np.tile(2.0 * self.v_ref, m)),
        ]
        if self.K:
            shift = self._box_vel * t[:, None, None]  # (B, K, d); boxes (1 or B, K, d)
            blo, bhi = (
                (self._box_lo + shift)[:, None],
                (self._box_hi + shift)[:, None],
            )  # (B, 1, K, d)
            on_at, off_at = self._box_on[..., 0], self._box_on[..., 1]  # (1 or B, K)
            on = ((on_at <= t[:, None]) & (t[:, None] <= off_at))[:, None, :, None]
            p = pos[:, :, None]  # (B, M, 1, d)
            nearest = np.where(on, np.clip(p, blo, bhi) - p, 0.0)
            norm = np.linalg.norm(nearest, axis=-1, keepdims=True) / OBSTACLE_SCALE
            parts.append(
                (nearest / OBSTACLE_SCALE / np.maximum(norm, 1.0)).reshape(B, self.M, self.K * d)
            )
        else:
            parts.append(np.zeros((B, self.M, 0)))
        parts.append(self._field(obs, "obstacle_clearance") / OBSTACLE_SCALE)
        out = np.concatenate(parts, axis=-1)
        return np.clip(np.nan_to_num(out), -1.0, 1.0).astype(np.float32)
