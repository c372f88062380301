"""Episodes of :func:`stt_env.evaluate` as Ray tasks: ``evaluate(..., backend="ray")``.

The episodes are split into contiguous chunks (twice as many as ``workers``, at most one per
episode); each chunk is one Ray task (``num_cpus=1``) that builds its own env and policy and
returns its :class:`~stt_env.evaluation.EpisodeRecord` list. Episode ``i`` is reset with
``seed + i`` on a fresh policy wherever it runs, so the records, sorted by index, are those
of ``workers=1``. With ``num_envs > 1`` a task runs its chunk on the vector env with that many
slots (:func:`stt_env.vector_evaluation.run_vector`; same records again).

Ray is imported only here. When Ray is already initialised (``ray.init(address=...)`` by the
caller, for a cluster) the tasks go there and nothing is started or stopped; with
``RAY_ADDRESS`` set, ``evaluate`` connects there itself. Otherwise a new local instance is
started with ``num_cpus=workers``, no dashboard and the workers' logs kept out of the
driver's output; it stays up for later calls in the same process (a second ``evaluate`` or
a :func:`stt_env.compare.compare` over several policies pays the start-up once) and stops when the
interpreter exits (Ray's own exit hook) or on ``ray.shutdown()``.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .evaluation import EpisodeRecord, _run_chunk, resolve_policy
from .scenarios import Scenario

__all__ = ["import_ray", "ensure_ray", "run_ray", "RAY_HINT"]

#: How to get Ray, for the error message.
RAY_HINT = "pip install ray (or the extra: pip install 'stt_env[ray]')"


def import_ray() -> Any:
    """The ``ray`` module; ``ImportError`` naming the install command when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"backend='ray' needs Ray, which is not installed: {RAY_HINT} ({exc})") from None
    return ray


def _ray_chunk(shared: tuple, indices: Sequence[int]) -> list[EpisodeRecord]:
    """One Ray task: episodes ``indices`` (contiguous) on one env, or on the vector env with ``num_envs`` slots.

    ``shared`` = ``(spec, scenario, seed, env_fn, env_options, record, num_envs)``, put in the
    object store once for all tasks.
    """
    spec, scenario, seed, env_fn, env_options, record, num_envs = shared
    if num_envs > 1 and len(indices) > 1:
        from .vector_evaluation import run_vector

        first = int(indices[0])
        records = run_vector(resolve_policy(spec), scenario, len(indices), seed + first, num_envs, record,
                             dict(env_options))
        for r in records:
            r.index += first
        return records
    return _run_chunk(spec, scenario, indices, seed, env_fn, env_options, record)


def ensure_ray(workers: int) -> Any:
    """The ``ray`` module, initialised: the caller's instance or cluster, else a small local one.

    Not initialised: with ``RAY_ADDRESS`` set, ``ray.init()`` connects to that cluster (the
    route of the command line); otherwise ``ray.init(address="local", num_cpus=workers)``
    starts a new local instance (never someone else's ``ray start`` cluster on this machine).
    The local one's workers get this process's ``sys.path`` as ``PYTHONPATH``, so a policy
    class from a module the caller can import (a script's directory, a test folder) imports
    in the tasks too, as with the fork pool of the local backend. On a cluster the caller
    ships such code (``ray.init(address=..., runtime_env={"py_modules": [...]})``).
    """
    ray = import_ray()
    if ray.is_initialized():
        return ray
    quiet = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if os.environ.get("RAY_ADDRESS"):
        ray.init(log_to_driver=False, configure_logging=False)
    else:
        path = os.pathsep.join(os.path.abspath(p) for p in sys.path if p and os.path.isdir(p))
        ray.init(address="local", num_cpus=int(workers), runtime_env={"env_vars": {"PYTHONPATH": path}}, **quiet)
    return ray


def run_ray(
    spec: Any, scenario: Scenario, episodes: int, seed: int, workers: int, num_envs: int, record: bool,
    env_fn: Callable | None, env_options: Mapping[str, Any], progress: Any = None,
) -> list[EpisodeRecord]:
    """Records of ``episodes`` episodes run as Ray tasks (see the module), sorted by index."""
    ray = ensure_ray(workers)
    task = ray.remote(num_cpus=1)(_ray_chunk)
    n_chunks = min(episodes, 2 * int(workers))
    chunks = [[int(i) for i in c] for c in np.array_split(np.arange(episodes), n_chunks) if len(c)]
    # the arguments common to every task go to the object store once
    shared = ray.put((spec, scenario, int(seed), env_fn, dict(env_options), bool(record), int(num_envs)))
    pending = {task.remote(shared, c): len(c) for c in chunks}
    records: list[EpisodeRecord] = []
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                records.extend(ray.get(ref))
                n = pending.pop(ref)
                if progress is not None:
                    progress.update(n)
    finally:
        for ref in pending:  # an error or an interrupt: do not leave tasks running on the cluster
            ray.cancel(ref)
    records.sort(key=lambda r: r.index)
    return records
