"""Execution backends: where the chunks of a :class:`~stt_env.rollout.RolloutTask` run.

One interface, :class:`Backend`: ``run(task, chunks, progress) -> records`` (sorted by
episode index), with ``chunks`` contiguous lists of episode indices. Records depend only on
the task and the indices, never on the backend. :class:`InProcess` runs the chunks here,
:class:`ProcessPool` in worker processes ("fork" on Linux, else "spawn"), and
:class:`stt_env.ray_backend.RayBackend` as Ray tasks.

Stopping: an exception or ``KeyboardInterrupt`` while a pool runs terminates its workers;
``SIGTERM`` to the main process does the same (it is turned into :class:`Terminated`, a
``SystemExit`` with code 143, for the time the pool runs), so no worker is left behind.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import pickle
import signal
import sys
import threading
from typing import Any, Iterator, Protocol, Sequence

import numpy as np

from .results import EpisodeRecord
from .rollout import RolloutTask

__all__ = [
    "Backend",
    "InProcess",
    "ProcessPool",
    "Terminated",
    "sigterm_as_exit",
    "split",
    "check_picklable",
]


class Backend(Protocol):
    """Runs the chunks of a task; the records of all chunks, sorted by episode index."""

    def run(
        self, task: RolloutTask, chunks: Sequence[Sequence[int]], progress: Any = None
    ) -> list[EpisodeRecord]: ...


def split(episodes: int, parts: int) -> list[list[int]]:
    """``range(episodes)`` in ``min(episodes, parts)`` contiguous chunks of near-equal size."""
    n = max(1, min(int(episodes), int(parts)))
    return [[int(i) for i in c] for c in np.array_split(np.arange(episodes), n) if len(c)]


def check_picklable(task: RolloutTask, where: str) -> None:
    """``TypeError`` unless the policy and the env_fn of ``task`` pickle (for other processes)."""
    for what, obj in (("policy", task.policy), ("env_fn", task.env_fn)):
        try:
            pickle.dumps(obj)
        except Exception as exc:  # noqa: BLE001 - pickling raises several types
            raise TypeError(
                f"{where} the {what} must be picklable ({type(exc).__name__}: {exc}); define it at "
                f"module level, pass the policy as 'package.module:Name', or use workers=1 on the "
                f"local backend"
            ) from None


class InProcess:
    """The chunks one after another in this process."""

    def run(
        self, task: RolloutTask, chunks: Sequence[Sequence[int]], progress: Any = None
    ) -> list[EpisodeRecord]:
        records = [r for c in chunks for r in task.run(c, progress)]
        records.sort(key=lambda r: r.index)
        return records


class Terminated(SystemExit):
    """``SIGTERM`` received while a backend ran (exit code 143, as the signal's default)."""

    def __init__(self) -> None:
        super().__init__(128 + signal.SIGTERM)


@contextlib.contextmanager
def sigterm_as_exit() -> Iterator[None]:
    """Within the block, ``SIGTERM`` raises :class:`Terminated`.

    Only where ``SIGTERM`` has its default action, in the main thread; a handler or ``SIG_IGN``
    set by the caller is left in place.
    """
    in_main = threading.current_thread() is threading.main_thread()
    if not in_main or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum, frame):  # noqa: ARG001 - the signal module's signature
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _worker_init() -> None:
    """Workers leave SIGINT and SIGTERM to the main process, which terminates them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_chunk(task: RolloutTask, chunk: Sequence[int]) -> list[EpisodeRecord]:
    return task.run(chunk)


class ProcessPool:
    """The chunks in ``workers`` processes; a policy defined in ``__main__`` works with fork.

    Fork (Linux) lets workers inherit the caller's modules, so a script without an
    ``if __name__ == "__main__":`` guard and policies defined in ``__main__`` or ``python -c``
    work; spawn (which re-runs the main script) elsewhere.
    """

    def __init__(self, workers: int) -> None:
        self.workers = int(workers)

    def run(
        self, task: RolloutTask, chunks: Sequence[Sequence[int]], progress: Any = None
    ) -> list[EpisodeRecord]:
        check_picklable(task, f"with workers={self.workers}")
        method = "fork" if sys.platform.startswith("linux") else "spawn"
        ctx = multiprocessing.get_context(method)
        records: list[EpisodeRecord] = []
        with sigterm_as_exit():
            pool = ctx.Pool(min(self.workers, len(chunks)), initializer=_worker_init)
            try:
                pending = [pool.apply_async(_run_chunk, (task, list(c))) for c in chunks]
                for res in _as_completed(pending):
                    chunk = res.get()
                    records.extend(chunk)
                    if progress is not None:
                        progress.update(len(chunk))
                pool.close()
            except BaseException:
                pool.terminate()
                raise
            finally:
                pool.join()
        records.sort(key=lambda r: r.index)
        return records


def _as_completed(pending: list) -> Iterator[Any]:
    """The async results in completion order (polling, so that signals are handled meanwhile)."""
    left = list(pending)
    while left:
        for res in list(left):
            if res.ready():
                left.remove(res)
                yield res
        if left:
            left[0].wait(0.05)
