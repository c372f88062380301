"""Box: validation, set operations, axis gap and distances."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stt_env import Box

A = Box((0.0, 0.0), (2.0, 1.0))


def test_properties():
    assert A.dim == 2
    assert A.lo == (0.0, 0.0) and isinstance(A.lo, tuple)
    np.testing.assert_array_equal(A.center, [1.0, 0.5])
    np.testing.assert_array_equal(A.half_size, [1.0, 0.5])
    np.testing.assert_array_equal(A.size, [2.0, 1.0])
    assert Box(np.array([0, 0]), [2, 1]) == A  # numpy and int input normalised to float tuples
    assert hash(Box((0, 0), (2, 1))) == hash(A)


@pytest.mark.parametrize(
    "lo, hi, message",
    [
        ((1.0, 0.0), (0.5, 1.0), r"dimension 0: lo\[0\]=1.0 must be < hi\[0\]=0.5"),
        ((0.0, 1.0), (1.0, 1.0), "dimension 1"),
        ((0.0,), (1.0, 2.0), "differ in dimension"),
        ((), (), "at least one coordinate"),
        ((0.0, float("nan")), (1.0, 1.0), "finite"),
        ((0.0, "a"), (1.0, 1.0), r"Box.lo\[1\] must be a number, got \"a\""),
    ],
)
def test_invalid_boxes_raise(lo, hi, message):
    with pytest.raises(ValueError, match=message):
        Box(lo, hi)


def test_set_operations():
    assert A.shifted((1.0, -1.0)) == Box((1.0, -1.0), (3.0, 0.0))
    assert A.inflated(0.5) == Box((-0.5, -0.5), (2.5, 1.5))
    assert A.inflated(-0.25) == Box((0.25, 0.25), (1.75, 0.75))
    with pytest.raises(ValueError, match="dimension 1"):
        A.inflated(-0.5)
    assert A.intersection(Box((1.0, 0.5), (3.0, 3.0))) == Box((1.0, 0.5), (2.0, 1.0))
    assert A.intersection(Box((2.0, 0.0), (3.0, 1.0))) is None  # touching: no interior
    assert A.contains_box(Box((0.5, 0.0), (2.0, 0.5)))
    assert not A.contains_box(Box((0.5, 0.0), (2.1, 0.5)))
    assert A.contains_box(Box((0.5, 0.0), (2.1, 0.5)), tol=0.1 + 1e-12)
    assert A.contains((2.0, 1.0)) is True and A.contains((2.0, 1.01)) is False
    np.testing.assert_array_equal(A.contains(np.array([[1.0, 0.5], [3.0, 0.5]])), [True, False])
    with pytest.raises(ValueError, match="dimensions differ: 2 vs 3"):
        A.gap(Box((0, 0, 0), (1, 1, 1)))


@pytest.mark.parametrize(
    "other, expected",
    [
        (Box((3.0, 0.0), (4.0, 1.0)), 1.0),  # apart along x by 1
        (Box((3.0, 3.0), (4.0, 4.0)), 2.0),  # apart along both; the largest counts
        (Box((2.0, 0.0), (3.0, 1.0)), 0.0),  # touching
        (Box((1.5, 0.8), (3.0, 2.0)), -0.2),  # overlap 0.5 in x, 0.2 in y
        (Box((0.5, 0.2), (0.9, 0.4)), -0.4),  # contained: must move 0.4 down (more elsewhere)
    ],
)
def test_gap(other, expected):
    assert A.gap(other) == pytest.approx(expected, abs=1e-15)
    assert other.gap(A) == pytest.approx(expected, abs=1e-15)


def test_point_distances():
    pts = np.array([[1.0, 0.5], [3.0, 0.5], [3.0, 2.0], [1.9, 0.5]])
    np.testing.assert_allclose(A.signed_distance(pts), [-0.5, 1.0, 1.0, -0.1])
    np.testing.assert_allclose(A.euclidean_distance(pts), [0.0, 1.0, np.sqrt(2.0), 0.0])
    assert isinstance(A.signed_distance((3.0, 0.5)), float)
    assert isinstance(A.euclidean_distance((3.0, 0.5)), float)


def test_dict_round_trip_and_errors():
    assert Box.from_dict(A.to_dict()) == A
    with pytest.raises(ValueError, match=r"arena is missing key\(s\) \['hi'\]"):
        Box.from_dict({"lo": [0, 0]}, "arena")
    with pytest.raises(ValueError, match="arena: Box is empty or inverted"):
        Box.from_dict({"lo": [0, 0], "hi": [0, 1]}, "arena")
    with pytest.raises(ValueError, match="obstacles\\[2\\]"):
        Box.from_dict({"lo": 3, "hi": None}, "obstacles[2]")


_coord = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def boxes(draw, dim=2):
    lo = [draw(_coord) for _ in range(dim)]
    size = [draw(st.floats(0.01, 3.0)) for _ in range(dim)]
    return Box(tuple(lo), tuple(a + s for a, s in zip(lo, size)))


@settings(max_examples=100, deadline=None)
@given(a=boxes(), b=boxes(), seed=st.integers(0, 2**32 - 1))
def test_gap_is_a_lower_bound_on_point_distances(a, b, seed):
    """Points of two boxes are at least gap apart; a negative gap means they overlap."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(a.lo_array, a.hi_array, size=(200, 2))
    q = rng.uniform(b.lo_array, b.hi_array, size=(200, 2))
    g = a.gap(b)
    assert np.min(np.linalg.norm(p - q, axis=1)) >= g - 1e-12
    assert (a.intersection(b) is not None) == (g < 0)
    # inflating a by the gap (plus a hair) makes the boxes meet: the gap is tight
    assert a.inflated(max(g, 0.0) + 1e-9).intersection(b) is not None


def test_shift_checks_dimension():
    with pytest.raises(ValueError, match=r"offset must have shape \(2,\), got \(1,\)"):
        A.shifted((1.0,))


def test_connected_through_gaps_and_corners_but_not_through_walls():
    from stt_env.geometry import connected

    region, a, b = Box((0, 0), (5, 5)), Box((0, 0), (1, 1)), Box((4, 4), (5, 5))
    assert connected(region, [], a, b)
    assert not connected(region, [Box((2, -1), (3, 6))], a, b)  # a wall
    assert connected(region, [Box((2, -1), (3, 4))], a, b)  # a wall with a gap at the top
    assert not connected(
        region, [Box((2, -1), (3, 2.5)), Box((2, 2.5), (3, 6))], a, b
    )  # two touching halves
    assert connected(
        region, [Box((2, -1), (3, 2.5)), Box((3, 2.5), (4, 6))], a, b
    )  # they meet at a corner only
    assert not connected(
        Box((0, 0, 0), (5, 5, 5)),
        [Box((2, -1, -1), (3, 6, 6))],
        Box((0, 0, 0), (1, 1, 1)),
        Box((4, 4, 4), (5, 5, 5)),
    )
