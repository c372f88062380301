"""Sound continuous-time verification of a tube set against a scenario.

Every STT condition (Definition 2.3 and eq. (5) of the paper, with the radius
convention) is written as a *slack* that must be >= 0 for all t in [0, t_c]; after t_c
each tube is held at its box at t_c for the scenario's ``stay_time``, and the obstacle
condition is checked for that held box over [t_c, t_c + stay_time] too:

=========  ============================================================================
kind       slack (metres)
=========  ============================================================================
start      gamma_L(0) - S_L and S_U - gamma_U(0), per dimension
target     gamma_L(t_c) - T_L and T_U - gamma_U(t_c), per dimension
arena      gamma_L(t) - (Y_L + r) and (Y_U - r) - gamma_U(t), per dimension
width      gamma_U(t) - gamma_L(t) - min_width, per dimension
obstacle   max over dimensions and sides of the gap between the tube and the unsafe box
           inflated by r, while the box is active (moving boxes included)
collision  max over dimensions and sides of the gap between two tubes, minus 2r
spec       an agent's STL clause (:mod:`stt_env.stl.tube_check`), from its witnesses
=========  ============================================================================

Each slack is a polynomial, or a maximum of polynomials, in t; its minimum over the
interval is enclosed by Bernstein branch-and-bound (:func:`stt_env.bernstein.min_of_max`)
— never a sampling grid. ``ok`` means every proven lower bound is >= ``-tol``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import bernstein
from .scenarios import Scenario
from .stl.clauses import kind_of
from .stl.tube_check import check_spec
from .tubes import Tube, TubeSet

__all__ = ["Violation", "VerificationReport", "verify", "DEFAULT_TOL"]

#: Default tolerance (metres): conditions count as met when no slack is below -DEFAULT_TOL.
DEFAULT_TOL = 1e-9

KINDS = ("start", "target", "arena", "width", "obstacle", "collision", "spec")


@dataclass(frozen=True)
class Violation:
    """One STT condition and how it fares at its worst time.

    Attributes
    ----------
    kind : str
        One of start, target, arena, width, obstacle, collision.
    agents : tuple of str
        The agent (or the pair, for collision).
    dim : int or None
        The dimension for per-dimension conditions; None for disjunctions over dimensions.
    time : float
        When the slack is smallest (s).
    amount : float
        How far the condition is violated there (metres, > 0 for a violation); for a met
        condition in :attr:`VerificationReport.worst`, minus the slack.
    obstacle : int or None
        Index of the unsafe box in ``scenario.obstacles`` for kind obstacle.
    side : str
        Which side or bound: "lower"/"upper" for per-dimension kinds, the clause (``spec[i] reach``)
        for kind spec, "" otherwise.
    """

    kind: str
    agents: tuple[str, ...]
    dim: int | None
    time: float
    amount: float
    obstacle: int | None = None
    side: str = ""

    def __str__(self) -> str:
        what = {"obstacle": f" obstacle {self.obstacle}", "collision": ""}.get(self.kind, "")
        dim = "" if self.dim is None else f" dim {self.dim}"
        side = f" {self.side}" if self.side else ""
        return (
            f"{self.kind:<9} {'/'.join(self.agents):<8}{what}{dim}{side} at t={self.time:.4f} "
            f"s by {self.amount:.6g} m"
        )


@dataclass(frozen=True)
class VerificationReport:
    """The result of :func:`verify`.

    Attributes
    ----------
    ok : bool
        Every condition holds for all t in [0, t_c + stay_time], up to ``tol``.
    margin : float
        The worst (smallest) slack over all conditions and times (metres); >= -tol when ok.
    violations : list of Violation
        One entry per violated condition (per agent, dimension, side, obstacle or pair),
        at the time it is worst.
    worst : Violation
        Where ``margin`` occurs (its ``amount`` is ``-margin``).
    tol : float
        The tolerance used (metres).
    checked : int
        How many conditions were checked.
    margins : dict of str to float
        The smallest slack of each kind checked (metres). Tubes that start exactly on
        their start box have ``margin == 0``; ``margins["obstacle"]`` and
        ``margins["collision"]`` (see :attr:`clearance`) say how much room they keep.
    witnesses : dict of str to list of dict
        Per agent with STL clauses, the witness of each clause (:mod:`stt_env.stl.tube_check`).
    """

    ok: bool
    margin: float
    violations: list[Violation]
    worst: Violation
    tol: float
    checked: int
    margins: dict[str, float] = field(default_factory=dict)
    witnesses: dict[str, list[dict]] = field(default_factory=dict)

    @property
    def clearance(self) -> float:
        """The smallest obstacle or collision slack (metres); inf when there is none."""
        return min(
            (self.margins[k] for k in ("obstacle", "collision") if k in self.margins),
            default=float("inf"),
        )

    def by_kind(self) -> dict[str, list[Violation]]:
        """Violations grouped by kind (every kind present as a key)."""
        out: dict[str, list[Violation]] = {k: [] for k in KINDS}
        for v in self.violations:
            out[v.kind].append(v)
        return out

    def to_dict(self) -> dict:
        """JSON-ready fields: ok, margin (m), checked, violations (count), tol (m), summary."""
        return {
            "ok": bool(self.ok),
            "margin": float(self.margin),
            "checked": self.checked,
            "violations": len(self.violations),
            "tol": self.tol,
            "summary": self.summary(),
        }

    def summary(self) -> str:
        """A human-readable multi-line summary."""
        head = (
            f"{'OK' if self.ok else 'FAILED'}: {self.checked} conditions, margin "
            f"{self.margin:+.6g} m "
            f"(worst: {self.worst.kind} {'/'.join(self.worst.agents)} at t={self.worst.time:.4f} "
            f"s), clearance {self.clearance:+.6g} m, {len(self.violations)} violation(s), tol "
            f"{self.tol:g} m"
        )
        return "\n".join([head] + [f"  {v}" for v in self.violations])

    def __str__(self) -> str:
        return self.summary()


@dataclass
class _Collector:
    tol: float
    horizon: float
    records: list[tuple[float, float, Violation]] = field(default_factory=list)  # (lower, value, v)

    def add(
        self,
        lower: float,
        value: float,
        kind: str,
        agents: tuple[str, ...],
        dim,
        time,
        obstacle=None,
        side="",
    ):
        self.records.append(
            (lower, value, Violation(kind, agents, dim, float(time), -float(value), obstacle, side))
        )

    def minimum(
        self,
        coeffs: np.ndarray,
        t0: float,
        t1: float,
        kind,
        agents,
        dim=None,
        obstacle=None,
        side="",
    ):
        """Record the minimum over t in [t0, t1] of max_k p_k, ``coeffs`` (K, n+1) on [t0, t1]."""
        res = bernstein.min_of_max(coeffs, tol=self.tol / 10)
        self.add(res.lower, res.value, kind, agents, dim, t0 + res.s * (t1 - t0), obstacle, side)


def _window(coeffs: np.ndarray, horizon: float, t0: float, t1: float) -> np.ndarray:
    """Coefficients (..., n+1) on [0, horizon] restricted to [t0, t1]."""
    if t0 <= 0.0 and t1 >= horizon:
        return coeffs
    s = bernstein.subdivision_matrix(coeffs.shape[-1] - 1, t0 / horizon, t1 / horizon)
    return coeffs @ s.T


def _check_inputs(scenario: Scenario, tubes: TubeSet) -> None:
    missing = [a for a in scenario.agent_names if a not in tubes]
    extra = [a for a in tubes if a not in scenario.agent_names]
    if missing or extra:
        raise ValueError(
            f"tube set does not match scenario {scenario.name!r}: missing {missing}, extra {extra}"
        )
    if tubes.dim != scenario.dim:
        raise ValueError(f"tubes are {tubes.dim}-D, scenario {scenario.name!r} is {scenario.dim}-D")
    if abs(tubes.horizon - scenario.horizon) > 1e-12:
        raise ValueError(
            f"tube horizon {tubes.horizon} s differs from scenario horizon {scenario.horizon} s"
        )


def verify(
    scenario: Scenario, tubes: TubeSet | dict[str, Tube], tol: float = DEFAULT_TOL
) -> VerificationReport:
    """Check every STT condition for all t in [0, t_c + stay_time].

    Parameters
    ----------
    scenario : Scenario
        The task; ``agent_radius`` is applied as described in :mod:`stt_env.scenarios`.
    tubes : TubeSet or dict of str to Tube
        One tube per agent of the scenario.
    tol : float
        Tolerance (metres), at most 1e-9 by default; conditions count as met when their
        proven lower bound is >= -tol.

    Returns
    -------
    VerificationReport
    """
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    if not isinstance(tubes, TubeSet):
        tubes = TubeSet(tubes)
    _check_inputs(scenario, tubes)
    T, r, n = scenario.horizon, scenario.agent_radius, scenario.dim
    names = scenario.agent_names
    # common degree, at least 1 so that a moving box (linear in t) is representable
    degree = max(1, max(tubes[a].degree for a in names))
    # (M, dim, n+1) Bernstein coefficients at a common degree
    lo = np.stack([bernstein.elevate(tubes[a].lower, degree) for a in names])
    hi = np.stack([bernstein.elevate(tubes[a].upper, degree) for a in names])
    col = _Collector(tol, T)
    witnesses: dict[str, list[dict]] = {}
    arena_lo, arena_hi = scenario.arena.lo_array + r, scenario.arena.hi_array - r

    for j, spec in enumerate(scenario.agents):
        who = (spec.name,)
        for which, t, box, k in (("start", 0.0, spec.start, 0), ("target", T, spec.target, -1)):
            for i in range(n):
                v = lo[j, i, k] - box.lo[i]
                col.add(v, v, which, who, i, t, side="lower")
                v = box.hi[i] - hi[j, i, k]
                col.add(v, v, which, who, i, t, side="upper")
        for i in range(n):
            col.minimum(lo[j, i] - arena_lo[i], 0.0, T, "arena", who, i, side="lower")
            col.minimum(arena_hi[i] - hi[j, i], 0.0, T, "arena", who, i, side="upper")
            col.minimum(hi[j, i] - lo[j, i] - scenario.min_width, 0.0, T, "width", who, i)
        for k, ob in enumerate(scenario.obstacles):
            win = ob.window(T)
            if win is None:
                continue
            t0, t1 = win
            olo, ohi, vel = ob.box.lo_array - r, ob.box.hi_array + r, np.asarray(ob.velocity)
            if t1 - t0 <= 0.0:  # a single instant
                low, high = tubes[spec.name].bounds(t0)
                v = float(np.max(np.maximum(olo + vel * t0 - high, low - ohi - vel * t0)))
                col.add(v, v, "obstacle", who, None, t0, obstacle=k)
                continue
            sub_lo = _window(lo[j], T, t0, t1)
            sub_hi = _window(hi[j], T, t0, t1)
            move = bernstein.linear(vel * t0, vel * (t1 - t0), degree)  # (dim, n+1)
            below = (olo[:, None] + move) - sub_hi  # tube under the box in dim i
            above = sub_lo - (ohi[:, None] + move)  # tube over the box in dim i
            col.minimum(np.concatenate([below, above]), t0, t1, "obstacle", who, None, obstacle=k)
        if scenario.stay_time > 0:  # the tube held at its box at t_c during the stay
            for k, ob in enumerate(scenario.obstacles):
                held = ob.clearance(lo[j, :, -1], hi[j, :, -1], T, scenario.end_time)
                if held is not None:
                    col.add(held[0] - r, held[1] - r, "obstacle", who, None, held[2], obstacle=k)

        if spec.spec:  # STL clauses, from the certificate's witnesses where recorded
            recorded = (tubes.certificate.get("stl") or {}).get(spec.name)
            checks = check_spec(spec.spec, tubes[spec.name], r, scenario.end_time, tol, recorded)
            witnesses[spec.name] = [chk.witness for chk in checks]
            for i, (clause, chk) in enumerate(zip(spec.spec, checks)):
                col.add(
                    chk.lower,
                    chk.value,
                    "spec",
                    who,
                    None,
                    chk.time,
                    side=f"spec[{i}] {kind_of(clause)}",
                )

    for j in range(len(names)):
        for k in range(j + 1, len(names)):
            pair = np.concatenate([lo[k] - hi[j] - 2 * r, lo[j] - hi[k] - 2 * r])
            col.minimum(pair, 0.0, T, "collision", (names[j], names[k]))

    violations = [v for lower, value, v in col.records if lower < -tol]
    lower, value, worst = min(col.records, key=lambda rec: rec[1])
    margins: dict[str, float] = {}
    for _, val, v in col.records:
        margins[v.kind] = min(margins.get(v.kind, np.inf), float(val))
    return VerificationReport(
        ok=not violations,
        margin=float(value),
        violations=sorted(violations, key=lambda v: -v.amount),
        worst=worst,
        tol=tol,
        checked=len(col.records),
        margins=margins,
        witnesses=witnesses,
    )
