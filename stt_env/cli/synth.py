"""``stt-env synth SCENARIO | --all``: synthesise tubes (for a built-in, its shipped JSON)."""

from __future__ import annotations

from .. import synthesis
from ..scenarios import SCENARIOS
from ..synthesis.reference import shipped_path
from .common import CLIError, check_output, scenario_from_arg

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``synth`` subparser."""
    p = sub.add_parser(
        "synth",
        help="synthesise tubes; for a built-in name this regenerates its shipped JSON "
        "(--all: every built-in)",
    )
    p.add_argument("scenario", nargs="?", help="registered scenario name or a scenario JSON file")
    p.add_argument(
        "--all", action="store_true", help="regenerate the shipped tubes of every built-in scenario"
    )
    p.add_argument("--backend", default="milp", help="milp (default) or z3")
    p.add_argument(
        "--degree",
        type=int,
        default=None,
        help="polynomial degree (default: escalate automatically)",
    )
    p.add_argument(
        "--segments", type=int, default=None, help="time segments (milp; default: escalate)"
    )
    p.add_argument("--objective", default="margin", help="margin (default) or smooth (milp)")
    p.add_argument("--time-limit", type=float, default=None, help="wall-clock limit in seconds")
    p.add_argument(
        "--output",
        "-o",
        default=None,
        help="output JSON (default: the shipped file for a built-in, else <name>.tubes.json)",
    )
    p.add_argument(
        "--progress",
        action="store_true",
        help="print solver progress (milp: per agent its template, lazy rounds and the best "
        "margin)",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    """Synthesise, write and summarise each scenario's tubes."""
    if args.all == (args.scenario is not None):
        raise CLIError("give either a scenario or --all")
    if args.all and args.output:
        raise CLIError("--output cannot be combined with --all")
    names = sorted(SCENARIOS) if args.all else [args.scenario]
    scenarios = [scenario_from_arg(name) for name in names]
    outs = [
        args.output or (shipped_path(sc.name) if name in SCENARIOS else f"{sc.name}.tubes.json")
        for name, sc in zip(names, scenarios)
    ]
    for out in outs:  # fail before the synthesis, not after
        check_output(str(out), "--output", make_parents=False)
    for scenario, out in zip(scenarios, outs):
        tubes = synthesis.synthesize(
            scenario,
            backend=args.backend,
            degree=args.degree,
            segments=args.segments,
            time_limit=args.time_limit,
            objective=args.objective,
            progress=args.progress,
        )
        tubes.to_json(out)  # atomic: Ctrl-C leaves no half-written file
        cert = tubes.certificate
        print(
            f"{scenario.name}: {cert.get('backend', args.backend)} in "
            f"{cert.get('solve_time', float('nan')):.3f} s, "
            f"margin {cert.get('margin', float('nan')):.4g} m, "
            f"verified {cert.get('verification', {}).get('ok')}, wrote {out}"
        )
    return 0
