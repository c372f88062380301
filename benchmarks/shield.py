"""The tube shield measured (issue 12): shielded policies against plain STT on the built-ins.

For each scenario and policy, seeded episodes under the scenario's default disturbance
(random model, shipped reference tubes), each policy wrapped by ``stt_env.shield`` with its
default settings: T-RAS success, tube-violation agent-steps, how much of the policy survives
(agent-steps in which the shield changed the policy's action, mean change per agent-step,
mean policy weight), effort and reach time, next to the plain STT controller (``stt``).
``adversary`` is :class:`stt_env.shielding.TubeAdversary` (full action away from the tube
centre every step). ``--ablation`` adds the adversary under settings that break the argument.
Prints one markdown table per scenario.

    .venv/bin/python benchmarks/shield.py                              # 100 episodes each (minutes)
    .venv/bin/python benchmarks/shield.py --episodes 5 --scenarios omni4
    .venv/bin/python benchmarks/shield.py --scenarios omni4 --policies adversary --ablation
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from stt_env.environment import parallel_env
from stt_env.evaluation import resolve_policy, run_episode
from stt_env.scenarios import get_scenario
from stt_env.shielding import Shield, TubeAdversary

SCENARIOS = ("omni4", "omni4_dynamic", "drone4")
POLICIES = ("random", "go_to_goal", "potential_field", "adversary")
#: Settings that break the argument (docs/shield.md): label -> shield settings.
ABLATIONS = {
    "no layer (weight 0 only at the face)": {"layer": 0.0, "blend": 0.05, "min_layer": 0.0},
    "layer narrower than one step": {"layer": 0.05, "blend": 0.1, "min_layer": 0.0},
    "no heading zone (omni)": {"heading_limit": 1.0, "heading_blend": 0.05},
    "no velocity funnel (drone)": {"funnel_layer": 0.0, "funnel_blend": 1e-6},
}
COLUMNS = ("policy", "episodes", "T-RAS", "tube-violation agent-steps", "episodes in tube", "changed steps",
           "mean change / agent-step", "mean weight", "effort / agent", "reach time mean (s)", "errors")


def make(name: str, settings: dict | None):
    """The policy ``name`` (``stt`` plain, anything else shielded with ``settings``)."""
    if name == "stt":
        return resolve_policy("stt")()
    inner = TubeAdversary() if name == "adversary" else resolve_policy(name)()
    return Shield(inner, **(settings or {}))


def run_chunk(scenario_name: str, name: str, settings: dict | None, seeds: list[int]) -> list[dict]:
    """Episodes of one configuration; one dict per episode."""
    scenario = get_scenario(scenario_name)
    env = parallel_env(scenario)
    out = []
    for seed in seeds:
        policy = make(name, settings)
        rec = run_episode(env, policy, scenario, seed, seed)
        m = len(scenario.agents)
        stats = getattr(policy, "stats", None) if isinstance(policy, Shield) else None
        times = [t for t in rec.reach_time.values() if t is not None]
        out.append({
            "tras": rec.tras_success,
            "violations": int(round(rec.out_of_tube_fraction * rec.steps * m)),
            "effort": rec.effort,
            "reach": float(np.mean(times)) if times else np.nan,
            "error": rec.error,
            "agent_steps": stats["agent_steps"] if stats else rec.steps * m,
            "changed": stats["changed"] if stats else 0,
            "change_sum": stats["change_sum"] if stats else 0.0,
            "weight_sum": stats["weight_sum"] if stats else 0.0,
        })
    env.close()
    return out


def measure(pool, scenario: str, name: str, settings: dict | None, episodes: int, seed: int, workers: int) -> dict:
    seeds = list(range(seed, seed + episodes))
    chunks = [seeds[i::workers] for i in range(workers) if seeds[i::workers]]
    if pool is None:
        rows = [r for c in chunks for r in run_chunk(scenario, name, settings, c)]
    else:
        rows = [r for f in [pool.submit(run_chunk, scenario, name, settings, c) for c in chunks] for r in f.result()]
    steps = sum(r["agent_steps"] for r in rows)
    shielded = name != "stt"
    return {
        "episodes": len(rows),
        "tras": sum(r["tras"] for r in rows),
        "violations": sum(r["violations"] for r in rows),
        "in_tube": sum(r["violations"] == 0 for r in rows),
        "changed": sum(r["changed"] for r in rows) / steps if shielded else None,
        "change": sum(r["change_sum"] for r in rows) / steps if shielded else None,
        "weight": sum(r["weight_sum"] for r in rows) / steps if shielded else None,
        "effort": float(np.mean([r["effort"] for r in rows])),
        "reach": float(np.nanmean([r["reach"] for r in rows])) if any(np.isfinite(r["reach"]) for r in rows) else np.nan,
        "errors": sum(r["error"] is not None for r in rows),
    }


def row(label: str, s: dict) -> str:
    def pct(v):
        return "-" if v is None else f"{v:.1%}"

    def num(v, f="{:.2f}"):
        return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f.format(v)

    n = s["episodes"]
    return (f"| {label} | {n} | {s['tras']}/{n} | {s['violations']} | {s['in_tube']}/{n} | {pct(s['changed'])} | "
            f"{num(s['change'])} | {num(s['weight'])} | {num(s['effort'], '{:.1f}')} | {num(s['reach'])} | {s['errors']} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--policies", default=",".join(POLICIES), help=f"shielded policies (from {POLICIES} or registry names)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-stt", action="store_true", help="skip the plain STT row")
    ap.add_argument("--ablation", action="store_true", help="also run the adversary under the ABLATIONS settings")
    args = ap.parse_args()
    scenarios = [s for s in args.scenarios.split(",") if s]
    policies = [p for p in args.policies.split(",") if p]
    pool = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    try:
        for sc in scenarios:
            t0 = time.perf_counter()
            print(f"\n{sc}: {args.episodes} episodes per policy, seeds {args.seed}..{args.seed + args.episodes - 1}, "
                  f"default disturbance, shield defaults\n")
            print("| " + " | ".join(COLUMNS) + " |")
            print("|---|" + "---:|" * (len(COLUMNS) - 1))
            configs = ([] if args.no_stt else [("stt (plain)", "stt", None)])
            configs += [(f"shield:{p}", p, None) for p in policies]
            if args.ablation:
                other = "(drone)" if get_scenario(sc).dynamics == "omni" else "(omni)"
                configs += [(f"shield:adversary, {k}", "adversary", v) for k, v in ABLATIONS.items() if other not in k]
            for label, name, settings in configs:
                print(row(label, measure(pool, sc, name, settings, args.episodes, args.seed, args.workers)), flush=True)
            print(f"\n({time.perf_counter() - t0:.0f} s)")
    finally:
        if pool is not None:
            pool.shutdown()


if __name__ == "__main__":
    main()
