"""Environment behaviour: determinism, input validation, episode structure, info semantics."""

from __future__ import annotations

import gc
import math
import tracemalloc

import numpy as np
import pytest
from env_fixtures import straight_tubes, tracking_actions

import stt_env
from stt_env.dynamics.contacts import contact_label
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, get_scenario
from stt_env.scoring import INFO_FIELDS

INFO_KEYS = set(INFO_FIELDS)


def label(env, info):
    """The readable contact label of one agent's info."""
    return contact_label(info["contact"], info["contact_with"], env.possible_agents)


def zeros(env):
    return {a: np.zeros(env.action_space(a).shape, np.float32) for a in env.agents}


def random_actions(env, rng):
    return {
        a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
        for a in env.agents
    }


def snapshot(env):
    return (
        env.state().copy(),
        env.t,
        list(env.agents),
        int(env.core.steps[0]),
        str(env.np_random.bit_generator.state),
    )


# -- determinism ----------------------------------------------------------------------
@pytest.mark.parametrize("name,model", [("omni4_dynamic", "random"), ("drone4", "sinusoidal")])
def test_same_seed_same_200_steps(name, model):
    runs = []
    for _ in range(2):
        env = stt_env.parallel_env(name, disturbance=model)
        obs, _ = env.reset(seed=42)
        rng = np.random.default_rng(7)
        trace = [obs]
        for _ in range(200):
            obs, rew, term, trunc, info = env.step(random_actions(env, rng))
            trace.append((obs, rew, info))
        runs.append(trace)
    first_a, first_b = runs[0][0], runs[1][0]
    for k in first_a:
        np.testing.assert_array_equal(first_a[k], first_b[k])
    for (oa, ra, ia), (ob, rb, ib) in zip(runs[0][1:], runs[1][1:]):
        assert ra == rb and ia == ib
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    env = stt_env.parallel_env(name, disturbance=model)
    obs, _ = env.reset(seed=43)
    assert not np.array_equal(obs[env.possible_agents[0]], runs[0][0][env.possible_agents[0]])


def test_reset_without_seed_continues_generator():
    env = stt_env.parallel_env("omni4")
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset()
    assert not np.array_equal(o1["R1"], o2["R1"])
    o3, _ = env.reset(seed=1)
    np.testing.assert_array_equal(o1["R1"], o3["R1"])


