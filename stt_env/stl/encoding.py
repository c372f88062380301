"""The MILP encoding of an agent's STL clauses on the Bernstein segments of its tube.

The MILP backend (:mod:`stt_env.synthesis.milp`) cuts [0, T] into segments whose
coefficients bound the tube there (convex hull); :func:`cut_times` adds the clause
window ends (and each reach candidate's end of stay) to the cuts, so a window is exactly a
run of segments. Every clause becomes a tree of linear requirements, compiled with big-M:

* reach B within [a, b] stay_for d: one binary per (candidate witness time, box); the
  candidates are evenly spaced times of [a, b] (at least :data:`REACH_CANDIDATES`, at most
  :data:`REACH_SPACING` s apart); the chosen one puts the tube in its box at that instant
  (d = 0: one basis row, exact) or on the segments of [t, t + d];
* stay B during [a, b]: on each segment of the window the tube is in B; for a union, the
  window is cut into pieces (:func:`stay_pieces`) and on each the tube is in one box (one
  binary per box and piece);
* avoid B during [a, b]: on each segment, one face of B inflated by r separates the tube
  (one binary per face, as for the scenario's obstacles);
* avoid B until K: one binary per candidate key time (:func:`until_times`: T / 8, 2 T / 8,
  ..., T); the chosen one puts the tube in K then and requires "B avoided" on every segment
  before it, a per-segment binary shared by all candidates;
* either: one binary per branch, at least one set; requirements under a branch are
  enforced with big-M on its binary.

The witness candidates depend on the clause and T only, never on the segments, so
:mod:`stt_env.stl.tube_check` tries the same times first.
Times after T (the tube held at its box at T) are constraints on the last coefficients.
In the polish LP (``enc.xref`` set) every choice is fixed to the option the reference
solution meets with the most slack, so no binaries are added.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import bernstein
from ..geometry import Box
from .clauses import Avoid, AvoidUntil, Clause, Reach, Stay, walk

__all__ = ["cut_times", "encode_agent", "reach_times", "stay_pieces", "until_times"]

#: Candidate witness times per reach window: evenly spaced, both ends included, at least
#: this many and at most :data:`REACH_SPACING` seconds apart.
REACH_CANDIDATES = 5
REACH_SPACING = 1.0

#: Candidate witness times of an until's key: T / UNTIL_CANDIDATES, 2 T / ..., T.
UNTIL_CANDIDATES = 8

#: A stay window over a union of boxes is cut into pieces of at most this long (s), at
#: least :data:`STAY_PIECES` of them, each with the tube inside one box.
STAY_PIECE_TIME = 0.5
STAY_PIECES = 8

#: Safety buffer (m) on every row, as in the MILP backend.
BUFFER = 1e-5


def reach_times(c: Reach) -> np.ndarray:
    """The candidate witness times (s) of a reach clause."""
    a, b = c.window
    if b - a <= 0:
        return np.array([a])
    return np.linspace(
        a, b, max(REACH_CANDIDATES, int(np.ceil((b - a) / REACH_SPACING - 1e-9)) + 1)
    )


def until_times(horizon: float) -> np.ndarray:
    """The candidate times (s) at which an until's key may be reached."""
    return np.linspace(0.0, horizon, UNTIL_CANDIDATES + 1)[1:]


def stay_pieces(c: Stay) -> np.ndarray:
    """Piece boundaries (s) of a stay window: the window itself for one box."""
    a, b = c.window
    if len(c.boxes) == 1 or b <= a:
        return np.array([a, b])
    return np.linspace(a, b, max(STAY_PIECES, int(np.ceil((b - a) / STAY_PIECE_TIME - 1e-9))) + 1)


def cut_times(clauses: Sequence[Clause], horizon: float) -> set[float]:
    """Times in (0, horizon) that the encoding needs as segment cuts."""
    out: set[float] = set()
    for _, c in walk(clauses):
        if isinstance(c, Stay):
            out.update(stay_pieces(c).tolist())
        elif isinstance(c, Avoid):
            out.update(c.window)
        elif isinstance(c, Reach) and c.stay_for > 0:
            t = reach_times(c)
            out.update(t.tolist())
            out.update((t + c.stay_for).tolist())
        elif isinstance(c, AvoidUntil):
            out.update(until_times(horizon).tolist())
    return {float(t) for t in out if 0.0 < t < horizon}


