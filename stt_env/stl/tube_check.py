"""What a tube must satisfy for a clause to hold for every trajectory inside it, checked
over continuous time.

A tube is ``[gamma_L(t), gamma_U(t)]`` on [0, T] (Bernstein coefficients), held at its
box at T afterwards (as the environment and :func:`stt_env.verification.verify` do).
Per clause (r = the agent radius):

* reach B within [a, b] stay_for d: at a witness time t* in [a, b] the whole tube
  cross-section is in one box of B, and stays in it over [t*, t* + d];
* stay B during [a, b]: [a, b] is cut into pieces, on each the tube is inside one box of B;
* avoid B during [a, b]: the tube inflated by r is clear of B over [a, b] (as for
  ``obstacles``);
* avoid B until K: at a witness time t_K the tube is inside K, and the tube inflated by r
  is clear of B over [0, t_K] (closed: conservative where K and B overlap);
* either: at least one branch holds.

Each slack is a polynomial (or a max of polynomials) whose minimum is enclosed by
Bernstein branch-and-bound (:func:`stt_env.bernstein.min_of_max`), never a sampling grid.
Witness times come from the synthesis certificate when recorded there, else from a
search over a grid of candidate times; either way only the proof at the witness counts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import bernstein
from ..geometry import Box
from ..tubes import Tube
from .clauses import Avoid, AvoidUntil, Clause, Reach, Stay
from .encoding import reach_times, stay_pieces, until_times

__all__ = ["GRID", "ClauseCheck", "check_clause", "check_spec"]

#: Candidate witness times tried per window when none is recorded.
GRID = 64

#: Deepest bisection of a stay window into pieces for a union of boxes.
MAX_SPLITS = 10


@dataclass(frozen=True)
class ClauseCheck:
    """How one clause fares on one tube.

    Attributes
    ----------
    lower : float
        Proven lower bound on the clause's slack (m); the clause holds when >= -tol.
    value : float
        The slack attained at ``time`` (m), an upper bound on the true minimum.
    time : float
        Where the slack is smallest (s).
    witness : dict
        JSON-ready: ``{"time": t*}`` (reach, until), ``{"branch": i, "witness": ...}``
        (either), ``{"pieces": [[t0, t1, box], ...]}`` (stay over a union), ``{}`` otherwise.
    """

    lower: float
    value: float
    time: float
    witness: dict


def _restrict(c: np.ndarray, T: float, t0: float, t1: float) -> np.ndarray:
    """Coefficients (K, d+1) on [0, T] restricted to [t0, t1] inside [0, T]."""
    if t0 <= 0.0 and t1 >= T:
        return c
    return c @ bernstein.subdivision_matrix(c.shape[-1] - 1, max(t0, 0.0) / T, min(t1 / T, 1.0)).T


def _at(c: np.ndarray, T: float, t: float) -> np.ndarray:
    return bernstein.evaluate(c, min(max(t / T, 0.0), 1.0))


def _min_of_max(
    c: np.ndarray, T: float, t0: float, t1: float, tol: float
) -> tuple[float, float, float]:
    """(lower, value, time) of min over t in [t0, t1] of max_k p_k(t); held after T."""
    out = []
    if t1 > T:  # the held box: constant polynomials
        v = float(np.max(c[:, -1]))
        out.append((v, v, max(t0, T)))
    if t0 < T:
        hi = min(t1, T)
        if hi - t0 <= 1e-12 * T:
            v = float(np.max(_at(c, T, t0)))
            out.append((v, v, t0))
        else:
            res = bernstein.min_of_max(_restrict(c, T, t0, hi), tol=tol / 10)
            out.append((res.lower, res.value, t0 + res.s * (hi - t0)))
    elif t1 <= T:  # t0 == t1 == T
        v = float(np.max(c[:, -1]))
        out.append((v, v, T))
    return min(out, key=lambda o: o[1])


def _min_rows(
    c: np.ndarray, T: float, t0: float, t1: float, tol: float
) -> tuple[float, float, float]:
    """(lower, value, time) of min over t in [t0, t1] of min_k p_k(t)."""
    res = [_min_of_max(c[k : k + 1], T, t0, t1, tol) for k in range(c.shape[0])]
    lower = min(r[0] for r in res)
    _, value, time = min(res, key=lambda r: r[1])
    return lower, value, time


def _inside_rows(tube: Tube, box: Box, degree: int) -> np.ndarray:
    """Rows whose minimum is the depth of the tube cross-section in ``box`` (2n, d+1)."""
    lo, hi = bernstein.elevate(tube.lower, degree), bernstein.elevate(tube.upper, degree)
    return np.concatenate([lo - box.lo_array[:, None], box.hi_array[:, None] - hi])


def _clear_rows(tube: Tube, box: Box, r: float, degree: int) -> np.ndarray:
    """Rows whose maximum is the gap between the tube inflated by r and ``box`` (2n, d+1)."""
    lo, hi = bernstein.elevate(tube.lower, degree), bernstein.elevate(tube.upper, degree)
    return np.concatenate([(box.lo_array - r)[:, None] - hi, lo - (box.hi_array + r)[:, None]])


def _sampled_inside(tube: Tube, boxes: Sequence[Box], t: np.ndarray) -> np.ndarray:
    """Depth of the sampled cross-section in each box: (len(boxes), len(t))."""
    lo, hi = tube.bounds(np.minimum(t, tube.horizon))
    lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
    return np.stack([np.min(np.minimum(lo - b.lo_array, b.hi_array - hi), axis=-1) for b in boxes])


class _Checker:
    def __init__(self, tube: Tube, r: float, end: float, tol: float) -> None:
        self.tube, self.r, self.end, self.tol = tube, r, end, tol
        self.T = tube.horizon
        self.degree = tube.degree

    def inside(self, box: Box, t0: float, t1: float):
        return _min_rows(_inside_rows(self.tube, box, self.degree), self.T, t0, t1, self.tol)

    def clear(self, box: Box, t0: float, t1: float):
        return _min_of_max(
            _clear_rows(self.tube, box, self.r, self.degree), self.T, t0, t1, self.tol
        )

    def candidates(self, a: float, b: float, stay: float, boxes, recorded, first) -> list[float]:
        """Witness candidates: the recorded one, the encoding's ``first`` times, then a grid of
        [a, b], each group ranked by sampled depth."""
        grid = np.unique(np.concatenate([np.linspace(a, b, GRID + 1), [a, b]]))
        out = [float(recorded["time"])] if recorded and "time" in recorded else []
        for times in (np.asarray(first, dtype=float), grid):
            depth = _sampled_inside(self.tube, boxes, times).max(axis=0)
            if stay > 0:  # a crude look at the end of the stay too
                depth = np.minimum(
                    depth, _sampled_inside(self.tube, boxes, times + stay).max(axis=0)
                )
            out += [float(times[k]) for k in np.argsort(-depth, kind="stable")]
        return list(dict.fromkeys(out))

    def reach(self, c: Reach, recorded) -> ClauseCheck:
        a, b = c.window
        best = None
        for t in self.candidates(a, b, c.stay_for, c.boxes, recorded, reach_times(c)):
            if not a - 1e-12 <= t <= b + 1e-12:
                continue
            for k, box in enumerate(c.boxes):
                lower, value, when = self.inside(box, t, t + c.stay_for)
                w = {"time": t} if len(c.boxes) == 1 else {"time": t, "box": k}
                cand = ClauseCheck(lower, value, when, w)
                if best is None or cand.lower > best.lower:
                    best = cand
            if best.lower >= -self.tol:
                break
        return best

    def stay(self, c: Stay) -> ClauseCheck:
        a, b = c.window
        if len(c.boxes) == 1:
            lower, value, when = self.inside(c.boxes[0], a, b)
            return ClauseCheck(lower, value, when, {})
        pieces, worst = [], None
        cuts = stay_pieces(c)
        stack = [(t0, t1, 0) for t0, t1 in zip(cuts[::-1][1:], cuts[::-1][:-1])]
        while stack:
            t0, t1, depth = stack.pop()
            tries = [(self.inside(box, t0, t1), k) for k, box in enumerate(c.boxes)]
            (lower, value, when), k = max(tries, key=lambda x: x[0][0])
            if lower >= -self.tol or depth >= MAX_SPLITS or t1 - t0 <= 1e-9:
                pieces.append([t0, t1, k])
                if worst is None or lower < worst[0]:
                    worst = (lower, value, when)
                continue
            mid = 0.5 * (t0 + t1)
            stack += [(mid, t1, depth + 1), (t0, mid, depth + 1)]
        pieces.sort()
        return ClauseCheck(worst[0], worst[1], worst[2], {"pieces": pieces})

    def avoid(self, c: Avoid) -> ClauseCheck:
        lower, value, when = self.clear(c.box, *c.window)
        return ClauseCheck(lower, value, when, {})

    def until(self, c: AvoidUntil, recorded) -> ClauseCheck:
        best = None
        cands = self.candidates(0.0, self.end, 0.0, (c.key,), recorded, until_times(self.T))
        for t in cands:
            key = self.inside(c.key, t, t)
            door = self.clear(c.box, 0.0, t)
            lower, value, when = min(key, door, key=lambda x: x[0])
            cand = ClauseCheck(lower, value, when, {"time": t})
            if best is None or cand.lower > best.lower:
                best = cand
            if best.lower >= -self.tol:
                break
        return best

    def check(self, c: Clause, recorded: Any = None) -> ClauseCheck:
        recorded = recorded if isinstance(recorded, dict) else None
        if isinstance(c, Reach):
            return self.reach(c, recorded)
        if isinstance(c, Stay):
            return self.stay(c)
        if isinstance(c, Avoid):
            return self.avoid(c)
        if isinstance(c, AvoidUntil):
            return self.until(c, recorded)
        branches = list(range(len(c.clauses)))
        if recorded and recorded.get("branch") in branches:
            branches.remove(recorded["branch"])
            branches.insert(0, recorded["branch"])
        best = None
        for i in branches:
            sub = self.check(c.clauses[i], recorded.get("witness") if recorded else None)
            cand = ClauseCheck(
                sub.lower, sub.value, sub.time, {"branch": i, "witness": sub.witness}
            )
            if best is None or cand.lower > best.lower:
                best = cand
            if best.lower >= -self.tol:
                break
        return best


def check_clause(
    clause: Clause, tube: Tube, r: float, end: float, tol: float = 1e-9, recorded: Any = None
) -> ClauseCheck:
    """Check one clause on ``tube`` for all t; ``end`` (s) is the end of the task, ``r`` (m)
    the agent radius, ``recorded`` a witness from a certificate (tried first)."""
    return _Checker(tube, r, end, tol).check(clause, recorded)


def check_spec(
    clauses: Sequence[Clause],
    tube: Tube,
    r: float,
    end: float,
    tol: float = 1e-9,
    recorded: Sequence[Any] | None = None,
) -> list[ClauseCheck]:
    """:func:`check_clause` for each clause of a spec; ``recorded`` one witness per clause."""
    rec = (
        list(recorded)
        if isinstance(recorded, (list, tuple)) and len(recorded) == len(clauses)
        else None
    )
    checker = _Checker(tube, r, end, tol)
    return [checker.check(c, rec[i] if rec else None) for i, c in enumerate(clauses)]
