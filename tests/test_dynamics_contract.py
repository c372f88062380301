"""The dynamics protocol's contract, for every registered model in DYNAMICS.

Each model is tried on the built-in scenarios that use it (the scenario registry is the only
source of names): PettingZoo's API and seed tests, the vector/single seeding contract,
observations inside the space, STT in its tube, a shielded hostile policy in its tube, and
pickling. A new model registered with a built-in scenario is covered without editing this file.
"""

from __future__ import annotations

import copy
import functools
import pickle

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import stt_env
from stt_env.dynamics import DYNAMICS
from stt_env.evaluation import run_episode
from stt_env.scenarios import SCENARIOS, get_scenario
from stt_env.shielding import TubeAdversary


def _models() -> list:
    """(model, first built-in scenario of that model) for every registered model."""
    out = []
    for model in DYNAMICS:
        names = [n for n in SCENARIOS if get_scenario(n).dynamics == model]
        out.append(pytest.param((model, names[0] if names else None), id=model))
    return out


MODELS = _models()


@pytest.fixture(params=MODELS)
def case(request):
    model, name = request.param
    if name is None:
        pytest.fail(f"model {model!r} is registered but no built-in scenario uses it")
    return model, name


def test_every_model_has_a_spec_the_protocol_can_read(case):
    model, name = case
    spec, sc = DYNAMICS[model], get_scenario(name)
    assert spec.dim == sc.dim and spec.action_dim == len(spec.action_names)
    assert (
        set(spec.state_fields) <= {"heading", "velocity", "turn_rate"}
        and "velocity" in spec.state_fields
    )
    assert len(spec.action_channels) == spec.action_dim
    cruise = spec.cruise_speed(spec.action_bound)
    assert cruise.shape == (spec.dim,) and np.all(cruise > 0)
    fields = {
        "heading": np.array([[0.3, 0.95]]),
        "velocity": np.zeros((1, spec.dim)),
        "turn_rate": np.zeros((1, 1)),
    }
    a = spec.command_from_velocity(np.full((1, spec.dim), 100.0), fields, spec.action_bound, 3.0)
    assert a.shape == (1, spec.action_dim) and np.all(np.abs(a) <= spec.action_bound + 1e-12)


def test_pettingzoo_parallel_api(case):
    parallel_api_test(stt_env.parallel_env(case[1], max_cycles=30), num_cycles=40)


def test_pettingzoo_seed_test(case):
    parallel_seed_test(
        functools.partial(stt_env.parallel_env, case[1], max_cycles=20), num_cycles=10
    )


def test_sub_env_b_seeded_k_is_parallel_env_seeded_k_plus_b(case):
    _, name = case
    B, k, rng = 3, 7, np.random.default_rng(1)
    envs = [stt_env.parallel_env(name, heading_noise=0.0) for _ in range(B)]
    venv = stt_env.vector_env(name, B, heading_noise=0.0)
    obs, _ = venv.reset(seed=k)
    single = [e.reset(seed=k + b)[0] for b, e in enumerate(envs)]
    high = venv.single_action_space.high
    for step in range(60):
        for b, env in enumerate(envs):
            np.testing.assert_array_equal(
                np.stack([single[b][a] for a in env.possible_agents]), obs[b]
            )
        a = rng.uniform(-high, high, size=(B, len(venv.possible_agents), high.size))
        obs, rew, *_ = venv.step(a)
        for b, env in enumerate(envs):
            single[b], r, *_ = env.step(dict(zip(env.possible_agents, a[b])))
            np.testing.assert_array_equal([r[x] for x in env.possible_agents], rew[b])


def test_observations_stay_inside_the_space_under_random_play(case):
    _, name = case
    env = stt_env.parallel_env(name, heading_noise=0.3)
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(150):
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o)
        acts = {a: rng.uniform(-1.5, 1.5) * env.action_space(a).high for a in env.agents}
        obs, *_ = env.step(
            {
                a: np.clip(v, env.action_space(a).low, env.action_space(a).high)
                for a, v in acts.items()
            }
        )
        if not env.agents:
            break


@pytest.mark.parametrize("seed", [0, 5])
def test_stt_keeps_every_agent_in_its_tube(case, seed):
    _, name = case
    sc = get_scenario(name)
    rec = run_episode(stt_env.parallel_env(sc), stt_env.STTController(), sc, seed, seed)
    assert rec.out_of_tube_step_share == 0 and rec.tras_success, rec


def test_a_shielded_hostile_policy_stays_in_its_tube(case):
    _, name = case
    sc = get_scenario(name)
    rec = run_episode(stt_env.parallel_env(sc), stt_env.shield(TubeAdversary()), sc, 1, 1)
    assert rec.out_of_tube_step_share == 0, rec


def test_pickled_envs_continue_identically(case):
    _, name = case
    rng = np.random.default_rng(3)
    env = stt_env.parallel_env(name)
    env.reset(seed=4)
    venv = stt_env.vector_env(name, 2, seed=1)
    venv.reset()
    high = venv.single_action_space.high
    M = len(env.possible_agents)
    for _ in range(5):
        a = rng.uniform(-high, high, size=(2, M, high.size))
        venv.step(a)
        env.step(dict(zip(env.possible_agents, a[0])))
    copies = (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy)
    for make_copy in copies:  # observations, rewards, ends and infos: the copy is the env
        vclone, clone = make_copy(venv), make_copy(env)
        for _ in range(3):
            a = rng.uniform(-high, high, size=(2, M, high.size))
            for x, y in zip(vclone.step(a), venv.step(a)):
                if isinstance(x, dict):
                    assert x.keys() == y.keys()
                    for key in x:
                        np.testing.assert_array_equal(x[key], y[key], err_msg=key)
                else:
                    np.testing.assert_array_equal(x, y)
            acts = dict(zip(env.possible_agents, a[0]))
            for x, y in zip(clone.step(acts), env.step(acts)):
                assert x.keys() == y.keys()
                for agent in x:
                    if isinstance(x[agent], dict):
                        assert x[agent] == y[agent] or all(
                            np.array_equal(x[agent][k], y[agent][k], equal_nan=True)
                            for k in x[agent]
                        )
                    else:
                        np.testing.assert_array_equal(x[agent], y[agent])
    for make_copy in copies:  # copied before its first reset, as SuperSuit's vector envs do
        fresh = stt_env.parallel_env(name)
        clone = make_copy(fresh)
        zero = {agent: np.zeros(high.size, np.float32) for agent in fresh.possible_agents}
        for e in (fresh, clone):
            e.reset(seed=0)
        for _ in range(3):
            out, ref = clone.step(zero), fresh.step(zero)
            for x, y in zip(out[:4], ref[:4]):
                assert all(np.array_equal(x[agent], y[agent]) for agent in x)
    assert pickle.loads(pickle.dumps(DYNAMICS[case[0]])) is DYNAMICS[case[0]]