# -- requirement trees ------------------------------------------------------------------------
@dataclass
class _Rows:
    """``expr_q <= rhs_q`` for every q; ``expr_q = val[q] @ x[idx[q]]`` lies in [lo_q, hi_q]."""

    idx: np.ndarray
    val: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    rhs: np.ndarray


@dataclass
class _And:
    items: list = field(default_factory=list)


@dataclass
class _Or:
    items: list = field(default_factory=list)


@dataclass(eq=False)
class _Shared:
    """A requirement referenced from several places, compiled once with its own binary."""

    node: object
    column: int | None = None


TRUE, FALSE = _And([]), _Or([])


def _simplify(node):
    if isinstance(node, _Rows):
        if np.all(node.hi <= node.rhs):
            return TRUE
        if np.any(node.lo > node.rhs + 1e-12):
            return FALSE
        return node
    if isinstance(node, _Shared):
        node.node = _simplify(node.node)
        if node.node is TRUE or node.node is FALSE:
            return node.node
        return node
    items = [_simplify(c) for c in node.items]
    if isinstance(node, _And):
        if any(c is FALSE for c in items):
            return FALSE
        items = [c for c in items if c is not TRUE]
        return TRUE if not items else (items[0] if len(items) == 1 else _And(items))
    if any(c is TRUE for c in items):
        return TRUE
    items = [c for c in items if c is not FALSE]
    return FALSE if not items else (items[0] if len(items) == 1 else _Or(items))


class _Compiler:
    def __init__(self, enc) -> None:
        self.enc = enc
        self.model = enc.model
        self.xref = enc.xref

    def slack(self, node) -> float:
        if isinstance(node, _Rows):
            return float(np.min(node.rhs - np.sum(node.val * self.xref[node.idx], axis=1)))
        if isinstance(node, _Shared):
            return self.slack(node.node)
        vals = [self.slack(c) for c in node.items]
        if isinstance(node, _And):
            return min(vals, default=np.inf)
        return max(vals, default=-np.inf)

    def compile(self, node, z: int | None) -> None:
        """Enforce ``node`` when binary column ``z`` is 1 (always when ``z`` is None)."""
        mdl = self.model
        if isinstance(node, _Rows):
            Q = node.idx.shape[0]
            if z is None:
                mdl.add_rows(node.idx, node.val, -np.inf, node.rhs)
                return
            big = np.maximum(node.hi - node.rhs, 0.0)
            mdl.add_rows(
                np.hstack([node.idx, np.full((Q, 1), z)]),
                np.hstack([node.val, big[:, None]]),
                -np.inf,
                node.rhs + big,
            )
        elif isinstance(node, _And):
            for c in node.items:
                self.compile(c, z)
        elif isinstance(node, _Shared):
            if node.column is None:
                if self.xref is not None or z is None:  # polish, or needed unconditionally
                    self.compile(node.node, None)
                    node.column = -1
                    return
                node.column = int(mdl.add_vars([0.0], [1.0], integer=True)[0])
                self.compile(node.node, node.column)
            if node.column >= 0:
                if z is None:
                    mdl.add_rows([[node.column]], [[1.0]], 1.0, np.inf)
                else:
                    mdl.add_rows([[z, node.column]], [[1.0, -1.0]], -np.inf, 0.0)
        elif isinstance(node, _Or):
            if self.xref is not None:
                self.compile(max(node.items, key=self.slack), z)
                return
            w = mdl.add_vars(np.zeros(len(node.items)), np.ones(len(node.items)), integer=True)
            if z is None:
                mdl.add_rows(w[None, :], np.ones((1, len(w))), 1.0, np.inf)
            else:
                mdl.add_rows(
                    np.append(w, z)[None, :], np.append(np.ones(len(w)), -1.0)[None, :], 0.0, np.inf
                )
            for c, col in zip(node.items, w):
                self.compile(c, int(col))


