"""What the subcommands share: the one-line error, output checks, scenario/tube/policy arguments."""

from __future__ import annotations

import os
from pathlib import Path

from ..scenarios import get_scenario, load_scenario
from ..synthesis import reference

__all__ = [
    "CLIError",
    "check_output",
    "scenario_from_arg",
    "tubes_for",
    "policy_list",
    "add_execution_options",
    "DEFAULT_POLICIES",
    "DEMO_POLICIES",
]

DEFAULT_POLICIES = "stt,go_to_goal,potential_field,cbf,random"
#: The demo adds the learned baselines (weights are shipped for the built-ins).
DEMO_POLICIES = DEFAULT_POLICIES + ",ppo,ppo_shield_trained"


class CLIError(Exception):
    """An error reported to the user as one line."""


def check_output(
    path: str, option: str, directory: bool = False, make_parents: bool = True
) -> None:
    """``CLIError`` now, before any work, when ``path`` cannot be written as a file (as a
    directory when ``directory``); missing parent directories are fine if ``make_parents``."""
    p = Path(path)
    if directory and p.exists() and not p.is_dir():
        raise CLIError(f"{option} {path!r} exists and is not a directory")
    if not directory and p.is_dir():
        raise CLIError(f"{option} {path!r} is a directory; expected a file name")
    if not directory and p.exists() and not os.access(p, os.W_OK):
        raise CLIError(f"{option} {path!r} exists and is not writable")
    folder = Path(os.path.abspath(p if directory else p.parent))
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CLIError(f"{option} {path!r}: {str(existing)!r} is a file, not a directory")
    if existing != folder and not make_parents:
        raise CLIError(f"{option} {path!r}: directory {str(p.parent)!r} does not exist")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CLIError(f"{option} {path!r}: directory {str(existing)!r} is not writable")


def scenario_from_arg(name: str, **overrides):
    """A registered scenario name or a scenario JSON file, with ``get_scenario`` overrides."""
    if name.endswith(".json") or Path(name).is_file():
        scenario = load_scenario(name)
        return get_scenario(scenario, **overrides)
    return get_scenario(name, **overrides)


def tubes_for(scenario):
    """The tubes the command line hands to the env: shipped, cached, or synthesised and cached."""
    return reference.reference_tubes(scenario)


def policy_list(text: str) -> list[str]:
    """``"a,b"`` -> ``["a", "b"]``; ``CLIError`` when empty."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise CLIError(f"--policies needs at least one name, got {text!r}")
    return names


def add_execution_options(p, workers: int) -> None:
    """``--workers`` (default ``workers``) and ``--backend``: where the episodes run."""
    p.add_argument(
        "--workers",
        type=int,
        default=workers,
        help=f"worker processes, or with --backend ray 2 x W Ray tasks (default {workers}; "
        "results do not depend on it)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local (default: this process or a process pool) or ray (Ray tasks: a running Ray "
        "found via RAY_ADDRESS, else a local one with W CPUs; pip install ray)",
    )
