"""The shield at large disturbance (issue 21 item 12): shielded hostile policies vs plain STT.

    PYTHONPATH=. python benchmarks/shield_disturbance.py [--episodes 100] [--disturbance 0.5]

drone4 at ``--disturbance`` (m/s^2 and m/s), seeds 0..episodes-1, for plain STT and the
shield around two unbounded hostile policies: ``1e6 v`` (push along the current velocity)
and ``1e6 (x_j - x)`` (towards the nearest neighbour); the env saturates any action to its
bounds. Prints, per policy, the episodes that left the tube, their seeds and the largest
out-of-tube share, and which seeds are worse than plain STT.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import stt_env
from stt_env.evaluation import run_episode
from stt_env.scenarios import get_scenario


class VelocityPusher:
    """``1e6 v``: full push along the current velocity (unbounded output)."""

    def reset(self, env):
        self.lay = env.observation_layout(env.possible_agents[0])

    def act(self, obs):
        return {a: (1e6 * o[self.lay["velocity"]]).astype(np.float32) for a, o in obs.items()}


class NeighbourPusher(VelocityPusher):
    """``1e6 (x_nearest - x)``: full push towards the nearest other agent (unbounded output)."""

    def act(self, obs):
        out = {}
        for a, o in obs.items():
            rel = o[self.lay["others_rel_pos"]].reshape(-1, len(o[self.lay["position"]]))
            out[a] = (1e6 * rel[np.argmin(np.linalg.norm(rel, axis=1))]).astype(np.float32)
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--disturbance", type=float, default=0.5)
    args = ap.parse_args()
    sc = get_scenario("drone4", disturbance=args.disturbance)
    env = stt_env.parallel_env(sc)
    cases = {
        "stt": stt_env.STTController,
        "shield:velocity x1e6": lambda: stt_env.shield(VelocityPusher()),
        "shield:neighbour x1e6": lambda: stt_env.shield(NeighbourPusher()),
    }
    out = {k: {} for k in cases}
    for seed in range(args.episodes):
        for label, make in cases.items():
            out[label][seed] = run_episode(env, make(), sc, seed, seed).out_of_tube_step_share
    print(f"drone4, disturbance {args.disturbance}, seeds 0..{args.episodes - 1}\n")
    print(
        "| policy | episodes out of tube | seeds | largest out-of-tube share "
        "| seeds worse than STT |"
    )
    print("|---|---:|---|---:|---|")
    for label, fr in out.items():
        bad = [s for s, f in fr.items() if f > 0]
        worse = [s for s, f in fr.items() if f > out["stt"][s]]
        print(f"| {label} | {len(bad)} | {bad} | {max(fr.values()):.5f} | {worse} |")
    print(json.dumps({k: {str(s): f for s, f in v.items() if f > 0} for k, v in out.items()}))


if __name__ == "__main__":
    main()
