"""The tubes of B envs that each play their own task: one :class:`~stt_env.tubes.TubeSet` per env.

A vector env over a task bank exposes its sub-envs' current tubes as a :class:`TubeBatch`
(``env.tubes``): ``of(b)`` is env b's TubeSet, and :meth:`TubeBatch.bounds` /
:meth:`TubeBatch.derivative` evaluate rows ``b * M + j`` (agent j of env b, env-major), with
the same floating-point operations as ``TubeSet.bounds`` of env b's set, so a controller
reading a batch acts bit for bit as on each env alone. Every set has the batch's agents,
horizon, dimension and (after elevation within the set) Bernstein degree.
"""

from __future__ import annotations

from typing import Iterator, Sequence

import numpy as np

from . import bernstein
from .tubes import TubeSet, tube_rows

__all__ = ["TubeBatch"]


class TubeBatch:
    """The current tubes of B envs (see the module docstring).

    Parameters
    ----------
    sets : sequence of TubeSet
        Env b's tubes, b = 0 .. B-1.
    names : sequence of str
        The agents, in row order (each set must have a tube for every one).
    """

    def __init__(self, sets: Sequence[TubeSet], names: Sequence[str]) -> None:
        self.names = list(names)
        sets = list(sets)
        if not sets:
            raise ValueError("TubeBatch needs at least one env's tubes")
        first = sets[0]
        self.horizon, self.dim = float(first.horizon), int(first.dim)
        self._degree = self._coeffs_of(first)[0].shape[-1]
        M = len(self.names)
        shape = (len(sets) * M, 2, self.dim)
        self._coeffs = np.zeros(shape + (self._degree,))
        self._deriv = np.zeros(shape + (self._coeffs_of(first)[1].shape[-1],))
        self._sets: list[TubeSet] = [first] * len(sets)
        self.set(range(len(sets)), sets)

    def _coeffs_of(self, tubes: TubeSet) -> tuple[np.ndarray, np.ndarray]:
        """``tubes``' stacked coefficients in :attr:`names` order: (M, 2, dim, n+1) and
        (M, 2, dim, n)."""
        if not isinstance(tubes, TubeSet):
            raise TypeError(f"tubes must be a TubeSet, got {type(tubes).__name__}")
        missing = [a for a in self.names if a not in tubes]
        if missing:
            raise KeyError(f"tubes have no tube for agent(s) {missing}; they cover {list(tubes)}")
        rows = tube_rows(tubes, self.names)
        coeffs, deriv = tubes.stacked_coefficients()
        return coeffs[rows], deriv[rows]

    def set(self, env_ids, sets: Sequence[TubeSet]) -> None:
        """Envs ``env_ids[i]`` now have the tubes ``sets[i]``; each is checked first (``KeyError``,
        ``ValueError`` naming the difference), so on an error nothing changes."""
        ids = [int(b) for b in env_ids]
        sets = list(sets)
        if len(ids) != len(sets):
            raise ValueError(f"TubeBatch.set got {len(ids)} env ids but {len(sets)} tube sets")
        parts = []
        for tubes in sets:
            coeffs, deriv = self._coeffs_of(tubes)
            if tubes.horizon != self.horizon or tubes.dim != self.dim:
                raise ValueError(
                    f"tubes of horizon {tubes.horizon} s and dimension {tubes.dim}, but the "
                    f"batch's are {self.horizon} s and {self.dim}"
                )
            if coeffs.shape[-1] != self._degree:
                raise ValueError(
                    f"tubes of Bernstein degree {coeffs.shape[-1] - 1}, but the batch's are of "
                    f"degree {self._degree - 1}"
                )
            parts.append((coeffs, deriv))
        M = len(self.names)
        for b, tubes, (coeffs, deriv) in zip(ids, sets, parts):
            self._coeffs[b * M : (b + 1) * M] = coeffs
            self._deriv[b * M : (b + 1) * M] = deriv
            self._sets[b] = tubes

    def of(self, b: int) -> TubeSet:
        """Env ``b``'s tubes."""
        return self._sets[b]

    @property
    def num_envs(self) -> int:
        return len(self._sets)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __len__(self) -> int:
        return len(self.names)

    def __repr__(self) -> str:
        return f"TubeBatch({self.num_envs} envs, {self.names}, horizon={self.horizon})"

    def bounds_grid(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every env's tubes at its time: ``t`` (B,) (s) -> lower, upper (B, M, dim), row b at
        ``t[b]`` (as ``TubeSet.bounds_grid`` of env b's set at that one time)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.size != self.num_envs:
            raise ValueError(f"bounds_grid needs one time per env ({self.num_envs}), got {t.size}")
        M = len(self.names)
        lo, hi = self._rows(np.repeat(t, M), np.arange(t.size * M), deriv=False)
        return lo.reshape(t.size, M, self.dim), hi.reshape(t.size, M, self.dim)

    def bounds(self, t: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (m,) x (dim,) of rows ``rows`` (m,) (``b * M + j``) at their
        times ``t`` (m,) (s), held outside [0, t_c] as :meth:`TubeSet.bounds`."""
        return self._rows(t, rows, deriv=False)

    def derivative(self, t: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Time derivatives (m/s) of :meth:`bounds`; zero outside [0, t_c)."""
        return self._rows(t, rows, deriv=True)

    def _rows(self, t, rows, deriv: bool) -> tuple[np.ndarray, np.ndarray]:
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim == 0:
            t_arr = np.full(rows.size, float(t_arr))
        if t_arr.shape != rows.shape:
            raise ValueError(f"per-row times must have shape {rows.shape}, got {t_arr.shape}")
        s = np.clip(t_arr / self.horizon, 0.0, 1.0)[:, None, None]
        v = bernstein.values((self._deriv if deriv else self._coeffs)[rows], s)  # (m, 2, dim)
        if deriv:  # the held boxes do not move
            v = v * ((t_arr >= 0.0) & (t_arr < self.horizon))[:, None, None]
        return v[:, 0], v[:, 1]
