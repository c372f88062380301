"""Environment speed: env steps per second with random actions, and reset time.

Usage::

    .venv/bin/python benchmarks/env_speed.py [--steps 3000] [--runs 5] [--scenarios omni4 drone4]

Prints a markdown table. Steps/s is the median over ``--runs`` runs of ``--steps`` parallel
``env.step`` calls (one call advances all M agents by dt) with uniform random actions drawn
beforehand from a seeded generator (so action sampling is not timed), resetting when an
episode ends; "CPU" is the same rate measured with process time, which is less sensitive
to other load on a shared machine. Reset time is the median over the runs of the mean of
100 ``env.reset()`` calls. A last line times raw pymunk (4 discs, velocities set, one
``Space.step`` per step) in the same conditions, as a yardstick for the machine's load.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import stt_env


def bench_steps(env, steps: int, rng: np.random.Generator) -> tuple[float, float]:
    """(wall, cpu) env steps per second for ``steps`` steps with pre-drawn random actions."""
    pool = [
        {a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32) for a in env.possible_agents}
        for _ in range(256)
    ]
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        if not env.agents:
            env.reset()
        env.step(pool[k & 255])
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def bench_reset(env, n: int = 100) -> float:
    """Mean wall time of one ``env.reset()`` (ms)."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t0) / n * 1e3


def bench_raw_pymunk(steps: int) -> float:
    """Steps/s of a bare pymunk space with 4 discs whose velocities are set every step."""
    import math

    import pymunk

    space = pymunk.Space()
    bodies = []
    for j in range(4):
        body = pymunk.Body(1.0, math.inf)
        body.position = (1.0 + j, 1.0)
        space.add(body, pymunk.Circle(body, 0.1))
        bodies.append(body)
    t0 = time.perf_counter()
    for k in range(steps):
        for body in bodies:
            body.velocity = (0.1, 0.0)
        space.step(0.02)
    return steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--scenarios", nargs="+", default=["omni4", "omni4_dynamic", "drone4"])
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    for name in args.scenarios:
        env = stt_env.parallel_env(name)
        bench_steps(env, 200, rng)  # warm up
        results = [bench_steps(env, args.steps, rng) for _ in range(args.runs)]
        resets = [bench_reset(env) for _ in range(args.runs)]
        wall = statistics.median(r[0] for r in results)
        cpu = statistics.median(r[1] for r in results)
        M = len(env.possible_agents)
        rows.append((name, env.scenario.dynamics, M, wall, wall * M, cpu, statistics.median(resets)))
    print("| scenario | dynamics | agents | env steps/s | agent steps/s | env steps/s (CPU) | reset (ms) |")
    print("|---|---|---|---|---|---|---|")
    for name, dyn, M, wall, agent_rate, cpu, reset in rows:
        print(f"| {name} | {dyn} | {M} | {wall:,.0f} | {agent_rate:,.0f} | {cpu:,.0f} | {reset:.2f} |")
    raw = statistics.median(bench_raw_pymunk(args.steps) for _ in range(args.runs))
    print(f"\nraw pymunk, 4 discs, same conditions: {raw:,.0f} steps/s")


if __name__ == "__main__":
    main()
