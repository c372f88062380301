"""A bank of random tasks with verified tubes: built in parallel, cached on disk, drawn by seed.

Task ``i`` of a bank is ``random_scenario(n_agents, n_obstacles, first_seed + s_i, dynamics,
horizon=h)`` with its MILP tubes (default settings), where ``h`` is one horizon for the whole
bank (:func:`~stt_env.scenarios.random_horizon` unless :attr:`BankSpec.horizon` is set: long
enough for a trip across the arena, so every task's episode, spaces and time normalisation
agree), and ``s_0 < s_1 < ...`` are the seeds whose
synthesis succeeded (a task that is infeasible or times out is skipped and recorded).
The bank is cached as one JSON file under ``<cache_dir>/banks/<digest>.json``; the digest
hashes the :class:`BankSpec`, the synthesis settings key and :data:`VERSION`, so a change
of either builds a new bank. The file is written whole (temporary file and rename), so an
interrupted build leaves no half-written bank. Each task's tubes are checked with
:func:`~stt_env.verification.verify` against its scenario the first time it is drawn.

Seeding: :meth:`TaskBank.index` maps an episode seed ``k`` to a task with a
``np.random.Generator`` seeded by ``k``; a vector of B envs reset with seed ``k`` gives
sub-env ``b`` the task of seed ``k + b`` (what a single env reset with ``k + b`` draws). An
unseeded reset after a reset with seed ``k`` takes its seed from :func:`seed_stream` ``(k)``
(:func:`next_seed`), in the single env (:class:`~stt_env.bank_env.BankParallelEnv`) and in
each sub-env of the vector env alike.

Held out: :meth:`TaskBank.split` cuts a bank into training and held-out views (the last
tasks held out), disjoint and deterministic; a view draws by seed from its own tasks.
"""

from __future__ import annotations

import hashlib
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .scenarios import DYNAMICS_DIM, Scenario, random_horizon, random_scenario
from .synthesis import InfeasibleSpecError, SynthesisTimeout, synthesize
from .synthesis.reference import cache_dir, settings_key
from .tubes import TubeSet
from .validate import integer, read_json, write_text_atomic
from .verification import verify

__all__ = ["BankSpec", "TaskBank", "build_bank", "seed_stream", "next_seed", "VERSION"]

#: Format version of a bank file (part of the digest).
VERSION = 2

#: Second word of the generator that picks the seeds of unseeded resets after ``reset(seed=k)``.
SEED_STREAM = 0xBA4C


def seed_stream(seed: int | None) -> np.random.Generator:
    """The generator of the seeds of the unseeded resets that follow a reset with ``seed``
    (fresh entropy for None): the same seed, the same sequence of tasks."""
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng((int(seed), SEED_STREAM))


def next_seed(stream: np.random.Generator) -> int:
    """The episode seed of the next unseeded reset, drawn from ``stream`` (an int < 2**31)."""
    return int(stream.integers(2**31))


