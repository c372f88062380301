"""Where a vector env step spends its time: each stage of ``vector_env(name, B).step`` timed in
the loop.

Every compiled kernel the step calls (the disturbance's draws from the per-env generators
included) and the autoresets are timed where they run, inside a loop of ordinary steps
with random actions (each timed call's own overhead, ~0.1 us, included); the rest of a step's
mean time is the Python and numpy code between them. Prints us per step, ns per env-step and
the share of the step; run twice and read the shares, not the rates, on a loaded machine:

    python benchmarks/step_profile.py                   # omni4, B = 1,024
    python benchmarks/step_profile.py --envs 1 --steps 20000
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

import stt_env
import stt_env.core
import stt_env.dynamics.disturbance
import stt_env.dynamics.drone
import stt_env.dynamics.omni
import stt_env.scoring
import stt_env.vector

#: (module, attribute, stage label): the step path's kernel calls, as its modules import them.
KERNELS = (
    (stt_env.core, "clip_actions", "clip actions + effort (+ the NaN/inf check)"),
    (stt_env.dynamics.disturbance, "uniform_draws", "disturbance: draws in the kernel"),
    (stt_env.core, "episode_ends", "episode ends"),
    (stt_env.dynamics.omni, "omni_step", "motion + contacts"),
    (stt_env.dynamics.drone, "drone_step", "motion + contacts"),
    (stt_env.scoring, "score_envs", "scoring"),
    (stt_env.core, "observe_envs", "observation"),
)


def timed(acc: dict, label: str, f):
    """``f`` adding its wall time (s) to ``acc[label]``."""

    def call(*args, **kwargs):
        t0 = time.perf_counter()
        out = f(*args, **kwargs)
        acc[label] += time.perf_counter() - t0
        return out

    return call


def profile(name: str, B: int, steps: int, warmup: int = 100) -> tuple[float, dict]:
    """Mean step time (s) of ``vector_env(name, B)`` over ``steps`` steps and each stage's
    total (s)."""
    acc: dict = defaultdict(float)
    saved = [(m, a, getattr(m, a)) for m, a, _ in KERNELS]
    reset_envs = stt_env.vector.STTVectorEnv.reset_envs
    try:
        for module, attr, label in KERNELS:
            setattr(module, attr, timed(acc, label, getattr(module, attr)))
        stt_env.vector.STTVectorEnv.reset_envs = timed(acc, "autoresets", reset_envs)
        venv = stt_env.vector_env(name, B, seed=0)
        high = venv.single_action_space.high
        rng = np.random.default_rng(0)
        shape = (B, len(venv.possible_agents), high.size)
        pool = [rng.uniform(-high, high, size=shape).astype(np.float32) for _ in range(8)]
        venv.reset()
        for k in range(warmup):
            venv.step(pool[k & 7])
        acc.clear()
        t0 = time.perf_counter()
        for k in range(steps):
            venv.step(pool[k & 7])
        total = (time.perf_counter() - t0) / steps
    finally:
        for module, attr, f in saved:
            setattr(module, attr, f)
        stt_env.vector.STTVectorEnv.reset_envs = reset_envs
    return total, {k: v / steps for k, v in acc.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    B = args.envs
    total, stages = profile(args.scenario, B, args.steps)
    print(
        f"vector_env({args.scenario!r}, {B}): {total * 1e6:,.1f} us per step, "
        f"{total * 1e9 / B:,.0f} ns per env-step ({B / total:,.0f} env steps/s), "
        f"mean of {args.steps} steps"
    )
    print("| stage | us per step | ns per env-step | share |\n|---|---:|---:|---:|")
    rest = total - sum(stages.values())
    rows = sorted(stages.items(), key=lambda kv: -kv[1]) + [("the rest: Python and numpy", rest)]
    for label, t in rows:
        print(f"| {label} | {t * 1e6:,.1f} | {t * 1e9 / B:,.1f} | {100 * t / total:.1f} % |")


if __name__ == "__main__":
    main()
