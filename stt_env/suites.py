"""Versioned benchmark suites: frozen sets of named T-RAS tasks with shipped, verified tubes.

A suite lives in ``stt_env/data/suites/<name>/``: ``suite.json`` (the manifest) lists its
entries, and next to it every entry's scenario (``<scenario>.json``, the JSON format of
:mod:`stt_env.scenarios`) and shipped tubes (``<scenario>.tubes.json``, found by
:func:`stt_env.synthesis.reference_tubes` like a built-in's). An entry is a scenario plus the
environment options it is run with (disturbance model, ``stay_time``), a frozen episode seed,
a level (1-3) and what it tests; a nominal variant is an entry named ``*_nominal`` that runs
the same scenario (same tubes) with ``disturbance="none"``.

A suite is frozen under its name: :data:`FROZEN` holds the SHA-256 of its manifest and
scenario files, and :func:`get_suite` refuses a suite whose files do not match. Changing
any scenario, option or seed means a new version (``standard-v1``), never an edit of v0.

>>> from stt_env.suites import get_suite
>>> suite = get_suite("standard-v0")
>>> [e.name for e in suite.entries][:3]
['rush4', 'dock6', 'wide4']
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from .scenarios import Scenario, load_scenario
from .synthesis import synthesize
from .tubes import TubeSet
from .verification import verify

__all__ = [
    "Suite",
    "SuiteEntry",
    "SUITES",
    "FROZEN",
    "get_suite",
    "register_suite",
    "suite_digest",
    "suite_dir",
    "write_manifest",
]

#: Manifest format tag.
FORMAT = "stt_env.suite/1"

#: SHA-256 (see :func:`suite_digest`) of each shipped suite's files: the version freeze.
FROZEN = {
    "standard-v0": "384fc53fcd826f1a60a68106f6f610016047b0e104f3c3986fedbbf6ed739edf",
    "rigid-v0": "41081db27ea0a95450808b791ad829e7e6d7a3788e733be4a2b24511d1945c0d",
    # STL tasks (docs/stl.md)
    "stl-v0": "fbf5c402398ee9ddf779b8d134bf6f6c65ffff48e060d885f81a1bb2feeeb88f",
}

#: Environment options a suite entry may carry.
ENTRY_ENV_OPTIONS = ("disturbance", "stay_time")


@dataclass(frozen=True)
class SuiteEntry:
    """One task of a suite: a scenario, the env options it runs with and its frozen seed.

    Attributes
    ----------
    name : str
        Entry name, unique in the suite (``*_nominal`` for undisturbed variants).
    level : int
        Difficulty level 1-3.
    scenario : Scenario
        The task.
    env : dict
        Options for :func:`stt_env.parallel_env` (``disturbance`` model, ``stay_time``).
    seed : int
        Episode ``i`` is reset with ``seed + i``.
    tests : str
        What the entry tests.
    tubes_path : Path
        The shipped tubes' file.
    """

    name: str
    level: int
    scenario: Scenario
    env: dict = field(hash=False)
    seed: int
    tests: str
    tubes_path: Path

    def tubes(self, check: bool = True) -> TubeSet:
        """The shipped tubes; with ``check``, ``ValueError`` unless they match the digest and
        verify."""
        tubes = TubeSet.from_json(self.tubes_path)
        if check:
            if tubes.scenario_digest != self.scenario.digest():
                raise ValueError(
                    f"shipped tubes {self.tubes_path} are for another scenario digest than "
                    f"{self.scenario.name!r}; rebuild with python -m stt_env.suites synth"
                )
            report = verify(self.scenario, tubes)
            if not report.ok:
                raise ValueError(
                    f"shipped tubes {self.tubes_path} fail verification: "
                    f"{report.summary().splitlines()[0]}"
                )
        return tubes


@dataclass(frozen=True)
class Suite:
    """A named, versioned list of :class:`SuiteEntry`."""

    name: str
    description: str
    entries: tuple[SuiteEntry, ...]
    digest: str

    def entry(self, name: str) -> SuiteEntry:
        """The entry called ``name`` (``KeyError`` listing the entries otherwise)."""
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(
            f"suite {self.name!r} has no entry {name!r}; entries: {[e.name for e in self.entries]}"
        )

    def select(self, names: list[str] | None) -> tuple[SuiteEntry, ...]:
        """The entries called ``names`` in that order (all when None)."""
        return self.entries if not names else tuple(self.entry(n) for n in names)


def write_manifest(
    directory: str | Path,
    name: str,
    description: str,
    entries: list[tuple[str, int, Scenario, dict, int, str]],
) -> Path:
    """Write ``<directory>/suite.json`` (format :data:`FORMAT`) and return its path.

    ``entries`` are ``(name, level, scenario, env options, seed, tests)``; each scenario is
    expected beside the manifest as ``<scenario.name>.json`` with its tubes in
    ``<scenario.name>.tubes.json`` (the builders in ``benchmarks/make_suite_*.py`` save them).
    """
    rows = [
        {
            "name": entry,
            "level": level,
            "scenario": f"{sc.name}.json",
            "tubes": f"{sc.name}.tubes.json",
            "scenario_digest": sc.digest(),
            "env": env,
            "seed": seed,
            "tests": tests,
        }
        for entry, level, sc, env, seed, tests in entries
    ]
    manifest = {"format": FORMAT, "name": name, "description": description, "entries": rows}
    path = Path(directory) / "suite.json"
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return path


def suite_dir(name: str) -> Path:
    """The data directory of shipped suite ``name``."""
    return Path(str(resources.files("stt_env").joinpath("data", "suites", name)))


def suite_digest(directory: str | Path) -> str:
    """SHA-256 over ``suite.json`` and every scenario file it names (name and bytes, in order)."""
    directory = Path(directory)
    manifest = (directory / "suite.json").read_bytes()
    h = hashlib.sha256(b"suite.json\0" + manifest)
    for entry in json.loads(manifest)["entries"]:
        h.update(f"\0{entry['scenario']}\0".encode() + (directory / entry["scenario"]).read_bytes())
    return h.hexdigest()


def _load(directory: Path, frozen: str | None) -> Suite:
    try:
        data = json.loads((directory / "suite.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read suite manifest {directory / 'suite.json'}: {exc}") from None
    if data.get("format") != FORMAT:
        raise ValueError(f"{directory / 'suite.json'}: format {data.get('format')!r} != {FORMAT!r}")
    digest = suite_digest(directory)
    if frozen is not None and digest != frozen:
        raise ValueError(
            f"suite {data['name']!r} files changed (sha256 {digest[:12]}... != frozen "
            f"{frozen[:12]}...): a changed suite needs a new version name"
        )
    entries, seen = [], set()
    for k, e in enumerate(data["entries"]):
        where = f"{directory / 'suite.json'}: entries[{k}]"
        unknown = sorted(set(e.get("env", {})) - set(ENTRY_ENV_OPTIONS))
        if unknown:
            raise ValueError(
                f"{where}.env: unknown option(s) {unknown}; allowed {list(ENTRY_ENV_OPTIONS)}"
            )
        if e["name"] in seen:
            raise ValueError(f"{where}: duplicate entry name {e['name']!r}")
        seen.add(e["name"])
        scenario = load_scenario(directory / e["scenario"])
        if scenario.digest() != e["scenario_digest"]:
            raise ValueError(
                f"{where}: scenario digest {scenario.digest()} != {e['scenario_digest']}"
            )
        entries.append(
            SuiteEntry(
                name=e["name"],
                level=int(e["level"]),
                scenario=scenario,
                env=dict(e.get("env", {})),
                seed=int(e["seed"]),
                tests=e["tests"],
                tubes_path=directory / e["tubes"],
            )
        )
    return Suite(
        name=data["name"],
        description=data.get("description", ""),
        entries=tuple(entries),
        digest=digest,
    )


def _shipped(name: str) -> Callable[[], Suite]:
    return lambda: _load(suite_dir(name), FROZEN[name])


#: Registry of suites: name -> loader() -> Suite.
SUITES: dict[str, Callable[[], Suite]] = {name: _shipped(name) for name in FROZEN}


def register_suite(name: str, loader: Callable[[], Suite] | str | Path) -> None:
    """Add a suite: a loader, or a directory holding ``suite.json`` (not frozen)."""
    if name in SUITES:
        raise ValueError(f"suite {name!r} is already registered")
    if not callable(loader):
        directory = Path(loader)
        loader = lambda: _load(directory, None)  # noqa: E731
    SUITES[name] = loader
    _cached.cache_clear()


@lru_cache(maxsize=None)
def _cached(name: str) -> Suite:
    return SUITES[name]()


def get_suite(name: str) -> Suite:
    """A registered suite by name (``KeyError`` listing the registered ones)."""
    if name not in SUITES:
        raise KeyError(f"unknown suite {name!r}; registered: {sorted(SUITES)}")
    return _cached(name)


def synthesize_suite(
    name: str, entries: list[str] | None = None, progress: Callable[[str], Any] = print
) -> None:
    """(Re)write the shipped tubes of a suite's scenarios with the default MILP synthesis.

    The manifest is read without the freeze check, so a new version can be built.
    """
    directory = suite_dir(name) if name in FROZEN else None
    suite = _load(directory, None) if directory is not None else get_suite(name)
    done = set()
    for e in suite.select(entries):
        if e.scenario.name in done:
            continue
        done.add(e.scenario.name)
        t0 = time.perf_counter()
        tubes = synthesize(e.scenario)
        tubes.to_json(e.tubes_path)
        c = tubes.certificate
        progress(
            f"{e.scenario.name}: {len(e.scenario.agents)} agents, {time.perf_counter() - t0:.1f} "
            f"s, margin {c['margin']:.4f} m, templates "
            f"{sorted(set(map(tuple, c.get('templates', {}).values())))}"
        )


if __name__ == "__main__":  # python -m stt_env.suites synth standard-v0 [entry ...]
    if len(sys.argv) < 3 or sys.argv[1] != "synth":
        sys.exit("usage: python -m stt_env.suites synth SUITE [ENTRY ...]")
    synthesize_suite(sys.argv[2], sys.argv[3:] or None)
