"""TorchRL multi-agent PPO on stt_env: PettingZooWrapper, every agent in one group, one shared policy.

Usage (the libraries come with ``make test-rl``, or ``pip install -e '.[rl]'``)::

    .venv-rl/bin/python examples/rl_torchrl.py [--scenario omni4] [--frames-per-batch 500]
                                               [--iterations 4] [--seed 0]

``PettingZooWrapper(env=stt_env.parallel_env(...), group_map=MarlGroupMapType.ALL_IN_ONE_GROUP)``
puts the agents in one group ``"agents"`` (stt_env's agents are named ``R1``, ``D1``, ..., not
``name_<int>``, so TorchRL's default grouping would give each agent its own group), which is
what lets one network serve them all: the tensordict holds ``("agents", "observation")``
(M, obs_dim), ``("agents", "action")`` (M, act_dim), ``("agents", "reward")`` (M, 1) and every
env info as ``("agents", "info", key)`` (M,) (numbers and bools become float32).

The recipe checks the specs (``check_env_specs``), maps observations from their bounds onto
[-1, 1] (``ObservationNorm``), then runs IPPO with parameter sharing: a ``MultiAgentMLP``
policy (TanhNormal, so actions stay inside the action box) and critic with
``share_params=True``, a ``Collector`` (TorchRL 0.15's name for ``SyncDataCollector``) and
``ClipPPOLoss`` with GAE. One episode is ``max_cycles`` frames (500 on omni4); the default budget
takes about 30 s on 2 cores.
"""  # noqa: E501 (the first line is the --help description)

from __future__ import annotations

import argparse
from typing import Any

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import ObservationNorm, RewardSum, TransformedEnv
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import MarlGroupMapType, check_env_specs
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import stt_env

GROUP = "agents"  # the one group of MarlGroupMapType.ALL_IN_ONE_GROUP


def make_env(scenario: str = "omni4", seed: int = 0) -> TransformedEnv:
    """The wrapped parallel env, all agents in one group, observations on [-1, 1], episode returns
    summed."""
    base = PettingZooWrapper(
        env=stt_env.parallel_env(scenario),
        group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
        categorical_actions=False,
        seed=seed,
    )
    obs_spec = base.observation_spec[GROUP, "observation"]
    low, high = obs_spec.space.low, obs_spec.space.high
    loc, scale = (high + low) / 2, torch.where(high > low, (high - low) / 2, torch.ones_like(high))
    return TransformedEnv(
        base,
        ObservationNorm(
            loc=loc, scale=scale, standard_normal=True, in_keys=[(GROUP, "observation")]
        ),
    ).append_transform(RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))