# -- clauses -> requirements ---------------------------------------------------------------------
class _Builder:
    def __init__(self, enc, j: int) -> None:
        self.enc, self.j = enc, j
        p = enc.p
        self.T, self.d = p.scenario.horizon, p.degree
        self.r = p.scenario.agent_radius
        self.end = p.scenario.end_time
        self.segments = p.segments
        self.var, self.lb, self.ub = enc.var[j], enc.lb[j], enc.ub[j]

    def _pieces(self, a: float, b: float) -> list[np.ndarray]:
        """Matrices (Q, d+1) mapping global coefficients to coefficients bounding the tube on
        [a, b]: one per segment inside it, or one basis row for an instant or the held part."""
        T, eps = self.T, 1e-7 * self.T
        out = []
        if b - a > eps and a < T:
            for s, (sa, sb) in enumerate(self.segments):
                if sa >= a - eps and sb <= b + eps:
                    out.append(self.enc.mats[s])
        elif a <= T:
            out.append(bernstein.basis(self.d, a / T)[None, :])
        if b > T + eps or (a >= T - eps):
            out.append(bernstein.basis(self.d, 1.0)[None, :])
        return out

    def _rows(self, side: int, i: int, S: np.ndarray, sign: float, rhs: float) -> _Rows:
        """``sign * (S @ coefficients of boundary side, dim i) <= rhs``."""
        cols = np.broadcast_to(self.var[side, i], S.shape)
        e_lo, e_hi = S @ self.lb[side, i], S @ self.ub[side, i]
        lo, hi = (e_lo, e_hi) if sign > 0 else (-e_hi, -e_lo)
        return _Rows(np.array(cols), sign * S, lo, hi, np.full(S.shape[0], rhs))

    def inside(self, box: Box, a: float, b: float):
        rows = []
        for S in self._pieces(a, b):
            for i in range(box.dim):
                rows.append(self._rows(0, i, S, -1.0, -(box.lo[i] + BUFFER)))  # lower >= box lo
                rows.append(self._rows(1, i, S, 1.0, box.hi[i] - BUFFER))  # upper <= box hi
        return _And(rows)

    def clear_piece(self, box: Box, S: np.ndarray):
        faces = []
        for i in range(box.dim):
            faces.append(self._rows(1, i, S, 1.0, box.lo[i] - self.r - BUFFER))  # upper below
            faces.append(self._rows(0, i, S, -1.0, -(box.hi[i] + self.r + BUFFER)))  # lower above
        return _Or(faces)

    def clause(self, c: Clause):
        if isinstance(c, Reach):
            return _Or(
                [self.inside(box, t, t + c.stay_for) for t in reach_times(c) for box in c.boxes]
            )
        if isinstance(c, Stay):
            cuts = stay_pieces(c)
            pieces = [(cuts[0], cuts[-1])] if len(cuts) == 2 else list(itertools.pairwise(cuts))
            return _And([_Or([self.inside(box, a, b) for box in c.boxes]) for a, b in pieces])
        if isinstance(c, Avoid):
            return _And([self.clear_piece(c.box, S) for S in self._pieces(*c.window)])
        if isinstance(c, AvoidUntil):
            eps = 1e-7 * self.T
            clear = [
                _Shared(self.clear_piece(c.box, self.enc.mats[s]))
                for s in range(len(self.segments))
            ]
            options = []
            for t in until_times(self.T):
                before = [clear[s] for s, (_, sb) in enumerate(self.segments) if sb <= t + eps]
                options.append(_And([self.inside(c.key, t, t)] + before))
            return _Or(options)
        return _Or([self.clause(sub) for sub in c.clauses])


def encode_agent(enc, j: int, conflict: type[Exception]) -> None:
    """Add agent ``j``'s spec clauses to the MILP ``enc`` (a ``milp._Encoder``); raise
    ``conflict`` naming the clause when one cannot hold whatever the coefficients."""
    spec = enc.sc.agents[j]
    if not spec.spec:
        return
    builder, compiler = _Builder(enc, j), _Compiler(enc)
    for i, c in enumerate(spec.spec):
        node = _simplify(builder.clause(c))
        if node is FALSE:
            raise conflict(
                f"agent {spec.name!r}: spec[{i}] cannot hold within the tube's speed and "
                "arena bounds"
            )
        compiler.compile(node, None)
