"""Plug in your own policy and score it against the STT controller.

    .venv/bin/python examples/plug_in_policy.py [--scenario omni4] [--episodes 5] [--workers 1]

A policy is any object with ``reset(env)`` and ``act(observations) -> actions`` (or a
plain function ``observations -> actions``). This one is a naive *tube follower*: it
asks the environment for its own tube in the observation (``obs_tube=True``) and steers
proportionally to the tube centre, which is the obvious thing to try before the paper's
closed-form law. ``stt_env.evaluate`` scores both on the same seeds.

The same class works from the command line, by file path:

    python -m stt_env compare omni4 --obs-tube \
        --policies stt,examples/plug_in_policy.py:TubeFollower
"""

from __future__ import annotations

import argparse

import numpy as np

import stt_env
from stt_env.compare import markdown_table


class TubeFollower:
    """Proportional control to the centre of the agent's own tube (omni and drone).

    Parameters
    ----------
    gain : float
        Proportional gain (1/s) on the offset from the tube centre.
    """

    def __init__(self, gain: float = 4.0) -> None:
        self.gain = gain

    def reset(self, env) -> None:
        self.scenario = env.scenario
        self.layout = {a: env.observation_layout(a) for a in env.possible_agents}
        self.high = {a: env.action_space(a).high for a in env.possible_agents}
        if "tube_lower" not in self.layout[env.possible_agents[0]]:
            raise ValueError(
                "TubeFollower needs the tube in the observation: make the env with obs_tube=True"
            )

    def act(self, observations):
        actions = {}
        for agent, obs in observations.items():
            f = {k: obs[s].astype(float) for k, s in self.layout[agent].items()}
            centre = (f["tube_lower"] + f["tube_upper"]) / 2
            v = self.gain * (centre - f["position"])  # desired world-frame velocity (m/s)
            if (
                self.scenario.dynamics == "omni"
            ):  # xdot = R(theta) v_body: rotate into the body frame
                s, c = f["heading"]
                body = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
                u = np.concatenate([body, [0.0]])
            else:  # drone: accelerate towards that velocity
                u = 3.0 * (v - f["velocity"])
            actions[agent] = np.clip(u, -self.high[agent], self.high[agent]).astype(np.float32)
        return actions


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)

    results = {}
    for label, policy in (("stt", "stt"), ("tube_follower", TubeFollower())):
        results[label] = stt_env.evaluate(
            policy,
            args.scenario,
            episodes=args.episodes,
            workers=args.workers,
            label=label,
            obs_tube=True,  # an environment option: append tube_lower / tube_upper to observations
        )
    print(markdown_table(results))
    mine = results["tube_follower"].records[0]
    print(
        f"\ntube_follower, episode 0 (seed {mine.seed}): T-RAS "
        f"{'ok' if mine.tras_success else 'violated'}, "
        f"{mine.out_of_tube_step_share:.1%} of agent-steps outside the tube, reach times "
        f"{mine.reach_time}"
    )


if __name__ == "__main__":
    main()
