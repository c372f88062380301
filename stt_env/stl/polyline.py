"""Whether a spec holds for all t on a piecewise-linear trajectory through given samples.

The trajectory is the polyline through ``y`` (shape (K, n), metres) at times ``t`` (shape
(K,), seconds, increasing), e.g. the waypoints of a discrete-time planner joined by straight
segments. Each segment is a zero-width degree-1 :class:`~stt_env.tubes.Tube`, so every
"always" part is proven by the tube check (:mod:`stt_env.stl.tube_check`), not sampled:

* avoid B during [a, b] and stay B during [a, b]: checked on every segment meeting [a, b];
* reach B within [a, b] stay_for d: held at a sample t_k in [a, b] with the samples in
  [t_k, t_k + d] in one box of B (a box is convex, so the segments between them are too);
  the window ends must be sample times for this to be exact;
* avoid B until K: some sample t_k is in K and avoid B holds on [0, t_k] for all t;
* either: one branch holds; a spec: every clause holds.

The result is sound (True means the polyline satisfies the clause for every t in the
windows); reach clauses are only looked for at samples, so False on a reach may be a
reach met between samples only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..geometry import Box
from ..tubes import Tube
from .clauses import Avoid, AvoidUntil, Clause, Either, Reach, Stay
from .semantics import _check, inside, window_mask
from .tube_check import check_clause

__all__ = ["polyline_clause_holds", "polyline_holds"]


def _segments(t: np.ndarray, y: np.ndarray, a: float, b: float):
    """(t0, tube) of each segment of the polyline overlapping [a, b] (s)."""
    for k in range(len(t) - 1):
        t0, t1 = float(t[k]), float(t[k + 1])
        if t1 < a or t0 > b:
            continue
        c = np.stack([y[k], y[k + 1]], axis=1)  # (n, 2) Bernstein coefficients, degree 1
        yield t0, Tube(c, c, t1 - t0)


def _always(clause: Avoid | Stay, t, y, r: float, tol: float) -> bool:
    """An avoid/stay clause on every segment meeting its window, for all t."""
    a, b = clause.window
    make = Avoid if isinstance(clause, Avoid) else Stay
    for t0, tube in _segments(t, y, a, b):
        lo, hi = max(a, t0) - t0, min(b, t0 + tube.horizon) - t0
        if hi < lo:
            continue
        part = make(clause.box if make is Avoid else clause.boxes, (lo, hi))
        if check_clause(part, tube, r, tube.horizon, tol).lower < -tol:
            return False
    return True


def _in_one(boxes: Sequence[Box], y: np.ndarray) -> bool:
    return any(bool(np.all(inside((b,), y) >= 0)) for b in boxes)


def polyline_clause_holds(clause: Clause, t, y, r: float = 0.0, tol: float = 1e-9) -> bool:
    """Whether ``clause`` holds for all t on the polyline through ``y`` (K, n) at ``t`` (K,);
    ``r`` (m) inflates the agent for avoid clauses."""
    t, y = _check(t, y)
    if isinstance(clause, (Avoid, Stay)):
        return _always(clause, t, y, r, tol)
    if isinstance(clause, Reach):
        for k in np.flatnonzero(window_mask(t, *clause.window)):
            span = window_mask(t, t[k], t[k] + clause.stay_for)
            if _in_one(clause.boxes, y[span]):
                return True
        return False
    if isinstance(clause, AvoidUntil):
        for k in np.flatnonzero(inside((clause.key,), y) >= 0):
            return _always(Avoid(clause.box, (0.0, float(t[k]))), t, y, r, tol)
        return False
    if isinstance(clause, Either):
        return any(polyline_clause_holds(c, t, y, r, tol) for c in clause.clauses)
    raise TypeError(f"not a clause: {clause!r}")


def polyline_holds(clauses: Sequence[Clause], t, y, r: float = 0.0, tol: float = 1e-9) -> bool:
    """:func:`polyline_clause_holds` for every clause of a spec."""
    return all(polyline_clause_holds(c, t, y, r, tol) for c in clauses)
