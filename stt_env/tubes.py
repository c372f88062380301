"""Spatiotemporal tubes: per agent and dimension a lower and an upper polynomial in time.

A :class:`Tube` stores, for each output dimension i, the Bernstein coefficients of
gamma_{i,L} and gamma_{i,U} on [0, t_c] (time normalised to s = t / t_c). That basis is
what synthesis constrains, verification bounds and evaluation uses (the Bernstein basis
is non-negative and sums to one, so evaluating with it is accurate at any degree).
A :class:`TubeSet` maps agent names to tubes and round-trips through JSON losslessly.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from . import bernstein, validate

__all__ = ["Tube", "TubeSet", "tube_rows"]

FORMAT = "stt_env.tubes/1"
MAX_COEFFS = bernstein.MAX_DEGREE + 1


@dataclass(frozen=True, eq=False)
class Tube:
    """One agent's tube ``[gamma_L(t), gamma_U(t)]`` in every dimension, t in [0, horizon].

    Parameters
    ----------
    lower, upper : array_like, shape (dim, degree+1)
        Bernstein coefficients (metres) of the lower and upper boundary of each
        dimension on [0, horizon].
    horizon : float
        t_c (s).
    """

    lower: np.ndarray
    upper: np.ndarray
    horizon: float
    _bern: np.ndarray = field(init=False, repr=False)
    _dbern: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lower = np.array(self.lower, dtype=float, ndmin=2)
        upper = np.array(self.upper, dtype=float, ndmin=2)
        if lower.ndim != 2 or lower.shape != upper.shape:
            raise ValueError(
                f"Tube lower and upper must both have shape (dim, degree+1); got {lower.shape} and "
                f"{upper.shape}"
            )
        bernstein.check_degree(lower.shape[1] - 1, "Tube degree")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError("Tube coefficients must be finite")
        horizon = float(self.horizon)
        if not (math.isfinite(horizon) and horizon > 0):
            raise ValueError(f"Tube.horizon must be > 0 s, got {self.horizon}")
        lower.setflags(write=False)
        upper.setflags(write=False)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "horizon", horizon)
        bern = np.stack([lower, upper])  # (2, dim, n+1): [lower, upper]
        object.__setattr__(self, "_bern", bern)
        object.__setattr__(self, "_dbern", bernstein.derivative(bern) / horizon)

    # -- construction -----------------------------------------------------------------
    @classmethod
    def from_power_coefficients(
        cls, lower: Sequence[Sequence[float]], upper: Sequence[Sequence[float]], horizon: float
    ) -> "Tube":
        """A tube from power-basis coefficients in t (lowest order first), as printed in papers.

        ``lower[i]`` and ``upper[i]`` are the coefficients of gamma_{i,L}(t) and
        gamma_{i,U}(t) = c0 + c1 t + c2 t^2 + ...; lengths may differ (padded with zeros).
        """
        rows = [list(map(float, r)) for r in lower] + [list(map(float, r)) for r in upper]
        if len(lower) != len(upper) or not lower:
            raise ValueError(
                f"need one lower and one upper list per dimension, got {len(lower)} and "
                f"{len(upper)}"
            )
        n = bernstein.check_degree(max(len(r) for r in rows) - 1, "Tube degree")
        scale = float(horizon) ** np.arange(n + 1)  # t^k = (T s)^k
        a = np.array([r + [0.0] * (n + 1 - len(r)) for r in rows]) * scale
        b = bernstein.power_to_bernstein(a)
        dim = len(lower)
        return cls(b[:dim], b[dim:], horizon)

    def to_power_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """Power coefficients in t (lowest first) of the lower and upper boundaries, each (dim,
        n+1)."""
        scale = self.horizon ** -np.arange(self.degree + 1, dtype=float)
        power = bernstein.bernstein_to_power(self._bern)
        return power[0] * scale, power[1] * scale

    # -- properties -------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Output dimension n."""
        return self.lower.shape[0]

    @property
    def degree(self) -> int:
        """Polynomial degree of every boundary."""
        return self.lower.shape[1] - 1

    # -- evaluation -------------------------------------------------------------------
    def bounds(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(gamma_L(t), gamma_U(t))``: shape (dim,) each for scalar t, (len(t), dim) for an
        array."""
        v = _evaluate(self._bern, np.asarray(t, dtype=float) / self.horizon)
        return v[..., 0, :], v[..., 1, :]

    def derivative(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(d gamma_L/dt, d gamma_U/dt)`` (m/s), shapes as :meth:`bounds`."""
        v = _evaluate(self._dbern, np.asarray(t, dtype=float) / self.horizon)
        return v[..., 0, :], v[..., 1, :]

    def center(self, t: np.ndarray | float) -> np.ndarray:
        """Tube centre (gamma_L + gamma_U) / 2, shapes as :meth:`bounds`."""
        lo, hi = self.bounds(t)
        return (lo + hi) / 2.0

    def width(self, t: np.ndarray | float) -> np.ndarray:
        """Tube width gamma_U - gamma_L, shapes as :meth:`bounds`."""
        lo, hi = self.bounds(t)
        return hi - lo

    def contains(self, t: float, point: np.ndarray) -> bool:
        """Whether ``point`` (shape (dim,)) is strictly inside the tube at time ``t``."""
        lo, hi = self.bounds(t)
        return bool(np.all((lo < point) & (point < hi)))

    # -- Lipschitz --------------------------------------------------------------------
    def lipschitz(self, boundary: str = "both", tol: float = 1e-12) -> float:
        """Exact Lipschitz constant: max over [0, t_c] and dimensions of |d gamma/dt| (m/s).

        ``boundary`` is ``"lower"``, ``"upper"`` or ``"both"``. Computed by sound Bernstein
        branch-and-bound on the derivative: the result is a proven upper bound that
        exceeds the exact maximum by at most ``tol`` (plus rounding, ~1e-13 relative).
        """
        sel = {"lower": [self.lower], "upper": [self.upper], "both": [self.lower, self.upper]}
        if boundary not in sel:
            raise ValueError(f"boundary must be 'lower', 'upper' or 'both', got {boundary!r}")
        d = np.concatenate([bernstein.derivative(c) for c in sel[boundary]]) / self.horizon
        best = 0.0
        # max |coefficient| bounds a row's max |p| (convex hull) and is exact when an end
        # coefficient attains it (p(0), p(1)): rows by that bound, stop when none can beat best
        bound = np.max(np.abs(d), axis=1)
        for r in np.argsort(-bound, kind="stable"):
            row = d[r]
            if bound[r] <= best:
                break
            if max(abs(row[0]), abs(row[-1])) >= bound[r]:
                best = float(bound[r])
                continue
            # max |p| = max(-min p, -min(-p)); the proven lower bounds of both minima
            # make the result an upper bound on the exact constant.
            neg = -bernstein.min_of_max(row[None, :], tol=tol).lower
            pos = -bernstein.min_of_max(-row[None, :], tol=tol).lower
            best = max(best, neg, pos)
        return best

    # -- serialisation ----------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready dict (Bernstein basis; floats are stored exactly by ``repr``)."""
        return {"horizon": self.horizon, "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "tube") -> "Tube":
        """Inverse of :meth:`to_dict`, as strict as scenario JSON: numbers are JSON numbers
        (never strings or bools), no unknown keys; ``ValueError`` naming ``where`` on bad input."""
        data = validate.check_keys(data, where, ("horizon", "lower", "upper"))
        horizon = validate.number(data["horizon"], f"{where}.horizon")
        sides = []
        for side in ("lower", "upper"):
            rows = data[side]
            listed = isinstance(rows, (Sequence, np.ndarray)) and not isinstance(rows, (str, bytes))
            if not listed or not len(rows):
                raise ValueError(
                    f"{where}.{side} must be a list of coefficient lists, got {validate.show(rows)}"
                )
            for i, row in enumerate(rows):
                long = isinstance(row, Sequence) and not isinstance(row, (str, bytes))
                if long and len(row) > MAX_COEFFS:
                    raise ValueError(
                        f"{where}.{side}[{i}] has {len(row)} coefficients, i.e. degree "
                        f"{len(row) - 1}; "
                        f"the degree must be <= {bernstein.MAX_DEGREE} (bernstein.MAX_DEGREE)"
                    )
            at = f"{where}.{side}"
            sides.append([validate.numbers_list(r, f"{at}[{k}]") for k, r in enumerate(rows)])
        try:
            return cls(np.array(sides[0], float), np.array(sides[1], float), horizon)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from exc

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Tube)
            and self.horizon == other.horizon
            and self.lower.shape == other.lower.shape
            and bool(
                np.array_equal(self.lower, other.lower) and np.array_equal(self.upper, other.upper)
            )
        )

    __hash__ = None  # type: ignore[assignment]


