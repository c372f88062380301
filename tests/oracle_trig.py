"""numpy twin of :func:`stt_env.kernels.trig.sin_cos` and :func:`~stt_env.kernels.trig.sinc`:
the same operations in the same order, elementwise, so the same bits (the test oracle of the
integrators)."""

from __future__ import annotations

import numpy as np

from stt_env.kernels import trig as T


def _sin_poly(z, zz):
    return T._S2 + z * (T._S3 + z * T._S4) + z * zz * (T._S5 + z * T._S6)


def _next_terms(k, r, p, pt):
    """One more 33 bits of pi/2 (``p``, rest ``pt``) taken from ``r``: (r, w, hi)."""
    t = r
    w = k * p
    r = t - w
    w = k * pt - ((t - r) - w)
    return r, w, r - w


def sin_cos(x):
    """(sin(x), cos(x)) of angles ``x`` (rad, float64 array), as the kernel computes them."""
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # |x| large, inf, NaN: libm's below
        k = np.rint(x * T._INVPIO2)
        reduced = k != 0.0
        r = x - k * T._PIO2_1
        w = k * T._PIO2_1T
        hi = np.where(reduced, r - w, x)
        first = reduced & (np.abs(hi) < T._CANCEL_1 * np.abs(x))
        r2, w2, hi2 = _next_terms(k, r, T._PIO2_2, T._PIO2_2T)
        second = first & (np.abs(hi2) < T._CANCEL_2 * np.abs(x))
        r3, w3, hi3 = _next_terms(k, r2, T._PIO2_3, T._PIO2_3T)
        r = np.where(second, r3, np.where(first, r2, r))
        w = np.where(second, w3, np.where(first, w2, w))
        hi = np.where(second, hi3, np.where(first, hi2, hi))
        lo = np.where(reduced, (r - hi) - w, 0.0)
        z = hi * hi
        zz = z * z
        v = z * hi
        s = hi - ((z * (0.5 * lo - v * _sin_poly(z, zz)) - lo) - v * T._S1)
        pc = z * (T._C1 + z * (T._C2 + z * T._C3)) + zz * zz * (T._C4 + z * (T._C5 + z * T._C6))
        hz = 0.5 * z
        w1 = 1.0 - hz
        c = w1 + (((1.0 - w1) - hz) + (z * pc - hi * lo))
        n = np.where(np.isfinite(k), k, 0.0).astype(np.int64)
        odd = (n & 1) != 0
        sn = np.where(odd, c, s)
        cs = np.where(odd, s, c)
        sn = np.where((n & 2) != 0, -sn, sn)
        cs = np.where(((n + 1) & 2) != 0, -cs, cs)
        fast = np.abs(x) <= T.FAST_MAX
        return np.where(fast, sn, np.sin(x)), np.where(fast, cs, np.cos(x))


def sinc(x):
    """sin(x) / x (1 at 0) of ``x`` (rad, float64 array), as the kernel computes it."""
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # |x| large: not taken
        z = x * x
        poly = 1.0 + z * (T._S1 + z * _sin_poly(z, z * z))
        small = np.abs(x) <= T.SINC_POLY_MAX
        return np.where(small, poly, sin_cos(x)[0] / np.where(small, 1.0, x))
