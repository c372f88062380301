"""The observation and scoring kernels alone, on a real step's arguments: ns per env.

Steps ``vector_env(name, B)`` with random actions while the kernels are wrapped to keep each
call's arguments (the step's own arrays), then replays every kept call: batches of 10 calls,
the kernels alternating batch by batch, timed in thread CPU time (time the process is not
scheduled does not count; a busy sibling core still does). Prints the median and the 10th
percentile over the batches. "scoring + dense reward" is ``score_envs`` plus the separate
``dense_reward`` kernel in a tree whose step still calls one. ``--against DIR`` runs the same in
fresh interpreters from this tree and from ``DIR``, alternating which goes first, and prints
the medians of the rounds side by side:

    python benchmarks/kernel_speed.py                     # omni4, B = 1,024
    python benchmarks/kernel_speed.py --against ../main --rounds 4
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import stt_env
import stt_env.core
import stt_env.kernels.scoring
import stt_env.scoring

#: (module, attribute, row): the kernels as the step path looks them up.
KERNELS = (
    (stt_env.core, "observe_envs", "observation"),
    (stt_env.scoring, "score_envs", "scoring + dense reward"),
    (stt_env.kernels.scoring, "dense_reward", "scoring + dense reward"),
)


def capture(name: str, B: int, steps: int = 100) -> dict:
    """Row -> list of (kernel, arguments) of the last step's calls."""
    kept: dict = {}
    saved = [(m, a, getattr(m, a)) for m, a, _ in KERNELS]

    def keeping(attr, f):
        def call(*args):
            kept[attr] = (f, args)
            return f(*args)

        return call

    try:
        for module, attr, _ in KERNELS:
            setattr(module, attr, keeping(attr, getattr(module, attr)))
        venv = stt_env.vector_env(name, B, seed=0)
        high = venv.single_action_space.high
        rng = np.random.default_rng(0)
        shape = (B, len(venv.possible_agents), high.size)
        venv.reset()
        for _ in range(steps):
            venv.step(rng.uniform(-high, high, size=shape).astype(np.float32))
    finally:
        for module, attr, f in saved:
            setattr(module, attr, f)
    rows: dict = {}
    for _, attr, row in KERNELS:
        if attr in kept:
            rows.setdefault(row, []).append(kept[attr])
    return rows


def measure(name: str, B: int, batches: int) -> dict:
    """Row -> (median, 10th percentile) of ns per env over ``batches`` batches of 10 calls."""
    rows = capture(name, B)
    times: dict = {row: [] for row in rows}
    for _ in range(batches):
        for row, calls in rows.items():
            t0 = time.thread_time()
            for _ in range(10):
                for f, args in calls:
                    f(*args)
            times[row].append((time.thread_time() - t0) / 10 / B * 1e9)
    return {row: (statistics.median(v), float(np.percentile(v, 10))) for row, v in times.items()}


def against(other: str, name: str, B: int, batches: int, rounds: int) -> None:
    """This tree's and ``other``'s :func:`measure`, in fresh interpreters, ``rounds`` times."""
    trees = {"this tree": os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}
    trees["reference"] = os.path.abspath(other)
    got: dict = {t: [] for t in trees}
    for r in range(rounds):
        order = list(trees.items())
        for tree, root in order if r % 2 == 0 else order[::-1]:
            cmd = [sys.executable, os.path.abspath(__file__), "--child", name, str(B)]
            cmd += ["--batches", str(batches)]
            env = {**os.environ, "PYTHONPATH": root}
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            got[tree].append(json.loads(out.stdout.splitlines()[-1]))
        print(f"round {r + 1}/{rounds} done", flush=True)
    print(f"\n{name}, B = {B:,}: ns per env, median over {rounds} rounds of the batch medians")
    print(f"reference: {trees['reference']}\n")
    print("| kernel | reference | this tree | this / reference |\n|---|---:|---:|---:|")
    for row in got["this tree"][0]:
        ref = statistics.median(g[row][0] for g in got["reference"])
        new = statistics.median(g[row][0] for g in got["this tree"])
        print(f"| {row} | {ref:,.1f} | {new:,.1f} | {new / ref:.3f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--batches", type=int, default=150)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--against", metavar="DIR", help="A/B against the checkout DIR")
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        res = measure(args.child[0], int(args.child[1]), args.batches)
        print(json.dumps(res))
    elif args.against:
        against(args.against, args.scenario, args.envs, args.batches, args.rounds)
    else:
        res = measure(args.scenario, args.envs, args.batches)
        print(f"{args.scenario}, B = {args.envs:,}: ns per env over {args.batches} batches")
        print("| kernel | median | 10th percentile |\n|---|---:|---:|")
        for row, (med, p10) in res.items():
            print(f"| {row} | {med:,.1f} | {p10:,.1f} |")


if __name__ == "__main__":
    main()
