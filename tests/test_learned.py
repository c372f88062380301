"""The learned (PPO) baseline: shipped weights, numpy inference, features, weights-file checks."""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from stt_env.baselines.learned import LearnedPolicy
from stt_env.baselines.learned_actions import CommandMap
from stt_env.baselines.learned_features import FEATURE_VERSION, FeatureMap
from stt_env.baselines.learned_weights import FORMAT, WEIGHTS_DIR, MLPWeights, shipped_weights

import stt_env
from stt_env import baselines

ROOT = Path(__file__).resolve().parents[1]
BUILTINS = ["omni4", "omni4_dynamic", "drone4"]


def _random_weights(features: int, dim: int, scenario: str = "omni4", seed: int = 0) -> MLPWeights:
    rng = np.random.default_rng(seed)
    sizes = [features, 8, dim]
    return MLPWeights(
        [rng.normal(0, 1, (a, b)) for a, b in zip(sizes[:-1], sizes[1:])],
        [rng.normal(0, 1, b) for b in sizes[1:]],
        np.zeros(dim),
        {"scenario": scenario, "training_steps": 0, "seed": seed, "algorithm": "test"},
    )


def _rollout_obs(scenario: str, steps: int = 40, num_envs: int = 3):
    """Observations of a vector env driven by random actions (the features' bounds must hold
    anywhere)."""
    venv = stt_env.vector_env(scenario, num_envs=num_envs, seed=5)
    obs, _ = venv.reset()
    rng = np.random.default_rng(0)
    seen = [obs]
    high = venv.single_action_space.high
    for _ in range(steps):
        obs, *_ = venv.step(
            rng.uniform(-high, high, (num_envs, len(venv.possible_agents), high.size))
        )
        seen.append(obs)
    return venv, np.concatenate(seen)


@pytest.mark.parametrize("algorithm", ["ppo", "ppo-shield"])
@pytest.mark.parametrize("scenario", BUILTINS)
def test_shipped_weights_load_with_their_metadata(scenario, algorithm):
    sc = stt_env.get_scenario(scenario)
    net = MLPWeights.load(shipped_weights(scenario, algorithm), sc)
    meta = net.metadata
    assert meta["shield"] == (algorithm == "ppo-shield")
    assert (
        meta["scenario"] == scenario
        and meta["format"] == FORMAT
        and meta["feature_version"] == FEATURE_VERSION
    )
    assert meta["training_steps"] > 0 and isinstance(meta["seed"], int)
    venv = stt_env.vector_env(scenario, num_envs=1)
    assert net.layer_sizes[0] == FeatureMap(sc, venv.tubes, venv.observation_layout()).size_out
    assert net.layer_sizes[-1] == sc.dim


def test_ppo_is_registered_and_package_data_ships_the_weights():
    assert baselines.make_policy("ppo").algorithm == "ppo"
    assert baselines.make_policy("ppo_shield_trained").algorithm == "ppo-shield"
    text = (ROOT / "pyproject.toml").read_text()
    assert '"data/policies/*.npz"' in text
    for algorithm in ("ppo", "ppo-shield"):
        assert {p.name for p in WEIGHTS_DIR.glob(f"{algorithm}_*.npz")} == {
            f"{algorithm}_{s}.npz" for s in BUILTINS
        }


@pytest.mark.parametrize("scenario", BUILTINS)
def test_actions_are_finite_and_in_the_action_space_on_a_vector_and_a_single_env(scenario):
    venv, obs = _rollout_obs(scenario)
    policy = LearnedPolicy()
    policy.reset(venv)
    actions = policy.act_batch(obs)
    space = venv.single_action_space
    assert actions.shape == obs.shape[:2] + space.shape and actions.dtype == np.float32
    assert np.isfinite(actions).all() and np.all(np.abs(actions) <= space.high)
    env = stt_env.parallel_env(scenario)
    o, _ = env.reset(seed=2)
    policy.reset(env)
    for _ in range(20):
        act = policy.act(o)
        assert set(act) == set(env.agents)
        for a in act.values():
            assert a.dtype == np.float32 and env.action_space(env.agents[0]).contains(a)
        o, *_ = env.step(act)


