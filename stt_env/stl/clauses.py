"""The STL task language: clauses as frozen data, parsed from and written to JSON.

An agent's ``spec`` is a list of clauses, all of which must hold (a conjunction). Times
are seconds from 0, boxes constrain the agent's centre (metres). ``reach`` and ``stay``
accept a list of boxes, read as their union (stepping stones: "always on one of these").

==============================================  ==========================================
JSON                                            meaning
==============================================  ==========================================
``{"reach": B, "within": [a, b]}``              some t in [a, b] has y(t) in B
``{"reach": B, "within": [a, b], "stay_for": d}``  ... and y in B on all of [t, t + d]
``{"stay": B, "during": [a, b]}``               y(t) in B for every t in [a, b]
``{"avoid": B, "during": [a, b]}``              y(t) outside B for every t in [a, b]
``{"avoid": B, "until": K}``                    y outside B until y is first in K; K must be
                                                reached by the end of the task
``{"either": [clause, ...]}``                   at least one of the clauses holds
==============================================  ==========================================

``either`` nests to :data:`MAX_DEPTH` levels. A T-RAS agent (a ``target`` box and no
``spec``) is exactly :func:`tras_clauses`: reach the target within [t_c, t_c] and stay in
it during [t_c, t_c + stay_time]. An agent with both keeps that pair and adds its spec.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..geometry import Box
from ..validate import number, show

__all__ = [
    "KINDS",
    "MAX_DEPTH",
    "Avoid",
    "AvoidUntil",
    "Clause",
    "Either",
    "Reach",
    "SpecError",
    "Stay",
    "as_spec",
    "check_dims",
    "check_in_scenario",
    "clause_horizon",
    "clause_to_json",
    "kind_of",
    "parse_spec",
    "spec_horizon",
    "spec_to_json",
    "tras_clauses",
    "walk",
]

#: Deepest nesting of ``either`` accepted (an ``either`` inside an ``either`` is depth 2).
MAX_DEPTH = 3

#: Clause kinds, the first key of each JSON form.
KINDS = ("reach", "stay", "avoid", "until", "either")


class SpecError(ValueError):
    """A malformed spec; the message names the agent, the clause index and the key."""


def _window(value: Any, where: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") or len(value) != 2:
        raise SpecError(f"{where} must be [a, b] (s), got {show(value)}")
    a, b = number(value[0], f"{where}[0]"), number(value[1], f"{where}[1]")
    if a < 0:
        raise SpecError(f"{where} = {show([a, b])} starts before 0 s (expected 0 <= a <= b)")
    if b < a:
        raise SpecError(f"{where} = {show([a, b])} is empty: b < a (expected 0 <= a <= b)")
    return a, b


def _boxes(value: Any, where: str) -> tuple[Box, ...]:
    items = value if isinstance(value, (list, tuple)) else [value]
    if not items:
        raise SpecError(f"{where} is an empty list of boxes (expected a box or a non-empty list)")
    out = []
    for k, item in enumerate(items):
        here = f"{where}[{k}]" if isinstance(value, (list, tuple)) else where
        if isinstance(item, Box):
            out.append(item)
            continue
        try:
            out.append(Box.from_dict(item, here))
        except ValueError as exc:
            raise SpecError(str(exc)) from None
    return tuple(out)


def _check_boxes(boxes: Any, where: str) -> tuple[Box, ...]:
    boxes = tuple(boxes) if isinstance(boxes, (list, tuple)) else (boxes,)
    if not boxes or not all(isinstance(b, Box) for b in boxes):
        raise SpecError(f"{where} must be a Box or a non-empty tuple of Boxes, got {boxes!r}")
    if len({b.dim for b in boxes}) != 1:
        raise SpecError(f"{where}: boxes of different dimensions {[b.dim for b in boxes]}")
    return boxes


@dataclass(frozen=True)
class Reach:
    """Eventually within ``window`` (s) in one of ``boxes``, staying there ``stay_for`` s."""

    boxes: tuple[Box, ...]
    window: tuple[float, float]
    stay_for: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "boxes", _check_boxes(self.boxes, "Reach.boxes"))
        object.__setattr__(self, "window", _window(self.window, "Reach.window"))
        d = number(self.stay_for, "Reach.stay_for")
        if d < 0:
            raise SpecError(f"Reach.stay_for must be >= 0 s, got {d}")
        object.__setattr__(self, "stay_for", d)


@dataclass(frozen=True)
class Stay:
    """Always during ``window`` (s) in the union of ``boxes``."""

    boxes: tuple[Box, ...]
    window: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "boxes", _check_boxes(self.boxes, "Stay.boxes"))
        object.__setattr__(self, "window", _window(self.window, "Stay.window"))


@dataclass(frozen=True)
class Avoid:
    """Always during ``window`` (s) outside ``box`` (this agent only)."""

    box: Box
    window: tuple[float, float]

    def __post_init__(self) -> None:
        _check_boxes(self.box, "Avoid.box")
        object.__setattr__(self, "window", _window(self.window, "Avoid.window"))


@dataclass(frozen=True)
class AvoidUntil:
    """Outside ``box`` (the door) until first inside ``key``, which must be reached."""

    box: Box
    key: Box

    def __post_init__(self) -> None:
        _check_boxes((self.box, self.key), "AvoidUntil boxes")


@dataclass(frozen=True)
class Either:
    """At least one of ``clauses`` holds."""

    clauses: tuple[Clause, ...]

    def __post_init__(self) -> None:
        cl = tuple(self.clauses) if isinstance(self.clauses, (list, tuple)) else None
        if not cl:
            raise SpecError(
                f"Either.clauses must be a non-empty list of clauses, got {self.clauses!r}"
            )
        bad = [c for c in cl if not isinstance(c, CLAUSE_TYPES)]
        if bad:
            raise SpecError(f"Either.clauses holds a non-clause {bad[0]!r}")
        object.__setattr__(self, "clauses", cl)


Clause = Reach | Stay | Avoid | AvoidUntil | Either
CLAUSE_TYPES = (Reach, Stay, Avoid, AvoidUntil, Either)


# -- JSON -----------------------------------------------------------------------------------
_FORMS = {  # first key -> (required keys, optional keys)
    "reach": (("reach", "within"), ("stay_for",)),
    "stay": (("stay", "during"), ()),
    "either": (("either",), ()),
}


def _parse(data: Any, where: str, depth: int) -> Clause:
    if not isinstance(data, dict):
        raise SpecError(
            f"{where} must be a clause object with one of the keys {list(KINDS[:3])} "
            f"or 'either', got {show(data)}"
        )
    if "avoid" in data:
        second = "until" if "until" in data else "during"
        required, optional = ("avoid", second), ()
    else:
        kind = next((k for k in _FORMS if k in data), None)
        if kind is None:
            raise SpecError(
                f"{where} has none of the keys ['reach', 'stay', 'avoid', 'either']: "
                f"got keys {sorted(map(str, data))}"
            )
        required, optional = _FORMS[kind]
    for key in required:
        if key not in data:
            raise SpecError(
                f"{where}.{key} is missing (a {required[0]!r} clause needs {list(required)})"
            )
    unknown = sorted(str(k) for k in data if k not in required + optional)
    if unknown:
        raise SpecError(
            f"{where}.{unknown[0]}: unknown key for a {required[0]!r} clause "
            f"(known keys: {list(required + optional)})"
        )
    try:
        if required[0] == "reach":
            return Reach(
                _boxes(data["reach"], f"{where}.reach"),
                _window(data["within"], f"{where}.within"),
                _stay_for(data.get("stay_for", 0.0), f"{where}.stay_for"),
            )
        if required[0] == "stay":
            return Stay(
                _boxes(data["stay"], f"{where}.stay"), _window(data["during"], f"{where}.during")
            )
        if required[0] == "avoid":
            box = _single(data["avoid"], f"{where}.avoid")
            if second == "until":
                return AvoidUntil(box, _single(data["until"], f"{where}.until"))
            return Avoid(box, _window(data["during"], f"{where}.during"))
    except SpecError:
        raise
    except ValueError as exc:
        raise SpecError(str(exc)) from None
    items = data["either"]
    if not isinstance(items, list) or not items:
        raise SpecError(f"{where}.either must be a non-empty list of clauses, got {show(items)}")
    if depth >= MAX_DEPTH:
        raise SpecError(f"{where}.either nests deeper than {MAX_DEPTH} levels of 'either'")
    return Either(tuple(_parse(c, f"{where}.either[{k}]", depth + 1) for k, c in enumerate(items)))


def _stay_for(value: Any, where: str) -> float:
    d = number(value, where)
    if d < 0:
        raise SpecError(f"{where} = {d} must be >= 0 s")
    return d


def _single(value: Any, where: str) -> Box:
    if isinstance(value, list):
        raise SpecError(f"{where} must be one box {{'lo': [...], 'hi': [...]}}, got a list")
    return _boxes(value, where)[0]


def parse_spec(data: Any, agent: str, dim: int | None = None) -> tuple[Clause, ...]:
    """The clauses of agent ``agent``'s JSON ``spec`` (a non-empty list of clause objects).

    ``dim``: the arena's dimension, checked for every box. Raises :class:`SpecError` in one
    line naming the agent, the clause index and the key (``agent 'A': spec[1].within ...``).
    """
    head = f"agent {agent!r}: spec"
    if not isinstance(data, list) or not data:
        raise SpecError(f"{head} must be a non-empty list of clauses, got {show(data)}")
    out = []
    for i, item in enumerate(data):
        try:
            out.append(_parse(item, f"spec[{i}]", 0))
        except ValueError as exc:
            raise SpecError(f"agent {agent!r}: {exc}") from None
    if dim is not None:
        check_dims(out, agent, dim)
    return tuple(out)


def as_spec(value: Any, agent: str) -> tuple[Clause, ...]:
    """``value`` (a sequence of clauses) as a tuple; :class:`SpecError` naming a non-clause."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise SpecError(f"agent {agent!r}: spec must be a list of clauses, got {value!r}")
    out = tuple(value)
    for i, c in enumerate(out):
        if not isinstance(c, CLAUSE_TYPES):
            raise SpecError(f"agent {agent!r}: spec[{i}] is not a clause: {c!r}")
    return out


