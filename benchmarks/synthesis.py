"""Tube synthesis benchmark: prints a markdown table (backend, scenario, size, time, margin, verified).

Usage::

    .venv/bin/python benchmarks/synthesis.py            # MILP cases (median of 3) + one z3 omni4 run
    .venv/bin/python benchmarks/synthesis.py --no-z3 --runs 1

MILP cases: omni4, drone4, omni4_dynamic and ``random_scenario(n, n // 2, seed)`` for
n = 4, 8, 16. Time is the wall-clock time of ``synthesize`` (model building, HiGHS,
polish, verification and the exact Lipschitz constants included), the median of
``--runs``. Margin: the MILP's guaranteed clearance m (metres, capped at 0.05); for z3
it is -eta*, the paper's SOP margin (positive = clearance at the samples). The z3
backend is the paper's method and slow: it runs once (the paper reports 208 s on an
i7-7700 for omni4).
"""

from __future__ import annotations

import argparse
import statistics
import time

from stt_env.scenarios import get_scenario, random_scenario
from stt_env.synthesis import InfeasibleSpecError, SynthesisTimeout, synthesize
from stt_env.verification import verify


def _cases(seed: int):
    yield "omni4", get_scenario("omni4")
    yield "drone4", get_scenario("drone4")
    yield "omni4_dynamic", get_scenario("omni4_dynamic")
    for n in (4, 8, 16):
        yield f"random {n} agents (seed {seed})", random_scenario(n, n // 2, seed)


def _run(scenario, backend: str, time_limit: float | None):
    t0 = time.perf_counter()
    tubes = synthesize(scenario, backend=backend, time_limit=time_limit)
    elapsed = time.perf_counter() - t0
    cert = tubes.certificate
    margin = cert["margin"] if backend == "milp" else -float(cert["eta"])
    return elapsed, margin, verify(scenario, tubes).ok, cert


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="MILP runs per case (median reported)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random scenarios")
    parser.add_argument("--no-z3", action="store_true", help="skip the z3 omni4 run")
    parser.add_argument("--z3-time-limit", type=float, default=1800.0, help="time limit of the z3 run (s)")
    args = parser.parse_args()

    print("| backend | scenario | agents | obstacles | solve time (s) | margin (m) | verified | template |")
    print("|---|---|---:|---:|---:|---:|---|---|")
    for label, sc in _cases(args.seed):
        times, result = [], None
        for _ in range(max(1, args.runs)):
            elapsed, margin, ok, cert = _run(sc, "milp", None)
            times.append(elapsed)
            result = (margin, ok, cert)
        margin, ok, cert = result
        s = cert["settings"]
        template = f"degree {s['degree']}, {s['segments']} segments, {cert['strategy']}"
        print(f"| milp | {label} | {len(sc.agents)} | {len(sc.obstacles)} | {statistics.median(times):.3f} | "
              f"{margin:.4f} | {ok} | {template} |", flush=True)
    if not args.no_z3:
        sc = get_scenario("omni4")
        try:
            elapsed, margin, ok, cert = _run(sc, "z3", args.z3_time_limit)
            print(f"| z3 | omni4 (1 run; paper: 208 s) | 4 | 1 | {elapsed:.1f} | {margin:.4f} | {ok} | "
                  f"degree {cert.get('degree')} |", flush=True)
        except (InfeasibleSpecError, SynthesisTimeout, ImportError) as exc:
            print(f"| z3 | omni4 (1 run) | 4 | 1 | - | - | {type(exc).__name__}: {str(exc)[:80]} | |", flush=True)


if __name__ == "__main__":
    main()
