"""High-degree tubes: every consumer evaluates them as the verifier does (issue 21 item 11).

The power basis loses about 2^n of precision (216 m at degree 40 on the omni4 tubes); the
Bernstein evaluator :func:`stt_env.bernstein.values` is accurate at any degree, and the
tube set, the env's scoring, the controller and the shield all go through it.
"""

import numpy as np
import pytest

import stt_env
from stt_env import bernstein, evaluate, get_scenario
from stt_env.synthesis import reference_tubes, synthesize
from stt_env.tubes import Tube, TubeSet
from stt_env.verification import verify

DEGREES = (25, 40, 60, bernstein.MAX_DEGREE)


def _elevated(tubes: TubeSet, degree: int) -> TubeSet:
    """The same polynomials written with ``degree`` coefficients."""
    out = {
        name: Tube(
            bernstein.elevate(t.lower, degree), bernstein.elevate(t.upper, degree), t.horizon
        )
        for name, t in tubes.items()
    }
    return TubeSet(out, tubes.scenario_digest)


def _casteljau(tube: Tube, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The verifier's subdivision arithmetic: de Casteljau at t (N,) -> (N, dim) each."""
    s = np.asarray(t) / tube.horizon
    lo = bernstein.evaluate(tube.lower[None], s[:, None])
    hi = bernstein.evaluate(tube.upper[None], s[:, None])
    return lo, hi


@pytest.mark.parametrize("degree", DEGREES)
def test_every_evaluation_agrees_with_the_verifier(degree):
    sc = get_scenario("omni4")
    base = reference_tubes(sc)
    high = _elevated(base, degree)
    assert verify(sc, high).ok
    times = np.linspace(0.0, sc.horizon, 97)
    names = list(high)
    lo_grid, hi_grid = high.bounds_grid(times)  # (N, M, dim), what the env scores with
    for j, name in enumerate(names):
        ref_lo, ref_hi = _casteljau(high[name], times)
        low_lo, low_hi = base[name].bounds(times)  # degree 5: exact enough in any basis
        for lo, hi in [high[name].bounds(times), (lo_grid[:, j], hi_grid[:, j])]:
            np.testing.assert_allclose(lo, ref_lo, rtol=0, atol=1e-11)
            np.testing.assert_allclose(hi, ref_hi, rtol=0, atol=1e-11)
            np.testing.assert_allclose(lo, low_lo, rtol=0, atol=1e-11)
            np.testing.assert_allclose(hi, low_hi, rtol=0, atol=1e-11)
        for k, t in enumerate(times):  # the controller's and the shield's per-agent path
            lo, hi = high.bounds(t)
            np.testing.assert_allclose(lo[j], ref_lo[k], rtol=0, atol=1e-11)
            np.testing.assert_allclose(hi[j], ref_hi[k], rtol=0, atol=1e-11)
    inner = times[:-1]
    for j, name in enumerate(names):
        d_ref = base[name].derivative(inner)
        for k, t in enumerate(inner):
            dlo, dhi = high.derivative(t)
            np.testing.assert_allclose(dlo[j], d_ref[0][k], rtol=0, atol=1e-9)
            np.testing.assert_allclose(dhi[j], d_ref[1][k], rtol=0, atol=1e-9)


def test_env_scores_high_degree_tubes_as_the_verifier_evaluates_them():
    high = _elevated(reference_tubes(get_scenario("omni4")), 40)
    env = stt_env.parallel_env("omni4", tubes=high)
    env.reset(seed=3)
    for _ in range(env.max_cycles):  # the whole episode: the power basis went wrong late
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        for j, name in enumerate(env.possible_agents):
            lo, hi = _casteljau(high[name], np.array([env.t]))
            p = env.positions[j]
            depth = np.max(np.maximum(lo[0] - p, p - hi[0]))
            assert infos[name]["tube_margin"] == pytest.approx(-depth, abs=1e-11)


@pytest.mark.parametrize("policy", ["stt", "shield:random"])
def test_controller_and_shield_act_alike_on_any_degree(policy):
    """The same polynomials at degree 5 and 40 give the same episodes (before: T-RAS 0 %)."""
    base = reference_tubes(get_scenario("omni4"))
    runs = [
        evaluate(policy, "omni4", episodes=2, seed=5, record_trajectories=True, tubes=tubes)
        for tubes in (base, _elevated(base, 40))
    ]
    for a, b in zip(*(r.records for r in runs)):
        assert a.error is None and b.error is None
        assert b.tras_success and b.out_of_tube_step_share == 0.0
        np.testing.assert_allclose(b.trajectory, a.trajectory, rtol=0, atol=1e-7)


@pytest.mark.slow
def test_synthesised_degree_40_tubes_keep_stt_inside():
    """``synthesize(omni4, degree=40, segments=8)`` passes verify, then STT stays in its tubes
    (before: 4/4 episodes failed with 17 % of agent-steps out of tube)."""
    sc = get_scenario("omni4")
    tubes = synthesize(sc, degree=40, segments=8)
    assert next(iter(tubes.values())).degree == 40 and verify(sc, tubes).ok
    result = evaluate("stt", sc, episodes=4, seed=0, tubes=tubes)
    for r in result.records:
        assert r.error is None and r.tras_success and r.out_of_tube_step_share == 0.0


def test_high_degree_values_do_not_depend_on_the_batch():
    """An env's tube values are the same bits whatever B or the other envs' times are."""
    high = _elevated(reference_tubes(get_scenario("omni4")), 40)
    times = np.random.default_rng(1).uniform(-1.0, 11.0, 257)
    lo, hi = high.bounds_grid(times)
    for k in (0, 5, 100, 256):
        lo1, hi1 = high.bounds_grid(times[k : k + 1])
        assert np.array_equal(lo1[0], lo[k]) and np.array_equal(hi1[0], hi[k])
        plo, phi = high.bounds(times[k])
        assert np.array_equal(plo, lo[k]) and np.array_equal(phi, hi[k])
    rows = np.array([2, 0])
    lo_r, _ = high.bounds_grid(times, rows)
    assert np.array_equal(lo_r, lo[:, rows])