# -- bad input --------------------------------------------------------------------------
def test_step_before_reset_and_after_end():
    env = stt_env.parallel_env("omni4", max_cycles=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({})
    with pytest.raises(RuntimeError, match="before reset"):
        env.state()
    env.reset(seed=0)
    env.step(zeros(env))
    _, _, _, trunc, _ = env.step(zeros(env))
    assert all(trunc.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step({a: np.zeros(3) for a in env.possible_agents})


@pytest.mark.parametrize(
    "mutate,error,match",
    [
        (lambda acts: acts.pop("R2"), KeyError, "R2"),
        (lambda acts: acts.__setitem__("R9", np.zeros(3)), KeyError, "R9"),
        (
            lambda acts: acts.__setitem__("R3", np.array([0.0, np.nan, 0.0])),
            ValueError,
            "R3.*not finite",
        ),
        (
            lambda acts: acts.__setitem__("R1", np.array([np.inf, 0.0, 0.0])),
            ValueError,
            "R1.*not finite",
        ),
        (lambda acts: acts.__setitem__("R4", np.zeros(2)), ValueError, r"R4.*shape \(2,\)"),
        (lambda acts: acts.__setitem__("R4", np.zeros((1, 3))), ValueError, r"R4.*shape \(1, 3\)"),
        (lambda acts: acts.__setitem__("R2", "fast"), ValueError, "R2"),
        (lambda acts: acts.__setitem__("R2", "123"), ValueError, "R2.*real"),
        (lambda acts: acts.__setitem__("R2", np.array([1 + 2j, 0, 0])), ValueError, "R2.*real"),
        (
            lambda acts: acts.__setitem__("R1", np.array([True, False, True])),
            ValueError,
            "R1.*real",
        ),
        (lambda acts: acts.__setitem__("R1", [0.0, None, 1.0]), ValueError, "R1.*real"),
    ],
)
def test_rejected_step_changes_no_state(mutate, error, match):
    env = stt_env.parallel_env("omni4_dynamic")
    twin = stt_env.parallel_env("omni4_dynamic")
    env.reset(seed=5)
    twin.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        acts = random_actions(env, rng)
        env.step(acts)
        twin.step(acts)
    before = snapshot(env)
    bad = {k: v.copy() for k, v in random_actions(env, np.random.default_rng(1)).items()}
    mutate(bad)
    with pytest.raises(error, match=match):
        env.step(bad)
    after = snapshot(env)
    np.testing.assert_array_equal(before[0], after[0])
    assert before[1:] == after[1:]
    # and the next accepted step is exactly what an untouched twin does (rng not consumed)
    acts = random_actions(env, rng)
    o1, r1, _, _, i1 = env.step(acts)
    o2, r2, _, _, i2 = twin.step(acts)
    assert r1 == r2 and i1 == i2
    np.testing.assert_array_equal(o1["R1"], o2["R1"])


def test_actions_must_be_a_mapping():
    env = stt_env.parallel_env("omni4")
    env.reset(seed=0)
    with pytest.raises(TypeError, match="dict"):
        env.step([np.zeros(3)] * 4)


def test_out_of_range_actions_are_clipped():
    env, twin = stt_env.parallel_env("drone4"), stt_env.parallel_env("drone4")
    env.reset(seed=2)
    twin.reset(seed=2)
    big = {a: np.array([100.0, -100.0, 7.0], np.float32) for a in env.agents}
    clipped = {a: np.array([5.0, -5.0, 5.0], np.float32) for a in env.agents}
    o1, r1, _, _, i1 = env.step(big)
    o2, r2, _, _, i2 = twin.step(clipped)
    np.testing.assert_array_equal(o1["D1"], o2["D1"])
    assert r1 == r2 and i1 == i2
    assert i1["D1"]["effort"] == pytest.approx(75.0 * env.dt)


@pytest.mark.parametrize(
    "kwargs,error,match",
    [
        ({"speed": 3}, TypeError, "speed"),
        ({"render_mode": "ansi"}, ValueError, "ansi"),
        ({"disturbance": "gaussian"}, ValueError, "gaussian"),
        ({"disturbance": 0.0}, ValueError, r"get_scenario\(name, disturbance=0.0\)"),
        ({"max_cycles": 0}, ValueError, "max_cycles"),
        ({"stay_time": -1.0}, ValueError, "stay_time"),
        ({"tubes": {"R1": None}}, TypeError, "TubeSet"),
        ({"reward_fn": 3}, TypeError, "reward_fn"),
        ({"substeps": 0}, ValueError, "substeps"),
        ({"init_margin": 1.0}, ValueError, "init_margin"),
    ],
)
def test_bad_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        stt_env.parallel_env("omni4", **kwargs)


def test_tubes_must_cover_agents_and_match_scenario():
    sc = get_scenario("omni4")
    tubes = straight_tubes(get_scenario("drone4"))
    with pytest.raises(KeyError, match="R1"):
        stt_env.parallel_env(sc, tubes=tubes)
    with pytest.raises(KeyError, match="unknown scenario"):
        stt_env.parallel_env("omni5")
    with pytest.raises(KeyError, match="R7"):
        stt_env.parallel_env("omni4").observation_space("R7")


# -- episode ----------------------------------------------------------------------------
def test_episode_runs_to_horizon_and_summarises():
    env = stt_env.parallel_env("omni4", disturbance="none")
    obs, infos = env.reset(seed=0)
    assert set(infos) == set(env.possible_agents) and all(
        INFO_KEYS <= set(i) for i in infos.values()
    )
    assert env.max_cycles == round(env.scenario.horizon / env.scenario.dt) == 500
    steps = 0
    while env.agents:
        obs, rew, term, trunc, info = env.step(zeros(env))
        steps += 1
        assert set(rew) == set(term) == set(trunc) == set(info) == set(env.possible_agents)
        assert not any(trunc.values())  # the task's end at t_c is a termination
        assert all(v == (steps == 500) for v in term.values())
        assert set(info["R1"]) == INFO_KEYS and info["R1"]["steps"] == steps
        if steps < 500:
            assert len(env.agents) == 4
    assert steps == 500 and env.t == pytest.approx(10.0)
    for agent in env.possible_agents:
        ep = info[agent]
        assert ep["steps"] == 500 and ep["tras_satisfied"] is False and ep["reached"] is False
        assert ep["reach_time"] == math.inf


def test_stay_time_extends_the_episode():
    env = stt_env.parallel_env("omni4", stay_time=1.0)
    assert env.max_cycles == 550
    env.reset(seed=0)
    assert env.observation_space("R1").high[env.observation_layout()["time"]][0] == pytest.approx(
        1.1
    )


def test_initial_positions_strictly_inside_start_boxes():
    env = stt_env.parallel_env("omni4", init_margin=0.1)
    for seed in range(20):
        env.reset(seed=seed)
        for j, a in enumerate(env.scenario.agents):
            p = env.positions[j]
            inner = Box(
                tuple(a.start.lo_array + 0.1 * a.start.half_size),
                tuple(a.start.hi_array - 0.1 * a.start.half_size),
            )
            assert inner.contains(p)
        assert np.all(env.headings == 0.0)
    env = stt_env.parallel_env("omni4", heading_noise=0.3)
    env.reset(seed=1)
    assert np.all(np.abs(env.headings) <= 0.3) and np.any(env.headings != 0)


def test_tracking_rollout_stays_in_tube_and_satisfies_tras():
    """A nominal proportional tracker in a clear straight tube: in tube every step, T-RAS met."""
    arena = Box((0.0, 0.0), (4.0, 4.0))
    sc = Scenario(
        "lane",
        "omni",
        arena,
        horizon=4.0,
        dt=0.02,
        agents=(AgentSpec("a", Box((0.2, 0.2), (0.8, 0.8)), Box((3.0, 3.0), (3.8, 3.8))),),
        agent_radius=0.1,
        disturbance=0.0,
    )
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc, half_width=0.35))
    obs, infos = env.reset(seed=0)
    assert infos["a"]["in_tube"]
    while env.agents:
        obs, rew, _, _, info = env.step(tracking_actions(env, obs))
        assert info["a"]["in_tube"] and info["a"]["cost"] == 0.0
    ep = info["a"]
    assert (
        ep["tras_satisfied"]
        and ep["reached"]
        and ep["tube_violations"] == 0
        and ep["collisions"] == 0
    )
    assert 0 < ep["reach_time"] <= 4.0


