"""Many episodes at once: the STT controller on the vector env, with autoreset.

Usage::

    .venv/bin/python examples/vector_env.py [--scenario omni4] [--num-envs 256] [--episodes 2]

Steps ``--num-envs`` copies of the scenario as arrays (observations (B, M, obs_dim), actions
(B, M, act_dim)), resets each env within the step that ends its episode (same-step autoreset)
and tells the controller which envs start over. Prints, per finished episode round, how many
envs kept every agent in its tube and met the T-RAS task, and the env steps per second.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import stt_env


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--episodes", type=int, default=2, help="episodes per env")
    args = parser.parse_args(argv)

    venv = stt_env.vector_env(args.scenario, args.num_envs, seed=0)
    obs, infos = venv.reset()
    ctl = stt_env.STTController()
    ctl.reset(venv)  # reads the scenario, tubes, layout and action bounds, as on parallel_env
    start = np.ones(venv.num_envs, dtype=bool)  # every env starts an episode
    in_tube = np.ones(venv.num_envs, dtype=bool)
    t0, steps = time.perf_counter(), 0
    for episode in range(args.episodes):
        for _ in range(venv.max_cycles):
            obs, rewards, terminations, truncations, infos = venv.step(
                ctl.act_batch(obs, episode_start=start)
            )
            steps += 1
            in_tube &= infos["in_tube"].all(axis=1)
            start = terminations[:, 0] | truncations[:, 0]  # these envs were reset within the step
        tras = infos["tras_satisfied"].all(axis=1)  # the last step's verdict of the ended episodes
        print(
            f"episode {episode + 1}: {int(in_tube.sum())}/{venv.num_envs} envs in tube every step, "
            f"{int(tras.sum())}/{venv.num_envs} T-RAS satisfied"
        )
        in_tube[:] = True
    rate = steps * venv.num_envs / (time.perf_counter() - t0)
    print(
        f"{args.scenario}: {steps} steps of {venv.num_envs} envs, {rate:,.0f} env steps/s "
        "(controller included)"
    )


if __name__ == "__main__":
    main()
