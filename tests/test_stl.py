"""STL tasks (issue 19): the language, the semantics against rtamt, the continuous-time
tube check with one mutation per clause kind, MILP synthesis and STT rollouts."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from stt_env import bernstein, stl
from stt_env.geometry import Box
from stt_env.scenarios import Scenario
from stt_env.stl.rtamt_text import rtamt_formula, variables
from stt_env.stl.tube_check import check_clause
from stt_env.tubes import Tube
from stt_env.verification import verify


def B(lo, hi):
    """A box as scenario JSON."""
    return {"lo": list(lo), "hi": list(hi)}


#: One spec per clause kind (2-D, 5 m arena, 10 s), all feasible from the start box below.
KIND_SPECS = {
    "reach": [{"reach": B((2.0, 0.2), (3.0, 1.2)), "within": [3.0, 5.0]}],
    "reach_stay": [{"reach": B((2.0, 0.2), (3.0, 1.2)), "within": [3.0, 5.0], "stay_for": 1.0}],
    "stay": [{"stay": B((1.5, 0.1), (4.0, 2.0)), "during": [4.0, 6.0]}],
    "stay_union": [
        {"stay": [B((0.1, 0.1), (1.5, 1.5)), B((1.3, 0.1), (3.0, 1.5))], "during": [0.0, 6.0]}
    ],
    "avoid": [{"avoid": B((1.5, 0.0), (3.0, 2.5)), "during": [0.0, 10.0]}],
    "until": [{"avoid": B((3.4, 3.4), (4.9, 4.9)), "until": B((3.8, 0.3), (4.6, 1.2))}],
    "either": [
        {
            "either": [
                {"stay": B((3.5, 0.2), (4.8, 1.5)), "during": [6.0, 7.0]},
                {"stay": B((0.2, 3.5), (1.5, 4.8)), "during": [6.0, 7.0]},
            ]
        }
    ],
}


def _scenario(spec, n_agents: int = 1, **kw) -> Scenario:
    agents = [
        {
            "name": "A",
            "start": B((0.2, 0.2), (0.7, 0.7)),
            "target": B((4.0, 4.0), (4.6, 4.6)),
            "spec": spec,
        }
    ]
    if n_agents > 1:
        agents.append(
            {"name": "B", "start": B((4.2, 0.2), (4.7, 0.7)), "target": B((0.3, 4.0), (0.9, 4.6))}
        )
    data = {
        "name": "stl_test",
        "dynamics": "omni",
        "arena": B((0, 0), (5, 5)),
        "horizon": 10.0,
        "dt": 0.02,
        "agent_radius": 0.1,
        "disturbance": 0.02,
        "agents": agents,
        **kw,
    }
    return Scenario.from_dict(data)


# -- the language ------------------------------------------------------------------------------
def test_spec_round_trips_and_digest_of_tras_unchanged():
    sc = _scenario(
        KIND_SPECS["reach_stay"]
        + KIND_SPECS["until"]
        + KIND_SPECS["either"]
        + KIND_SPECS["stay_union"]
    )
    again = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    assert again == sc and again.digest() == sc.digest()
    data = sc.to_dict()
    data["agents"] = [{k: v for k, v in a.items() if k != "spec"} for a in data["agents"]]
    tras = Scenario.from_dict(data)
    assert tras.agents[0].spec == () and "spec" not in json.dumps(tras.to_dict())
    assert tras.digest() != sc.digest()


def test_target_without_spec_is_the_tras_pair():
    sc = _scenario(KIND_SPECS["reach"], stay_time=2.0)
    target = sc.agents[0].target
    clauses = stl.agent_clauses(sc, "A")
    assert clauses[:2] == (stl.Reach((target,), (10.0, 10.0)), stl.Stay((target,), (10.0, 12.0)))
    assert clauses[2:] == sc.agents[0].spec
    assert stl.spec_horizon(clauses) == sc.end_time


BAD = [
    ({"reach": B((2, 0.2), (3, 1.2)), "within": [5, 3]}, "spec[1].within", "b < a"),
    ({"reach": B((2, 0.2), (3, 1.2)), "within": [-1, 3]}, "spec[1].within", "before 0"),
    ({"reach": B((2, 0.2), (3, 1.2)), "within": [1, 3], "soon": 1}, "spec[1].soon", "unknown key"),
    (
        {"reach": B((2, 0.2), (3, 1.2)), "within": [1, 3], "stay_for": -1},
        "spec[1].stay_for",
        ">= 0",
    ),
    ({"either": []}, "spec[1].either", "non-empty"),
    ({"stay": B((2, 0.2, 0), (3, 1.2, 1)), "during": [1, 3]}, "spec[1].stay", "3-D"),
    ({"avoid": B((2, 0.2), (3, 1.2))}, "spec[1].during", "missing"),
    ({"reach": B((2, 0.2), (3, 1.2)), "within": [1, 30]}, "spec[1].within", "ends at 10"),
    ({"reach": B((2, 0.2), (3, 1.2))}, "spec[1].within", "missing"),
    ({"go": B((2, 0.2), (3, 1.2))}, "spec[1]", "none of the keys"),
    ({"reach": B((2.0, 2.0), (2.5, 2.5)), "within": [1, 3]}, "spec[1].reach", "unsafe box 0"),
    ({"reach": B((4.95, 4.5), (5.0, 5.0)), "within": [1, 3]}, "spec[1].reach", "outside the arena"),
    ({"stay": B((1.0, 1.0), (1.05, 2.0)), "during": [1, 3]}, "spec[1].stay", "min_width"),
    (
        {"either": [{"either": [{"either": [{"either": [KIND_SPECS["reach"][0]]}]}]}]},
        "spec[1].either",
        "deeper",
    ),
    ({"avoid": [B((2, 0.2), (3, 1.2))], "during": [0, 1]}, "spec[1].avoid", "one box"),
    ({"reach": B((2, 0.2), (3, 1.2)), "within": [1, "3"]}, "spec[1].within[1]", "number"),
]


@pytest.mark.parametrize("clause, where, what", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_malformed_spec_refused_in_one_line(clause, where, what):
    obstacles = [{"lo": [1.9, 1.9], "hi": [2.6, 2.6]}]
    data = _scenario(KIND_SPECS["reach"]).to_dict() | {"obstacles": obstacles}
    data["agents"][0]["spec"] = KIND_SPECS["reach"] + [clause]
    with pytest.raises(ValueError) as exc:
        Scenario.from_dict(data)
    msg = str(exc.value)
    assert "\n" not in msg and "agent 'A'" in msg and where in msg and what in msg, msg


def test_clause_objects_are_frozen_and_checked():
    c = stl.Reach((Box((0, 0), (1, 1)),), (1.0, 2.0))
    with pytest.raises(AttributeError):
        c.window = (0.0, 1.0)
    with pytest.raises(ValueError, match="b < a"):
        stl.Stay((Box((0, 0), (1, 1)),), (2.0, 1.0))
    with pytest.raises(ValueError, match="non-empty"):
        stl.Either(())


# -- semantics against rtamt ---------------------------------------------------------------------
def _rtamt_robustness(clauses, t, y, dt):
    rt = pytest.importorskip("rtamt")
    spec = rt.StlDiscreteTimeSpecification()
    for v in variables(y.shape[1]):
        spec.declare_var(v, "float")
    spec.declare_var("out", "float")
    spec.set_sampling_period(dt, "s", 0.1)
    spec.spec = "out = " + rtamt_formula(clauses)
    spec.parse()
    trace = {"time": t.tolist(), **{f"x{i}": y[:, i].tolist() for i in range(y.shape[1])}}
    return float(spec.evaluate(trace)[0][1])


def _agree(clauses, t, y, dt):
    """Robustness equal to rtamt's within 1e-9 m; verdicts equal wherever |robustness| > 1e-9."""
    ours, theirs = stl.robustness(clauses, t, y), _rtamt_robustness(clauses, t, y, dt)
    assert ours == pytest.approx(theirs, abs=1e-9)
    if abs(ours) > 1e-9:
        assert stl.verdict(clauses, t, y) == (theirs > 0)
    return ours


