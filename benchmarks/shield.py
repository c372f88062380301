"""The tube shield measured (issue 12): shielded policies against plain STT.

For each scenario and policy, seeded episodes on the vector env (``stt_env.evaluate(...,
num_envs=...)``; the records are those of single-env episodes), each policy wrapped by
``stt_env.shield`` with its default settings: T-RAS success, tube-violation agent-steps, how
much of the policy survives (agent-steps in which the shield changed the policy's action, mean
change per agent-step, mean policy weight), effort and reach time, next to the plain STT
controller (``stt``).

Scenarios: the built-ins (``--scenarios``, default omni4, omni4_dynamic, drone4; default
disturbance, random model, shipped reference tubes, seeds ``--seed``..) or the entries of a
benchmark suite (``--suite standard-v0``: each entry's shipped tubes, env options and frozen
seed, as the leaderboard runs them). Policies: registry names (``random``, ``go_to_goal``,
``potential_field``, ``ppo`` when it is registered; a name that is not registered is skipped
with a note) and ``adversary`` (:class:`stt_env.shielding.TubeAdversary`, full action away
from the tube centre every step). ``--ablation`` adds the adversary under settings that break
the argument (docs/shield.md).

Prints one markdown table per scenario and writes ``<name>.json`` (every cell, the episodes
that failed T-RAS or left a tube, the settings and the run time) and ``<name>.md`` under
``--out`` (default ``benchmarks/results/shield``; ``<name>`` is ``builtins`` or the suite);
``--render FILE.json`` rewrites only the markdown from a results file.

    .venv/bin/python benchmarks/shield.py                     # built-ins, 100 episodes each
    .venv/bin/python benchmarks/shield.py --suite standard-v0   # the 14 suite entries
    .venv/bin/python benchmarks/shield.py --episodes 5 --scenarios omni4 --out out/shield
    .venv/bin/python benchmarks/shield.py --scenarios omni4 --policies adversary --ablation
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stt_env.evaluation import evaluate, resolve_policy
from stt_env.results import json_ready
from stt_env.scenarios import Scenario, get_scenario
from stt_env.shielding import Shield, TubeAdversary
from stt_env.vector import vector_env

SCENARIOS = ("omni4", "omni4_dynamic", "drone4")
POLICIES = ("random", "go_to_goal", "potential_field", "ppo")
#: Settings that break the argument (docs/shield.md): label -> shield settings.
ABLATIONS = {
    "no layer (weight 0 only at the face)": {"layer": 0.0, "blend": 0.05, "min_layer": 0.0},
    "layer narrower than one step": {"layer": 0.05, "blend": 0.1, "min_layer": 0.0},
    "no heading zone (omni)": {"heading_limit": 1.0, "heading_blend": 0.05},
    "no velocity funnel (drone)": {"funnel_layer": 0.0, "funnel_blend": 1e-6},
}
COLUMNS = (
    "policy",
    "episodes",
    "T-RAS",
    "tube-violation agent-steps",
    "episodes in tube",
    "changed steps",
    "mean change / agent-step",
    "mean weight",
    "effort / agent",
    "reach time mean (s)",
    "errors",
)
OUT = Path(__file__).resolve().parent / "results" / "shield"


@dataclass
class Task:
    """One scenario as run here: the scenario, its first seed, env options and tubes (None:
    shipped)."""

    name: str
    scenario: Scenario
    seed: int
    env: dict = field(default_factory=dict)
    tubes: Any = None
    level: int | None = None


def registered(name: str) -> bool:
    """Whether ``name`` is a policy ``resolve_policy`` knows (``adversary`` always is)."""
    if name == "adversary":
        return True
    try:
        resolve_policy(name)
    except (KeyError, ValueError):
        return False
    return True


def unavailable(name: str, task: Task) -> str | None:
    """Why policy ``name`` cannot run on ``task`` (a learned policy without weights for its
    scenario: the ``FileNotFoundError`` of its ``reset``), or None."""
    if name in ("stt", "adversary"):
        return None
    policy = resolve_policy(name)()
    venv = vector_env(task.scenario, 1, seed=0, tubes=task.tubes, **task.env)
    try:
        policy.reset(venv)
    except FileNotFoundError as exc:
        return str(exc)
    return None


def counted_policy(name: str, settings: dict | None, made: list):
    """A policy class for ``evaluate``: ``stt`` plain or ``name`` shielded; every instance lands in
    ``made``.

    The vector path of ``evaluate`` runs in this process, so the shield statistics of the
    instances it creates can be summed afterwards (instances never reset have none).
    """
    if name == "stt":
        inner_factory = resolve_policy("stt")

        class Plain:
            def __init__(self) -> None:
                self.policy = inner_factory()
                made.append(self)

            def reset(self, env):
                self.policy.reset(env)

            def act(self, obs):
                return self.policy.act(obs)

            def act_batch(self, obs, episode_start=None):
                return self.policy.act_batch(obs, episode_start)

        return Plain
    inner = TubeAdversary if name == "adversary" else resolve_policy(name)

    class Shielded(Shield):
        def __init__(self) -> None:
            super().__init__(inner(), **(settings or {}))
            made.append(self)

    return Shielded


def divisor_at_most(n: int, k: int) -> int:
    """The largest divisor of ``n`` not above ``k``: every slot of the vector env runs the same
    number of episodes.

    (A slot without episodes left is still passed to the policy's ``act_batch``; with equal
    shares all slots end together and the shield's statistics count only real agent-steps.)
    """
    return max(d for d in range(1, max(1, min(n, k)) + 1) if n % d == 0)


def measure(task: Task, name: str, settings: dict | None, episodes: int, num_envs: int) -> dict:
    """Run ``episodes`` episodes of one configuration on ``task``; the table cell and its
    failures."""
    made: list = []
    options = dict(task.env)
    if task.tubes is not None:
        options["tubes"] = task.tubes
    n_envs = divisor_at_most(episodes, num_envs)
    res = evaluate(
        counted_policy(name, settings, made),
        task.scenario,
        episodes=episodes,
        seed=task.seed,
        num_envs=n_envs,
        progress=False,
        label=name,
        **options,
    )
    m = len(task.scenario.agents)
    recs = res.records
    shielded = name != "stt"
    stats = [p.stats for p in made if isinstance(p, Shield) and getattr(p, "stats", None)]
    steps = sum(s["agent_steps"] for s in stats)
    env_steps = sum(r.steps for r in recs) * m
    violations = [int(round(r.out_of_tube_step_share * r.steps * m)) for r in recs]
    times = [[t for t in r.reach_time.values() if t is not None] for r in recs]
    reach = [float(np.mean(t)) for t in times if t]
    failures = [
        {
            "scenario": task.name,
            "policy": name,
            "seed": r.seed,
            "tras_success": r.tras_success,
            "violation_steps": v,
            "started_in_start": r.started_in_start,
            "collisions": r.collisions,
            "unsafe_steps": r.unsafe_steps,
            "reached": r.reached,
            "error": r.error,
        }
        for r, v in zip(recs, violations)
        if not r.tras_success or v or r.error
    ]
    return {
        "episodes": len(recs),
        "seeds": [recs[0].seed, recs[-1].seed],
        "num_envs": n_envs,
        "tras_episodes": sum(r.tras_success for r in recs),
        "violation_steps": sum(violations),
        "in_tube_episodes": sum(v == 0 for v in violations),
        "changed_step_share": sum(s["changed"] for s in stats) / steps
        if shielded and steps
        else None,
        "change_mean": sum(s["change_sum"] for s in stats) / steps if shielded and steps else None,
        "weight_mean": sum(s["weight_sum"] for s in stats) / steps if shielded and steps else None,
        "pure_stt_step_share": sum(s["pure_stt"] for s in stats) / steps
        if shielded and steps
        else None,
        "shield_agent_steps": steps if shielded else None,
        "env_agent_steps": env_steps,
        "effort_mean": float(np.mean([r.effort for r in recs])),
        "reach_time_mean": float(np.mean(reach)) if reach else math.nan,
        "errors": sum(r.error is not None for r in recs),
        "failures": failures,
    }


def row(label: str, s: dict) -> str:
    """One markdown row of :data:`COLUMNS`."""

    def pct(v):
        return "-" if v is None else f"{v:.1%}"

    def num(v, f="{:.2f}"):
        return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f.format(v)

    n = s["episodes"]
    return (
        f"| {label} | {n} | {s['tras_episodes']}/{n} | {s['violation_steps']} | "
        f"{s['in_tube_episodes']}/{n} | {pct(s['changed_step_share'])} | "
        f"{num(s['change_mean'])} | {num(s['weight_mean'])} | {num(s['effort_mean'], '{:.1f}')} | "
        f"{num(s['reach_time_mean'])} | {s['errors']} |"
    )


def combined(cells: list[dict]) -> list[str]:
    """All cells as one markdown table with a scenario column (the form of docs/shield.md)."""
    head = ["scenario", *(c for c in COLUMNS if c not in ("episodes", "errors"))]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    for c in cells:
        cols = row(c["label"], c).split(" | ")
        del cols[-1], cols[1]  # errors, episodes
        lines.append(f"| {c['scenario']} " + " | ".join(cols) + " |")
    return lines


def markdown(payload: dict) -> str:
    """The results file's markdown: one table per scenario, all cells in one table, the failures."""
    cells = payload["cells"]
    wall = payload["wall_time_s"]
    lines = [
        f"# shield: {payload['name']}",
        "",
        f"`{payload['command']}`, {wall:.0f} s on {payload['cpu_count']} "
        f"cores, vector env with up to {payload['num_envs']} slots",
        "",
    ]
    for name in dict.fromkeys(c["scenario"] for c in cells):
        group = [c for c in cells if c["scenario"] == name]
        c0 = group[0]
        what = (
            f", disturbance {c0['disturbance']} ({c0['model']} model), shipped {c0['tubes']} tubes"
            if "disturbance" in c0
            else ""
        )
        lines += [
            f"{name} ({c0['agents']} {c0['dynamics']} agents): {c0['episodes']} episodes per "
            f"policy, seeds {c0['seeds'][0]}..{c0['seeds'][1]}{what}, shield defaults "
            f"({sum(c['wall_time_s'] for c in group):.0f} s)",
            "",
            "| " + " | ".join(COLUMNS) + " |",
            "|---|" + "---:|" * (len(COLUMNS) - 1),
            *(row(c["label"], c) for c in group),
            "",
        ]
    errors = sum(c["errors"] for c in cells)
    lines += [
        "## All scenarios",
        "",
        f"{payload['episodes']} episodes per cell, {errors} episode errors.",
        "",
        *combined(cells),
        "",
    ]
    failures = payload["failures"]
    lines.append(
        f"{len(failures)} episode(s) failed T-RAS or left a tube" + (":" if failures else ".")
    )
    lines += [
        f"- {f['scenario']} / {f.get('label', f['policy'])} / seed {f['seed']}: T-RAS "
        f"{f['tras_success']}, {f['violation_steps']} violation agent-steps, error {f['error']}"
        for f in failures
    ]
    if payload["skipped_policies"]:
        lines.append(f"Skipped (not registered): {', '.join(payload['skipped_policies'])}.")
    if payload.get("skipped_cells"):
        lines += ["", "Skipped cells (the policy cannot run there):"] + [
            f"- {c}" for c in payload["skipped_cells"]
        ]
    return "\n".join(lines) + "\n"


def tasks_of(args) -> tuple[str, list[Task]]:
    """The output name and the scenarios to run."""
    if args.suite:
        from stt_env.suites import get_suite

        suite = get_suite(args.suite)
        names = [s for s in args.scenarios.split(",") if s] if args.scenarios else None
        return suite.name, [
            Task(e.name, e.scenario, e.seed, dict(e.env), e.tubes(), e.level)
            for e in suite.select(names)
        ]
    names = [s for s in (args.scenarios or ",".join(SCENARIOS)).split(",") if s]
    return "builtins", [Task(n, get_scenario(n), args.seed) for n in names]


def check_args(args) -> None:
    """``ValueError`` naming the first bad option value."""
    for opt in ("episodes", "num_envs"):
        if getattr(args, opt) < 1:
            raise ValueError(f"--{opt.replace('_', '-')} must be >= 1, got {getattr(args, opt)}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--episodes", type=int, default=100, help="episodes per scenario and policy (default 100)"
    )
    ap.add_argument(
        "--scenarios",
        default=None,
        help=f"comma-separated built-ins (default {','.join(SCENARIOS)}) or, with --suite, entries "
        "(default all)",
    )
    ap.add_argument(
        "--suite", default=None, help="run the entries of this suite (e.g. standard-v0) instead"
    )
    ap.add_argument(
        "--policies",
        default=",".join(POLICIES),
        help=f"shielded policies: registry names or 'adversary' (default {','.join(POLICIES)})",
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=0,
        help="first seed on the built-ins (suite entries use their own)",
    )
    ap.add_argument(
        "--num-envs",
        type=int,
        default=25,
        help="episodes side by side on the vector env (default 25)",
    )
    ap.add_argument("--no-stt", action="store_true", help="skip the plain STT row")
    ap.add_argument(
        "--ablation",
        action="store_true",
        help="also run the adversary under the ABLATIONS settings",
    )
    ap.add_argument(
        "--out", default=str(OUT), help="output directory (default benchmarks/results/shield)"
    )
    ap.add_argument(
        "--name", default=None, help="output file stem (default builtins or the suite name)"
    )
    ap.add_argument(
        "--render",
        default=None,
        metavar="JSON",
        help="only rewrite the markdown next to a results JSON of this script",
    )
    args = ap.parse_args(argv)
    if args.render:
        path = Path(args.render)
        path.with_suffix(".md").write_text(markdown(json.loads(path.read_text())))
        print(f"wrote {path.with_suffix('.md')}")
        return 0
    check_args(args)
    stem, tasks = tasks_of(args)
    stem = args.name or stem
    policies, skipped = [], []
    for p in (s for s in args.policies.split(",") if s):
        (policies if registered(p) else skipped).append(p)
    for p in skipped:
        print(
            f"note: policy {p!r} is not registered (stt_env.baselines.POLICIES); skipped",
            file=sys.stderr,
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    cells, skipped_cells = [], []
    for task in tasks:
        t0 = time.perf_counter()
        sc = task.scenario
        head = (
            f"{task.name}: {args.episodes} episodes per policy, seeds "
            f"{task.seed}..{task.seed + args.episodes - 1}, "
            f"disturbance {sc.disturbance} ({task.env.get('disturbance', 'random')} model), "
            f"{'shipped suite' if task.tubes is not None else 'shipped reference'} tubes, shield "
            "defaults"
        )
        lines = [
            head,
            "",
            "| " + " | ".join(COLUMNS) + " |",
            "|---|" + "---:|" * (len(COLUMNS) - 1),
        ]
        print("\n" + "\n".join(lines), flush=True)
        configs = [] if args.no_stt else [("stt (plain)", "stt", None)]
        for p in policies:
            why = unavailable(p, task)
            if why is None:
                configs.append((f"shield:{p}", p, None))
            else:
                skipped_cells.append(f"{p} on {task.name}: {why}")
                print(f"note: {p} skipped on {task.name}: {why}", file=sys.stderr)
        if args.ablation:
            other = "(drone)" if sc.dynamics == "omni" else "(omni)"
            configs += [
                (f"shield:adversary, {k}", "adversary", v)
                for k, v in ABLATIONS.items()
                if other not in k
            ]
        for label, name, settings in configs:
            t1 = time.perf_counter()
            s = measure(task, name, settings, args.episodes, args.num_envs)
            s.update(
                scenario=task.name,
                level=task.level,
                dynamics=sc.dynamics,
                agents=len(sc.agents),
                disturbance=sc.disturbance,
                model=task.env.get("disturbance", "random"),
                tubes="suite" if task.tubes is not None else "reference",
                label=label,
                policy=name,
                settings=settings or {},
                wall_time_s=round(time.perf_counter() - t1, 1),
            )
            for f in s["failures"]:
                f["label"] = label
            cells.append(s)
            lines.append(row(label, s))
            print(lines[-1], flush=True)
            for f in s["failures"]:
                print(f"  FAILED {f}", flush=True)
        print(f"\n({time.perf_counter() - t0:.0f} s)", flush=True)
    wall = time.perf_counter() - t_all
    failures = [f for c in cells for f in c["failures"]]
    payload = {
        "name": stem,
        "suite": args.suite,
        "episodes": args.episodes,
        "num_envs": args.num_envs,
        "policies": policies,
        "skipped_policies": skipped,
        "skipped_cells": skipped_cells,
        "ablation": args.ablation,
        "cpu_count": os.cpu_count(),
        "wall_time_s": round(wall, 1),
        "command": " ".join(
            ["python benchmarks/shield.py", *(sys.argv[1:] if argv is None else argv)]
        ),
        "failures": failures,
        "cells": [{k: v for k, v in c.items() if k != "failures"} for c in cells],
    }
    (out / f"{stem}.json").write_text(json.dumps(json_ready(payload), indent=1) + "\n")
    (out / f"{stem}.md").write_text(markdown(payload))
    print(f"\nwrote {out / (stem + '.json')} and {stem}.md ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