# -- info semantics ---------------------------------------------------------------------
def test_tube_margin_matches_the_tube_object():
    env = stt_env.parallel_env("drone4", obs_tube=True)
    obs, _ = env.reset(seed=4)
    lay = env.observation_layout()
    rng = np.random.default_rng(3)
    for _ in range(30):
        obs, _, _, _, info = env.step(random_actions(env, rng))
    for j, agent in enumerate(env.possible_agents):
        lo, hi = env.tubes[agent].bounds(env.t)
        p = env.positions[j]
        margin = min(np.min(p - lo), np.min(hi - p))
        assert info[agent]["tube_margin"] == pytest.approx(margin, abs=1e-9)
        assert info[agent]["in_tube"] == (margin > 0) == (not info[agent]["tube_violation"])
        np.testing.assert_allclose(obs[agent][lay["tube_lower"]], lo, atol=1e-5)
        np.testing.assert_allclose(obs[agent][lay["tube_upper"]], hi, atol=1e-5)
        i = info[agent]
        assert i["cost"] == max(i["cost_collision"], i["cost_unsafe"], i["cost_tube"])
        assert i["cost_tube"] == (0.0 if i["in_tube"] else 1.0)


def test_observation_fields_are_the_physical_quantities():
    env = stt_env.parallel_env("omni4_dynamic")
    obs, _ = env.reset(seed=9)
    rng = np.random.default_rng(9)
    for _ in range(25):
        obs, *_ = env.step(random_actions(env, rng))
    lay = env.observation_layout("R2")
    o = obs["R2"]
    pos, vel = env.positions, env.velocities
    np.testing.assert_allclose(o[lay["position"]], pos[1], atol=1e-5)
    np.testing.assert_allclose(
        o[lay["heading"]], [np.sin(env.headings[1]), np.cos(env.headings[1])], atol=1e-6
    )
    np.testing.assert_allclose(o[lay["velocity"]], vel[1], atol=1e-5)
    np.testing.assert_allclose(
        o[lay["target_center"]], env.scenario.agents[1].target.center, atol=1e-6
    )
    np.testing.assert_allclose(
        o[lay["target_half_size"]], env.scenario.agents[1].target.half_size, atol=1e-6
    )
    assert o[lay["time"]][0] == pytest.approx(env.t / 10.0)
    np.testing.assert_allclose(
        o[lay["others_rel_pos"]], (pos[[0, 2, 3]] - pos[1]).ravel(), atol=1e-5
    )
    np.testing.assert_allclose(
        o[lay["others_rel_vel"]], (vel[[0, 2, 3]] - vel[1]).ravel(), atol=1e-5
    )
    r = env.scenario.agent_radius
    for k, ob in enumerate(env.scenario.obstacles):
        expect = ob.box_at(env.t).euclidean_distance(pos[1]) - r
        assert o[lay["obstacle_clearance"]][k] == pytest.approx(expect, abs=1e-5)