@pytest.mark.parametrize("kind", sorted(KIND_SPECS))
def test_semantics_equal_rtamt_on_random_walks(kind):
    clauses = stl.parse_spec(KIND_SPECS[kind], "A", 2)
    dt = 0.1
    t = np.arange(101) * dt
    signs = []
    for seed in range(25):
        rng = np.random.default_rng(seed)
        y = np.clip(
            np.cumsum(rng.normal(0, 0.25, (101, 2)), axis=0) + rng.uniform(0.3, 4.7, 2), 0, 5
        )
        signs.append(_agree(clauses, t, y, dt) > 0)
    assert not all(signs)  # random walks break the clause at least once


# -- the tube check over continuous time: hand-made tubes and one mutation per kind ---------------
def _moving_tube(x0: float, v: float, T: float = 10.0, y=(0.2, 0.8), w: float = 0.4) -> Tube:
    """A 0.4 m wide tube moving along x at v m/s from [x0, x0 + w], fixed in y (degree 1)."""
    lower = [[x0, x0 + v * T], [y[0], y[0]]]
    upper = [[x0 + w, x0 + w + v * T], [y[1], y[1]]]
    return Tube(np.array(lower), np.array(upper), T)


# the tube [0.5 t, 0.5 t + 0.4] is inside [2, 3] for t in [4, 5.2], clear of it (by r = 0.1) before
# 3.4
TUBE = _moving_tube(0.0, 0.5)
BOX = Box((2.0, 0.0), (3.0, 1.0))
R = 0.1


