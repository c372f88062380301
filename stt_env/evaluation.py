"""Score any policy on a scenario: seeded rollouts, per-episode records and a summary.

``evaluate(policy, scenario, episodes, seed, workers)`` runs episode ``i`` with
``env.reset(seed=seed + i)`` on a fresh copy of the policy, so results depend only on
the seeds: ``workers > 1`` (processes; "fork" on Linux, else "spawn"), ``num_envs > 1`` (the
vector env) and ``backend="ray"`` (Ray tasks, :mod:`stt_env.ray_backend`) give exactly the
records of ``workers = 1``. A policy that raises, or whose action the environment rejects, fails
only its own episode; the error string is kept in :attr:`EpisodeRecord.error`.

The layers below: :mod:`stt_env.policy_registry` resolves the policy, :mod:`stt_env.rollout`
plays and scores the episodes (one :class:`~stt_env.rollout.RolloutTask`), :mod:`stt_env.execution`
and :mod:`stt_env.ray_backend` run its chunks, :mod:`stt_env.results` holds the records.

Metrics are read from the environment's per-step ``info`` (the info keys in
docs/environment.md): ``in_tube``, ``in_target``, ``reached``, ``reach_time``, ``contact`` (a
contact code of :mod:`stt_env.dynamics.contacts`: 4 = another agent), ``unsafe``,
``min_separation``, ``effort``, ``cost`` and, at the last step, ``tras_satisfied``.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

import numpy as np

from .execution import Backend, InProcess, ProcessPool, check_picklable, split
from .policy_registry import policy_label, resolve_policy
from .progress import ProgressBar
from .ray_backend import RayBackend, import_ray
from .results import SUMMARY_FIELDS, EpisodeRecord, EvalResult, summarize
from .rollout import RolloutTask, run_episode
from .scenarios import Scenario, get_scenario

__all__ = [
    "evaluate",
    "EvalResult",
    "EpisodeRecord",
    "resolve_policy",
    "policy_label",
    "summarize",
    "run_episode",
    "make_backend",
    "SUMMARY_FIELDS",
    "BACKENDS",
]

#: Where :func:`evaluate` runs the episodes, with the meaning of ``workers`` there.
BACKENDS = {
    "local": "this process (workers=1, or num_envs>1 on the vector env) or a pool of workers "
    "processes",
    "ray": "Ray tasks, 2 x workers chunks of episodes (each on the vector env with num_envs>1), on "
    "the cluster the caller connected to with ray.init(address=...) or a local Ray with "
    "num_cpus=workers",
}


def make_backend(name: str, workers: int) -> Backend:
    """The :class:`~stt_env.execution.Backend` named in :data:`BACKENDS` for ``workers``."""
    if name == "ray":
        return RayBackend(workers)
    return InProcess() if workers == 1 else ProcessPool(workers)


def evaluate(
    policy: Any,
    scenario: Scenario | str = "omni4",
    episodes: int = 10,
    seed: int = 0,
    workers: int = 1,
    *,
    num_envs: int = 1,
    backend: str = "local",
    progress: bool | None = None,
    record_trajectories: bool = False,
    env_fn: Callable[..., Any] | None = None,
    label: str | None = None,
    **env_options: Any,
) -> EvalResult:
    """Run ``episodes`` seeded episodes of ``policy`` on ``scenario`` and score them.

    Parameters
    ----------
    policy : str, Policy, callable or class
        A registry name (``"stt"``, ``"go_to_goal"``, ``"potential_field"``, ``"cbf"``,
        ``"random"``), an import path ``"pkg.module:Name"`` or ``"file.py:Name"``, a
        Policy object (deep-copied for every episode), a plain callable
        ``obs -> actions`` or a policy class. With ``workers > 1`` or ``backend="ray"`` it
        must be picklable.
    scenario : Scenario or str
        The task (a registered name or a Scenario).
    episodes : int
        Number of episodes (>= 1); episode ``i`` resets the env with ``seed + i``.
    seed : int
        Seed of the first episode.
    workers : int
        Processes (>= 1); with ``backend="ray"``, the episodes are split into ``2 * workers``
        Ray tasks (and a local Ray started here gets ``num_cpus=workers``). Results are
        identical for any value.
    num_envs : int
        Episodes run side by side on the vector env (>= 1; with the default ``env_fn``, and
        with ``workers=1`` on the local backend, or inside each task with ``backend="ray"``);
        results are identical for any value. A policy with ``act_batch`` is called once per
        step for all of them.
    backend : {"local", "ray"}
        ``"local"`` (default): this process or a local process pool. ``"ray"``: Ray remote
        tasks (:mod:`stt_env.ray_backend`) on the cluster of an earlier
        ``ray.init(address=...)``, else on a local Ray started here with ``num_cpus=workers``
        that stays up for later calls until the interpreter exits or ``ray.shutdown()``.
        Needs ``pip install ray``. Records are identical to the local backend's.
    progress : bool, optional
        Draw a progress bar on stderr; default: when stderr is a terminal.
    record_trajectories : bool
        Keep each episode's positions in :attr:`EpisodeRecord.trajectory`.
    env_fn : callable, optional
        ``env_fn(scenario, **env_options) -> ParallelEnv``; default ``stt_env.parallel_env``.
        Must be picklable (module level) with ``workers > 1`` or ``backend="ray"``.
    label : str, optional
        Name for the result; default derived from ``policy``.
    **env_options
        Passed to the environment factory.

    Returns
    -------
    EvalResult
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {sorted(BACKENDS)}")
    if num_envs > 1 and env_fn is not None:
        raise ValueError(
            f"num_envs={num_envs} runs on the vector env, which has no env_fn: use num_envs=1 with "
            "env_fn"
        )
    if num_envs > 1 and workers > 1 and backend == "local":
        raise ValueError(
            f"num_envs={num_envs} runs on the vector env in this process: use it with workers=1 "
            f"(or with backend='ray', where each task runs its episodes on the vector env)"
        )
    if backend == "ray":
        import_ray()  # ImportError naming the install command, before anything runs
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(scenario, Scenario):
        raise TypeError(
            f"scenario must be a Scenario or a registered name, got {type(scenario).__name__}"
        )
    factory = resolve_policy(
        policy
    )  # fail fast on a bad spec or constructor, before any process starts
    try:
        factory()
    except Exception as exc:  # noqa: BLE001 - a constructor may raise anything
        raise ValueError(
            f"cannot create policy {policy_label(policy)!r}: {type(exc).__name__}: {exc}"
        ) from exc
    episodes, workers, seed = int(episodes), int(workers), int(seed)
    task = RolloutTask(
        policy, scenario, seed, env_fn, dict(env_options), bool(record_trajectories), int(num_envs)
    )
    if backend == "ray":
        check_picklable(task, "with backend='ray'")  # before a progress bar or a Ray start
    label = label or policy_label(policy)
    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = ProgressBar(episodes, label, show)
    chunks = (
        [list(range(episodes))]
        if backend == "local" and workers == 1
        else split(episodes, 2 * workers)
    )
    records = make_backend(backend, workers).run(task, chunks, bar)
    return EvalResult(label, scenario.name, records)