def push(env, agent_dir, steps):
    """Drive agents with constant world-frame velocities (headings stay 0)."""
    for _ in range(steps):
        out = env.step(
            {a: np.array([*agent_dir.get(a, (0.0, 0.0)), 0.0], np.float32) for a in env.agents}
        )
    return out


def one_agent_box_scenario():
    arena = Box((0.0, 0.0), (4.0, 2.0))
    return Scenario(
        "poke",
        "omni",
        arena,
        horizon=4.0,
        dt=0.02,
        agents=(
            AgentSpec("a", Box((0.2, 0.2), (0.6, 0.6)), Box((3.2, 1.2), (3.8, 1.8))),
            AgentSpec("b", Box((0.2, 1.2), (0.6, 1.6)), Box((3.2, 0.2), (3.8, 0.6))),
        ),
        obstacles=(Obstacle(Box((2.0, 0.0), (2.5, 0.8))),),
        agent_radius=0.1,
        disturbance=0.0,
    )


def test_collision_labels_wall_obstacle_agent():
    sc = one_agent_box_scenario()
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc))
    env.reset(seed=0)
    *_, info = push(env, {"a": (-2.0, 0.0)}, 30)  # into the left wall
    assert label(env, info["a"]) == "wall" and not info["a"]["unsafe"] and info["a"]["cost"] == 1.0
    assert env.positions[0, 0] >= 0.1 - 1e-6
    *_, info = push(env, {"a": (2.0, 0.0)}, 60)  # into the box
    assert label(env, info["a"]) == "obstacle:0" and info["a"]["unsafe"]
    assert info["a"]["cost_unsafe"] == 1.0
    assert env.positions[0, 0] <= 2.0 - 0.1 + 5e-3
    ep_env = stt_env.parallel_env(sc, tubes=straight_tubes(sc), max_cycles=50)
    ep_env.reset(seed=0)
    for _ in range(50):  # into each other
        d = ep_env.positions[1] - ep_env.positions[0]
        d = 2.0 * d / np.linalg.norm(d)
        *_, info = push(ep_env, {"a": tuple(d), "b": tuple(-d)}, 1)
        assert info["a"]["min_separation"] > -5e-3
    assert label(env, info["a"]) == "b" and label(env, info["b"]) == "a"
    assert info["a"]["agent_collisions"] > 0 and not info["a"]["tras_satisfied"]


