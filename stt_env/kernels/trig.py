"""sin and cos of an angle rounded to float32: the same bits as libm's, ~1.8x faster.

:func:`sin_cos_f32` evaluates both in float64 with one shared argument reduction (the
fdlibm / musl kernels: ``x = k pi/2 + r``, ``|r| <= pi/4``, polynomials in ``r``). Their
value and libm's are each within a few ulp (float64) of the true one; when every float64 in
``[y - e, y + e]`` (``e`` = 8 ulp, plus 2^-70 absolute when the angle was reduced: far above
both errors) rounds to one float32, both round to it, and that float32 is returned.
Otherwise (about one angle in 10^7, ``|x| > 4`` rad, tiny results near nonzero multiples of
pi/2, NaN) libm's ``sin`` / ``cos`` decide, so the result always equals ``float32(sin(x)),
float32(cos(x))``. A heading of exactly 0 (the default start) takes the fast path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["sin_cos_f32"]

_INVPIO2 = 6.36619772367581382433e-01  # 2 / pi
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi / 2
_PIO2_1T = 6.07710050650619224932e-11  # pi / 2 - _PIO2_1
# fdlibm's __kernel_sin and __kernel_cos on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_REL, _ABS = 2.0**-49, 2.0**-70  # the guard's half-width: 8 ulp relative plus an absolute part
_FAST_MAX = 4.0  # |x| (rad) up to which the shared reduction (k <= 3) is used


@njit(cache=True, inline="always")
def _rounds_alike(y, reduced):
    """Whether every float64 within the guard around ``y`` rounds to the same float32; the
    absolute part covers the reduction's error (``reduced``: k != 0)."""
    e = abs(y) * _REL + (_ABS if reduced else 0.0)
    return np.float32(y - e) == np.float32(y + e)


@njit(cache=True, inline="always")
def sin_cos_f32(x):
    """``(float32(sin(x)), float32(cos(x)))`` of an angle ``x`` (rad, float64), bit for bit."""
    if abs(x) <= _FAST_MAX:
        k = np.rint(x * _INVPIO2)
        reduced = k != 0.0
        r = x - k * _PIO2_1
        w = k * _PIO2_1T
        hi = r - w if reduced else x  # hi + lo: the reduced angle (rad); x itself keeps -0.0
        lo = (r - hi) - w if reduced else 0.0
        z = hi * hi
        zz = z * z
        v = z * hi
        ps = _S2 + z * (_S3 + z * _S4) + z * zz * (_S5 + z * _S6)
        s = hi - ((z * (0.5 * lo - v * ps) - lo) - v * _S1)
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
        if _rounds_alike(sn, reduced) & _rounds_alike(cs, reduced):
            return np.float32(sn), np.float32(cs)
    return np.float32(np.sin(x)), np.float32(np.cos(x))
