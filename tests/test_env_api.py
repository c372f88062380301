"""PettingZoo's own conformance tests on the environment (small num_cycles: they are slow)."""

from __future__ import annotations

import functools
import types
import warnings

import gymnasium
import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test
from pettingzoo.test.state_test import state_test
from pettingzoo.utils.conversions import parallel_to_aec

import stt_env
from stt_env.environment import STTParallelEnv

SHORT = {"max_cycles": 30}


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_parallel_api(name):
    parallel_api_test(stt_env.parallel_env(name, **SHORT), num_cycles=40)


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_aec_api_checks_spaces(name):
    # api_test on the AEC conversion checks observation membership and dtypes
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api_test(parallel_to_aec(stt_env.parallel_env(name, **SHORT)), num_cycles=40)


def test_aec_factories():
    aec = stt_env.env("omni4", max_cycles=3)
    raw = stt_env.raw_env("omni4", max_cycles=3)
    assert isinstance(aec, pettingzoo.AECEnv) and isinstance(raw, pettingzoo.AECEnv)
    assert isinstance(aec.unwrapped, STTParallelEnv)
    aec.reset(seed=0)
    steps = 0
    for agent in aec.agent_iter():
        _, _, term, trunc, _ = aec.last()
        aec.step(None if term or trunc else aec.action_space(agent).sample())
        steps += 1
    assert steps == 3 * 4 + 4  # three cycles plus one dead step per agent


def test_max_cycles():
    mod = types.SimpleNamespace(
        parallel_env=functools.partial(stt_env.parallel_env, "omni4"),
        env=functools.partial(stt_env.env, "omni4"),
    )
    max_cycles_test(mod)


def test_render_rgb_array():
    # render_test drives the AEC API; it checks rgb_array frames are (H, W, 3) uint8 and human
    # returns None
    render_test(functools.partial(stt_env.env, "omni4", max_cycles=20, render_size=(120, 120)))


def test_state():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        state_test(
            parallel_to_aec(stt_env.parallel_env("omni4", **SHORT)),
            stt_env.parallel_env("omni4", **SHORT),
            num_cycles=20,
        )


def test_state_layout_and_space():
    env = stt_env.parallel_env("omni4")
    env.reset(seed=3)
    s = env.state()
    assert s.dtype == np.float32 and env.state_space.contains(s)
    assert s.shape == (4 * (2 + 2 + 2) + 1,)
    np.testing.assert_allclose(s[:2], env.positions[0], atol=1e-6)
    env3 = stt_env.parallel_env("drone4")
    env3.reset(seed=3)
    assert env3.state().shape == (4 * 6 + 1,)


def test_registry_lists_every_builtin():
    for name in stt_env.SCENARIOS:
        env_id = f"stt_env/{name}-v0"
        assert env_id in pettingzoo.parallel_registry and env_id in pettingzoo.aec_registry
    env = pettingzoo.make("parallel", "stt_env/drone4-v0", max_cycles=5)
    assert isinstance(env, STTParallelEnv) and env.scenario.name == "drone4" and env.max_cycles == 5
    assert isinstance(pettingzoo.make("aec", "stt_env/omni4-v0"), pettingzoo.AECEnv)


def test_spaces_are_finite_float32_and_shared_layout():
    for name in ("omni4", "omni4_dynamic", "drone4"):
        env = stt_env.parallel_env(name, obs_tube=True)
        for agent in env.possible_agents:
            obs_space, act_space = env.observation_space(agent), env.action_space(agent)
            for space in (obs_space, act_space, env.state_space):
                assert isinstance(space, gymnasium.spaces.Box) and space.dtype == np.float32
                assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
            layout = env.observation_layout(agent)
            assert sum(s.stop - s.start for s in layout.values()) == obs_space.shape[0]
        M, K, dim = len(env.possible_agents), len(env.scenario.obstacles), env.scenario.dim
        sizes = {k: s.stop - s.start for k, s in layout.items()}
        expected = {
            "position": dim,
            "velocity": dim,
            "target_center": dim,
            "target_half_size": dim,
            "time": 1,
            "others_rel_pos": (M - 1) * dim,
            "others_rel_vel": (M - 1) * dim,
            "obstacle_clearance": K,
            "tube_lower": dim,
            "tube_upper": dim,
        }
        if env.scenario.dynamics == "omni":
            expected["heading"] = 2
            np.testing.assert_allclose(act_space.high, [2.0, 2.0, np.pi], rtol=1e-6)
        else:
            np.testing.assert_allclose(act_space.high, [5.0, 5.0, 5.0])
        assert sizes == expected


def test_pettingzoo_seed_test():
    # the library's check (one step in 1.27); tests/test_env.py compares 200 steps
    from pettingzoo.test import parallel_seed_test

    parallel_seed_test(
        functools.partial(stt_env.parallel_env, "omni4_dynamic", max_cycles=20), num_cycles=10
    )


def test_numpy_integer_seeds_are_seeds_and_bools_are_not():
    env, twin = stt_env.parallel_env("omni4"), stt_env.parallel_env("omni4")
    o1, _ = env.reset(seed=np.int64(3))
    o2, _ = twin.reset(seed=3)
    assert all(np.array_equal(o1[a], o2[a]) for a in o1)
    for bad in (True, -1, 2.5, "3"):
        with pytest.raises(ValueError, match="seed"):
            env.reset(seed=bad)


def test_aec_rejects_a_bad_action_on_its_turn_and_keeps_going():
    aec = stt_env.env("omni4", max_cycles=3)
    aec.reset(seed=0)
    first = aec.agent_selection
    with pytest.raises(ValueError, match=f"{first}.*not finite"):
        aec.step(np.array([np.nan, 0.0, 0.0], np.float32))
    assert aec.agent_selection == first  # nothing was buffered: the same agent still has the turn
    for _ in range(4 * 3):
        agent = aec.agent_selection
        aec.step(
            None if aec.terminations[agent] or aec.truncations[agent] else np.zeros(3, np.float32)
        )
    assert all(aec.truncations.values())
