"""Environment speed as ratios measured in one run: parallel_env, the vector env, MPE2, bare pymunk.

Usage::

    .venv/bin/python benchmarks/env_speed.py [--rounds 3] [--seconds 0.6] [--sizes 1 64 1024 4096]

``make bench-env`` installs the benchmark extra (MPE2) first. Every subject is timed for
about ``--seconds`` of wall time per round with uniform random actions drawn beforehand
from a seeded generator (sampling is not timed), all info computed; the subjects are
measured in turn, round after round (``--rounds``), so a change of machine load affects
them alike, and the table gives the median over rounds. Rates are env steps per second,
one env step advancing all M agents of one env by dt; for the vector env at B envs one
call is B env steps. Subjects:

- ``parallel_env`` omni4 and drone4 (PettingZoo dicts, the B = 1 view of the core);
- the vector env omni4 at each B (the default numpy broadphase, and the pymunk one) and
  drone4 at the largest B;
- MPE2 ``simple_spread_v4`` (N = 4, continuous actions), when ``mpe2`` is installed;
- VMAS ``navigation`` (4 agents, CPU, 1 thread) at B = 1,024, when ``vmas`` is installed;
- bare pymunk: 4 discs, velocities set, one ``Space.step`` per step (the machine's yardstick).

``--rigid`` prints only the pymunk rigid-body model (``omni4_rigid``) against the kinematic
omni4 at each ``--sizes`` B.

After the table: the goal ratios (vector omni4 at B = 1,024 over ``parallel_env`` omni4,
``parallel_env`` omni4 over MPE2, vector over VMAS), the memory per env at the largest B
(growth of the process's resident memory when the vector env is built, reset and
stepped), and the time to reset all B envs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Callable

import numpy as np

import stt_env


def rate(step: Callable[[int], None], per_call: int, seconds: float) -> float:
    """Env steps per second of ``step(k)`` (``per_call`` env steps each), timed for ~``seconds``."""
    step(0)
    n, t0 = 0, time.perf_counter()
    while True:
        step(n)
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds and n >= 3:
            return n * per_call / elapsed


def parallel_subject(name: str) -> tuple[Callable[[int], None], int]:
    env = stt_env.parallel_env(name)
    rng = np.random.default_rng(0)
    pool = [{a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
             for a in env.possible_agents} for _ in range(256)]
    env.reset(seed=0)

    def step(k: int) -> None:
        if not env.agents:
            env.reset()
        env.step(pool[k & 255])

    return step, 1


def vector_subject(name: str, B: int, broadphase: str = "numpy") -> tuple[Callable[[int], None], int]:
    venv = stt_env.vector_env(name, B, seed=0, broadphase=broadphase)
    high = venv.single_action_space.high
    rng = np.random.default_rng(0)
    pool = [rng.uniform(-high, high, size=(B, len(venv.possible_agents), high.size)).astype(np.float32)
            for _ in range(8)]
    venv.reset()
    return (lambda k: venv.step(pool[k & 7])), B


def mpe2_subject() -> tuple[Callable[[int], None], int] | None:
    try:
        from mpe2 import simple_spread_v4
    except ImportError:
        return None
    env = simple_spread_v4.parallel_env(N=4, continuous_actions=True, max_cycles=25)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [{a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
             for a in env.possible_agents} for _ in range(256)]

    def step(k: int) -> None:
        if not env.agents:
            env.reset()
        env.step(pool[k & 255])

    return step, 1


def vmas_subject(B: int) -> tuple[Callable[[int], None], int] | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env("navigation", num_envs=B, device="cpu", continuous_actions=True, n_agents=4, seed=0)
    env.reset()
    actions = [env.get_random_action(agent) for agent in env.agents]
    return (lambda k: env.step(actions)), B


def pymunk_subject() -> tuple[Callable[[int], None], int]:
    import pymunk

    space = pymunk.Space()
    bodies = []
    for j in range(4):
        body = pymunk.Body(1.0, math.inf)
        body.position = (1.0 + j, 1.0)
        space.add(body, pymunk.Circle(body, 0.1))
        bodies.append(body)

    def step(k: int) -> None:
        for body in bodies:
            body.velocity = (0.1, 0.0)
        space.step(0.02)

    return step, 1


def resident_mib() -> float:
    """The process's resident memory (MiB), from /proc (0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return 0.0


