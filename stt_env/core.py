"""The batch-first core: B copies of a scenario as arrays, stepped together.

``scenario -> DynamicsSpec -> state arrays (B, M, ...) -> integrator.step -> scoring``. The
core owns the state, the per-env generators' use (reset positions, disturbances), action
validation, observations and spaces; it returns :class:`~stt_env.scoring.StepScore` arrays.
:class:`~stt_env.vector.STTVectorEnv` is its array view and
:class:`~stt_env.environment.STTParallelEnv` its B = 1 PettingZoo view. Env b's results
depend only on its own generator and actions, never on B or on the other envs.
"""

from __future__ import annotations

import math

import numpy as np

from .dynamics import get_dynamics, make_disturbance
from .kernels.actions import clip_actions
from .kernels.observe import FIELDS as OBS_FIELDS
from .kernels.observe import observe_envs
from .options import EnvOptions
from .scenarios import steps_to
from .scoring import REWARDS, EpisodeStats, Scorer, StepScore
from .stl.monitor import SpecMonitor
from .synthesis.reference import stored_tubes
from .tubes import TubeSet

__all__ = ["BatchCore"]


class BatchCore:
    """``num_envs`` envs of ``scenario`` with ``options`` (an :class:`EnvOptions`).

    Attributes
    ----------
    positions, velocities : ndarray, shape (B, M, dim)
        Centres (m) and world-frame velocities (m/s).
    headings : ndarray, shape (B, M), or None
        Headings (rad) for models with one.
    steps : ndarray of int, shape (B,)
        Steps taken in each env's episode; ``t = steps * dt`` (s).
    layout : dict of str to slice
        Observation field -> slice of the last axis of :meth:`observe`.
    """

    def __init__(self, scenario, num_envs: int, options: EnvOptions) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.scenario = scenario
        self.options = options
        self.spec = get_dynamics(scenario.dynamics)
        self.num_envs = B = int(num_envs)
        self.n_agents = M = len(scenario.agents)
        self.dim = scenario.dim
        self.dt = scenario.dt
        self.horizon_steps = scenario.horizon_steps
        self.stay_time = scenario.stay_time if options.stay_time is None else options.stay_time
        end = steps_to(scenario.horizon + self.stay_time, scenario.dt)
        self.task_steps = max(end, self.horizon_steps)
        self.max_cycles = options.max_cycles or self.task_steps
        self.tubes = self._load_tubes(options.tubes)
        order = list(self.tubes)
        self._tube_rows = np.array([order.index(a) for a in scenario.agent_names])
        self.dynamics = self.spec.make(scenario, B, options.substeps, broadphase=options.broadphase)
        self.disturbance = make_disturbance(
            options.disturbance, scenario.disturbance, B, M, self.spec.disturbance_dim
        )
        self.scorer = Scorer(scenario, self.horizon_steps, self.task_steps, self.dynamics.geometry)
        self.stats = EpisodeStats.zeros(B, M)
        self.monitor = SpecMonitor(scenario, B, scenario.horizon + self.stay_time)
        self.steps = np.zeros(B, dtype=np.int64)
        self._rngs: list = [None] * B
        a = scenario.agents
        m = options.init_margin
        self._start_lo = np.array([s.start.lo_array + m * s.start.half_size for s in a])
        self._start_hi = np.array([s.start.hi_array - m * s.start.half_size for s in a])
        self._diag = float(np.linalg.norm(scenario.arena.size))
        self._build_spaces()
        K = len(scenario.obstacles)
        self._tube_lo = np.zeros((B, M, self.dim))
        self._tube_hi = np.zeros((B, M, self.dim))
        self._clearance = np.zeros((B, M, K))
        self._active = np.zeros((B, K), bool)
        self._all_ids = np.arange(B, dtype=np.int64)
        # the tubes at every step time of an episode (and one past): a step looks its row up
        # (the same values as tube_bounds, which evaluates each time on its own)
        k = np.arange(min(max(self.max_cycles, self.task_steps) + 2, 100_000))
        table_lo, table_hi = self.tube_bounds(k * self.dt)
        # (steps, 2, M, dim)
        self._tube_table = np.ascontiguousarray(np.stack([table_lo, table_hi], axis=1))

    # -- construction -----------------------------------------------------------------
    def _load_tubes(self, tubes) -> TubeSet:
        sc = self.scenario
        if tubes is None:
            tubes = stored_tubes(sc)  # shipped or cached; NoTubesError naming how to get them
        if not isinstance(tubes, TubeSet):
            raise TypeError(f"tubes must be a TubeSet, got {type(tubes).__name__}")
        missing = [a for a in sc.agent_names if a not in tubes]
        if missing:
            raise KeyError(f"tubes have no tube for agent(s) {missing}; they cover {list(tubes)}")
        if tubes.dim != sc.dim:
            raise ValueError(f"tubes are {tubes.dim}-D but scenario {sc.name!r} is {sc.dim}-D")
        if not math.isclose(tubes.horizon, sc.horizon, rel_tol=1e-9):
            raise ValueError(
                f"tubes have horizon {tubes.horizon} s but scenario {sc.name!r} has "
                f"t_c={sc.horizon} s"
            )
        return tubes

    def _build_spaces(self) -> None:
        sc, spec = self.scenario, self.spec
        dim, M, K = sc.dim, self.n_agents, len(sc.obstacles)
        lo, hi, size = sc.arena.lo_array, sc.arena.hi_array, sc.arena.size
        vmax = spec.velocity_bound(sc)
        t_max = max(1.0, self.max_cycles * self.dt / sc.horizon)
        state = spec.state_bounds(sc)  # the model's observed state fields (heading, velocity, ...)
        fields: list[tuple[str, np.ndarray, np.ndarray]] = [("position", lo, hi), *state]
        fields += [
            ("target_center", lo, hi),
            ("target_half_size", np.zeros(dim), size / 2),
            ("time", np.zeros(1), np.array([t_max])),
            ("others_rel_pos", np.tile(-size, M - 1), np.tile(size, M - 1)),
            ("others_rel_vel", np.tile(-2 * vmax, M - 1), np.tile(2 * vmax, M - 1)),
            ("obstacle_clearance", np.full(K, -self._diag), np.full(K, self._diag)),
        ]
        if self.monitor.has_spec:  # the active goal of STL agents (stt_env.stl.monitor)
            fields += [
                ("goal_center", lo, hi),
                ("goal_half_size", np.zeros(dim), size / 2),
                ("goal_window", np.zeros(2), np.full(2, t_max)),
            ]
        if self.options.obs_tube:
            tubes = [self.tubes[a] for a in sc.agent_names]
            tlo = np.minimum(lo, min(min(t.lower.min(), t.upper.min()) for t in tubes))
            thi = np.maximum(hi, max(max(t.lower.max(), t.upper.max()) for t in tubes))
            fields += [("tube_lower", tlo, thi), ("tube_upper", tlo, thi)]
        if self.options.obs_obstacles:
            vbox = max((float(np.max(np.abs(o.velocity))) for o in sc.obstacles), default=0.0)
            fields += [
                ("obstacle_vector", np.tile(-size, K), np.tile(size, K)),
                ("obstacle_velocity", np.full(K * dim, -vbox), np.full(K * dim, vbox)),
            ]
        layout, start = {}, 0
        for name, a, _ in fields:
            layout[name] = slice(start, start + len(a))
            start += len(a)
        self.layout = layout
        for name, a, b in fields:  # finite float32 bounds, as Gymnasium spaces need
            with np.errstate(over="ignore"):
                finite = (
                    np.isfinite(np.asarray(a, np.float32)).all()
                    and np.isfinite(np.asarray(b, np.float32)).all()
                )
            if not finite:
                raise ValueError(
                    f"scenario {sc.name!r}: the bound of observation field {name!r} "
                    f"({np.max(np.abs(b)):.3g}) "
                    "overflows float32; use smaller arena sizes or obstacle velocities"
                )
        self.obs_low = np.concatenate([f[1] for f in fields]).astype(np.float32)
        self.obs_high = np.concatenate([f[2] for f in fields]).astype(np.float32)
        self.act_high = spec.action_bound
        self.act_low = -self.act_high
        per_lo = [lo] + [f[1] for f in state]
        per_hi = [hi] + [f[2] for f in state]
        self.state_low = np.concatenate([np.concatenate(per_lo)] * M + [np.zeros(1)]).astype(
            np.float32
        )
        self.state_high = np.concatenate([np.concatenate(per_hi)] * M + [np.array([t_max])]).astype(
            np.float32
        )
        tmpl = np.zeros((M, len(self.obs_low)), dtype=np.float32)
        tmpl[:, layout["target_center"]] = self.scorer.target_center
        tmpl[:, layout["target_half_size"]] = (self.scorer.target_hi - self.scorer.target_lo) / 2
        self._obs_template = tmpl
        starts = [layout[f].start if f in layout else -1 for f in OBS_FIELDS]
        self._obs_offsets = np.array(starts, dtype=np.int64)
        if not (self.options.obs_obstacles and K):
            self._obs_offsets[OBS_FIELDS.index("obstacle_vector")] = -1
        # the model's state fields besides those the observation kernel computes (e.g. turn_rate)
        self._extra_fields = [f for f, _, _ in state if f not in OBS_FIELDS]
        self._no_headings = np.zeros((self.num_envs, M))

    # -- state ------------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        return self.dynamics.positions

    @property
    def velocities(self) -> np.ndarray:
        return self.dynamics.velocities

    @property
    def headings(self) -> np.ndarray | None:
        return getattr(self.dynamics, "headings", None)

    @property
    def t(self) -> np.ndarray:
        """Each env's time (s), (B,)."""
        return self.steps * self.dt

    def rng(self, b: int):
        """The generator env ``b`` draws from (None before its first reset)."""
        return self._rngs[b]

    def reset(self, env_ids, rngs) -> StepScore:
        """Start new episodes in envs ``env_ids`` (n,), env ``env_ids[i]`` drawing from ``rngs[i]``.

        Returns the score of the initial states (n envs).
        """
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        M = self.n_agents
        pos = np.empty((env_ids.size, M, self.dim))
        for i, (b, rng) in enumerate(zip(env_ids.tolist(), rngs)):
            self._rngs[b] = rng
            pos[i] = rng.uniform(self._start_lo, self._start_hi)
        # the model draws the rest of its initial state (e.g. headings) from each env's generator
        self.dynamics.reset_episode(env_ids, pos, rngs, self.options.heading_noise)
        self.disturbance.reset(env_ids, rngs)
        self.steps[env_ids] = 0
        self.stats.clear(env_ids)
        self.monitor.reset(env_ids)
        self.stats.distance[env_ids] = self.stats.initial_distance[env_ids] = self.scorer.distance(
            pos
        )
        none = np.zeros((env_ids.size, M), dtype=np.int64)
        return self._score(env_ids, pos, none, none - 1, np.zeros((env_ids.size, M)), first=True)

    def check_actions(self, actions, names=None) -> np.ndarray:
        """``actions`` as a float array (B, M, act_dim); ``ValueError`` naming the first bad entry.

        Only real numbers are accepted (no bool, complex, string or object arrays) and only
        finite ones. ``names`` (agent names) makes messages name the agent.
        """
        B, M, A = self.num_envs, self.n_agents, self.spec.action_dim
        try:
            arr = np.asarray(actions)
        except (ValueError, TypeError):  # ragged nesting
            raise ValueError(
                f"actions must be an array of real numbers of shape {(B, M, A)}, got a ragged "
                f"{type(actions).__name__}"
            ) from None
        if arr.dtype.kind not in "fiu":
            raise ValueError(
                f"actions must be real numbers, got an array of dtype {arr.dtype} "
                f"({arr.dtype.kind!r})"
            )
        if arr.shape != (B, M, A):
            raise ValueError(
                f"actions must have shape (num_envs, agents, action_dim) = {(B, M, A)}, got "
                f"{arr.shape}"
            )
        arr = arr.astype(float)
        if not np.isfinite(arr).all():
            finite = np.isfinite(arr).all(axis=-1)
            b, j = (int(x) for x in np.argwhere(~finite)[0])
            who = f"agent {names[j]!r}" if names is not None else f"agent {j}"
            where = f" in env {b}" if B > 1 else ""
            raise ValueError(f"action for {who}{where} is not finite: {arr[b, j].tolist()}")
        return arr

    def step(self, actions: np.ndarray) -> StepScore:
        """Advance every env by ``dt`` with checked ``actions`` (B, M, act_dim); returns the step's
        score."""
        a, effort = clip_actions(
            np.ascontiguousarray(actions, dtype=float), self.act_low, self.act_high, self.dt
        )
        t0 = self.t
        w = self.disturbance.sample(t0)
        code, partner = self.dynamics.step(a, w, t0, self.dt)
        self.steps += 1
        return self._score(slice(None), self.positions, code, partner, effort)

    def tube_bounds(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's tube at each time ``t`` (n,) (s), held after t_c: lower, upper (n, M,
        dim)."""
        return self.tubes.bounds_grid(t, self._tube_rows)

    def reward(self, score: StepScore) -> np.ndarray:
        """The step's rewards (S, M) under the ``reward`` option
        (:data:`stt_env.scoring.REWARDS`)."""
        return REWARDS[self.options.reward](score, self.task_steps)

    def episode_end(self) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated), each (B,): an episode ends after ``max_cycles`` steps, as a
        termination when the task's time t_c + stay is over by then (time is observed, so that
        end is part of the task), as a truncation when ``max_cycles`` cut it short."""
        over = self.steps >= self.max_cycles
        done = self.steps >= self.task_steps
        return over & done, over & ~done

    def episode_end_of(self, b: int) -> tuple[bool, bool]:
        """:meth:`episode_end` of env ``b`` alone, as Python bools."""
        n = int(self.steps[b])
        over, done = n >= self.max_cycles, n >= self.task_steps
        return over and done, over and not done

    def _score(self, env_ids, pos, code, partner, effort, first: bool = False) -> StepScore:
        """Score envs ``env_ids`` (indices, or a slice for all) whose centres are ``pos`` (n, M,
        dim); caches what observations need."""
        steps = self.steps[env_ids]
        t = steps * self.dt
        if steps.size and steps.max() < len(self._tube_table):
            rows = self._tube_table[steps]  # (n, 2, M, dim)
            lo, hi = rows[:, 0], rows[:, 1]
        else:
            lo, hi = self.tube_bounds(t)
        # the kernel writes the monitor's T-RAS part (scoring.MONITOR_ROWS), the monitor its clauses
        score = self.scorer.score(
            env_ids,
            self.stats,
            pos,
            t,
            steps,
            lo,
            hi,
            code,
            partner,
            effort,
            first=first,
            tras=self.monitor.tras_args(),
        )
        if self.monitor.has_spec:  # the clauses, and progress towards the active goal
            score.progress[...], score.initial_distance[...] = self.monitor.update(
                env_ids, pos, t, score.spec_robustness, score.spec_satisfied
            )
        self._tube_lo[env_ids], self._tube_hi[env_ids] = lo, hi
        self._clearance[env_ids], self._active[env_ids] = score.clearance, score.active
        return score

    # -- observations -----------------------------------------------------------------
    def observe(self, env_ids=None) -> np.ndarray:
        """Observations of envs ``env_ids`` (default all): float32 (n, M, obs_dim), clipped to the
        space."""
        if env_ids is None:
            ids = self._all_ids
        else:
            ids = np.ascontiguousarray(env_ids, dtype=np.int64).reshape(-1)
        obs = np.empty((ids.size,) + self._obs_template.shape, dtype=np.float32)
        g = self.scorer.geometry
        headings = self.headings if "heading" in self.layout else self._no_headings
        observe_envs(
            ids,
            self.positions,
            self.velocities,
            headings,
            self.steps,
            self.dt,
            self.scenario.horizon,
            self._obs_template,
            self._obs_offsets,
            self._clearance,
            self._active,
            self._diag,
            self._tube_lo,
            self._tube_hi,
            g.box_lo,
            g.box_hi,
            g.box_vel,
            g.box_on,
            g.box_off,
            g.any_moving,
            self.obs_low,
            self.obs_high,
            obs,
        )
        if self._extra_fields:  # the model's observed fields the kernel does not write
            values = self.dynamics.observed(ids)
            for name in self._extra_fields:
                part = self.layout[name]
                np.clip(values[name], self.obs_low[part], self.obs_high[part], out=obs[..., part])
        if "goal_center" in self.layout:  # the active goal of STL agents (stt_env.stl.monitor)
            mon, lay = self.monitor, self.layout
            goal = {
                "goal_center": (mon.goal_lo[ids] + mon.goal_hi[ids]) / 2,
                "goal_half_size": (mon.goal_hi[ids] - mon.goal_lo[ids]) / 2,
                "goal_window": mon.goal_window[ids] / self.scenario.horizon,
            }
            for name, value in goal.items():
                part = lay[name]
                np.clip(value, self.obs_low[part], self.obs_high[part], out=obs[..., part])
        return obs

    def state(self, b: int = 0) -> np.ndarray:
        """Global state of env ``b``, float32: per agent [position, the model's state fields], then
        t / t_c."""
        extra = self.dynamics.observed(np.array([b]))
        parts = [self.positions[b]]
        parts += [
            self.velocities[b] if f == "velocity" else extra[f][0] for f in self.spec.state_fields
        ]
        per = np.concatenate(parts, axis=1).ravel()
        out = np.concatenate([per, [self.steps[b] * self.dt / self.scenario.horizon]]).astype(
            np.float32
        )
        return np.clip(out, self.state_low, self.state_high)
