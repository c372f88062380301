"""RLlib multi-agent PPO on stt_env: ParallelPettingZooEnv, one policy shared by every agent.

Usage (the libraries come with ``make test-rl``, or ``pip install -e '.[rl]'``)::

    .venv-rl/bin/python examples/rl_rllib.py [--scenario omni4] [--iterations 2]
                                             [--batch 500] [--seed 0]

RLlib's new API stack (RLModule, Learner, EnvRunner), sized for 2 cores: Ray starts with 2
CPUs, the env runs in the driver process (``num_env_runners=0``) and so does the learner
(``num_learners=0``). Every agent id (``R1``, ``R2``, ...) maps to the one module
``"shared"`` of the MultiRLModule (parameter sharing). A callback reads the last step's infos
of each ended episode (``episode.get_infos(-1)``: agent -> info dict, the env's own keys)
and logs ``tras_agent_share`` (the share of agents whose ``tras_satisfied`` holds) next to
RLlib's returns.

One omni4 episode is 500 env steps; ``--batch`` env steps are sampled per iteration. The default
run takes about 20 s on 2 cores, starting Ray included.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports leave the machine

import numpy as np  # noqa: E402
import ray  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.callbacks.callbacks import RLlibCallback  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

import stt_env  # noqa: E402
from stt_env.scoring import INFO_FIELDS  # noqa: E402

ENV_NAME = "stt_env_parallel"
POLICY = "shared"
MODEL = DefaultModelConfig(
    fcnet_hiddens=[64, 64], fcnet_activation="tanh"
)  # the policy and value MLPs


def env_creator(env_config: dict) -> ParallelPettingZooEnv:
    """RLlib's env factory: ``env_config`` = {"scenario": name, **parallel_env options}."""
    config = dict(env_config)
    return ParallelPettingZooEnv(stt_env.parallel_env(config.pop("scenario", "omni4"), **config))


def shared_policy(agent_id: str, *args: Any, **kwargs: Any) -> str:
    """Every agent acts with the one module (parameter sharing)."""
    return POLICY


class TRASMetrics(RLlibCallback):
    """Logs, per ended episode, the T-RAS success rate over agents and whether every info key
    arrived."""

    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
        infos = episode.get_infos(-1)  # agent -> the info dict of the episode's last step
        metrics_logger.log_value(
            "tras_agent_share",
            float(np.mean([bool(i["tras_satisfied"]) for i in infos.values()])),
            reduce="mean",
        )
        complete = all(set(INFO_FIELDS) <= set(i) for i in infos.values())
        metrics_logger.log_value("infos_complete", float(complete), reduce="min")
        metrics_logger.log_value(
            "episode_steps", float(max(i["steps"] for i in infos.values())), reduce="mean"
        )


def make_config(scenario: str = "omni4", batch: int = 500, seed: int = 0) -> PPOConfig:
    """PPO on the new API stack, one shared module, everything in the driver process."""
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"scenario": scenario})
        .multi_agent(policies={POLICY}, policy_mapping_fn=shared_policy)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={POLICY: RLModuleSpec(model_config=MODEL)}
            )
        )
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(batch, 250),
            num_epochs=2,
            lr=3e-4,
        )
        .callbacks(TRASMetrics)
        .debugging(seed=seed)
    )


def train(
    scenario: str = "omni4", iterations: int = 2, batch: int = 500, seed: int = 0
) -> dict[str, Any]:
    """Build the algorithm, run ``iterations`` training iterations, stop it; returns the results."""
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    register_env(ENV_NAME, env_creator)
    algo = make_config(scenario, batch, seed).build_algo()
    try:
        agents = list(stt_env.parallel_env(scenario).possible_agents)
        modules = sorted(algo.env_runner.module.keys())
        mapping = {a: shared_policy(a) for a in agents}
        results = [algo.train() for _ in range(iterations)]
        n_params = sum(p.numel() for p in algo.get_module(POLICY).parameters())
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    return {
        "agents": agents,
        "modules": modules,
        "mapping": mapping,
        "results": results,
        "n_params": n_params,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument(
        "--batch", type=int, default=500, help="env steps sampled per training iteration"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    out = train(args.scenario, args.iterations, args.batch, args.seed)
    print(
        f"{args.scenario}: modules {out['modules']} ({out['n_params']} parameters), "
        f"policy mapping {out['mapping']}"
    )
    for i, result in enumerate(out["results"], 1):
        runners = result.get("env_runners", {})
        line = (
            f"iteration {i}: env steps {int(runners.get('num_env_steps_sampled_lifetime', 0))}, "
            f"episode return mean {runners.get('episode_return_mean', float('nan')):.2f}"
        )
        if "tras_agent_share" in runners:
            line += (
                f", T-RAS satisfied {runners['tras_agent_share']:.2f}, infos complete "
                f"{bool(runners['infos_complete'])}, episode steps {runners['episode_steps']:.0f}"
            )
        print(line)
    return out


if __name__ == "__main__":
    main()
