"""The continuous-time verifier: exact cases per kind and hypothesis soundness checks.

The dense slack evaluation below is written independently of ``stt_env.verify``: plain
numpy on ``Tube.bounds`` (Horner on the power form), never the Bernstein machinery.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stt_env import AgentSpec, Box, Obstacle, Scenario, Tube, TubeSet, verify
from stt_env.verification import DEFAULT_TOL

T = 10.0
ARENA = Box((0.0, 0.0), (6.0, 6.0))
SW = Box((0.5, 0.5), (1.5, 1.5))  # south-west corner box, centre (1, 1)
SE = Box((4.5, 0.5), (5.5, 1.5))
NW = Box((0.5, 4.5), (1.5, 5.5))
NE = Box((4.5, 4.5), (5.5, 5.5))


def _scenario(agents, obstacles=(), r=0.0, min_width=0.1) -> Scenario:
    return Scenario(
        "test", "omni", ARENA, T, 0.02, tuple(agents), tuple(obstacles), r, min_width, 0.0
    )


def _line(lo0, hi0, lo1, hi1, horizon=T) -> Tube:
    """Boundaries moving linearly from [lo0, hi0] at t=0 to [lo1, hi1] at t=horizon."""
    return Tube(np.stack([lo0, lo1], axis=1), np.stack([hi0, hi1], axis=1), horizon)


def _diag() -> Tube:
    """Centre (1,1) -> (5,5) at 0.4 m/s per axis, half-width 0.2."""
    return _line(
        np.array([0.8, 0.8]), np.array([1.2, 1.2]), np.array([4.8, 4.8]), np.array([5.2, 5.2])
    )


# -- exact cases ------------------------------------------------------------------------
def test_clean_tube_passes_with_exact_margin():
    rep = verify(_scenario([AgentSpec("a", SW, NE)]), {"a": _diag()})
    assert rep.ok and not rep.violations
    assert rep.margin == pytest.approx(0.3, abs=1e-12)  # start/target slack 0.3, width slack 0.3
    assert rep.worst.amount == pytest.approx(-0.3, abs=1e-12)
    assert rep.checked == 2 * 2 * 2 + 2 * 2 + 2  # start+target, arena, width
    assert rep.tol == DEFAULT_TOL == 1e-9
    assert rep.summary().startswith("OK: 14 conditions")


def test_start_and_target_violations():
    shifted = _line(
        np.array([0.4, 0.8]), np.array([0.8, 1.2]), np.array([4.4, 4.8]), np.array([4.8, 5.2])
    )
    rep = verify(_scenario([AgentSpec("a", SW, NE)]), {"a": shifted})
    got = {(v.kind, v.dim, v.side): (v.time, v.amount) for v in rep.violations}
    assert set(got) == {("start", 0, "lower"), ("target", 0, "lower")}
    assert got[("start", 0, "lower")] == pytest.approx((0.0, 0.1), abs=1e-12)
    assert got[("target", 0, "lower")] == pytest.approx((T, 0.1), abs=1e-12)
    assert not rep.ok and rep.margin == pytest.approx(-0.1, abs=1e-12)


@pytest.mark.parametrize("r", [0.0, 0.1])
def test_arena_violation_at_the_bulge(r):
    # x upper = 1.2 + 2.4 t - 0.2 t^2: max 8.4 at t = 6 s
    tube = Tube.from_power_coefficients([[0.8, 0.4], [0.8, 0.4]], [[1.2, 2.4, -0.2], [1.2, 0.4]], T)
    start, target = SW, Box((4.5, 4.5), (5.5, 5.5))
    # the upper boundary at t_c is 1.2 + 24 - 20 = 5.2: inside the target
    rep = verify(_scenario([AgentSpec("a", start, target)], r=r), {"a": tube})
    (v,) = [v for v in rep.violations if v.kind == "arena"]
    assert (v.dim, v.side) == (0, "upper")
    assert v.time == pytest.approx(6.0, abs=1e-4)
    assert v.amount == pytest.approx(2.4 + r, abs=1e-9)


def test_width_violation():
    # upper = centre + 0.2 - 0.02 t (10 - t): width 0.4 - 0.5 = -0.1 at t = 5, min_width 0.1
    tube = Tube.from_power_coefficients([[0.8, 0.4], [0.8, 0.4]], [[1.2, 0.4], [1.2, 0.2, 0.02]], T)
    rep = verify(_scenario([AgentSpec("a", SW, NE)]), {"a": tube})
    (v,) = rep.violations
    assert (v.kind, v.dim) == ("width", 1)
    assert v.time == pytest.approx(5.0, abs=1e-4) and v.amount == pytest.approx(0.2, abs=1e-9)


@pytest.mark.parametrize("r", [0.0, 0.1])
def test_static_obstacle(r):
    wall = Obstacle(Box((2.8, 0.0), (3.2, 6.0)))
    rep = verify(_scenario([AgentSpec("a", SW, NE)], [wall], r=r), {"a": _diag()})
    (v,) = [v for v in rep.violations if v.kind == "obstacle"]
    assert v.obstacle == 0 and v.dim is None and v.agents == ("a",)
    assert v.time == pytest.approx(5.0, abs=1e-4) and v.amount == pytest.approx(0.4 + r, abs=1e-9)


@pytest.mark.parametrize(
    "active, expect",
    [
        ((0.0, np.inf), (5.0, 0.4)),  # crosses the tube at t = 5 s
        ((4.5, 5.5), (5.0, 0.4)),
        ((0.0, 4.0), None),  # switched off before it reaches the tube (slack 0.4 at t = 4)
        ((6.0, 30.0), None),  # switched on after it has passed
        ((10.0, 11.0), None),  # a single instant at t_c
        ((12.0, 13.0), None),  # outside the horizon altogether
    ],
)
def test_moving_obstacle_with_active_window(active, expect):
    sweeper = Obstacle(Box((4.8, 0.0), (5.2, 6.0)), velocity=(-0.4, 0.0), active=active)
    rep = verify(_scenario([AgentSpec("a", SW, NE)], [sweeper]), {"a": _diag()})
    obs = [v for v in rep.violations if v.kind == "obstacle"]
    if expect is None:
        assert rep.ok, rep.summary()
    else:
        (v,) = obs
        assert v.time == pytest.approx(expect[0], abs=1e-4) and v.amount == pytest.approx(
            expect[1], abs=1e-9
        )


def test_moving_obstacle_against_a_constant_tube():
    # Regression: degree-0 tubes cannot represent the box's motion unless elevated.
    still = Box((2.5, 2.5), (3.5, 3.5))
    tube = Tube([[2.7], [2.7]], [[3.3], [3.3]], T)
    sweeper = Obstacle(Box((-1.0, 0.0), (-0.6, 6.0)), velocity=(0.6, 0.0))
    (v,) = verify(_scenario([AgentSpec("a", still, still)], [sweeper]), {"a": tube}).violations
    assert v.kind == "obstacle"
    assert v.time == pytest.approx(3.8 / 0.6, abs=1e-4) and v.amount == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("r", [0.0, 0.05])
def test_collision_of_crossing_tubes(r):
    a = _diag()
    b = _line(
        np.array([4.8, 0.6]), np.array([5.2, 1.4]), np.array([0.8, 4.6]), np.array([1.2, 5.4])
    )
    rep = verify(_scenario([AgentSpec("a", SW, NE), AgentSpec("b", SE, NW)], r=r), {"a": a, "b": b})
    (v,) = [v for v in rep.violations if v.kind == "collision"]
    assert v.agents == ("a", "b") and v.dim is None
    assert v.time == pytest.approx(5.0, abs=1e-4) and v.amount == pytest.approx(
        0.4 + 2 * r, abs=1e-9
    )
    assert rep.checked == 2 * 14 + 1


def test_radius_shifts_slacks_exactly():
    # x lower = 0.8 + b t + c t^2 dips towards the wall x = 0 at t* = -b / (2c)
    c = 0.0937
    b = (4.0 - 100.0 * c) / 10.0
    t_star, dip = -b / (2 * c), 0.8 - b * b / (4 * c)
    tube = {
        "a": Tube.from_power_coefficients([[0.8, b, c], [0.8, 0.4]], [[1.2, b, c], [1.2, 0.4]], T)
    }
    s0 = _scenario([AgentSpec("a", SW, NE)])
    rep0, rep1 = verify(s0, tube), verify(dataclasses.replace(s0, agent_radius=0.05), tube)
    assert rep0.ok and rep0.margin == pytest.approx(dip, abs=1e-10)
    assert (rep0.worst.kind, rep0.worst.dim, rep0.worst.side) == ("arena", 0, "lower")
    (v,) = rep1.violations  # the centre must keep r = 0.05 m from the wall
    assert (v.kind, v.dim, v.side) == ("arena", 0, "lower")
    assert v.amount == pytest.approx(0.05 - dip, abs=1e-10) and v.time == pytest.approx(
        t_star, abs=1e-4
    )


def test_report_helpers():
    rep = verify(
        _scenario([AgentSpec("a", SW, NE)], [Obstacle(Box((2.8, 0.0), (3.2, 6.0)))]), {"a": _diag()}
    )
    kinds = rep.by_kind()
    assert set(kinds) == {"start", "target", "arena", "width", "obstacle", "collision", "spec"}
    assert len(kinds["obstacle"]) == 1 and not kinds["collision"]
    assert rep.worst == rep.violations[0] and rep.worst.amount == pytest.approx(-rep.margin)
    assert "obstacle  a        obstacle 0 at t=5.0000 s by 0.4 m" in str(rep)


def test_bad_inputs_raise():
    s = _scenario([AgentSpec("a", SW, NE)])
    with pytest.raises(ValueError, match="tol must be > 0"):
        verify(s, {"a": _diag()}, tol=0.0)
    with pytest.raises(ValueError, match=r"missing \['a'\], extra \['b'\]"):
        verify(s, {"b": _diag()})
    with pytest.raises(ValueError, match="horizon 5.0 s differs"):
        verify(
            s,
            {
                "a": _line(
                    np.array([0.8, 0.8]), np.array([1.2, 1.2]), np.ones(2), np.ones(2) * 2, 5.0
                )
            },
        )
    with pytest.raises(ValueError, match="tubes are 3-D"):
        verify(s, {"a": Tube(np.zeros((3, 2)), np.ones((3, 2)), T)})


# -- independent dense evaluation -------------------------------------------------------
def dense_slacks(scn: Scenario, tubes: TubeSet, extra_times=()) -> dict:
    """Every condition's slack on a 20,001-point grid plus ``extra_times``.

    Keys ``(kind, agents, dim, side, obstacle)`` like :class:`Violation`; values
    ``(times, slacks)``.
    """
    H, r, n = scn.horizon, scn.agent_radius, scn.dim
    grid = np.union1d(np.linspace(0.0, H, 20_001), np.clip(np.asarray(extra_times, float), 0.0, H))
    out = {}
    bounds = {a.name: tubes[a.name].bounds(grid) for a in scn.agents}
    for a in scn.agents:
        who = (a.name,)
        lo, hi = bounds[a.name]
        for kind, t, box in (("start", 0.0, a.start), ("target", H, a.target)):
            l0, h0 = tubes[a.name].bounds(t)
            for i in range(n):
                out[(kind, who, i, "lower", None)] = (np.array([t]), np.array([l0[i] - box.lo[i]]))
                out[(kind, who, i, "upper", None)] = (np.array([t]), np.array([box.hi[i] - h0[i]]))
        for i in range(n):
            out[("arena", who, i, "lower", None)] = (grid, lo[:, i] - (scn.arena.lo[i] + r))
            out[("arena", who, i, "upper", None)] = (grid, (scn.arena.hi[i] - r) - hi[:, i])
            out[("width", who, i, "", None)] = (grid, hi[:, i] - lo[:, i] - scn.min_width)
        for k, ob in enumerate(scn.obstacles):
            t_on, t_off = ob.active[0], min(ob.active[1], H)
            if t_on > H:
                continue
            tw = np.union1d(grid[(grid >= t_on) & (grid <= t_off)], [t_on, t_off])
            lw, hw = tubes[a.name].bounds(tw)
            shift = tw[:, None] * np.asarray(ob.velocity)[None, :]
            blo, bhi = ob.box.lo_array + shift - r, ob.box.hi_array + shift + r
            out[("obstacle", who, None, "", k)] = (
                tw,
                np.max(np.maximum(blo - hw, lw - bhi), axis=1),
            )
    names = scn.agent_names
    for j in range(len(names)):
        for k in range(j + 1, len(names)):
            (lj, hj), (lk, hk) = bounds[names[j]], bounds[names[k]]
            gap = np.max(np.maximum(lk - hj, lj - hk), axis=1) - 2 * r
            out[("collision", (names[j], names[k]), None, "", None)] = (grid, gap)
    return out


def _key(v):
    return (v.kind, v.agents, v.dim, v.side, v.obstacle)


def _slack_at(times, slacks, t):
    i = int(np.argmin(np.abs(times - t)))
    assert abs(times[i] - t) <= 1e-12, f"time {t} not evaluated"
    return slacks[i]


def check_against_dense(scn: Scenario, tubes: TubeSet, rep) -> None:
    """Soundness (a) and confirmation (b), per condition."""
    tol = rep.tol
    times = [v.time for v in rep.violations] + [rep.worst.time]
    dense = dense_slacks(scn, tubes, times)
    assert rep.checked == len(dense)
    flagged = {_key(v) for v in rep.violations}
    assert len(flagged) == len(rep.violations)
    # (a) any condition not flagged has no dense slack below -tol; ok means none at all
    for key, (_, s) in dense.items():
        if key not in flagged:
            assert s.min() >= -tol - 1e-12, (key, s.min(), rep.summary())
    assert rep.ok == (not flagged)
    # (b) every violation is confirmed at its reported time, by the reported amount
    for v in rep.violations:
        t, s = dense[_key(v)]
        here = _slack_at(t, s, v.time)
        assert here < 0.0, (v, here)
        assert here == pytest.approx(-v.amount, abs=1e-9)
        assert v.amount > 0.0
        assert s.min() >= -v.amount - tol - 1e-12  # the reported time is the worst one, up to tol
    # margin: attained at the worst record, and no dense slack falls below it by more than tol
    t, s = dense[_key(rep.worst)]
    assert _slack_at(t, s, rep.worst.time) == pytest.approx(rep.margin, abs=1e-9)
    assert min(x.min() for _, x in dense.values()) >= rep.margin - tol - 1e-12


# -- hypothesis: random small scenarios and polynomial tubes ----------------------------
@st.composite
def cases(draw):
    dim = draw(st.sampled_from([2, 2, 3]))
    m = draw(st.integers(1, 3))
    r = draw(st.sampled_from([0.0, 0.05, 0.1]))
    horizon = draw(st.sampled_from([5.0, 10.0]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    z = ((0.2,), (0.7,)) if dim == 3 else ((), ())
    agents = []
    for j in range(m):
        x0, x1 = 2.0 * j + rng.uniform(0.2, 1.2, size=2)
        s = Box((x0, 0.2 + rng.uniform(0, 0.1)) + z[0], (x0 + 0.5, 0.7) + z[1])
        g = Box((x1, 5.3) + z[0], (x1 + 0.5, 5.8 - rng.uniform(0, 0.1)) + z[1])
        agents.append(AgentSpec(f"a{j}", s, g))
    obstacles = []
    for _ in range(draw(st.integers(0, 3))):
        lo = [rng.uniform(0.0, 5.0), rng.uniform(1.8, 3.0)] + (
            [rng.uniform(0.0, 3.0)] if dim == 3 else []
        )
        size = rng.uniform(0.3, 1.2, size=dim)
        vel = [rng.uniform(-0.5, 0.5), rng.uniform(-0.05, 0.05)] + ([0.0] if dim == 3 else [])
        kind = draw(st.sampled_from(["static", "moving", "window", "instant"]))
        if kind == "static":
            vel = [0.0] * dim
        active = (0.0, np.inf)
        if kind == "window":
            a = rng.uniform(0.0, horizon * 1.1)
            active = (a, a + rng.uniform(0.01, horizon))
        elif kind == "instant":
            active = (horizon, horizon + 1.0)
        obstacles.append(
            Obstacle(Box(tuple(lo), tuple(np.add(lo, size))), velocity=tuple(vel), active=active)
        )
    arena = Box((0.0,) * dim, (6.0,) * dim)
    scn = Scenario(
        "prop",
        "omni" if dim == 2 else "drone",
        arena,
        horizon,
        0.02,
        tuple(agents),
        tuple(obstacles),
        r,
        float(rng.uniform(0.05, 0.3)),
        0.0,
    )

    tubes = {}
    for a in agents:
        n = draw(st.integers(1, 5))
        mode = draw(st.sampled_from(["random", "near", "near", "exact"]))
        if mode == "random":
            lo = rng.uniform(-0.5, 6.5, size=(dim, n + 1))
            hi = lo + rng.uniform(-0.2, 1.5, size=lo.shape)
        else:  # straight from start to target, shrunk a little, plus noise
            u = np.linspace(0.0, 1.0, n + 1)
            shrink = 0.0 if mode == "exact" else 0.05
            lo = np.outer(a.start.lo_array + shrink, 1 - u) + np.outer(
                a.target.lo_array + shrink, u
            )
            hi = np.outer(a.start.hi_array - shrink, 1 - u) + np.outer(
                a.target.hi_array - shrink, u
            )
            noise = draw(st.sampled_from([0.0, 0.02, 0.3])) if mode == "near" else 0.0
            lo[:, 1:-1] += rng.normal(0.0, noise, size=(dim, n - 1))
            hi[:, 1:-1] += rng.normal(0.0, noise, size=(dim, n - 1))
        tubes[a.name] = Tube(lo, hi, horizon)
    return scn, TubeSet(tubes)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_verifier_agrees_with_dense_evaluation(case):
    scn, tubes = case
    check_against_dense(scn, tubes, verify(scn, tubes))


def test_property_generator_reaches_both_outcomes():
    """The random cases include tube sets that pass, so property (a) is not vacuous."""
    outcomes = set()
    for seed in range(40):
        scn, tubes = _seeded_case(seed)
        rep = verify(scn, tubes)
        check_against_dense(scn, tubes, rep)
        outcomes.add(rep.ok)
    assert outcomes == {True, False}


def _seeded_case(seed: int):
    """A deterministic case of the generator's 'near' family (no hypothesis needed)."""
    rng = np.random.default_rng(seed)
    agents = [
        AgentSpec(
            f"a{j}",
            Box((2.0 * j + 0.5, 0.3), (2.0 * j + 1.0, 0.8)),
            Box((2.0 * j + 0.5, 5.2), (2.0 * j + 1.0, 5.7)),
        )
        for j in range(3)
    ]
    ob = Obstacle(
        Box((rng.uniform(0, 5), 2.5), (rng.uniform(5.1, 6.5), 3.0)),
        velocity=(rng.uniform(-0.3, 0.3), 0.0),
        active=(rng.uniform(0, 5), rng.uniform(5.5, 12)),
    )
    scn = _scenario(agents, [ob] if seed % 2 else [], r=0.05)
    tubes = {}
    for a in agents:
        u = np.linspace(0.0, 1.0, 4)
        lo = np.outer(a.start.lo_array + 0.05, 1 - u) + np.outer(a.target.lo_array + 0.05, u)
        hi = np.outer(a.start.hi_array - 0.05, 1 - u) + np.outer(a.target.hi_array - 0.05, u)
        lo[:, 1:-1] += rng.normal(0, 0.3, size=(2, 2))
        tubes[a.name] = Tube(lo, hi, T)
    return scn, TubeSet(tubes)


