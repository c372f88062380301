"""Baselines: registry, action bounds, the properties each law is built for."""

from __future__ import annotations

import numpy as np
import pytest
from fake_env import FakeEnv, fake_env
from scipy.optimize import minimize
from stt_env.baselines import (
    CBFSafetyFilter,
    GoToGoal,
    PotentialField,
    RandomPolicy,
    project_halfspaces,
)

from stt_env import baselines
from stt_env.evaluation import evaluate
from stt_env.policy import Policy

REACTIVE = [GoToGoal, PotentialField, CBFSafetyFilter]


def test_registry_lists_every_baseline_and_stt():
    assert {"random", "go_to_goal", "potential_field", "cbf", "stt"} <= set(baselines.POLICIES)
    for name in ("random", "go_to_goal", "potential_field", "cbf"):
        assert isinstance(baselines.make_policy(name), Policy)
    with pytest.raises(KeyError, match="known policies"):
        baselines.make_policy("nope")


@pytest.mark.parametrize("scenario", ["omni4", "drone4"])
@pytest.mark.parametrize("cls", REACTIVE + [RandomPolicy])
def test_actions_are_float32_and_within_bounds(cls, scenario):
    env = FakeEnv(scenario)
    obs, _ = env.reset(seed=3)
    policy = cls()
    policy.reset(env)
    space = env.action_space("x")
    for _ in range(25):
        actions = policy.act(obs)
        assert set(actions) == set(obs)
        for a in actions.values():
            assert a.dtype == np.float32 and a.shape == space.shape
            assert np.all(a >= space.low - 1e-6) and np.all(a <= space.high + 1e-6)
        obs, *_ = env.step(actions)


def _world_velocity(env, agent, action):
    th = env.theta[env.possible_agents.index(agent)]
    c, s = np.cos(th), np.sin(th)
    return np.array([c * action[0] - s * action[1], s * action[0] + c * action[1]])


def test_go_to_goal_heads_for_the_target_at_any_heading_and_is_paced():
    env = FakeEnv("omni4")
    obs, _ = env.reset(seed=0)
    policy = GoToGoal(gain=1.0)
    policy.reset(env)
    actions = policy.act(obs)
    for j, agent in enumerate(env.possible_agents):
        v = _world_velocity(env, agent, actions[agent])
        error = env.scenario.agents[j].target.center - env.pos[j]
        cos = v @ error / np.linalg.norm(v) / np.linalg.norm(error)
        assert cos > 1 - 1e-6  # straight at the centre
        # paced: remaining distance / remaining time (below the speed limit on omni4 at t = 0)
        assert np.linalg.norm(v) == pytest.approx(
            np.linalg.norm(error) / env.scenario.horizon, rel=1e-5
        )


def test_drone_go_to_goal_accelerates_towards_the_target():
    env = FakeEnv("drone4")
    obs, _ = env.reset(seed=0)
    policy = GoToGoal()
    policy.reset(env)
    actions = policy.act(obs)
    for j, agent in enumerate(env.possible_agents):
        error = env.scenario.agents[j].target.center - env.pos[j]
        assert actions[agent] @ error > 0


def test_potential_field_pushes_away_from_a_near_obstacle():
    env = FakeEnv("omni4")
    obs, _ = env.reset(seed=0)
    pf, gg = PotentialField(), GoToGoal()
    pf.reset(env)
    gg.reset(env)
    # put R4 just left of the unsafe box [1, 2.5] x [1, 2], heading 0
    j = env.possible_agents.index("R4")
    env.pos[j] = [0.75, 1.5]
    env.theta[j] = 0.0
    obs = env._obs()
    assert pf.act(obs)["R4"][0] < gg.act(obs)["R4"][0]


def test_random_policy_is_reseeded_on_reset():
    env = FakeEnv("omni4")
    obs, _ = env.reset(seed=0)
    p = RandomPolicy(seed=7)
    p.reset(env)
    first = p.act(obs)
    p.reset(env)
    again = p.act(obs)
    assert all(np.array_equal(first[a], again[a]) for a in first)
    with pytest.raises(ValueError, match="seed"):
        RandomPolicy(seed=-1)
    with pytest.raises(RuntimeError, match="before reset"):
        RandomPolicy(1).act(obs)


@pytest.mark.parametrize(
    "bad", [dict(gain=0.0), dict(min_time=-1.0), dict(velocity_gain=float("nan"))]
)
def test_bad_parameters_raise(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        GoToGoal(**bad)


def test_hildreth_projection_matches_a_generic_qp_solver():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, m = rng.integers(2, 4), rng.integers(1, 7)
        a = rng.normal(size=(m, n))
        feasible = rng.normal(size=n)
        b = a @ feasible - rng.uniform(0, 1, m)
        v_nom = rng.normal(size=n) * 3
        v, converged = project_halfspaces(v_nom, a, b, sweeps=5000, tol=1e-13)
        assert converged and np.all(a @ v >= b - 1e-7)
        ref = minimize(
            lambda x: np.sum((x - v_nom) ** 2),
            feasible,
            jac=lambda x: 2 * (x - v_nom),
            constraints=[{"type": "ineq", "fun": lambda x: a @ x - b, "jac": lambda x: a}],
            method="SLSQP",
            options={"ftol": 1e-12, "maxiter": 500},
        )
        assert np.sum((v - v_nom) ** 2) <= ref.fun + 1e-6


def test_cbf_filter_keeps_omni4_safe_where_go_to_goal_is_not():
    cbf = evaluate("cbf", "omni4", episodes=1, env_fn=fake_env)
    ggl = evaluate("go_to_goal", "omni4", episodes=1, env_fn=fake_env)
    assert cbf.records[0].unsafe_steps == 0 and cbf.records[0].collisions == 0
    assert ggl.records[0].unsafe_steps > 0


@pytest.mark.parametrize("scenario", ["omni4", "drone4"])
def test_baselines_act_within_the_real_env_action_space(scenario):
    import stt_env

    env = stt_env.parallel_env(scenario)
    obs, _ = env.reset(seed=1)
    policies = [cls() for cls in REACTIVE] + [RandomPolicy(0)]
    for p in policies:
        p.reset(env)
    for k in range(20):
        for p in policies:
            for agent, a in p.act(obs).items():
                assert env.action_space(agent).contains(a), (p, agent, a)
        obs, *_ = env.step(policies[k % len(policies)].act(obs))


def test_cbf_filter_is_safe_in_the_real_env_on_the_moving_obstacle_task():
    res = evaluate("cbf", "omni4_dynamic", episodes=1, seed=2)
    assert res.records[0].unsafe_steps == 0 and res.records[0].collisions == 0
