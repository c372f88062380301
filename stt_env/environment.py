"""The PettingZoo parallel environment: the B = 1 view of :class:`~stt_env.core.BatchCore`.

``stt_env.parallel_env("omni4")`` is a native :class:`pettingzoo.ParallelEnv`;
``stt_env.env(...)`` is its AEC version (``parallel_to_aec``, order-enforcing) and
``stt_env.raw_env(...)`` the AEC version without the order-enforcing wrapper. The built-in
scenarios are registered with PettingZoo's registry as ``stt_env/<name>-v0``
(``pettingzoo.make("parallel", "stt_env/omni4-v0")``).

The env only turns the core's arrays into PettingZoo's dicts: the core steps the dynamics
and scores the step (:mod:`stt_env.scoring`); :mod:`stt_env.render` draws. pymunk is
imported only when a rigid-body environment is built, matplotlib only when rendering.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, Mapping

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv, aec_registry, parallel_registry, register
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import BaseWrapper, OrderEnforcingWrapper

from .core import BatchCore
from .options import OPTION_NAMES, EnvOptions
from .render import EnvRenderer
from .scenarios import SCENARIOS, Scenario, get_scenario
from .tubes import TubeSet

__all__ = [
    "STTParallelEnv",
    "CheckedAEC",
    "parallel_env",
    "env",
    "raw_env",
    "OPTIONS",
    "register_builtins",
    "resolve_scenario",
    "check_seed",
    "check_action",
    "check_actions",
    "check_task_options",
    "check_not_masked",
    "check_control_period",
    "CoarseControlPeriodWarning",
]

#: Keyword options of :func:`parallel_env` (besides ``scenario`` and ``render_mode``).
OPTIONS = OPTION_NAMES


def resolve_scenario(scenario: str | Scenario) -> Scenario:
    """A :class:`Scenario` from a registered name or a Scenario; ``TypeError`` otherwise."""
    if isinstance(scenario, str):
        return get_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise TypeError(
            f"scenario must be a registered name or a Scenario, got {type(scenario).__name__}"
        )
    return scenario


class CoarseControlPeriodWarning(UserWarning):
    """The control period dt is too coarse for the tubes: see :func:`check_control_period`."""


def check_seed(seed: Any) -> int | None:
    """``seed`` as a Python int (numpy integers accepted); ``ValueError`` for bools, floats,
    negatives.

    Any integer >= 0 is a seed (numpy's ``SeedSequence`` takes arbitrarily large ones); every
    env view accepts and refuses the same seeds.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    return int(seed)


def check_task_options(scenario: Scenario, options: EnvOptions) -> None:
    """Options that change the task get the scenario's own validation (``ValueError`` naming them).

    A ``stay_time`` other than the scenario's is checked as ``Scenario(stay_time=...)`` would
    be: the target boxes must stay clear of the (moving) unsafe boxes during the new stay,
    and ``(t_c + stay_time) / dt`` within the step cap.
    """
    if options.stay_time is not None and options.stay_time != scenario.stay_time:
        try:
            dataclasses.replace(scenario, stay_time=options.stay_time)
        except ValueError as exc:
            raise ValueError(
                f"stay_time={options.stay_time!r} does not fit scenario {scenario.name!r}: {exc}"
            ) from None


def check_control_period(scenario: Scenario, tubes: TubeSet) -> float:
    """Warn (:class:`CoarseControlPeriodWarning`) when ``dt`` is too coarse for the sampled loop.

    A controller acts at t_k = k dt and holds its input in between. A tracking law commands
    at most the tube's own speed plus a correction, and a tube boundary moves at up to L
    (its largest slope, m/s): within one held period the boundary and an agent moving the
    other way close in on each other by up to ``2 L dt``. Unless that stays below half the
    narrowest width ``w_min`` (m), an agent at the centre at t_k can be outside at t_{k+1}:
    the check is ``dt <= w_min / (4 L)`` (necessary, not sufficient), on the sampled times.
    Returns that largest dt (s; inf for tubes that do not move).
    """
    if scenario.horizon_steps <= 4096:
        times = np.minimum(np.arange(scenario.horizon_steps + 1) * scenario.dt, tubes.horizon)
    else:  # long episodes: a fine uniform grid stands for the samples
        times = np.linspace(0.0, tubes.horizon, 4097)
    width, slope = math.inf, 0.0
    for name in scenario.agent_names:
        tube = tubes[name]
        lo, hi = tube.bounds(times)
        dlo, dhi = tube.derivative(times)
        width = min(width, float(np.min(hi - lo)))
        slope = max(slope, float(np.max(np.abs(dlo))), float(np.max(np.abs(dhi))))
    limit = math.inf if slope == 0.0 else width / (4.0 * slope)
    if scenario.dt > limit:
        warnings.warn(
            f"dt={scenario.dt:g} s is too coarse for the tubes of {scenario.name!r}: their "
            f"boundaries move up to {slope:.3g} m/s and the narrowest is {width:.3g} m wide, so "
            "within one held-input period a boundary can close in by more than half the width; "
            f"use dt <= w_min / (4 L) = {limit:.3g} s",
            CoarseControlPeriodWarning,
            stacklevel=3,
        )
    return limit


def check_action(agent: str, action: Any, dim: int) -> np.ndarray:
    """``action`` of ``agent`` as a float array (dim,); ``ValueError`` unless real, finite, shape
    (dim,)."""
    check_not_masked(action, f"action for agent {agent!r}")
    try:
        arr = np.asarray(action, dtype=object) if isinstance(action, str) else np.asarray(action)
    except (ValueError, TypeError):  # ragged nesting
        raise ValueError(
            f"action for agent {agent!r} must be real numbers with shape ({dim},), "
            f"got a ragged {action!r}"
        ) from None
    if arr.dtype.kind not in "fiu":
        raise ValueError(
            f"action for agent {agent!r} must be real numbers with shape ({dim},), got {action!r}"
        )
    if arr.shape != (dim,):
        raise ValueError(f"action for agent {agent!r} has shape {arr.shape}, expected ({dim},)")
    arr = arr.astype(float)
    if not np.isfinite(arr).all():
        raise ValueError(f"action for agent {agent!r} is not finite: {arr.tolist()}")
    return arr


def check_not_masked(value: Any, what: str) -> None:
    """``ValueError`` if ``value`` is a numpy masked array: its masked entries hold hidden values
    that numpy would use silently."""
    if isinstance(value, np.ma.MaskedArray):
        raise ValueError(
            f"{what} is a masked array; its masked entries have no value: pass a plain array"
        )


def check_actions(actions: Any, agents: list[str], dim: int, finite: bool = True) -> np.ndarray:
    """A dict agent -> action as a float array (len(agents), dim), in ``agents`` order.

    ``TypeError`` for a non-mapping, ``KeyError`` for unknown or missing agents, ``ValueError``
    (from :func:`check_action`) for a bad action: the first problem, named. ``finite=False``
    leaves a dict of plain arrays unchecked for NaN/inf (the caller's step checks them, as
    :meth:`stt_env.core.BatchCore.step` does, with the same message).
    """
    if type(actions) is dict and len(actions) == len(agents):  # the common case in one go
        arr = _plain_actions(actions, agents, dim)
        if arr is not None and (not finite or np.isfinite(arr).all()):
            return arr
    if not isinstance(actions, Mapping):
        raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
    known = set(agents)
    unknown = [k for k in actions if k not in known]
    if unknown:
        raise KeyError(f"actions for unknown agent(s) {unknown}; agents are {agents}")
    missing = [k for k in agents if k not in actions]
    if missing:
        raise KeyError(
            f"no action for agent(s) {missing}; step() needs an action for every agent in {agents}"
        )
    return np.stack([check_action(n, actions[n], dim) for n in agents])


def _plain_actions(actions: dict, agents: list[str], dim: int) -> np.ndarray | None:
    """(len(agents), dim) floats when ``actions`` holds exactly ``agents``, each a plain real
    ndarray (dim,); None otherwise (then :func:`check_actions` names the problem)."""
    try:
        values = [actions[n] for n in agents]
    except KeyError:
        return None
    for v in values:
        if type(v) is not np.ndarray or v.shape != (dim,) or v.dtype.kind not in "fiu":
            return None
    return np.array(values, dtype=float)


class STTParallelEnv(ParallelEnv):
    """M agents with a temporal reach-avoid-stay task each, scored against STT tubes.

    Observation Space
    -----------------
    One float32 ``Box`` per agent (all agents share it), SI units, not normalised; slice
    it by name with :meth:`observation_layout`. Fields in order: ``position`` (dim),
    ``heading`` (2: sin, cos; models with a heading), ``velocity`` (dim, world frame),
    ``target_center`` (dim), ``target_half_size`` (dim), ``time`` (1: t / t_c),
    ``others_rel_pos`` ((M-1) dim: other agents' positions minus own, agent order),
    ``others_rel_vel`` ((M-1) dim), ``obstacle_clearance`` (K: Euclidean distance from the
    centre to each unsafe box minus r, negative when overlapping; the arena diagonal while
    a box is inactive), with ``obs_tube=True`` ``tube_lower``/``tube_upper`` (dim each: own
    tube at t) and, with ``obs_obstacles=True``, ``obstacle_vector``/``obstacle_velocity``
    (K dim each: nearest point of each unsafe box minus the centre, and the box's velocity;
    zeros while inactive). Values are clipped to the space's finite bounds.

    Action Space
    ------------
    float32 ``Box`` of the model's :class:`~stt_env.dynamics.DynamicsSpec`: omni
    ``[v1, v2, omega]``, the body-frame input of ``xdot = R(theta) v + w``, ``|v_i| <= 2``
    m/s, ``|omega| <= pi`` rad/s; drone ``[ux, uy, uz]`` accelerations, ``|u_i| <= 5``
    m/s^2. Out-of-range values are clipped to the bounds; NaN/inf, non-real values, wrong
    shapes and missing/unknown agents raise, changing no state.

    Rewards
    -------
    The ``reward`` option (:data:`stt_env.scoring.REWARDS`): ``"dense"`` (default: progress /
    initial distance, -1/T per contact, unsafe or out-of-tube step, +1 at t_c in the target:
    parts of comparable size per episode), ``"shaped"`` (progress to the target centre, minus 1
    per contact, minus 1 if unsafe, plus 10 at t_c in the target) or ``"sparse"`` (+1 at the
    task's end when T-RAS holds). ``reward_fn(env, agent, info) -> float`` replaces it.

    Info
    ----
    ``info[agent]``, every step the same keys, each a number or a bool:
    :data:`stt_env.scoring.INFO_FIELDS` (tube, target, reach time, contact code, safety
    cost and its parts, effort, and the episode's running statistics with the T-RAS
    verdict ``tras_satisfied``, final at the last step).

    Episode End
    -----------
    After ``max_cycles`` steps (default ``ceil((t_c + stay_time) / dt)``, the task's end) all
    agents terminate, time being in the observation; a ``max_cycles`` that ends the episode
    before t_c + stay_time truncates them instead. Either empties ``agents``.

    Arguments
    ---------
    scenario : str or Scenario
        A registered name or a :class:`Scenario`.
    render_mode : {None, "human", "rgb_array"}
        Fixed at construction.
    **options
        :class:`stt_env.options.EnvOptions` (tubes, max_cycles, stay_time, substeps,
        disturbance, obs_tube, reward_fn, init_margin, heading_noise, render_size, broadphase).
    """

    metadata = {
        "name": "stt_env_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 25,
        "is_parallelizable": True,
    }

    def __init__(
        self, scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any
    ) -> None:
        scenario = resolve_scenario(scenario)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got "
                f"{render_mode!r}"
            )
        opts = EnvOptions.from_kwargs(options)
        check_task_options(scenario, opts)
        self.core = BatchCore(scenario, 1, opts)
        check_control_period(scenario, self.core.tubes)
        self.options = opts
        self.scenario = scenario
        self.render_mode = render_mode
        self.render_size = opts.render_size
        self.tubes = self.core.tubes
        self.max_cycles = self.core.max_cycles
        self.horizon_steps = self.core.horizon_steps
        self.stay_time = self.core.stay_time
        self.substeps = opts.substeps
        self.disturbance_model = opts.disturbance
        self.reward_fn = opts.reward_fn
        self.dt = scenario.dt
        self.possible_agents = list(scenario.agent_names)
        self.agents: list[str] = []
        self._index = {name: j for j, name in enumerate(self.possible_agents)}
        core = self.core
        obs_space = gymnasium.spaces.Box(core.obs_low, core.obs_high, dtype=np.float32)
        high = core.act_high.astype(np.float32)
        act_space = gymnasium.spaces.Box(-high, high, dtype=np.float32)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = gymnasium.spaces.Box(core.state_low, core.state_high, dtype=np.float32)
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._ready = False
        self._renderer = None
        self._trail: list[np.ndarray] = []

    # -- pickling: rebuilt from the constructor arguments, then the state restored ---------
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_renderer"] = None
        return state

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
        return dict(self.core.layout)

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    @property
    def t(self) -> float:
        """Time (s) of the current state."""
        return float(self.core.steps[0] * self.dt)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; ``seed`` seeds positions, headings and disturbances.

        Without a seed the generator continues from the last one (seeded randomly the
        first time). ``options`` is accepted for API compatibility and ignored.
        """
        seed = check_seed(seed)
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        score = self.core.reset([0], [self.np_random])
        self.agents = list(self.possible_agents)
        self._ready = True
        self._trail = [self.core.positions[0].copy()] if self.render_mode is not None else []
        return self._observe(), self._infos(score)

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]
    ]:
        """Advance every agent by one control period ``dt`` (s).

        Raises
        ------
        RuntimeError
            Before :meth:`reset` or after the episode ended.
        KeyError
            When an action is missing for a live agent or given for an unknown one.
        ValueError
            When an action is not real-valued, has the wrong shape or a NaN/inf entry.
        """
        a = self._validate(actions)  # before any state changes
        score = self.core.step(a[None], self.possible_agents)  # NaN / inf: raises, no change
        infos = self._infos(score)
        names = self.possible_agents
        if self.reward_fn is None:
            rewards = dict(zip(names, self.core.reward(score)[0].tolist()))
        else:
            rewards = {name: float(self.reward_fn(self, name, infos[name])) for name in names}
        if self.render_mode is not None:
            self._trail.append(self.core.positions[0].copy())
        obs = self._observe()
        terminated, truncated = self.core.episode_end_of(0)
        terminations = dict.fromkeys(names, terminated)
        truncations = dict.fromkeys(names, truncated)
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def validate_action(self, agent: str, action: Any) -> np.ndarray:
        """One agent's action as a float array (act_dim,); ``KeyError``/``ValueError`` naming the
        problem."""
        self._check_agent(agent)
        return check_action(agent, action, self.core.spec.action_dim)

    def _validate(self, actions: Mapping[str, Any]) -> np.ndarray:
        if not self._ready:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if not self.agents:
            raise RuntimeError(
                "step() called after the episode ended (agents is empty); call env.reset()"
            )
        return check_actions(actions, self.agents, self.core.spec.action_dim, finite=False)

    # -- observations and info ----------------------------------------------------------
    def _observe(self) -> dict[str, np.ndarray]:
        return dict(zip(self.possible_agents, self.core.observe()[0]))

    def _infos(self, score) -> dict[str, dict]:
        """Per-agent info dicts (Python numbers and bools) from the core's score of env 0."""
        return score.info_dicts(0, self.possible_agents)

    def state(self) -> np.ndarray:
        """Global state, float32: per agent [position, heading (sin, cos; omni), velocity], then t /
        t_c."""
        if not self._ready:
            raise RuntimeError("state() called before reset(); call env.reset() first")
        return self.core.state(0)

    # -- extra state accessors --------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """Agent centres (m), shape (M, dim), agent order (a copy)."""
        return self.core.positions[0].copy()

    @property
    def velocities(self) -> np.ndarray:
        """Agent world-frame velocities (m/s), shape (M, dim) (a copy)."""
        return self.core.velocities[0].copy()

    @property
    def headings(self) -> np.ndarray | None:
        """Omni headings (rad), shape (M,), or None for drones (a copy)."""
        h = self.core.headings
        return None if h is None else h[0].copy()

    @property
    def trail(self) -> list[np.ndarray]:
        """Past positions (each (M, dim)) since reset, recorded only when rendering."""
        return self._trail

    def _tube_bounds(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's tube at ``t`` (held at t_c afterwards): lower, upper, each (M, dim)."""
        lo, hi = self.core.tube_bounds(np.array([float(t)]))
        return lo[0], hi[0]

    # -- rendering --------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """Draw the current state: an H x W x 3 uint8 frame ("rgb_array") or a window ("human")."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode at construction"
            )
            return None
        if not self._ready:
            raise RuntimeError("render() called before reset(); call env.reset() first")
        if self._renderer is None:
            self._renderer = EnvRenderer(self)
        return self._renderer.render()

    def close(self) -> None:
        """Close the rendering window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return (
            f"STTParallelEnv({self.scenario.name!r}, dynamics={self.scenario.dynamics!r}, "
            f"agents={self.possible_agents})"
        )


def parallel_env(
    scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any
) -> STTParallelEnv:
    """The native PettingZoo parallel environment for ``scenario`` (see :class:`STTParallelEnv`).

    Unknown options raise ``TypeError`` naming them.
    """
    return STTParallelEnv(scenario, render_mode, **options)


class CheckedAEC(BaseWrapper):
    """An AEC env that checks each action on the turn it is given (before any state changes).

    ``parallel_to_aec`` buffers actions until the last agent's turn, so a bad action would
    only surface then; this wrapper rejects it at once with the parallel env's check.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if action is not None and not (self.terminations.get(agent) or self.truncations.get(agent)):
            self.unwrapped.validate_action(agent, action)
        super().step(action)


