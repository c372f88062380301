"""Bernstein tools against plain numpy power-basis evaluation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as P

from stt_env import bernstein as B

S = np.linspace(0.0, 1.0, 257)


def _random_power(seed: int, degree: int, k: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-3.0, 3.0, size=(k, degree + 1))


@pytest.mark.parametrize("degree", range(0, 9))
def test_conversions_and_evaluation_match_numpy(degree):
    a = _random_power(degree, degree, k=3)
    b = B.power_to_bernstein(a)
    assert b.shape == a.shape
    np.testing.assert_allclose(B.bernstein_to_power(b), a, atol=1e-12)
    for row_a, row_b in zip(a, b):
        np.testing.assert_allclose(B.evaluate(row_b, S), P.polyval(S, row_a), atol=1e-12)
        # endpoints are the first and last coefficients exactly
        assert B.evaluate(row_b, 0.0) == row_b[0] and B.evaluate(row_b, 1.0) == row_b[-1]


def test_evaluate_broadcasts_coefficients_against_points():
    b = B.power_to_bernstein(_random_power(1, 4, k=3))  # (3, 5)
    out = B.evaluate(b[:, None, :], S[None, :])
    assert out.shape == (3, S.size)
    assert np.shape(B.evaluate(b[0], 0.3)) == ()


@pytest.mark.parametrize("degree", range(0, 7))
def test_derivative_matches_numpy(degree):
    a = _random_power(10 + degree, degree)[0]
    d = B.derivative(B.power_to_bernstein(a))
    assert d.shape[-1] == max(degree, 1)
    expected = P.polyval(S, P.polyder(a)) if degree else np.zeros_like(S)
    np.testing.assert_allclose(B.evaluate(d, S), expected, atol=1e-11)


@pytest.mark.parametrize("degree, target", [(0, 0), (0, 3), (2, 2), (2, 7), (5, 9)])
def test_elevate_keeps_the_polynomial(degree, target):
    b = B.power_to_bernstein(_random_power(20 + degree, degree, k=2))
    e = B.elevate(b, target)
    assert e.shape == (2, target + 1)
    np.testing.assert_allclose(
        B.evaluate(e[:, None, :], S), B.evaluate(b[:, None, :], S), atol=1e-12
    )


def test_elevate_refuses_lower_degree():
    with pytest.raises(ValueError, match="degree 3 to lower degree 2"):
        B.elevate(np.ones(4), 2)


@pytest.mark.parametrize("s", [0.1, 0.5, 0.77])
def test_split_gives_the_two_halves(s):
    a = _random_power(3, 5, k=2)
    left, right = B.split(B.power_to_bernstein(a), s)
    u = S
    np.testing.assert_allclose(
        B.evaluate(left[:, None, :], u), P.polyval(s * u, a.T).reshape(2, -1), atol=1e-11
    )
    np.testing.assert_allclose(
        B.evaluate(right[:, None, :], u), P.polyval(s + (1 - s) * u, a.T).reshape(2, -1), atol=1e-11
    )


@pytest.mark.parametrize(
    "n, lo, hi", [(0, 0.2, 0.4), (3, 0.0, 1.0), (3, 0.0, 0.3), (4, 0.25, 1.0), (6, 0.31, 0.62)]
)
def test_subdivision_matrix_restricts_to_subinterval(n, lo, hi):
    a = _random_power(30 + n, n)[0]
    m = B.subdivision_matrix(n, lo, hi)
    assert m.shape == (n + 1, n + 1)
    sub = m @ B.power_to_bernstein(a)
    np.testing.assert_allclose(B.evaluate(sub, S), P.polyval(lo + (hi - lo) * S, a), atol=1e-11)
    m[0, 0] = 99.0  # a copy: the cache is not affected
    assert B.subdivision_matrix(n, lo, hi)[0, 0] != 99.0


@pytest.mark.parametrize("lo, hi", [(-0.1, 0.5), (0.5, 0.5), (0.6, 0.4), (0.0, 1.2)])
def test_subdivision_matrix_rejects_bad_interval(lo, hi):
    with pytest.raises(ValueError, match="0 <= a < b <= 1"):
        B.subdivision_matrix(3, lo, hi)


def test_linear():
    c = B.linear(np.array([1.0, -2.0]), np.array([0.5, 3.0]), 4)
    assert c.shape == (2, 5)
    np.testing.assert_allclose(
        B.evaluate(c[:, None, :], S), np.array([1 + 0.5 * S, -2 + 3 * S]), atol=1e-14
    )
    np.testing.assert_allclose(B.linear(2.0, 1.0, 0), [2.0])


def _dense_min_of_max(c: np.ndarray) -> tuple[float, float]:
    s = np.linspace(0.0, 1.0, 20_001)
    vals = np.max(B.evaluate(c[:, None, :], s[None, :]), axis=0)
    return float(vals.min()), float(s[np.argmin(vals)])


@settings(max_examples=150, deadline=None)
@given(
    k=st.integers(1, 4),
    n=st.integers(0, 6),
    scale=st.sampled_from([1e-3, 1.0, 50.0]),
    tol=st.sampled_from([1e-3, 1e-6, 1e-10]),
    seed=st.integers(0, 2**32 - 1),
)
def test_min_of_max_encloses_the_true_minimum(k, n, scale, tol, seed):
    c = np.random.default_rng(seed).uniform(-scale, scale, size=(k, n + 1))
    res = B.min_of_max(c, tol=tol)
    dense, _ = _dense_min_of_max(c)
    # lower is a proven bound (the dense grid can only overestimate the minimum)
    assert res.lower <= dense + 1e-12 * scale
    # value is attained at s, and the enclosure has the requested width
    assert 0.0 <= res.s <= 1.0
    assert res.value == pytest.approx(
        float(np.max(B.evaluate(c, res.s))), abs=1e-12 * max(scale, 1.0)
    )
    assert res.value - res.lower <= max(tol, 4e-13 * max(1.0, scale)) + 1e-15


def test_min_of_max_lower_bounds_pruned_pieces_too():
    # Regression: with a coarse tol, pieces pruned at bound b in [best - tol, best) used to
    # be forgotten, so `lower` could exceed the true minimum by almost tol.
    rng = np.random.default_rng(0)
    for _ in range(300):
        c = rng.uniform(-1.0, 1.0, size=(int(rng.integers(1, 4)), int(rng.integers(2, 7))))
        res = B.min_of_max(c, tol=1e-3)
        assert res.lower <= _dense_min_of_max(c)[0] + 1e-12


def test_min_of_max_terminates_on_large_coefficients():
    # Regression: a tolerance below the rounding allowance (1e-13 * scale) never closed.
    c = np.array([[3000.0, -2500.0, 4000.0, 1234.5]])
    res = B.min_of_max(c, tol=1e-14)
    dense, _ = _dense_min_of_max(c)
    assert res.lower <= dense and res.value - res.lower <= 4e-13 * 4000.0 + 1e-15


def test_min_of_max_reports_the_minimiser():
    # (s - 0.3)^2 - 1, minimum -1 at s = 0.3
    c = B.power_to_bernstein(np.array([0.09 - 1.0, -0.6, 1.0]))
    res = B.min_of_max(c, tol=1e-12)
    assert res.lower <= -1.0 <= res.value <= -1.0 + 1e-12
    assert res.s == pytest.approx(0.3, abs=1e-5)


def test_convex_hull_property():
    b = B.power_to_bernstein(_random_power(7, 6, k=5))
    vals = B.evaluate(b[:, None, :], S)
    assert np.all(vals >= b.min(axis=1, keepdims=True) - 1e-12)
    assert np.all(vals <= b.max(axis=1, keepdims=True) + 1e-12)
