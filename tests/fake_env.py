"""A small kinematic stand-in for ``stt_env.parallel_env`` with the shared interface.

Used by the evaluate/baseline tests so they exercise the scoring logic independently of
the real environment: same observation fields, action bounds and ``info`` keys, simple
Euler integration of ``xdot = R(theta) v + w`` (omni) or a double integrator (drone).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from stt_env.scenarios import get_scenario
from stt_env.synthesis import reference_tubes
from stt_env.tubes import Tube, TubeSet


class FakeEnv:
    metadata = {"name": "fake_stt_env"}

    def __init__(self, scenario="omni4", tubes=None, **_options):
        self.scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
        if tubes is None and self.scenario.name in {"omni4", "drone4", "omni4_dynamic"}:
            tubes = reference_tubes(self.scenario)
        elif tubes is None:  # the whole arena as a constant tube
            arena = self.scenario.arena
            tube = Tube(arena.lo_array[:, None], arena.hi_array[:, None], self.scenario.horizon)
            tubes = TubeSet({a: tube for a in self.scenario.agent_names})
        self.tubes = tubes
        self.possible_agents = self.scenario.agent_names
        self.agents = []
        sc = self.scenario
        n, m, k = sc.dim, len(sc.agents), len(sc.obstacles)
        fields = (
            [("position", n)]
            + ([("heading", 2)] if sc.dynamics == "omni" else [])
            + [
                ("velocity", n),
                ("target_center", n),
                ("target_half_size", n),
                ("time", 1),
                ("others_rel_pos", (m - 1) * n),
                ("others_rel_vel", (m - 1) * n),
                ("obstacle_clearance", k),
            ]
        )
        self._layout, start = {}, 0
        for name, size in fields:
            self._layout[name] = slice(start, start + size)
            start += size
        self._obs_size = start
        high = np.array([2.0, 2.0, np.pi] if sc.dynamics == "omni" else [5.0] * 3, dtype=np.float32)
        self._action_space = spaces.Box(-high, high, dtype=np.float32)

    def observation_layout(self, agent):
        return dict(self._layout)

    def action_space(self, agent):
        return self._action_space

    def observation_space(self, agent):
        return spaces.Box(-np.inf, np.inf, (self._obs_size,), np.float32)

    def reset(self, seed=None, options=None):
        self.rng = np.random.default_rng(seed)
        sc = self.scenario
        self.agents = list(self.possible_agents)
        self.t, self.steps = 0.0, 0
        self.pos = np.stack(
            [self.rng.uniform(a.start.lo_array, a.start.hi_array) for a in sc.agents]
        )
        self.vel = np.zeros_like(self.pos)
        self.theta = self.rng.uniform(-np.pi, np.pi, len(sc.agents))
        self.reach = [None] * len(sc.agents)
        self.ep = [
            dict(collisions=0, unsafe_steps=0, effort=0.0, tube_violations=0) for _ in sc.agents
        ]
        return self._obs(), {a: {} for a in self.agents}

    def _obs(self):
        sc, out = self.scenario, {}
        for j, a in enumerate(sc.agents):
            o = np.zeros(self._obs_size, np.float32)
            L = self._layout
            o[L["position"]] = self.pos[j]
            if "heading" in L:
                o[L["heading"]] = [np.sin(self.theta[j]), np.cos(self.theta[j])]
            o[L["velocity"]] = self.vel[j]
            o[L["target_center"]] = a.target.center
            o[L["target_half_size"]] = a.target.half_size
            o[L["time"]] = self.t / sc.horizon
            others = [i for i in range(len(sc.agents)) if i != j]
            o[L["others_rel_pos"]] = (self.pos[others] - self.pos[j]).ravel()
            o[L["others_rel_vel"]] = (self.vel[others] - self.vel[j]).ravel()
            o[L["obstacle_clearance"]] = [
                ob.box_at(self.t).euclidean_distance(self.pos[j]) - sc.agent_radius
                for ob in sc.obstacles
            ]
            out[a.name] = o
        return out

    def step(self, actions):
        sc = self.scenario
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions missing for agents {missing}")
        for j, a in enumerate(self.possible_agents):
            u = np.asarray(actions[a], dtype=float)
            if u.shape != self._action_space.shape or not np.all(np.isfinite(u)):
                raise ValueError(
                    f"action for {a!r} must be finite with shape {self._action_space.shape}, got "
                    f"{u!r}"
                )
            u = np.clip(u, self._action_space.low, self._action_space.high)
            w = self.rng.uniform(-sc.disturbance, sc.disturbance, sc.dim)
            if sc.dynamics == "omni":
                c, s = np.cos(self.theta[j]), np.sin(self.theta[j])
                self.vel[j] = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]]) + w
                self.theta[j] += u[2] * sc.dt
            else:
                self.vel[j] += (u + w) * sc.dt
            self.pos[j] += self.vel[j] * sc.dt
            self.ep[j]["effort"] += float(u @ u) * sc.dt
        self.t += sc.dt
        self.steps += 1
        r = sc.agent_radius
        free = sc.arena.inflated(-r)
        infos, rewards = {}, {}
        for j, a in enumerate(sc.agents):
            d = np.linalg.norm(self.pos - self.pos[j], axis=1)
            d[j] = np.inf
            sep = float(d.min() - 2 * r) if len(d) > 1 else np.inf
            collision = sep < 0
            unsafe = (not free.contains(self.pos[j])) or any(
                ob.is_active(self.t) and ob.box_at(self.t).inflated(r).contains(self.pos[j])
                for ob in sc.obstacles
            )
            lo, hi = self.tubes[a.name].bounds(min(self.t, sc.horizon))
            in_tube = bool(np.all((lo < self.pos[j]) & (self.pos[j] < hi)))
            in_target = bool(a.target.contains(self.pos[j]))
            if in_target and self.reach[j] is None:
                self.reach[j] = self.t
            ep = self.ep[j]
            ep["collisions"] += collision
            ep["unsafe_steps"] += unsafe
            ep["tube_violations"] += not in_tube
            cost = float(collision) + float(unsafe)
            infos[a.name] = dict(
                t=self.t,
                in_tube=in_tube,
                tube_margin=0.0,
                tube_violation=0.0,
                tube_violations=ep["tube_violations"],
                in_target=in_target,
                reached=self.reach[j] is not None,
                reach_time=self.reach[j],
                contact=4 if collision else 0,
                contact_with=-1,
                unsafe=unsafe,
                min_separation=sep,
                cost=cost,
                cost_collision=float(collision),
                cost_unsafe=float(unsafe),
                effort=float(np.sum(np.asarray(actions[a.name], float) ** 2)) * sc.dt,
            )
            rewards[a.name] = -float(np.linalg.norm(a.target.center - self.pos[j])) * sc.dt - cost
        done = self.steps >= sc.horizon_steps
        terms = {a: False for a in self.agents}
        truncs = {a: done for a in self.agents}
        if done:
            self.agents = []
        return self._obs(), rewards, terms, truncs, infos

    def close(self):
        pass


def fake_env(scenario, **options):
    """Module-level factory (picklable for evaluate's worker processes)."""
    return FakeEnv(scenario, **options)
