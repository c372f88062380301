"""A PettingZoo parallel env playing a fresh verified task of a task bank every episode.

``reset(seed=k)`` draws ``bank.draw(k)`` (the same task for the same seed) and resets an
:class:`~stt_env.environment.STTParallelEnv` of that task and its bank tubes with seed
``k``; without a seed the next seed comes from the env's own generator, seeded by the last
seeded reset (randomly if there was none), so the same seed starts the same sequence of
tasks. Tubes are in the observation exactly as in the single-task env (``obs_tube`` and the
other options are passed through). The observation and action spaces are those of
the bank's first task, fixed at construction; every drawn task must have the same spaces
(same agent count, arena and obstacle count: true of a bank built from one
:class:`~stt_env.task_bank.BankSpec`), else ``ValueError``.

:func:`parallel_env` (``stt_env.parallel_env``) builds this env for a bank and the
single-task env otherwise; ``stt_env.vector_env(bank, B)`` is its vector form.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from .environment import STTParallelEnv, check_seed
from .environment import parallel_env as scenario_env
from .scenarios import Scenario
from .task_bank import SEED_STREAM, TaskBank, next_seed, seed_stream

__all__ = ["BankParallelEnv", "SEED_STREAM", "parallel_env"]

#: Envs kept built (one per recently drawn task).
CACHED_ENVS = 64


class BankParallelEnv(ParallelEnv):
    """Parallel env over a task bank (see the module docstring).

    Parameters
    ----------
    bank : TaskBank
    render_mode : {None, "human", "rgb_array"}
        Fixed at construction.
    **options
        :class:`stt_env.options.EnvOptions` except ``tubes`` (the bank's are used).
    """

    metadata = {**STTParallelEnv.metadata, "name": "stt_env_bank_v0"}

    def __init__(self, bank: TaskBank, render_mode: str | None = None, **options: Any) -> None:
        if not isinstance(bank, TaskBank):
            raise TypeError(f"bank must be a TaskBank, got {type(bank).__name__}")
        if "tubes" in options:
            raise TypeError(
                "BankParallelEnv takes each task's tubes from the bank; do not pass tubes="
            )
        self.bank = bank
        self.render_mode = render_mode
        self._options = dict(options)
        self._envs: dict[int, STTParallelEnv] = {}
        first = self._env(0)
        self.possible_agents = list(first.possible_agents)
        self.observation_spaces = dict(first.observation_spaces)
        self.action_spaces = dict(first.action_spaces)
        self.env: STTParallelEnv = first
        self.task_index: int | None = None
        self.np_random: np.random.Generator | None = None

    def _env(self, i: int) -> STTParallelEnv:
        if i not in self._envs:
            scenario, tubes = self.bank[i]
            env = STTParallelEnv(scenario, self.render_mode, tubes=tubes, **self._options)
            if hasattr(self, "observation_spaces"):
                self._same_spaces(i, env)
            if len(self._envs) >= CACHED_ENVS:
                self._envs.pop(next(iter(self._envs)))
            self._envs[i] = env
        return self._envs[i]

    def _same_spaces(self, i: int, env: STTParallelEnv) -> None:
        if list(env.possible_agents) != self.possible_agents:
            raise ValueError(
                f"bank task {i} has agents {env.possible_agents}, not {self.possible_agents}"
            )
        for a in self.possible_agents:
            if (
                env.observation_spaces[a] != self.observation_spaces[a]
                or env.action_spaces[a] != self.action_spaces[a]
            ):
                raise ValueError(
                    f"bank task {i} ({env.scenario.name}) has other spaces than task 0"
                )

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.action_spaces[agent]

    @property
    def agents(self) -> list[str]:
        return self.env.agents

    @property
    def scenario(self):
        """The scenario of the current episode."""
        return self.env.scenario

    @property
    def tubes(self):
        """The tubes of the current episode."""
        return self.env.tubes

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw the task of ``seed`` and start an episode of it (seed int >= 0 or None)."""
        seed = check_seed(seed)
        if seed is None:
            if self.np_random is None:
                self.np_random = seed_stream(None)
            seed = next_seed(self.np_random)
        else:  # later unseeded resets continue from here: the same tasks after the same seed
            self.np_random = seed_stream(seed)
        self.task_index = self.bank.index(seed)
        self.env = self._env(self.task_index)
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        return self.env.step(actions)

    def state(self) -> np.ndarray:
        return self.env.state()

    def render(self):
        return self.env.render()

    def close(self) -> None:
        for env in self._envs.values():
            env.close()


def parallel_env(
    scenario: str | Scenario | TaskBank = "omni4", render_mode: str | None = None, **options: Any
) -> STTParallelEnv | BankParallelEnv:
    """The PettingZoo parallel env of ``scenario``: a :class:`BankParallelEnv` (a fresh task per
    episode) for a :class:`~stt_env.task_bank.TaskBank`, else
    :func:`stt_env.environment.parallel_env` (one registered name or Scenario)."""
    if isinstance(scenario, TaskBank):
        return BankParallelEnv(scenario, render_mode, **options)
    return scenario_env(scenario, render_mode, **options)
