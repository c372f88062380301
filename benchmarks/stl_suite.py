"""The stl-v0 leaderboard: STL success of STT and the reactive baselines, N seeds per entry.

An episode succeeds when no policy or env error happened, every agent started in its
start box, was never unsafe, touched no other agent, and every agent's whole task (its
T-RAS pair and its spec, :func:`stt_env.stl.agent_clauses`) holds on its sampled
trajectory (:func:`stt_env.stl.verdict`, the env's ``spec_satisfied`` at the last step).
Episodes run with the entry's env options and seeds ``entry.seed + i`` on the vector env;
STT runs 100 per entry (the issue's bar), each reactive baseline 20 (the CBF's per-step QPs
make 100 an hour on a loaded machine).

    python benchmarks/stl_suite.py [--episodes 100] [--baseline-episodes 20] [--policies ...]
        [--entries ...]
        [--json benchmarks/results/stl-v0/leaderboard.json] [--figure docs/img/stl_key_door2.png]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from stt_env import stl
from stt_env.evaluation import evaluate
from stt_env.suites import get_suite

POLICIES = ("stt", "go_to_goal", "potential_field", "cbf")


def spec_success(entry, rec) -> bool:
    """Whether episode record ``rec`` (with its trajectory) of ``entry`` met every agent's task."""
    sc = entry.scenario
    if rec.error is not None or not rec.started_in_start or rec.collisions or rec.unsafe_steps:
        return False
    traj = rec.trajectory
    keep = ~np.isnan(traj).any(axis=(1, 2))
    traj = traj[keep]
    t = np.arange(traj.shape[0]) * sc.dt
    return all(
        stl.verdict(stl.agent_clauses(sc, a.name), t, traj[:, j]) for j, a in enumerate(sc.agents)
    )


def run(entries, policies, episodes: int, baseline_episodes: int) -> list[dict]:
    rows = []
    for e in entries:
        tubes = e.tubes()
        row = {
            "entry": e.name,
            "agents": len(e.scenario.agents),
            "dynamics": e.scenario.dynamics,
            "level": e.level,
        }
        for p in policies:
            t0 = time.perf_counter()
            n = episodes if p == "stt" else baseline_episodes
            res = evaluate(
                p,
                e.scenario,
                episodes=n,
                seed=e.seed,
                num_envs=n,
                record_trajectories=True,
                tubes=tubes,
                progress=False,
                **e.env,
            )
            ok = [spec_success(e, r) for r in res.records]
            row[p] = {
                "episodes": n,
                "spec_success_rate": float(np.mean(ok)),
                "tras_success_rate": float(res.summary["tras_success_rate"]),
                "tube_violation_episodes": int(
                    sum(r.out_of_tube_step_share > 0 for r in res.records)
                ),
                "errors": int(sum(r.error is not None for r in res.records)),
                "seconds": round(time.perf_counter() - t0, 1),
            }
            print(
                f"{e.name:<22} {p:<16} spec {row[p]['spec_success_rate']:6.1%}  "
                f"T-RAS {row[p]['tras_success_rate']:6.1%}  out-of-tube episodes "
                f"{row[p]['tube_violation_episodes']:3d}  ({row[p]['seconds']} s)",
                flush=True,
            )
        rows.append(row)
    return rows


def table(rows, policies) -> str:
    head = "| entry | agents | model | " + " | ".join(policies) + " |"
    sep = "|---|---|---|" + "---|" * len(policies)
    lines = [head, sep]
    for r in rows:
        cells = [f"{r[p]['spec_success_rate']:.0%}" for p in policies]
        lines.append(
            f"| {r['entry']} | {r['agents']} | {r['dynamics']} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100, help="STT episodes per entry")
    ap.add_argument("--baseline-episodes", type=int, default=20, help="per entry, each baseline")
    ap.add_argument("--policies", nargs="*", default=list(POLICIES))
    ap.add_argument("--entries", nargs="*", default=None)
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument(
        "--figure", default=None, help="draw the key_door2 tubes with their clause windows here"
    )
    args = ap.parse_args()
    suite = get_suite("stl-v0")
    entries = suite.select(args.entries)
    if args.figure:
        from stt_env.stl.figure import plot_spec_tubes
        from stt_env.verification import verify

        e = suite.entry("key_door2")
        tubes = e.tubes()
        res = evaluate(
            "stt",
            e.scenario,
            episodes=1,
            seed=e.seed,
            record_trajectories=True,
            tubes=tubes,
            **e.env,
        )
        wit = verify(e.scenario, tubes).witnesses
        plot_spec_tubes(
            e.scenario, tubes, "K0", res.records[0].trajectory[:, 0], args.figure, wit["K0"]
        )
    t0 = time.perf_counter()
    rows = run(entries, args.policies, args.episodes, args.baseline_episodes)
    print(
        f"\nSTT {args.episodes}, baselines {args.baseline_episodes} episodes per entry, "
        f"{time.perf_counter() - t0:.0f} s\n"
    )
    print(table(rows, args.policies))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(
            json.dumps(
                {
                    "episodes": args.episodes,
                    "baseline_episodes": args.baseline_episodes,
                    "rows": rows,
                },
                indent=1,
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
