"""The batch-first core: B copies of a scenario as arrays, stepped together.

``scenario -> DynamicsSpec -> state arrays (B, M, ...) -> integrator.step -> scoring``. The
core owns the state, the per-env generators' use (reset positions, disturbances), action
validation, observations and spaces; it returns :class:`~stt_env.scoring.StepScore` arrays.
:class:`~stt_env.vector.STTVectorEnv` is its array view and
:class:`~stt_env.environment.STTParallelEnv` its B = 1 PettingZoo view. Env b's results
depend only on its own generator and actions, never on B or on the other envs.

Per-env tasks (``per_env_tasks=True``, e.g. a task bank): every env has its own task slot
holding what differs between tasks of one template (start and target boxes, unsafe boxes
and their motion, tubes, the observation's constant fields); :meth:`BatchCore.set_tasks`
fills slots, checking each task against the template (same agents, arena, radius, dt,
horizon, stay, disturbance, box count and spaces). The single-scenario core is the special
case of one slot shared by every env; the kernels index both alike, so env b of a per-env
core steps bit for bit as a single-scenario core of its task.
"""

from __future__ import annotations

import math

import numpy as np

from . import bernstein
from .dynamics import get_dynamics, make_disturbance
from .kernels.actions import clip_actions
from .kernels.episodes import episode_ends
from .kernels.observe import FIELDS as OBS_FIELDS
from .kernels.observe import observe_envs
from .options import EnvOptions
from .scenarios import steps_to
from .scoring import REWARDS, EpisodeStats, Scorer, StepScore
from .stl.monitor import SpecMonitor
from .synthesis.reference import stored_tubes
from .tubes import TubeSet, tube_rows

__all__ = ["BatchCore", "PREPARED_TASKS"]

#: Action dtypes the step kernels take as they are (others are converted to float64).
_KERNEL_FLOATS = (np.dtype(np.float32), np.dtype(np.float64))

_F32, _F64 = _KERNEL_FLOATS

#: Tasks whose check and small per-slot parts (starts, template) a per-env core keeps.
PREPARED_TASKS = 10_000