@pytest.mark.parametrize("scenario", ["omni4", "drone4"])
def test_act_batch_equals_per_env_act(scenario):
    venv, obs = _rollout_obs(scenario, steps=10, num_envs=4)
    policy = LearnedPolicy()
    policy.reset(venv)
    batch = policy.act_batch(obs)
    names = venv.possible_agents
    for b in range(obs.shape[0]):
        single = policy.act(dict(zip(names, obs[b])))
        np.testing.assert_allclose(
            np.stack([single[n] for n in names]), batch[b], rtol=0, atol=1e-6
        )


@pytest.mark.parametrize("scenario", BUILTINS)
def test_features_are_bounded_and_shaped_as_named(scenario):
    venv, obs = _rollout_obs(scenario)
    fmap = FeatureMap(venv.scenario, venv.tubes, venv.observation_layout())
    x = fmap(obs)
    assert x.shape == obs.shape[:2] + (fmap.size_out,) and x.dtype == np.float32
    assert np.isfinite(x).all() and x.min() >= -1.0 and x.max() <= 1.0
    assert sum(n for _, n in fmap.names()) == fmap.size_out
    # agents start inside their tubes: the tube offset is strictly inside (-0.5, 0.5)
    first = fmap(venv.reset(seed=0)[0])
    start = 2 * venv.scenario.dim
    offsets = first[..., venv.scenario.dim : start]
    assert np.all(np.abs(offsets) < 0.5)
    # a row's features depend on that row only: a batch of one gives the same values
    np.testing.assert_array_equal(fmap(obs[3:4]), x[3:4])


def test_feature_errors_name_the_problem():
    venv = stt_env.vector_env("omni4", num_envs=1)
    fmap = FeatureMap(venv.scenario, venv.tubes, venv.observation_layout())
    with pytest.raises(ValueError, match=r"shape \(B, 4, 24\).*got \(4, 24\)"):
        fmap(np.zeros((4, 24), np.float32))
    layout = venv.observation_layout()
    del layout["time"]
    with pytest.raises(KeyError, match="'time'"):
        FeatureMap(venv.scenario, venv.tubes, layout)


def test_command_map_realises_the_world_velocity_at_any_heading():
    venv = stt_env.vector_env("omni4", num_envs=1)
    layout = venv.observation_layout()
    cmap = CommandMap(venv.scenario, layout, venv.single_action_space.high)
    obs = np.zeros((1, 1, 24), np.float32)
    theta = 0.7
    obs[..., layout["heading"]] = [np.sin(theta), np.cos(theta)]
    a = cmap(np.array([[[1.0, -0.5]]]), obs)[0, 0]
    c, s = np.cos(theta), np.sin(theta)
    world = np.array([c * a[0] - s * a[1], s * a[0] + c * a[1]])
    np.testing.assert_allclose(world, np.array([1.0, -0.5]) * cmap.speed, atol=1e-6)
    assert a[2] == 0.0


class _Renamed:
    """An omni4 vector env whose scenario carries another name (no weights are shipped for it)."""

    def __init__(self, name: str) -> None:
        self._venv = stt_env.vector_env("omni4", num_envs=1)
        self.scenario = dataclasses.replace(self._venv.scenario, name=name)
        self.tubes = self._venv.tubes

    def __getattr__(self, attr):
        return getattr(self._venv, attr)


def test_missing_weights_name_the_scenario(tmp_path):
    with pytest.raises(FileNotFoundError, match="scenario 'omni4_unshipped'"):
        shipped_weights("omni4_unshipped")
    with pytest.raises(
        FileNotFoundError,
        match="scenario 'omni4_unshipped'.*train_ppo.py --scenario omni4_unshipped",
    ):
        LearnedPolicy().reset(_Renamed("omni4_unshipped"))
    with pytest.raises(FileNotFoundError, match="no weights file"):
        LearnedPolicy(tmp_path / "none.npz").reset(stt_env.vector_env("omni4", num_envs=1))


