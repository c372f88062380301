"""Command-line interface: ``python -m stt_env`` and the ``stt-env`` console script.

Each subcommand is a pair ``_add_<name>(subparsers)`` / ``_run_<name>(args) -> int``.
Errors are printed as one line on stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

__all__ = ["main"]


class CLIError(Exception):
    """An error reported to the user as one line."""


# -- verify ------------------------------------------------------------------------------
def _add_verify(sub) -> None:
    p = sub.add_parser("verify", help="verify a tube set (JSON file, 'paper' or 'shipped') against a scenario")
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument("tubes", nargs="?", default="paper", help="tube set JSON file, or 'paper' (default)")
    p.add_argument("--radius", type=float, default=None, help="override the agent radius (m)")
    p.set_defaults(run=_run_verify)


def _scenario_from_arg(name: str, **overrides):
    from pathlib import Path

    from .scenarios import get_scenario, load_scenario

    if name.endswith(".json") or Path(name).is_file():
        scenario = load_scenario(name)
        return get_scenario(scenario, **overrides)
    return get_scenario(name, **overrides)


def _tubes_from_arg(scenario, spec: str):
    from .paper import paper_tubes
    from .tubes import TubeSet

    if spec == "paper":
        return paper_tubes(scenario.name)
    return TubeSet.from_json(spec)


def _run_verify(args) -> int:
    from .verify import verify

    overrides = {} if args.radius is None else {"agent_radius": args.radius}
    scenario = _scenario_from_arg(args.scenario, **overrides)
    report = verify(scenario, _tubes_from_arg(scenario, args.tubes))
    print(f"{scenario.name} (r = {scenario.agent_radius} m) with tubes {args.tubes}:")
    print(report.summary())
    return 0 if report.ok else 1


# -- demo --------------------------------------------------------------------------------
def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job on a built-in default (what `make demo` runs)")
    p.set_defaults(run=_run_demo)


def _run_demo(args) -> int:
    from .paper import PAPER_TABLES, paper_tubes
    from .scenarios import get_scenario
    from .verify import verify

    print("Verification of the paper's printed tubes against its own tasks (point agents, r = 0),")
    print("checked for all t in [0, t_c] by Bernstein branch-and-bound:\n")
    for name in PAPER_TABLES:
        scenario = get_scenario(name, agent_radius=0.0)
        print(f"== {name} ==")
        print(verify(scenario, paper_tubes(name)).summary())
        print()
    return 0


# -- synth -------------------------------------------------------------------------------
def _add_synth(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="synthesise tubes; for a built-in name this regenerates its shipped JSON (--all: every built-in)",
    )
    p.add_argument("scenario", nargs="?", help="registered scenario name or a scenario JSON file")
    p.add_argument("--all", action="store_true", help="regenerate the shipped tubes of every built-in scenario")
    p.add_argument("--backend", default="milp", help="milp (default) or z3")
    p.add_argument("--degree", type=int, default=None, help="polynomial degree (default: escalate automatically)")
    p.add_argument("--segments", type=int, default=None, help="time segments (milp; default: escalate)")
    p.add_argument("--objective", default="margin", help="margin (default) or smooth (milp)")
    p.add_argument("--time-limit", type=float, default=None, help="wall-clock limit in seconds")
    p.add_argument("--output", "-o", default=None, help="output JSON (default: the shipped file for a built-in, "
                                                        "else <name>.tubes.json)")
    p.add_argument("--progress", action="store_true", help="print solver progress")
    p.set_defaults(run=_run_synth)


def _run_synth(args) -> int:
    from .scenarios import SCENARIOS
    from .synthesis import synthesize
    from .synthesis.reference import shipped_path

    if args.all == (args.scenario is not None):
        raise CLIError("give either a scenario or --all")
    if args.all and args.output:
        raise CLIError("--output cannot be combined with --all")
    names = sorted(SCENARIOS) if args.all else [args.scenario]
    for name in names:
        scenario = _scenario_from_arg(name)
        builtin = name in SCENARIOS
        out = args.output or (shipped_path(scenario.name) if builtin else f"{scenario.name}.tubes.json")
        tubes = synthesize(
            scenario, backend=args.backend, degree=args.degree, segments=args.segments,
            time_limit=args.time_limit, objective=args.objective, progress=args.progress,
        )
        tubes.to_json(out)
        cert = tubes.certificate
        print(
            f"{scenario.name}: {cert.get('backend', args.backend)} in {cert.get('solve_time', float('nan')):.3f} s, "
            f"margin {cert.get('margin', float('nan')):.4g} m, "
            f"verified {cert.get('verification', {}).get('ok')}, wrote {out}"
        )
    return 0


# -- entry point -------------------------------------------------------------------------
_SUBCOMMANDS: Sequence[Callable] = (_add_demo, _add_verify, _add_synth)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="stt-env", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in _SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("stt-env: interrupted", file=sys.stderr)
        return 130
    except (CLIError, ValueError, KeyError, OSError, TimeoutError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"stt-env {args.command}: error: {msg}", file=sys.stderr)
        return 2
