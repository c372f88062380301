"""Tube synthesis benchmark: prints markdown tables (scenario, agents, time, margin, verified).

Usage::

    .venv/bin/python benchmarks/synthesis.py                    # built-ins, scale rows, z3 omni4
    .venv/bin/python benchmarks/synthesis.py --no-z3 --runs 1 --plot docs/img/synthesis_scale.png
    .venv/bin/python benchmarks/synthesis.py --feasibility 100  # random-task feasibility rates only

Built-in rows: omni4, drone4, omni4_dynamic, each with the default MILP (lazy constraint
generation, corridor-first prioritised planning) and with the reference encoding of the
same run (``lazy=False, corridor=None``: every disjunction up front), median of ``--runs``.
Scale rows: ``random_scenario(n, n // 2, seed, dynamics)`` for omni and drone at n = 4,
16, 32, 64, 128 (one run each above 16 agents; ``--max-agents`` caps n). Time is the
wall-clock time of ``synthesize`` (model building, HiGHS, polish, verification and the
exact Lipschitz constants included); CPU is its process time (single-threaded, so on a
shared machine it is what the run would take alone, up to cache contention), and the load
average (1 min) is read after each row. Margin: the MILP's guaranteed clearance (m, capped at
0.05); for z3 it is -eta*, the paper's SOP margin. ``--time-limit`` bounds each scale row
(a row that runs out says so).

``--feasibility N``: for N seeds at 4, 16 and 64 agents (omni and drone), the share of
random tasks in which every agent alone has a tube
(:func:`~stt_env.synthesis.milp.infeasible_alone`,
after the geometric check), and for 4 agents the share that full synthesis solves
(``--feasibility-sizes``, ``--feasibility-models`` choose the rows).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from stt_env.scenarios import get_scenario, random_scenario
from stt_env.synthesis import InfeasibleSpecError, SynthesisTimeout, synthesize
from stt_env.synthesis.milp import infeasible_alone
from stt_env.synthesis.precheck import check_connected
from stt_env.verification import verify

SIZES = (4, 16, 32, 64, 128)
REFERENCE = {"lazy": False, "corridor": None}


def _run(scenario, backend: str = "milp", time_limit: float | None = None, **options):
    t0, c0 = time.perf_counter(), time.process_time()
    tubes = synthesize(scenario, backend=backend, time_limit=time_limit, **options)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    cert = tubes.certificate
    margin = cert["margin"] if backend == "milp" else -float(cert["eta"])
    return elapsed, margin, verify(scenario, tubes).ok, {**cert, "cpu": cpu}


def _median(scenario, runs: int, **options):
    """(median wall time, margin, verified, certificate with "cpu": median CPU time (s))."""
    times, cpus, result = [], [], None
    for _ in range(max(1, runs)):
        elapsed, margin, ok, cert = _run(scenario, **options)
        times.append(elapsed)
        cpus.append(cert["cpu"])
        result = (margin, ok, {**cert, "cpu": statistics.median(cpus)})
    return statistics.median(times), *result


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def _template(cert) -> str:
    s = cert["settings"]
    return f"degree {s['degree']}, {s['segments']} segments, {cert['strategy']}"


def builtins(runs: int) -> None:
    print(
        "| scenario | agents | time (s) | CPU (s) | reference encoding (s) | speed-up | "
        "margin (m) | verified | template | load average |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|---|---:|")
    for name in ("omni4", "drone4", "omni4_dynamic"):
        sc = get_scenario(name)
        t, margin, ok, cert = _median(sc, runs)
        t_ref, *_ = _median(sc, runs, **REFERENCE)
        print(
            f"| {name} | {len(sc.agents)} | {t:.3f} | {cert['cpu']:.3f} | {t_ref:.3f} | "
            f"{t_ref / t:.2f}x | {margin:.4f} | {ok} | {_template(cert)} | {_load()} |",
            flush=True,
        )


def scale(runs: int, seed: int, max_agents: int, time_limit: float | None, sizes=SIZES):
    print(
        "| dynamics | agents | obstacles | horizon (s) | time (s) | CPU (s) | margin (m) | "
        "verified | template | load average |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|---|---:|")
    points = []
    for n in (n for n in sizes if n <= max_agents):
        for dyn in ("omni", "drone"):
            sc = random_scenario(n, n // 2, seed, dynamics=dyn)
            head = f"| {dyn} | {n} | {n // 2} | {sc.horizon:g} |"
            try:
                t, margin, ok, cert = _median(sc, runs if n <= 16 else 1, time_limit=time_limit)
            except SynthesisTimeout:
                print(f"{head} > {time_limit:g} (time limit) | - | - | - | - | {_load()} |")
                continue
            except InfeasibleSpecError as exc:
                print(f"{head} - | - | - | infeasible: {str(exc)[:80]} | - | {_load()} |")
                continue
            points.append((dyn, n, t))
            print(
                f"{head} {t:.2f} | {cert['cpu']:.2f} | {margin:.4f} | {ok} | {_template(cert)} | "
                f"{_load()} |",
                flush=True,
            )
    return points


def feasibility(seeds: int, sizes=(4, 16, 64), models=("omni", "drone")) -> None:
    print(
        "| dynamics | agents | seeds | every agent alone has a tube | full synthesis solves | time "
        "(s) |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for n in sizes:
        for dyn in models:
            t0 = time.perf_counter()
            alone = solved = 0
            for seed in range(seeds):
                sc = random_scenario(n, n // 2, seed, dynamics=dyn)
                try:
                    check_connected(sc)
                except InfeasibleSpecError:
                    continue
                if infeasible_alone(sc):
                    continue
                alone += 1
                if n == 4:
                    try:
                        synthesize(sc)
                        solved += 1
                    except (InfeasibleSpecError, SynthesisTimeout):
                        pass
            full = f"{solved}/{seeds}" if n == 4 else "-"
            print(
                f"| {dyn} | {n} | {seeds} | {alone}/{seeds} | {full} | "
                f"{time.perf_counter() - t0:.0f} |",
                flush=True,
            )


def plot(points, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for dyn, marker in (("omni", "o"), ("drone", "s")):
        xs = [n for d, n, _ in points if d == dyn]
        ys = [t for d, _, t in points if d == dyn]
        ax.plot(xs, ys, marker=marker, label=dyn)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("agents (random_scenario(n, n // 2, seed))")
    ax.set_ylabel("synthesis time (s)")
    ax.set_title("MILP synthesis, lazy constraints, 2-core machine")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--runs", type=int, default=3, help="runs per built-in and small case (median reported)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the random scenarios")
    parser.add_argument("--max-agents", type=int, default=128, help="largest random task")
    parser.add_argument(
        "--sizes", default=",".join(map(str, SIZES)), help="agent counts of the scale rows"
    )
    parser.add_argument("--no-builtins", action="store_true", help="skip the built-in rows")
    parser.add_argument("--time-limit", type=float, default=None, help="limit per scale row (s)")
    parser.add_argument("--no-z3", action="store_true", help="skip the z3 omni4 run")
    parser.add_argument(
        "--z3-time-limit", type=float, default=1800.0, help="time limit of the z3 run (s)"
    )
    parser.add_argument(
        "--feasibility",
        type=int,
        default=0,
        metavar="N",
        help="only the feasibility rates of random tasks over N seeds",
    )
    parser.add_argument(
        "--feasibility-sizes", default="4,16,64", help="agent counts of --feasibility"
    )
    parser.add_argument(
        "--feasibility-models",
        default="omni,drone",
        help="dynamics of --feasibility (one per process runs them side by side)",
    )
    parser.add_argument("--plot", default=None, help="write the time-vs-agents plot (PNG) here")
    args = parser.parse_args()

    if args.feasibility:
        feasibility(
            args.feasibility,
            [int(n) for n in args.feasibility_sizes.split(",")],
            args.feasibility_models.split(","),
        )
        return
    if not args.no_builtins:
        builtins(args.runs)
        print()
    sizes = [int(n) for n in args.sizes.split(",")]
    points = scale(args.runs, args.seed, args.max_agents, args.time_limit, sizes)
    if args.plot:
        plot(points, args.plot)
    if not args.no_z3:
        sc = get_scenario("omni4")
        try:
            elapsed, margin, ok, cert = _run(sc, "z3", args.z3_time_limit)
            print(
                f"\nz3 omni4 (1 run; paper: 208 s): {elapsed:.1f} s, margin {margin:.4f}, verified "
                f"{ok}"
            )
        except (InfeasibleSpecError, SynthesisTimeout, ImportError) as exc:
            print(f"\nz3 omni4: {type(exc).__name__}: {str(exc)[:80]}")


if __name__ == "__main__":
    main()
