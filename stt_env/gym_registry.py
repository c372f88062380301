"""Gymnasium registry entries: ``gymnasium.make_vec("stt_env/omni4-v0", num_envs=B)``.

Every registered scenario is ``stt_env/<name>-v0`` and every suite entry
``stt_env/<suite>.<entry>-v<N>`` (suite ``standard-v0`` -> ``stt_env/standard.rush4-v0``).
``gymnasium.make_vec(id, num_envs=B, **kwargs)`` returns an
:class:`~stt_env.vector.AgentVectorEnv` over B copies of the task, i.e. ``B * M`` rows (one
per agent, parameter sharing), in Gymnasium's default ``"next-step"`` autoreset mode unless
``autoreset_mode`` says otherwise; ``kwargs`` are :func:`make_agent_vector_env`'s. A task has
several agents, so ``gymnasium.make(id)`` (one agent's env) is refused with a pointer to
``make_vec`` and to ``stt_env.parallel_env`` (PettingZoo, registered under the same ids).
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium
from gymnasium.envs.registration import registry

from .scenarios import SCENARIOS, Scenario
from .suites import SUITES, get_suite
from .vector import AgentVectorEnv, vector_env
from .vector import autoreset_mode as _autoreset_mode

__all__ = [
    "make_agent_vector_env",
    "make_suite_entry_vector_env",
    "register_gymnasium",
    "suite_entry_ids",
]


def make_agent_vector_env(
    num_envs: int = 1,
    scenario: str | Scenario = "omni4",
    seed: int | None = None,
    normalize: bool = False,
    autoreset_mode: Any = "next-step",
    render_mode: str | None = None,
    **options: Any,
) -> AgentVectorEnv:
    """:class:`AgentVectorEnv` over ``num_envs`` copies of ``scenario`` (``num_envs * M`` rows).

    ``autoreset_mode`` defaults to ``"next-step"``, Gymnasium's default, which its observation
    wrappers (``NormalizeObservation``, ...) require; ``"same-step"`` gives the shipped RL
    recipes' convention. ``options`` are :class:`~stt_env.options.EnvOptions`.
    """
    mode = _autoreset_mode(autoreset_mode)
    venv = vector_env(
        scenario,
        num_envs,
        seed=seed,
        autoreset=mode == gymnasium.vector.AutoresetMode.SAME_STEP,
        render_mode=render_mode,
        **options,
    )
    return AgentVectorEnv(venv, normalize=normalize, autoreset_mode=mode)


def make_suite_entry_vector_env(
    num_envs: int = 1, suite: str = "standard-v0", entry: str = "rush4", **kwargs: Any
) -> AgentVectorEnv:
    """:func:`make_agent_vector_env` for a suite entry: its scenario, shipped tubes and env options
    (``kwargs`` may override the options, e.g. ``disturbance``)."""
    found = {e.name: e for e in get_suite(suite).entries}
    if entry not in found:
        raise ValueError(f"suite {suite!r} has no entry {entry!r}; entries: {sorted(found)}")
    e = found[entry]
    options = {**e.env, "tubes": e.tubes(), **kwargs}
    options.setdefault("seed", e.seed)
    return make_agent_vector_env(num_envs, e.scenario, **options)


def refuse_single_env(**kwargs: Any) -> None:
    """``gymnasium.make`` entry point: an STT task has several agents, so there is no single env."""
    raise gymnasium.error.Error(
        "stt_env tasks are multi-agent: use gymnasium.make_vec(id, num_envs=B) (an AgentVectorEnv "
        "with one row per agent) or stt_env.parallel_env(scenario) (PettingZoo); gymnasium.make "
        "has no single-agent view"
    )


def suite_entry_ids(suite: str) -> dict[str, str]:
    """Entry name -> Gymnasium id (``stt_env/<suite base>.<entry>-v<N>``) of suite ``suite``."""
    m = re.fullmatch(r"(.+)-v(\d+)", suite)
    base, version = (m.group(1), int(m.group(2))) if m else (suite, 0)
    return {e.name: f"stt_env/{base}.{e.name}-v{version}" for e in get_suite(suite).entries}


def register_gymnasium(names: Any = None, suites: Any = None) -> list[str]:
    """Register scenarios (default: all of :data:`SCENARIOS`) and suite entries (default: all of
    :data:`SUITES`) with Gymnasium's registry; returns the ids. Called when stt_env is imported."""
    ids = []
    for name in SCENARIOS if names is None else names:
        env_id = f"stt_env/{name}-v0"
        if env_id not in registry:
            gymnasium.register(
                env_id,
                entry_point=refuse_single_env,
                vector_entry_point=make_agent_vector_env,
                kwargs={"scenario": name},
            )
        ids.append(env_id)
    for suite in SUITES if suites is None else suites:
        for entry, env_id in suite_entry_ids(suite).items():
            if env_id not in registry:
                gymnasium.register(
                    env_id,
                    entry_point=refuse_single_env,
                    vector_entry_point=make_suite_entry_vector_env,
                    kwargs={"suite": suite, "entry": entry},
                )
            ids.append(env_id)
    return ids


register_gymnasium()