class TubeSet(Mapping[str, Tube]):
    """Agent name -> :class:`Tube`, in the scenario's agent order, plus metadata.

    Parameters
    ----------
    tubes : mapping of str to Tube
        One tube per agent, all with the same horizon and dimension.
    scenario_digest : str, optional
        :meth:`Scenario.digest` of the task the tubes were made for.
    certificate : dict, optional
        Free-form record of how the tubes were made (synthesis settings, timings, checks).
    """

    def __init__(
        self,
        tubes: Mapping[str, Tube],
        scenario_digest: str | None = None,
        certificate: Mapping[str, Any] | None = None,
    ) -> None:
        self._tubes = dict(tubes)
        if not self._tubes:
            raise ValueError("TubeSet needs at least one tube")
        horizons = {t.horizon for t in self._tubes.values()}
        dims = {t.dim for t in self._tubes.values()}
        if len(horizons) != 1 or len(dims) != 1:
            raise ValueError(
                f"tubes in a TubeSet must share horizon and dimension; got {horizons} and {dims}"
            )
        self.scenario_digest = scenario_digest
        self.certificate: dict[str, Any] = dict(certificate or {})
        self._stack: tuple[np.ndarray, np.ndarray] = ()

    def __getitem__(self, name: str) -> Tube:
        try:
            return self._tubes[name]
        except KeyError:
            raise KeyError(
                f"no tube for agent {name!r}; tubes exist for {list(self._tubes)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._tubes)

    def __len__(self) -> int:
        return len(self._tubes)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, TubeSet)
            and list(self) == list(other)
            and all(self[k] == other[k] for k in self)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"TubeSet({list(self._tubes)}, horizon={self.horizon}, digest={self.scenario_digest})"
        )

    @property
    def horizon(self) -> float:
        """t_c (s)."""
        return next(iter(self._tubes.values())).horizon

    @property
    def dim(self) -> int:
        """Output dimension n."""
        return next(iter(self._tubes.values())).dim

    def stacked_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """Bernstein coefficients (in s = t / t_c) of every tube, in tube order, and of its time
        derivative (per second), elevated to a common degree n: shapes (M, 2, dim, n+1) and
        (M, 2, dim, n) (cached, read-only arrays). What batched evaluations across tube sets (the
        core's tube tables, :class:`~stt_env.tube_batch.TubeBatch`) stack."""
        if not self._stack:
            n = max(t.degree for t in self._tubes.values())
            coeffs = np.stack([bernstein.elevate(t._bern, n) for t in self._tubes.values()])
            deriv = bernstein.derivative(coeffs) / self.horizon
            if n == 0:  # a constant tube: its derivative is the constant 0
                deriv = np.zeros(coeffs.shape)
            coeffs.setflags(write=False)
            deriv.setflags(write=False)
            self._stack = (coeffs, deriv)
        return self._stack

    def _rows(
        self, t: np.ndarray | float, rows: np.ndarray | None, deriv: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        M = len(self._tubes)
        if isinstance(t, (float, int)) or np.ndim(t) == 0:
            t_arr = np.full(M if rows is None else len(rows), float(t))
        else:
            t_arr = np.asarray(t, dtype=float)
            m = M if rows is None else len(rows)
            if t_arr.shape != (m,):
                raise ValueError(f"per-agent times must have shape ({m},), got {t_arr.shape}")
        s = np.clip(t_arr / self.horizon, 0.0, 1.0)[:, None, None]
        coeffs = self.stacked_coefficients()[deriv]
        if rows is not None:
            coeffs = coeffs[rows]
        v = bernstein.values(coeffs, s)  # (m, 2, dim)
        if deriv:  # the held boxes do not move
            v = v * ((t_arr >= 0.0) & (t_arr < self.horizon))[:, None, None]
        return v[:, 0], v[:, 1]

    def bounds_grid(
        self, t: np.ndarray, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the selected tubes (m,) at each of the times ``t`` (B,) (s): lower, upper (B,
        m, dim).

        Held outside [0, t_c] like :meth:`bounds`; row (b, j) equals ``bounds(t[b], rows)[.][j]``.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        s = np.clip(t / self.horizon, 0.0, 1.0)
        coeffs = self.stacked_coefficients()[False]
        if rows is not None:
            coeffs = coeffs[rows]
        shape = coeffs.shape[:-1]  # (m, 2, dim)
        flat = coeffs.reshape(-1, 1, coeffs.shape[-1])  # (m*2*dim, 1, n+1) against s (B,)
        v = bernstein.values(flat, s).T.reshape(
            (t.size,) + shape
        )  # B innermost, then (B, m, 2, dim)
        return v[:, :, 0], v[:, :, 1]

    def bounds(
        self, t: np.ndarray | float, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Every tube's lower and upper bounds at time ``t``, vectorised over agents.

        Parameters
        ----------
        t : float or ndarray, shape (m,)
            One time (s) for all, or one per selected agent. Outside [0, t_c] the tubes are
            held at their boxes at 0 and t_c (the "stay" after the deadline).
        rows : ndarray of int, shape (m,), optional
            Which agents, as positions in this set's order; default all M.

        Returns
        -------
        (ndarray, ndarray)
            Lower and upper bounds, each (m, dim) (metres).
        """
        return self._rows(t, rows, deriv=False)

    def derivative(
        self, t: np.ndarray | float, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Time derivatives (m/s) of the bounds of :meth:`bounds` (right derivative); zero
        outside [0, t_c), where the tubes are held."""
        return self._rows(t, rows, deriv=True)

    # -- JSON -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready dict; :meth:`from_dict` restores an equal TubeSet."""
        return {
            "format": FORMAT,
            "scenario_digest": self.scenario_digest,
            "tubes": {name: tube.to_dict() for name, tube in self._tubes.items()},
            "certificate": self.certificate,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """The set as JSON text; also written to ``path`` when given (atomically: an interrupted
        write leaves the old file or the new one, never half of it)."""
        text = json.dumps(self.to_dict(), indent=1, default=_json_default) + "\n"
        if path is not None:
            validate.write_text_atomic(path, text)
        return text

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TubeSet":
        """Inverse of :meth:`to_dict`; ``ValueError`` naming the key on malformed input."""
        if (
            not isinstance(data, Mapping)
            or "tubes" not in data
            or not isinstance(data["tubes"], Mapping)
        ):
            raise ValueError("tube set JSON must be an object with a 'tubes' object")
        optional = ("format", "scenario_digest", "certificate")
        data = validate.check_keys(data, "tube set JSON", ("tubes",), optional)
        if data.get("format", FORMAT) != FORMAT:
            raise ValueError(
                f"tube set JSON has format {data.get('format')!r}, expected {FORMAT!r}"
            )
        tubes = {name: Tube.from_dict(t, f"tubes[{name!r}]") for name, t in data["tubes"].items()}
        digest, certificate = data.get("scenario_digest"), data.get("certificate")
        if digest is not None and not isinstance(digest, str):
            raise ValueError(
                f"tube set JSON key 'scenario_digest' must be a string or null, got {digest!r}"
            )
        if certificate is not None and not isinstance(certificate, Mapping):
            raise ValueError(
                f"tube set JSON key 'certificate' must be an object, got {certificate!r}"
            )
        return cls(tubes, digest, certificate)

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> "TubeSet":
        """A TubeSet from JSON text or from a path to a JSON file.

        A ``str`` starting with ``{`` or ``[`` is JSON text; any other ``str`` or a
        ``Path`` is a file name (``OSError`` if it cannot be read). Strict JSON: duplicate
        keys, NaN/Infinity, deep nesting, non-UTF-8 files and an empty name are ``ValueError``.
        """
        if isinstance(text_or_path, str) and text_or_path.lstrip()[:1] in ("{", "["):
            data = validate.loads_json(text_or_path, "tube set")
        else:
            data = validate.read_json(text_or_path)  # names the file; refuses an empty name
        return cls.from_dict(data)

    @classmethod
    def from_power_table(
        cls, table: Mapping[str, Any], names: Sequence[str] | None = None
    ) -> "TubeSet":
        """A TubeSet from a printed table ``{"horizon": T, "tubes": {name: {"lower", "upper"}}}``.

        ``names`` renames the agents in order (e.g. the paper's R1..R4 to a scenario's names).
        """
        horizon = float(table["horizon"])
        items = list(table["tubes"].items())
        if names is not None and len(names) != len(items):
            raise ValueError(f"{len(names)} names for {len(items)} tubes")
        tubes = {
            (names[k] if names is not None else name): Tube.from_power_coefficients(
                t["lower"], t["upper"], horizon
            )
            for k, (name, t) in enumerate(items)
        }
        return cls(tubes)


def tube_rows(tubes, names) -> np.ndarray:
    """Positions (m,) of the agents ``names`` in the row order of ``tubes`` (a TubeSet, or
    anything iterating its agent names in row order); each name must be there."""
    order = list(tubes)
    return np.array([order.index(n) for n in names], dtype=np.int64)


def _evaluate(coeffs: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Polynomials ``coeffs`` (..., n+1) at ``s`` (scalar or (N,)): shape s.shape +
    coeffs.shape[:-1]."""
    s = np.asarray(s, dtype=float)
    return bernstein.values(coeffs, s.reshape(s.shape + (1,) * (coeffs.ndim - 1)))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    raise TypeError(f"cannot serialise {type(obj).__name__} to JSON")
