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

from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding

from .core import BatchCore
from .environment import check_control_period, check_not_masked, check_seed, check_task_options, resolve_scenario
from .options import EnvOptions
from .scenarios import Scenario

__all__ = ["STTVectorEnv", "AgentVectorEnv", "vector_env", "MAX_NUM_ENVS"]

#: Most envs in one vector env (each holds its agents' state, tubes and scores as arrays).
MAX_NUM_ENVS = 2**20


class STTVectorEnv:
    """``num_envs`` envs of one scenario as arrays (see the module docstring).

    Parameters
    ----------
    scenario : str or Scenario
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
    single_observation_space, single_action_space : gymnasium.spaces.Box
        One agent's spaces (shared by all agents; also ``observation_space(agent)`` and
        ``action_space(agent)``, as in PettingZoo).
    """

    metadata = {"autoreset_mode": "same-step"}

    def __init__(self, scenario: str | Scenario = "omni4", num_envs: int = 1, seed: int | None = None,
                 autoreset: bool = True, **options: Any) -> None:
        scenario = resolve_scenario(scenario)
        opts = EnvOptions.from_kwargs(options)
        if opts.reward_fn is not None:
            raise ValueError("reward_fn is a parallel_env option; the vector env returns the default reward "
                             "(compute your own from the info arrays)")
        self._seed = check_seed(seed)
        check_task_options(scenario, opts)
        if isinstance(num_envs, (int, np.integer)) and not isinstance(num_envs, bool) and num_envs > MAX_NUM_ENVS:
            raise ValueError(f"num_envs must be at most {MAX_NUM_ENVS} (vector.MAX_NUM_ENVS), got {num_envs}")
        try:
            self.core = BatchCore(scenario, num_envs, opts)
        except MemoryError:
            raise MemoryError(f"not enough memory for num_envs={num_envs} envs of {scenario.name!r}; "
                              "use fewer envs") from None
        check_control_period(scenario, self.core.tubes)
        self.scenario = scenario
        self.options = opts
        self.tubes = self.core.tubes
        self.num_envs = self.core.num_envs
        self.possible_agents = list(scenario.agent_names)
        self.agents = self.possible_agents
        self.dt = scenario.dt
        self.max_cycles = self.core.max_cycles
        self.autoreset = bool(autoreset)
        c = self.core
        self.single_observation_space = gymnasium.spaces.Box(c.obs_low, c.obs_high, dtype=np.float32)
        high = c.act_high.astype(np.float32)
        self.single_action_space = gymnasium.spaces.Box(-high, high, dtype=np.float32)
        self._ready = False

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

    # -- API ----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Reset every env: env b seeded ``seed + b`` (``seed`` default: the constructor's, else fresh)."""
        seed = check_seed(seed)
        if seed is None:
            seed = self._seed
            self._seed = None  # the constructor's seed serves the first reset only
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0] >> 1)
        return self.reset_envs(np.arange(self.num_envs), [seed + b for b in range(self.num_envs)])

    def reset_envs(self, env_ids, seeds=None) -> tuple[np.ndarray, dict]:
        """Reset envs ``env_ids`` (n,), env ``env_ids[i]`` seeded ``seeds[i]`` (None: continue its generator).

        Returns their observations (n, M, obs_dim) and reset infos (dict of (n, M) arrays).
        """
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        if seeds is None:
            rngs = [self.core.rng(int(b)) or seeding.np_random(None)[0] for b in env_ids]
        else:
            flat = list(seeds) if isinstance(seeds, (list, tuple)) else np.asarray(seeds).reshape(-1).tolist()
            rngs = [seeding.np_random(check_seed(s))[0] for s in flat]
            if len(rngs) != env_ids.size:
                raise ValueError(f"reset_envs got {env_ids.size} env ids but {len(rngs)} seeds")
        score = self.core.reset(env_ids, rngs)
        self._ready = True
        return self.core.observe(env_ids), score.info_arrays()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance all envs by ``dt`` with ``actions`` (B, M, act_dim); see the module docstring."""
        if not self._ready:
            raise RuntimeError("step() called before reset(); call reset() first")
        check_not_masked(actions, "actions")
        a = self.core.check_actions(actions, self.possible_agents)
        score = self.core.step(a)
        rewards = self.core.reward(score)
        infos = score.info_arrays()
        terminated, truncated = self.core.episode_end()
        done = terminated | truncated
        B, M = rewards.shape
        terminations = np.repeat(terminated[:, None], M, axis=1)
        truncations = np.repeat(truncated[:, None], M, axis=1)
        obs = self.core.observe()
        if self.autoreset and done.any():
            ended = np.flatnonzero(done)
            infos["final_obs"] = obs.copy()
            infos["_final"] = done.copy()
            new_obs, _ = self.reset_envs(ended)
            obs[ended] = new_obs
        return obs, rewards, terminations, truncations, infos

    def close(self) -> None:
        """Nothing to release."""

    def __repr__(self) -> str:
        return f"STTVectorEnv({self.scenario.name!r}, num_envs={self.num_envs})"


class AgentVectorEnv(gymnasium.vector.VectorEnv):
    """A Gymnasium vector env over the B x M agents of an :class:`STTVectorEnv` (parameter sharing).

    ``num_envs = B * M``; row ``b * M + j`` is agent j of env b. Autoreset is same-step
    (``metadata["autoreset_mode"]``); ``infos`` are flat (B*M,) arrays, with ``final_obs``
    (B*M, obs_dim) and ``_final`` (B*M,) after an episode end. Each row's own T-RAS task ends
    with its env's episode; an agent's terminations and truncations follow its env. With
    ``normalize=True`` observations are mapped affinely from their finite bounds onto [-1, 1]
    (a learner's view; policies that read SI fields, like the STT law, use the vector env).
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(self, venv: STTVectorEnv, normalize: bool = False) -> None:
        if not venv.autoreset:
            raise ValueError("AgentVectorEnv needs an STTVectorEnv with autoreset=True")
        self.venv = venv
        M = len(venv.possible_agents)
        self.num_envs = venv.num_envs * M
        space = venv.single_observation_space
        self.normalize = bool(normalize)
        if self.normalize:  # affine map of the finite bounds onto [-1, 1]
            low, high = space.low.astype(np.float64), space.high.astype(np.float64)
            span = np.where(high > low, high - low, 1.0)
            self._scale, self._offset = (2.0 / span).astype(np.float32), (-1.0 - 2.0 * low / span).astype(np.float32)
            ones = np.ones_like(space.low)
            space = gymnasium.spaces.Box(-ones, ones, dtype=np.float32)
        self.single_observation_space = space
        self.single_action_space = venv.single_action_space
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._shape = (venv.num_envs, M)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        obs, infos = self.venv.reset(seed=seed)
        return self._obs(obs), self._flat(infos)

    def step(self, actions: np.ndarray):
        a = np.asarray(actions).reshape(*self._shape, -1)
        obs, rew, term, trunc, infos = self.venv.step(a)
        return self._obs(obs), rew.reshape(-1), term.reshape(-1), trunc.reshape(-1), self._flat(infos)

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        """(B*M, obs_dim) rows, mapped onto [-1, 1] when normalising."""
        flat = obs.reshape(self.num_envs, -1)
        if self.normalize:
            flat = np.clip(flat * self._scale + self._offset, -1.0, 1.0)
        return flat

    def _flat(self, infos: dict) -> dict:
        out = {}
        M = self._shape[1]
        for key, value in infos.items():
            if key == "final_obs":
                out[key] = self._obs(value)
            elif key == "_final":
                out[key] = np.repeat(value, M)
            else:
                out[key] = value.reshape(-1)
        return out

    def close_extras(self, **kwargs: Any) -> None:
        self.venv.close()


def vector_env(scenario: str | Scenario = "omni4", num_envs: int = 1, seed: int | None = None,
               **options: Any) -> STTVectorEnv:
    """B = ``num_envs`` envs of ``scenario`` as arrays (see :class:`STTVectorEnv`)."""
    return STTVectorEnv(scenario, num_envs, seed, **options)