def test_report_margins_per_kind_and_clearance():
    from stt_env import get_scenario, paper_tubes, verify

    s = get_scenario("omni4", agent_radius=0.0)
    rep = verify(s, paper_tubes("omni4"))
    assert set(rep.margins) == {"start", "target", "arena", "width", "obstacle", "collision"}
    assert rep.margin == min(rep.margins.values())
    assert rep.clearance == min(rep.margins["obstacle"], rep.margins["collision"])
    # every per-kind margin is the smallest slack of a condition of that kind: a violated kind is
    # negative
    kinds = {v.kind for v in rep.violations}
    assert all(rep.margins[k] < 0 for k in kinds)
    assert all(rep.margins[k] >= -rep.tol for k in set(rep.margins) - kinds)


def test_report_to_dict_is_json_ready_and_consistent():
    import json

    from stt_env import get_scenario, paper_tubes, verify

    rep = verify(get_scenario("drone4", agent_radius=0.0), paper_tubes("drone4"))
    d = json.loads(json.dumps(rep.to_dict()))
    assert d == {
        "ok": False,
        "margin": rep.margin,
        "checked": rep.checked,
        "violations": len(rep.violations),
        "tol": rep.tol,
        "summary": rep.summary(),
    }


def test_the_tube_held_at_t_c_is_checked_against_boxes_during_the_stay():
    """Issue 13: verify() covers [0, t_c + stay_time]; a box that switches on after t_c
    over where a tube ended is an obstacle violation (the target violation is separate)."""
    late = Obstacle(Box((3.5, 4.6), (4.3, 5.4)), active=(10.5, 20.0))
    short = _line(
        np.array([0.8, 0.8]), np.array([1.2, 1.2]), np.array([3.8, 4.8]), np.array([4.2, 5.2])
    )
    sc = _scenario([AgentSpec("a", SW, NE)], [late])
    assert {v.kind for v in verify(sc, {"a": short}).violations} == {"target"}
    rep = verify(dataclasses.replace(sc, stay_time=2.0), {"a": short})
    hits = [v for v in rep.violations if v.kind == "obstacle"]
    assert len(hits) == 1 and hits[0].obstacle == 0 and 10.5 <= hits[0].time <= 12.0
    assert hits[0].amount == pytest.approx(0.5, abs=1e-9)
    assert verify(
        dataclasses.replace(sc, stay_time=2.0), {"a": _diag()}
    ).ok  # ends inside the clear target
