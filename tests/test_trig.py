"""stt_env.kernels.trig: the float32 sin and cos equal libm's rounded, bit for bit."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from stt_env.kernels import trig
from stt_env.kernels.trig import sin_cos_f32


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
