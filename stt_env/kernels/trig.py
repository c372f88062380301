"""sin and cos for the kernels: the project's own float64 values, and float32 ones equal to libm's.

Both share one argument reduction and the fdlibm / musl polynomials (``x = k pi/2 + r``,
``|r| <= pi/4``), for angles up to :data:`FAST_MAX` (rad); past it (and for NaN, inf) libm's
``sin`` / ``cos`` are used.

- :func:`sin_cos` and :func:`sinc` (float64) are what the integrators rotate with: within
  1 ulp of the true values (tested against long double; sinc past pi/4: 1.5 ulp), and the
  same bits on every platform and libm (plain IEEE additions and multiplications in a fixed
  order: numba contracts none of them into fused multiply-adds); without calls or branches
  the compiler cannot turn into selects, so a loop over many angles is vectorised
  (:func:`reduced_sin_cos`, :func:`sinc_poly`). ``tests/oracle_trig.py`` is their numpy
  twin, bit for bit.
- :func:`sin_cos_f32` returns ``float32(sin(x)), float32(cos(x))`` of libm, bit for bit
  (the heading's observation): when every float64 in ``[y - e, y + e]`` (``e`` = 8 ulp,
  plus 2^-70 absolute when the angle was reduced: far above the polynomial's and libm's
  errors) rounds to one float32, both round to it, and that float32 is returned; otherwise
  (about one angle in 10^7, tiny results near nonzero multiples of pi/2) libm decides.

A heading of exactly 0 (the default start) gives (0, 1) exactly; -0.0 keeps its sign.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "sin_cos",
    "sinc",
    "sin_cos_f32",
    "sin_cos_f32_many",
    "reduced_sin_cos",
    "sinc_poly",
    "FAST_MAX",
    "SINC_POLY_MAX",
]

_INVPIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi / 2
_PIO2_1T = 6.07710050650619224932e-11  # pi / 2 - _PIO2_1
_PIO2_2, _PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21  # the next 33 bits, rest
_PIO2_3, _PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32  # and the next
_CANCEL_1, _CANCEL_2 = 2.0**-16, 2.0**-49  # |r| / |x| below which a further 33 bits of pi/2 count
# fdlibm's __kernel_sin and __kernel_cos on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_REL, _ABS = 2.0**-49, 2.0**-70  # the float32 guard's half-width: 8 ulp relative, an absolute part
#: |x| (rad) up to which the shared reduction (k <= 3) is used; libm past it.
FAST_MAX = 4.0
#: |x| (rad) up to which :func:`sinc` is its polynomial (pi / 4).
SINC_POLY_MAX = 0.78539816339744827900


@njit(cache=True, inline="always")
def _sin_poly(z, zz):
    """fdlibm's sin polynomial in ``z = r * r`` (``zz = z * z``) past its first term."""
    return _S2 + z * (_S3 + z * _S4) + z * zz * (_S5 + z * _S6)


@njit(cache=True, inline="always")
def reduced_sin_cos(x):
    """``(sin(x), cos(x), reduced)`` for ``|x| <= FAST_MAX`` (no calls: vectorisable in a loop);
    ``reduced``: k != 0."""
    k = np.rint(x * _INVPIO2)
    reduced = k != 0.0
    r = x - k * _PIO2_1
    w = k * _PIO2_1T
    hi = r - w if reduced else x  # hi + lo: the reduced angle (rad); x itself keeps -0.0
    if reduced and abs(hi) < _CANCEL_1 * abs(x):  # x near k pi/2: fdlibm's further terms
        t = r
        w = k * _PIO2_2
        r = t - w
        w = k * _PIO2_2T - ((t - r) - w)
        hi = r - w
        if abs(hi) < _CANCEL_2 * abs(x):
            t = r
            w = k * _PIO2_3
            r = t - w
            w = k * _PIO2_3T - ((t - r) - w)
            hi = r - w
    lo = (r - hi) - w if reduced else 0.0
    z = hi * hi
    zz = z * z
    v = z * hi
    s = hi - ((z * (0.5 * lo - v * _sin_poly(z, zz)) - lo) - v * _S1)
    pc = z * (_C1 + z * (_C2 + z * _C3)) + zz * zz * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w1 = 1.0 - hz
    c = w1 + (((1.0 - w1) - hz) + (z * pc - hi * lo))
    n = int(k)
    odd = (n & 1) != 0  # selects, not branches: quadrants are not predictable
    sn = c if odd else s
    cs = s if odd else c
    sn = -sn if (n & 2) != 0 else sn
    cs = -cs if ((n + 1) & 2) != 0 else cs
    return sn, cs, reduced


@njit(cache=True, inline="always")
def sin_cos(x):
    """``(sin(x), cos(x))`` of an angle ``x`` (rad, float64), within 1 ulp; platform-independent
    for ``|x| <= FAST_MAX``."""
    if abs(x) <= FAST_MAX:
        sn, cs, _ = reduced_sin_cos(x)
        return sn, cs
    return math.sin(x), math.cos(x)


@njit(cache=True, inline="always")
def sinc(x):
    """``sin(x) / x`` (1 at 0) of ``x`` (rad, float64): for ``|x| <= pi/4`` the sin polynomial
    divided through (no division, no branch on 0; within 1 ulp), past it ``sin_cos(x)[0] / x``
    (within 1.5 ulp)."""
    if abs(x) <= SINC_POLY_MAX:
        return sinc_poly(x)
    return sin_cos(x)[0] / x


@njit(cache=True, inline="always")
def sinc_poly(x):
    """:func:`sinc` for ``|x| <= SINC_POLY_MAX`` (no calls, no branches)."""
    z = x * x
    return 1.0 + z * (_S1 + z * _sin_poly(z, z * z))


@njit(cache=True, inline="always")
def _rounds_alike(y, reduced):
    """Whether every float64 within the guard around ``y`` rounds to the same float32; the
    absolute part covers the reduction's error (``reduced``: k != 0)."""
    e = abs(y) * _REL + (_ABS if reduced else 0.0)
    return np.float32(y - e) == np.float32(y + e)


@njit(cache=True, inline="always")
def sin_cos_f32(x):
    """``(float32(sin(x)), float32(cos(x)))`` of libm for an angle ``x`` (rad, float64), bit for
    bit."""
    if abs(x) <= FAST_MAX:
        sn, cs, reduced = reduced_sin_cos(x)
        if _rounds_alike(sn, reduced) & _rounds_alike(cs, reduced):
            return np.float32(sn), np.float32(cs)
    return np.float32(np.sin(x)), np.float32(np.cos(x))


@njit(cache=True, inline="always")
def sin_cos_f32_many(x, sn, cs):
    """``sn[n], cs[n] = sin_cos_f32(x[n])`` for every n of ``x`` (N,) (rad, float64) into
    float32 ``sn``, ``cs`` (N,): the same values, in one loop the compiler vectorises (the
    polynomials and the guard), then :func:`sin_cos_f32` again for the angles the guard or the
    range refused (about one in 10^7)."""
    ok = True
    for n in range(x.shape[0]):
        xn = x[n]
        s, c, reduced = reduced_sin_cos(min(max(xn, -FAST_MAX), FAST_MAX))
        sn[n], cs[n] = np.float32(s), np.float32(c)
        ok &= _rounds_alike(s, reduced) & _rounds_alike(c, reduced) & (abs(xn) <= FAST_MAX)
    if not ok:
        for n in range(x.shape[0]):
            sn[n], cs[n] = sin_cos_f32(x[n])
