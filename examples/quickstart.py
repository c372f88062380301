"""Quickstart: make the environment, run the paper's STT controller, print the last info.

    .venv/bin/python examples/quickstart.py [--scenario omni4] [--seed 0]

The STT controller keeps every agent inside its reference tube (``env.tubes``), which
was synthesised to avoid the unsafe boxes and the other agents and to end in the target
at t_c; the info of the last step says whether the episode satisfied the T-RAS task.
"""

from __future__ import annotations

import argparse
import json

import stt_env


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4", help="omni4, omni4_dynamic, drone4, ...")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = stt_env.parallel_env(args.scenario)
    observations, infos = env.reset(seed=args.seed)
    policy = stt_env.STTController()
    policy.reset(env)  # reads env.scenario, env.tubes, the observation layout and action bounds

    while env.agents:  # the env truncates every agent after max_cycles steps
        actions = policy.act(observations)
        observations, rewards, terminations, truncations, infos = env.step(actions)

    print(f"{args.scenario}: {env.max_cycles} steps of {env.scenario.dt} s, t = {env.t:.2f} s")
    for (
        agent,
        info,
    ) in infos.items():  # every value a number or a bool; the episode's verdict is tras_satisfied
        print(f"\n{agent} last-step info:\n  " + json.dumps(info))


if __name__ == "__main__":
    main()
