"""MILP tube synthesis (stt_env.synthesis.milp): safe for all t, deterministic, clear failures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stt_env import (
    SCENARIOS,
    AgentSpec,
    Box,
    InfeasibleSpecError,
    Obstacle,
    Scenario,
    SynthesisTimeout,
    TubeSet,
    get_scenario,
    random_scenario,
    synthesize,
    verify,
)


def _scenario(
    agents, arena=((0.0, 0.0), (4.0, 3.0)), obstacles=(), radius=0.1, horizon=10.0, name="t"
):
    return Scenario(
        name=name,
        dynamics="omni",
        arena=Box(*arena),
        horizon=horizon,
        dt=0.02,
        agents=tuple(AgentSpec(n, Box(*s), Box(*g)) for n, s, g in agents),
        obstacles=tuple(obstacles),
        agent_radius=radius,
    )


def _check_certificate(scenario, tubes):
    cert = tubes.certificate
    assert tubes.scenario_digest == scenario.digest()
    assert cert["backend"] == "milp" and cert["verification"]["ok"] is True
    assert 0.0 <= cert["margin"] <= cert["settings"]["margin_cap"] + 1e-12
    assert cert["solve_time"] > 0.0 and cert["tried"]
    for name in scenario.agent_names:
        exact = cert["lipschitz"][name]
        assert exact == pytest.approx(tubes[name].lipschitz(), abs=1e-9)
        # the MILP's bound on the derivative coefficients bounds the exact constant
        assert exact <= cert["lipschitz_bound"][name] + 1e-6
        assert exact <= cert["settings"]["speed_limit"] + 1e-6


def _sampled_clearance(scenario, tubes, n=2001):
    """Independent of verify(): the smallest sampled gap of tubes to unsafe boxes (minus r)
    and between tubes (minus 2r), in metres."""
    r = scenario.agent_radius
    worst = np.inf
    for t in np.linspace(0.0, scenario.horizon, n):
        lo, hi = tubes.bounds(t)
        boxes = [Box(tuple(a), tuple(b)) for a, b in zip(lo, hi)]
        for ob in scenario.obstacles:
            if ob.is_active(t):
                worst = min(worst, *(b.gap(ob.box_at(t)) - r for b in boxes))
        for j in range(len(boxes)):
            for k in range(j + 1, len(boxes)):
                worst = min(worst, boxes[j].gap(boxes[k]) - 2 * r)
    return worst


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_builtins_synthesise_and_verify(name):
    sc = get_scenario(name)
    tubes = synthesize(sc)
    report = verify(sc, tubes)
    assert report.ok, report.summary()
    _check_certificate(sc, tubes)
    # the clearance margin really is there, at every sampled time
    assert _sampled_clearance(sc, tubes, n=401) >= tubes.certificate["margin"] - 1e-6


@pytest.mark.parametrize(
    "args", [(2, 1, 0, "omni"), (3, 2, 1, "omni"), (3, 1, 2, "omni"), (2, 1, 0, "drone")], ids=str
)
def test_random_scenarios_synthesise_and_verify(args):
    n, k, seed, dyn = args
    sc = random_scenario(n, k, seed, dynamics=dyn)
    tubes = synthesize(sc)
    assert verify(sc, tubes).ok
    _check_certificate(sc, tubes)


def test_moving_and_windowed_obstacles_are_avoided_for_all_t():
    # a box moving across the straight path, and a static one only unsafe in [3, 6] s
    sc = _scenario(
        [
            ("A", ((0.2, 1.2), (0.7, 1.7)), ((3.3, 1.2), (3.8, 1.7))),
            ("B", ((0.2, 2.3), (0.6, 2.8)), ((3.3, 2.3), (3.8, 2.8))),
        ],
        obstacles=[
            Obstacle(Box((1.5, -0.6), (2.1, 0.0)), velocity=(0.0, 0.5)),
            Obstacle(Box((2.6, 2.0), (3.2, 3.0)), active=(3.0, 6.0)),
        ],
    )
    tubes = synthesize(sc)
    assert verify(sc, tubes).ok
    assert _sampled_clearance(sc, tubes) >= tubes.certificate["margin"] - 1e-6
    segs = tubes.certificate["settings"]["segments"]
    assert segs > 8  # the activation times 3 s and 6 s are breakpoints besides 8 equal segments


def test_drone_tubes_start_and_end_at_rest_within_the_caps():
    sc = get_scenario("drone4")
    tubes = synthesize(sc)
    cert = tubes.certificate["settings"]
    assert cert["rest_start"] is True and cert["rest_end"] is True
    t = np.linspace(0.0, sc.horizon, 801)
    for name in tubes:
        for at in (0.0, sc.horizon):
            dlo, dhi = tubes[name].derivative(at)
            np.testing.assert_allclose(np.concatenate([dlo, dhi]), 0.0, atol=1e-12)
        dlo, dhi = tubes[name].derivative(t)
        assert np.max(np.abs([dlo, dhi])) <= cert["speed_limit"] + 1e-9
        acc = np.gradient(np.concatenate([dlo, dhi], axis=1), t, axis=0)
        assert np.max(np.abs(acc)) <= cert["accel_limit"] * 1.01 + 1e-6


def test_boxes_at_the_limits_of_validity_are_feasible():
    # start and target exactly min_width wide, start boxes exactly 2r apart, a start box
    # exactly r from an unsafe box: all allowed by Scenario, all must synthesise
    sc = _scenario(
        [
            ("A", ((0.25, 0.25), (0.375, 0.375)), ((3.25, 2.25), (3.375, 2.375))),
            ("B", ((0.25, 0.625), (0.5, 0.875)), ((3.25, 0.25), (3.75, 0.75))),
        ],
        obstacles=[Obstacle(Box((0.5, 0.0), (1.0, 0.5)))],
        radius=0.125,
    )
    sc = dataclasses.replace(sc, min_width=0.125)
    a, b = sc.agents
    assert a.start.size.min() == a.target.size.min() == sc.min_width
    assert a.start.gap(b.start) == 2 * sc.agent_radius
    assert a.start.gap(sc.obstacles[0].box) == sc.agent_radius
    tubes = synthesize(sc)
    assert verify(sc, tubes).ok


def test_same_inputs_same_tubes():
    sc = get_scenario("omni4_dynamic")
    a, b = synthesize(sc), synthesize(sc)
    assert a == b
    for name in a:
        np.testing.assert_array_equal(a[name].lower, b[name].lower)
        np.testing.assert_array_equal(a[name].upper, b[name].upper)


def test_explicit_template_and_round_trip():
    sc = get_scenario("omni4")
    tubes = synthesize(sc, degree=7, segments=10)
    assert all(tubes[n].degree == 7 for n in tubes)
    s = tubes.certificate["settings"]
    assert (s["degree"], s["segments"], tubes.certificate["strategy"]) == (7, 10, "prioritised")
    again = TubeSet.from_json(tubes.to_json())
    assert again == tubes and verify(sc, again).ok


@pytest.mark.parametrize("strategy", ["joint", "prioritised"])
def test_both_strategies_let_two_agents_pass_in_a_corridor(strategy):
    # 1.2 m of height: just room for two 0.1 m tubes, 2r apart, r from the walls
    sc = _scenario(
        [
            ("A", ((0.2, 0.3), (0.4, 0.6)), ((3.6, 0.3), (3.8, 0.6))),
            ("B", ((3.6, 0.3), (3.8, 0.6)), ((0.2, 0.3), (0.4, 0.6))),
        ],
        arena=((0.0, 0.0), (4.0, 1.2)),
        radius=0.2,
    )
    tubes = synthesize(sc, strategy=strategy)
    assert verify(sc, tubes).ok and tubes.certificate["strategy"] == strategy
    assert _sampled_clearance(sc, tubes) >= -1e-9


def test_smooth_objective_trades_margin_for_lipschitz():
    sc = _scenario(
        [("A", ((0.2, 0.2), (0.7, 0.7)), ((3.2, 2.2), (3.7, 2.7)))],
        obstacles=[Obstacle(Box((1.5, 0.9), (2.5, 2.0)))],
    )
    margin = synthesize(sc)
    smooth = synthesize(sc, objective="smooth")
    assert verify(sc, smooth).ok
    assert smooth.certificate["margin"] >= smooth.certificate["settings"]["margin_floor"] - 1e-9
    assert (
        smooth.certificate["lipschitz_bound"]["A"]
        <= margin.certificate["lipschitz_bound"]["A"] + 1e-2
    )


def test_two_agents_swapping_in_a_too_narrow_corridor_is_infeasible():
    # passing needs r + 0.1 + 2r + 0.1 + r = 1.0 m of height; the corridor has 0.9 m
    sc = _scenario(
        [
            ("A", ((0.2, 0.3), (0.4, 0.6)), ((3.6, 0.3), (3.8, 0.6))),
            ("B", ((3.6, 0.3), (3.8, 0.6)), ((0.2, 0.3), (0.4, 0.6))),
        ],
        arena=((0.0, 0.0), (4.0, 0.9)),
        radius=0.2,
    )
    with pytest.raises(InfeasibleSpecError) as info:
        synthesize(sc)
    err = info.value
    assert err.conflicts == ["A/B"]
    assert "'A' and 'B'" in str(err) and "Tried" in str(err)
    assert {(t["degree"], t["segments"]) for t in err.tried} >= {(5, 8), (9, 16)}  # escalated


def test_unreachable_target_names_the_agent_and_the_speed_cap():
    sc = _scenario(
        [("far", ((0.2, 0.2), (0.7, 0.7)), ((28.0, 0.2), (28.5, 0.7)))],
        arena=((0.0, 0.0), (30.0, 1.0)),
    )
    with pytest.raises(InfeasibleSpecError, match="'far'.*speed cap") as info:
        synthesize(sc, degree=5, segments=4)
    assert info.value.conflicts == ["far"]


def test_wall_across_the_arena_names_the_obstacle():
    sc = _scenario(
        [("A", ((0.2, 1.0), (0.7, 1.5)), ((3.2, 1.0), (3.7, 1.5)))],
        obstacles=[Obstacle(Box((1.9, -1.0), (2.1, 10.0)))],
    )
    with pytest.raises(InfeasibleSpecError) as info:
        synthesize(sc, degree=5, segments=4)
    assert info.value.conflicts == ["A vs unsafe boxes [0]"]


def test_tiny_time_limit_raises_synthesis_timeout():
    with pytest.raises(SynthesisTimeout, match="time limit") as info:
        synthesize(get_scenario("omni4"), time_limit=1e-4)
    best = info.value.best
    assert best is None or verify(get_scenario("omni4"), best).ok


def test_progress_prints_one_line_per_template(capfd):
    sc = _scenario([("A", ((0.2, 0.2), (0.7, 0.7)), ((3.2, 2.2), (3.7, 2.7)))])
    synthesize(sc, degree=4, segments=4, progress=True)
    assert "milp: joint, degree 4, 4 segments: optimal" in capfd.readouterr().out


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"backend": "gurobi"}, ValueError, "gurobi"),
        ({"objective": "fast"}, ValueError, "fast"),
        ({"degree": 0}, ValueError, "degree"),
        ({"segments": 2.5}, ValueError, "segments"),
        ({"time_limit": -1.0}, ValueError, "time_limit"),
        ({"margin_cap": -0.1}, ValueError, "margin_cap"),
        ({"strategy": "greedy"}, ValueError, "greedy"),
        ({"bogus": 1}, TypeError, "bogus"),
    ],
)
def test_bad_arguments_raise_named_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        synthesize(get_scenario("omni4"), **kwargs)


def test_non_scenario_is_a_type_error():
    with pytest.raises(TypeError, match="Scenario"):
        synthesize("omni4")


def test_synth_cli_writes_verified_tubes(tmp_path, capsys):
    from stt_env.cli import main

    out = tmp_path / "omni4.json"
    assert main(["synth", "omni4", "--output", str(out)]) == 0
    assert "verified True" in capsys.readouterr().out
    tubes = TubeSet.from_json(out)
    assert (
        tubes.scenario_digest == get_scenario("omni4").digest()
        and verify(get_scenario("omni4"), tubes).ok
    )
    assert main(["synth"]) == 2  # neither a name nor --all
    assert "either a scenario or --all" in capsys.readouterr().err
    assert main(["synth", "omni4", "--objective", "fast"]) == 2


def test_a_fixed_tube_of_higher_degree_is_a_sound_moving_obstacle():
    # prioritised planning with per-agent templates: agent B (degree 5) must avoid A's
    # fixed degree-9 tube; the constraint is built by degree elevation and must hold for all t
    from stt_env.synthesis import milp

    sc = _scenario(
        [
            ("A", ((0.2, 1.2), (0.6, 1.6)), ((3.4, 1.2), (3.8, 1.6))),
            ("B", ((3.4, 1.3), (3.8, 1.7)), ((0.2, 1.3), (0.6, 1.7))),
        ],
        arena=((0.0, 0.0), (4.0, 3.0)),
    )
    settings = milp.MilpSettings()
    clock = milp._Clock(None)
    hi, lo = milp._Problem.build(sc, 9, 16, settings), milp._Problem.build(sc, 5, 8, settings)
    a = milp._solve(hi, [0], {}, clock, False)
    assert a.status == "optimal" and a.tubes[0].degree == 9
    b = milp._solve(lo, [1], {0: a.tubes[0]}, clock, False)
    assert b.status == "optimal" and b.tubes[1].degree == 5
    tubes = TubeSet({"A": a.tubes[0], "B": b.tubes[1]})
    report = verify(sc, tubes)
    assert report.ok, report.summary()
    assert _sampled_clearance(sc, tubes) >= b.margin - 1e-6


def test_the_certified_template_is_the_last_one_an_agent_needed():
    # (7, 8) and (7, 12) share a degree: an agent that escalated to 12 segments decides
    from stt_env.synthesis import milp

    sc = get_scenario("omni4")
    settings = milp.MilpSettings()
    levels = [milp._Problem.build(sc, d, S, settings) for d, S in milp.DEFAULT_SCHEDULE]
    top = milp._highest_needed(levels, {"R1": [7, 12], "R2": [7, 8], "R3": [5, 8]})
    assert (top.degree, len(top.segments)) == (7, 12)
    top = milp._highest_needed(levels, {"R1": [5, 8], "R2": [7, 8]})
    assert (top.degree, len(top.segments)) == (7, 8)


def test_a_prioritised_timeout_records_the_template_it_stopped_at():
    with pytest.raises(SynthesisTimeout) as info:
        synthesize(get_scenario("omni4"), time_limit=1e-3)
    msg = str(info.value)
    assert "(9, 16, 'prioritised')" not in msg and "(5, 8, 'prioritised')" in msg


# -- issue 13: impossible tasks are reported fast, the stay interval is synthesised ------
def test_a_wall_across_the_arena_stops_a_multi_agent_task_before_any_solver():
    base = get_scenario("omni4")
    sc = dataclasses.replace(
        base, obstacles=base.obstacles + (Obstacle(Box((2.3, 0.0), (2.7, 5.0))),)
    )
    with pytest.raises(
        InfeasibleSpecError, match=r"geometric check.*agent 'R1'.*unsafe box\(es\) \[1\]"
    ) as info:
        synthesize(sc, time_limit=10.0)  # before: the joint MILPs ran into the time limit
    assert info.value.conflicts == [f"{a} vs unsafe boxes [1]" for a in ("R1", "R2", "R3", "R4")]
    assert info.value.tried == []  # no solver ran


def test_a_wall_of_two_touching_boxes_names_both_and_a_gap_lets_it_through():
    agents = [
        ("A", ((0.2, 1.0), (0.7, 1.5)), ((3.2, 1.0), (3.7, 1.5))),
        ("B", ((0.2, 2.0), (0.7, 2.5)), ((0.2, 0.2), (0.7, 0.7))),
    ]  # B stays on the left
    wall = [Obstacle(Box((1.9, -1.0), (2.1, 1.6))), Obstacle(Box((1.9, 1.6), (2.1, 10.0)))]
    with pytest.raises(InfeasibleSpecError, match="geometric check") as info:
        synthesize(_scenario(agents, obstacles=wall))
    assert info.value.conflicts == ["A vs unsafe boxes [0, 1]"]
    # a 0.5 m gap (> 2r + min_width = 0.3 m) is a passage: the pre-check lets the solver decide
    gap = [wall[0], Obstacle(Box((1.9, 2.1), (2.1, 10.0)))]
    tubes = synthesize(_scenario(agents, obstacles=gap), degree=5, segments=8)
    assert verify(_scenario(agents, obstacles=gap), tubes).ok


def test_an_agent_infeasible_alone_is_reported_without_the_joint_milp():
    # a wall across the arena that moves: not a static wall, so the MILP has to prove it
    wall = Obstacle(Box((1.9, -1.0), (2.1, 10.0)), velocity=(0.01, 0.0))
    sc = _scenario(
        [
            ("A", ((0.2, 1.0), (0.7, 1.5)), ((3.2, 1.0), (3.7, 1.5))),
            ("B", ((0.2, 2.0), (0.7, 2.5)), ((0.2, 0.2), (0.7, 0.7))),
        ],
        obstacles=[wall],
    )
    with pytest.raises(InfeasibleSpecError, match="even alone, agent 'A' cannot avoid") as info:
        synthesize(sc, degree=5, segments=4)
    assert info.value.conflicts == ["A vs unsafe boxes [0]"]
    assert [t["strategy"] for t in info.value.tried] == ["prioritised"]


def test_tubes_are_held_in_targets_that_stay_clear_during_the_stay():
    # a box sweeping through the arena after t_c, away from the targets: tubes end in
    # their targets and verify() checks the held boxes over [0, t_c + stay]
    sweep = Obstacle(Box((-1.0, 1.2), (-0.5, 1.8)), velocity=(1.0, 0.0), active=(10.2, 15.0))
    sc = dataclasses.replace(
        _scenario([("A", ((0.2, 0.2), (0.7, 0.7)), ((3.2, 2.2), (3.7, 2.7)))], obstacles=[sweep]),
        stay_time=3.0,
    )
    tubes = synthesize(sc, degree=5, segments=8)
    report = verify(sc, tubes)
    assert report.ok and tubes.certificate["verification"]["checked"] == report.checked
    assert report.checked == verify(dataclasses.replace(sc, stay_time=0.0), tubes).checked + 1
