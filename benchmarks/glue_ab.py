"""In-process A/B of a vector env step's Python and numpy glue against another checkout.

Usage::

    .venv/bin/python benchmarks/glue_ab.py DIR [--name omni4] [--envs 1024] [--rounds 400]

``DIR``'s ``stt_env`` is copied to a temporary directory as the package ``stt_env_ref`` (its
numba cache builds there on the first run), and one ``vector_env(name, B, seed=0)`` is built
from each tree in this process. Every compiled kernel of the step path is wrapped with a
timer in both alike; after 120 steps of the same seeded uniform random actions (every
output checked equal, bit for bit), the two envs alternate rounds of 20 steps. Printed: the
medians over rounds of the whole step and of its glue (the wall time minus the time inside
the kernel calls, numba's dispatch included in the kernels), per tree and the median of the
per-round differences; then an autoreset of all B envs (``reset_envs`` continuing every
env's generator, what a same-step autoreset does when all episodes end together) timed
alternately in 40 rounds, and its cost spread over the ``max_cycles`` steps of an episode.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import re
import shutil
import sys
import tempfile
import time

import numpy as np

import stt_env

#: (module, attribute) of every compiled kernel a vector env step calls, as imported there.
KERNELS = (
    ("core", "clip_actions"),
    ("core", "episode_ends"),
    ("core", "observe_envs"),
    ("dynamics.disturbance", "uniform_draws"),
    ("dynamics.omni", "omni_step"),
    ("dynamics.drone", "drone_step"),
    ("scoring", "score_envs"),
)


def reference_package(root: str, into: str):
    """``root``'s ``stt_env`` imported as ``stt_env_ref`` from a copy in ``into``."""
    dest = pathlib.Path(into) / "stt_env_ref"
    shutil.copytree(pathlib.Path(root) / "stt_env", dest, ignore=shutil.ignore_patterns("*.pyc"))
    for path in dest.rglob("*.py"):  # dotted paths naming the package (the integrators)
        text = path.read_text()
        new = re.sub(r'"stt_env\.(dynamics\.|environment:)', r'"stt_env_ref.\1', text)
        if new != text:
            path.write_text(new)
    sys.path.insert(0, into)
    return importlib.import_module("stt_env_ref")


def timed_kernels(package, acc: list, which: int) -> None:
    """Wrap ``package``'s step kernels to add their wall time (s) to ``acc[which]``."""
    for module, attr in KERNELS:
        mod = importlib.import_module(f"{package.__name__}.{module}")
        f = getattr(mod, attr)

        def call(*args, _f=f):
            t0 = time.perf_counter()
            out = _f(*args)
            acc[which] += time.perf_counter() - t0
            return out

        setattr(mod, attr, call)


def same(x, y) -> bool:
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    return np.array_equal(x, y)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("against", metavar="DIR", help="the reference checkout")
    parser.add_argument("--name", default="omni4")
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--rounds", type=int, default=400)
    args = parser.parse_args(argv)
    B, n = args.envs, 20
    with tempfile.TemporaryDirectory() as tmp:
        ref = reference_package(args.against, tmp)
        acc = [0.0, 0.0]
        timed_kernels(ref, acc, 0)
        timed_kernels(stt_env, acc, 1)
        envs = [m.vector_env(args.name, B, seed=0) for m in (ref, stt_env)]
        for env in envs:
            env.reset()
        rng = np.random.default_rng(0)
        high = envs[0].single_action_space.high
        shape = (B, len(envs[0].possible_agents), high.size)
        acts = [rng.uniform(-high, high, size=shape).astype(np.float32) for _ in range(64)]
        for i in range(120):
            out = [env.step(acts[i % 64]) for env in envs]
            if not all(same(a, b) for a, b in zip(*out)):
                raise AssertionError(f"the trees' step {i} differs")
        wall, glue = np.zeros((2, args.rounds)), np.zeros((2, args.rounds))
        for r in range(args.rounds):
            for which in (0, 1) if r % 2 == 0 else (1, 0):
                step, acc[which] = envs[which].step, 0.0
                t0 = time.perf_counter()
                for i in range(n):
                    step(acts[(r * n + i) % 64])
                t = time.perf_counter() - t0
                wall[which, r], glue[which, r] = t / n * 1e6, (t - acc[which]) / n * 1e6
        ids, resets = np.arange(B), np.zeros((2, 40))
        for r in range(40):
            for which in (0, 1) if r % 2 == 0 else (1, 0):
                t0 = time.perf_counter()
                envs[which].reset_envs(ids)
                resets[which, r] = (time.perf_counter() - t0) * 1e6
        if not same(envs[0].reset_envs(ids)[0], envs[1].reset_envs(ids)[0]):
            raise AssertionError("the trees' resets differ")
    med = np.median
    print(f"vector_env({args.name!r}, {B}), reference {args.against}; medians of {args.rounds}")
    print(f"rounds of {n} steps (us per step)\n")
    print("| | reference | this tree | reference - this tree (median of rounds) | ratio |")
    print("|---|---:|---:|---:|---:|")
    for label, x in (("whole step", wall), ("glue (step minus kernels)", glue)):
        d = med(x[0] - x[1])
        print(f"| {label} | {med(x[0]):.1f} | {med(x[1]):.1f} | {d:.1f} | {med(x[0] / x[1]):.3f} |")
    cycles = envs[0].max_cycles
    d = med(resets[0] - resets[1])
    print(
        f"| autoreset of all {B} envs (us) | {med(resets[0]):.0f} | {med(resets[1]):.0f} | "
        f"{d:.0f}, {d / cycles:.1f} per step of a {cycles}-step episode | "
        f"{med(resets[0] / resets[1]):.2f} |"
    )


if __name__ == "__main__":
    main()
