"""Tests of the closed-form STT controller.

Unit tests integrate the paper's dynamics directly in numpy (omni: xdot = R(theta) v + w,
drone: double integrator) behind a small fake env exposing the shared interface; the
end-to-end tests at the bottom run the real environment when it is importable.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.spaces import Box as GymBox

import stt_env
from stt_env.controller import DEFAULT_GAINS, STTController
from stt_env.policy import Policy
from stt_env.scenarios import get_scenario
from stt_env.tubes import Tube, TubeSet


# -- a minimal stand-in for the environment -------------------------------------------------
class _Env:
    """scenario, tubes, observation_layout, action_space: what STTController.reset reads."""

    def __init__(self, scenario, tubes):
        self.scenario, self.tubes = scenario, tubes
        d = scenario.dim
        self.omni = scenario.dynamics == "omni"
        fields = [
            ("position", d),
            ("heading" if self.omni else "velocity", 2 if self.omni else d),
            ("time", 1),
        ]
        self.layout, start = {}, 0
        for name, size in fields:
            self.layout[name] = slice(start, start + size)
            start += size
        self.size = start
        high = np.array([2.0, 2.0, math.pi] if self.omni else [5.0] * 3, np.float32)
        self.space = GymBox(-high, high, dtype=np.float32)

    def observation_layout(self, agent):
        return dict(self.layout)

    def action_space(self, agent):
        return self.space

    def observe(self, x, second, t):
        out = {}
        for j, name in enumerate(self.scenario.agent_names):
            o = np.zeros(self.size, np.float32)
            o[self.layout["position"]] = x[j]
            o[self.layout["heading" if self.omni else "velocity"]] = (
                [math.sin(second[j]), math.cos(second[j])] if self.omni else second[j]
            )
            o[self.layout["time"]] = t / self.scenario.horizon
            out[name] = o
        return out


def smooth_tubes(scenario, narrow=0.05):
    """Degree-4 tubes from each start box to its target box, half-width down to ``narrow`` m.

    Centre: smoothstep from start centre to target centre; half-width in Bernstein form
    [h0, narrow, narrow, narrow, h1], so the tube is 0.1 m wide or so mid-way.
    """
    step = np.array([0.0, 0.0, 0.5, 1.0, 1.0])  # 3s^2 - 2s^3 elevated to degree 4
    tubes = {}
    for a in scenario.agents:
        A, B = a.start.center, a.target.center
        centre = A[:, None] + (B - A)[:, None] * step[None, :]
        half = np.stack(
            [
                np.array([h0, narrow, narrow, narrow, h1])
                for h0, h1 in zip(a.start.half_size, a.target.half_size)
            ]
        )
        tubes[a.name] = Tube(centre - half, centre + half, scenario.horizon)
    return TubeSet(tubes, scenario.digest())


def rollout(scenario, tubes, controller, seed=0, disturbance=None, start=None, steps=None):
    """Integrate the nominal model plus a uniform disturbance; return the worst normalised margin.

    The margin of one agent and dimension is min(x - lo, hi - x) / (hi - lo), > 0 inside.
    """
    env = _Env(scenario, tubes)
    controller.reset(env)
    rng = np.random.default_rng(seed)
    m, d, dt = len(scenario.agents), scenario.dim, scenario.dt
    lo, hi = tubes.bounds(0.0)
    x = lo + (hi - lo) * (rng.uniform(0.15, 0.85, size=lo.shape) if start is None else start)
    second = rng.uniform(-math.pi, math.pi, m) if env.omni else np.zeros((m, d))
    bound = scenario.disturbance if disturbance is None else disturbance
    worst = np.inf
    actions = []
    for k in range(scenario.horizon_steps if steps is None else steps):
        t = k * dt
        act = controller.act(env.observe(x, second, t))
        a = np.stack([act[n] for n in scenario.agent_names]).astype(float)
        actions.append(a)
        if env.omni:
            w = rng.uniform(-bound, bound, size=(m, 3))
            c, s = np.cos(second), np.sin(second)
            x = x + dt * (
                np.stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]], 1) + w[:, :2]
            )
            second = second + dt * (a[:, 2] + w[:, 2])
        else:
            w = rng.uniform(-bound, bound, size=(2, m, d))
            x, second = x + dt * (second + w[0]), second + dt * (a + w[1])
        lo, hi = tubes.bounds(min(t + dt, scenario.horizon))
        worst = min(worst, float(np.min(np.minimum(x - lo, hi - x) / (hi - lo))))
    return worst, np.array(actions), x


# -- properties ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["omni4", "drone4"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_agents_stay_in_tight_tubes_under_disturbance(name, seed):
    sc = get_scenario(name)
    tubes = smooth_tubes(sc)
    assert (
        min(float(np.min(t.width(np.linspace(0, sc.horizon, 201)))) for t in tubes.values()) < 0.15
    )
    ctl = STTController()
    worst, actions, x = rollout(sc, tubes, ctl, seed=seed)
    assert worst > 0.0, f"left the tube (normalised margin {worst:.3g})"
    assert actions.dtype == np.float64 and np.all(np.isfinite(actions))
    high = np.array([2.0, 2.0, math.pi] if name == "omni4" else [5.0] * 3)
    assert np.all(np.abs(actions) <= high + 1e-6)
    for j, a in enumerate(sc.agents):  # the tube ends in the target box: so does the agent
        assert a.target.contains(x[j]), (a.name, x[j], a.target)


def test_omni_heading_stays_in_its_tube_from_any_start():
    sc = get_scenario("omni4")
    tubes = smooth_tubes(sc)
    ctl = STTController()
    env = _Env(sc, tubes)
    ctl.reset(env)
    headings = np.array([3.0, -2.9, 1.7, -0.7])  # near pi, -pi, pi/2, -pi/4
    lo, hi = tubes.bounds(0.0)
    x = (lo + hi) / 2
    theta = headings.copy()
    for k in range(200):
        act = ctl.act(env.observe(x, theta, k * sc.dt))
        a = np.stack([act[n] for n in sc.agent_names]).astype(float)
        c, s = np.cos(theta), np.sin(theta)
        x = x + sc.dt * np.stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]], 1)
        theta = theta + sc.dt * a[:, 2]
        lo, hi = tubes.bounds((k + 1) * sc.dt)
        assert np.all((lo < x) & (x < hi)), k
    centre = np.round(headings / (np.pi / 2)) * np.pi / 2
    dev = np.mod(theta - centre + np.pi, 2 * np.pi) - np.pi
    assert np.all(np.abs(dev) < DEFAULT_GAINS["omni"]["theta_max"])


def test_outside_the_tube_is_finite_saturated_and_counted():
    sc = get_scenario("omni4")
    tubes = smooth_tubes(sc)
    ctl = STTController()
    env = _Env(sc, tubes)
    ctl.reset(env)
    lo, hi = tubes.bounds(0.0)
    for x in (hi + 1.0, lo - 1.0, hi.copy(), (lo + hi) / 2 + 1e-12):
        act = ctl.act(env.observe(x, np.zeros(4), 0.0))
        a = np.stack(list(act.values()))
        assert a.dtype == np.float32 and np.all(np.isfinite(a))
        assert np.all(np.abs(a[:, :2]) <= 2.0)
    # three calls at or beyond the boundary: 3 calls x 4 agents x 2 dims clipped and saturated
    assert ctl.stats["steps"] == 4
    assert ctl.stats["boundary_clips"] == 24
    assert ctl.stats["saturations"] == 24
    assert ctl.stats["per_agent"]["R1"] == {"saturations": 6, "boundary_clips": 6}
    ctl.reset(env)
    assert ctl.stats["steps"] == 0 and ctl.stats["saturations"] == 0


def test_drone_recovers_outside_without_nan():
    sc = get_scenario("drone4")
    tubes = smooth_tubes(sc)
    ctl = STTController()
    worst, actions, _ = rollout(sc, tubes, ctl, start=np.full((4, 3), 1.5), steps=300)
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 5.0)
    assert (
        ctl.stats["boundary_clips"] > 0
        and ctl.stats["saturations"] > 0
        and ctl.stats["r2_caps"] > 0
    )


def test_act_reads_only_its_observation_and_is_vectorised():
    sc = get_scenario("omni4")
    tubes = smooth_tubes(sc)
    env = _Env(sc, tubes)
    ctl = STTController()
    assert isinstance(ctl, Policy)
    ctl.reset(env)
    assert all(v is not env for v in vars(ctl).values())  # nothing of env kept but data
    lo, hi = tubes.bounds(1.0)
    obs = env.observe(lo + 0.3 * (hi - lo), np.zeros(4), 1.0)
    full = ctl.act(obs)
    part = ctl.act({"R3": obs["R3"]})
    assert list(part) == ["R3"]
    np.testing.assert_array_equal(part["R3"], full["R3"])
    assert full["R1"].shape == (3,) and full["R1"].dtype == np.float32
    # the command pushes each coordinate back towards the tube centre (e = -0.4 < 0 -> v > 0)
    assert np.all(np.stack(list(full.values()))[:, :2] > 0)


def test_per_agent_and_global_gains():
    sc = get_scenario("drone4")
    ctl = STTController({"kappa_1": 0.3, "D2": {"kappa_1": 0.9, "q": 0.4}})
    ctl.reset(_Env(sc, smooth_tubes(sc)))
    assert ctl.gains["D1"]["kappa_1"] == 0.3 and ctl.gains["D2"]["kappa_1"] == 0.9
    assert ctl.gains["D2"]["q"] == 0.4 and ctl.gains["D3"]["q"] == DEFAULT_GAINS["drone"]["q"]
    paper = STTController({"max_loop_gain": None, "max_loop_gain_2": None, "feedforward": 0.0})
    paper.reset(_Env(sc, smooth_tubes(sc)))
    assert paper.gains["D1"]["max_loop_gain"] is None


@pytest.mark.parametrize(
    "gains, error, match",
    [
        ({"kapa_1": 1.0}, KeyError, "kapa_1"),
        ({"kappa_1": -1.0}, ValueError, "kappa_1"),
        ({"kappa_1": float("nan")}, ValueError, "kappa_1"),
        ({"kappa_1": "fast"}, TypeError, "kappa_1"),
        ({"theta_max": 1.6}, ValueError, "theta_max"),
        ({"feedforward": 2.0}, ValueError, "feedforward"),
        ({"R1": {"mu": -1}}, ValueError, "mu"),
        ({"R1": 3}, KeyError, "R1"),
        ([1, 2], TypeError, "mapping"),
    ],
)
def test_bad_gains_raise_named_errors(gains, error, match):
    with pytest.raises(error, match=match):
        STTController(gains)


def test_reset_rejects_gains_that_do_not_fit_the_scenario():
    sc = get_scenario("omni4")
    env = _Env(sc, smooth_tubes(sc))
    with pytest.raises(KeyError, match="R9"):
        STTController({"R9": {"kappa_1": 1.0}}).reset(env)
    with pytest.raises(KeyError, match="kappa_2"):
        STTController({"kappa_2": 1.0}).reset(env)


def test_bad_observations_raise_and_change_no_state():
    sc = get_scenario("omni4")
    env = _Env(sc, smooth_tubes(sc))
    ctl = STTController()
    with pytest.raises(RuntimeError, match="reset"):
        ctl.act({})
    ctl.reset(env)
    good = env.observe(np.full((4, 2), 2.5), np.zeros(4), 0.0)
    with pytest.raises(KeyError, match="R7"):
        ctl.act({"R7": good["R1"]})
    with pytest.raises(ValueError, match="shape"):
        ctl.act({"R1": good["R1"][:2]})
    nan = good["R1"].copy()
    nan[0] = np.nan
    with pytest.raises(ValueError, match="position"):
        ctl.act({"R1": nan})
    assert ctl.stats["steps"] == 0
    assert ctl.act({}) == {}


def test_time_after_horizon_holds_the_final_box():
    sc = get_scenario("drone4")
    tubes = smooth_tubes(sc)
    env = _Env(sc, tubes)
    ctl = STTController()
    ctl.reset(env)
    lo, hi = tubes.bounds(sc.horizon)
    centre = (lo + hi) / 2
    act = ctl.act(env.observe(centre, np.zeros((4, 3)), 1.5 * sc.horizon))
    np.testing.assert_allclose(np.stack(list(act.values())), 0.0, atol=1e-3)  # float32 position


# -- end to end in the environment -------------------------------------------------------------
def _episode(name, seed, stay_time=0.0, **options):
    """One STT episode; asserts in tube, no contact, every step; in the target from t_c on."""
    env = stt_env.parallel_env(name, stay_time=stay_time, **options)
    obs, _ = env.reset(seed=seed)
    ctl = STTController()
    ctl.reset(env)
    steps = 0
    while env.agents:
        obs, _, _, _, info = env.step(ctl.act(obs))
        steps += 1
        for a, i in info.items():
            assert i["in_tube"], (
                f"{name} seed {seed}: {a} left its tube at t={i['t']:.2f} s (margin "
                f"{i['tube_margin']:.3g})"
            )
            assert i["contact"] == 0 and not i["unsafe"], (
                a,
                i["t"],
                i["contact"],
                i["contact_with"],
            )
            if i["t"] >= env.scenario.horizon - 1e-9:
                assert i["in_target"], (a, i["t"])
    assert steps == env.scenario.horizon_steps + round(stay_time / env.scenario.dt)
    for a, i in info.items():
        assert i["tras_satisfied"], (a, i)
    return ctl


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic"])
@pytest.mark.parametrize("seed", [0, 1])
def test_env_omni_every_agent_in_tube_every_step(name, seed):
    ctl = _episode(name, seed)
    assert ctl.stats["boundary_clips"] == 0


@pytest.mark.parametrize("seed", [0, 1])
def test_env_drone_every_agent_in_tube_every_step(seed):
    _episode("drone4", seed)


def test_env_omni_any_initial_heading():
    # headings anywhere in (-pi, pi): the heading tube is centred on the nearest quarter turn
    _episode("omni4", 3, heading_noise=3.1)


def test_env_omni_smooth_disturbance():
    _episode("omni4", 0, disturbance="sinusoidal")


@pytest.mark.parametrize("dynamics", ["omni", "drone"])
def test_env_random_scenario(dynamics, tmp_path, monkeypatch):
    # tubes synthesised by an explicit call (cached under a temporary STT_ENV_CACHE), handed to the
    # env
    from stt_env.scenarios import random_scenario

    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    sc = random_scenario(3, 2, seed=1, dynamics=dynamics)
    _episode(sc, 0, tubes=stt_env.reference_tubes(sc))


def test_failed_reset_leaves_the_controller_as_it_was():
    sc = get_scenario("omni4")
    env = _Env(sc, smooth_tubes(sc))
    ctl = STTController()
    ctl.reset(env)
    before = ctl.act(env.observe(np.full((4, 2), 2.5), np.zeros(4), 1.0))
    bad = _Env(sc, smooth_tubes(sc))
    bad.layout = {"position": slice(0, 3), "heading": slice(3, 5), "time": slice(5, 6)}
    with pytest.raises(ValueError, match="position"):
        ctl.reset(bad)
    drone = get_scenario("drone4")
    with pytest.raises(KeyError, match="kappa_theta"):
        STTController({"kappa_theta": 2.0}).reset(_Env(drone, smooth_tubes(drone)))
    after = ctl.act(env.observe(np.full((4, 2), 2.5), np.zeros(4), 1.0))
    for a in before:
        np.testing.assert_array_equal(before[a], after[a])
    assert ctl.stats["steps"] == 2


def test_env_drone_stays_in_its_target_after_t_c():
    # drone tubes end at rest, so a drone can hold the final tube box after t_c (the "stay" of
    # T-RAS)
    _episode("drone4", 0, stay_time=2.0)
