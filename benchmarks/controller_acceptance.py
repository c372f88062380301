"""Acceptance numbers of the STT controller in the environment (issue 5).

For each scenario, seeded episodes under its default bounded disturbance: how many
episodes keep every agent inside its reference tube at every step, collisions, unsafe
contacts, targets reached at t_c, saturation and boundary-clip events, mean control effort.
Then a disturbance sweep (default on omni4; same tubes, larger bounds): the largest bound
with zero tube violations. Prints markdown tables.

    .venv/bin/python benchmarks/controller_acceptance.py  # 100 episodes each (minutes)
    .venv/bin/python benchmarks/controller_acceptance.py --episodes 5 --sweep-episodes 3
    .venv/bin/python benchmarks/controller_acceptance.py --scenarios "" --sweep-scenario drone4 \
        --model sinusoidal
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from stt_env.controller import STTController
from stt_env.environment import parallel_env
from stt_env.scenarios import get_scenario
from stt_env.synthesis import reference_tubes

SCENARIOS = ("omni4", "drone4", "omni4_dynamic")
BOUNDS = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0)


@dataclass
class Tally:
    """Counts over episodes of one configuration."""

    episodes: int = 0
    in_tube: int = 0  # episodes with every agent in its tube at every step
    violation_steps: int = 0  # agent-steps outside the tube
    collisions: int = 0  # episodes with any contact (agent, wall or obstacle)
    unsafe: int = 0  # episodes with any unsafe-set contact
    reached: int = 0  # episodes with every agent in its target at t_c
    tras: int = 0  # episodes with every agent's T-RAS satisfied
    saturations: int = 0
    clips: int = 0
    effort: list = field(default_factory=list)  # per agent and episode, sum |u|^2 dt
    first_violation: list = field(
        default_factory=list
    )  # time (s) of each episode's first violation
    seconds: float = 0.0


def run(scenario, episodes: int, seed: int, tubes=None, gains=None, **options) -> Tally:
    """``episodes`` seeded episodes (seeds seed, seed+1, ...) of the controller on ``scenario``.

    ``options`` go to :func:`stt_env.environment.parallel_env` (e.g. ``init_margin``).
    """
    env = parallel_env(scenario, tubes=tubes, **options)
    ctl = STTController(gains)
    tally = Tally()
    start = time.perf_counter()
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        ctl.reset(env)
        first = None
        while env.agents:
            t = env.t
            obs, _, _, _, info = env.step(ctl.act(obs))
            if first is None and any(i["tube_violation"] for i in info.values()):
                first = t
        eps = info  # the last step's info carries the episode's counters and verdict
        tally.episodes += 1
        viol = sum(e["tube_violations"] for e in eps.values())
        tally.violation_steps += viol
        tally.in_tube += viol == 0
        tally.collisions += any(e["collisions"] for e in eps.values())
        tally.unsafe += any(e["unsafe_steps"] for e in eps.values())
        tally.reached += all(i["in_target"] for i in info.values())
        tally.tras += all(e["tras_satisfied"] for e in eps.values())
        tally.saturations += ctl.stats["saturations"]
        tally.clips += ctl.stats["boundary_clips"]
        tally.effort.extend(e["episode_effort"] for e in eps.values())
        if first is not None:
            tally.first_violation.append(first)
    tally.seconds = time.perf_counter() - start
    return tally


def acceptance_table(rows: list[tuple[str, Tally]]) -> str:
    head = (
        "| scenario | episodes | all agents in tube every step | tube-violation agent-steps | "
        "collisions "
        "| unsafe contacts | all targets reached at t_c | T-RAS satisfied | saturations / episode "
        "| boundary clips / episode | mean effort / agent (sum of a^2 dt) |\n|" + "---|" * 11
    )
    lines = [head]
    for name, t in rows:
        n = t.episodes
        lines.append(
            f"| {name} | {n} | {t.in_tube}/{n} | {t.violation_steps} | {t.collisions} | {t.unsafe} "
            f"| {t.reached}/{n} | {t.tras}/{n} | {t.saturations / n:.1f} | {t.clips / n:.1f} | "
            f"{np.mean(t.effort):.2f} |"
        )
    return "\n".join(lines)


def sweep_table(rows: list[tuple[float, Tally]]) -> str:
    lines = [
        "| disturbance bound | episodes | episodes in tube | tube-violation agent-steps | "
        "collisions | unsafe "
        "| T-RAS satisfied | first violation (s, earliest) | mean effort / agent |\n|" + "---|" * 9
    ]
    for b, t in rows:
        n = t.episodes
        first = f"{min(t.first_violation):.2f}" if t.first_violation else "-"
        lines.append(
            f"| {b:g} | {n} | {t.in_tube}/{n} | {t.violation_steps} | {t.collisions} | {t.unsafe} "
            f"| {t.tras}/{n} | {first} | {np.mean(t.effort):.2f} |"
        )
    ok = [b for b, t in rows if t.in_tube == t.episodes]
    largest = max(
        (b for b in ok if all(x in ok for x in [c for c, _ in rows if c <= b])), default=None
    )
    lines.append("")
    lines.append(
        f"Largest bound with zero tube violations in every episode: {largest:g}"
        if largest is not None
        else "Every bound gave tube violations."
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100, help="episodes per scenario (default 100)")
    ap.add_argument(
        "--sweep-episodes",
        type=int,
        default=None,
        help="episodes per sweep bound (default --episodes)",
    )
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument(
        "--scenarios", default=",".join(SCENARIOS), help="comma-separated scenario names"
    )
    ap.add_argument(
        "--bounds", default=",".join(map(str, BOUNDS)), help="omni4 sweep bounds, comma-separated"
    )
    ap.add_argument(
        "--model", default="random", help="disturbance model: random, sinusoidal or none"
    )
    ap.add_argument(
        "--sweep-scenario",
        default="omni4",
        help="scenario of the disturbance sweep (default omni4)",
    )
    ap.add_argument(
        "--init-margin",
        type=float,
        default=None,
        help="env init_margin: starts uniform in the start box shrunk by this fraction of its "
        "half-size",
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    sweep_n = args.episodes if args.sweep_episodes is None else args.sweep_episodes

    options = {"disturbance": args.model}
    if args.init_margin is not None:
        options["init_margin"] = args.init_margin
    rows = []
    for name in [s for s in args.scenarios.split(",") if s]:
        t = run(name, args.episodes, args.seed, **options)
        rows.append((name, t))
        print(f"# {name}: {t.episodes} episodes in {t.seconds:.1f} s", file=sys.stderr)
    starts = "" if args.init_margin is None else f", init_margin={args.init_margin:g}"
    if rows:
        print(
            f"### STT controller acceptance (default disturbance bound, {args.model} model, seeds "
            f"{args.seed}..{args.seed + args.episodes - 1}{starts})\n"
        )
        print(acceptance_table(rows))

    if sweep_n > 0 and args.bounds:
        name = args.sweep_scenario
        tubes = reference_tubes(get_scenario(name))
        srows = []
        for b in [float(x) for x in args.bounds.split(",") if x]:
            t = run(get_scenario(name, disturbance=b), sweep_n, args.seed, tubes=tubes, **options)
            srows.append((b, t))
            print(f"# {name} bound {b}: {t.seconds:.1f} s", file=sys.stderr)
        print(
            f"\n### Disturbance sweep on {name} ({sweep_n} episodes per bound, {args.model} model, "
            f"{name}'s reference tubes)\n"
        )
        print(sweep_table(srows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