def check_dims(clauses: Sequence[Clause], agent: str, dim: int) -> None:
    """:class:`SpecError` naming the first box whose dimension is not ``dim``."""
    for path, clause in walk(clauses):
        for key, box in _named_boxes(clause):
            if box.dim != dim:
                raise SpecError(
                    f"agent {agent!r}: {path}.{key} is {box.dim}-D but the arena is {dim}-D"
                )


def _named_boxes(clause: Clause) -> Iterator[tuple[str, Box]]:
    if isinstance(clause, (Reach, Stay)):
        key = "reach" if isinstance(clause, Reach) else "stay"
        for k, b in enumerate(clause.boxes):
            yield (key if len(clause.boxes) == 1 else f"{key}[{k}]"), b
    elif isinstance(clause, Avoid):
        yield "avoid", clause.box
    elif isinstance(clause, AvoidUntil):
        yield "avoid", clause.box
        yield "until", clause.key


def kind_of(clause: Clause) -> str:
    """The clause's kind: reach, stay, avoid, until or either."""
    return {Reach: "reach", Stay: "stay", Avoid: "avoid", AvoidUntil: "until", Either: "either"}[
        type(clause)
    ]


def walk(clauses: Sequence[Clause], prefix: str = "spec") -> Iterator[tuple[str, Clause]]:
    """Every clause with its path (``spec[2]``, ``spec[2].either[0]``), parents first."""
    for i, c in enumerate(clauses):
        path = f"{prefix}[{i}]"
        yield path, c
        if isinstance(c, Either):
            yield from walk(c.clauses, f"{path}.either")


