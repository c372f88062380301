"""Dynamics: exact nominal integration, contacts (walls, boxes, agents, floor), disturbances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stt_env.dynamics import DYNAMICS, contacts
from stt_env.dynamics.disturbance import SINE_FREQUENCIES, Disturbance, make_disturbance
from stt_env.dynamics.drone import DroneDynamics
from stt_env.dynamics.omni import OmniDynamics
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, get_scenario


def omni_scenario(obstacles=(), n=1):
    agents = [AgentSpec("a", Box((0.2, 0.2), (0.6, 0.6)), Box((3.2, 3.2), (3.8, 3.8)))]
    if n > 1:
        agents.append(AgentSpec("b", Box((3.2, 0.2), (3.8, 0.6)), Box((0.2, 3.2), (0.6, 3.8))))
    return Scenario(
        "t",
        "omni",
        Box((0.0, 0.0), (4.0, 4.0)),
        10.0,
        0.02,
        tuple(agents),
        tuple(obstacles),
        agent_radius=0.1,
    )


def drone_scenario(obstacles=(), n=1):
    agents = [
        AgentSpec("a", Box((0.2, 0.2, 0.2), (0.6, 0.6, 0.6)), Box((3.2, 3.2, 0.2), (3.8, 3.8, 0.6)))
    ]
    if n > 1:
        agents.append(
            AgentSpec(
                "b", Box((3.2, 0.2, 0.2), (3.8, 0.6, 0.6)), Box((0.2, 3.2, 0.2), (0.6, 3.8, 0.6))
            )
        )
    return Scenario(
        "d",
        "drone",
        Box((0.0, 0.0, 0.0), (4.0, 4.0, 4.0)),
        10.0,
        0.02,
        tuple(agents),
        tuple(obstacles),
        agent_radius=0.1,
    )


class One:
    """A batch integrator with B = 1, stepped with (M, k) arrays; contacts as readable labels."""

    def __init__(self, cls, scenario, substeps=1, **kw):
        self.dyn = cls(scenario, 1, substeps, **kw)
        self.names = scenario.agent_names
        self.speed_limit = getattr(self.dyn, "speed_limit", None)

    def reset(self, positions, extra=None):
        args = [] if extra is None else [np.asarray(extra)[None]]
        if extra is None and isinstance(self.dyn, OmniDynamics):
            args = [np.zeros((1, len(positions)))]
        self.dyn.reset([0], np.asarray(positions)[None], *args)

    def step(self, action, w, t, dt):
        code, partner = self.dyn.step(
            np.asarray(action)[None], np.asarray(w)[None], np.array([t]), dt
        )
        out = []
        for c, k in zip(code[0].tolist(), partner[0].tolist()):
            out.append(
                {
                    contacts.NONE: None,
                    contacts.WALL: "wall",
                    contacts.FLOOR: "floor",
                    contacts.OBSTACLE: f"obstacle:{k}",
                    contacts.AGENT: self.names[k],
                }[c]
            )
        return out

    positions = property(lambda self: self.dyn.positions[0])
    velocities = property(lambda self: self.dyn.velocities[0])
    headings = property(lambda self: self.dyn.headings[0])


def OmniOne(scenario, substeps=1, **kw):
    return One(OmniDynamics, scenario, substeps, **kw)


def DroneOne(scenario, substeps=1):
    return One(DroneDynamics, scenario, substeps)


# -- omni -------------------------------------------------------------------------------
@pytest.mark.parametrize("substeps", [1, 3])
def test_omni_nominal_arc_is_exact(substeps):
    """Constant body-frame v and omega: the centre moves on the exact circular arc."""
    dyn = OmniOne(omni_scenario(), substeps=substeps)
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

    integral = (
        np.array(
            [
                [math.sin(th) - math.sin(th0), math.cos(th) - math.cos(th0)],
                [-(math.cos(th) - math.cos(th0)), math.sin(th) - math.sin(th0)],
            ]
        )
        / om
    ) @ v
    np.testing.assert_allclose(dyn.positions[0], p0 + integral, atol=1e-9)
    assert dyn.headings[0] == pytest.approx(math.remainder(th, 2 * math.pi))
    np.testing.assert_allclose(R(th) @ v, R(dyn.headings[0]) @ v)


def test_omni_disturbance_adds_world_velocity():
    dyn = OmniOne(omni_scenario())
    dyn.reset(np.array([[2.0, 2.0]]), np.array([0.0]))
    dyn.step(np.zeros((1, 3)), np.array([[0.05, -0.05, 0.1]]), 0.0, 0.02)
    np.testing.assert_allclose(dyn.positions[0], [2.001, 1.999], atol=1e-12)
    assert dyn.headings[0] == pytest.approx(0.002)
    np.testing.assert_allclose(dyn.velocities[0], [0.05, -0.05], atol=1e-9)


def test_omni_walls_and_boxes_hold_and_are_reported():
    sc = omni_scenario([Obstacle(Box((2.0, 1.0), (3.0, 3.0)))])
    dyn = OmniOne(sc, substeps=2)
    dyn.reset(np.array([[1.0, 2.0]]), np.array([0.0]))
    labels = [
        dyn.step(np.array([[-2.0, 0.3, 0.0]]), np.zeros((1, 3)), 0.0, 0.02)[0] for _ in range(60)
    ]
    assert labels[-1] == "wall" and labels[0] is None
    assert dyn.positions[0, 0] == pytest.approx(
        0.1, abs=1e-9
    )  # slides along the wall at distance r
    worst = 0.0
    for k in range(150):  # push into the box while turning
        label = dyn.step(
            np.array([[2.0, 0.5 * math.sin(k / 10), 0.0]]), np.zeros((1, 3)), 0.0, 0.02
        )[0]
        worst = max(worst, 0.1 - sc.obstacles[0].box.euclidean_distance(dyn.positions[0]))
    assert label == "obstacle:0"
    assert worst < 1e-9  # overlaps with the r-inflated box are projected out exactly


@pytest.mark.parametrize("offset", [0.0, 0.05])
def test_omni_agents_do_not_pass_through_each_other(offset):
    dyn = OmniOne(omni_scenario(n=2), substeps=1)
    dyn.reset(np.array([[1.0, 2.0], [3.0, 2.0 + offset]]), np.zeros(2))
    seen = set()
    for _ in range(100):
        labels = dyn.step(
            np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]), np.zeros((2, 3)), 0.0, 0.02
        )
        seen.update(labels)
        gap = np.linalg.norm(dyn.positions[0] - dyn.positions[1]) - 0.2
        assert gap > -1e-9  # overlaps are projected out exactly
    assert {"a", "b"} <= seen
    if offset == 0.0:  # head-on: they stay pressed together, touching
        assert labels == ["b", "a"] and gap == pytest.approx(0.0, abs=1e-9)
        assert dyn.positions[0, 0] == pytest.approx(2.0 - 0.1) and dyn.positions[
            1, 0
        ] == pytest.approx(2.0 + 0.1)
    else:  # off-centre: they slide round each other
        assert dyn.positions[0, 0] > dyn.positions[1, 0]


def test_omni_moving_box_and_active_window():
    # a box active only in [0, 1] s lies on the robot's path: blocked before, free after
    sc = omni_scenario([Obstacle(Box((1.5, 1.0), (2.0, 3.0)), active=(0.0, 1.0))])
    dyn = OmniOne(sc)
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
    dyn = OmniOne(sc)
    dyn.reset(np.array([[1.3, 2.0]]), np.array([0.0]))
    t = 0.0
    for _ in range(100):
        dyn.step(np.zeros((1, 3)), np.zeros((1, 3)), t, 0.02)
        t += 0.02
    box = sc.obstacles[0].box_at(t)
    assert dyn.positions[0, 0] == pytest.approx(box.hi[0] + 0.1, abs=1e-9)


@pytest.mark.parametrize("broadphase", ["pymunk", "numpy"])
def test_omni_requires_reset_and_checks_arguments(broadphase):
    dyn = OmniDynamics(omni_scenario(), 1, broadphase=broadphase)
    with pytest.raises(RuntimeError, match="before reset"):
        dyn.step(np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), np.zeros(1), 0.02)
    with pytest.raises(ValueError, match="substeps"):
        OmniDynamics(omni_scenario(), 1, substeps=0)
    with pytest.raises(ValueError, match="omni"):
        OmniDynamics(get_scenario("drone4"))
    with pytest.raises(ValueError, match="broadphase"):
        OmniDynamics(omni_scenario(), 1, broadphase="tree")


def test_broadphases_agree_in_a_crowd():
    """pymunk's broadphase and the all-arenas one give bit-identical motion and contacts."""
    sc = get_scenario("omni4")
    a, b = OmniDynamics(sc, 6, broadphase="pymunk"), OmniDynamics(sc, 6, broadphase="numpy")
    rng = np.random.default_rng(0)
    start = rng.uniform(2.0, 3.0, size=(6, 4, 2))  # all robots near the centre: many contacts
    for d in (a, b):
        d.reset(np.arange(6), start, np.zeros((6, 4)))
    touched = 0
    for k in range(200):
        toward = 2.5 - a.positions + rng.uniform(-0.5, 0.5, size=(6, 4, 2))
        act = np.concatenate([np.clip(2 * toward, -2, 2), np.zeros((6, 4, 1))], axis=-1)
        w = rng.uniform(-0.05, 0.05, size=(6, 4, 3))
        ca, pa = a.step(act, w, np.full(6, k * 0.02), 0.02)
        cb, pb = b.step(act, w, np.full(6, k * 0.02), 0.02)
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(ca, cb)
        np.testing.assert_array_equal(pa, pb)
        touched += int(np.count_nonzero(ca == contacts.AGENT))
    assert touched > 500


