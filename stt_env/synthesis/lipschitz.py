"""Algorithm 1 of the paper: Lipschitz constants of tube boundaries by a reverse Weibull fit.

For every agent j, dimension i and boundary (lower / upper), R batches of N random time
pairs (t_k, t_m) with 0 < |t_k - t_m| <= alpha give slopes |gamma(t_k) - gamma(t_m)| /
|t_k - t_m|; each batch contributes its maximum slope Psi, and the location parameter of a
reverse Weibull distribution (``scipy.stats.weibull_max``) fitted to Psi_1..Psi_R is the
estimate L_i^(j). L_L (L_U) is the maximum over agents and dimensions.

The fit is checked before its location is trusted: the likelihood must be finite at the
fitted parameters (the optimiser converged to a valid point), the shape and scale must be
positive, and the location must lie in [max Psi, max Psi + ``spread_factor`` * (max Psi -
min Psi)]. Otherwise the largest observed slope is used and the reason is recorded in
:attr:`LipschitzEstimate.fallbacks`.

For polynomial tubes the exact constant is cheap (:meth:`stt_env.tubes.Tube.lipschitz`);
:func:`theorem_3_2` evaluates the paper's test eta* + L epsilon <= 0 for either.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..tubes import Tube, TubeSet

__all__ = [
    "LipschitzEstimate",
    "estimate_lipschitz",
    "exact_lipschitz",
    "combined_lipschitz",
    "theorem_3_2",
]

BOUNDARIES = ("lower", "upper")


@dataclass(frozen=True)
class LipschitzEstimate:
    """The result of :func:`estimate_lipschitz`.

    Attributes
    ----------
    lower, upper : float
        Estimated L_L and L_U (m/s): maxima over agents and dimensions.
    per_agent : dict
        ``{agent: {"lower": [L_i per dim], "upper": [...]}}`` (m/s).
    max_slope : dict
        Same layout: the largest slope observed in all batches (m/s), a lower bound on
        the true constant.
    fallbacks : list of str
        One line per (agent, boundary, dimension) whose fit was rejected, and why.
    settings : dict
        alpha (s), pairs per batch, batches, seed.
    """

    lower: float
    upper: float
    per_agent: dict
    max_slope: dict
    fallbacks: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "lower": self.lower,
            "upper": self.upper,
            "per_agent": self.per_agent,
            "max_slope": self.max_slope,
            "fallbacks": list(self.fallbacks),
            "settings": dict(self.settings),
        }


def _fit_location(psi: np.ndarray, spread_factor: float) -> tuple[float, str | None]:
    """Reverse Weibull location of the batch maxima ``psi`` (R,), or (max psi, reason)."""
    from scipy import stats

    top, bottom = float(np.max(psi)), float(np.min(psi))
    spread = top - bottom
    if spread <= 1e-12 * max(1.0, abs(top)):
        return top, "batch maxima are all equal (constant slope); using the largest slope"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            c, loc, scale = stats.weibull_max.fit(psi)
            nll = float(stats.weibull_max.nnlf((c, loc, scale), psi))
        except (ValueError, RuntimeError, FloatingPointError) as exc:
            return top, f"weibull_max.fit failed ({exc}); using the largest slope"
    if not (math.isfinite(nll) and np.isfinite([c, loc, scale]).all() and c > 0 and scale > 0):
        return (
            top,
            f"fit did not converge (c={c:.3g}, loc={loc:.6g}, scale={scale:.3g}); using the "
            "largest slope",
        )
    if loc < top - 1e-12 * max(1.0, abs(top)):
        return (
            top,
            f"fitted location {loc:.6g} is below the largest slope {top:.6g}; using the largest "
            "slope",
        )
    if loc > top + spread_factor * spread:
        return top, (
            f"fitted location {loc:.6g} is more than {spread_factor:g} spreads above the largest "
            f"slope {top:.6g}; using the largest slope"
        )
    return float(loc), None


def estimate_lipschitz(
    tubes: TubeSet | Mapping[str, Tube],
    alpha: float | None = None,
    pairs: int = 500,
    batches: int = 40,
    seed: int = 0,
    spread_factor: float = 10.0,
) -> LipschitzEstimate:
    """Estimate L_L and L_U of a tube set with Algorithm 1 (reverse Weibull on maximum slopes).

    Parameters
    ----------
    tubes : TubeSet or mapping of str to Tube
        The tubes (all on the same horizon t_c).
    alpha : float, optional
        Largest time difference of a pair (s); default ``1e-3 * t_c``.
    pairs : int
        Pairs per batch (N-bar in the paper).
    batches : int
        Batches R, i.e. how many maxima the Weibull fit sees (>= 3).
    seed : int
        Seed of the ``np.random.Generator``; same inputs, same estimate.
    spread_factor : float
        A fitted location more than this many (max - min) spreads above the largest
        observed slope is rejected as an unreliable extrapolation.

    Returns
    -------
    LipschitzEstimate
    """
    if not isinstance(tubes, TubeSet):
        tubes = TubeSet(tubes)
    horizon = tubes.horizon
    alpha = 1e-3 * horizon if alpha is None else float(alpha)
    if not (math.isfinite(alpha) and 0 < alpha <= horizon):
        raise ValueError(f"alpha must be in (0, t_c={horizon}] s, got {alpha}")
    if int(pairs) < 1 or int(batches) < 3:
        raise ValueError(f"need pairs >= 1 and batches >= 3, got pairs={pairs}, batches={batches}")
    pairs, batches = int(pairs), int(batches)
    rng = np.random.default_rng(seed)
    per_agent: dict = {}
    max_slope: dict = {}
    fallbacks: list[str] = []
    best = {"lower": 0.0, "upper": 0.0}
    for name, tube in tubes.items():
        tk = rng.uniform(0.0, horizon, size=(batches, pairs))
        dt = rng.uniform(-alpha, alpha, size=(batches, pairs))
        dt = np.where(np.abs(dt) < 1e-9 * alpha, alpha, dt)
        tm = tk + dt
        # keep the partner inside [0, t_c]: reflect the step when it leaves the interval, and
        # clip when alpha > t_c / 2 lets the reflection leave it too (the polynomial outside
        # [0, t_c] is not the tube); either way 0 < |t_k - t_m| <= alpha
        tm = np.where((tm < 0.0) | (tm > horizon), tk - dt, tm)
        tm = np.clip(tm, 0.0, horizon)
        lk, uk = tube.bounds(tk.ravel())
        lm, um = tube.bounds(tm.ravel())
        gap = np.abs(tk - tm).ravel()[:, None]
        per_agent[name], max_slope[name] = {}, {}
        for which, vk, vm in (("lower", lk, lm), ("upper", uk, um)):
            slopes = (np.abs(vk - vm) / gap).reshape(batches, pairs, tube.dim)
            psi = slopes.max(axis=1)  # (batches, dim)
            est = []
            for i in range(tube.dim):
                loc, reason = _fit_location(psi[:, i], spread_factor)
                if reason is not None:
                    fallbacks.append(f"{name} {which} dim {i}: {reason}")
                est.append(loc)
            per_agent[name][which] = est
            max_slope[name][which] = psi.max(axis=0).tolist()
            best[which] = max(best[which], max(est))
    return LipschitzEstimate(
        lower=best["lower"],
        upper=best["upper"],
        per_agent=per_agent,
        max_slope=max_slope,
        fallbacks=fallbacks,
        settings={
            "alpha": alpha,
            "pairs": pairs,
            "batches": batches,
            "seed": seed,
            "spread_factor": spread_factor,
        },
    )


def exact_lipschitz(tubes: TubeSet | Mapping[str, Tube]) -> tuple[float, float]:
    """Exact (L_L, L_U) (m/s): max |d gamma/dt| over [0, t_c], agents and dimensions."""
    values = list(tubes.values())
    return max(t.lipschitz("lower") for t in values), max(t.lipschitz("upper") for t in values)


def combined_lipschitz(lower: float, upper: float) -> float:
    """L = max{L_L, L_U, L_L + L_U, L_L + 1, L_U + 1} of Theorem 3.2."""
    return max(lower, upper, lower + upper, lower + 1.0, upper + 1.0)


def theorem_3_2(eta: float, lower: float, upper: float, epsilon: float) -> tuple[bool, float]:
    """The test of Theorem 3.2: ``(eta + L * epsilon <= 0, eta + L * epsilon)``.

    ``eta`` is the SOP optimum eta_S* (m), ``lower``/``upper`` are L_L and L_U (m/s) and
    ``epsilon`` the covering radius of the samples (eq. (8)).
    """
    value = float(eta) + combined_lipschitz(lower, upper) * float(epsilon)
    return bool(value <= 0.0), value
