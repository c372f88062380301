"""Axis-aligned boxes and interval arithmetic: the one place for both.

Every set in a T-RAS task (arena, start, target, unsafe sets) is an axis-aligned box in
the output space (metres). Distances between boxes use the *axis gap*: the largest
per-axis separation, which is the quantity the STT conditions (Lemma 3.1 of the paper)
constrain. A positive gap ``g`` between two boxes implies a Euclidean distance >= g.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .validate import check_keys, numbers_list

__all__ = ["Box", "last_axis_norm", "last_axis_max", "last_axis_clip"]


def last_axis_norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (2 or 3 components), shape ``v.shape[:-1]``.

    Written out per component: faster than a reduction over a short axis, and the same
    operations for every row, whatever the array's other axes.
    """
    out = v[..., 0] * v[..., 0]
    for k in range(1, v.shape[-1]):
        out = out + v[..., k] * v[..., k]
    return np.sqrt(out)


def last_axis_clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``x`` (..., dim) clipped to [lo, hi] (broadcastable, (..., dim)), a new array.

    Per component: a column against a scalar (or a broadcast column) runs as one flat loop,
    where broadcasting against a (dim,) bound loops over inner axes of length dim.
    """
    out = np.empty(np.broadcast_shapes(x.shape, np.shape(lo), np.shape(hi)))
    for k in range(out.shape[-1]):
        np.minimum(np.maximum(x[..., k], lo[..., k]), hi[..., k], out=out[..., k])
    return out


def last_axis_max(a: np.ndarray) -> np.ndarray:
    """Maximum over a short last axis, shape ``a.shape[:-1]`` (written out per component)."""
    out = a[..., 0]
    for k in range(1, a.shape[-1]):
        out = np.maximum(out, a[..., k])
    return out


def _as_floats(values: Sequence[float], field: str) -> tuple[float, ...]:
    if isinstance(values, np.ndarray):
        values = values.ravel()
    out = numbers_list([values] if isinstance(values, numbers.Real) else values, f"Box.{field}")
    if not out:
        raise ValueError(f"Box.{field} must have at least one coordinate, got {values!r}")
    return out


@dataclass(frozen=True)
class Box:
    """A closed axis-aligned box ``[lo_0, hi_0] x ... x [lo_{n-1}, hi_{n-1}]``.

    Parameters
    ----------
    lo, hi : sequence of float, length n
        Lower and upper corners (metres). ``lo[i] < hi[i]`` in every dimension.

    Raises
    ------
    ValueError
        If the corners differ in length, are not finite, or ``lo[i] >= hi[i]``.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self) -> None:
        lo = _as_floats(self.lo, "lo")
        hi = _as_floats(self.hi, "hi")
        if len(lo) != len(hi):
            raise ValueError(
                f"Box corners differ in dimension: lo={lo} ({len(lo)}), hi={hi} ({len(hi)})"
            )
        bad = [i for i in range(len(lo)) if not lo[i] < hi[i]]
        if bad:
            i = bad[0]
            raise ValueError(
                f"Box is empty or inverted in dimension {i}: lo[{i}]={lo[i]} must be < "
                f"hi[{i}]={hi[i]}"
            )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    # -- basic properties -------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of dimensions n."""
        return len(self.lo)

    @property
    def lo_array(self) -> np.ndarray:
        """Lower corner as a float64 array, shape (n,)."""
        return np.array(self.lo)

    @property
    def hi_array(self) -> np.ndarray:
        """Upper corner as a float64 array, shape (n,)."""
        return np.array(self.hi)

    @property
    def center(self) -> np.ndarray:
        """Centre, shape (n,)."""
        return (self.lo_array + self.hi_array) / 2.0

    @property
    def half_size(self) -> np.ndarray:
        """Half the side lengths, shape (n,)."""
        return (self.hi_array - self.lo_array) / 2.0

    @property
    def size(self) -> np.ndarray:
        """Side lengths, shape (n,)."""
        return self.hi_array - self.lo_array

    # -- set operations ---------------------------------------------------------------
    def shifted(self, offset: Sequence[float]) -> "Box":
        """The box translated by ``offset`` (shape (n,))."""
        off = np.asarray(offset, dtype=float)
        if off.shape != (self.dim,):
            raise ValueError(f"Box.shifted: offset must have shape ({self.dim},), got {off.shape}")
        return Box(tuple(self.lo_array + off), tuple(self.hi_array + off))

    def inflated(self, r: float) -> "Box":
        """The box grown by ``r`` on every side (``r`` may be negative; raises if empty)."""
        return Box(tuple(self.lo_array - r), tuple(self.hi_array + r))

    def intersection(self, other: "Box") -> "Box | None":
        """The intersection, or None when it has no interior."""
        self._check_dim(other)
        lo = np.maximum(self.lo_array, other.lo_array)
        hi = np.minimum(self.hi_array, other.hi_array)
        return Box(tuple(lo), tuple(hi)) if np.all(lo < hi) else None

    def contains_box(self, other: "Box", tol: float = 0.0) -> bool:
        """Whether ``other`` lies inside this box (up to ``tol``)."""
        self._check_dim(other)
        return bool(
            np.all(other.lo_array >= self.lo_array - tol)
            and np.all(other.hi_array <= self.hi_array + tol)
        )

    def contains(self, point: Sequence[float] | np.ndarray, tol: float = 0.0) -> np.ndarray | bool:
        """Whether points lie in the box. ``point`` shape (n,) -> bool, (k, n) -> (k,) bools."""
        p = np.asarray(point, dtype=float)
        inside = np.all((p >= self.lo_array - tol) & (p <= self.hi_array + tol), axis=-1)
        return bool(inside) if inside.ndim == 0 else inside

    def gap(self, other: "Box") -> float:
        """Signed axis gap: the largest per-axis separation (metres).

        Positive when the boxes are apart (some axis separates them by that much),
        zero when they touch, negative when they overlap (minus the smallest overlap
        depth, i.e. how far the closer one must move to separate them).
        """
        self._check_dim(other)
        per_axis = np.maximum(other.lo_array - self.hi_array, self.lo_array - other.hi_array)
        return float(np.max(per_axis))

    def signed_distance(self, point: Sequence[float] | np.ndarray) -> np.ndarray | float:
        """Signed axis distance from points to the box: > 0 outside, < 0 inside.

        ``point`` shape (n,) -> float, (k, n) -> (k,). Outside it is the largest per-axis
        separation (a lower bound on the Euclidean distance); inside, minus the distance
        to the nearest face.
        """
        p = np.asarray(point, dtype=float)
        per_axis = np.maximum(self.lo_array - p, p - self.hi_array)
        d = np.max(per_axis, axis=-1)
        return float(d) if np.ndim(d) == 0 else d

    def euclidean_distance(self, point: Sequence[float] | np.ndarray) -> np.ndarray | float:
        """Euclidean distance from points to the box (0 inside). Shapes as ``signed_distance``."""
        p = np.asarray(point, dtype=float)
        d = np.linalg.norm(
            np.maximum(0.0, np.maximum(self.lo_array - p, p - self.hi_array)), axis=-1
        )
        return float(d) if np.ndim(d) == 0 else d

    def _check_dim(self, other: "Box") -> None:
        if other.dim != self.dim:
            raise ValueError(f"Box dimensions differ: {self.dim} vs {other.dim}")

    # -- serialisation ----------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready ``{"lo": [...], "hi": [...]}``."""
        return {"lo": list(self.lo), "hi": list(self.hi)}

    @classmethod
    def from_dict(cls, data: dict, where: str = "box") -> "Box":
        """Inverse of :meth:`to_dict`; raises ``ValueError`` naming ``where`` on bad input.

        ``data`` must have exactly the keys ``lo`` and ``hi``, each a list of JSON numbers.
        """
        check_keys(data, where, ("lo", "hi"))
        lo, hi = numbers_list(data["lo"], f"{where}.lo"), numbers_list(data["hi"], f"{where}.hi")
        try:
            return cls(lo, hi)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


