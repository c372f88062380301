"""``stt-env verify SCENARIO [TUBES]``: check a tube set against a scenario for all t."""

from __future__ import annotations

from .. import verification
from ..paper import paper_tubes
from ..synthesis.reference import shipped_path
from ..tubes import TubeSet
from ..validate import read_json
from .common import CLIError, scenario_from_arg

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``verify`` subparser."""
    p = sub.add_parser(
        "verify", help="verify a tube set (JSON file, 'paper' or 'shipped') against a scenario"
    )
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument(
        "tubes",
        nargs="?",
        default="paper",
        help="tube set JSON file, 'paper' (the paper's printed tubes, default) or 'shipped' "
        "(the built-in's JSON)",
    )
    p.add_argument("--radius", type=float, default=None, help="override the agent radius (m)")
    p.set_defaults(run=run)


def tubes_from_arg(scenario, spec: str):
    """A tube set JSON file, ``"paper"`` or ``"shipped"``."""
    if not spec.strip():
        raise CLIError(
            f"tubes argument {spec!r} is empty; expected a tube set JSON file, 'paper' or 'shipped'"
        )
    if spec == "paper":
        return paper_tubes(scenario.name)
    if spec == "shipped":
        path = shipped_path(scenario.name)
        if not path.is_file():
            raise CLIError(f"no shipped tubes for scenario {scenario.name!r} (looked for {path})")
        spec = path
    data = read_json(spec)
    try:
        return TubeSet.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{spec}: {exc}") from None


def run(args) -> int:
    """Exit 0 when the tubes verify, 1 when they do not."""
    overrides = {} if args.radius is None else {"agent_radius": args.radius}
    scenario = scenario_from_arg(args.scenario, **overrides)
    report = verification.verify(scenario, tubes_from_arg(scenario, args.tubes))
    print(f"{scenario.name} (r = {scenario.agent_radius} m) with tubes {args.tubes}:")
    print(report.summary())
    return 0 if report.ok else 1
