"""The paper's z3 scenario optimisation (eq. (9)) on omni4: a table of runs.

Usage::

    .venv/bin/python benchmarks/z3_omni4.py                 # the default cases
    .venv/bin/python benchmarks/z3_omni4.py --case 0.1:faces:2 --case 0.25:full:paper

Each case is ``epsilon:sampling:degree`` with degree an integer, ``auto`` (2, then 3) or
``paper`` (2 for R1-R3, 3 for R4, as in the paper). Every run is timed once (z3 is slow and
the machine is shared); the paper reports 208 s on an i7-7700 for its omni4 SOP.
"""

from __future__ import annotations

import argparse
import time

from stt_env.scenarios import get_scenario
from stt_env.synthesis import InfeasibleSpecError, SynthesisTimeout
from stt_env.synthesis.z3_sop import synthesize_z3

DEFAULT_CASES = (
    "0.25:full:auto",
    "0.25:faces:auto",
    "0.25:full:paper",
    "0.15:full:auto",
    "0.085:faces:auto",
)
PAPER_DEGREES = {"R1": 2, "R2": 2, "R3": 2, "R4": 3}


def _degree(text: str):
    if text == "auto":
        return None
    if text == "paper":
        return dict(PAPER_DEGREES)
    return int(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--case", action="append", help="epsilon:sampling:degree (repeatable)")
    parser.add_argument("--time-limit", type=float, default=1800.0, help="per case (s)")
    args = parser.parse_args()
    cases = args.case or list(DEFAULT_CASES)
    scenario = get_scenario(args.scenario)
    head = (
        f"{'scenario':<9} {'degree':<7} {'sampling':<8} {'samples':>14} {'epsilon':>7} {'eta*':>8} "
        f"{'L est / exact':>15} {'Thm 3.2':>7} {'verify':>6} {'margin':>7} {'time (s)':>8}"
    )
    print(head)
    print("-" * len(head))
    for case in cases:
        eps_text, sampling, deg_text = case.split(":")
        t0 = time.perf_counter()
        try:
            ts = synthesize_z3(
                scenario,
                degree=_degree(deg_text),
                epsilon=float(eps_text),
                sampling=sampling,
                time_limit=args.time_limit,
                require_verified=False,
            )
        except (InfeasibleSpecError, SynthesisTimeout) as exc:
            print(
                f"{scenario.name:<9} {deg_text:<7} {sampling:<8} {type(exc).__name__}: "
                f"{str(exc).splitlines()[0]} after {time.perf_counter() - t0:.1f} s"
            )
            continue
        wall = time.perf_counter() - t0
        c = ts.certificate
        deg = c["degree"] if isinstance(c["degree"], int) else deg_text
        samples = f"{c['samples']['times']}t/{c['samples']['unsafe']}W"
        lip = f"{c['lipschitz']['estimated']['L']:.3f}/{c['lipschitz']['exact']['L']:.3f}"
        print(
            f"{scenario.name:<9} {str(deg):<7} {sampling:<8} {samples:>14} {c['epsilon']:>7.3f} "
            f"{c['eta']:>8.4f} {lip:>15} {str(c['theorem_3_2']):>7} {str(c['verified']):>6} "
            f"{c['verification']['margin']:>7.3f} {wall:>8.1f}"
        )
    print(
        "\npaper (i7-7700): omni4, degrees 2/2/2/3, epsilon 0.002, eta* -0.05, L 7.817, Thm 3.2 "
        "holds, 208 s"
    )
    print(
        "L is max{L_L, L_U, L_L+L_U, L_L+1, L_U+1}; Thm 3.2 holds when eta* + L epsilon <= 0 "
        "(estimated L)."
    )


if __name__ == "__main__":
    main()