def test_reach_time_is_first_entry():
    sc = one_agent_box_scenario()
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc), max_cycles=400)
    env.reset(seed=0)
    first = None
    for _ in range(150):  # b flies right along y ~ 1.4, then down into its target
        *_, info = push(env, {"b": (2.0, 0.0)}, 1)
        if env.positions[1, 0] > 3.3:
            break
    for _ in range(100):
        *_, info = push(env, {"b": (0.0, -2.0)}, 1)
        if info["b"]["in_target"] and first is None:
            first = info["b"]["t"]
    assert info["b"]["reached"] and info["b"]["reach_time"] == pytest.approx(first)
    *_, info = push(env, {"b": (0.0, 2.0)}, 30)  # leave again: reach_time stays
    assert (
        not info["b"]["in_target"]
        and info["b"]["reached"]
        and info["b"]["reach_time"] == pytest.approx(first)
    )


def test_shaped_reward_and_reward_fn():
    sc = one_agent_box_scenario()
    assert (
        stt_env.parallel_env(sc, tubes=straight_tubes(sc)).options.reward == "dense"
    )  # the default
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc), reward="shaped")
    env.reset(seed=0)
    start = env.positions[0].copy()
    _, rew, *_ = env.step(
        {"a": np.array([1.0, 1.0, 0.0], np.float32), "b": np.zeros(3, np.float32)}
    )
    centre = sc.agents[0].target.center
    expect = np.linalg.norm(start - centre) - np.linalg.norm(env.positions[0] - centre)
    assert rew["a"] == pytest.approx(expect) and rew["b"] == pytest.approx(0.0)
    seen = []

    def reward_fn(e, agent, info):
        seen.append((agent, info["t"]))
        return -info["cost"] - 0.5

    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc), reward_fn=reward_fn)
    env.reset(seed=0)
    _, rew, *_ = env.step(zeros(env))
    assert rew == {"a": -0.5, "b": -0.5} and seen == [("a", 0.02), ("b", 0.02)]


def test_nominal_system_is_exact_and_disturbance_is_bounded():
    sc = get_scenario("omni4", disturbance=0.0)
    env = stt_env.parallel_env(sc, tubes=stt_env.reference_tubes(get_scenario("omni4")))
    env.reset(seed=0)
    p0 = env.positions
    for _ in range(20):
        env.step(zeros(env))
    np.testing.assert_array_equal(env.positions, p0)
    env = stt_env.parallel_env("omni4", disturbance="random")  # bound 0.05 m/s
    env.reset(seed=0)
    for _ in range(50):
        p = env.positions
        env.step(zeros(env))
        assert np.all(np.abs(env.positions - p) <= 0.05 * env.dt + 1e-12)
    assert np.any(env.positions != p0)


def test_no_memory_growth_over_1000_resets():
    env = stt_env.parallel_env("omni4_dynamic")
    for _ in range(20):
        env.reset()
        env.step(zeros(env))
    gc.collect()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    for _ in range(1000):
        env.reset()
    env.step(zeros(env))
    gc.collect()  # each reset drops a pymunk Space, which is cyclic garbage until collected
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert grown < 200_000, f"memory grew by {grown} bytes over 1000 resets"