def test_bad_weights_files_raise_clear_errors(tmp_path):
    venv = stt_env.vector_env("omni4", num_envs=1)
    F = FeatureMap(venv.scenario, venv.tubes, venv.observation_layout()).size_out
    good = _random_weights(F, 2).save(tmp_path / "good.npz")
    policy = LearnedPolicy(good)
    policy.reset(venv)  # loads

    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="'junk.npz' is not a readable .npz"):
        LearnedPolicy(tmp_path / "junk.npz").reset(venv)

    with pytest.raises(ValueError, match="trained on scenario 'omni4', not 'drone4'"):
        LearnedPolicy(good).reset(stt_env.vector_env("drone4", num_envs=1))

    _random_weights(F + 1, 2).save(tmp_path / "wide.npz")
    with pytest.raises(ValueError, match=f"takes {F + 1} features, the scenario gives {F}"):
        LearnedPolicy(tmp_path / "wide.npz").reset(venv)

    def rewrite(name: str, **changes):
        with np.load(good) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["metadata"]))
        for key, value in changes.items():
            if value is None:
                meta.pop(key)
            else:
                meta[key] = value
        arrays["metadata"] = np.array(json.dumps(meta))
        path = tmp_path / name
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path

    with pytest.raises(ValueError, match="feature version 0"):
        LearnedPolicy(rewrite("old.npz", feature_version=0)).reset(venv)
    with pytest.raises(ValueError, match=r"metadata lacks \['seed'\]"):
        LearnedPolicy(rewrite("noseed.npz", seed=None)).reset(venv)
    with pytest.raises(ValueError, match="layer_sizes"):
        LearnedPolicy(rewrite("sizes.npz", layer_sizes=[1, 2])).reset(venv)
    with pytest.raises(ValueError, match="non-finite"):
        bad = _random_weights(F, 2)
        bad.weights[0][0, 0] = np.nan
        bad.check()


def test_act_before_reset_raises():
    with pytest.raises(RuntimeError, match="before reset"):
        LearnedPolicy().act({})


def test_shielded_ppo_resolves_and_evaluates_in_tube():
    res = stt_env.evaluate("shield:ppo", "omni4", episodes=2, seed=1000, num_envs=2)
    s = res.summary
    assert s["errors"] == 0 and s["out_of_tube_step_share"] == 0.0


def _load_trainer():
    spec = importlib.util.spec_from_file_location("train_ppo", ROOT / "benchmarks" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_exported_npz_reproduces_the_torch_actor(tmp_path):
    torch = pytest.importorskip("torch")
    trainer = _load_trainer()
    torch.manual_seed(3)
    venv, obs = _rollout_obs("omni4", steps=5)
    fmap = FeatureMap(venv.scenario, venv.tubes, venv.observation_layout())
    agent = trainer.make_agent(fmap.size_out, 2)
    with torch.no_grad():  # a non-trivial actor: the default init's output layer is nearly zero
        for p in agent.actor.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    meta = {"scenario": "omni4", "training_steps": 1, "seed": 3, "algorithm": "ppo"}
    path = trainer.export_weights(agent, meta).save(tmp_path / "ppo.npz")
    policy = LearnedPolicy(path)
    policy.reset(venv)
    x = fmap(obs)
    with torch.no_grad():
        command = torch.tanh(agent.actor(torch.as_tensor(x))).numpy()
    np.testing.assert_allclose(np.tanh(policy.net.mean(x)), command, atol=1e-5)
    expected = CommandMap(venv.scenario, venv.observation_layout(), venv.single_action_space.high)(
        command, obs
    )
    np.testing.assert_allclose(policy.act_batch(obs), expected, atol=1e-5)
    assert np.abs(command).max() > 0.1  # the comparison is not between zeros


def test_cli_compare_runs_ppo_next_to_stt_with_default_options(tmp_path, capsys):
    from stt_env.cli import main

    code = main(
        [
            "compare",
            "omni4",
            "--episodes",
            "1",
            "--policies",
            "stt,ppo,shield:ppo",
            "--out",
            str(tmp_path / "cmp"),
            "--quiet",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "| stt | 100% |" in text and "| ppo |" in text and "| shield:ppo | 100% |" in text
    rows = {r["policy"]: r for r in csv.DictReader((tmp_path / "cmp" / "summary.csv").open())}
    assert (
        float(rows["ppo"]["errors"]) == 0
        and float(rows["shield:ppo"]["out_of_tube_step_share"]) == 0.0
    )


def test_shield_trained_weights_solve_omni4_without_the_shield():
    s = stt_env.evaluate("ppo_shield_trained", "omni4", episodes=4, seed=1000, num_envs=4).summary
    assert s["errors"] == 0 and s["tras_success_rate"] == 1.0 and s["out_of_tube_step_share"] == 0.0
