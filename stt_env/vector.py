"""The vector env: B copies of a scenario stepped as arrays, and its Gymnasium view.

``stt_env.vector_env("omni4", num_envs=1024, seed=0)`` returns an :class:`STTVectorEnv`:

- ``reset(seed=None) -> (obs, infos)``; ``step(actions) -> (obs, rewards, terminations,
  truncations, infos)`` with ``obs`` float32 (B, M, obs_dim), ``actions`` (B, M, act_dim),
  (episodes terminate at t_c + stay_time; a shorter ``max_cycles`` truncates them),
  ``rewards`` float (B, M), flags bool (B, M) and ``infos`` a dict of (B, M) arrays with the
  keys of :data:`stt_env.scoring.INFO_FIELDS`.
- **Seeding**: sub-env b of ``reset(seed=k)`` is ``parallel_env(scenario).reset(seed=k + b)``:
  the same observations, rewards, infos and contacts under the same actions, episode after
  episode (an autoreset continues the env's generator, like ``parallel_env.reset()`` with
  no seed). ``seed=None`` draws k from fresh entropy.
- **A task bank** (``vector_env(bank, B)`` with a :class:`~stt_env.task_bank.TaskBank`):
  every sub-env plays a fresh verified task of the bank each episode. Sub-env b of
  ``reset(seed=k)`` is ``BankParallelEnv(bank).reset(seed=k + b)``: task ``bank.index(k +
  b)`` with its tubes, the same observations, rewards, infos and ends step for step, and an
  autoreset plays what that env's next unseeded ``reset()`` plays (the seed from
  :func:`~stt_env.task_bank.seed_stream`, its task, its episode). ``scenario`` is then the
  bank's template (task 0: the agents, arena, dt, horizon and box count every task
  shares), ``scenario_of(b)`` / ``task_index`` sub-env b's current task, and ``tubes`` a
  :class:`~stt_env.tube_batch.TubeBatch` of every sub-env's current tubes
  (``tubes.of(b)``), which :class:`~stt_env.controller.STTController` and the shield read
  per sub-env. Spaces are the template's; a drawn task with other spaces (or agents, arena,
  dt, horizon, box count) raises ``ValueError`` at its reset, nothing changed.
- **Autoreset** (``autoreset=True``, Gymnasium's *same-step* mode): an env whose episode
  ends in a step is reset within that step. The returned ``obs`` row is then the new
  episode's first observation, ``infos`` still describe the step that ended the episode,
  and ``infos["final_obs"]`` (B, M, obs_dim) holds the last observation of ended envs,
  with ``infos["_final"]`` (B,) marking them. With ``autoreset=False`` ended envs must be
  restarted with :meth:`STTVectorEnv.reset_envs`; stepping them meanwhile is allowed, but
  their outputs are meaningless.

:class:`AgentVectorEnv` is a :class:`gymnasium.vector.VectorEnv` whose sub-environments
are the B x M agents (parameter sharing): ``num_envs = B * M``, observations (B*M, obs_dim),
actions (B*M, act_dim), rewards and flags (B*M,), row ``b * M + j`` = agent j of env b.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding

from .core import BatchCore
from .environment import (
    check_control_period,
    check_not_masked,
    check_seed,
    check_task_options,
    resolve_scenario,
)
from .options import EnvOptions
from .render import EnvRenderer
from .scenarios import Scenario
from .task_bank import TaskBank, next_seed, seed_stream
from .tube_batch import TubeBatch

__all__ = ["STTVectorEnv", "AgentVectorEnv", "vector_env", "MAX_NUM_ENVS"]

#: Most envs in one vector env (each holds its agents' state, tubes and scores as arrays).
MAX_NUM_ENVS = 2**20


class STTVectorEnv:
    """``num_envs`` envs of one scenario as arrays (see the module docstring).

    Parameters
    ----------
    scenario : str, Scenario or TaskBank
        A registered name, a scenario, or a bank of tasks (one drawn per episode, see the
        module docstring; ``tubes=`` is then refused, each task has its own).
    num_envs : int
        B >= 1.
    seed : int, optional
        Seed of the first :meth:`reset` when it is given none.
    autoreset : bool
        Reset ended envs within the step (same-step mode).
    **options
        :class:`stt_env.options.EnvOptions` (``reward_fn`` and rendering are parallel_env only).

    Attributes
    ----------
    scenario, tubes, num_envs, possible_agents, dt, max_cycles
    bank : TaskBank or None
        The bank drawn from (None for one scenario); then ``task_index`` (B,) is each
        sub-env's current task and ``tubes`` a :class:`~stt_env.tube_batch.TubeBatch`.
    single_observation_space, single_action_space : gymnasium.spaces.Box
        One agent's spaces (shared by all agents; also ``observation_space(agent)`` and
        ``action_space(agent)``, as in PettingZoo).
    """

    metadata = {"autoreset_mode": "same-step", "render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        scenario: str | Scenario | TaskBank = "omni4",
        num_envs: int = 1,
        seed: int | None = None,
        autoreset: bool = True,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        self.bank = scenario if isinstance(scenario, TaskBank) else None
        if self.bank is not None:
            if "tubes" in options:
                raise TypeError(
                    "a vector env over a task bank takes each task's tubes from the bank; do "
                    "not pass tubes="
                )
            scenario, tubes0 = self.bank[0]  # the template: what every task shares
            options = {**options, "tubes": tubes0}
        scenario = resolve_scenario(scenario)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if not isinstance(autoreset, (bool, np.bool_)):
            raise ValueError(f"autoreset must be True or False, got {autoreset!r}")
        opts = EnvOptions.from_kwargs(options)
        if opts.reward_fn is not None:
            raise ValueError(
                "reward_fn is a parallel_env option; the vector env returns the default reward "
                "(compute your own from the info arrays)"
            )
        self._seed = check_seed(seed)
        check_task_options(scenario, opts)
        if (
            isinstance(num_envs, (int, np.integer))
            and not isinstance(num_envs, bool)
            and num_envs > MAX_NUM_ENVS
        ):
            raise ValueError(
                f"num_envs must be at most {MAX_NUM_ENVS} (vector.MAX_NUM_ENVS), got {num_envs}"
            )
        try:
            self.core = BatchCore(scenario, num_envs, opts, per_env_tasks=self.bank is not None)
        except MemoryError:
            raise MemoryError(
                f"not enough memory for num_envs={num_envs} envs of {scenario.name!r}; "
                "use fewer envs"
            ) from None
        check_control_period(scenario, self.core.tubes)
        self.scenario = scenario
        self.options = opts
        self.num_envs = self.core.num_envs
        if self.bank is None:
            self.tubes = self.core.tubes
        else:
            self.tubes = TubeBatch([self.core.tubes] * self.num_envs, scenario.agent_names)
            self.task_index = np.zeros(self.num_envs, dtype=np.int64)
            self._streams: list = [None] * self.num_envs  # per sub-env: seed_stream
        self.possible_agents = list(scenario.agent_names)
        self.agents = self.possible_agents
        self.dt = scenario.dt
        self.max_cycles = self.core.max_cycles
        self.autoreset = bool(autoreset)
        c = self.core
        self.single_observation_space = gymnasium.spaces.Box(
            c.obs_low, c.obs_high, dtype=np.float32
        )
        high = c.act_high.astype(np.float32)
        self.single_action_space = gymnasium.spaces.Box(-high, high, dtype=np.float32)
        self._ready = False
        self.render_mode = render_mode
        self.render_size = opts.render_size
        self._history: list[
            np.ndarray
        ] = []  # positions (B, M, dim) after each step, when rendering
        self._since = np.zeros(
            self.num_envs, dtype=np.int64
        )  # where each env's episode starts in it
        self._renderers: dict[int, Any] = {}

    # -- the Policy-facing interface, as in parallel_env ------------------------------
    def observation_layout(self, agent: str | None = None) -> dict[str, slice]:
        """Field name -> slice of the last observation axis."""
        if agent is not None and agent not in self.possible_agents:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return dict(self.core.layout)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """One agent's observation space (the same for every agent), as in PettingZoo."""
        self.observation_layout(agent)
        return self.single_observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """One agent's action space (the same for every agent), as in PettingZoo."""
        self.observation_layout(agent)
        return self.single_action_space

    @property
    def t(self) -> np.ndarray:
        """Each env's time (s), (B,)."""
        return self.core.t

    def scenario_of(self, b: int):
        """Sub-env ``b``'s current task (``scenario`` for one scenario)."""
        return self.core.task_of(b)[0]

    def tubes_of(self, b: int):
        """Sub-env ``b``'s current tubes (a :class:`~stt_env.tubes.TubeSet`)."""
        return self.core.task_of(b)[1]

    # -- API ----------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        """Reset every env: env b seeded ``seed + b`` (default seed: the constructor's, else fresh).

        ``options`` must be None or empty: restart some envs with :meth:`reset_envs` (or use
        :class:`AgentVectorEnv`'s ``reset_mask``).
        """
        if options:
            raise ValueError(
                f"STTVectorEnv.reset takes no options, got {options!r}; restart chosen envs with "
                "reset_envs(env_ids, seeds)"
            )
        seed = check_seed(seed)
        if seed is None:
            seed = self._seed
            self._seed = None  # the constructor's seed serves the first reset only
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0] >> 1)
        return self.reset_envs(np.arange(self.num_envs), [seed + b for b in range(self.num_envs)])

    def reset_envs(self, env_ids, seeds=None) -> tuple[np.ndarray, dict]:
        """Reset envs ``env_ids`` (n,), env ``env_ids[i]`` seeded ``seeds[i]`` (None: continue its
        generator).

        Returns their observations (n, M, obs_dim) and reset infos (dict of (n, M) arrays).
        """
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        if seeds is not None:
            flat = (
                list(seeds)
                if isinstance(seeds, (list, tuple))
                else np.asarray(seeds).reshape(-1).tolist()
            )
            flat = [check_seed(s) for s in flat]
            if len(flat) != env_ids.size:
                raise ValueError(f"reset_envs got {env_ids.size} env ids but {len(flat)} seeds")
        if self.bank is not None:
            rngs = self._draw_tasks(env_ids, None if seeds is None else flat)
        elif seeds is None:
            rngs = [rng or seeding.np_random(None)[0] for rng in self.core.rngs_of(env_ids)]
        else:
            rngs = [seeding.np_random(s)[0] for s in flat]
        score = self.core.reset(env_ids, rngs)
        self._ready = True
        if self.render_mode is not None:
            self._record(env_ids)
        return self.core.observe(env_ids), score.info_arrays()

    def _draw_tasks(self, env_ids: np.ndarray, seeds: list | None) -> list:
        """Bank envs: the episode seeds of envs ``env_ids`` (given, or the next of each env's
        seed stream), their tasks set in the core and the tubes; returns the episodes'
        generators. Checked before anything changes."""
        streams, episode = {}, []
        for i, b in enumerate(env_ids.tolist()):
            s = None if seeds is None else seeds[i]
            if s is None:  # the env's next unseeded reset, as BankParallelEnv.reset()
                stream = streams.get(b) or copy.deepcopy(self._streams[b]) or seed_stream(None)
                s = next_seed(stream)
            else:
                stream = seed_stream(s)
            streams[b] = stream
            episode.append(s)
        index = [self.bank.index(s) for s in episode]
        tasks = [self.bank[i] for i in index]
        self.core.set_tasks(env_ids, tasks)  # ValueError naming an unlike task: nothing changed
        self.tubes.set(env_ids, [t for _, t in tasks])
        self.task_index[env_ids] = index
        for b, stream in streams.items():
            self._streams[b] = stream
            renderer = self._renderers.pop(b, None)  # drawn for the previous task's boxes
            if renderer is not None:
                renderer.close()
        return [seeding.np_random(s)[0] for s in episode]

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance all envs by ``dt`` with ``actions`` (B, M, act_dim); see the module docstring."""
        if not self._ready:
            raise RuntimeError("step() called before reset(); call reset() first")
        check_not_masked(actions, "actions")
        core = self.core
        a = core.action_array(actions)
        score = core.step(a, self.possible_agents)  # NaN / inf: ValueError, nothing changed
        rewards = core.reward(score)
        infos = score.info_arrays()
        terminations, truncations, any_ended = core.agent_episode_ends()
        obs = core.observe()
        if self.render_mode is not None:
            self._record()
        if self.autoreset and any_ended:
            done = terminations[:, 0] | truncations[:, 0]
            ended = np.flatnonzero(done)
            infos["final_obs"] = obs.copy()
            infos["_final"] = done
            new_obs, _ = self.reset_envs(ended)
            obs[ended] = new_obs
        return obs, rewards, terminations, truncations, infos

    # -- rendering (render_mode="rgb_array") ----------------------------------------------
    def _record(self, restarted=None) -> None:
        """Append the positions after a step, or restart the trails of envs ``restarted``."""
        if restarted is None:
            self._history.append(self.core.positions.copy())
            return
        self._since[restarted] = len(self._history)
        self._history.append(self.core.positions.copy())
        keep = int(self._since.min())
        if keep > 0:  # drop what no env's trail reaches back to
            del self._history[:keep]
            self._since -= keep

    def render(self, env_id: int = 0) -> np.ndarray | None:
        """Env ``env_id``'s current state as an (H, W, 3) uint8 frame (``render_mode="rgb_array"``),
        drawn as :meth:`STTParallelEnv.render` draws it (tubes, boxes, agents, trails)."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode at construction"
            )
            return None
        if not self._ready:
            raise RuntimeError("render() called before reset(); call reset() first")
        if (
            isinstance(env_id, bool)
            or not isinstance(env_id, (int, np.integer))
            or not 0 <= env_id < self.num_envs
        ):
            raise ValueError(f"env_id must be an integer in [0, {self.num_envs}), got {env_id!r}")
        b = int(env_id)
        if b not in self._renderers:
            self._renderers[b] = EnvRenderer(_EnvView(self, b))
        return self._renderers[b].render()

    def close(self) -> None:
        """Release the renderers' figures, if any."""
        for r in self._renderers.values():
            r.close()
        self._renderers = {}

    def __repr__(self) -> str:
        return f"STTVectorEnv({self.scenario.name!r}, num_envs={self.num_envs})"


class _EnvView:
    """Env b of a vector env as the renderer reads a parallel env (state, tubes, trail)."""

    def __init__(self, venv: STTVectorEnv, b: int) -> None:
        self._venv, self._b = venv, b
        self.render_mode, self.render_size = venv.render_mode, venv.render_size

    @property
    def scenario(self):
        return self._venv.scenario_of(self._b)

    @property
    def t(self) -> float:
        return float(self._venv.core.steps[self._b] * self._venv.dt)

    @property
    def positions(self) -> np.ndarray:
        return self._venv.core.positions[self._b].copy()

    @property
    def headings(self) -> np.ndarray | None:
        h = self._venv.core.headings
        return None if h is None else h[self._b].copy()

    @property
    def trail(self) -> list[np.ndarray]:
        v = self._venv
        return [p[self._b] for p in v._history[int(v._since[self._b]) :]]

    def _tube_bounds(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self._venv.core.tube_bounds(np.array([float(t)]), [self._b])
        return lo[0], hi[0]


AutoresetMode = gymnasium.vector.AutoresetMode

#: ``autoreset_mode`` spellings accepted besides :class:`gymnasium.vector.AutoresetMode` members.
AUTORESET_MODES = {
    "same-step": AutoresetMode.SAME_STEP,
    "next-step": AutoresetMode.NEXT_STEP,
    "disabled": AutoresetMode.DISABLED,
}


def autoreset_mode(mode: Any) -> gymnasium.vector.AutoresetMode:
    """``mode`` as an :class:`gymnasium.vector.AutoresetMode` (a member, its value or a key of
    :data:`AUTORESET_MODES`); ``ValueError`` naming the choices otherwise."""
    if isinstance(mode, AutoresetMode):
        return mode
    for member in AutoresetMode:
        if mode == member.value:
            return member
    if isinstance(mode, str) and mode in AUTORESET_MODES:
        return AUTORESET_MODES[mode]
    raise ValueError(
        f"autoreset_mode must be one of {list(AUTORESET_MODES)} or a "
        "gymnasium.vector.AutoresetMode, "
        f"got {mode!r}"
    )


class ObsNormalization:
    """The fixed affine map of an observation Box's finite bounds onto [-1, 1] (float32).

    ``normalized = clip(obs * scale + offset, -1, 1)``; apply it at evaluation time to raw
    observations (e.g. from ``parallel_env``) exactly as :class:`AgentVectorEnv` does in
    training. A bound pair with ``high == low`` maps to ``-1 - 2 low`` (a constant field).

    Attributes
    ----------
    scale, offset : ndarray, float32, shape (obs_dim,)
    space : gymnasium.spaces.Box
        The [-1, 1] Box of normalised observations.
    """

    def __init__(self, space: gymnasium.spaces.Box) -> None:
        low, high = space.low.astype(np.float64), space.high.astype(np.float64)
        span = np.where(high > low, high - low, 1.0)
        self.scale = (2.0 / span).astype(np.float32)
        self.offset = (-1.0 - 2.0 * low / span).astype(np.float32)
        ones = np.ones_like(space.low)
        self.space = gymnasium.spaces.Box(-ones, ones, dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalised ``obs`` (..., obs_dim), float32."""
        return np.clip(np.asarray(obs, np.float32) * self.scale + self.offset, -1.0, 1.0)

    def invert(self, normalized: np.ndarray) -> np.ndarray:
        """SI observations (float64) from normalised ones (inside the bounds)."""
        return (np.asarray(normalized, np.float64) - self.offset) / self.scale


class AgentVectorEnv(gymnasium.vector.VectorEnv):
    """A Gymnasium vector env over the B x M agents of an :class:`STTVectorEnv` (parameter sharing).

    ``num_envs = B * M``; row ``b * M + j`` is agent j of env b. Each row's own T-RAS task ends
    with its env's episode; an agent's terminations and truncations follow its env.

    Parameters
    ----------
    venv : STTVectorEnv
        With ``autoreset=True`` for ``"same-step"``, ``autoreset=False`` otherwise.
    normalize : bool
        Map observations affinely from their finite bounds onto [-1, 1]
        (:attr:`normalization`, an :class:`ObsNormalization`; a learner's view: policies
        that read SI fields, like the STT law, use the vector env).
    autoreset_mode : {"same-step", "next-step", "disabled"} or gymnasium.vector.AutoresetMode
        ``"same-step"`` (default here, as before and as SB3 and the shipped recipes expect:
        every step of every row is a real transition): an ended env is reset within the
        step; ``infos["final_obs"]`` (B*M, obs_dim) with ``infos["_final_obs"]`` (B*M,),
        and ``infos["final_info"]`` (the ending step's info arrays) with
        ``infos["_final_info"]``, as Gymnasium's own same-step envs; ``infos["_final"]`` is
        kept as an alias of ``_final_obs``. Unlike Gymnasium's, the top-level ``infos`` of an
        ended row describe the ending step (like ``final_info``), not the reset.
        ``"next-step"`` (Gymnasium's default, needed by its observation wrappers such as
        ``NormalizeObservation``): a step that ends an episode returns its last observation;
        the next step resets that env instead of stepping it (its actions are ignored,
        reward 0, flags False). Episodes are identical to same-step mode's: the idle step
        draws nothing from the env's generator. ``"disabled"``: ended envs wait for
        ``reset(options={"reset_mask": ...})``.
    """

    def __init__(
        self,
        venv: STTVectorEnv,
        normalize: bool = False,
        autoreset_mode: Any = AutoresetMode.SAME_STEP,
    ) -> None:
        mode = globals()["autoreset_mode"](autoreset_mode)
        if not isinstance(venv, STTVectorEnv):
            raise TypeError(f"AgentVectorEnv wraps an STTVectorEnv, got {type(venv).__name__}")
        if venv.autoreset != (mode == AutoresetMode.SAME_STEP):
            need = "autoreset=True" if mode == AutoresetMode.SAME_STEP else "autoreset=False"
            raise ValueError(
                f"AgentVectorEnv with autoreset_mode={mode.value!r} needs an STTVectorEnv "
                f"with {need}"
            )
        if not isinstance(normalize, (bool, np.bool_)):
            raise ValueError(f"normalize must be True or False, got {normalize!r}")
        self.venv = venv
        self.metadata = {
            "autoreset_mode": mode,
            "render_modes": list(venv.metadata["render_modes"]),
            "render_fps": venv.metadata["render_fps"],
        }
        self.render_mode = venv.render_mode
        M = len(venv.possible_agents)
        self.num_envs = venv.num_envs * M
        self.normalize = bool(normalize)
        self.normalization = (
            ObsNormalization(venv.single_observation_space) if self.normalize else None
        )
        space = self.normalization.space if self.normalize else venv.single_observation_space
        self.single_observation_space = space
        self.single_action_space = venv.single_action_space
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )
        self._shape = (venv.num_envs, M)
        self._pending = np.zeros(venv.num_envs, bool)  # next-step: envs to reset at the next step
        self._obs: np.ndarray | None = None
        self._infos: dict | None = None

    @property
    def autoreset_mode(self) -> gymnasium.vector.AutoresetMode:
        """The autoreset mode (also ``metadata["autoreset_mode"]``)."""
        return self.metadata["autoreset_mode"]

    def reset(
        self, *, seed: int | list | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        """Reset every env, or those of ``options["reset_mask"]``, as ``VectorEnv.reset`` does.

        ``seed``: an int k (env b seeded k + b, as :meth:`STTVectorEnv.reset`), None, or a list
        of ``num_envs`` seeds (int or None), one per row; the M rows of an env must agree.
        ``options["reset_mask"]``: bool (num_envs,), at least one True, the M rows of an env
        agreeing; only those envs restart (the others keep their observations and infos).
        Other option keys are refused (``ValueError``).
        """
        B, M = self._shape
        options = {} if options is None else options
        if not isinstance(options, dict) or set(options) - {"reset_mask"}:
            raise ValueError(
                f"options must be a dict with at most the key 'reset_mask', got {options!r}"
            )
        seeds = self._env_seeds(seed)
        mask = options.get("reset_mask")
        if mask is None:
            if isinstance(seeds, list):
                obs, infos = self._restart(np.arange(B), seeds)
            else:
                obs, infos = self.venv.reset(seed=seeds)
            self._pending[:] = False
            self._obs, self._infos = self._obs_rows(obs), self._flat(infos)
            return self._obs.copy(), dict(self._infos)
        envs = self._env_mask(mask)
        if self._obs is None:
            raise RuntimeError("reset(options={'reset_mask': ...}) needs a full reset() first")
        ids = np.flatnonzero(envs)
        if isinstance(seeds, list):
            chosen = [seeds[b] for b in ids]
        elif seeds is not None:
            chosen = [seeds + int(b) for b in ids]
        else:
            chosen = None
        obs, infos = self._restart(ids, chosen)
        self._pending[ids] = False
        rows = (ids[:, None] * M + np.arange(M)).reshape(-1)
        self._obs = self._obs.copy()  # arrays handed out before stay as they were
        self._obs[rows] = self._obs_rows(obs)
        self._infos = {k: v.copy() for k, v in self._infos.items()}
        for key, value in self._flat(infos).items():
            if key in self._infos:
                self._infos[key][rows] = value
        return self._obs.copy(), dict(self._infos)

    def _restart(self, ids: np.ndarray, seeds: list | None) -> tuple[np.ndarray, dict]:
        """Reset envs ``ids``: env ``ids[i]`` seeded ``seeds[i]``, or continuing its generator where
        that is None (or ``seeds`` is None). Returns (n, M, obs_dim) and (n, M) info arrays in
        ``ids`` order."""
        if seeds is None or all(s is None for s in seeds):
            return self.venv.reset_envs(ids)
        if all(s is not None for s in seeds):
            return self.venv.reset_envs(ids, seeds)
        parts = [
            self.venv.reset_envs([b]) if s is None else self.venv.reset_envs([b], [s])
            for b, s in zip(ids, seeds)
        ]
        obs = np.concatenate([p[0] for p in parts])
        return obs, {k: np.concatenate([p[1][k] for p in parts]) for k in parts[0][1]}

    def _env_seeds(self, seed: Any) -> int | list | None:
        B, M = self._shape
        if seed is None or not isinstance(seed, (list, tuple, np.ndarray)):
            return check_seed(seed)
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(
                f"reset(seed=[...]) needs {self.num_envs} seeds (one per row), got {len(seeds)}"
            )
        seeds = [check_seed(s) for s in seeds]
        out = []
        for b in range(B):
            row = seeds[b * M : (b + 1) * M]
            if any(s != row[0] for s in row):
                raise ValueError(
                    f"rows {b * M}..{b * M + M - 1} are the agents of env {b} and share its "
                    "generator; "
                    f"their seeds must agree, got {row}"
                )
            out.append(row[0])
        return out

    def _env_mask(self, mask: Any) -> np.ndarray:
        B, M = self._shape
        arr = np.asarray(mask)
        if arr.dtype != np.bool_ or arr.shape != (self.num_envs,):
            raise ValueError(
                f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got "
                f"{arr.dtype} {arr.shape}"
            )
        if not arr.any():
            raise ValueError("options['reset_mask'] must have at least one True entry")
        per_env = arr.reshape(B, M)
        bad = np.flatnonzero(per_env.any(axis=1) != per_env.all(axis=1))
        if bad.size:
            b = int(bad[0])
            raise ValueError(
                f"options['reset_mask'] rows {b * M}..{b * M + M - 1} are the agents of env {b}; "
                "they "
                f"must all be True or all False, got {per_env[b].tolist()}"
            )
        return per_env[:, 0].copy()

    def step(self, actions: np.ndarray):
        if self._obs is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        a = np.asarray(actions)
        check_not_masked(actions, "actions")
        if a.size != self.num_envs * self.venv.single_action_space.shape[0]:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {a.shape}")
        a = a.reshape(*self._shape, -1)
        mode = self.autoreset_mode
        due = np.flatnonzero(self._pending) if mode == AutoresetMode.NEXT_STEP else np.zeros(0, int)
        if due.size:
            a = a.copy()
            a[due] = 0.0  # ignored: these envs are reset instead of stepped
            saved = [self.venv.core.rng(int(b)).bit_generator.state for b in due]
        obs, rew, term, trunc, infos = self.venv.step(a)
        if due.size:  # undo the idle step's draws, then restart as same-step mode would have
            for b, state in zip(due, saved):
                self.venv.core.rng(int(b)).bit_generator.state = state
            new_obs, new_infos = self.venv.reset_envs(due)
            obs[due] = new_obs
            rew[due] = 0.0
            term[due] = False
            trunc[due] = False
            for key, value in new_infos.items():
                infos[key][due] = value
        if mode == AutoresetMode.NEXT_STEP:
            self._pending = term[:, 0] | trunc[:, 0]
        flat = self._flat(infos)
        if "final_obs" in flat:  # same-step: Gymnasium's keys
            flat["_final_obs"] = flat["_final"]
            flat["final_info"] = {
                k: v for k, v in flat.items() if not k.startswith(("final_", "_final"))
            }
            flat["_final_info"] = flat["_final"]
        self._obs, self._infos = (
            self._obs_rows(obs),
            {k: v for k, v in flat.items() if not k.startswith(("final_", "_final"))},
        )
        return self._obs.copy(), rew.reshape(-1), term.reshape(-1), trunc.reshape(-1), flat

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Raw observations (..., obs_dim) as returned here (normalised if ``normalize``)."""
        return self.normalization(obs) if self.normalize else np.asarray(obs, np.float32)

    def _obs_rows(self, obs: np.ndarray) -> np.ndarray:
        """(B*M, obs_dim) rows, mapped onto [-1, 1] when normalising."""
        return self.normalize_obs(obs.reshape(-1, obs.shape[-1]))

    def _flat(self, infos: dict) -> dict:
        out = {}
        M = self._shape[1]
        for key, value in infos.items():
            if key == "final_obs":
                out[key] = self._obs_rows(value)
            elif key == "_final":
                out[key] = np.repeat(value, M)
            else:
                out[key] = value.reshape(-1)
        return out

    def render(self) -> "_Frames | None":
        """``render_mode="rgb_array"``: one frame per row (a lazy sequence; the M rows of an env
        share its frame, drawn once per step), as Gymnasium's vector ``RecordVideo`` expects."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode at construction"
            )
            return None
        return _Frames(self.venv, self._shape[1])

    def close_extras(self, **kwargs: Any) -> None:
        self.venv.close()


class _Frames(Sequence):
    """Row i's frame = env i // M's, drawn on first access and shared by its rows."""

    def __init__(self, venv: STTVectorEnv, rows_per_env: int) -> None:
        self._venv, self._m, self._cache = venv, rows_per_env, {}

    def __len__(self) -> int:
        return self._venv.num_envs * self._m

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(f"frame index {i} out of range for {len(self)} rows")
        b = (i % len(self)) // self._m
        if b not in self._cache:
            self._cache[b] = self._venv.render(b)
        return self._cache[b]


def vector_env(
    scenario: str | Scenario | TaskBank = "omni4",
    num_envs: int = 1,
    seed: int | None = None,
    **options: Any,
) -> STTVectorEnv:
    """B = ``num_envs`` envs of ``scenario`` (a name, a Scenario, or a TaskBank: a fresh task
    per episode) as arrays (see :class:`STTVectorEnv`)."""
    return STTVectorEnv(scenario, num_envs, seed, **options)