def test_active_window_switches_unsafe_and_clearance():
    """A box that turns unsafe at t = 0.1 s where an agent stands: safe before, unsafe after."""
    arena = Box((0.0, 0.0), (4.0, 4.0))
    sc = Scenario(
        "window",
        "omni",
        arena,
        horizon=2.0,
        dt=0.02,
        agents=(AgentSpec("a", Box((1.0, 1.0), (1.4, 1.4)), Box((3.0, 3.0), (3.6, 3.6))),),
        obstacles=(Obstacle(Box((0.9, 0.9), (1.6, 1.6)), active=(0.1, math.inf)),),
        agent_radius=0.1,
        disturbance=0.0,
    )
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc))
    obs, info = env.reset(seed=0)
    k = env.observation_layout()["obstacle_clearance"]
    assert not info["a"]["unsafe"] and obs["a"][k][0] == pytest.approx(np.hypot(4.0, 4.0))
    seen = []
    for step in range(8):
        obs, _, _, _, info = env.step(zeros(env))
        seen.append((round(info["a"]["t"], 2), info["a"]["unsafe"], label(env, info["a"])))
    assert all(not u for t, u, _ in seen if t < 0.1)
    # physics and info judge the same time, the end of the step: the box appears around the
    # robot in the step ending at t = 0.1 s and pushes it out at once
    assert seen[4] == (0.1, True, "obstacle:0") and seen[5] == (0.12, False, None)
    assert env.positions[0].min() <= 0.9 - 0.1 + 1e-9 or env.positions[0].max() >= 1.6 + 0.1 - 1e-9
    assert obs["a"][k][0] == pytest.approx(
        sc.obstacles[0].box.euclidean_distance(env.positions[0]) - 0.1, abs=1e-6
    )


@pytest.mark.parametrize("dynamics", ["omni", "drone"])
def test_random_play_stays_physical_and_in_spaces(dynamics):
    """Random actions in a crowded random task: observations in their space, no overlaps."""
    from stt_env.scenarios import random_scenario

    sc = random_scenario(6, 4, seed=3, dynamics=dynamics)
    env = stt_env.parallel_env(sc, tubes=straight_tubes(sc), max_cycles=300)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    r = sc.agent_radius
    free_lo, free_hi = sc.arena.lo_array + r, sc.arena.hi_array - r
    worst_pair = worst_box = 0.0
    touched = set()
    centre = sc.arena.center
    while env.agents:
        acts = random_actions(env, rng)
        for j, a in enumerate(env.agents):  # crowd everyone towards the arena centre
            u = 3.0 * (centre - env.positions[j])
            if dynamics == "omni":
                c, s = np.cos(env.headings[j]), np.sin(env.headings[j])
                u = np.array([c * u[0] + s * u[1], -s * u[0] + c * u[1]])
            acts[a][: len(u)] += u.astype(np.float32)
        obs, rew, _, _, info = env.step(acts)
        touched.update(label(env, i) for i in info.values() if i["contact"])
        for a in env.possible_agents:
            assert env.observation_space(a).contains(obs[a])
            assert math.isfinite(rew[a])
        p = env.positions
        assert np.all(p >= free_lo - 1e-9) and np.all(p <= free_hi + 1e-9)
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 9
        worst_pair = max(worst_pair, 2 * r - d.min())
        for ob in sc.obstacles:
            worst_box = max(worst_box, r - ob.box.euclidean_distance(p).min())
    assert worst_pair < 1e-6 and worst_box < 1e-6  # contacts end every overlap
    assert set(sc.agent_names) & touched, (
        f"agents should crowd into each other, touched only {touched}"
    )


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_every_info_value_is_a_number_or_a_bool_with_the_same_keys_every_step(name):
    """The contract RL libraries rely on (TorchRL infers specs from every value)."""
    env = stt_env.parallel_env(name, max_cycles=30)
    _, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = [infos]
    while env.agents:
        *_, infos = env.step(random_actions(env, rng))
        seen.append(infos)
    for infos in seen:
        for agent, info in infos.items():
            assert list(info) == list(INFO_FIELDS), agent
            for key, value in info.items():
                assert type(value) in (int, float, bool), (key, type(value))
            assert info["reach_time"] == math.inf or info["reached"]
    assert "episode" not in INFO_FIELDS  # reserved by Gymnasium's RecordEpisodeStatistics and SB3