def connected(region: Box, blocks: Sequence[Box], a: Box, b: Box) -> bool:
    """Whether boxes ``a`` and ``b`` are joined by a path in ``region`` that avoids the
    open interiors of ``blocks`` (a path may touch a block, run along it or pass a corner).

    Exact: the region is cut into the cells of the grid through every face; a cell is
    free when no block contains it, and free cells that share a point are neighbours.
    """
    import scipy.ndimage

    for box in (a, b, *blocks):
        region._check_dim(box)
    axes = []
    for i in range(region.dim):
        cuts = {region.lo[i], region.hi[i]}
        cuts.update(
            v for box in blocks for v in (box.lo[i], box.hi[i]) if region.lo[i] < v < region.hi[i]
        )
        axes.append(np.array(sorted(cuts)))
    mids = np.meshgrid(*[(x[1:] + x[:-1]) / 2 for x in axes], indexing="ij")
    pts = np.stack(mids, axis=-1)
    free = np.ones(pts.shape[:-1], dtype=bool)
    for box in blocks:
        free &= ~np.all((pts > box.lo_array) & (pts < box.hi_array), axis=-1)
    labels, _ = scipy.ndimage.label(free, structure=np.ones((3,) * region.dim))

    def touching(box: Box) -> set[int]:
        sel = tuple(
            slice(
                int(np.searchsorted(x, lo, "left")) - 1 if lo > x[0] else 0,
                int(np.searchsorted(x, hi, "right")),
            )
            for x, lo, hi in zip(axes, box.lo, box.hi)
        )
        return set(np.unique(labels[sel]).tolist()) - {0}

    return bool(touching(a) & touching(b))
