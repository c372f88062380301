import dataclasses
import json
import math

import pytest

import stt_env
from stt_env import (
    Box,
    Obstacle,
    Scenario,
    get_scenario,
    load_scenario,
    random_scenario,
    save_scenario,
)
from stt_env.scenarios import SCENARIOS, random_horizon


def test_registry_lists_every_builtin():
    assert set(SCENARIOS) == {
        "omni4",
        "omni4_dynamic",
        "drone4",
        "omni4_rigid",
        "omni4_dynamic_rigid",
    }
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
        dataclasses.replace(
            s, obstacles=(Obstacle(Box((0.0, 1.5), (1.0, 2.45)), active=(5.0, 20.0)),)
        )
    with pytest.raises(ValueError, match="start boxes of agents 'R1' and 'R2'"):
        dataclasses.replace(
            s,
            agents=(
                s.agents[0],
                dataclasses.replace(s.agents[1], start=Box((4.5, 0.6), (4.9, 1.0))),
            ),
        )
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
        dataclasses.replace(
            s, obstacles=(Obstacle(Box((0.0, 0.0), (0.5, 0.5)), velocity=(0.45, 0.0)),)
        )


@pytest.mark.parametrize("n", [4, 8, 16])
def test_random_scenario_is_valid_and_seeded(n):
    a = random_scenario(n, n // 2, seed=3)
    assert a == random_scenario(n, n // 2, seed=3)
    assert a != random_scenario(n, n // 2, seed=4)
    assert len(a.agents) == n and len(a.obstacles) == n // 2
    d = random_scenario(n, 2, seed=3, dynamics="drone")
    assert d.dim == 3


@pytest.mark.parametrize("dynamics", ["omni", "drone"])
@pytest.mark.parametrize("n", [2, 4, 16])
def test_random_horizon_bounds_every_random_task(n, dynamics):
    """A bank's shared horizon is at least every random task's own t_c (its longest trip)."""
    h = random_horizon(n, n // 2, dynamics)
    own = [random_scenario(n, n // 2, s, dynamics=dynamics).horizon for s in range(40)]
    assert max(own) <= h
    assert random_scenario(n, n // 2, 0, dynamics=dynamics, horizon=h).horizon == h
    with pytest.raises(ValueError, match="dynamics must be one of"):
        random_horizon(n, 1, "boat")


def test_public_names():
    for name in stt_env.__all__:
        assert hasattr(stt_env, name)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(velocity=(1.0,)), "velocity must have 2 entries"),
        (dict(velocity=(float("nan"), 0.0)), r"velocity\[0\] must be finite"),
        (dict(active=(3.0, 2.0)), "0 <= t_on < t_off"),
        (dict(active=(-1.0, 2.0)), "0 <= t_on < t_off"),
        (dict(active=(1.0,)), r"must be \[t_on, t_off\]"),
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


# -- issue 13: strict JSON, caps, stay interval ------------------------------------------
def _load_text(tmp_path, text, name="s.json"):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return load_scenario(path)


def _load_mutated(tmp_path, mutate):
    d = get_scenario("omni4_dynamic").to_dict()
    mutate(d)
    return _load_text(tmp_path, json.dumps(d))


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda d: d["obstacles"][1].update(velocty=d["obstacles"][1].pop("velocity")),
            r"obstacles\[1\] has unknown key\(s\) \['velocty'\]",
        ),
        (
            lambda d: d["obstacles"][1].update(actve=d["obstacles"][1].pop("active")),
            r"obstacles\[1\] has unknown key\(s\) \['actve'\]",
        ),
        (lambda d: d["agents"][2].update(nmae="x"), r"agents\[2\] has unknown key\(s\) \['nmae'\]"),
        (
            lambda d: d["agents"][0]["target"].update(mid=[0, 0]),
            r"agents\[0\].target has unknown key\(s\) \['mid'\]",
        ),
    ],
)
def test_unknown_keys_inside_agents_and_obstacles_are_rejected_with_their_path(
    tmp_path, mutate, message
):
    with pytest.raises(ValueError, match=message):
        _load_mutated(tmp_path, mutate)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(horizon="12"), r'horizon must be a number, got "12"'),
        (lambda d: d.update(dt=True), r"dt must be a number, got true"),
        (lambda d: d["arena"].update(lo="01"), r'arena.lo must be a list of numbers, got "01"'),
        (lambda d: d.update(name=None), r"name must be a non-empty string, got null"),
        (lambda d: d.update(name=5), r"name must be a non-empty string, got 5"),
        (lambda d: d.update(name=["omni4"]), r'name must be a non-empty string, got \["omni4"\]'),
        (
            lambda d: d["agents"][1].update(name=7),
            r"agents\[1\].name must be a non-empty string, got 7",
        ),
        (lambda d: d.update(agent_radius="0.1"), r'agent_radius must be a number, got "0.1"'),
        (
            lambda d: d["obstacles"][1].update(active=["0", None]),
            r'obstacles\[1\].active\[0\] must be a number, got "0"',
        ),
        (
            lambda d: d["obstacles"][1].update(active=[None, None]),
            r"obstacles\[1\].active\[0\] must be a number, got null",
        ),
        (
            lambda d: d["obstacles"][1].update(velocity=0.3),
            r"obstacles\[1\].velocity must be a list of numbers, got 0.3",
        ),
        (
            lambda d: d["obstacles"][1].update(velocity=[0.3]),
            r"obstacles\[1\].velocity must have 2 entries",
        ),
        (lambda d: d.update(obstacles=None), r"'obstacles' must be a list, got null"),
        (
            lambda d: d.update(dynamics=["omni"]),
            r'dynamics must be a non-empty string, got \["omni"\]',
        ),
    ],
)
def test_json_values_must_have_their_json_type(tmp_path, mutate, message):
    with pytest.raises(ValueError, match=message):
        _load_mutated(tmp_path, mutate)