def test_an_obstacle_speed_that_overflows_float32_bounds_is_refused():
    sc = get_scenario("omni4")
    with pytest.raises(
        ValueError, match="velocity.*overflows float32"
    ):  # refused by the scenario now
        Scenario(
            sc.name,
            sc.dynamics,
            sc.arena,
            sc.horizon,
            sc.dt,
            sc.agents,
            (Obstacle(Box((1.0, 1.0), (1.5, 1.5)), velocity=(1e300, 0.0), active=(20.0, 30.0)),),
            agent_radius=sc.agent_radius,
        )


def test_obstacle_observation_gives_the_nearest_point_and_velocity():
    env = stt_env.parallel_env("omni4_dynamic", obs_obstacles=True)
    obs, _ = env.reset(seed=1)
    lay = env.observation_layout()
    rng = np.random.default_rng(0)
    sc = env.scenario
    for _ in range(60):
        obs, *_ = env.step(random_actions(env, rng))
        for j, agent in enumerate(env.possible_agents):
            vec = obs[agent][lay["obstacle_vector"]].reshape(len(sc.obstacles), 2)
            vel = obs[agent][lay["obstacle_velocity"]].reshape(len(sc.obstacles), 2)
            p = env.positions[j]
            for k, ob in enumerate(sc.obstacles):
                if ob.is_active(env.t):
                    box = ob.box_at(env.t)
                    np.testing.assert_allclose(vec[k], np.clip(p, box.lo, box.hi) - p, atol=1e-5)
                    np.testing.assert_allclose(vel[k], ob.velocity, atol=1e-6)
                else:
                    assert not vec[k].any() and not vel[k].any()
            assert env.observation_space(agent).contains(obs[agent])


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_reward_options_dense_is_scale_balanced_and_sparse_is_the_task(name):
    from stt_env.controller import STTController

    totals = {}
    for reward in ("dense", "sparse"):
        for policy in ("stt", "random"):
            env = stt_env.parallel_env(name, reward=reward)
            obs, _ = env.reset(seed=3)
            d0 = {
                a: np.linalg.norm(env.positions[j] - env.scenario.agents[j].target.center)
                for j, a in enumerate(env.possible_agents)
            }
            ctl = STTController()
            ctl.reset(env)
            rng = np.random.default_rng(0)
            total = dict.fromkeys(env.possible_agents, 0.0)
            while env.agents:
                acts = ctl.act(obs) if policy == "stt" else random_actions(env, rng)
                obs, rew, term, _, info = env.step(acts)
                for a, r in rew.items():
                    total[a] += r
                    if reward == "sparse":
                        assert r == (1.0 if term[a] and info[a]["tras_satisfied"] else 0.0)
            totals[reward, policy] = total
    for a, total in totals["dense", "stt"].items():
        assert 1.5 < total <= 2.0 + 1e-9, (a, total)  # progress ~ +1, target bonus +1, no penalty
    diag = float(np.linalg.norm(env.scenario.arena.size))
    for a, total in totals["dense", "random"].items():
        # progress sums to 1 - d_end / d0 >= 1 - diag / d0; each of the three penalties to [-1, 0]
        assert 1.0 - diag / d0[a] - 3.0 - 1e-9 <= total < 1.0, (a, total)
    assert all(v == 1.0 for v in totals["sparse", "stt"].values())
    assert all(v == 0.0 for v in totals["sparse", "random"].values())
    with pytest.raises(ValueError, match="reward"):
        stt_env.parallel_env(name, reward="dense2")
