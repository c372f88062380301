"""A small learning loop in numpy: the cross-entropy method (CEM) on a linear policy.

    .venv/bin/python examples/train_policy.py [--iterations 5] [--population 10] [--episodes 5]

Shows RL researchers where the environment's signals go in a training loop:

- ``reward`` (per agent and step: progress to the target, penalties, target bonus) is
  the return being maximised;
- ``info[agent]["cost"]`` (0 when safe; 1 on contact, unsafe or outside the tube) is the
  safety cost of constrained RL, here handled with a fixed Lagrange multiplier
  (objective = return - lam * total cost);
- ``info[agent]["in_tube"]`` says how often the learner leaves the STT reference tube,
  i.e. how far it is from the formally safe behaviour.

The policy maps three per-axis features to a world-frame velocity, ``v = w1 * paced goal
error + w2 * (tube centre - position) + w3 * repulsion from the other agents``, turned
into the model's action by :class:`stt_env.baselines.base.ReactivePolicy`. After training the
learned weights are scored with ``stt_env.evaluate`` next to the STT controller on held-
out seeds.
"""

from __future__ import annotations

import argparse

import numpy as np
from stt_env.baselines.base import ReactivePolicy, saturate

import stt_env
from stt_env.compare import markdown_table

ENV_OPTIONS = {"obs_tube": True}  # the learner sees its tube bounds
EVAL_SEED = 1000  # evaluation seeds are disjoint from the training seeds 0, 1, ...


class LinearPolicy(ReactivePolicy):
    """``v = w . features`` per axis, saturated and converted to the model's action.

    Parameters
    ----------
    weights : array_like, shape (3,)
        Gains on the paced goal error (dimensionless), the offset to the tube centre (1/s)
        and the repulsion from other agents (m^2/s).
    """

    def __init__(self, weights) -> None:
        super().__init__()
        self.weights = np.asarray(weights, dtype=float).reshape(3)

    def desired_velocity(self, agent, obs):
        position = self.field(agent, obs, "position")
        remaining = max(self.scenario.horizon - self.time(agent, obs), 0.5)
        goal = (self.field(agent, obs, "target_center") - position) / remaining
        tube = (
            self.field(agent, obs, "tube_lower") + self.field(agent, obs, "tube_upper")
        ) / 2 - position
        rel = self.field(agent, obs, "others_rel_pos").reshape(-1, self.scenario.dim)
        d2 = np.maximum(np.einsum("ij,ij->i", rel, rel), 1e-4)
        repulsion = -(rel / d2[:, None]).sum(axis=0)
        v = self.weights @ np.stack([goal, tube, repulsion])
        return saturate(v, self.speed_limit(agent))


def episode_objective(env, policy, seed: int, lam: float) -> tuple[float, float, float]:
    """One training episode: (return - lam * cost, total cost, fraction of agent-steps out of the
    tube)."""
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    ret = cost = 0.0
    out = total = 0
    while env.agents:
        obs, rewards, _, _, infos = env.step(policy.act(obs))
        ret += sum(rewards.values())
        for info in infos.values():
            cost += info["cost"]
            out += not info["in_tube"]
            total += 1
    return ret - lam * cost, cost, out / max(total, 1)


def train(scenario: str, iterations: int, population: int, elite: int, lam: float, seed: int):
    """CEM over the 3 weights; returns the final mean weights."""
    rng = np.random.default_rng(seed)
    env = stt_env.parallel_env(scenario, **ENV_OPTIONS)
    mean, std = np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.1])
    episode = 0
    for it in range(iterations):
        candidates = mean + std * rng.standard_normal((population, 3))
        scores = []
        for w in candidates:
            score, cost, out = episode_objective(env, LinearPolicy(w), seed=episode, lam=lam)
            scores.append(score)
            episode += 1
        order = np.argsort(scores)[::-1][:elite]
        mean, std = candidates[order].mean(axis=0), candidates[order].std(axis=0) + 0.05
        best = order[0]
        _, cost, out = episode_objective(env, LinearPolicy(mean), seed=episode, lam=lam)
        print(
            f"iteration {it + 1}/{iterations}: best objective {scores[best]:8.1f}, "
            f"mean weights {np.round(mean, 3).tolist()}, its cost {cost:.0f}, out of tube {out:.1%}"
        )
    return mean


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--population", type=int, default=10)
    parser.add_argument("--elite", type=int, default=3)
    parser.add_argument(
        "--lam", type=float, default=1.0, help="Lagrange multiplier on the safety cost"
    )
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if not 1 <= args.elite <= args.population:
        parser.error(f"--elite must be in [1, --population={args.population}], got {args.elite}")

    weights = train(
        args.scenario, args.iterations, args.population, args.elite, args.lam, args.seed
    )
    results = {
        name: stt_env.evaluate(
            policy, args.scenario, episodes=args.episodes, seed=EVAL_SEED, label=name, **ENV_OPTIONS
        )
        for name, policy in (("stt", "stt"), ("cem_linear", LinearPolicy(weights)))
    }
    print(f"\nheld-out evaluation, seeds {EVAL_SEED}..{EVAL_SEED + args.episodes - 1}:\n")
    print(markdown_table(results))


if __name__ == "__main__":
    main()
