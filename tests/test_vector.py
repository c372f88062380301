"""The vector env: the seeding contract with parallel_env, autoreset, bad input, copies, the
Gymnasium view."""

from __future__ import annotations

import copy
import pickle

import gymnasium
import numpy as np
import pytest
from env_fixtures import assert_batch_matches_singles

import stt_env
from stt_env.controller import STTController
from stt_env.vector import AgentVectorEnv

BUILTINS = ["omni4", "omni4_dynamic", "drone4"]


def crowding_actions(venv, rng):
    """Random actions plus a pull of every agent towards the arena centre: many contacts."""
    B, M = venv.num_envs, len(venv.possible_agents)
    high = venv.single_action_space.high
    a = rng.uniform(-1.2 * high, 1.2 * high, size=(B, M, high.size))  # beyond the bounds: clipped
    core = venv.core
    pull = 3.0 * (venv.scenario.arena.center - core.positions)
    if core.headings is not None:  # world -> body frame
        c, s = np.cos(core.headings), np.sin(core.headings)
        pull = np.stack(
            [c * pull[..., 0] + s * pull[..., 1], -s * pull[..., 0] + c * pull[..., 1]], axis=-1
        )
    a[..., : pull.shape[-1]] += pull
    return a


@pytest.mark.parametrize("name", BUILTINS)
def test_sub_env_b_seeded_k_is_parallel_env_seeded_k_plus_b(name):
    """Observations, rewards, infos and contacts agree exactly over a whole episode and into the
    next."""
    B, k = 3, 11
    venv = stt_env.vector_env(name, B)
    obs, infos = venv.reset(seed=k)
    envs = [stt_env.parallel_env(name) for _ in range(B)]
    single = [e.reset(seed=k + b) for b, e in enumerate(envs)]
    for b, (o, i) in enumerate(single):
        assert np.array_equal(np.stack([o[a] for a in venv.possible_agents]), obs[b])
    rng = np.random.default_rng(0)
    contacts = agent_contacts = 0
    for step in range(venv.max_cycles + 40):  # through the autoreset
        actions = crowding_actions(venv, rng)
        obs, rew, term, trunc, infos = venv.step(actions)
        for b, env in enumerate(envs):
            o, r, te, tr, i = env.step(
                {a: actions[b, j] for j, a in enumerate(env.possible_agents)}
            )
            if tr[env.possible_agents[0]] or te[env.possible_agents[0]]:
                assert infos["_final"][b]
                np.testing.assert_array_equal(
                    np.stack([o[a] for a in env.possible_agents]), infos["final_obs"][b]
                )
                o, _ = env.reset()  # continues its generator, as the autoreset does
            np.testing.assert_array_equal(np.stack([o[a] for a in env.possible_agents]), obs[b])
            np.testing.assert_array_equal([r[a] for a in env.possible_agents], rew[b])
            assert [tr[a] for a in env.possible_agents] == trunc[b].tolist()
            assert [te[a] for a in env.possible_agents] == term[b].tolist()
            for key, values in infos.items():
                if key in ("final_obs", "_final"):
                    continue
                assert [i[a][key] for a in env.possible_agents] == values[b].tolist(), (
                    key,
                    step,
                    b,
                )
        contacts += int(np.count_nonzero(infos["contact"]))
        agent_contacts += int(np.count_nonzero(infos["contact"] == 4))
    assert contacts > 200 and agent_contacts > 5, (contacts, agent_contacts)


@pytest.mark.parametrize("name", BUILTINS)
def test_stt_controller_keeps_every_agent_in_its_tube_on_256_envs(name):
    venv = stt_env.vector_env(name, 256, seed=0)
    obs, infos = venv.reset()
    ctl = STTController()
    ctl.reset(venv)
    assert infos["in_tube"].all()
    start = np.ones(256, dtype=bool)
    tras = None
    for _ in range(venv.max_cycles):
        obs, rew, term, trunc, infos = venv.step(ctl.act_batch(obs, episode_start=start))
        start = term[:, 0]
        assert infos["in_tube"].all(), (
            f"{np.count_nonzero(~infos['in_tube'])} agent-steps out of tube"
        )
        assert not infos["contact"].any() and not infos["unsafe"].any()
        tras = infos["tras_satisfied"]
    assert term.all() and not trunc.any() and tras.all()  # the task's end is a termination


def test_act_batch_equals_act_row_by_row():
    assert_batch_matches_singles("drone4", STTController(), STTController, seed=5, steps=60)