def raw_env(
    scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any
) -> AECEnv:
    """The AEC version without the order-enforcing wrapper (actions checked on their turn)."""
    return CheckedAEC(parallel_to_aec_wrapper(parallel_env(scenario, render_mode, **options)))


def env(
    scenario: str | Scenario = "omni4", render_mode: str | None = None, **options: Any
) -> AECEnv:
    """The AEC version: ``parallel_to_aec`` of :func:`parallel_env`, order-enforcing, actions
    checked on their turn."""
    return OrderEnforcingWrapper(raw_env(scenario, render_mode, **options))


def register_builtins(names: Any = None) -> list[str]:
    """Register scenarios with PettingZoo's registry as ``stt_env/<name>-v0`` (parallel and AEC).

    Called for the built-ins when this module is imported; returns the registered ids.
    """
    ids = []
    for name in SCENARIOS if names is None else names:
        env_id = f"stt_env/{name}-v0"
        if env_id not in parallel_registry:
            register(
                "parallel",
                env_id,
                entry_point="stt_env.environment:parallel_env",
                kwargs={"scenario": name},
            )
        if env_id not in aec_registry:
            register(
                "aec", env_id, entry_point="stt_env.environment:env", kwargs={"scenario": name}
            )
        ids.append(env_id)
    return ids


register_builtins()
