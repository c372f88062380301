"""Dynamics: exact nominal integration, contacts (walls, boxes, agents, floor), disturbances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stt_env.dynamics import make_dynamics
from stt_env.dynamics.disturbance import SINE_FREQUENCIES, Disturbance, make_disturbance
from stt_env.dynamics.drone import DroneDynamics
from stt_env.dynamics.omni import OmniDynamics
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, get_scenario


def omni_scenario(obstacles=(), n=1):
    agents = [AgentSpec("a", Box((0.2, 0.2), (0.6, 0.6)), Box((3.2, 3.2), (3.8, 3.8)))]
    if n > 1:
        agents.append(AgentSpec("b", Box((3.2, 0.2), (3.8, 0.6)), Box((0.2, 3.2), (0.6, 3.8))))
    return Scenario("t", "omni", Box((0.0, 0.0), (4.0, 4.0)), 10.0, 0.02, tuple(agents), tuple(obstacles), agent_radius=0.1)


def drone_scenario(obstacles=(), n=1):
    agents = [AgentSpec("a", Box((0.2, 0.2, 0.2), (0.6, 0.6, 0.6)), Box((3.2, 3.2, 0.2), (3.8, 3.8, 0.6)))]
    if n > 1:
        agents.append(AgentSpec("b", Box((3.2, 0.2, 0.2), (3.8, 0.6, 0.6)), Box((0.2, 3.2, 0.2), (0.6, 3.8, 0.6))))
    return Scenario(
        "d", "drone", Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)), 10.0, 0.02, tuple(agents), tuple(obstacles), agent_radius=0.1
    )


# -- omni -------------------------------------------------------------------------------
@pytest.mark.parametrize("substeps", [1, 3])
def test_omni_nominal_arc_is_exact(substeps):
    """Constant body-frame v and omega: the centre moves on the exact circular arc."""
    dyn = OmniDynamics(omni_scenario(), substeps=substeps)
    p0, th0 = np.array([1.5, 1.5]), 0.3
    dyn.reset(p0[None], np.array([th0]))
    v, om, dt = np.array([0.8, 0.2]), 1.2, 0.02
    w = np.zeros((1, 3))
    for _ in range(50):
        dyn.step(np.array([[v[0], v[1], om]]), w, 0.0, dt)
    T = 50 * dt
    th = th0 + om * T
    # integral of R(theta(s)) v ds with theta(s) = th0 + om s
    def R(a):
        return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])

    integral = (np.array([[math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)],
                          [-(math.cos(th) - math.cos(th0)), math.sin(th) - math.sin(th0)]]) / om) @ v
    np.testing.assert_allclose(dyn.positions[0], p0 + integral, atol=1e-9)
    assert dyn.headings[0] == pytest.approx(math.remainder(th, 2 * math.pi))
    np.testing.assert_allclose(R(th) @ v, R(dyn.headings[0]) @ v)


def test_omni_disturbance_adds_world_velocity():
    dyn = OmniDynamics(omni_scenario())
    dyn.reset(np.array([[2.0, 2.0]]), np.array([0.0]))
    dyn.step(np.zeros((1, 3)), np.array([[0.05, -0.05, 0.1]]), 0.0, 0.02)
    np.testing.assert_allclose(dyn.positions[0], [2.001, 1.999], atol=1e-12)
    assert dyn.headings[0] == pytest.approx(0.002)
    np.testing.assert_allclose(dyn.velocities[0], [0.05, -0.05], atol=1e-9)


def test_omni_walls_and_boxes_hold_and_are_reported():
    sc = omni_scenario([Obstacle(Box((2.0, 1.0), (3.0, 3.0)))])
    dyn = OmniDynamics(sc, substeps=2)
    dyn.reset(np.array([[1.0, 2.0]]), np.array([0.0]))
    labels = [dyn.step(np.array([[-2.0, 0.3, 0.0]]), np.zeros((1, 3)), 0.0, 0.02)[0] for _ in range(60)]
    assert labels[-1] == "wall" and labels[0] is None
    assert dyn.positions[0, 0] == pytest.approx(0.1, abs=1e-9)  # slides along the wall at distance r
    worst = 0.0
    for k in range(150):  # push into the box while turning
        label = dyn.step(np.array([[2.0, 0.5 * math.sin(k / 10), 0.0]]), np.zeros((1, 3)), 0.0, 0.02)[0]
        worst = max(worst, 0.1 - sc.obstacles[0].box.euclidean_distance(dyn.positions[0]))
    assert label == "obstacle:0"
    assert worst < 1e-9  # overlaps with the r-inflated box are projected out exactly


@pytest.mark.parametrize("offset", [0.0, 0.05])
def test_omni_agents_do_not_pass_through_each_other(offset):
    dyn = OmniDynamics(omni_scenario(n=2), substeps=1)
    dyn.reset(np.array([[1.0, 2.0], [3.0, 2.0 + offset]]), np.zeros(2))
    seen = set()
    for _ in range(100):
        labels = dyn.step(np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]), np.zeros((2, 3)), 0.0, 0.02)
        seen.update(labels)
        gap = np.linalg.norm(dyn.positions[0] - dyn.positions[1]) - 0.2
        assert gap > -1e-9  # overlaps are projected out exactly
    assert {"a", "b"} <= seen
    if offset == 0.0:  # head-on: they stay pressed together, touching
        assert labels == ["b", "a"] and gap == pytest.approx(0.0, abs=1e-9)
        assert dyn.positions[0, 0] == pytest.approx(2.0 - 0.1) and dyn.positions[1, 0] == pytest.approx(2.0 + 0.1)
    else:  # off-centre: they slide round each other
        assert dyn.positions[0, 0] > dyn.positions[1, 0]


def test_omni_moving_box_and_active_window():
    # a box active only in [0, 1] s lies on the robot's path: blocked before, free after
    sc = omni_scenario([Obstacle(Box((1.5, 1.0), (2.0, 3.0)), active=(0.0, 1.0))])
    dyn = OmniDynamics(sc)
    dyn.reset(np.array([[1.0, 2.0]]), np.array([0.0]))
    t = 0.0
    for _ in range(40):
        label = dyn.step(np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 3)), t, 0.02)[0]
        t += 0.02
    assert label == "obstacle:0" and dyn.positions[0, 0] == pytest.approx(1.4)
    for _ in range(60):
        dyn.step(np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 3)), t, 0.02)
        t += 0.02
    assert dyn.positions[0, 0] > 2.0
    # a moving box pushes a robot that stands still
    sc = omni_scenario([Obstacle(Box((0.5, 1.0), (1.0, 3.0)), velocity=(0.5, 0.0))])
    dyn = OmniDynamics(sc)
    dyn.reset(np.array([[1.3, 2.0]]), np.array([0.0]))
    t = 0.0
    for _ in range(100):
        dyn.step(np.zeros((1, 3)), np.zeros((1, 3)), t, 0.02)
        t += 0.02
    box = sc.obstacles[0].box_at(t)
    assert dyn.positions[0, 0] == pytest.approx(box.hi[0] + 0.1, abs=1e-9)


def test_omni_reset_rebuilds_space_and_requires_reset():
    dyn = OmniDynamics(omni_scenario())
    with pytest.raises(RuntimeError, match="before reset"):
        dyn.step(np.zeros((1, 3)), np.zeros((1, 3)), 0.0, 0.02)
    dyn.reset(np.array([[1.0, 1.0]]), np.zeros(1))
    first = dyn.space
    dyn.reset(np.array([[1.0, 1.0]]), np.zeros(1))
    assert dyn.space is not first
    with pytest.raises(ValueError, match="substeps"):
        OmniDynamics(omni_scenario(), substeps=0)
    with pytest.raises(ValueError, match="omni"):
        OmniDynamics(get_scenario("drone4"))


# -- drone ------------------------------------------------------------------------------
def test_drone_double_integrator_is_exact():
    dyn = DroneDynamics(drone_scenario(), substeps=2)
    p0 = np.array([[2.0, 2.0, 1.0]])
    dyn.reset(p0, np.array([[0.1, 0.0, 0.2]]))
    u = np.array([[0.5, -0.2, 0.3]])
    w = np.array([[0.01, 0.0, 0.0, 0.0, 0.02, 0.0]])
    for _ in range(25):
        dyn.step(u, w, 0.0, 0.02)
    T = 0.5
    acc = u + w[:, 3:]
    np.testing.assert_allclose(dyn.positions, p0 + (np.array([[0.1, 0.0, 0.2]]) + w[:, :3]) * T + 0.5 * acc * T**2, atol=1e-12)
    np.testing.assert_allclose(dyn.velocities, np.array([[0.1, 0.0, 0.2]]) + acc * T, atol=1e-12)


def test_drone_floor_walls_boxes_and_spheres():
    sc = drone_scenario([Obstacle(Box((2.0, 0.0, 0.0), (2.5, 4.0, 2.0)))], n=2)
    dyn = DroneDynamics(sc)
    dyn.reset(np.array([[1.0, 1.0, 0.5], [3.0, 1.0, 0.5]]))
    for _ in range(40):
        labels = dyn.step(np.array([[0.0, 0.0, -5.0], [0.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
    assert labels[0] == "floor" and dyn.positions[0, 2] == pytest.approx(0.1) and dyn.velocities[0, 2] == 0.0
    for _ in range(60):
        labels = dyn.step(np.array([[5.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
    assert labels[0] == "obstacle:0"
    assert dyn.positions[0, 0] == pytest.approx(2.0 - 0.1) and dyn.velocities[0, 0] == 0.0
    for _ in range(60):
        labels = dyn.step(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
    assert labels[1] == "wall" and dyn.positions[1, 0] == pytest.approx(3.9)
    dyn.reset(np.array([[1.0, 3.0, 3.0], [1.5, 3.0, 3.0]]))
    for _ in range(30):
        labels = dyn.step(np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
        assert np.linalg.norm(dyn.positions[0] - dyn.positions[1]) >= 0.2 - 1e-9
    assert labels == ["b", "a"]


def test_drone_ball_inside_box_is_pushed_out_and_speed_is_limited():
    sc = drone_scenario([Obstacle(Box((1.5, 1.5, 0.0), (2.5, 2.5, 1.0)), active=(0.5, math.inf))])
    dyn = DroneDynamics(sc)
    dyn.reset(np.array([[2.0, 1.6, 0.5]]))
    labels = dyn.step(np.zeros((1, 3)), np.zeros((1, 6)), 0.0, 0.02)
    assert labels == [None]  # inactive
    labels = dyn.step(np.zeros((1, 3)), np.zeros((1, 6)), 0.6, 0.02)
    assert labels == ["obstacle:0"] and dyn.positions[0, 1] == pytest.approx(1.5 - 0.1)
    dyn.reset(np.array([[0.5, 0.5, 0.5]]))
    for _ in range(2000):
        dyn.step(np.array([[0.0, 0.0, 5.0]]), np.zeros((1, 6)), 0.0, 0.02)
        assert np.all(np.abs(dyn.velocities) <= dyn.speed_limit)


def test_a_rejected_reset_changes_no_state():
    omni = OmniDynamics(omni_scenario())
    omni.reset(np.array([[1.0, 1.0]]), np.array([0.3]))
    space, log, set_vel = omni.space, omni._log, omni._set_vel
    with pytest.raises(ValueError):
        omni.reset(np.array([[2.0, 2.0]]), np.zeros(2))  # two headings for one robot
    assert omni.space is space and omni._log is log and omni._set_vel is set_vel
    np.testing.assert_array_equal(omni.positions, [[1.0, 1.0]])
    np.testing.assert_array_equal(omni.headings, [0.3])
    omni.step(np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 3)), 0.0, 0.02)
    assert omni.positions[0, 0] > 1.0  # the robot in the live space still moves
    drone = DroneDynamics(drone_scenario())
    drone.reset(np.array([[1.0, 1.0, 1.0]]), np.array([[0.1, 0.0, 0.0]]))
    with pytest.raises(ValueError):
        drone.reset(np.array([[2.0, 2.0, 2.0]]), np.zeros((2, 3)))
    np.testing.assert_array_equal(drone.positions, [[1.0, 1.0, 1.0]])
    np.testing.assert_array_equal(drone.velocities, [[0.1, 0.0, 0.0]])


def test_make_dynamics():
    assert isinstance(make_dynamics(get_scenario("drone4"), 1), DroneDynamics)
    assert isinstance(make_dynamics(get_scenario("omni4"), 2), OmniDynamics)


# -- disturbances -----------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["random", "sinusoidal"])
def test_disturbance_bounded_and_seeded(kind):
    d = make_disturbance(kind, 0.05, 4, 6)
    d.reset(np.random.default_rng(1))
    a = np.array([d.sample(k * 0.02) for k in range(500)])
    assert a.shape == (500, 4, 6) and np.all(np.abs(a) <= 0.05) and np.abs(a).max() > 0.04
    d.reset(np.random.default_rng(1))
    b = np.array([d.sample(k * 0.02) for k in range(500)])
    np.testing.assert_array_equal(a, b)
    if kind == "sinusoidal":  # smooth: a bounded rate of change
        rate = np.abs(np.diff(a, axis=0)).max() / 0.02
        assert rate <= 0.05 * 2 * np.pi * SINE_FREQUENCIES[1] + 1e-9


def test_disturbance_none_and_zero_bound_are_nominal_and_bad_input_raises():
    for d in (Disturbance("none", 0.05, (2, 3)), Disturbance("random", 0.0, (2, 3))):
        d.reset(np.random.default_rng(0))
        assert d.nominal and not d.sample(1.0).any()
    with pytest.raises(ValueError, match="brownian"):
        Disturbance("brownian", 0.1, (1, 3))
    with pytest.raises(ValueError, match="bound"):
        Disturbance("random", -1.0, (1, 3))
    with pytest.raises(RuntimeError, match="reset"):
        Disturbance("random", 0.1, (1, 3)).sample(0.0)