def _box_json(boxes: tuple[Box, ...]):
    return boxes[0].to_dict() if len(boxes) == 1 else [b.to_dict() for b in boxes]


def clause_to_json(clause: Clause) -> dict:
    """The JSON object of one clause (inverse of the parser)."""
    if isinstance(clause, Reach):
        out = {"reach": _box_json(clause.boxes), "within": list(clause.window)}
        if clause.stay_for:
            out["stay_for"] = clause.stay_for
        return out
    if isinstance(clause, Stay):
        return {"stay": _box_json(clause.boxes), "during": list(clause.window)}
    if isinstance(clause, Avoid):
        return {"avoid": clause.box.to_dict(), "during": list(clause.window)}
    if isinstance(clause, AvoidUntil):
        return {"avoid": clause.box.to_dict(), "until": clause.key.to_dict()}
    return {"either": [clause_to_json(c) for c in clause.clauses]}


def spec_to_json(clauses: Sequence[Clause]) -> list[dict]:
    """The JSON list of a spec."""
    return [clause_to_json(c) for c in clauses]


def clause_horizon(clause: Clause) -> float:
    """The latest time (s) the clause needs the trajectory for; 0 for ``until`` (its key
    may be reached any time up to the end of the task)."""
    if isinstance(clause, Reach):
        return clause.window[1] + clause.stay_for
    if isinstance(clause, (Stay, Avoid)):
        return clause.window[1]
    if isinstance(clause, AvoidUntil):
        return 0.0
    return max(clause_horizon(c) for c in clause.clauses)