def memory_and_reset(name: str, B: int) -> tuple[float, float]:
    """(KiB per env of resident growth for a vector env of B envs, ms to reset all B envs)."""
    before = resident_mib()
    venv = stt_env.vector_env(name, B, seed=0)
    venv.reset()
    high = venv.single_action_space.high
    a = np.random.default_rng(0).uniform(-high, high, size=(B, len(venv.possible_agents), high.size))
    for _ in range(3):
        venv.step(a)
    grown = (resident_mib() - before) * 1024 / B
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        venv.reset()
        times.append(time.perf_counter() - t0)
    return grown, statistics.median(times) * 1e3


def rigid_table(sizes: list[int], rounds: int, seconds: float) -> None:
    """The pymunk rigid-body model against the kinematic omni model, vector env at each B
    (``--rigid``): same task (omni4 / omni4_rigid), same random actions scaled to each bound."""
    subjects = {}
    for B in sizes:
        subjects[f"omni4 (kinematic, numpy), B = {B:,}"] = vector_subject("omni4", B)
        subjects[f"omni4_rigid (pymunk), B = {B:,}"] = vector_subject("omni4_rigid", B)
    rates: dict[str, list[float]] = {k: [] for k in subjects}
    for _ in range(rounds):
        for label, (step, per_call) in subjects.items():
            rates[label].append(rate(step, per_call, seconds))
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"\n{os.cpu_count()} cores; median of {rounds} rounds of ~{seconds} s per subject\n")
    print("| B | kinematic omni4 env steps/s | rigid omni4 env steps/s | rigid / kinematic |")
    print("|---:|---:|---:|---:|")
    for B in sizes:
        kin, rig = med[f"omni4 (kinematic, numpy), B = {B:,}"], med[f"omni4_rigid (pymunk), B = {B:,}"]
        print(f"| {B:,} | {kin:,.0f} | {rig:,.0f} | {rig / kin:.3f} |")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=0.6)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--rigid", action="store_true", help="only the rigid vs kinematic table")
    args = parser.parse_args(argv)
    if args.rigid:
        return rigid_table(args.sizes, args.rounds, args.seconds)
    big = max(args.sizes)
    subjects: dict[str, tuple[Callable[[int], None], int]] = {
        "bare pymunk, 4 discs": pymunk_subject(),
        "parallel_env omni4": parallel_subject("omni4"),
        "parallel_env drone4": parallel_subject("drone4"),
    }
    for B in args.sizes:
        subjects[f"vector_env omni4, B = {B:,}"] = vector_subject("omni4", B)
    for B in args.sizes:
        if B >= 64:
            subjects[f"vector_env omni4, B = {B:,}, pymunk broadphase"] = vector_subject("omni4", B, "pymunk")
    subjects[f"vector_env drone4, B = {big:,}"] = vector_subject("drone4", big)
    extra = {"MPE2 simple_spread_v4, N = 4": mpe2_subject(), "VMAS navigation, CPU, B = 1,024": vmas_subject(1024)}
    subjects.update({k: v for k, v in extra.items() if v is not None})
    rates: dict[str, list[float]] = {k: [] for k in subjects}
    for r in range(args.rounds):
        for label, (step, per_call) in subjects.items():
            rates[label].append(rate(step, per_call, args.seconds))
        print(f"round {r + 1}/{args.rounds} done", flush=True)
    med = {k: statistics.median(v) for k, v in rates.items()}
    base = med["parallel_env omni4"]
    print(f"\n{os.cpu_count()} cores; median of {args.rounds} rounds of ~{args.seconds} s per subject\n")
    print("| subject | env steps/s | x parallel_env omni4 |")
    print("|---|---:|---:|")
    for label, value in med.items():
        print(f"| {label} | {value:,.0f} | {value / base:.2f} |")
    print()
    vec = med.get("vector_env omni4, B = 1,024")
    vec_pm = med.get("vector_env omni4, B = 1,024, pymunk broadphase")
    mpe = med.get("MPE2 simple_spread_v4, N = 4")
    vmas = med.get("VMAS navigation, CPU, B = 1,024")
    if vec:
        line = f"vector_env omni4 B=1,024 / parallel_env omni4: {vec / base:.0f}x (goal 100x)"
        if vec_pm:
            line += f"; with the pymunk broadphase {vec_pm / base:.0f}x"
        print(line)
    if mpe:
        print(f"parallel_env omni4 / MPE2 simple_spread: {base / mpe:.2f}x (goal 5x)")
    if vmas and vec:
        print(f"vector_env omni4 / VMAS navigation at B=1,024: {vec / vmas:.1f}x (goal 15x)")
    kib, reset_ms = memory_and_reset("omni4", big)
    print(f"memory per env at B={big:,}: {kib:.1f} KiB resident; reset of all {big:,} envs: {reset_ms:.0f} ms "
          f"({reset_ms * 1e3 / big:.1f} us per env)")


if __name__ == "__main__":
    main()