@pytest.mark.parametrize(
    "make_bad,match",
    [
        (lambda a: np.where(np.arange(a.size).reshape(a.shape) == 5, np.nan, a), "not finite"),
        (
            lambda a: np.where(np.arange(a.size).reshape(a.shape) == 7, np.inf, a),
            "agent 'R3' in env 0",
        ),
        (
            lambda a: np.where(np.arange(a.size).reshape(a.shape) == 40, -np.inf, a).astype(
                np.float32
            ),
            "agent 'R2' in env 3",
        ),
        (lambda a: a[:, :, :2], "shape"),
        (lambda a: a.astype(complex), "real"),
        (lambda a: a.astype(str), "real"),
        (lambda a: a > 0, "real"),
        (lambda a: a.tolist() + [None], "real"),
    ],
)
def test_bad_actions_are_rejected_before_any_state_changes(make_bad, match):
    venv, twin = stt_env.vector_env("omni4_dynamic", 4), stt_env.vector_env("omni4_dynamic", 4)
    venv.reset(seed=2)
    twin.reset(seed=2)
    rng = np.random.default_rng(0)
    good = rng.uniform(-1, 1, size=(4, 4, 3))
    venv.step(good)
    twin.step(good)
    with pytest.raises(ValueError, match=match):
        venv.step(make_bad(rng.uniform(-1, 1, size=(4, 4, 3))))
    nxt = rng.uniform(-1, 1, size=(4, 4, 3))
    o1, r1, *_, i1 = venv.step(nxt)
    o2, r2, *_, i2 = twin.step(nxt)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(i1["tube_margin"], i2["tube_margin"])


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_float32_and_integer_actions_step_as_their_float64_values(name):
    """The step kernels take float32 actions as they are: the same results, bit for bit, as the
    same numbers in float64 (and integers as floats); terminations and truncations per agent."""
    venvs = [stt_env.vector_env(name, 3, seed=4, max_cycles=30) for _ in range(3)]
    for venv in venvs:
        venv.reset()
    rng = np.random.default_rng(1)
    high = venvs[0].single_action_space.high
    for step in range(40):
        a32 = rng.uniform(-high, high, size=(3, len(venvs[0].possible_agents), high.size))
        a32 = a32.astype(np.float32)
        if step % 10 == 3:
            a32 = np.rint(a32)
        given = [a32, a32.astype(np.float64), a32.astype(np.int64) if step % 10 == 3 else a32]
        outs = [venv.step(a) for venv, a in zip(venvs, given)]
        for out in outs[1:]:
            for got, want in zip(out[:4], outs[0][:4]):
                np.testing.assert_array_equal(got, want)
            for key in ("effort", "tube_margin", "reach_time", "cost"):
                np.testing.assert_array_equal(out[4][key], outs[0][4][key])
        terminations, truncations = outs[0][2], outs[0][3]
        assert terminations.shape == truncations.shape == (3, len(venvs[0].possible_agents))
        assert (terminations == terminations[:, :1]).all() and not (
            terminations & truncations
        ).any()
    assert venvs[0].core.steps.max() < 30  # the 30-step episodes ended and were reset


def test_episode_end_kernel_is_the_rule_on_both_sides_of_max_cycles_and_the_task():
    """agent_episode_ends: an end after max_cycles steps, a termination when the task's last
    step is reached by then, a truncation when max_cycles cut it short; per env, every agent."""
    seen = np.zeros(2, bool)
    for max_cycles in (40, None, 700):  # before, at and after the task's last step (500)
        venv = stt_env.vector_env("omni4", 8, seed=0, max_cycles=max_cycles, autoreset=False)
        venv.reset()
        core = venv.core
        mc, ts = core.max_cycles, core.task_steps
        core.steps[:] = np.array([0, mc - 1, mc, mc + 1, ts - 1, ts, ts + 1, 2 * max(mc, ts)])
        terminated, truncated, ended = core.agent_episode_ends()
        over, done = core.steps >= mc, core.steps >= ts
        np.testing.assert_array_equal(terminated, np.repeat((over & done)[:, None], 4, axis=1))
        np.testing.assert_array_equal(truncated, np.repeat((over & ~done)[:, None], 4, axis=1))
        assert ended == bool(over.any())
        for b in range(8):
            assert core.episode_end_of(b) == (bool(over[b] & done[b]), bool(over[b] & ~done[b]))
        seen |= terminated.any(), truncated.any()
    assert seen.all()  # both kinds of end occurred