def _holds(clause) -> bool:
    return check_clause(clause, TUBE, R, 10.0).lower >= -1e-9


def test_reach_window_missed_by_50ms_is_caught():
    assert _holds(stl.Reach((BOX,), (5.15, 6.0)))
    assert not _holds(stl.Reach((BOX,), (5.25, 6.0)))  # the tube leaves at 5.2: 50 ms late
    assert _holds(stl.Reach((BOX,), (3.0, 4.0)))
    assert not _holds(stl.Reach((BOX,), (3.0, 3.95)))  # 50 ms early


def test_stay_box_left_for_50ms_is_caught():
    assert _holds(stl.Stay((BOX,), (4.0, 5.2)))
    assert not _holds(stl.Stay((BOX,), (4.0, 5.25)))  # out of the box for the last 50 ms
    stones = (Box((0.0, 0.0), (1.6, 1.0)), Box((1.0, 0.0), (2.6, 1.0)))  # overlap > tube width
    assert _holds(stl.Stay(stones, (0.0, 4.4)))
    assert not _holds(stl.Stay(stones, (0.0, 4.45)))  # beyond the last stone for 50 ms
    gap = (Box((0.0, 0.0), (1.2, 1.0)), Box((1.25, 0.0), (2.6, 1.0)))  # stones 5 cm apart
    assert not _holds(stl.Stay(gap, (0.0, 4.0)))


def test_reach_stay_for_cut_short_is_caught():
    assert _holds(stl.Reach((BOX,), (3.0, 4.5), stay_for=1.15))
    assert not _holds(stl.Reach((BOX,), (3.0, 4.5), stay_for=1.25))


def test_avoid_entered_50ms_inside_the_window_is_caught():
    # the tube inflated by r = 0.1 meets x = 2 at t = 3.0
    assert _holds(stl.Avoid(BOX, (0.0, 2.95)))
    assert not _holds(stl.Avoid(BOX, (0.0, 3.05)))
    assert _holds(stl.Avoid(BOX, (6.3, 10.0)))  # clear of it again by 6.2 + 0.2


def test_door_entered_before_its_key_is_caught():
    key = Box((3.5, 0.0), (4.5, 1.0))  # the tube is in it over [7, 8.2]
    assert not _holds(stl.AvoidUntil(BOX, key))  # the door [2, 3] comes first
    early_key = Box((0.9, 0.0), (1.8, 1.0))  # in it over [1.8, 2.8], before the door
    assert _holds(stl.AvoidUntil(BOX, early_key))
    assert not _holds(
        stl.AvoidUntil(Box((0.8, 0.0), (0.85, 1.0)), early_key)
    )  # met at t = 1.0 < 1.8


