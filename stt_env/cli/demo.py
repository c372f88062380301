"""``stt-env demo``: verify omni4's tubes and compare every policy on it (``make demo``)."""

from __future__ import annotations

from .. import verification
from ..scenarios import get_scenario
from .common import DEMO_POLICIES, check_output, policy_list, tubes_for
from .compare import run_comparison

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``demo`` subparser."""
    p = sub.add_parser(
        "demo", help="verify omni4's tubes and compare every policy on it (what `make demo` runs)"
    )
    p.add_argument("--episodes", type=int, default=10, help="episodes per policy (default 10)")
    p.add_argument(
        "--num-envs",
        type=int,
        default=10,
        help="episodes run side by side on the vector env "
        "(default 10; results do not depend on it)",
    )
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=run)


def run(args) -> int:
    """Verify omni4's reference tubes, then compare every policy on omni4."""
    check_output(args.out, "--out", directory=True)
    scenario = get_scenario("omni4")
    report = verification.verify(scenario, tubes_for(scenario))
    print(
        f"omni4 reference tubes, verified for all t in [0, {scenario.horizon:g}] s: "
        f"{report.summary().splitlines()[0]}"
    )
    print("(the paper's printed tables: python -m stt_env verify omni4 paper --radius 0)\n")
    return run_comparison(
        scenario,
        policy_list(DEMO_POLICIES),
        args.episodes,
        1,
        0,
        args.out,
        not args.no_figures,
        None,
        num_envs=args.num_envs,
    )