def test_construction_errors_name_the_value():
    with pytest.raises(ValueError, match="num_envs"):
        stt_env.vector_env("omni4", 0)
    with pytest.raises(TypeError, match="speed"):
        stt_env.vector_env("omni4", 2, speed=3)
    with pytest.raises(ValueError, match="seed"):
        stt_env.vector_env("omni4", 2, seed=-1)
    with pytest.raises(ValueError, match="reward_fn"):
        stt_env.vector_env("omni4", 2, reward_fn=lambda *a: 0.0)
    venv = stt_env.vector_env("omni4", 2)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=True)


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_pickled_and_copied_envs_continue_identically(name):
    rng = np.random.default_rng(3)
    venv = stt_env.vector_env(name, 3, seed=1)
    venv.reset()
    env = stt_env.parallel_env(name)
    env.reset(seed=4)
    for _ in range(5):
        a = rng.uniform(-1, 1, size=(3, 4, 3))
        venv.step(a)
        env.step(dict(zip(env.possible_agents, a[0])))
    for clone in (pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)):
        a = rng.uniform(-1, 1, size=(3, 4, 3))
        o1, r1, *_ = clone.step(a)
        o2, r2, *_ = copy.deepcopy(venv).step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        acts = dict(zip(env.possible_agents, rng.uniform(-1, 1, size=(4, 3))))
        o1, r1, *_ = clone.step(acts)
        o2, r2, *_ = copy.deepcopy(env).step(acts)
        assert r1 == r2 and all(np.array_equal(o1[a], o2[a]) for a in o1)


def test_autoreset_off_waits_for_reset_envs_with_a_seed():
    venv = stt_env.vector_env("omni4", 2, autoreset=False, max_cycles=3)
    venv.reset(seed=0)
    for _ in range(3):
        obs, _, _, trunc, infos = venv.step(np.zeros((2, 4, 3)))
    assert trunc.all() and "final_obs" not in infos
    obs, infos = venv.reset_envs([1], [7])
    env = stt_env.parallel_env("omni4", max_cycles=3)
    o, _ = env.reset(seed=7)
    np.testing.assert_array_equal(obs[0], np.stack([o[a] for a in env.possible_agents]))
    assert infos["steps"].tolist() == [[0] * 4]


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic"])
def test_resetting_some_envs_leaves_the_others_and_the_last_step_as_they_were(name):
    """A step of all envs keeps its own arrays as the observation caches (tubes, box clearances)
    and the infos are views of its score: a later reset of env 1 must change neither env 0's
    and 2's observations and next steps nor the infos already returned."""
    opts = dict(autoreset=False, obs_tube=True, obs_obstacles=True)
    venv, ref = stt_env.vector_env(name, 3, **opts), stt_env.vector_env(name, 3, **opts)
    venv.reset(seed=5), ref.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(30):
        a = crowding_actions(venv, rng)
        obs, _, _, _, infos = venv.step(a)
        ref.step(a)
    kept = {k: v.copy() for k, v in infos.items()}
    venv.reset_envs([1], [9])
    assert all(np.array_equal(kept[k], infos[k]) for k in kept)
    after = venv.core.observe()
    np.testing.assert_array_equal(after[[0, 2]], obs[[0, 2]])
    a = crowding_actions(venv, rng)
    o1, r1, *_, i1 = venv.step(a)
    o2, r2, *_, i2 = ref.step(a)
    np.testing.assert_array_equal(o1[[0, 2]], o2[[0, 2]])
    np.testing.assert_array_equal(r1[[0, 2]], r2[[0, 2]])
    assert all(np.array_equal(i1[k][[0, 2]], i2[k][[0, 2]]) for k in i1)