def test_either_needs_one_branch():
    ok, bad = stl.Stay((BOX,), (4.0, 5.0)), stl.Stay((BOX,), (0.0, 1.0))
    assert _holds(stl.Either((bad, ok)))
    assert not _holds(stl.Either((bad, stl.Reach((BOX,), (8.0, 9.0)))))
    res = check_clause(stl.Either((bad, ok)), TUBE, R, 10.0)
    assert res.witness["branch"] == 1


def _shifted(tube: Tube, delta: float) -> Tube:
    """The tube delayed by ``delta`` seconds (held at its start before), exactly: p(t - delta)."""
    T = tube.horizon
    out = []
    for c in (tube.lower, tube.upper):
        rows = []
        for row in c:
            power = bernstein.bernstein_to_power(row)  # in s = t / T
            shifted = np.zeros_like(power)
            for k, a in enumerate(power):  # sum a_k (s - d)^k
                shifted[: k + 1] += a * P.polypow([-delta / T, 1.0], k)[: k + 1]
            rows.append(bernstein.power_to_bernstein(shifted))
        out.append(np.array(rows))
    return Tube(out[0], out[1], T)


# -- synthesis ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def synthesised():
    from stt_env.synthesis import synthesize

    out = {}
    for kind, spec in KIND_SPECS.items():
        sc = _scenario(spec, n_agents=2)
        out[kind] = (sc, synthesize(sc))
    return out


@pytest.mark.parametrize("kind", sorted(KIND_SPECS))
def test_milp_tubes_verify_with_witnesses(synthesised, kind):
    sc, ts = synthesised[kind]
    report = verify(sc, ts)
    assert report.ok, report.summary()
    assert "spec" in report.margins and report.margins["spec"] >= -1e-9
    assert ts.certificate["stl"]["A"] and len(ts.certificate["stl"]["A"]) == len(sc.agents[0].spec)


def test_delayed_tube_breaks_an_instant_reach(synthesised):
    """A synthesised tube delayed by 50 ms misses a reach window of one instant."""
    sc, ts = synthesised["reach"]
    t_star = ts.certificate["stl"]["A"][0]["time"]
    instant = stl.Reach(sc.agents[0].spec[0].boxes, (t_star, t_star))
    tube = ts["A"]
    assert check_clause(instant, tube, R, sc.end_time).lower >= -1e-9
    inside = check_clause(instant, tube, R, sc.end_time).value
    late = _shifted(tube, 0.05)
    moved = abs(late.bounds(t_star)[0] - tube.bounds(t_star)[0]).max()
    assert moved > inside  # the tube moves more than its depth in the box in 50 ms
    assert check_clause(instant, late, R, sc.end_time).lower < -1e-9


def test_z3_refuses_stl():
    from stt_env.synthesis import synthesize

    with pytest.raises(ValueError, match="z3 backend .*T-RAS only.*'A'"):
        synthesize(_scenario(KIND_SPECS["reach"]), backend="z3")


def test_unreachable_window_named_before_any_solve():
    from stt_env.synthesis import InfeasibleSpecError, synthesize

    spec = [{"reach": B((4.0, 0.2), (4.8, 1.0)), "within": [0.5, 1.0]}]  # 3.3 m in 1 s at 1 m/s
    with pytest.raises(InfeasibleSpecError, match=r"agent 'A': spec\[0\] reach") as exc:
        synthesize(_scenario(spec))
    assert exc.value.conflicts == ["A spec[0]"]


