"""Task bank: built in parallel, cached whole by digest, every drawn task verified, seeded draws."""

from __future__ import annotations

import json

import numpy as np
import pytest

import stt_env.task_bank as tb
from stt_env.task_bank import BankSpec, bank_path, build_bank
from stt_env.verification import verify


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    return tmp_path


def test_bank_builds_on_two_workers_caches_and_draws_verified_tasks(cache, monkeypatch):
    spec = BankSpec(size=3, n_agents=3, n_obstacles=1)
    bank = build_bank(spec, workers=2)
    assert len(bank) == 3 and bank_path(spec).is_file()
    names = [bank[i][0].name for i in range(3)]
    assert names == [f"random_omni_3a_1o_s{s}" for s in range(3)]  # all three seeds feasible
    assert {bank[i][0].horizon for i in range(3)} == {spec.task_horizon}  # one horizon per bank
    for i in range(3):
        sc, tubes = bank[i]
        assert verify(sc, tubes).ok and tubes.scenario_digest == sc.digest()

    # read back from the cache without any synthesis
    def no_synthesis(*a, **k):
        raise AssertionError("synthesised although cached")

    monkeypatch.setattr(tb, "synthesize", no_synthesis)
    again = build_bank(spec, workers=2)
    assert [again[i][0] for i in range(3)] == [bank[i][0] for i in range(3)]
    # seeded draws: the same seed, the same task, and different seeds reach several tasks
    assert all(again.draw(k)[0] == bank.draw(k)[0] for k in range(20))
    assert len({bank.index(k) for k in range(50)}) == 3


def test_another_spec_is_another_digest_and_file(cache):
    a, b = BankSpec(size=3), BankSpec(size=3, first_seed=1)
    assert a.digest() != b.digest() and bank_path(a) != bank_path(b)
    assert a.digest() == BankSpec(size=3).digest()


def test_a_corrupt_cache_file_is_rebuilt(cache):
    spec = BankSpec(size=1, n_agents=2, n_obstacles=0)
    path = bank_path(spec)
    path.parent.mkdir(parents=True)
    path.write_text('{"truncated": ')
    bank = build_bank(spec)
    assert verify(*bank[0]).ok
    assert json.loads(path.read_text())["digest"] == spec.digest()


def test_tampered_tubes_are_refused_when_drawn(cache):
    spec = BankSpec(size=1, n_agents=2, n_obstacles=0)
    build_bank(spec)
    path = bank_path(spec)
    data = json.loads(path.read_text())
    tubes = data["tasks"][0]["tubes"]
    first = next(iter(tubes["tubes"].values()))
    first["upper"] = first["lower"]  # zero width: fails verification
    path.write_text(json.dumps(data))
    bank = build_bank(spec)
    with pytest.raises(ValueError, match="fails verification"):
        bank[0]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"size": 0}, "BankSpec.size"),
        ({"size": 2, "dynamics": "car"}, "'car'"),
        ({"size": 2, "time_limit": -1}, "time_limit"),
    ],
)
def test_bad_specs_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BankSpec(**kwargs)


# -- a fresh task each episode ----------------------------------------------------------------
@pytest.fixture
def bank(cache):
    return build_bank(BankSpec(size=3, n_agents=3, n_obstacles=1), workers=2)


def test_bank_env_draws_the_seeds_task_with_its_tubes_in_the_observation(bank):
    from stt_env.bank_env import BankParallelEnv

    env = BankParallelEnv(bank, obs_tube=True)
    seen = set()
    for k in range(12):
        obs, _ = env.reset(seed=k)
        sc, tubes = bank.draw(k)
        assert env.scenario == sc and env.task_index == bank.index(k)
        seen.add(sc.name)
        layout = env.env.observation_layout()
        for j, a in enumerate(sc.agent_names):
            lo, hi = tubes[a].bounds(0.0)
            np.testing.assert_allclose(obs[a][layout["tube_lower"]], lo, atol=1e-5)
            np.testing.assert_allclose(obs[a][layout["tube_upper"]], hi, atol=1e-5)
            assert env.observation_space(a).contains(obs[a])
    assert len(seen) == 3
    # same seed, same task and same first observation
    first, _ = env.reset(seed=5)
    again, _ = BankParallelEnv(bank, obs_tube=True).reset(seed=5)
    for a in first:
        np.testing.assert_array_equal(first[a], again[a])
    # unseeded resets continue from the last seed: the same sequence of tasks
    one, two = BankParallelEnv(bank), BankParallelEnv(bank)
    one.reset(seed=3)
    two.reset(seed=3)
    assert [(one.reset(), one.task_index)[1] for _ in range(6)] == [
        (two.reset(), two.task_index)[1] for _ in range(6)
    ]


def test_bank_env_passes_the_pettingzoo_parallel_api_test(bank):
    from pettingzoo.test import parallel_api_test

    from stt_env.bank_env import BankParallelEnv

    parallel_api_test(BankParallelEnv(bank), num_cycles=50)


def test_stt_follows_the_drawn_task_in_its_tube(bank):
    from stt_env import STTController
    from stt_env.bank_env import BankParallelEnv

    env = BankParallelEnv(bank)
    obs, _ = env.reset(seed=7)
    ctl = STTController()
    ctl.reset(env.env)
    while env.agents:
        obs, _, _, _, info = env.step(ctl.act(obs))
        assert all(i["in_tube"] and not i["unsafe"] for i in info.values()), info
    assert all(i["tras_satisfied"] for i in info.values())


def test_bank_env_refuses_tubes_and_non_banks(bank):
    from stt_env.bank_env import BankParallelEnv

    with pytest.raises(TypeError, match="tubes="):
        BankParallelEnv(bank, tubes=bank[0][1])
    with pytest.raises(TypeError, match="TaskBank"):
        BankParallelEnv("omni4")
