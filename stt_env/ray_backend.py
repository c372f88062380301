"""Episodes of :func:`stt_env.evaluate` as Ray tasks: ``evaluate(..., backend="ray")``.

The episodes are split into contiguous chunks (twice as many as ``workers``, at most one per
episode); each chunk is one Ray task (``num_cpus=1``) that builds its own env and policy and
returns its :class:`~stt_env.results.EpisodeRecord` list (:meth:`stt_env.rollout.RolloutTask.run`).
Episode ``i`` is reset with ``seed + i`` on a fresh policy wherever it runs, so the records, sorted
by index, are those
of ``workers=1``. With ``num_envs > 1`` a task runs its chunk on the vector env with that many
slots (:func:`stt_env.rollout.run_vector`; same records again).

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
import socket
import sys
from typing import Any, Sequence

from .results import EpisodeRecord
from .rollout import RolloutTask

__all__ = ["import_ray", "ensure_ray", "RayBackend", "RayUnavailable", "RAY_HINT"]

#: How to get Ray, for the error message.
RAY_HINT = "pip install ray (or the extra: pip install 'stt_env[ray]')"
#: Seconds to wait for a TCP connection to ``RAY_ADDRESS`` before calling ``ray.init``.
PROBE_TIMEOUT = 5.0


class RayUnavailable(ConnectionError):
    """Ray is installed but cannot start or reach its cluster (one line: where and why)."""


def import_ray() -> Any:
    """The ``ray`` module; ``ImportError`` naming the install command when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            f"backend='ray' needs Ray, which is not installed: {RAY_HINT} ({exc})"
        ) from None
    return ray


def _ray_chunk(task: RolloutTask, indices: Sequence[int]) -> list[EpisodeRecord]:
    """One Ray task: :meth:`RolloutTask.run` on a contiguous chunk (the task sits in the object
    store)."""
    return task.run(indices)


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
    address = os.environ.get("RAY_ADDRESS", "").strip()
    try:
        if address:
            _probe(address)  # seconds, not Ray's long retries, for an address nobody listens on
            ray.init(log_to_driver=False, configure_logging=False)
        else:
            path = os.pathsep.join(os.path.abspath(p) for p in sys.path if p and os.path.isdir(p))
            ray.init(
                address="local",
                num_cpus=int(workers),
                runtime_env={"env_vars": {"PYTHONPATH": path}},
                **quiet,
            )
    except RayUnavailable:
        raise
    except Exception as exc:  # noqa: BLE001 - Ray raises many types when it cannot start
        where = f"the cluster at RAY_ADDRESS={address!r}" if address else "a local Ray instance"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise RayUnavailable(
            f"Ray could not start {where}: {type(exc).__name__}: {first}"
        ) from None
    return ray


def _probe(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """``RayUnavailable`` unless a TCP connection to ``host:port`` of ``address`` opens in
    ``timeout`` s.

    ``"auto"`` and addresses without a port are left to Ray.
    """
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise RayUnavailable(
            f"cannot reach the Ray cluster at RAY_ADDRESS={address!r} ({exc.strerror or exc}); "
            f"start it (ray start --head) or unset RAY_ADDRESS for a local Ray"
        ) from None


class RayBackend:
    """The chunks as Ray tasks (``num_cpus=1`` each) on :func:`ensure_ray`'s instance or cluster."""

    def __init__(self, workers: int) -> None:
        self.workers = int(workers)

    def run(
        self, task: RolloutTask, chunks: Sequence[Sequence[int]], progress: Any = None
    ) -> list[EpisodeRecord]:
        """Records of every chunk, sorted by index; pending tasks are cancelled on an error or
        interrupt."""
        ray = ensure_ray(self.workers)
        remote = ray.remote(num_cpus=1)(_ray_chunk)
        shared = ray.put(task)  # the arguments common to every task go to the object store once
        pending = {remote.remote(shared, [int(i) for i in c]): len(c) for c in chunks}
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
            for (
                ref
            ) in pending:  # an error or an interrupt: do not leave tasks running on the cluster
                ray.cancel(ref)
        records.sort(key=lambda r: r.index)
        return records
