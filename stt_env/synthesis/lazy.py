"""Lazy constraint generation for the MILP: which disjunctions a candidate tube set breaks.

The MILP of :mod:`stt_env.synthesis.milp` holds one disjunction per (kind, agent, other,
segment): ``("ob", j, k, s)`` agent j vs unsafe box k, ``("pair", j, k, s)`` free agents
j < k, ``("fix", j, k, s)`` agent j vs the fixed tube of agent k, ``("res", j, k, s)``
agent j off the start (s = 0) or target (last s) box of agent k planned later. Most of
them hold anyway in a crowd (two agents far apart never meet), so the solver starts with
few and this module finds, for a solution, every disjunction it does not meet; those are
added and the MILP re-solved until none is left (the result then meets them all).

The test is the Bernstein hull: on segment s a tube lies in the box spanned by its
subdivided coefficients (convex hull), and two boxes clear by ``c`` in some dimension
are a sound separation. A disjunction the hull test cannot prove is reported even if
the coefficient-wise MILP face holds: that only adds a constraint the solution meets.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from .. import bernstein
from ..scenarios import Scenario
from ..tubes import Tube

__all__ = ["Hulls", "Key", "straight_tube"]

#: A disjunction of the MILP: (kind, agent, other agent or box, segment).
Key = tuple[str, int, int, int]

#: Tolerance (m) granted to the solver's solution when testing a disjunction it was given.
SLACK = 1e-7


class Hulls:
    """Per-segment bounding boxes of tubes and unsafe boxes for one MILP template.

    Parameters
    ----------
    scenario : Scenario
    segments : sequence of (float, float)
        The template's time segments (s), covering [0, t_c].
    """

    def __init__(self, scenario: Scenario, segments: Sequence[tuple[float, float]]) -> None:
        self.sc = scenario
        self.segments = list(segments)
        self._mats: dict[int, list[np.ndarray]] = {}
        T = scenario.horizon
        S, n, K = len(self.segments), scenario.dim, len(scenario.obstacles)
        self.ob_lo = np.full((K, S, n), np.inf)  # empty box where inactive
        self.ob_hi = np.full((K, S, n), -np.inf)
        self.ob_live = np.zeros((K, S), dtype=bool)
        for k, ob in enumerate(scenario.obstacles):
            win = ob.window(T)
            if win is None or win[1] - win[0] <= 0.0:
                continue
            vel = np.asarray(ob.velocity, dtype=float)
            for s, (a, b) in enumerate(self.segments):
                if b <= win[0] or a >= win[1]:
                    continue
                ends = np.stack([vel * a, vel * b])
                self.ob_lo[k, s] = ob.box.lo_array + ends.min(0)
                self.ob_hi[k, s] = ob.box.hi_array + ends.max(0)
                self.ob_live[k, s] = True

    def mats(self, degree: int) -> list[np.ndarray]:
        """Subdivision matrices of ``degree`` for every segment."""
        if degree not in self._mats:
            T = self.sc.horizon
            self._mats[degree] = [
                bernstein.subdivision_matrix(degree, a / T, min(b / T, 1.0))
                for a, b in self.segments
            ]
        return self._mats[degree]

    def of(self, tube: Tube) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (S, n): the tube's box on every segment."""
        mats = np.stack(self.mats(tube.degree))  # (S, d+1, d+1)
        lo = np.einsum("sqk,ik->siq", mats, tube.lower).min(axis=2)
        hi = np.einsum("sqk,ik->siq", mats, tube.upper).max(axis=2)
        return lo, hi

    def broken(
        self,
        tubes: dict[int, Tube],
        margin: float,
        fixed: dict[int, Tube] | None = None,
        reserved: Iterable[int] = (),
        skip: set[Key] | frozenset = frozenset(),
    ) -> set[Key]:
        """Every disjunction (not in ``skip``) that the free ``tubes`` with clearance ``margin``
        (m) are not proven to meet, as :data:`Key` s."""
        sc, r = self.sc, self.sc.agent_radius
        from_milp = 1e-5 + margin - SLACK  # the MILP's BUFFER + margin, less the solver tolerance
        out: set[Key] = set()
        free = sorted(tubes)
        boxes = {j: self.of(tubes[j]) for j in free}
        last = len(self.segments) - 1

        def add(kind: str, j: int, others: Sequence[int], bad: np.ndarray) -> None:
            for a, s in zip(*np.nonzero(bad)):
                key = (kind, j, int(others[a]), int(s))
                if key not in skip:
                    out.add(key)

        def apart(lo, hi, olo, ohi, clear) -> np.ndarray:
            """(K, S): True where box (lo, hi) (S, n) clears (olo, ohi) (K, S, n) by ``clear``."""
            return np.any((hi[None] + clear <= olo) | (ohi + clear <= lo[None]), axis=2)

        fixed = fixed or {}
        fixed_ids = sorted(fixed)
        if fixed_ids:
            f = [self.of(fixed[k]) for k in fixed_ids]
            flo, fhi = np.stack([a for a, _ in f]), np.stack([b for _, b in f])
        res = list(reserved)
        if res:
            slo = np.full((len(res), len(self.segments), sc.dim), np.inf)
            shi = np.full_like(slo, -np.inf)
            for a, k in enumerate(res):
                slo[a, 0], shi[a, 0] = sc.agents[k].start.lo_array, sc.agents[k].start.hi_array
                slo[a, last], shi[a, last] = (
                    sc.agents[k].target.lo_array,
                    sc.agents[k].target.hi_array,
                )
        for pos, j in enumerate(free):
            lo, hi = boxes[j]
            if len(sc.obstacles):
                ok = apart(lo, hi, self.ob_lo, self.ob_hi, r + from_milp)
                add("ob", j, range(len(sc.obstacles)), self.ob_live & ~ok)
            later = free[pos + 1 :]
            if later:
                plo = np.stack([boxes[k][0] for k in later])
                phi = np.stack([boxes[k][1] for k in later])
                add("pair", j, later, ~apart(lo, hi, plo, phi, 2 * r + from_milp))
            if fixed_ids:
                add("fix", j, fixed_ids, ~apart(lo, hi, flo, fhi, 2 * r + from_milp))
            if res:
                bad = ~apart(lo, hi, slo, shi, 2 * r + from_milp)
                bad[:, 1:last] = False
                add("res", j, res, bad)
        return out


def straight_tube(scenario: Scenario, j: int, degree: int = 1) -> Tube:
    """Agent j's start box moving at constant speed to its target box (a seed for the
    active set: the disjunctions it breaks are likely to matter)."""
    spec = scenario.agents[j]
    lo = bernstein.linear(spec.start.lo_array, spec.target.lo_array - spec.start.lo_array, degree)
    hi = bernstein.linear(spec.start.hi_array, spec.target.hi_array - spec.start.hi_array, degree)
    return Tube(lo, hi, scenario.horizon)
