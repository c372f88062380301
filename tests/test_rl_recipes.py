"""The RL-library recipes (examples/rl_*.py) run unchanged, for a short budget, on stt_env.

Marked ``rl`` and skipped unless the libraries of the ``rl`` extra are installed (``make test-rl``
sets up ``.venv-rl`` with them). Each test runs the script's ``main(argv)`` (what ``python
examples/rl_*.py ...`` runs) and checks what matters about the run: the library's rollout
completed with the env's infos intact (every key of ``INFO_FIELDS``, ``tras_satisfied`` among
them, with the ended episode's values where the library keeps them), every action that reached
the env lay inside the action box, and one policy served every agent.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import stt_env
from stt_env.environment import STTParallelEnv
from stt_env.scoring import INFO_FIELDS
from stt_env.vector import AgentVectorEnv, STTVectorEnv

pytestmark = pytest.mark.rl

ROOT = Path(__file__).resolve().parents[1]
OMNI4_STEPS = stt_env.parallel_env("omni4").max_cycles  # one omni4 episode, in env steps


def load_example(name: str):
    """The example script as a module (its ``main`` is what running the script calls)."""
    spec = importlib.util.spec_from_file_location(
        f"example_{name}", ROOT / "examples" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # pickling and dataclasses look modules up by name
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def sent_actions(monkeypatch):
    """Every action array that reaches stt_env (parallel or vector env), as (n, act_dim) rows."""
    sent: list[np.ndarray] = []
    par_step, vec_step = STTParallelEnv.step, STTVectorEnv.step

    def parallel_step(self, actions):
        sent.append(np.stack([np.asarray(actions[a], dtype=float) for a in sorted(actions)]))
        return par_step(self, actions)

    def vector_step(self, actions):
        sent.append(np.asarray(actions, dtype=float).reshape(-1, np.shape(actions)[-1]))
        return vec_step(self, actions)

    monkeypatch.setattr(STTParallelEnv, "step", parallel_step)
    monkeypatch.setattr(STTVectorEnv, "step", vector_step)
    return sent


def assert_in_action_box(sent: list[np.ndarray], scenario: str = "omni4") -> int:
    """All sent actions inside the scenario's action box; returns how many step() calls sent
    them."""
    assert sent, "no action reached the env"
    box = stt_env.parallel_env(scenario).action_space(
        stt_env.parallel_env(scenario).possible_agents[0]
    )
    rows = np.concatenate(sent)
    assert np.isfinite(rows).all()
    assert (rows >= box.low).all() and (rows <= box.high).all(), (
        rows.min(axis=0),
        rows.max(axis=0),
    )
    return len(sent)


# -- Stable-Baselines3 ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sb3():
    pytest.importorskip("stable_baselines3")
    return load_example("rl_sb3")


def test_sb3_adapter_rows_are_the_agent_vector_env(sb3):
    """Row b*M+j of the SB3 view is agent j of env b, seeded as SB3's seed() asks; infos per row."""
    ref_obs, ref_infos = AgentVectorEnv(stt_env.vector_env("omni4", 2), normalize=True).reset(
        seed=7
    )
    venv = sb3.SB3AgentVecEnv(AgentVectorEnv(stt_env.vector_env("omni4", 2), normalize=True))
    venv.seed(7)
    obs = venv.reset()
    assert venv.num_envs == 8 and obs.shape == (8, 24)
    np.testing.assert_array_equal(obs, ref_obs)
    assert [row["t"] for row in venv.reset_infos] == ref_infos["t"].tolist()
    assert all(set(row) == set(INFO_FIELDS) for row in venv.reset_infos)
    obs, rewards, dones, infos = venv.step(np.zeros((8, 3), dtype=np.float32))
    assert rewards.dtype == np.float32 and dones.shape == (8,) and not dones.any()
    assert all(set(row) == set(INFO_FIELDS) and row["steps"] == 1 for row in infos)
    with pytest.raises(TypeError, match="AgentVectorEnv"):
        sb3.SB3AgentVecEnv(stt_env.vector_env("omni4", 1))


def test_sb3_ppo_on_the_vector_env_keeps_each_episode_verdict(sb3, sent_actions, capsys):
    out = sb3.main(["--steps", "4096", "--num-envs", "2", "--seed", "0"])
    text = capsys.readouterr().out
    assert "one policy over 8 agent rows" in text and "actions sent in bounds: True" in text
    probe = out["probe"]
    assert set(INFO_FIELDS) <= probe.info_keys and probe.actions_in_bounds
    # 4096 agent-steps over 8 rows = 512 steps each: every row ended exactly one 500-step episode
    assert len(probe.final_infos) == 8
    space = stt_env.vector.AgentVectorEnv(
        stt_env.vector_env("omni4", 1), normalize=True
    ).single_observation_space
    for info in probe.final_infos:
        assert info["steps"] == OMNI4_STEPS and info["t"] == pytest.approx(
            10.0
        )  # the ended episode's info
        assert info["TimeLimit.truncated"] is False  # the task's end terminates
        assert space.contains(info["terminal_observation"])
    # VecMonitor's episode records carry the ended episode's verdict, as the final info had it
    episodes = out["episodes"]
    assert len(episodes) == 8 and all(e["l"] == OMNI4_STEPS for e in episodes)
    assert sorted(e["tras_satisfied"] for e in episodes) == sorted(
        i["tras_satisfied"] for i in probe.final_infos
    )
    assert assert_in_action_box(sent_actions) == 4096 // 8