def make_modules(
    env: TransformedEnv, hidden: int = 64
) -> tuple[ProbabilisticActor, TensorDictModule]:
    """The shared policy and critic (``share_params=True``: one set of weights for every agent)."""
    n_agents = len(env.group_map[GROUP])
    obs_dim = env.observation_spec[GROUP, "observation"].shape[-1]
    action_spec = env.full_action_spec[GROUP, "action"]
    act_dim = action_spec.shape[-1]
    policy_net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=2 * act_dim,
            n_agents=n_agents,
            centralized=False,
            share_params=True,
            depth=2,
            num_cells=hidden,
            activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    policy = ProbabilisticActor(
        TensorDictModule(
            policy_net,
            in_keys=[(GROUP, "observation")],
            out_keys=[(GROUP, "loc"), (GROUP, "scale")],
        ),
        spec=action_spec,
        in_keys=[(GROUP, "loc"), (GROUP, "scale")],
        out_keys=[(GROUP, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )
    critic = TensorDictModule(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralized=False,
            share_params=True,
            depth=2,
            num_cells=hidden,
            activation_class=nn.Tanh,
        ),
        in_keys=[(GROUP, "observation")],
        out_keys=[(GROUP, "state_value")],
    )
    return policy, critic


def train(
    scenario: str = "omni4",
    frames_per_batch: int = 500,
    iterations: int = 4,
    seed: int = 0,
    epochs: int = 2,
    minibatch: int = 250,
) -> dict[str, Any]:
    """Check the specs, then ``iterations`` PPO updates of ``frames_per_batch`` env steps each."""
    torch.manual_seed(seed)
    env = make_env(scenario, seed)
    check_env_specs(env)  # raises when a spec disagrees with what the env returns
    policy, critic = make_modules(env)
    loss = ClipPPOLoss(
        actor_network=policy,
        critic_network=critic,
        clip_epsilon=0.2,
        entropy_coeff=1e-3,
        normalize_advantage=False,
    )
    loss.set_keys(
        reward=(GROUP, "reward"),
        action=(GROUP, "action"),
        value=(GROUP, "state_value"),
        done=(GROUP, "done"),
        terminated=(GROUP, "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=frames_per_batch * iterations,
        device="cpu",
        auto_register_policy_transforms=False,
    )  # feed-forward: no InitTracker needed
    action_spec = env.full_action_spec[GROUP, "action"]
    log: list[dict[str, float]] = []
    info_keys: set[str] = set()
    actions_in_bounds = True
    episodes = []  # (episode return per agent, T-RAS verdicts) of each ended episode
    for i, batch in enumerate(collector):
        nxt = batch["next"]
        info_keys.update(nxt[GROUP, "info"].keys())
        actions_in_bounds &= bool(action_spec.is_in(batch[GROUP, "action"]))
        ended = nxt["done"].squeeze(-1)
        for ret, tras in zip(
            nxt[GROUP, "episode_reward"][ended], nxt[GROUP, "info", "tras_satisfied"][ended]
        ):
            episodes.append((ret.squeeze(-1).tolist(), tras.bool().tolist()))
        with torch.no_grad():
            loss.value_estimator(
                batch,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
        data = batch.reshape(-1)
        for _ in range(epochs):
            for idx in torch.randperm(data.numel()).split(minibatch):
                parts = loss(data[idx])
                total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
                optim.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optim.step()
        collector.update_policy_weights_()
        log.append(
            {
                "iteration": i + 1,
                "reward": nxt[GROUP, "reward"].mean().item(),
                "loss_objective": parts["loss_objective"].item(),
                "loss_critic": parts["loss_critic"].item(),
            }
        )
    collector.shutdown()
    env.close()
    return {
        "env": env,
        "policy": policy,
        "critic": critic,
        "log": log,
        "info_keys": info_keys,
        "actions_in_bounds": actions_in_bounds,
        "episodes": episodes,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument(
        "--frames-per-batch", type=int, default=500, help="env steps collected per PPO update"
    )
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    out = train(args.scenario, args.frames_per_batch, args.iterations, args.seed)
    env, policy = out["env"], out["policy"]
    agents = env.group_map[GROUP]
    n_params = sum(p.numel() for p in policy.parameters())
    print(f"{args.scenario}: check_env_specs passed; groups {dict(env.group_map)}")
    print(f"one shared policy for {len(agents)} agents: {n_params} parameters")
    for row in out["log"]:
        print(
            f"iteration {row['iteration']}: mean reward {row['reward']:.4f}, "
            f"loss_objective {row['loss_objective']:.4f}, loss_critic {row['loss_critic']:.4f}"
        )
    print(
        f"info keys TorchRL saw: {len(out['info_keys'])} (tras_satisfied: "
        f"{'tras_satisfied' in out['info_keys']}); "
        f"actions sent in bounds: {out['actions_in_bounds']}"
    )
    for ret, tras in out["episodes"]:
        print(
            f"episode ended: returns {[round(r, 2) for r in ret]}, T-RAS satisfied "
            f"{sum(tras)}/{len(tras)}"
        )
    return out


if __name__ == "__main__":
    main()
