"""stt_env.kernels.trig: the float64 sin, cos and sinc within 1 ulp, platform-independent and equal
to their numpy twin; the float32 sin and cos equal libm's rounded, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import oracle_trig
import pytest
from numba import njit

from stt_env.kernels import trig
from stt_env.kernels.trig import sin_cos, sin_cos_f32, sin_cos_f32_many, sinc


@njit(cache=True)
def _fast(x, out):
    for i in range(x.size):
        out[i, 0], out[i, 1] = sin_cos_f32(x[i])


@njit(cache=True)
def _libm(x, out):  # what the observation kernel wrote before: libm's values, stored as float32
    for i in range(x.size):
        out[i, 0] = np.sin(x[i])
        out[i, 1] = np.cos(x[i])


def _angles() -> np.ndarray:
    """Random angles over the fast range and past it, and the edge cases: multiples of pi/4
    and their float64 neighbours, the range's ends, zeros, tiny and huge values, inf, NaN."""
    rng = np.random.default_rng(0)
    parts = [
        rng.uniform(-math.pi, math.pi, 2_000_000),
        rng.uniform(-4.5, 4.5, 500_000),
        rng.normal(0.0, 1e-3, 100_000),
        rng.uniform(-1e4, 1e4, 10_000),
    ]
    edges = [k * math.pi / 4 for k in range(-24, 25)] + [-4.0, 4.0, 2.0, -2.0, 1.0, 0.5]
    edges += [5e-324, 1e-300, 1e-20, 1e-8, 1e300, 2.0**1023]
    near = []
    for e in edges:
        v = np.array([e, -e])
        for _ in range(6):
            near += [v]
            v = np.nextafter(v, np.inf)
        v = np.array([e, -e])
        for _ in range(6):
            v = np.nextafter(v, -np.inf)
            near += [v]
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan])
    return np.concatenate(parts + near + [special])


def test_sin_cos_f32_equals_libm_rounded_to_float32_bit_for_bit():
    x = _angles()
    fast, ref = np.empty((x.size, 2), np.float32), np.empty((x.size, 2), np.float32)
    _fast(x, fast)
    _libm(x, ref)
    bad = np.flatnonzero((fast.view(np.int32) != ref.view(np.int32)).any(axis=1))
    assert bad.size == 0, f"angles {x[bad[:5]].tolist()}: {fast[bad[:5]]} != {ref[bad[:5]]}"
    # and equal to numpy's float64 sin and cos rounded (what the numpy oracle computes)
    with np.errstate(invalid="ignore"):  # sin(inf) is NaN
        np.testing.assert_array_equal(fast[:, 0], np.sin(x).astype(np.float32))
        np.testing.assert_array_equal(fast[:, 1], np.cos(x).astype(np.float32))


def test_the_guard_refuses_values_near_a_float32_rounding_point():
    # halfway between two float32s, and a few ulp either side, libm and the polynomial may round
    # apart: the guard must send them to libm; float32 values themselves pass
    rng = np.random.default_rng(1)
    f = rng.uniform(-1.0, 1.0, 10_000).astype(np.float32)
    half = np.spacing(np.abs(f)).astype(float) / 2
    for mid in (f + half, f - half):
        for ulps in (-4, 0, 4):
            y = mid + ulps * np.spacing(np.abs(mid))
            for reduced in (False, True):
                assert not any(trig._rounds_alike(v, reduced) for v in y.tolist())
    assert all(trig._rounds_alike(v, True) for v in f.astype(float).tolist())


@njit(cache=True)
def _polynomial_share(x):
    n = 0
    for i in range(x.size):
        s, c = math.sin(x[i]), math.cos(x[i])
        n += 1 if trig._rounds_alike(s, True) and trig._rounds_alike(c, True) else 0
    return n


def test_libm_is_rarely_needed_on_wrapped_headings():
    x = np.random.default_rng(2).uniform(-math.pi, math.pi, 1_000_000)
    assert _polynomial_share(x) >= x.size - 5
    assert trig._rounds_alike(0.0, False) and trig._rounds_alike(-0.0, False)  # heading 0