def test_sb3_ppo_through_supersuit_runs_with_the_info_contract(sb3, sent_actions, capsys):
    """The issue's crash path (KeyError 'r' from an info "episode" key): SuperSuit + SB3 PPO +
    VecMonitor."""
    pytest.importorskip("supersuit")
    out = sb3.main(["--path", "supersuit", "--steps", "4096", "--num-envs", "2"])
    assert "via supersuit" in capsys.readouterr().out
    probe = out["probe"]
    assert set(INFO_FIELDS) <= probe.info_keys and probe.actions_in_bounds
    episodes = out["episodes"]
    assert len(episodes) == 8 and all(
        e["l"] == OMNI4_STEPS and np.isfinite(e["r"]) for e in episodes
    )
    # SuperSuit merges the next episode's reset info over the final step's (docs/rl.md): the
    # terminal observation survives, the verdict SB3 sees is the reset's
    assert len(probe.final_infos) == 8
    for info in probe.final_infos:
        assert "terminal_observation" in info and info["steps"] == 0
    assert assert_in_action_box(sent_actions) == 2 * 4096 // 8  # two parallel envs, 512 steps each


# -- TorchRL ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trl():
    pytest.importorskip("torchrl")
    pytest.importorskip("tensordict")
    return load_example("rl_torchrl")


@pytest.mark.parametrize("scenario", ["omni4", "omni4_dynamic", "drone4"])
def test_torchrl_wrapper_passes_check_env_specs_with_one_group(trl, scenario):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    agents = stt_env.parallel_env(scenario).possible_agents
    # stt_env's agent names are not name_<int>: TorchRL's default grouping is one group per agent
    assert PettingZooWrapper(env=stt_env.parallel_env(scenario)).group_map == {
        a: [a] for a in agents
    }
    env = trl.make_env(scenario, seed=0)
    assert env.group_map == {"agents": agents}
    check_env_specs(env)
    info_spec = env.observation_spec["agents", "info"]
    assert set(info_spec.keys()) == set(INFO_FIELDS)
    assert all(info_spec[k].shape == (len(agents),) for k in INFO_FIELDS)
    td = env.reset()
    obs = td["agents", "observation"]
    assert obs.shape == (
        len(agents),
        stt_env.parallel_env(scenario).observation_space(agents[0]).shape[0],
    )
    assert obs.abs().max() <= 1.0 + 1e-6  # ObservationNorm maps the bounds onto [-1, 1]


def test_torchrl_ppo_shares_one_policy_and_sees_the_infos(trl, sent_actions, capsys):
    import torch

    out = trl.main(["--iterations", "2", "--frames-per-batch", str(OMNI4_STEPS)])
    text = capsys.readouterr().out
    assert "check_env_specs passed" in text and "actions sent in bounds: True" in text
    policy, critic = out["policy"], out["critic"]
    # parameter sharing: one MLP each for the 4 agents, holding one agent's worth of weights
    from torchrl.modules import MultiAgentMLP

    for module, n_out in ((policy, 2 * 3), (critic, 1)):
        mlps = [m for m in module.modules() if isinstance(m, MultiAgentMLP)]
        assert len(mlps) == 1 and mlps[0].share_params and mlps[0].n_agents == 4
        single = MultiAgentMLP(
            n_agent_inputs=24,
            n_agent_outputs=n_out,
            n_agents=1,
            centralized=False,
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=torch.nn.Tanh,
        )
        assert sum(p.numel() for p in module.parameters()) == sum(
            p.numel() for p in single.parameters()
        )
    assert out["info_keys"] == set(INFO_FIELDS) and out["actions_in_bounds"]
    # two batches of one episode each: two episode ends, each with a verdict per agent
    assert len(out["episodes"]) == 2 and all(len(tras) == 4 for _, tras in out["episodes"])
    assert len(out["log"]) == 2 and all(np.isfinite(row["loss_critic"]) for row in out["log"])
    assert (
        assert_in_action_box(sent_actions) >= 2 * OMNI4_STEPS
    )  # (and check_env_specs' short rollout)


# -- RLlib ------------------------------------------------------------------------------------


def test_rllib_ppo_maps_every_agent_to_one_module(sent_actions, capsys):
    pytest.importorskip("ray.rllib")
    rllib = load_example("rl_rllib")
    out = rllib.main(["--iterations", "2", "--batch", str(OMNI4_STEPS)])
    text = capsys.readouterr().out
    assert "modules ['shared']" in text
    assert out["modules"] == ["shared"] and set(out["mapping"].values()) == {"shared"}
    assert sorted(out["mapping"]) == out["agents"] == ["R1", "R2", "R3", "R4"]
    for i, result in enumerate(out["results"], 1):
        runners = result["env_runners"]
        assert runners["num_env_steps_sampled_lifetime"] == i * OMNI4_STEPS
        assert runners["infos_complete"] == 1.0  # every ended episode's last infos had every key
        assert runners["episode_steps"] == OMNI4_STEPS  # ... and were that episode's, not a reset's
        assert 0.0 <= runners["tras_agent_share"] <= 1.0
    assert assert_in_action_box(sent_actions) >= 2 * OMNI4_STEPS
