"""A spec as rtamt's STL text, for checking :mod:`stt_env.stl.semantics` against rtamt.

Pure strings (rtamt itself is a test extra): the centre's coordinates are the variables
``x0 .. x{n-1}``, times are seconds (the trace's time stamps), the clauses map to

* reach: ``eventually[a:b](always[0:d](in B))`` (``eventually[a:b](in B)`` for d = 0);
* stay: ``always[a:b](in B)``; avoid: ``always[a:b](not in B)``;
* until: ``(not in B) until (in K)``; either: ``or``; a spec: ``and``;

with ``in B`` the conjunction ``x_i >= lo_i and x_i <= hi_i`` (``or`` over a union).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..geometry import Box
from .clauses import Avoid, AvoidUntil, Clause, Either, Reach, Stay

__all__ = ["rtamt_formula", "variables"]


def variables(dim: int) -> list[str]:
    """The variable names of the centre's coordinates."""
    return [f"x{i}" for i in range(dim)]


def _num(v: float) -> str:
    return f"{float(v):.12f}"


def _box(box: Box) -> str:
    return (
        "("
        + " and ".join(
            f"(x{i} >= {_num(lo)}) and (x{i} <= {_num(hi)})"
            for i, (lo, hi) in enumerate(zip(box.lo, box.hi))
        )
        + ")"
    )


def _union(boxes: Sequence[Box]) -> str:
    return _box(boxes[0]) if len(boxes) == 1 else "(" + " or ".join(_box(b) for b in boxes) + ")"


def _clause(c: Clause) -> str:
    if isinstance(c, Reach):
        a, b = c.window
        inner = _union(c.boxes)
        if c.stay_for > 0:
            inner = f"(always[0:{_num(c.stay_for)}]{inner})"
        return f"(eventually[{_num(a)}:{_num(b)}]{inner})"
    if isinstance(c, Stay):
        return f"(always[{_num(c.window[0])}:{_num(c.window[1])}]{_union(c.boxes)})"
    if isinstance(c, Avoid):
        return f"(always[{_num(c.window[0])}:{_num(c.window[1])}](not {_box(c.box)}))"
    if isinstance(c, AvoidUntil):
        return f"((not {_box(c.box)}) until {_box(c.key)})"
    if isinstance(c, Either):
        return "(" + " or ".join(_clause(s) for s in c.clauses) + ")"
    raise TypeError(f"not a clause: {c!r}")


def rtamt_formula(clauses: Sequence[Clause]) -> str:
    """The conjunction of ``clauses`` as one rtamt STL formula."""
    return " and ".join(_clause(c) for c in clauses)
