"""STL semantics of a sampled trajectory: the Boolean verdict and the space robustness.

The trajectory is the agent's centre ``y`` (shape (K, n), metres) at times ``t`` (shape
(K,), seconds, increasing), e.g. every control period dt. Time semantics are discrete:
a window [a, b] quantifies over the samples with a - eps <= t_k <= b + eps (eps = 1e-9 s
times max(1, b)); nothing is said between samples (the tube check in
:mod:`stt_env.stl.tube_check` is the continuous-time guarantee).

Robustness (metres), the usual STL max/min over signed box distances:

* in a box: ``min_i min(y_i - lo_i, hi_i - y_i)``; in a union of boxes: the max of that;
* outside a box: minus "in the box";
* reach B within [a, b] stay_for d: ``max_{t_k in [a, b]} min_{t_l in [t_k, t_k + d]} in(t_l)``;
* stay B during [a, b]: ``min_{t_k in [a, b]} in(t_k)``; avoid B during [a, b]: the min of out;
* avoid B until K: ``max_k min(in_K(t_k), min_{l < k} out_B(t_l))`` over every sample, i.e.
  out of B strictly before the first visit of K (rtamt's ``until``, unbounded within the
  trace);
* either: the max over its clauses; a spec (conjunction): the min over its clauses.

The verdict is the same formula over Booleans (boxes are closed: a point on a face is
in the box); it equals ``robustness >= 0`` except on a face, where robustness is 0 and
"outside" is false. A window with no sample makes its reach false and its stay true.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..geometry import Box
from .clauses import Avoid, AvoidUntil, Clause, Either, Reach, Stay

__all__ = ["clause_robustness", "inside", "robustness", "verdict", "window_mask"]


def inside(boxes: Sequence[Box], y: np.ndarray) -> np.ndarray:
    """Signed depth (m) of points ``y`` (K, n) in the union of ``boxes``: (K,), >= 0 inside."""
    y = np.asarray(y, dtype=float)
    depth = [np.min(np.minimum(y - b.lo_array, b.hi_array - y), axis=-1) for b in boxes]
    return np.max(depth, axis=0)


def window_mask(t: np.ndarray, a: float, b: float) -> np.ndarray:
    """The samples of ``t`` (K,) inside [a, b] (s), with a 1e-9 s relative tolerance."""
    eps = 1e-9 * max(1.0, abs(b))
    return (t >= a - eps) & (t <= b + eps)


def _eval(clause: Clause, t: np.ndarray, y: np.ndarray, boolean: bool) -> float:
    def sig(boxes):
        d = inside(boxes, y)
        return np.where(d >= 0, 1.0, -1.0) if boolean else d

    if isinstance(clause, Reach):
        s = sig(clause.boxes)
        best = -np.inf
        for k in np.flatnonzero(window_mask(t, *clause.window)):
            span = window_mask(t, t[k], t[k] + clause.stay_for)
            best = max(best, float(np.min(s[span])))
        return best
    if isinstance(clause, (Stay, Avoid)):
        s = sig(clause.boxes) if isinstance(clause, Stay) else -sig((clause.box,))
        m = window_mask(t, *clause.window)
        return float(np.min(s[m])) if m.any() else np.inf
    if isinstance(clause, AvoidUntil):
        key, out = sig((clause.key,)), -sig((clause.box,))
        before = np.concatenate([[np.inf], np.minimum.accumulate(out)[:-1]])  # min over l < k
        return float(np.max(np.minimum(key, before)))
    if isinstance(clause, Either):
        return max(_eval(c, t, y, boolean) for c in clause.clauses)
    raise TypeError(f"not a clause: {clause!r}")


def _check(t, y) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.shape[0] or t.size == 0:
        raise ValueError(
            f"expected times (K,) and a trajectory (K, n) with K >= 1, got {t.shape} and {y.shape}"
        )
    return t, y


def clause_robustness(clauses: Sequence[Clause], t, y) -> np.ndarray:
    """Robustness (m) of each clause on the trajectory ``y`` (K, n) at times ``t`` (K,): (C,)."""
    t, y = _check(t, y)
    return np.array([_eval(c, t, y, False) for c in clauses], dtype=float)


def robustness(clauses: Sequence[Clause], t, y) -> float:
    """Space robustness (m) of the conjunction ``clauses``; inf for an empty spec."""
    return float(np.min(clause_robustness(clauses, t, y), initial=np.inf))


def verdict(clauses: Sequence[Clause], t, y) -> bool:
    """Whether the sampled trajectory satisfies every clause (Boolean semantics)."""
    t, y = _check(t, y)
    return all(_eval(c, t, y, True) > 0 for c in clauses)
