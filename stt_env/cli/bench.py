"""``stt-env bench [SCENARIO]``: env steps per second per policy, or the ``benchmarks/`` scripts."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from .. import evaluation
from ..policy_registry import resolve_policy
from .common import DEFAULT_POLICIES, CLIError, policy_list, scenario_from_arg, tubes_for

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``bench`` subparser."""
    p = sub.add_parser(
        "bench", help="time env steps per policy (built-in), or run the benchmarks/ scripts"
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default="omni4",
        help="scenario for the built-in timing (default omni4)",
    )
    p.add_argument("--policies", default=DEFAULT_POLICIES, help="comma-separated policies to time")
    p.add_argument("--episodes", type=int, default=1, help="episodes per policy (default 1)")
    p.add_argument(
        "--scripts", action="store_true", help="run every benchmarks/*.py instead (long)"
    )
    p.set_defaults(run=run)


def run(args) -> int:
    """Print a table of wall time and env steps/s per policy (or run each benchmark script)."""
    if args.scripts:
        scripts = sorted(Path("benchmarks").glob("*.py"))
        if not scripts:
            raise CLIError("no benchmarks/*.py here; run from the repository root")
        status = 0
        for script in scripts:
            print(f"== {script} ==", flush=True)
            status = max(status, subprocess.call([sys.executable, str(script)]))
        return status
    scenario = scenario_from_arg(args.scenario)
    names = policy_list(args.policies)
    if args.episodes < 1:
        raise CLIError(f"--episodes must be >= 1, got {args.episodes}")
    for name in names:
        resolve_policy(name)  # a bad name fails before the table starts
    tubes = tubes_for(scenario)
    print(
        f"{scenario.name}: {args.episodes} episode(s) of {scenario.horizon_steps} steps, "
        f"{len(scenario.agents)} agents\n"
    )
    print("| policy | wall time (s) | env steps/s | T-RAS success |")
    print("|---|---:|---:|---:|")
    for name in names:
        t0 = time.perf_counter()
        res = evaluation.evaluate(name, scenario, episodes=args.episodes, tubes=tubes)
        wall = time.perf_counter() - t0
        steps = sum(r.steps for r in res.records)
        print(
            f"| {name} | {wall:.2f} | {steps / wall:,.0f} | "
            f"{res.summary['tras_success_rate']:.0%} |",
            flush=True,
        )
    return 0