class BatchCore:
    """``num_envs`` envs of ``scenario`` with ``options`` (an :class:`EnvOptions`); with
    ``per_env_tasks``, ``scenario`` and its tubes are the template every env starts with
    (see the module docstring and :meth:`set_tasks`).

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

    def __init__(
        self, scenario, num_envs: int, options: EnvOptions, per_env_tasks: bool = False
    ) -> None:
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
        self._tube_rows = tube_rows(self.tubes, scenario.agent_names)
        self.dynamics = self.spec.make(scenario, B, options.substeps, broadphase=options.broadphase)
        self.disturbance = make_disturbance(
            options.disturbance, scenario.disturbance, B, M, self.spec.disturbance_dim, True
        )  # w is consumed within the step: one array for every sample
        self._reward = REWARDS[options.reward]
        self.scorer = Scorer(scenario, self.horizon_steps, self.task_steps, self.dynamics.geometry)
        self.stats = EpisodeStats.zeros(B, M)
        self.monitor = SpecMonitor(scenario, B, scenario.horizon + self.stay_time)
        self._tras_args = self.monitor.tras_args()  # its state array, updated in place, and window
        self.steps = np.zeros(B, dtype=np.int64)
        self._max_steps = 0  # steps.max(), kept as steps advance and envs reset
        self._rngs: list = [None] * B
        self._start_lo, self._start_hi = self._starts(scenario)
        self._diag = float(np.linalg.norm(scenario.arena.size))
        self._build_spaces()
        K = len(scenario.obstacles)
        self._tubes = np.zeros((B, 2, M, self.dim))  # each env's tube at its t: lower, upper
        self._clearance = np.zeros((B, M, K))
        self._active = np.zeros((B, K), bool)
        self._all_ids = np.arange(B, dtype=np.int64)
        self._action_shape = (B, M, self.spec.action_dim)
        # the step's clipped actions (B, M, act_dim) and effort (B, M)
        self._step_buffers = (np.empty(self._action_shape), np.empty((B, M)))
        self._t0 = np.empty(B)  # the step's start times (s), consumed within the step
        # the tubes at every step time of an episode (and one past): a step looks its row up
        # (the same values as tube_bounds, which evaluates each time on its own)
        self._table_times = np.arange(min(max(self.max_cycles, self.task_steps) + 2, 100_000))
        self._table_times = self._table_times * self.dt  # = steps * dt, bit for bit
        # per task slot (T = 1, or B with per-env tasks): starts (T, 2, M, dim), tube tables
        # (T, steps, 2, M, dim), the observation's constant fields (T, M, obs_dim)
        self.per_env_tasks = bool(per_env_tasks)
        self._slot_starts = np.stack([self._start_lo, self._start_hi])[None]
        self._tube_tables = self._tube_table_of(self.tubes, self._tube_rows)[None]
        self._tube_table = self._tube_tables[0]
        self._obs_templates = self._obs_template[None]
        self._slot_tasks = [(scenario, self.tubes, self._tube_rows)]
        self._prepared: dict = {}  # per-env tasks: checked tasks' small per-slot parts
        if self.per_env_tasks:
            self._per_env()

    # -- construction -----------------------------------------------------------------
    def _starts(self, scenario) -> tuple[np.ndarray, np.ndarray]:
        """The start boxes shrunk by ``init_margin``: lower and upper corners (M, dim)."""
        a, m = scenario.agents, self.options.init_margin
        lo = np.array([s.start.lo_array + m * s.start.half_size for s in a])
        hi = np.array([s.start.hi_array - m * s.start.half_size for s in a])
        return lo, hi

    def _tube_table_of(self, tubes: TubeSet, rows: np.ndarray) -> np.ndarray:
        """The tubes at every step time of an episode: (steps, 2, M, dim)."""
        table_lo, table_hi = tubes.bounds_grid(self._table_times, rows)
        return np.ascontiguousarray(np.stack([table_lo, table_hi], axis=1))

    def _per_env(self) -> None:
        """One task slot per env, all holding the template (env b plays slot b)."""
        if self.monitor.has_spec:
            raise ValueError(
                f"scenario {self.scenario.name!r} has STL specs; per-env tasks take T-RAS "
                "tasks only"
            )
        B = self.num_envs
        self.dynamics.per_env_tasks()  # ValueError where the model cannot (e.g. rigid)
        self.scorer.per_env(B)
        self._slot_starts = np.repeat(self._slot_starts, B, axis=0)
        self._tube_tables = np.repeat(self._tube_tables, B, axis=0)
        self._obs_templates = np.repeat(self._obs_templates, B, axis=0)
        self._slot_tasks = self._slot_tasks * B

    def check_task(self, scenario, tubes: TubeSet) -> None:
        """``ValueError`` (``TypeError``, ``KeyError``) naming what differs unless ``scenario``
        with ``tubes`` can replace the template in a slot (:meth:`set_tasks`)."""
        sc, t = self.scenario, scenario
        name = getattr(t, "name", type(t).__name__)
        for key in (
            "dynamics",
            "arena",
            "dt",
            "horizon",
            "stay_time",
            "agent_radius",
            "disturbance",
            "agent_names",
        ):
            if getattr(t, key, None) != getattr(sc, key):
                raise ValueError(
                    f"task {name!r} has {key}={getattr(t, key, None)!r}, but the envs' tasks "
                    f"have {key}={getattr(sc, key)!r}"
                )
        if len(t.obstacles) != len(sc.obstacles):
            raise ValueError(
                f"task {name!r} has {len(t.obstacles)} unsafe boxes, but the envs' tasks have "
                f"{len(sc.obstacles)}"
            )
        if any(a.spec for a in t.agents):
            raise ValueError(f"task {name!r} has STL specs; per-env tasks take T-RAS tasks only")
        self._check_tubes(t, tubes)
        low, high = self._space_bounds(t, tubes)
        if not (np.array_equal(low, self.obs_low) and np.array_equal(high, self.obs_high)):
            bad = np.flatnonzero((low != self.obs_low) | (high != self.obs_high))[0]
            field = next(f for f, s in self.layout.items() if s.start <= bad < s.stop)
            raise ValueError(
                f"task {name!r} has another observation space than the envs' tasks: field "
                f"{field!r} is bounded by [{low[bad]:g}, {high[bad]:g}], not "
                f"[{self.obs_low[bad]:g}, {self.obs_high[bad]:g}]"
            )

    def set_tasks(self, env_ids, tasks) -> None:
        """Envs ``env_ids`` (n,) play ``tasks[i] = (scenario, tubes)`` from their next
        :meth:`reset` (per-env cores only). Every task is checked first (:meth:`check_task`):
        on an error nothing changes."""
        if not self.per_env_tasks:
            raise RuntimeError("set_tasks needs a core built with per_env_tasks=True")
        env_ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        tasks = list(tasks)
        if len(tasks) != env_ids.size:
            raise ValueError(f"set_tasks got {env_ids.size} env ids but {len(tasks)} tasks")
        prepared = [self._prepare(sc, tubes) for sc, tubes in tasks]
        tables = self._tube_tables_of([(p[1], p[2]) for p in prepared])
        scenarios = [sc for sc, _ in tasks]
        self.dynamics.set_tasks(env_ids, scenarios)
        self.scorer.set_tasks(env_ids, scenarios)
        slots = self.dynamics.geometry.slots
        for b, (sc, tubes, rows, starts, template), table in zip(
            env_ids.tolist(), prepared, tables
        ):
            k = slots[b]
            self._slot_starts[k] = starts
            self._tube_tables[k] = table
            self._obs_templates[k] = template
            self._slot_tasks[k] = (sc, tubes, rows)

    def _prepare(self, sc, tubes) -> tuple:
        """(sc, tubes, tube rows, starts, observation template) of a checked task; kept for the
        last :data:`PREPARED_TASKS` tasks (a bank hands out the same objects again)."""
        key = (id(sc), id(tubes))
        hit = self._prepared.get(key)
        if hit is not None and hit[0] is sc and hit[1] is tubes:
            return hit
        self.check_task(sc, tubes)
        rows = tube_rows(tubes, sc.agent_names)
        entry = (sc, tubes, rows, np.stack(self._starts(sc)), self._template(sc))
        if len(self._prepared) >= PREPARED_TASKS:
            self._prepared.pop(next(iter(self._prepared)))
        self._prepared[key] = entry
        return entry

    def _tube_tables_of(self, items: list) -> np.ndarray:
        """:meth:`_tube_table_of` of every (tubes, rows) of ``items``: (n, steps, 2, M, dim),
        evaluated together (elementwise, so each equals its own table bit for bit)."""
        # (M, 2, dim, n + 1) each
        coeffs = [tubes.stacked_coefficients()[0][rows] for tubes, rows in items]
        if len({(c.shape, tubes.horizon) for c, (tubes, _) in zip(coeffs, items)}) > 1:
            return np.stack([self._tube_table_of(tubes, rows) for tubes, rows in items])
        c = np.stack(coeffs)  # (n, M, 2, dim, deg + 1)
        s = np.clip(self._table_times / items[0][0].horizon, 0.0, 1.0)
        v = bernstein.values(c.reshape(-1, 1, c.shape[-1]), s)  # (n M 2 dim, steps)
        return v.reshape(c.shape[:-1] + (s.size,)).transpose(0, 4, 2, 1, 3)

    def task_of(self, b: int) -> tuple:
        """Env ``b``'s task: (scenario, tubes)."""
        sc, tubes, _ = self._slot_tasks[self._slot(b)]
        return sc, tubes

    def _slot(self, b: int) -> int:
        return int(self.dynamics.geometry.slots[b]) if self.per_env_tasks else 0

    def _load_tubes(self, tubes) -> TubeSet:
        sc = self.scenario
        if tubes is None:
            tubes = stored_tubes(sc)  # shipped or cached; NoTubesError naming how to get them
        self._check_tubes(sc, tubes)
        return tubes

    @staticmethod
    def _check_tubes(sc, tubes) -> None:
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

    def _space_bounds(self, sc, tubes) -> tuple[np.ndarray, np.ndarray]:
        """The observation bounds (obs_dim,) of task ``sc`` with ``tubes``, float32."""
        fields = self._space_fields(sc, tubes)
        low = np.concatenate([f[1] for f in fields]).astype(np.float32)
        return low, np.concatenate([f[2] for f in fields]).astype(np.float32)

    def _space_fields(self, sc, tubes) -> list:
        """(name, low, high) of every observation field of task ``sc`` with ``tubes``."""
        spec = self.spec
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
            per = [tubes[a] for a in sc.agent_names]
            tlo = np.minimum(lo, min(min(t.lower.min(), t.upper.min()) for t in per))
            thi = np.maximum(hi, max(max(t.lower.max(), t.upper.max()) for t in per))
            fields += [("tube_lower", tlo, thi), ("tube_upper", tlo, thi)]
        if self.options.obs_obstacles:
            vbox = max((float(np.max(np.abs(o.velocity))) for o in sc.obstacles), default=0.0)
            fields += [
                ("obstacle_vector", np.tile(-size, K), np.tile(size, K)),
                ("obstacle_velocity", np.full(K * dim, -vbox), np.full(K * dim, vbox)),
            ]
        return fields

    def _build_spaces(self) -> None:
        sc, spec = self.scenario, self.spec
        M, K = self.n_agents, len(sc.obstacles)
        lo, hi = sc.arena.lo_array, sc.arena.hi_array
        t_max = max(1.0, self.max_cycles * self.dt / sc.horizon)
        state = spec.state_bounds(sc)  # the model's observed state fields (heading, velocity, ...)
        fields = self._space_fields(sc, self.tubes)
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
        self._obs_template = self._template(sc)
        starts = [layout[f].start if f in layout else -1 for f in OBS_FIELDS]
        self._obs_offsets = np.array(starts, dtype=np.int64)
        # the observation kernel's last arguments: the bounds once per agent (2, M * obs_dim),
        # scratch for an env's rows, for its boxes at its time and for the headings' sin, cos
        bounds = np.stack([np.tile(self.obs_low, M), np.tile(self.obs_high, M)])
        rows, boxes = np.empty((M, start)), np.empty((K, 4, self.dim))
        heads = np.empty((2, self.num_envs * M), np.float32)
        self._obs_kernel_args = (bounds, rows, boxes, heads)
        if not (self.options.obs_obstacles and K):
            self._obs_offsets[OBS_FIELDS.index("obstacle_vector")] = -1
        # the model's state fields besides those the observation kernel computes (e.g. turn_rate)
        self._extra_fields = [f for f, _, _ in state if f not in OBS_FIELDS]
        self._no_headings = np.zeros((self.num_envs, M))
        self._observes_heading = "heading" in layout

    def _template(self, sc) -> np.ndarray:
        """The constant fields of task ``sc``'s observations (its targets): (M, obs_dim),
        float32, zero elsewhere."""
        layout = self.layout
        lo, hi = sc.target_corners
        tmpl = np.zeros((self.n_agents, len(self.obs_low)), dtype=np.float32)
        tmpl[:, layout["target_center"]] = (lo + hi) / 2
        tmpl[:, layout["target_half_size"]] = (hi - lo) / 2
        return tmpl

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

    def rngs_of(self, env_ids) -> list:
        """:meth:`rng` of every env of ``env_ids`` (n,), a list."""
        held = self._rngs
        return [held[b] for b in np.asarray(env_ids, dtype=np.int64).reshape(-1).tolist()]

    def reset(self, env_ids, rngs) -> StepScore:
        """Start new episodes in envs ``env_ids`` (n,), env ``env_ids[i]`` drawing from ``rngs[i]``.

        Returns the score of the initial states (n envs).
        """
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        rngs = list(rngs)
        # before any env changes: the kernels draw through Generators only
        if not all(issubclass(kind, np.random.Generator) for kind in set(map(type, rngs))):
            bad = next(r for r in rngs if not isinstance(r, np.random.Generator))
            raise TypeError(f"each env needs a numpy.random.Generator, got {type(bad).__name__}")
        M = self.n_agents
        # rng.uniform(lo, hi) by numpy's formula, lo + (hi - lo) * rng.random(): the same
        # numbers, each env's drawn from its generator in env order, the formula for all at once
        u = np.empty((env_ids.size, M, self.dim))
        for i, (b, rng) in enumerate(zip(env_ids.tolist(), rngs)):
            self._rngs[b] = rng
            rng.random(out=u[i])
        if self.per_env_tasks:
            lo, hi = np.moveaxis(self._slot_starts[self.dynamics.geometry.slots[env_ids]], 1, 0)
        else:
            lo, hi = self._slot_starts[0]
        pos = lo + (hi - lo) * u
        # the model draws the rest of its initial state (e.g. headings) from each env's generator
        self.dynamics.reset_episode(env_ids, pos, rngs, self.options.heading_noise)
        self.disturbance.reset(env_ids, rngs)
        self.steps[env_ids] = 0
        self._max_steps = int(self.steps.max())
        self.stats.clear(env_ids)
        self.monitor.reset(env_ids)
        self.stats.distance[env_ids] = self.stats.initial_distance[env_ids] = self.scorer.distance(
            pos, env_ids
        )
        none = np.zeros((env_ids.size, M), dtype=np.int8)  # the dynamics' contact dtypes
        partner = np.full((env_ids.size, M), -1, dtype=np.int16)
        return self._score(env_ids, pos, none, partner, np.zeros((env_ids.size, M)), first=True)

    def action_array(self, actions) -> np.ndarray:
        """``actions`` as a C-contiguous float array (B, M, act_dim) (float32 and float64 kept,
        possibly the caller's array; integers as float64), its values not yet checked;
        ``ValueError`` for anything but real numbers of that shape."""
        if (  # the common case: already a kernel array (any other ndarray subclass is checked)
            type(actions) is np.ndarray
            and actions.shape == self._action_shape
            and (actions.dtype is _F32 or actions.dtype is _F64)
            and actions.flags.c_contiguous
        ):
            return actions
        B, M, A = self._action_shape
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
        if arr.dtype not in _KERNEL_FLOATS:
            arr = arr.astype(float)
        return np.ascontiguousarray(arr)

    def check_actions(self, actions, names=None) -> np.ndarray:
        """:meth:`action_array`, checked finite; ``ValueError`` naming the first bad entry.

        Only real numbers are accepted (no bool, complex, string or object arrays) and only
        finite ones. ``names`` (agent names) makes messages name the agent.
        """
        arr = self.action_array(actions)
        if not np.isfinite(arr).all():
            finite = np.isfinite(arr).all(axis=-1)
            raise self._nonfinite(arr, int(np.flatnonzero(~finite)[0]), names)
        return arr

    def _nonfinite(self, actions, flat: int, names) -> ValueError:
        """The error for agent ``flat`` (``b * M + j``) of ``actions`` (B, M, act_dim) having a
        non-finite entry."""
        b, j = divmod(flat, self.n_agents)
        who = f"agent {names[j]!r}" if names is not None else f"agent {j}"
        where = f" in env {b}" if self.num_envs > 1 else ""
        return ValueError(f"action for {who}{where} is not finite: {actions[b, j].tolist()}")

    def step(self, actions: np.ndarray, names=None) -> StepScore:
        """Advance every env by ``dt`` with ``actions`` (B, M, act_dim) as :meth:`action_array`
        returns them; returns the step's score. A NaN or infinite action raises the
        ``ValueError`` of :meth:`check_actions` (``names``: the agents') before any state
        changes: the clip kernel finds it in its pass."""
        a, effort = self._step_buffers  # consumed within the step: one buffer each
        if not actions.flags.c_contiguous:  # (the kernels take C order)
            actions = np.ascontiguousarray(actions)
        bad = clip_actions(actions, self.act_low, self.act_high, self.dt, a, effort)
        if bad >= 0:
            raise self._nonfinite(actions, bad, names)
        t0 = self._times(self.steps, self._t0)
        w = self.disturbance.sample(t0)
        dynamics = self.dynamics
        code, partner = dynamics.step(a, w, t0, self.dt)
        self.steps += 1
        self._max_steps += 1
        return self._score(slice(None), dynamics.positions, code, partner, effort)

    def _times(self, steps: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``steps * dt`` (s), looked up in the table of step times while it reaches (the same
        values, without an int-to-float multiply), into ``out`` if given."""
        if self._max_steps < len(self._table_times):
            return self._table_times.take(steps, out=out, mode="clip")
        return np.multiply(steps, self.dt, out=out)

    def tube_bounds(self, t: np.ndarray, env_ids=None) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's tube at each time ``t`` (n,) (s), held after t_c: lower, upper (n, M,
        dim); with per-env tasks, the tubes of envs ``env_ids`` (n,) (default: env i at t[i])."""
        if not self.per_env_tasks:
            return self.tubes.bounds_grid(t, self._tube_rows)
        t = np.asarray(t, dtype=float).reshape(-1)
        ids = np.arange(t.size) if env_ids is None else np.arange(self.num_envs)[env_ids]
        lo, hi = np.empty((2, t.size, self.n_agents, self.dim))
        for i, b in enumerate(ids.tolist()):
            _, tubes, rows = self._slot_tasks[self._slot(b)]
            lo[i : i + 1], hi[i : i + 1] = tubes.bounds_grid(t[i : i + 1], rows)
        return lo, hi

    def reward(self, score: StepScore) -> np.ndarray:
        """The step's rewards (S, M) under the ``reward`` option
        (:data:`stt_env.scoring.REWARDS`)."""
        return self._reward(score, self.task_steps)

    def agent_episode_ends(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """(terminated, truncated), fresh bool arrays (B, M) (each env's flag repeated over its
        agents), and whether any env ended: an episode ends after ``max_cycles`` steps, as a
        termination when the task's time t_c + stay is over by then (time is observed, so that
        end is part of the task), as a truncation when ``max_cycles`` cut it short."""
        shape = (self.num_envs, self.n_agents)
        terminated, truncated = np.empty(shape, np.bool_), np.empty(shape, np.bool_)
        ended = episode_ends(self.steps, self.max_cycles, self.task_steps, terminated, truncated)
        return terminated, truncated, ended

    def episode_end_of(self, b: int) -> tuple[bool, bool]:
        """:meth:`agent_episode_ends` of env ``b`` alone, as Python bools."""
        n = int(self.steps[b])
        over, done = n >= self.max_cycles, n >= self.task_steps
        return over and done, over and not done

    def _score(self, env_ids, pos, code, partner, effort, first: bool = False) -> StepScore:
        """Score envs ``env_ids`` (indices, or a slice for all) whose centres are ``pos`` (n, M,
        dim); caches what observations need. A step of all envs writes the tube rows, box
        clearances and active boxes into the caches themselves (nothing outside the core holds
        the tube rows; the score's clearance and active are valid until the next step)."""
        every = isinstance(env_ids, slice)  # a step of all envs (a reset passes indices)
        steps = self.steps if every else self.steps[env_ids]
        t = self._times(steps)
        if self._max_steps < len(self._tube_table):
            if self.per_env_tasks:  # (n, 2, M, dim)
                rows = self._tube_tables[self.dynamics.geometry.slots[env_ids], steps]
            elif every:
                rows = self._tube_table.take(steps, axis=0, out=self._tubes, mode="clip")
            else:
                rows = self._tube_table.take(steps, axis=0)  # (n, 2, M, dim)
        else:
            rows = np.ascontiguousarray(np.stack(self.tube_bounds(t, env_ids), axis=1))
        # the kernel writes the monitor's T-RAS part (scoring.MONITOR_ROWS), the monitor its clauses
        ids = self._all_ids if every else np.ascontiguousarray(env_ids, dtype=np.int64)
        score = self.scorer.score_rows(
            ids,
            self.stats,
            np.ascontiguousarray(pos, dtype=float),
            t,
            steps,
            rows,
            code,
            partner,
            effort,
            first,
            self._tras_args,
            (self._clearance, self._active) if every else None,
        )
        if self.monitor.has_spec:  # the clauses, and progress towards the active goal
            score.set_progress(
                *self.monitor.update(env_ids, pos, t, score.spec_robustness, score.spec_satisfied)
            )
        if every:
            self._tubes = rows  # the cache itself, or this step's rows of per-env tables
        else:
            self._tubes[env_ids] = rows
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
        box_lo, box_hi, box_vel, box_on, box_off = g.slot_boxes
        headings = self.dynamics.headings if self._observes_heading else self._no_headings
        observe_envs(
            ids,
            self.positions,
            self.velocities,
            headings,
            self.steps,
            self.dt,
            self.scenario.horizon,
            self._obs_templates,
            self._obs_offsets,
            self._clearance,
            self._active,
            self._diag,
            self._tubes,
            box_lo,
            box_hi,
            box_vel,
            box_on,
            box_off,
            g.slots_any_moving,
            g.slots,
            *self._obs_kernel_args,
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