def spec_horizon(clauses: Sequence[Clause]) -> float:
    """The latest time (s) any clause needs (0 for an empty spec)."""
    return max((clause_horizon(c) for c in clauses), default=0.0)


def tras_clauses(target: Box, t_c: float, stay_time: float = 0.0) -> tuple[Clause, ...]:
    """The T-RAS task as clauses: in ``target`` at ``t_c`` and during [t_c, t_c + stay_time]."""
    return (Reach((target,), (t_c, t_c)), Stay((target,), (t_c, t_c + stay_time)))


def check_in_scenario(
    clauses: Sequence[Clause],
    agent: str,
    arena: Box,
    r: float,
    min_width: float,
    obstacles: Sequence[Any],
    end: float,
) -> None:
    """:class:`SpecError` for a spec that no agent of this scenario can meet, named by clause
    and key: a box of the wrong dimension, a time after the task's ``end`` (s), a reach or stay
    box outside the arena shrunk by ``r`` or narrower than ``min_width``, or a reach box inside a
    static unsafe box (``obstacles``: :class:`~stt_env.scenarios.Obstacle`) active all the time."""
    check_dims(clauses, agent, arena.dim)
    free = arena.inflated(-r)
    walls = [
        (k, ob.box.inflated(r))
        for k, ob in enumerate(obstacles)
        if not ob.moving and ob.active[0] <= 0.0 and ob.active[1] >= end
    ]
    for path, c in walk(clauses):
        key = {Reach: "within", Stay: "during", Avoid: "during"}.get(type(c))
        if key and clause_horizon(c) > end + 1e-9:
            raise SpecError(
                f"agent {agent!r}: {path}.{key} needs t up to {clause_horizon(c):g} s but the task "
                f"ends at {end:g} s (horizon + stay_time)"
            )
        if not isinstance(c, (Reach, Stay, AvoidUntil)):
            continue
        for name, box in _named_boxes(c):
            if isinstance(c, AvoidUntil) and name == "avoid":
                continue
            part = free.intersection(box)
            if part is None:
                raise SpecError(
                    f"agent {agent!r}: {path}.{name} box {box} is outside the arena shrunk by "
                    f"the radius r={r}: {free}"
                )
            if any(part.size < min_width):
                raise SpecError(
                    f"agent {agent!r}: {path}.{name} box {box} is narrower than "
                    f"min_width={min_width} m (inside the arena shrunk by r={r})"
                )
            for k, wall in walls:
                if wall.contains_box(box):
                    raise SpecError(
                        f"agent {agent!r}: {path}.{name} box {box} lies inside unsafe box {k} "
                        f"(static, always active, inflated by r={r}): it can never be reached"
                    )