@dataclass(frozen=True)
class BankSpec:
    """What a bank holds: ``size`` tasks ``random_scenario(n_agents, n_obstacles, seed, dynamics)``.

    Attributes
    ----------
    size : int
        Number of tasks (>= 1).
    n_agents, n_obstacles : int
        Per task.
    dynamics : str
        A dynamics model name.
    first_seed : int
        Seed of the first candidate task.
    time_limit : float
        Synthesis time limit per task (s); a task that runs out is skipped.
    horizon : float, optional
        t_c (s) of every task; default :func:`~stt_env.scenarios.random_horizon` of the
        counts and dynamics (see :attr:`task_horizon`).
    """

    size: int
    n_agents: int = 4
    n_obstacles: int = 2
    dynamics: str = "omni"
    first_seed: int = 0
    time_limit: float = 60.0
    horizon: float | None = None

    def __post_init__(self) -> None:
        integer(self.size, "BankSpec.size", 1)
        integer(self.n_agents, "BankSpec.n_agents", 1)
        integer(self.n_obstacles, "BankSpec.n_obstacles", 0)
        integer(self.first_seed, "BankSpec.first_seed", 0)
        if self.dynamics not in DYNAMICS_DIM:
            raise ValueError(
                f"BankSpec.dynamics must be one of {sorted(DYNAMICS_DIM)}, got {self.dynamics!r}"
            )
        if not (isinstance(self.time_limit, (int, float)) and self.time_limit > 0):
            raise ValueError(f"BankSpec.time_limit must be a number > 0 s, got {self.time_limit!r}")
        if self.horizon is not None and not (
            isinstance(self.horizon, (int, float))
            and not isinstance(self.horizon, bool)
            and 0 < self.horizon < float("inf")
        ):
            raise ValueError(
                f"BankSpec.horizon must be None or a number > 0 s, got {self.horizon!r}"
            )

    @property
    def task_horizon(self) -> float:
        """t_c (s) shared by every task of the bank."""
        if self.horizon is not None:
            return float(self.horizon)
        return random_horizon(self.n_agents, self.n_obstacles, self.dynamics)

    def digest(self) -> str:
        """Hash of the spec, the synthesis settings key and :data:`VERSION` (16 hex digits)."""
        blob = json.dumps(
            {"spec": asdict(self), "settings": settings_key(), "version": VERSION}, sort_keys=True
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def task(self, seed: int) -> Scenario:
        return random_scenario(
            self.n_agents, self.n_obstacles, seed, dynamics=self.dynamics, horizon=self.task_horizon
        )


def _synthesise(args: tuple[BankSpec, int]) -> tuple[int, dict | None, str]:
    """Worker: (seed, {"scenario", "tubes"} or None, reason skipped)."""
    spec, seed = args
    sc = spec.task(seed)
    try:
        tubes = synthesize(sc, time_limit=spec.time_limit)
    except (InfeasibleSpecError, SynthesisTimeout) as exc:
        return seed, None, f"{type(exc).__name__}: {str(exc)[:200]}"
    return seed, {"scenario": sc.to_dict(), "tubes": tubes.to_dict()}, ""


class TaskBank:
    """Verified tasks drawn by seed (see the module docstring). Build with :func:`build_bank`."""

    def __init__(
        self, spec: BankSpec, tasks: list[dict], skipped: dict[int, str], build_time: float
    ) -> None:
        if len(tasks) != spec.size:
            raise ValueError(f"a bank of {spec} needs {spec.size} tasks, got {len(tasks)}")
        self.spec = spec
        self._tasks = tasks
        self.skipped = dict(skipped)
        self.build_time = float(build_time)
        self._checked: dict[int, tuple[Scenario, TubeSet]] = {}
        #: The tasks of the whole bank this one shows, in order (all of them but in a view).
        self.indices: tuple[int, ...] = tuple(range(len(tasks)))

    def __len__(self) -> int:
        return len(self.indices)

    def __repr__(self) -> str:
        part = "" if len(self) == len(self._tasks) else f" (a view of {len(self._tasks)})"
        return f"TaskBank({self.spec.dynamics}, {len(self)} tasks{part})"

    def split(self, held_out: int) -> tuple["TaskBank", "TaskBank"]:
        """(train, held-out) views: the last ``held_out`` tasks (1 .. len - 1) held out.

        Deterministic and disjoint; each view is a bank of its own tasks (``len``, indexing
        and seeded draws over them) sharing this bank's verified-task cache."""
        held_out = integer(held_out, "held_out", 1)
        if held_out >= len(self):
            raise ValueError(
                f"held_out must be between 1 and {len(self) - 1} for a bank of {len(self)} "
                f"tasks, got {held_out}"
            )
        cut = len(self) - held_out
        return self._view(self.indices[:cut]), self._view(self.indices[cut:])

    def _view(self, indices: tuple[int, ...]) -> "TaskBank":
        view = object.__new__(TaskBank)
        view.__dict__.update(self.__dict__)  # the same tasks, skipped seeds and checked cache
        view.indices = tuple(indices)
        return view

    def __getitem__(self, i: int) -> tuple[Scenario, TubeSet]:
        """Task ``i``: (scenario, tubes), the tubes verified against it (``ValueError`` if not)."""
        i = integer(i, "task index", 0)
        if i >= len(self):
            raise IndexError(f"task index {i} out of range for a bank of {len(self)} tasks")
        i = self.indices[i]
        if i not in self._checked:
            entry = self._tasks[i]
            sc = Scenario.from_dict(entry["scenario"])
            tubes = TubeSet.from_dict(entry["tubes"])
            if tubes.scenario_digest != sc.digest():
                raise ValueError(
                    f"bank task {i}: tubes are for scenario digest {tubes.scenario_digest!r}, "
                    f"not {sc.digest()!r}"
                )
            report = verify(sc, tubes)
            if not report.ok:
                raise ValueError(
                    f"bank task {i} fails verification: {report.summary().splitlines()[0]}"
                )
            self._checked[i] = (sc, tubes)
        return self._checked[i]

    def index(self, seed: int) -> int:
        """The task an episode reset with ``seed`` (an int >= 0) draws."""
        seed = integer(seed, "seed", 0)
        return int(np.random.default_rng(seed).integers(len(self)))

    def draw(self, seed: int) -> tuple[Scenario, TubeSet]:
        """``self[self.index(seed)]``."""
        return self[self.index(seed)]

    def to_dict(self) -> dict:
        """The whole bank as JSON data (``ValueError`` for a view: save the bank it shows)."""
        if len(self) != len(self._tasks):
            raise ValueError("a view of a bank (TaskBank.split) is not saved; save its bank")
        return {
            "version": VERSION,
            "digest": self.spec.digest(),
            "spec": asdict(self.spec),
            "tasks": self._tasks,
            "skipped": {str(k): v for k, v in self.skipped.items()},
            "build_time": self.build_time,
        }

    @classmethod
    def from_dict(cls, data: dict, spec: BankSpec) -> "TaskBank":
        if (
            not isinstance(data, dict)
            or data.get("digest") != spec.digest()
            or data.get("version") != VERSION
        ):
            raise ValueError(f"not a version-{VERSION} bank with digest {spec.digest()!r}")
        tasks = data.get("tasks")
        if not isinstance(tasks, list) or not all(
            isinstance(t, dict) and {"scenario", "tubes"} <= set(t) for t in tasks
        ):
            raise ValueError("bank 'tasks' must be a list of {scenario, tubes} objects")
        return cls(
            spec,
            tasks,
            {int(k): v for k, v in data.get("skipped", {}).items()},
            data.get("build_time", 0.0),
        )


#: Most tasks a worker takes at once: few enough that no worker idles long at the end of a
#: build (one chunk of 4-agent tasks is about a second), many enough to amortise the IPC.
MAX_CHUNK = 16


def _chunk(need: int, workers: int) -> int:
    return max(1, min(MAX_CHUNK, need // (4 * workers)))


def bank_path(spec: BankSpec) -> Path:
    """Where the bank of ``spec`` is cached."""
    return (
        cache_dir() / "banks" / f"{spec.dynamics}{spec.n_agents}a-{spec.size}-{spec.digest()}.json"
    )


def build_bank(
    spec: BankSpec, workers: int = 1, cache: bool = True, progress: bool = False
) -> TaskBank:
    """The bank of ``spec``: read from the cache, else synthesised on ``workers`` processes
    (1 = in this process) and cached.

    A corrupt or stale cache file is rebuilt. ``RuntimeError`` if more than ``size``
    candidate seeds in a row fail (the generator would be broken).
    """
    workers = integer(workers, "workers", 1)
    path = bank_path(spec)
    if cache and path.is_file():
        try:
            return TaskBank.from_dict(read_json(path), spec)
        except (ValueError, OSError):
            pass
    t0 = time.perf_counter()
    tasks: dict[int, dict] = {}
    skipped: dict[int, str] = {}
    next_seed = spec.first_seed
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        while len(tasks) < spec.size:
            need = spec.size - len(tasks)
            if len(skipped) > spec.size:
                raise RuntimeError(
                    f"{len(skipped)} of the candidate tasks failed; first: "
                    f"{next(iter(skipped.items()))}"
                )
            batch = [(spec, s) for s in range(next_seed, next_seed + need)]
            next_seed += need
            results = (
                pool.map(_synthesise, batch, chunksize=_chunk(need, workers))
                if pool
                else map(_synthesise, batch)
            )
            for seed, entry, why in results:
                if entry is None:
                    skipped[seed] = why
                else:
                    tasks[seed] = entry
                if progress and (len(tasks) + len(skipped)) % 100 == 0:
                    print(
                        f"bank: {len(tasks)}/{spec.size} tasks, {len(skipped)} skipped, "
                        f"{time.perf_counter() - t0:.0f} s",
                        flush=True,
                    )
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    bank = TaskBank(spec, [tasks[s] for s in sorted(tasks)], skipped, time.perf_counter() - t0)
    if cache:  # the whole bank or nothing: an interrupted write leaves no half-written entry
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps(bank.to_dict()))
    return bank