def test_agent_vector_env_is_a_gymnasium_vector_env():
    venv = AgentVectorEnv(stt_env.vector_env("omni4", 3, max_cycles=4))
    assert isinstance(venv, gymnasium.vector.VectorEnv) and venv.num_envs == 12
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (12, venv.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    assert np.all(np.isfinite(venv.single_observation_space.low)) and np.all(
        np.isfinite(venv.single_observation_space.high)
    )
    for step in range(4):
        obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
        assert rew.shape == term.shape == trunc.shape == (12,) and infos["tube_margin"].shape == (
            12,
        )
    assert trunc.all() and infos["_final"].all() and infos["final_obs"].shape == obs.shape
    assert np.all(infos["steps"] == 4) and np.all(
        obs[:, venv.venv.core.layout["time"]] == 0.0
    )  # new episodes


def test_evaluate_on_the_vector_env_gives_the_single_env_records():
    for policy in ("stt", "go_to_goal"):
        one = stt_env.evaluate(policy, "omni4_dynamic", episodes=3, seed=4)
        many = stt_env.evaluate(policy, "omni4_dynamic", episodes=3, seed=4, num_envs=2)
        assert [r.to_dict() for r in one.records] == [r.to_dict() for r in many.records]
    with pytest.raises(ValueError, match="num_envs"):
        stt_env.evaluate("stt", "omni4", episodes=2, num_envs=2, workers=2)


def test_any_baseline_runs_on_the_vector_env_as_on_single_envs():
    from stt_env.baselines import PotentialField

    from stt_env.policy import PerEnvPolicy

    assert_batch_matches_singles(
        "omni4_dynamic",
        PerEnvPolicy(PotentialField),
        PotentialField,
        num_envs=2,
        seed=8,
        disturbance="none",
    )


def test_agent_vector_env_can_normalise_observations_to_unit_bounds():
    raw = AgentVectorEnv(stt_env.vector_env("drone4", 2, max_cycles=3))
    unit = AgentVectorEnv(stt_env.vector_env("drone4", 2, max_cycles=3), normalize=True)
    o_raw, _ = raw.reset(seed=1)
    o_unit, _ = unit.reset(seed=1)
    space = raw.single_observation_space
    assert np.all(unit.single_observation_space.low == -1) and np.all(
        unit.single_observation_space.high == 1
    )
    assert unit.observation_space.contains(o_unit)
    expected = 2 * (o_raw.astype(float) - space.low) / (space.high - space.low) - 1
    np.testing.assert_allclose(o_unit, expected, atol=1e-5)
    a = raw.action_space.sample()
    for _ in range(3):
        _, _, _, trunc, infos = unit.step(a)
    assert trunc.all() and np.abs(infos["final_obs"]).max() <= 1.0


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_reset_positions_are_each_generators_first_uniform_draw_in_its_start_box(name):
    """The seeding contract of a reset: env b's centres are ``Generator.uniform(lo, hi)`` of
    its own generator over the start boxes shrunk by the init margin, drawn first (the core
    uses numpy's formula for it: the numbers must stay numpy's)."""
    venv = stt_env.vector_env(name, 5, seed=0)
    venv.reset()
    core = venv.core
    rngs = [np.random.default_rng(100 + b) for b in range(5)]
    core.reset(np.array([4, 1]), [rngs[4], rngs[1]])
    lo, hi = core._starts(core.scenario)
    for b in (4, 1):
        expected = np.random.default_rng(100 + b).uniform(lo, hi)
        np.testing.assert_array_equal(core.positions[b], expected)
        assert not np.array_equal(core.positions[b], core.positions[0])


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_returned_arrays_are_not_changed_by_later_steps(name):
    """What a step returns (observations, rewards, flags, every info array, the final
    observations of an autoreset) and the caller's actions are the caller's: later steps and
    autoresets (the core reuses buffers within a step) change none of them."""
    venv = stt_env.vector_env(name, 8, seed=2, max_cycles=4)
    venv.reset()
    rng = np.random.default_rng(0)
    high = venv.single_action_space.high
    kept, copies = [], []
    for _ in range(9):  # two autoresets
        a = rng.uniform(-2 * high, 2 * high, size=(8, len(venv.possible_agents), high.size))
        a = a.astype(np.float32)
        out = (a, *venv.step(a))
        kept.append(out)
        copies.append(copy.deepcopy(out))
    assert any("final_obs" in out[5] for out in kept)
    for out, ref in zip(kept, copies):
        np.testing.assert_array_equal(out[0], ref[0])  # the actions: clipped into a buffer
        for got, want in zip(out[1:5], ref[1:5]):
            np.testing.assert_array_equal(got, want)
        assert out[5].keys() == ref[5].keys()
        for key in ref[5]:
            np.testing.assert_array_equal(out[5][key], ref[5][key])
    first, last = kept[0], kept[-1]
    for x in (*first[1:5], *first[5].values()):
        assert not any(np.shares_memory(x, y) for y in (*last[1:5], *last[5].values()))


def test_parallel_env_observations_and_infos_are_not_changed_by_later_steps():
    """parallel_env's per-agent observation arrays stay as returned after later steps."""
    env = stt_env.parallel_env("omni4", max_cycles=50)
    env.reset(seed=1)
    zero = {a: np.full(3, 0.3, np.float32) for a in env.possible_agents}
    obs, *_, infos = env.step(zero)
    ref = copy.deepcopy((obs, infos))
    for _ in range(5):
        env.step(zero)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(obs[agent], ref[0][agent])
        assert infos[agent] == ref[1][agent]


def test_a_core_steps_strided_actions_as_their_contiguous_copy():
    venv, twin = stt_env.vector_env("omni4", 3, seed=1), stt_env.vector_env("omni4", 3, seed=1)
    venv.reset(seed=1)
    twin.reset(seed=1)
    a = np.random.default_rng(0).uniform(-1, 1, size=(3, 4, 6))[..., ::2]  # a strided view
    venv.core.step(a)
    twin.core.step(np.ascontiguousarray(a))
    np.testing.assert_array_equal(venv.core.positions, twin.core.positions)
