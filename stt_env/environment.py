"""The PettingZoo parallel environment: scenario -> dynamics -> observations, reward, info.

``stt_env.parallel_env("omni4")`` is a native :class:`pettingzoo.ParallelEnv`;
``stt_env.env(...)`` is its AEC version (``parallel_to_aec``, order-enforcing) and
``stt_env.raw_env(...)`` the AEC version without the order-enforcing wrapper. The built-in
scenarios are registered with PettingZoo's registry as ``stt_env/<name>-v0``
(``pettingzoo.make("parallel", "stt_env/omni4-v0")``).

The env only wires pure parts together: :mod:`stt_env.dynamics` integrates the agents,
the scenario's tubes (``env.tubes``) score them every step, :mod:`stt_env.render` draws.
pymunk is imported when an omni environment is built, matplotlib only when rendering.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv

from .dynamics import DISTURBANCE_MODELS, make_disturbance, make_dynamics
from .dynamics.drone import ACCEL_LIMIT
from .scenarios import SCENARIOS, Scenario, get_scenario
from .tubes import TubeSet

__all__ = ["STTParallelEnv", "parallel_env", "env", "raw_env", "OPTIONS", "register_builtins"]

#: Bounds of the omni input [v1, v2, omega]: m/s, m/s, rad/s.
OMNI_ACTION_LIMIT = (2.0, 2.0, math.pi)
#: Bound of each drone input component (m/s^2): the one the drone speed limit is derived from.
DRONE_ACTION_LIMIT = ACCEL_LIMIT
#: Default substeps per control step (pymunk for omni, exact integration for drones).
DEFAULT_SUBSTEPS = {"omni": 1, "drone": 1}

#: Default reward weights (see :class:`STTParallelEnv`).
PROGRESS_WEIGHT = 1.0  # per metre of progress to the target centre
COLLISION_PENALTY = 1.0  # per step with a contact (agent, obstacle, wall, floor)
UNSAFE_PENALTY = 1.0  # per step within r of an active unsafe box
TARGET_BONUS = 10.0  # at t = t_c, when the centre is in the target box

#: Keyword options of :func:`parallel_env` (besides ``scenario`` and ``render_mode``).
OPTIONS = (
    "tubes",
    "max_cycles",
    "stay_time",
    "substeps",
    "disturbance",
    "obs_tube",
    "reward_fn",
    "init_margin",
    "heading_noise",
    "render_size",
)


class STTParallelEnv(ParallelEnv):
    """M agents with a temporal reach-avoid-stay task each, scored against STT tubes.

    Observation Space
    -----------------
    One float32 ``Box`` per agent (all agents share it), SI units, not normalised; slice
    it by name with :meth:`observation_layout`. Fields in order: ``position`` (dim),
    ``heading`` (2: sin, cos; omni only), ``velocity`` (dim, world frame, realised over the
    last step), ``target_center`` (dim), ``target_half_size`` (dim), ``time`` (1: t / t_c),
    ``others_rel_pos`` ((M-1) dim: other agents' positions minus own, agent order),
    ``others_rel_vel`` ((M-1) dim), ``obstacle_clearance`` (K: Euclidean distance from the
    centre to each unsafe box minus r, negative when overlapping; the arena diagonal while
    a box is inactive) and, with ``obs_tube=True``, ``tube_lower``/``tube_upper`` (dim
    each: own tube at t). Values are clipped to the space's finite bounds.

    Action Space
    ------------
    float32 ``Box(3)``: omni ``[v1, v2, omega]``, the body-frame input of
    ``xdot = R(theta) v + w``, ``|v_i| <= 2`` m/s, ``|omega| <= pi`` rad/s; drone
    ``[ux, uy, uz]`` accelerations, ``|u_i| <= 5`` m/s^2. Out-of-range values are clipped
    to the bounds; NaN/inf, wrong shapes and missing/unknown agents raise, changing no state.

    Rewards
    -------
    Per agent and step: ``PROGRESS_WEIGHT`` x (decrease of the distance to the target centre,
    m) ``- COLLISION_PENALTY`` if it touched anything ``- UNSAFE_PENALTY`` if unsafe
    ``+ TARGET_BONUS`` at the step reaching t_c when in the target. ``reward_fn(env, agent,
    info) -> float`` replaces it.

    Info
    ----
    ``info[agent]`` every step: ``t``, ``in_tube``, ``tube_margin`` (m, > 0 inside),
    ``tube_violation``, ``tube_violations``, ``in_target``, ``reached``, ``reach_time``,
    ``collision`` (agent name, ``"obstacle:<k>"``, ``"wall"``, ``"floor"`` or None),
    ``unsafe``, ``min_separation`` (m), ``cost`` (0/1) with ``cost_breakdown``, ``effort``
    (|u|^2 dt) and, at the last step, the ``episode`` summary (see the README table).

    Episode End
    -----------
    No termination; truncation of all agents after ``max_cycles`` steps
    (default ``round((t_c + stay_time) / dt)``), which empties ``agents``. Agents stay when
    they reach their target. The last step's ``info[agent]["episode"]`` summarises it.

    Arguments
    ---------
    scenario : str or Scenario
        A registered name or a :class:`Scenario`.
    render_mode : {None, "human", "rgb_array"}
        Fixed at construction.
    tubes : TubeSet, optional
        Tubes to score against (default :func:`stt_env.synthesis.reference_tubes`).
    max_cycles : int, optional
        Episode length in steps.
    stay_time : float
        Extra time after t_c (s) in which the agents must stay in their targets; the
        tubes are held at their t_c value.
    substeps : int, optional
        Physics substeps per control step (default 1: both integrations are exact for
        piecewise-constant inputs; more substeps detect contacts on a finer time grid).
    disturbance : {"random", "sinusoidal", "none"}
        Disturbance model (bound = ``scenario.disturbance``; see :mod:`stt_env.dynamics.disturbance`).
    obs_tube : bool
        Append the agent's current tube bounds to its observation.
    reward_fn : callable, optional
        ``reward_fn(env, agent, info) -> float``.
    init_margin : float
        Initial positions are uniform in the start box shrunk by this fraction of its
        half-size on every side (default 0.1), so they start strictly inside it.
    heading_noise : float
        Initial omni headings are uniform in [-heading_noise, heading_noise] rad (default 0).
    render_size : (int, int)
        Frame width and height in pixels for rendering (default (480, 480)).
    """

    metadata = {
        "name": "stt_env_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 25,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Scenario = "omni4",
        render_mode: str | None = None,
        *,
        tubes: TubeSet | None = None,
        max_cycles: int | None = None,
        stay_time: float = 0.0,
        substeps: int | None = None,
        disturbance: str = "random",
        obs_tube: bool = False,
        reward_fn: Callable[["STTParallelEnv", str, dict], float] | None = None,
        init_margin: float = 0.1,
        heading_noise: float = 0.0,
        render_size: tuple[int, int] = (480, 480),
    ) -> None:
        if isinstance(scenario, str):
            scenario = get_scenario(scenario)
        elif not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a registered name or a Scenario, got {type(scenario).__name__}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not isinstance(disturbance, str) or disturbance not in DISTURBANCE_MODELS:
            hint = ""
            if isinstance(disturbance, (int, float)) and not isinstance(disturbance, bool):
                hint = f"; to change the bound use get_scenario(name, disturbance={disturbance!r})"
            raise ValueError(f"disturbance must be a model name, one of {list(DISTURBANCE_MODELS)}, got {disturbance!r}{hint}")
        stay_time = float(stay_time)
        if not (math.isfinite(stay_time) and stay_time >= 0):
            raise ValueError(f"stay_time must be a finite number >= 0 s, got {stay_time}")
        if reward_fn is not None and not callable(reward_fn):
            raise TypeError(f"reward_fn must be callable (env, agent, info) -> float, got {type(reward_fn).__name__}")
        if not (0.0 <= float(init_margin) < 1.0):
            raise ValueError(f"init_margin must be in [0, 1), got {init_margin}")
        if not (math.isfinite(float(heading_noise)) and heading_noise >= 0):
            raise ValueError(f"heading_noise must be >= 0 rad, got {heading_noise}")
        if substeps is None:
            substeps = DEFAULT_SUBSTEPS[scenario.dynamics]
        horizon_steps = scenario.max_cycles
        if max_cycles is None:
            max_cycles = horizon_steps + int(round(stay_time / scenario.dt))
        if isinstance(max_cycles, bool) or int(max_cycles) != max_cycles or max_cycles < 1:
            raise ValueError(f"max_cycles must be an integer >= 1, got {max_cycles!r}")
        try:
            width, height = (int(v) for v in render_size)
        except (TypeError, ValueError):
            raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}") from None
        if width < 16 or height < 16:
            raise ValueError(f"render_size must be at least 16 x 16 pixels, got {render_size!r}")

        self.scenario = scenario
        self.render_mode = render_mode
        self.render_size = (width, height)
        self.max_cycles = int(max_cycles)
        self.horizon_steps = horizon_steps
        self.stay_time = stay_time
        self.obs_tube = bool(obs_tube)
        self.reward_fn = reward_fn
        self.init_margin = float(init_margin)
        self.heading_noise = float(heading_noise)
        self.dt = scenario.dt
        self.possible_agents = list(scenario.agent_names)
        self.agents: list[str] = []
        self._index = {name: j for j, name in enumerate(self.possible_agents)}
        self._dynamics = make_dynamics(scenario, substeps)
        self.substeps = int(substeps)
        self.disturbance_model = disturbance
        self._disturbance = make_disturbance(
            disturbance, scenario.disturbance, len(self.possible_agents), self._dynamics.disturbance_dim
        )
        self.tubes = self._load_tubes(tubes)
        self._prepare_tubes()
        self._prepare_geometry()
        self._build_spaces()
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self.t = 0.0
        self._steps = 0
        self._ready = False
        self._renderer = None
        self._trail: list[np.ndarray] = []

    # -- construction helpers ---------------------------------------------------------
    def _load_tubes(self, tubes: TubeSet | None) -> TubeSet:
        sc = self.scenario
        if tubes is None:
            from .synthesis import reference_tubes

            tubes = reference_tubes(sc)
        if not isinstance(tubes, TubeSet):
            raise TypeError(f"tubes must be a TubeSet, got {type(tubes).__name__}")
        missing = [a for a in self.possible_agents if a not in tubes]
        if missing:
            raise KeyError(f"tubes have no tube for agent(s) {missing}; they cover {list(tubes)}")
        if tubes.dim != sc.dim:
            raise ValueError(f"tubes are {tubes.dim}-D but scenario {sc.name!r} is {sc.dim}-D")
        if not math.isclose(tubes.horizon, sc.horizon, rel_tol=1e-9):
            raise ValueError(f"tubes have horizon {tubes.horizon} s but scenario {sc.name!r} has t_c={sc.horizon} s")
        return tubes

    def _prepare_tubes(self) -> None:
        """Rows of ``self.tubes`` in agent order, and the tubes' coefficient range."""
        order = list(self.tubes)
        rows = [order.index(a) for a in self.possible_agents]
        self._tube_rows = None if rows == list(range(len(order))) else np.array(rows)
        # convex-hull bounds of every boundary over [0, t_c], for the observation space
        tubes = [self.tubes[a] for a in self.possible_agents]
        self._tube_min = float(min(min(t.lower.min(), t.upper.min()) for t in tubes))
        self._tube_max = float(max(max(t.lower.max(), t.upper.max()) for t in tubes))

    def _tube_bounds(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's tube at ``t`` (held at t_c afterwards): lower, upper, each (M, dim)."""
        return self.tubes.bounds(t, self._tube_rows)

    def _prepare_geometry(self) -> None:
        sc = self.scenario
        agents = sc.agents
        self._target_lo = np.array([a.target.lo for a in agents])
        self._target_hi = np.array([a.target.hi for a in agents])
        self._target_center = (self._target_lo + self._target_hi) / 2
        self._target_half = (self._target_hi - self._target_lo) / 2
        m = self.init_margin
        self._start_lo = np.array([a.start.lo_array + m * a.start.half_size for a in agents])
        self._start_hi = np.array([a.start.hi_array - m * a.start.half_size for a in agents])
        M = len(agents)
        self._others = np.array([[i for i in range(M) if i != j] for j in range(M)], dtype=int).reshape(M, M - 1)
        self._ob_lo = np.array([o.box.lo for o in sc.obstacles]).reshape(-1, sc.dim)
        self._ob_hi = np.array([o.box.hi for o in sc.obstacles]).reshape(-1, sc.dim)
        self._ob_vel = np.array([o.velocity for o in sc.obstacles]).reshape(-1, sc.dim)
        self._ob_on = np.array([o.active[0] for o in sc.obstacles])
        self._ob_off = np.array([o.active[1] for o in sc.obstacles])
        self._diag = float(np.linalg.norm(sc.arena.size))
        self._n_obstacles = len(sc.obstacles)
        # boxes unsafe over the whole episode need no per-step window test
        t_end = self.max_cycles * self.dt
        self._always_active = all(o.active[0] <= 0.0 and o.active[1] >= t_end for o in sc.obstacles)
        self._all_active = np.ones(len(sc.obstacles), dtype=bool)
        self._any_moving = any(o.moving for o in sc.obstacles)
        self._pv = np.zeros((2, M, sc.dim))
        self._pairs = [(i, j) for i in range(M) for j in range(i + 1, M)]
        self._target_center_l = self._target_center.tolist()
        # every box an agent is measured against, (M, 2 + K, dim) lower and upper corners:
        # [own tube (refreshed every step), own target, unsafe box 0..K-1 (moved every step)]
        K = self._n_obstacles
        self._box_lo = np.zeros((M, 2 + K, sc.dim))
        self._box_hi = np.zeros((M, 2 + K, sc.dim))
        self._box_lo[:, 1], self._box_hi[:, 1] = self._target_lo, self._target_hi
        self._box_lo[:, 2:], self._box_hi[:, 2:] = self._ob_lo, self._ob_hi

    def _build_spaces(self) -> None:
        sc = self.scenario
        dim, M, K = sc.dim, len(self.possible_agents), len(sc.obstacles)
        omni = sc.dynamics == "omni"
        lo, hi, size = sc.arena.lo_array, sc.arena.hi_array, sc.arena.size
        if omni:
            vmax = np.full(dim, math.hypot(OMNI_ACTION_LIMIT[0], OMNI_ACTION_LIMIT[1]) + sc.disturbance)
            vmax += max((float(np.max(np.abs(o.velocity))) for o in sc.obstacles), default=0.0)
            amax = np.array(OMNI_ACTION_LIMIT)
        else:
            vmax = self._dynamics.speed_limit.copy()
            amax = np.full(3, DRONE_ACTION_LIMIT)
        t_max = max(1.0, self.max_cycles * self.dt / sc.horizon)
        fields: list[tuple[str, np.ndarray, np.ndarray]] = [("position", lo, hi)]
        if omni:
            fields.append(("heading", -np.ones(2), np.ones(2)))
        fields += [
            ("velocity", -vmax, vmax),
            ("target_center", lo, hi),
            ("target_half_size", np.zeros(dim), size / 2),
            ("time", np.zeros(1), np.array([t_max])),
            ("others_rel_pos", np.tile(-size, M - 1), np.tile(size, M - 1)),
            ("others_rel_vel", np.tile(-2 * vmax, M - 1), np.tile(2 * vmax, M - 1)),
            ("obstacle_clearance", np.full(K, -self._diag), np.full(K, self._diag)),
        ]
        if self.obs_tube:
            tlo = np.minimum(lo, self._tube_min)
            thi = np.maximum(hi, self._tube_max)
            fields += [("tube_lower", tlo, thi), ("tube_upper", tlo, thi)]
        layout, start = {}, 0
        for name, a, b in fields:
            layout[name] = slice(start, start + len(a))
            start += len(a)
        self._layout = layout
        self._rel_slice = slice(layout["others_rel_pos"].start, layout["others_rel_vel"].stop)
        self._obs_low = np.concatenate([f[1] for f in fields]).astype(np.float32)
        self._obs_high = np.concatenate([f[2] for f in fields]).astype(np.float32)
        obs_space = gymnasium.spaces.Box(self._obs_low, self._obs_high, dtype=np.float32)
        act_space = gymnasium.spaces.Box(-amax.astype(np.float32), amax.astype(np.float32), dtype=np.float32)
        self._act_low, self._act_high = -amax, amax
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        # state: per agent [position, heading (omni), velocity], then t / t_c
        per_lo = [lo] + ([-np.ones(2)] if omni else []) + [-vmax]
        per_hi = [hi] + ([np.ones(2)] if omni else []) + [vmax]
        s_lo = np.concatenate([np.concatenate(per_lo)] * M + [np.zeros(1)])
        s_hi = np.concatenate([np.concatenate(per_hi)] * M + [np.array([t_max])])
        self._state_low, self._state_high = s_lo.astype(np.float32), s_hi.astype(np.float32)
        self.state_space = gymnasium.spaces.Box(self._state_low, self._state_high, dtype=np.float32)
        # constant part of every observation
        tmpl = np.zeros((M, len(self._obs_low)), dtype=np.float32)
        tmpl[:, layout["target_center"]] = self._target_center
        tmpl[:, layout["target_half_size"]] = self._target_half
        self._obs_template = tmpl

    # -- PettingZoo API ---------------------------------------------------------------
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The observation space of ``agent`` (the same Box for every agent)."""
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The action space of ``agent``."""
        return self.action_spaces[self._check_agent(agent)]

    def observation_layout(self, agent: str | None = None) -> dict[str, slice]:
        """Field name -> slice into an observation vector (identical for every agent)."""
        if agent is not None:
            self._check_agent(agent)
        return dict(self._layout)

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; ``seed`` seeds positions, headings and disturbances.

        Without a seed the generator continues from the last one (seeded randomly the
        first time). ``options`` is accepted for API compatibility and ignored.
        """
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        rng = self.np_random
        M = len(self.possible_agents)
        pos = rng.uniform(self._start_lo, self._start_hi)
        if self.scenario.dynamics == "omni":
            headings = (
                rng.uniform(-self.heading_noise, self.heading_noise, size=M) if self.heading_noise else np.zeros(M)
            )
            self._dynamics.reset(pos, headings)
        else:
            self._dynamics.reset(pos)
        self._disturbance.reset(rng)
        self.t = 0.0
        self._steps = 0
        self.agents = list(self.possible_agents)
        # per-agent episode bookkeeping as python lists (M is small; cheaper than numpy here)
        self._reached = [False] * M
        self._reach_time: list[float | None] = [None] * M
        self._n_tube = [0] * M
        self._n_collision = [0] * M
        self._n_agent_collision = [0] * M
        self._n_unsafe = [0] * M
        self._min_sep = [math.inf] * M
        self._effort = [0.0] * M
        self._target_ok = [False] * M
        self._prev_dist = np.linalg.norm(pos - self._target_center, axis=1).tolist()
        self._ready = True
        self._trail = [pos.copy()] if self.render_mode is not None else []
        infos, _ = self._evaluate([None] * M, [0.0] * M, first=True)
        return self._observe(), infos

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        """Advance every agent by one control period ``dt`` (s).

        Raises
        ------
        RuntimeError
            Before :meth:`reset` or after the episode ended.
        KeyError
            When an action is missing for a live agent or given for an unknown one.
        ValueError
            When an action has the wrong shape or a NaN/inf entry.
        """
        a = self._validate(actions)  # before any state changes
        np.minimum(a, self._act_high, out=a)
        np.maximum(a, self._act_low, out=a)
        w = self._disturbance.sample(self.t)
        contacts = self._dynamics.step(a, w, self.t, self.dt)
        self._steps += 1
        self.t = self._steps * self.dt
        effort = (np.einsum("ij,ij->i", a, a) * self.dt).tolist()
        infos, rewards = self._evaluate(contacts, effort)
        if self.render_mode is not None:
            self._trail.append(self._dynamics.positions.copy())
        obs = self._observe()
        done = self._steps >= self.max_cycles
        names = self.agents
        terminations = dict.fromkeys(names, False)
        truncations = dict.fromkeys(names, done)
        if done:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _validate(self, actions: Mapping[str, Any]) -> np.ndarray:
        if not self._ready:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if not self.agents:
            raise RuntimeError("step() called after the episode ended (agents is empty); call env.reset()")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        names = self.agents
        if len(actions) != len(names) or any(k not in self._index for k in actions):
            unknown = [k for k in actions if k not in self._index]
            if unknown:
                raise KeyError(f"actions for unknown agent(s) {unknown}; agents are {names}")
            missing = [k for k in names if k not in actions]
            raise KeyError(f"no action for agent(s) {missing}; step() needs an action for every agent in {names}")
        dim = self._act_low.shape[0]
        try:
            out = np.array([actions[n] for n in names], dtype=float)
        except (TypeError, ValueError):
            out = None
        if out is None or out.shape != (len(names), dim):
            for name in names:  # find the offending agent for the message
                act = actions[name]
                try:
                    arr = np.asarray(act, dtype=float)
                except (TypeError, ValueError):
                    raise ValueError(
                        f"action for agent {name!r} must be numeric with shape ({dim},), got {act!r}"
                    ) from None
                if arr.shape != (dim,):
                    raise ValueError(f"action for agent {name!r} has shape {arr.shape}, expected ({dim},)")
            out = np.array([np.asarray(actions[n], dtype=float) for n in names])
        if not np.isfinite(out).all():
            j = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
            raise ValueError(f"action for agent {names[j]!r} is not finite: {out[j].tolist()}")
        return out

    # -- observations, info, reward ---------------------------------------------------
    def _observe(self) -> dict[str, np.ndarray]:
        """All observations as one (M, obs_dim) float32 array; the dict holds its rows."""
        dyn = self._dynamics
        lay = self._layout
        obs = self._obs_template.copy()
        M = obs.shape[0]
        obs[:, lay["position"]] = dyn.positions
        if "heading" in lay:
            h0 = lay["heading"].start
            obs[:, h0] = np.sin(dyn.headings)
            obs[:, h0 + 1] = np.cos(dyn.headings)
        obs[:, lay["velocity"]] = dyn.velocities
        obs[:, lay["time"]] = self.t / self.scenario.horizon
        if M > 1:
            # others_rel_pos and others_rel_vel are adjacent: one transposed copy fills both
            obs[:, self._rel_slice] = self._cache_rel.transpose(1, 0, 2, 3).reshape(M, -1)
        if self._n_obstacles:
            clear, active = self._cache_clearance
            obs[:, lay["obstacle_clearance"]] = clear if self._always_active else np.where(active, clear, self._diag)
        if self.obs_tube:
            tlo, thi = self._cache_tube
            obs[:, lay["tube_lower"]] = tlo
            obs[:, lay["tube_upper"]] = thi
        np.minimum(obs, self._obs_high, out=obs)
        np.maximum(obs, self._obs_low, out=obs)
        return dict(zip(self.possible_agents, obs))

    def _evaluate(
        self, contacts: list, effort: list, first: bool = False
    ) -> tuple[dict[str, dict], dict[str, float] | None]:
        """Build info (and rewards) for the current state; updates the episode counters.

        The (M, 2 + K, dim) corner arrays hold each agent's tube, target and the unsafe
        boxes, so one numpy expression gives every per-axis distance; tube margins, target
        membership, clearances and the bookkeeping are then reduced in plain python
        (cheaper than further numpy calls for a handful of agents and boxes).
        """
        t = self.t
        pos = self._dynamics.positions
        M = len(pos)
        tlo, thi = self._tube_bounds(t)
        self._cache_tube = (tlo, thi)
        blo, bhi = self._box_lo, self._box_hi
        blo[:, 0], bhi[:, 0] = tlo, thi
        if self._any_moving:
            blo[:, 2:] = self._ob_lo + self._ob_vel * t
            bhi[:, 2:] = self._ob_hi + self._ob_vel * t
        p = pos[:, None]
        # per axis, how far each centre is outside each box (> 0 outside): (M, 2+K, dim), as
        # python lists: for a few agents and boxes the reductions are cheaper in python
        per = np.maximum(blo - p, p - bhi).tolist()
        pl = pos.tolist()
        if M > 1:
            # other agents' positions and velocities relative to own: (2, M, M-1, dim)
            pv = self._pv
            pv[0] = pos
            pv[1] = self._dynamics.velocities
            self._cache_rel = pv[:, self._others] - pv[:, :, None]
            near = [math.inf] * M
            for i, j in self._pairs:
                d = math.dist(pl[i], pl[j])
                if d < near[i]:
                    near[i] = d
                if d < near[j]:
                    near[j] = d
            two_r = 2.0 * self.scenario.agent_radius
            sep_l = [d - two_r for d in near]
        else:
            sep_l = [math.inf]
        depth_l = [(max(rows[0]), max(rows[1])) for rows in per]  # signed axis distance to tube, target
        K = self._n_obstacles
        if K:
            r = self.scenario.agent_radius
            hypot = math.hypot
            # Euclidean clearance to each unsafe box minus r; minus the depth to the nearest face inside
            clear_l = []
            for rows in per:
                cl = []
                for row in rows[2:]:
                    m = max(row)
                    cl.append((hypot(*[x if x > 0.0 else 0.0 for x in row]) if m > 0.0 else m) - r)
                clear_l.append(cl)
            clear = np.array(clear_l)
            if self._always_active:
                active = self._all_active
                unsafe_geo = [min(c) < 0.0 for c in clear_l]
            else:
                active = (self._ob_on <= t) & (t <= self._ob_off)
                act_l = active.tolist()
                unsafe_geo = [any(c < 0.0 and on for c, on in zip(cs, act_l)) for cs in clear_l]
            self._cache_clearance = (clear, active)
        else:
            unsafe_geo = [False] * M
        dist_l = [math.dist(p, c) for p, c in zip(pl, self._target_center_l)]
        steps = self._steps
        at_horizon = steps == self.horizon_steps
        after_horizon = steps > self.horizon_steps
        last = steps >= self.max_cycles and not first
        names = self.possible_agents
        index = self._index
        infos: dict[str, dict] = {}
        rewards: dict[str, float] = {}
        custom = self.reward_fn
        n_tube, n_col, n_acol, n_uns = self._n_tube, self._n_collision, self._n_agent_collision, self._n_unsafe
        reached, reach_time, min_sep, target_ok = self._reached, self._reach_time, self._min_sep, self._target_ok
        effort_sum, prev_dist = self._effort, self._prev_dist
        for j, name in enumerate(names):
            c = contacts[j]
            tube_depth, target_depth = depth_l[j]
            in_tube = tube_depth < 0.0
            in_target = target_depth <= 0.0
            unsafe = unsafe_geo[j] or (c is not None and c.startswith("obstacle:"))
            if not first:
                n_tube[j] += not in_tube
                if c is not None:
                    n_col[j] += 1
                    n_acol[j] += c in index
                n_uns[j] += unsafe
                effort_sum[j] += effort[j]
            if sep_l[j] < min_sep[j]:
                min_sep[j] = sep_l[j]
            if in_target and not reached[j]:
                reached[j] = True
                reach_time[j] = t
            if at_horizon:
                target_ok[j] = in_target
            elif after_horizon:
                target_ok[j] = target_ok[j] and in_target
            c_col = 0.0 if c is None else 1.0
            c_uns = 1.0 if unsafe else 0.0
            c_tub = 0.0 if in_tube else 1.0
            info = {
                "t": t,
                "in_tube": in_tube,
                "tube_margin": -tube_depth,
                "tube_violation": not in_tube,
                "tube_violations": n_tube[j],
                "in_target": in_target,
                "reached": reached[j],
                "reach_time": reach_time[j],
                "collision": c,
                "unsafe": unsafe,
                "min_separation": sep_l[j],
                "cost": 1.0 if (c_col or c_uns or c_tub) else 0.0,
                "cost_breakdown": {"collision": c_col, "unsafe": c_uns, "tube": c_tub},
                "effort": 0.0 if first else effort[j],
            }
            if last:
                info["episode"] = {
                    "tras_satisfied": bool(
                        target_ok[j] and n_uns[j] == 0 and n_acol[j] == 0
                    ),
                    "reached": reached[j],
                    "reach_time": reach_time[j],
                    "tube_violations": n_tube[j],
                    "collisions": n_col[j],
                    "agent_collisions": n_acol[j],
                    "unsafe_steps": n_uns[j],
                    "min_separation": min_sep[j],
                    "effort": effort_sum[j],
                    "steps": steps,
                }
            infos[name] = info
            if not first and custom is None:
                r = PROGRESS_WEIGHT * (prev_dist[j] - dist_l[j])
                if c is not None:
                    r -= COLLISION_PENALTY
                if unsafe:
                    r -= UNSAFE_PENALTY
                if at_horizon and in_target:
                    r += TARGET_BONUS
                rewards[name] = r
        self._prev_dist = dist_l
        if first:
            return infos, None
        if custom is not None:
            rewards = {name: float(custom(self, name, infos[name])) for name in names}
        return infos, rewards

    def state(self) -> np.ndarray:
        """Global state, float32: per agent [position, heading (sin, cos; omni), velocity], then t / t_c."""
        if not self._ready:
            raise RuntimeError("state() called before reset(); call env.reset() first")
        dyn = self._dynamics
        parts = [dyn.positions]
        if self.scenario.dynamics == "omni":
            parts.append(np.stack([np.sin(dyn.headings), np.cos(dyn.headings)], axis=1))
        parts.append(dyn.velocities)
        per = np.concatenate(parts, axis=1).ravel()
        out = np.concatenate([per, [self.t / self.scenario.horizon]]).astype(np.float32)
        return np.clip(out, self._state_low, self._state_high)

    # -- extra state accessors --------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """Agent centres (m), shape (M, dim), agent order (a copy)."""
        return self._dynamics.positions.copy()

    @property
    def velocities(self) -> np.ndarray:
        """Agent world-frame velocities (m/s), shape (M, dim) (a copy)."""
        return self._dynamics.velocities.copy()

    @property
    def headings(self) -> np.ndarray | None:
        """Omni headings (rad), shape (M,), or None for drones (a copy)."""
        h = getattr(self._dynamics, "headings", None)
        return None if h is None else h.copy()

    @property
    def trail(self) -> list[np.ndarray]:
        """Past positions (each (M, dim)) since reset, recorded only when rendering."""
        return self._trail

    # -- rendering --------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """Draw the current state: an H x W x 3 uint8 frame ("rgb_array") or a window ("human")."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode at construction")
            return None
        if not self._ready:
            raise RuntimeError("render() called before reset(); call env.reset() first")
        if self._renderer is None:
            from .render import EnvRenderer

            self._renderer = EnvRenderer(self)
        return self._renderer.render()

    def close(self) -> None:
        """Close the rendering window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return f"STTParallelEnv({self.scenario.name!r}, dynamics={self.scenario.dynamics!r}, agents={self.possible_agents})"


def _check_options(options: Mapping[str, Any]) -> None:
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise TypeError(f"unknown option(s) {unknown}; valid options: {list(OPTIONS)}")


def parallel_env(scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any) -> STTParallelEnv:
    """The native PettingZoo parallel environment for ``scenario`` (see :class:`STTParallelEnv`).

    Unknown options raise ``TypeError`` naming them.
    """
    _check_options(options)
    return STTParallelEnv(scenario, render_mode, **options)


def raw_env(scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any) -> AECEnv:
    """The AEC version without the order-enforcing wrapper."""
    from pettingzoo.utils.conversions import parallel_to_aec_wrapper

    return parallel_to_aec_wrapper(parallel_env(scenario, render_mode, **options))


def env(scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any) -> AECEnv:
    """The AEC version: ``parallel_to_aec`` of :func:`parallel_env` (order-enforcing)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(scenario, render_mode, **options))


def register_builtins(names: Any = None) -> list[str]:
    """Register scenarios with PettingZoo's registry as ``stt_env/<name>-v0`` (parallel and AEC).

    Called for the built-ins when this module is imported; returns the registered ids.
    """
    from pettingzoo import aec_registry, parallel_registry, register

    ids = []
    for name in SCENARIOS if names is None else names:
        env_id = f"stt_env/{name}-v0"
        if env_id not in parallel_registry:
            register("parallel", env_id, entry_point="stt_env.environment:parallel_env", kwargs={"scenario": name})
        if env_id not in aec_registry:
            register("aec", env_id, entry_point="stt_env.environment:env", kwargs={"scenario": name})
        ids.append(env_id)
    return ids


register_builtins()