# -- drone ------------------------------------------------------------------------------
def test_drone_double_integrator_is_exact():
    dyn = DroneOne(drone_scenario(), substeps=2)
    p0 = np.array([[2.0, 2.0, 1.0]])
    dyn.reset(p0, np.array([[0.1, 0.0, 0.2]]))
    u = np.array([[0.5, -0.2, 0.3]])
    w = np.array([[0.01, 0.0, 0.0, 0.0, 0.02, 0.0]])
    for _ in range(25):
        dyn.step(u, w, 0.0, 0.02)
    T = 0.5
    acc = u + w[:, 3:]
    np.testing.assert_allclose(
        dyn.positions,
        p0 + (np.array([[0.1, 0.0, 0.2]]) + w[:, :3]) * T + 0.5 * acc * T**2,
        atol=1e-12,
    )
    np.testing.assert_allclose(dyn.velocities, np.array([[0.1, 0.0, 0.2]]) + acc * T, atol=1e-12)


def test_drone_floor_walls_boxes_and_spheres():
    sc = drone_scenario([Obstacle(Box((2.0, 0.0, 0.0), (2.5, 4.0, 2.0)))], n=2)
    dyn = DroneOne(sc)
    dyn.reset(np.array([[1.0, 1.0, 0.5], [3.0, 1.0, 0.5]]))
    for _ in range(40):
        labels = dyn.step(
            np.array([[0.0, 0.0, -5.0], [0.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02
        )
    assert (
        labels[0] == "floor"
        and dyn.positions[0, 2] == pytest.approx(0.1)
        and dyn.velocities[0, 2] == 0.0
    )
    for _ in range(60):
        labels = dyn.step(np.array([[5.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
    assert labels[0] == "obstacle:0"
    assert dyn.positions[0, 0] == pytest.approx(2.0 - 0.1) and dyn.velocities[0, 0] == 0.0
    for _ in range(60):
        labels = dyn.step(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02)
    assert labels[1] == "wall" and dyn.positions[1, 0] == pytest.approx(3.9)
    dyn.reset(np.array([[1.0, 3.0, 3.0], [1.5, 3.0, 3.0]]))
    for _ in range(30):
        labels = dyn.step(
            np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]), np.zeros((2, 6)), 0.0, 0.02
        )
        assert np.linalg.norm(dyn.positions[0] - dyn.positions[1]) >= 0.2 - 1e-9
    assert labels == ["b", "a"]


def test_drone_ball_inside_box_is_pushed_out_and_speed_is_limited():
    sc = drone_scenario([Obstacle(Box((1.5, 1.5, 0.0), (2.5, 2.5, 1.0)), active=(0.5, math.inf))])
    dyn = DroneOne(sc)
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
    omni = OmniDynamics(omni_scenario(), 1)
    omni.reset([0], np.array([[[1.0, 1.0]]]), np.array([[0.3]]))
    with pytest.raises(ValueError):
        omni.reset([0], np.array([[[2.0, 2.0]]]), np.zeros((1, 2)))  # two headings for one robot
    np.testing.assert_array_equal(omni.positions, [[[1.0, 1.0]]])
    np.testing.assert_array_equal(omni.headings, [[0.3]])
    omni.step(np.array([[[1.0, 0.0, 0.0]]]), np.zeros((1, 1, 3)), np.zeros(1), 0.02)
    assert omni.positions[0, 0, 0] > 1.0
    drone = DroneDynamics(drone_scenario(), 1)
    drone.reset([0], np.array([[[1.0, 1.0, 1.0]]]), np.array([[[0.1, 0.0, 0.0]]]))
    with pytest.raises(ValueError):
        drone.reset([0], np.array([[[2.0, 2.0, 2.0]]]), np.zeros((1, 2, 3)))
    np.testing.assert_array_equal(drone.positions, [[[1.0, 1.0, 1.0]]])
    np.testing.assert_array_equal(drone.velocities, [[[0.1, 0.0, 0.0]]])


def test_every_spec_builds_its_integrator():
    for name, scenario in (("drone", get_scenario("drone4")), ("omni", get_scenario("omni4"))):
        spec = DYNAMICS[name]
        dyn = spec.make(scenario, 3, 2, broadphase="numpy")
        assert (
            type(dyn).spec is spec and dyn.positions.shape == (3, 4, spec.dim) and dyn.substeps == 2
        )


# -- disturbances -----------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["random", "sinusoidal"])
def test_disturbance_bounded_and_seeded(kind):
    d = make_disturbance(kind, 0.05, 1, 4, 6)
    d.reset([0], [np.random.default_rng(1)])
    a = np.array([d.sample(np.array([k * 0.02]))[0] for k in range(500)])
    assert a.shape == (500, 4, 6) and np.all(np.abs(a) <= 0.05) and np.abs(a).max() > 0.04
    d.reset([0], [np.random.default_rng(1)])
    b = np.array([d.sample(np.array([k * 0.02]))[0] for k in range(500)])
    np.testing.assert_array_equal(a, b)
    if kind == "sinusoidal":  # smooth: a bounded rate of change
        rate = np.abs(np.diff(a, axis=0)).max() / 0.02
        assert rate <= 0.05 * 2 * np.pi * SINE_FREQUENCIES[1] + 1e-9


@pytest.mark.parametrize("kind", ["random", "sinusoidal"])
def test_disturbance_streams_are_per_env(kind):
    """Env b's samples depend only on its own generator, whatever the batch and reset times."""
    single = make_disturbance(kind, 0.1, 1, 2, 3)
    batch = make_disturbance(kind, 0.1, 3, 2, 3)
    single.reset([0], [np.random.default_rng(7)])
    batch.reset([0, 1, 2], [np.random.default_rng(s) for s in (5, 6, 7)])
    ts = np.zeros(3)
    for k in range(150):
        if k == 40:  # envs 0 and 1 start over at different times; env 2 is untouched
            batch.reset([0, 1], [np.random.default_rng(8), np.random.default_rng(9)])
            ts[:2] = 0.0
        w = batch.sample(ts)
        np.testing.assert_array_equal(w[2], single.sample(np.array([ts[2]]))[0])
        ts += 0.02


def test_disturbance_none_and_zero_bound_are_nominal_and_bad_input_raises():
    for d in (Disturbance("none", 0.05, (1, 2, 3)), Disturbance("random", 0.0, (1, 2, 3))):
        d.reset([0], [np.random.default_rng(0)])
        assert d.nominal and not d.sample(np.ones(1)).any()
    with pytest.raises(ValueError, match="brownian"):
        Disturbance("brownian", 0.1, (1, 1, 3))
    with pytest.raises(ValueError, match="bound"):
        Disturbance("random", -1.0, (1, 1, 3))
    with pytest.raises(RuntimeError, match="reset"):
        Disturbance("random", 0.1, (1, 1, 3)).sample(np.zeros(1))


def _separations(p, r):
    d = p[:, :, None] - p[:, None, :]
    dist = np.sqrt((d * d).sum(-1)) + np.eye(p.shape[1]) * 1e9
    return dist.min(axis=(1, 2)) - 2 * r


@pytest.mark.parametrize("pinned_by", ["wall", "box", "corner"])
def test_a_pair_pinned_against_a_face_separates_in_two_rounds(monkeypatch, pinned_by):
    """A robot held by a face and pushed by another: the push it cannot take goes to its
    partner, so the overlap ends at once (halving per round, 1 cm would need ~23 rounds)."""
    sc = get_scenario("omni4")  # box (1, 1)-(2.5, 2), r = 0.1
    g = contacts.ArenaGeometry(sc)
    r = g.radius
    held, pusher = {
        "wall": ([r, 3.0], [3 * r - 0.01, 3.0]),
        "box": ([1.0 - r, 1.5], [1.0 - 3 * r + 0.01, 1.5]),
        "corner": ([r, r], [r + (2 * r - 0.01) / math.sqrt(2)] * 2),
    }[pinned_by]
    far = [[4.0, 4.0], [4.0, 3.0]]
    p = np.array([[held, pusher] + far])
    monkeypatch.setattr(contacts, "CONTACT_ITERATIONS", 2)
    code, partner = np.zeros((1, 4), np.int8), np.full((1, 4), -1, np.int16)
    q, _ = contacts.resolve(g, p, None, np.zeros(1), code, partner)
    assert _separations(q, r)[0] >= -contacts.CONTACT_TOLERANCE
    assert np.all(q >= g.lo - 1e-12) and np.all(q <= g.hi + 1e-12)
    nearest = np.clip(q[0], g.box_lo[0], g.box_hi[0])  # and out of the box inflated by r
    assert np.all(np.linalg.norm(q[0] - nearest, axis=-1) >= r - contacts.CONTACT_TOLERANCE)
    assert code[0, 0] == code[0, 1] == contacts.AGENT and partner[0, 0] == 1 and partner[0, 1] == 0


def test_exhausted_rounds_still_end_inside_the_arena(monkeypatch):
    g = contacts.ArenaGeometry(get_scenario("omni4"))
    p = np.array(
        [[[0.05, 0.05], [0.1, 0.1], [0.15, 0.12], [0.2, 0.1]]]
    )  # a crowd in a corner, one outside
    monkeypatch.setattr(contacts, "CONTACT_ITERATIONS", 1)
    code, partner = np.zeros((1, 4), np.int8), np.full((1, 4), -1, np.int16)
    q, _ = contacts.resolve(g, p, None, np.zeros(1), code, partner)
    assert np.all(q >= g.lo - 1e-12) and np.all(q <= g.hi + 1e-12)


@pytest.mark.parametrize("M, dim", [(1, 2), (2, 3), (4, 2), (7, 3)])
def test_agent_pairs_match_the_all_pairs_definitions(M, dim):
    from stt_env.dynamics.pairs import AgentPairs

    pairs = AgentPairs(M, dim)
    x = np.random.default_rng(M).normal(size=(5, M, dim))
    assert pairs.size == M * (M - 1) // 2 and np.all(pairs.first < pairs.second)
    d = pairs.differences(x)
    np.testing.assert_array_equal(d, x[:, pairs.second] - x[:, pairs.first])
    rel = pairs.relative_to_others(x)
    assert rel.shape == (5, M, M - 1, dim)
    for i in range(M):
        others = [j for j in range(M) if j != i]
        np.testing.assert_array_equal(rel[:, i], x[:, others] - x[:, i, None])
    dist = np.linalg.norm(d, axis=-1)
    full = np.full((5, M, M), np.inf)
    full[:, pairs.first, pairs.second] = full[:, pairs.second, pairs.first] = dist
    np.testing.assert_array_equal(pairs.nearest(dist), full.min(axis=-1))
    total = pairs.gather(x, -d, d)  # each agent: sum over partners of (x_j - x_i) pushed away
    for i in range(M):
        np.testing.assert_allclose(total[:, i], -(x - x[:, i, None]).sum(axis=1), atol=1e-12)
