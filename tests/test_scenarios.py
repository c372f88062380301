import dataclasses
import json
import math

import pytest

import stt_env
from stt_env import Box, Obstacle, Scenario, get_scenario, load_scenario, random_scenario, save_scenario
from stt_env.scenarios import SCENARIOS, omni4, omni4_dynamic, drone4


def test_registry_lists_every_builtin():
    assert set(SCENARIOS) == {"omni4", "omni4_dynamic", "drone4"}
    for name in SCENARIOS:
        assert get_scenario(name).name == name


def test_omni4_point_agents_are_exactly_the_paper_boxes():
    s = get_scenario("omni4", agent_radius=0.0)
    assert s.agent("R2").start == Box((0.0, 2.5), (0.5, 3.0))
    assert s.agent("R3").target == Box((0.0, 2.5), (0.5, 3.0))
    assert s.agent("R4").target == Box((4.5, 4.5), (5.0, 5.0))
    assert s.obstacles[0].box == Box((1.0, 1.0), (2.5, 2.0))
    assert s.horizon == 10.0


def test_radius_shrinks_centre_boxes_consistently():
    s = get_scenario("omni4", agent_radius=0.2)
    assert s.agent("R1").start == Box((4.5, 0.2), (4.8, 0.5))
    free = s.arena.inflated(-0.2)
    assert all(free.contains_box(a.start) and free.contains_box(a.target) for a in s.agents)


def test_json_round_trip(tmp_path):
    for name in SCENARIOS:
        s = get_scenario(name)
        save_scenario(s, tmp_path / "s.json")
        assert load_scenario(tmp_path / "s.json") == s


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.pop("horizon"), "missing key"),
        (lambda d: d.update(horizon=-1), "horizon"),
        (lambda d: d.update(dt=0), "dt"),
        (lambda d: d["agents"][0].update(start={"lo": [1, 1]}), "agents[0].start"),
        (lambda d: d["agents"][1].update(name="R1"), "duplicate"),
        (lambda d: d["obstacles"][0].update(lo=[2.6, 1.0]), "obstacles[0]"),
        (lambda d: d.update(colour="red"), "unknown key"),
        (lambda d: d["agents"][0]["start"].update(hi=[5.5, 0.5]), "outside the arena"),
    ],
)
def test_malformed_json_names_the_key(tmp_path, mutate, message):
    d = get_scenario("omni4").to_dict()
    mutate(d)
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(tmp_path / "bad.json")


def test_validation_errors_name_the_field():
    s = get_scenario("omni4")
    with pytest.raises(ValueError, match="inverted"):
        Box((1.0, 1.0), (0.5, 2.0))
    with pytest.raises(ValueError, match="dimension"):
        Box((1.0,), (2.0, 3.0))
    with pytest.raises(ValueError, match="start box .* meets unsafe box 0"):
        dataclasses.replace(s, obstacles=(Obstacle(Box((4.4, 0.0), (5.0, 1.0))),))
    with pytest.raises(ValueError, match="R3.*target box .* meets unsafe box 0"):
        dataclasses.replace(s, obstacles=(Obstacle(Box((0.0, 1.5), (1.0, 2.45)), active=(5.0, 20.0)),))
    with pytest.raises(ValueError, match="start boxes of agents 'R1' and 'R2'"):
        dataclasses.replace(s, agents=(s.agents[0], dataclasses.replace(s.agents[1], start=Box((4.5, 0.6), (4.9, 1.0)))))
    with pytest.raises(ValueError, match="dynamics"):
        dataclasses.replace(s, dynamics="drone")
    with pytest.raises(TypeError, match="colour"):
        get_scenario("omni4", colour="red")
    with pytest.raises(KeyError, match="registered"):
        get_scenario("omni5")


def test_moving_obstacle_is_checked_where_it_is_at_t_c():
    s = get_scenario("omni4_dynamic")
    mover = [o for o in s.obstacles if o.moving][0]
    assert mover.box_at(10.0).lo[0] == pytest.approx(4.0)
    # a box that drifts onto R2's target by t_c is rejected
    with pytest.raises(ValueError, match="target box"):
        dataclasses.replace(s, obstacles=(Obstacle(Box((0.0, 0.0), (0.5, 0.5)), velocity=(0.45, 0.0)),))


@pytest.mark.parametrize("n", [4, 8, 16])
def test_random_scenario_is_valid_and_seeded(n):
    a = random_scenario(n, n // 2, seed=3)
    assert a == random_scenario(n, n // 2, seed=3)
    assert a != random_scenario(n, n // 2, seed=4)
    assert len(a.agents) == n and len(a.obstacles) == n // 2
    d = random_scenario(n, 2, seed=3, dynamics="drone")
    assert d.dim == 3


def test_public_names():
    for name in stt_env.__all__:
        assert hasattr(stt_env, name)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(velocity=(1.0,)), "velocity has 1 entries"),
        (dict(velocity=(float("nan"), 0.0)), "velocity must be finite"),
        (dict(active=(3.0, 2.0)), "0 <= t_on < t_off"),
        (dict(active=(-1.0, 2.0)), "0 <= t_on < t_off"),
        (dict(active=(1.0,)), "0 <= t_on < t_off"),
    ],
)
def test_obstacle_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Obstacle(Box((0.0, 0.0), (1.0, 1.0)), **kwargs)


def test_obstacle_motion_and_window():
    ob = Obstacle(Box((0.0, 0.0), (1.0, 1.0)), velocity=(0.5, -0.25), active=(2.0, 30.0))
    assert ob.moving and ob.box_at(4.0) == Box((2.0, -1.0), (3.0, 0.0))
    assert not ob.is_active(1.9) and ob.is_active(2.0) and ob.is_active(30.0)
    assert ob.window(10.0) == (2.0, 10.0) and ob.window(1.0) is None
    assert Obstacle(Box((0.0,), (1.0,))).window(5.0) == (0.0, 5.0)


def test_digest_tracks_the_definition():
    s = get_scenario("omni4")
    assert s.digest() == get_scenario("omni4").digest() and len(s.digest()) == 16
    assert s.digest() != get_scenario("omni4", agent_radius=0.0).digest()
    assert s.digest() != get_scenario("omni4", disturbance=0.0).digest()
    assert Scenario.from_dict(json.loads(json.dumps(s.to_dict()))).digest() == s.digest()


def test_get_scenario_name_is_positional_so_name_can_be_overridden():
    assert get_scenario("omni4", name="mine").name == "mine"
    assert get_scenario(get_scenario("drone4"), name="d").name == "d"


@pytest.mark.parametrize("radius", [float("nan"), float("inf"), -0.1, 2.5, "big"])
def test_builtin_radius_is_checked_before_the_boxes_are_built(radius):
    with pytest.raises(ValueError, match="agent_radius"):
        get_scenario("omni4", agent_radius=radius)
    with pytest.raises(ValueError, match="agent_radius"):
        random_scenario(4, 2, seed=0, agent_radius=radius)