def test_json_errors_name_the_file_and_the_key_once(tmp_path):
    with pytest.raises(ValueError) as info:
        _load_mutated(tmp_path, lambda d: d["obstacles"][0].update(lo=[2.6, 1.0]))
    msg = str(info.value)
    assert msg.startswith(str(tmp_path / "s.json")) and msg.count("obstacles[0]") == 1, msg


def test_duplicate_keys_huge_integers_nesting_and_bad_encoding_are_one_line_errors(tmp_path):
    text = json.dumps(get_scenario("omni4").to_dict())
    with pytest.raises(ValueError, match="duplicate key 'horizon'"):
        _load_text(tmp_path, text[:-1] + ', "horizon": 5}')
    with pytest.raises(ValueError, match="horizon = 1000.* is too large for a float"):
        _load_text(tmp_path, text.replace('"horizon": 10.0', '"horizon": 1' + "0" * 400))
    with pytest.raises(ValueError, match="nested too deeply"):
        _load_text(tmp_path, "[" * 200_000 + "]" * 200_000)
    with pytest.raises(ValueError, match=r"latin\.json: not UTF-8"):
        _load_text(tmp_path, text.replace("omni4", "omni\xe94").encode("latin-1"), "latin.json")


@pytest.mark.parametrize("name", ["../escape", "a/b", "", ".hidden", "x" * 65, None])
def test_scenario_names_are_safe_file_names(name):
    with pytest.raises(ValueError, match="Scenario.name must be 1-64 letters"):
        get_scenario("omni4", name=name)


def test_absurd_step_counts_are_refused_and_the_cap_can_be_raised(monkeypatch):
    for overrides in (dict(horizon=1e6, dt=1e-3), dict(horizon=1e300), dict(dt=1e-300)):
        with pytest.raises(
            ValueError, match=r"control steps, more than the cap of 1000000.*STT_ENV_MAX_STEPS"
        ):
            get_scenario("omni4", **overrides)
    with pytest.raises(ValueError, match="control steps"):
        get_scenario("omni4", horizon=10.0, dt=5e-6)
    monkeypatch.setenv("STT_ENV_MAX_STEPS", "3000000")
    assert get_scenario("omni4", horizon=10.0, dt=5e-6).horizon_steps == 2_000_000
    monkeypatch.setenv("STT_ENV_MAX_STEPS", "lots")
    with pytest.raises(
        ValueError, match="STT_ENV_MAX_STEPS must be a positive integer, got 'lots'"
    ):
        get_scenario("omni4")


def test_an_arena_that_overflows_float32_is_refused():
    with pytest.raises(ValueError, match="does not fit in float32"):
        get_scenario("omni4", arena=Box((0.0, 0.0), (1e300, 1e300)))
    with pytest.raises(ValueError, match="does not fit in float32"):
        get_scenario("omni4", arena=Box((-3e38, 0.0), (3e38, 5.0)))


@pytest.mark.parametrize(
    "args, message",
    [
        ((2.5, 1, 0), "n_agents must be an integer, got 2.5"),
        ((True, 1, 0), "n_agents must be an integer, got true"),
        ((2, 1.0, 0), "n_obstacles must be an integer"),
        ((2, 1, "0"), 'seed must be an integer, got "0"'),
    ],
)
def test_random_scenario_checks_its_counts(args, message):
    with pytest.raises(ValueError, match=message):
        random_scenario(*args)


def test_stay_time_is_a_validated_json_field_left_out_of_the_digest_when_zero(tmp_path):
    s = get_scenario("omni4")
    assert s.stay_time == 0.0 and "stay_time" not in s.to_dict()
    assert get_scenario("omni4", stay_time=0).digest() == s.digest()
    stay = get_scenario("omni4", stay_time=2.5)
    assert (
        stay.to_dict()["stay_time"] == 2.5 and stay.digest() != s.digest() and stay.end_time == 12.5
    )
    save_scenario(stay, tmp_path / "stay.json")
    assert load_scenario(tmp_path / "stay.json") == stay
    for bad, message in (
        (-1.0, "stay_time must be >= 0"),
        ("1", 'stay_time must be a number, got "1"'),
        (math.inf, "stay_time must be finite"),
    ):
        with pytest.raises(ValueError, match=message):
            get_scenario("omni4", stay_time=bad)


@pytest.mark.parametrize(
    "late_box",
    [
        Obstacle(Box((0.0, 0.0), (0.6, 0.6)), active=(10.5, math.inf)),  # switches on after t_c
        Obstacle(Box((6.0, 0.0), (6.5, 0.5)), velocity=(-0.5, 0.0)),
    ],  # arrives after t_c
)
def test_a_box_hitting_a_target_during_the_stay_is_refused(late_box):
    base = get_scenario("omni4")
    sc = dataclasses.replace(base, obstacles=base.obstacles + (late_box,))  # fine without a stay
    with pytest.raises(
        ValueError,
        match=r"agent 'R1': target box .* meets unsafe box 1 .*stay interval \[10, 12\] s",
    ):
        dataclasses.replace(sc, stay_time=2.0)