def test_walled_off_either_named_before_any_solve():
    from stt_env.synthesis import InfeasibleSpecError, synthesize

    ring = [
        B((1.6, 1.6), (3.4, 1.8)),
        B((1.6, 3.2), (3.4, 3.4)),
        B((1.6, 1.6), (1.8, 3.4)),
        B((3.2, 1.6), (3.4, 3.4)),
    ]  # a closed room around [1.8, 3.2]^2
    inside = {"reach": B((2.2, 2.2), (2.8, 2.8)), "within": [2.0, 8.0]}
    far = {"reach": B((4.0, 0.2), (4.8, 1.0)), "within": [0.5, 1.0]}
    sc = _scenario([{"either": [inside, far]}], obstacles=ring)
    with pytest.raises(
        InfeasibleSpecError, match=r"spec\[0\] either: every branch: static unsafe"
    ) as exc:
        synthesize(sc)
    assert exc.value.conflicts == ["A spec[0]"]


@pytest.mark.parametrize("kind", sorted(KIND_SPECS))
def test_stt_rollouts_satisfy_the_spec_and_agree_with_rtamt(synthesised, kind):
    from stt_env.evaluation import evaluate

    sc, ts = synthesised[kind]
    res = evaluate("stt", sc, episodes=2, seed=0, record_trajectories=True, tubes=ts)
    for rec in res.records:
        traj = rec.trajectory
        t = np.arange(traj.shape[0]) * sc.dt
        clauses = stl.agent_clauses(sc, "A")
        assert stl.verdict(clauses, t, traj[:, 0]), kind
        assert _agree(sc.agents[0].spec, t, traj[:, 0], sc.dt) > 0


@pytest.mark.parametrize("policy", ["go_to_goal", "random"])
def test_baseline_rollouts_agree_with_rtamt(synthesised, policy):
    from stt_env.evaluation import evaluate

    for kind in ("reach_stay", "until", "either", "stay_union"):
        sc, ts = synthesised[kind]
        res = evaluate(policy, sc, episodes=1, seed=3, record_trajectories=True, tubes=ts)
        traj = res.records[0].trajectory
        t = np.arange(traj.shape[0]) * sc.dt
        _agree(sc.agents[0].spec, t, traj[:, 0], sc.dt)


def test_copy_of_spec_agent_is_equal():
    sc = _scenario(KIND_SPECS["either"])
    assert copy.deepcopy(sc) == sc


# -- the environment's monitor -------------------------------------------------------------------
def _episode(sc, ts, policy: str, seed: int = 1):
    from baselines import make_policy
    from stt_env import parallel_env

    env = parallel_env(sc, tubes=ts)
    pol = make_policy(policy, seed=0) if policy == "random" else make_policy(policy)
    obs, infos = env.reset(seed=seed)
    pol.reset(env)
    traj, steps = [env.positions.copy()], [(obs, infos)]
    while env.agents:
        obs, _, _, _, infos = env.step(pol.act(obs))
        traj.append(env.positions.copy())
        steps.append((obs, infos))
    return env, np.array(traj), steps


@pytest.mark.parametrize("kind", ["reach_stay", "until", "either", "stay_union"])
@pytest.mark.parametrize("policy", ["stt", "go_to_goal", "random"])
def test_env_infos_equal_the_offline_semantics_every_step(synthesised, kind, policy):
    sc, ts = synthesised[kind]
    _env, traj, steps = _episode(sc, ts, policy)
    clauses = stl.agent_clauses(sc, "A")
    t = np.arange(traj.shape[0]) * sc.dt
    for k in (
        1,
        len(steps) // 3,
        len(steps) // 2,
        len(steps) - 1,
    ):  # "so far" = the prefix's semantics
        info = steps[k][1]["A"]
        assert info["spec_robustness"] == pytest.approx(
            stl.robustness(clauses, t[: k + 1], traj[: k + 1, 0]), abs=1e-12
        )
        safe = info["unsafe_steps"] == 0 and info["agent_collisions"] == 0
        assert info["spec_satisfied"] == (
            safe and stl.verdict(clauses, t[: k + 1], traj[: k + 1, 0])
        )
    final = steps[-1][1]["A"]
    assert final["spec_satisfied"] == (
        final["tras_satisfied"] and stl.verdict(sc.agents[0].spec, t, traj[:, 0])
    )
    if policy == "stt":
        assert final["spec_satisfied"] and final["tube_violations"] == 0
    _agree(sc.agents[0].spec, t, traj[:, 0], sc.dt)


