"""Stable-Baselines3 PPO on stt_env: one policy shared by every agent.

Usage (the libraries come with ``make test-rl``, or ``pip install -e '.[rl]'``)::

    .venv-rl/bin/python examples/rl_sb3.py [--scenario omni4] [--path vector|supersuit]
                                           [--num-envs 2] [--steps 8192] [--seed 0]

Two ways into SB3, both with parameter sharing (each agent is one row of SB3's vector env,
all rows drive the same policy):

- ``--path vector`` (default): :class:`stt_env.vector.AgentVectorEnv` (the B x M agents of
  ``num_envs`` envs, observations normalised onto [-1, 1]) behind :class:`SB3AgentVecEnv`,
  a small adapter to SB3's own ``VecEnv`` interface (SB3 does not take a Gymnasium
  ``VectorEnv``). The infos of the step that ends an episode are that episode's, so the
  T-RAS verdict ``tras_satisfied`` of every ended episode reaches SB3's episode statistics.
- ``--path supersuit``: SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``
  on ``stt_env.parallel_env``. Trains the same way, but SuperSuit merges the next episode's
  reset info over the final step's info, so the verdict it reports at an episode end is the
  reset's (``False``, ``steps`` 0): read verdicts through the vector path or an evaluation.

Prints what SB3 saw (info keys, actions in bounds) and the agent-episodes that ended during
training (return, T-RAS verdicts). The default budget takes about 20 s on 2 cores.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

import stt_env
from stt_env.vector import AgentVectorEnv

#: Info keys whose value at an episode end SB3's VecMonitor copies into ``info["episode"]``.
EPISODE_KEYWORDS = ("tras_satisfied", "collisions", "tube_violations")


class SB3AgentVecEnv(VecEnv):
    """SB3's ``VecEnv`` over an :class:`~stt_env.vector.AgentVectorEnv` (row ``b * M + j`` = agent j
    of env b).

    Same-step autoreset, as SB3 expects: after an episode end the returned observation is the
    new episode's first, ``infos[i]["terminal_observation"]`` the last one and
    ``infos[i]["TimeLimit.truncated"]`` tells a truncation (``max_cycles`` shorter than the task)
    from the task's end. Every other info key is the env's, for the step just taken.
    """

    def __init__(self, venv: AgentVectorEnv) -> None:
        if not isinstance(venv, AgentVectorEnv):
            raise TypeError(
                f"SB3AgentVecEnv wraps an stt_env AgentVectorEnv, got {type(venv).__name__}"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> np.ndarray:
        obs, infos = self.venv.reset(seed=self._seeds[0])  # env b seeded seed + b (SB3's seed())
        self.reset_infos = self._rows(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async(actions)")
        obs, rewards, terms, truncs, infos = self.venv.step(self._actions)
        self._actions = None
        rows = self._rows(infos)
        if "_final" in infos:
            for i in np.flatnonzero(infos["_final"]):
                rows[i]["terminal_observation"] = infos["final_obs"][i]
                rows[i]["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
        return obs, rewards.astype(np.float32), terms | truncs, rows

    @staticmethod
    def _rows(infos: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        """The flat (B*M,) info arrays as one dict of Python numbers/bools per row."""
        # Gymnasium's episode-end keys (final_obs, final_info and their masks) are not per-row infos
        keys = [k for k in infos if not k.startswith(("final_", "_final"))]
        columns = [infos[k].tolist() for k in keys]
        return [dict(zip(keys, row)) for row in zip(*columns)]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        n = len(self._get_indices(indices))
        value = None if attr_name == "render_mode" else getattr(self.venv, attr_name)
        return [value] * n

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise NotImplementedError(
            "the rows of an AgentVectorEnv share one env: set attributes on it directly"
        )

    def env_method(
        self, method_name: str, *method_args, indices=None, **method_kwargs
    ) -> list[Any]:
        raise NotImplementedError(
            "the rows of an AgentVectorEnv share one env: call its methods directly"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _get_indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class InfoProbe(BaseCallback):
    """Records what SB3 saw while collecting: info keys, action bounds, episode ends."""

    def __init__(self, action_low: np.ndarray, action_high: np.ndarray) -> None:
        super().__init__()
        self.low, self.high = action_low, action_high
        self.info_keys: set[str] = set()
        self.actions_in_bounds = True
        self.final_infos: list[dict[str, Any]] = []  # the infos SB3 got at each ended episode

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        sent = self.locals["clipped_actions"]
        self.actions_in_bounds &= bool(np.all((sent >= self.low) & (sent <= self.high)))
        for info, done in zip(infos, dones):
            self.info_keys.update(info)
            if done:
                self.final_infos.append(dict(info))
        return True


def make_vec_env(path: str, scenario: str, num_envs: int, seed: int) -> VecEnv:
    """SB3's vector env of ``num_envs`` copies of ``scenario``, one row per agent, under a
    VecMonitor."""
    if path == "vector":
        venv = SB3AgentVecEnv(
            AgentVectorEnv(stt_env.vector_env(scenario, num_envs, seed=seed), normalize=True)
        )
    elif path == "supersuit":
        import supersuit as ss

        agents = ss.pettingzoo_env_to_vec_env_v1(stt_env.parallel_env(scenario))
        venv = ss.concat_vec_envs_v1(agents, num_envs, num_cpus=0, base_class="stable_baselines3")
        venv.venv.reset(
            seed=seed
        )  # env b seeded seed + b; SuperSuit's envs have no seed() for SB3 to call
    else:
        raise ValueError(f"path must be 'vector' or 'supersuit', got {path!r}")
    return VecMonitor(venv, info_keywords=EPISODE_KEYWORDS)


def train(
    scenario: str = "omni4",
    path: str = "vector",
    num_envs: int = 2,
    steps: int = 8192,
    seed: int = 0,
    n_steps: int = 256,
) -> dict[str, Any]:
    """PPO for ``steps`` agent-steps; returns the model, the vec env and what the probe recorded."""
    venv = make_vec_env(path, scenario, num_envs, seed)
    rows = venv.num_envs
    if path == "supersuit":
        set_random_seed(
            seed
        )  # torch and numpy; PPO(seed=...) would call the missing seed() of SuperSuit's envs
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(rows * n_steps, 512),
        n_epochs=4,
        seed=seed if path == "vector" else None,
        device="cpu",
        verbose=0,
    )
    probe = InfoProbe(venv.action_space.low, venv.action_space.high)
    model.learn(total_timesteps=steps, callback=probe)
    episodes = list(model.ep_info_buffer)
    venv.close()
    return {"model": model, "rows": rows, "probe": probe, "episodes": episodes}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument("--path", choices=["vector", "supersuit"], default="vector")
    parser.add_argument("--num-envs", type=int, default=2, help="envs B; SB3 sees B x M agent rows")
    parser.add_argument(
        "--steps", type=int, default=8192, help="agent-steps of training (SB3 timesteps)"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    out = train(args.scenario, args.path, args.num_envs, args.steps, args.seed)
    model, probe, episodes = out["model"], out["probe"], out["episodes"]
    print(
        f"{args.scenario} via {args.path}: PPO, one policy over {out['rows']} agent rows, "
        f"{model.num_timesteps} agent-steps"
    )
    print(
        f"info keys SB3 saw: {len(probe.info_keys)} (tras_satisfied: "
        f"{'tras_satisfied' in probe.info_keys}); actions sent in bounds: {probe.actions_in_bounds}"
    )
    if episodes:
        ret = np.mean([e["r"] for e in episodes])
        tras = sum(bool(e["tras_satisfied"]) for e in episodes)
        print(
            f"agent-episodes ended: {len(episodes)}, mean return {ret:.2f}, T-RAS satisfied "
            f"{tras}/{len(episodes)}"
        )
    else:
        print("agent-episodes ended: 0 (raise --steps to reach an episode end)")
    return out


if __name__ == "__main__":
    main()