@njit(cache=True)
def _own(x, out):
    for i in range(x.size):
        out[i, 0], out[i, 1] = sin_cos(x[i])
        out[i, 2] = sinc(x[i])


def _ulps(value, exact) -> np.ndarray:
    """|value - exact| in ulps of the float64 nearest ``exact`` (long double)."""
    spacing = np.spacing(np.abs(exact.astype(np.float64))).astype(np.longdouble)
    return (np.abs(value.astype(np.longdouble) - exact) / spacing).astype(float)


def _own_values(x: np.ndarray) -> np.ndarray:
    out = np.empty((x.size, 3))
    with np.errstate(invalid="ignore"):
        _own(x, out)
    return out


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="needs an extended long double")
def test_sin_cos_and_sinc_are_within_an_ulp_of_the_true_values():
    x = _angles()
    x = x[np.isfinite(x) & (np.abs(x) <= trig.FAST_MAX)]
    own = _own_values(x)
    xl = x.astype(np.longdouble)
    assert _ulps(own[:, 0], np.sin(xl)).max() <= 1.0
    assert _ulps(own[:, 1], np.cos(xl)).max() <= 1.0
    nonzero = x != 0.0
    exact = np.sin(xl[nonzero]) / xl[nonzero]
    err = _ulps(own[nonzero, 2], exact)
    small = np.abs(x[nonzero]) <= math.pi / 4
    assert err[small].max() <= 1.0 and err[~small].max() <= 1.5
    assert (own[~nonzero, 2] == 1.0).all()
    # near the nonzero multiples of pi/2 (tiny results): the further terms of pi/2 keep 1 ulp
    assert np.signbit(own[x == 0.0, 0]).tolist() == np.signbit(x[x == 0.0]).tolist()


def test_sin_cos_and_sinc_equal_their_numpy_twin_bit_for_bit():
    x = _angles()
    own = _own_values(x)
    s, c = oracle_trig.sin_cos(x)
    np.testing.assert_array_equal(own[:, 0].view(np.int64), s.view(np.int64))
    np.testing.assert_array_equal(own[:, 1].view(np.int64), c.view(np.int64))
    finite = np.isfinite(x)
    np.testing.assert_array_equal(
        own[finite, 2].view(np.int64), oracle_trig.sinc(x[finite]).view(np.int64)
    )
    past = np.abs(x) > trig.FAST_MAX  # libm's beyond the fast range
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(own[past, 0], np.sin(x[past]))


def test_sin_cos_and_sinc_give_the_same_bits_on_every_platform():
    # plain IEEE double operations in a fixed order: these are the values on any machine
    expected = {
        0.1: ("0x1.98eaecb8bcb2cp-4", "0x1.fd712f9a817c1p-1", "0x1.ff25a7e6ebdf7p-1"),
        -2.5: ("-0x1.326af0dcfcab0p-1", "-0x1.9a2f7ef858b7dp-1", "0x1.ea44b494c7780p-3"),
        math.pi: ("0x1.1a62633145c07p-53", "-0x1.0000000000000p+0", "0x1.678afae35cdd1p-55"),
        math.pi / 4: ("0x1.6a09e667f3bccp-1", "0x1.6a09e667f3bcdp-1", "0x1.ccf6429be6621p-1"),
    }
    own = _own_values(np.array(list(expected)))
    for row, want in zip(own.tolist(), expected.values()):
        assert tuple(v.hex() for v in row) == want


@njit(cache=True)
def _many(x, sn, cs):
    sin_cos_f32_many(x, sn, cs)


def test_sin_cos_f32_many_equals_sin_cos_f32_also_when_some_angles_need_libm():
    x = _angles()
    fast = np.empty((x.size, 2), np.float32)
    _fast(x, fast)
    for part in (x[np.isfinite(x) & (np.abs(x) <= 3.5)], x):  # all polynomial, then mixed
        sn, cs = np.empty(part.size, np.float32), np.empty(part.size, np.float32)
        _many(part, sn, cs)
        want = np.empty((part.size, 2), np.float32)
        _fast(part, want)
        np.testing.assert_array_equal(sn.view(np.int32), want[:, 0].view(np.int32))
        np.testing.assert_array_equal(cs.view(np.int32), want[:, 1].view(np.int32))
