"""Run the STT controller on omni4 and drone4 and save the paper-style figures as PNG.

    .venv/bin/python examples/plot_tubes.py [OUT_DIR] [--seed N]

Writes OUT_DIR/{omni4,drone4}_tubes.png (each agent and dimension: tube over time with the
trajectory inside), OUT_DIR/{omni4,drone4}_tubes_normalised.png (the same as the normalised
error e of eq. (11), the tube being the band (-1, 1)) and OUT_DIR/{omni4,drone4}_spatial.png (arena,
unsafe sets, starts, targets, paths; a 3-D view for the drones). OUT_DIR defaults to ``out/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import stt_env
from stt_env.plot import plot_spatial, plot_tubes, save


def rollout(name: str, seed: int):
    """One controller episode; returns (env, times (T,), trajectories {agent: (T, dim)})."""
    env = stt_env.parallel_env(name)
    obs, _ = env.reset(seed=seed)
    ctl = stt_env.STTController()
    ctl.reset(env)
    pos = {a: env.observation_layout(a)["position"] for a in env.possible_agents}
    times, paths = [env.t], {a: [obs[a][pos[a]]] for a in env.possible_agents}
    while env.agents:
        obs, _, _, _, info = env.step(ctl.act(obs))
        times.append(env.t)
        for a in paths:
            paths[a].append(obs[a][pos[a]])
    violations = {a: i["tube_violations"] for a, i in info.items()}
    print(
        f"{name} seed {seed}: tube-violation steps per agent {violations}, controller stats "
        f"saturations={ctl.stats['saturations']} boundary_clips={ctl.stats['boundary_clips']}"
    )
    return env, np.array(times), {a: np.array(p, dtype=float) for a, p in paths.items()}


def main(argv=None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="out", help="output directory (default out/)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default="omni4,drone4", help="comma-separated scenario names")
    args = ap.parse_args(argv)
    out = Path(args.out)
    written = []
    for name in args.scenarios.split(","):
        env, times, paths = rollout(name, args.seed)
        fig = plot_tubes(
            env.tubes,
            paths,
            times,
            title=f"{name}: STT controller, reference tubes (seed {args.seed})",
        )
        written.append(save(fig, out / f"{name}_tubes.png"))
        fig = plot_tubes(
            env.tubes, paths, times, title=f"{name} (seed {args.seed})", normalised=True
        )
        written.append(save(fig, out / f"{name}_tubes_normalised.png"))
        fig = plot_spatial(env.scenario, env.tubes, paths, times)
        written.append(save(fig, out / f"{name}_spatial.png"))
    for p in written:
        print("wrote", p)
    return written


if __name__ == "__main__":
    main()
