"""The paper-faithful z3 backend (eq. (9)) and Algorithm 1 (reverse-Weibull Lipschitz estimates)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from stt_env.geometry import Box
from stt_env.paper import paper_tubes
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, get_scenario
from stt_env.synthesis import InfeasibleSpecError, SynthesisTimeout, synthesize
from stt_env.synthesis.lipschitz import (
    combined_lipschitz,
    estimate_lipschitz,
    exact_lipschitz,
    theorem_3_2,
)
from stt_env.synthesis.z3_sop import sample_scenario, synthesize_z3
from stt_env.tubes import Tube, TubeSet
from stt_env.verification import verify


def swap2(**kw) -> Scenario:
    """Two robots swapping sides of a 3 m x 3 m arena around a central box."""
    return Scenario(
        "swap2",
        "omni",
        Box((0.0, 0.0), (3.0, 3.0)),
        10.0,
        0.02,
        (
            AgentSpec("A", Box((0.1, 1.25), (0.6, 1.75)), Box((2.4, 1.25), (2.9, 1.75))),
            AgentSpec("B", Box((2.4, 1.25), (2.9, 1.75)), Box((0.1, 1.25), (0.6, 1.75))),
        ),
        (Obstacle(Box((1.2, 1.2), (1.8, 1.8))),),
        agent_radius=0.1,
        **kw,
    )


def corridor() -> Scenario:
    """Two robots that must pass each other in a corridor too narrow for two tubes and 2r."""
    return Scenario(
        "corridor",
        "omni",
        Box((0.0, 0.0), (3.0, 0.75)),
        10.0,
        0.02,
        (
            AgentSpec("A", Box((0.15, 0.15), (0.55, 0.55)), Box((2.45, 0.15), (2.85, 0.55))),
            AgentSpec("B", Box((2.45, 0.15), (2.85, 0.55)), Box((0.15, 0.15), (0.55, 0.55))),
        ),
        agent_radius=0.15,
    )


@pytest.fixture(scope="module")
def swap_tubes() -> TubeSet:
    return synthesize(swap2(), backend="z3")


# -- the SOP result ------------------------------------------------------------------------
def test_swap2_tubes_verify_and_match_start_and_target(swap_tubes):
    sc = swap2()
    assert swap_tubes.scenario_digest == sc.digest()
    assert verify(sc, swap_tubes).ok
    for spec in sc.agents:
        lo, hi = swap_tubes[spec.name].bounds(0.0)
        np.testing.assert_allclose(lo, spec.start.lo_array, atol=1e-12)
        np.testing.assert_allclose(hi, spec.start.hi_array, atol=1e-12)
        lo, hi = swap_tubes[spec.name].bounds(sc.horizon)
        np.testing.assert_allclose(lo, spec.target.lo_array, atol=1e-12)
        np.testing.assert_allclose(hi, spec.target.hi_array, atol=1e-12)


def test_swap2_certificate_is_consistent(swap_tubes):
    sc = swap2()
    c = swap_tubes.certificate
    assert c["backend"] == "z3" and c["degree"] == 2
    assert c["eta"] <= 0
    report = verify(sc, swap_tubes)
    assert c["verified"] == report.ok == c["verification"]["ok"]
    assert c["verification"]["margin"] == pytest.approx(report.margin)
    assert c["margin"] == -c["eta"]
    assert c["epsilon"] == max(c["epsilon_time"], c["epsilon_unsafe"])
    est, exact = c["lipschitz"]["estimated"], c["lipschitz"]["exact"]
    # Theorem 3.2 recomputed from the recorded fields
    big_l = max(
        est["lower"], est["upper"], est["lower"] + est["upper"], est["lower"] + 1, est["upper"] + 1
    )
    assert est["L"] == pytest.approx(big_l)
    assert c["theorem_3_2_value"] == pytest.approx(c["eta"] + big_l * c["epsilon"])
    assert c["theorem_3_2"] == (c["eta"] + big_l * c["epsilon"] <= 0)
    assert c["theorem_3_2_exact"] == (c["eta"] + exact["L"] * c["epsilon"] <= 0)
    assert exact["L"] == pytest.approx(combined_lipschitz(exact["lower"], exact["upper"]))
    # the exact constants are those of the returned tubes
    assert exact["lower"] == pytest.approx(max(t.lipschitz("lower") for t in swap_tubes.values()))
    assert exact["upper"] == pytest.approx(max(t.lipschitz("upper") for t in swap_tubes.values()))
    # Algorithm 1 is within a few % of the exact constant and not wildly above it
    for side in ("lower", "upper"):
        assert est[side] == pytest.approx(exact[side], rel=0.03)
    assert c["samples"]["unsafe"] > 0 and c["samples"]["times"] > 0
    json.dumps(c)  # JSON-ready
    assert TubeSet.from_json(swap_tubes.to_json()) == swap_tubes


def test_sampled_constraints_hold_with_margin_eta(swap_tubes):
    """At every unsafe sample some side of the tube clears the point by at least -eta*."""
    sc = swap2()
    eta = swap_tubes.certificate["eta"]
    samples = sample_scenario(
        sc, swap_tubes.certificate["epsilon"], swap_tubes.certificate["sampling"]
    )
    pts = samples.unsafe_array()
    for name in sc.agent_names:
        lo, hi = swap_tubes[name].bounds(pts[:, 0])
        clearance = np.maximum(lo - pts[:, 1:], pts[:, 1:] - hi).max(axis=1)
        assert clearance.min() >= -eta - 1e-9


def test_same_inputs_same_tubes():
    kw = dict(degree=2, sampling="faces", epsilon=0.3, require_verified=False)
    assert synthesize_z3(swap2(), **kw) == synthesize_z3(swap2(), **kw)


def test_unverified_result_is_refused_unless_asked_for():
    """Coarse face samples let the tube slip past the box between samples: verify() catches it."""
    kw = dict(degree=2, sampling="faces", epsilon=0.3)
    with pytest.raises(InfeasibleSpecError, match="fail verify"):
        synthesize_z3(swap2(), **kw)
    ts = synthesize_z3(swap2(), require_verified=False, **kw)
    assert ts.certificate["verified"] is False and not verify(swap2(), ts).ok
    assert ts.certificate["theorem_3_2"] is False  # Theorem 3.2 does not vouch for it either


# -- errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "degree", [0, -1, 2.5, "2", True, 99, {"A": 2}, {"A": 2, "B": 0}, {"A": 2, "B": 2, "C": 2}]
)
def test_bad_degree_raises_value_error(degree):
    with pytest.raises(ValueError, match="degree"):
        synthesize_z3(swap2(), degree=degree)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"sampling": "corners"}, "sampling"),
        ({"arena": "walls"}, "arena"),
        ({"delta": -1.0}, "delta"),
        ({"time_limit": 0}, "time_limit"),
        ({"epsilon": 0.001}, "max_constraints"),
        ({"epsilon": 0.1, "max_constraints": 1000}, "max_constraints"),
    ],
)
def test_bad_options_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        synthesize_z3(swap2(), **kwargs)


def test_infeasible_spec_raises_with_conflicts_and_degrees_tried():
    with pytest.raises(InfeasibleSpecError) as info:
        synthesize_z3(corridor())
    err = info.value
    assert [t["degree"] for t in err.tried] == [2, 3]
    assert all(t["eta"] > 0 for t in err.tried)
    assert err.conflicts and all("A/B" in c for c in err.conflicts)
    assert "eta* <= 0" in str(err)


def test_time_limit_raises_synthesis_timeout():
    with pytest.raises(SynthesisTimeout):
        synthesize_z3(swap2(), degree=3, epsilon=0.15, time_limit=0.3)


# -- sampling (eq. (8)) --------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["full", "faces"])
def test_samples_cover_the_augmented_unsafe_set_within_epsilon(mode):
    sc = get_scenario("omni4_dynamic")
    samples = sample_scenario(sc, 0.3, mode)
    assert samples.epsilon <= 0.3 + 1e-12
    pts = samples.unsafe_array()
    rng = np.random.default_rng(1)
    r = sc.agent_radius
    for k, ob in enumerate(sc.obstacles):
        mine = pts[np.array([kk == k for _, _, kk in samples.unsafe])]
        t = rng.uniform(0.0, sc.horizon, 400)
        u = rng.uniform(size=(400, sc.dim))
        lo, hi = ob.box.lo_array - r, ob.box.hi_array + r
        y = lo + u * (hi - lo)
        if mode == "faces":  # project every point onto a random face
            axis = rng.integers(0, sc.dim, 400)
            side = rng.integers(0, 2, 400)
            y[np.arange(400), axis] = np.where(side == 0, lo[axis], hi[axis])
        y = y + np.outer(t, ob.velocity)
        q = np.column_stack([t, y])
        dist = np.sqrt(((q[:, None, :] - mine[None, :, :]) ** 2).sum(-1)).min(axis=1)
        assert dist.max() <= samples.epsilon_unsafe + 1e-9
    times = np.array([float(x) for x in samples.times])
    grid = np.linspace(0.0, sc.horizon, 1001)
    assert np.abs(grid[:, None] - times[None, :]).min(axis=1).max() <= samples.epsilon_time + 1e-12


def test_unsafe_samples_only_while_active_and_where_the_box_is():
    sc = get_scenario("omni4", agent_radius=0.1)
    sc = Scenario(
        sc.name,
        sc.dynamics,
        sc.arena,
        sc.horizon,
        sc.dt,
        sc.agents,
        (Obstacle(Box((2.0, 2.0), (2.5, 2.5)), velocity=(0.1, 0.0), active=(2.0, 6.0)),),
        agent_radius=0.1,
    )
    for mode in ("full", "faces"):
        pts = sample_scenario(sc, 0.3, mode).unsafe_array()
        assert pts[:, 0].min() >= 2.0 and pts[:, 0].max() <= 6.0
        x_lo = 2.0 - 0.1 + 0.1 * pts[:, 0]
        x_hi = 2.5 + 0.1 + 0.1 * pts[:, 0]
        assert np.all(pts[:, 1] >= x_lo - 1e-12) and np.all(pts[:, 1] <= x_hi + 1e-12)


# -- Algorithm 1 -----------------------------------------------------------------------------
def test_lipschitz_estimates_match_exact_constants_of_the_paper_tubes():
    tubes = paper_tubes("omni4")
    est = estimate_lipschitz(tubes, seed=3)
    lo, hi = exact_lipschitz(tubes)
    # the paper reports 3.946 and 3.871 from Algorithm 1
    assert est.lower == pytest.approx(lo, rel=0.01) and est.upper == pytest.approx(hi, rel=0.01)
    assert est.lower <= lo * 1.05 and est.upper <= hi * 1.05
    for name, tube in tubes.items():
        for side in ("lower", "upper"):
            # never below the largest slope actually observed
            assert all(
                e >= m - 1e-12 for e, m in zip(est.per_agent[name][side], est.max_slope[name][side])
            )
            assert max(est.max_slope[name][side]) <= tube.lipschitz(side) + 1e-9
    # R1's lower boundary is constant in y: its fit is degenerate and falls back, saying so
    assert any(f.startswith("R1 lower dim 1") for f in est.fallbacks)
    assert estimate_lipschitz(tubes, seed=3) == est


def test_theorem_3_2_and_combined_constant():
    assert combined_lipschitz(3.946, 3.871) == pytest.approx(7.817)
    holds, value = theorem_3_2(-0.05, 3.946, 3.871, 0.002)  # the paper's numbers
    assert holds and value == pytest.approx(-0.0344, abs=1e-4)
    assert combined_lipschitz(0.2, 0.1) == pytest.approx(1.2)
    assert theorem_3_2(-0.01, 1.0, 1.0, 0.1) == (False, pytest.approx(0.19))


@pytest.mark.parametrize("kwargs", [{"alpha": 0.0}, {"alpha": 100.0}, {"pairs": 0}, {"batches": 2}])
def test_lipschitz_bad_settings_raise(kwargs):
    with pytest.raises(ValueError):
        estimate_lipschitz(paper_tubes("omni4"), **kwargs)


def test_weibull_fit_is_used_when_it_is_sound():
    """A boundary whose steepest slope is interior gives non-degenerate maxima; the fit is kept."""
    tubes = paper_tubes("omni4")
    est = estimate_lipschitz(tubes, seed=0, pairs=50, batches=60)
    kept = [
        (name, side, i)
        for name in tubes
        for side in ("lower", "upper")
        for i in range(2)
        if not any(f.startswith(f"{name} {side} dim {i}") for f in est.fallbacks)
    ]
    assert kept  # at least some fits pass the checks
    for name, side, i in kept:
        assert est.per_agent[name][side][i] >= est.max_slope[name][side][i]
        assert math.isfinite(est.per_agent[name][side][i])


def test_lipschitz_pairs_stay_inside_the_horizon_for_a_large_alpha():
    # gamma = t^2 on [0, 1]: the slope never exceeds 2 there (the polynomial beyond t_c does)
    tube = Tube.from_power_coefficients([[0.0, 0.0, 1.0]], [[1.0, 0.0, 1.0]], 1.0)
    est = estimate_lipschitz(TubeSet({"a": tube}), alpha=1.0, pairs=200, batches=10)
    assert max(est.max_slope["a"]["lower"]) <= tube.lipschitz() + 1e-9


@pytest.mark.parametrize(
    "active", [(3.0, 6.0), (10.0, 20.0)]
)  # t_on > 0; an instant at t_c: one whole slice
def test_max_samples_counts_the_activation_slice_of_face_sampling(active):
    sc = dataclasses.replace(
        get_scenario("omni4"), obstacles=(Obstacle(Box((1.0, 1.0), (2.5, 2.0)), active=active),)
    )
    n = len(sample_scenario(sc, 0.25, "faces").unsafe)
    assert len(sample_scenario(sc, 0.25, "faces", max_samples=n).unsafe) == n
    with pytest.raises(ValueError, match="max_samples"):
        sample_scenario(sc, 0.25, "faces", max_samples=n - 1)
