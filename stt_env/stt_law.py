"""The STT law's pieces as pure array functions over leading batch axes (one kernel).

:class:`~stt_env.controller.STTController` composes them into the paper's N-stage cascade
(section IV) and :class:`~stt_env.shielding.Shield` reads the same intermediate values
(velocity reference, funnels, heading deviation) instead of recomputing them. Every
function takes arrays of shape ``(..., k)`` (any leading axes) and keeps no state; the
first-sight values (heading-tube centre, funnel start) are returned for the caller to keep.

Units: positions m, velocities m/s, angles rad, turn rates rad/s, times s; gains as in
:data:`stt_env.controller.GAIN_DOC`.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "barrier",
    "stage1",
    "first_sight_quarter",
    "heading_deviation",
    "heading_stage",
    "quarter_turn",
    "funnel_start",
    "funnel_width",
    "funnel_stage",
]


def barrier(e: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transformed error of eq. (11)/(12) with the boundary clip.

    ``e`` (any shape) is clipped to (-1 + delta, 1 - delta) (NaN counts as clipped and is
    read as 0). Returns ``eps = ln((1+e)/(1-e))``, ``1 / (1 - e^2)`` and the boolean mask of
    clipped entries, all shaped like ``e``.
    """
    bad = ~np.isfinite(e)
    e = np.where(bad, 0.0, e)
    clipped = bad | (np.abs(e) > 1.0 - delta)
    e = np.clip(e, -1.0 + delta, 1.0 - delta)
    eps = np.log1p(e) - np.log1p(-e)
    return eps, 1.0 / (1.0 - e * e), clipped


def stage1(
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    kappa: np.ndarray,
    rho: np.ndarray,
    dt: float,
    delta: float,
    r2_cap: np.ndarray | None = None,
    accel: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage 1 (eq. 11): the position tube ``[lo, hi]`` -> the reference r_2, shape ``(..., dim)``.

    ``r_2 = -kappa(t) eps xi`` with ``kappa(t) = min(kappa, rho gamma_d^2 / (16 dt))`` and, when
    ``accel`` (m/s^2, the guaranteed acceleration bound) is given, ``r_2`` clipped to
    ``+-r2_cap sqrt(accel gamma_d)``, the speed from which the agent stops within half the tube.
    Returns ``(r_2, clipped, capped)``: the boundary-clip and cap masks, shaped like ``x``.
    The tube-centre feed-forward is added by the caller (it needs the tube's derivative).
    """
    width = hi - lo
    eps, inv, clipped = barrier((2.0 * x - (hi + lo)) / width, delta)
    k1 = np.minimum(kappa, rho * width**2 / (16.0 * dt))
    r2 = -k1 * eps * 4.0 / width * inv
    if accel is None:
        return r2, clipped, np.zeros(r2.shape, dtype=bool)
    limit = r2_cap * np.sqrt(accel * width)
    capped = np.abs(r2) > limit
    return np.clip(r2, -limit, limit), clipped, capped


def first_sight_quarter(theta: np.ndarray) -> np.ndarray:
    """The heading-tube centre index k (centre k pi/2, k in 0..3) nearest ``theta`` (rad), int."""
    return np.mod(np.round(theta / (np.pi / 2)), 4).astype(int)


def heading_deviation(theta: np.ndarray, quarter: np.ndarray) -> np.ndarray:
    """``theta - k pi/2`` wrapped to [-pi, pi) (rad), broadcasting."""
    return np.mod(theta - quarter * (np.pi / 2) + np.pi, 2 * np.pi) - np.pi


def heading_stage(
    dev: np.ndarray, theta_max: np.ndarray, kappa: np.ndarray, delta: float
) -> tuple[np.ndarray, np.ndarray]:
    """The constant heading tube ``c +- theta_max``: turn-rate reference (rad/s) and clip mask.

    ``dev`` = theta - c (rad, any shape); ``omega = -kappa eps xi`` with gamma_d = 2 theta_max.
    """
    eps, inv, clipped = barrier(dev / theta_max, delta)
    return -kappa * eps * 4.0 / (2.0 * theta_max) * inv, clipped


def quarter_turn(quarter: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """``R(-k pi/2) vec`` for world vectors ``vec`` (..., 2) and centres ``quarter`` (...)."""
    centre = quarter * (np.pi / 2)
    c, s = np.cos(centre), np.sin(centre)
    return np.stack(
        [c * vec[..., 0] + s * vec[..., 1], -s * vec[..., 0] + c * vec[..., 1]], axis=-1
    )


def funnel_start(
    err: np.ndarray,
    p_ratio: np.ndarray,
    p_min: np.ndarray,
    q: np.ndarray,
    mu: np.ndarray,
    t: np.ndarray,
) -> np.ndarray:
    """The funnel's p fixed at first sight (time ``t``): ``gamma(t) = max(p_ratio |err|,
    p_min)``."""
    need = np.maximum(p_ratio * np.abs(err), p_min)
    return q + (need - q) / np.exp(-mu * t)


def funnel_width(p: np.ndarray, q: np.ndarray, mu: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Funnel half-width ``gamma(t) = (p - q) exp(-mu t) + q``, broadcasting."""
    return (p - q) * np.exp(-mu * t) + q


def funnel_stage(
    err: np.ndarray, gamma: np.ndarray, kappa: np.ndarray, rho: np.ndarray, dt: float, delta: float
) -> tuple[np.ndarray, np.ndarray]:
    """Stage k >= 2 (eq. 12): the funnel ``|err| < gamma`` -> the next command, and the clip mask.

    ``u = -kappa(t) eps xi`` with ``kappa(t) = min(kappa, rho gamma^2 / (8 dt))``.
    """
    eps, inv, clipped = barrier(err / gamma, delta)
    k = np.minimum(kappa, rho * gamma**2 / (8.0 * dt))
    return -k * eps * 4.0 / gamma * inv, clipped