@pytest.mark.parametrize("policy", ["go_to_goal", "random"])
def test_tras_scenarios_keep_tras_satisfied_equal_to_spec_satisfied(policy):
    from stt_env.scenarios import get_scenario
    from stt_env.synthesis import reference_tubes

    sc = get_scenario("omni4")
    _, _, steps = _episode(sc, reference_tubes(sc), policy)
    for obs, infos in steps:
        for info in infos.values():
            assert info["spec_satisfied"] == info["tras_satisfied"]


def test_goal_fields_follow_the_earliest_unmet_goal(synthesised):
    sc, ts = synthesised["until"]
    env, _traj, steps = _episode(sc, ts, "stt")
    lay = env.observation_layout("A")
    key, target = sc.agents[0].spec[0].key, sc.agents[0].target
    first = steps[0][0]["A"]
    assert np.allclose(first[lay["goal_center"]], key.center)  # the key comes first
    assert np.allclose(first[lay["goal_half_size"]], key.half_size)
    last = steps[-1][0]["A"]
    assert np.allclose(last[lay["goal_center"]], target.center)  # then the target
    assert np.allclose(last[lay["goal_window"]], [1.0, 1.0])
    sc0, ts0 = synthesised["reach"]
    env0, _, steps0 = _episode(sc0, ts0, "go_to_goal")
    lay0 = env0.observation_layout("A")
    assert np.allclose(steps0[0][0]["A"][lay0["goal_window"]], np.array([3.0, 5.0]) / sc0.horizon)
    assert np.allclose(
        steps0[0][0]["B"][lay0["goal_center"]], sc0.agents[1].target.center
    )  # no spec: target


def test_an_either_of_stays_is_a_goal_at_its_nearest_branch():
    from stt_env.stl.monitor import SpecMonitor

    sc = _scenario(KIND_SPECS["either"])
    first, second = (Box.from_dict(c["stay"]) for c in KIND_SPECS["either"][0]["either"])
    mon = SpecMonitor(sc, 2, sc.horizon)
    mon.reset(np.arange(2))
    pos = np.array([[[3.0, 1.0]], [[1.0, 3.0]]])  # env 0 nearer the first branch, env 1 the second
    mon.update(np.arange(2), pos, np.zeros(2), np.zeros((2, 1)), np.ones((2, 1), bool))
    assert np.allclose(mon.goal_lo[0, 0], first.lo) and np.allclose(mon.goal_hi[0, 0], first.hi)
    assert np.allclose(mon.goal_lo[1, 0], second.lo) and np.allclose(mon.goal_hi[1, 0], second.hi)
    assert np.allclose(mon.goal_window[:, 0], [6.0, 7.0])  # the branches' window, not t_c's


def test_tras_scenarios_have_no_goal_fields():
    from stt_env import parallel_env

    assert "goal_center" not in parallel_env("omni4").observation_layout("R1")


def test_dense_reward_progress_uses_the_active_goal(synthesised):
    from stt_env import parallel_env

    sc, ts = synthesised["reach"]
    env = parallel_env(sc, tubes=ts)
    env.reset(seed=0)
    start = env.positions[0].copy()
    goal = sc.agents[0].spec[0].boxes[0].center  # the reach box, not the target
    world = (goal - start) / np.linalg.norm(goal - start)
    th = float(env.headings[0])
    body = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]]) @ world
    _, rew, _, _, infos = env.step(
        {"A": np.array([*body, 0.0], np.float32), "B": np.zeros(3, np.float32)}
    )
    end = env.positions[0]
    info = infos["A"]
    steps = sc.horizon_steps
    penalty = (info["contact"] != 0) + info["unsafe"] + (not info["in_tube"])
    d0, d1 = np.linalg.norm(goal - start), np.linalg.norm(goal - end)
    assert rew["A"] == pytest.approx((d0 - d1) / d0 - penalty / steps, rel=1e-6)
    t0, t1 = (np.linalg.norm(sc.agents[0].target.center - p) for p in (start, end))
    assert (d0 - d1) / d0 != pytest.approx((t0 - t1) / t0, rel=1e-3)
