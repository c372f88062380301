"""Polynomials in the Bernstein basis on [0, 1]: conversion, subdivision, sound bounds.

A degree-n polynomial ``p(s) = sum_k b_k C(n,k) s^k (1-s)^(n-k)`` lies between the
smallest and the largest of its coefficients ``b_k`` on [0, 1] (convex hull property),
and its coefficients on a sub-interval [a, b] are a fixed linear map of ``b`` (de
Casteljau). Both facts give linear, continuous-time constraints for synthesis and a
sound branch-and-bound for verification. Coefficient arrays have shape ``(..., n+1)``.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np

__all__ = [
    "power_to_bernstein",
    "bernstein_to_power",
    "evaluate",
    "values",
    "basis",
    "MAX_DEGREE",
    "check_degree",
    "binomials",
    "derivative",
    "elevate",
    "split",
    "subdivision_matrix",
    "linear",
    "MinResult",
    "min_of_max",
]

#: Relative floating-point allowance subtracted from every proven lower bound.
ROUNDING = 1e-13

#: Highest polynomial degree accepted anywhere (tubes, synthesis, files). The binomials
#: C(n, k) stay far below the float range (they overflow past n ~ 1029) and the verifier's
#: subdivisions stay cheap; shipped and synthesised tubes have degree <= 40 in practice.
MAX_DEGREE = 200


def check_degree(degree: object, what: str = "degree") -> int:
    """``degree`` as an int in [0, MAX_DEGREE]; ``ValueError`` naming ``what`` otherwise."""
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)):
        raise ValueError(f"{what} must be an integer in [0, {MAX_DEGREE}], got {degree!r}")
    if not 0 <= int(degree) <= MAX_DEGREE:
        raise ValueError(
            f"{what} must be in [0, {MAX_DEGREE}] (bernstein.MAX_DEGREE), got {degree}"
        )
    return int(degree)


@lru_cache(maxsize=64)
def _p2b(n: int) -> np.ndarray:
    """Matrix B with bernstein = B @ power for degree n (power coefficients in s)."""
    m = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for k in range(j + 1):
            m[j, k] = comb(j, k) / comb(n, k)
    return m


@lru_cache(maxsize=64)
def _b2p(n: int) -> np.ndarray:
    """Matrix P with power = P @ bernstein for degree n."""
    m = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for j in range(k + 1):
            m[k, j] = comb(n, k) * comb(k, j) * (-1) ** (k - j)
    return m


def power_to_bernstein(a: np.ndarray) -> np.ndarray:
    """Power coefficients in s (lowest first), shape (..., n+1) -> Bernstein, same shape."""
    a = np.asarray(a, dtype=float)
    return a @ _p2b(a.shape[-1] - 1).T


def bernstein_to_power(b: np.ndarray) -> np.ndarray:
    """Bernstein coefficients, shape (..., n+1) -> power coefficients in s (lowest first)."""
    b = np.asarray(b, dtype=float)
    return b @ _b2p(b.shape[-1] - 1).T


def evaluate(b: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """p(s) by de Casteljau (numerically stable). ``b`` (..., n+1), ``s`` broadcastable to (...)."""
    b = np.asarray(b, dtype=float)
    s = np.asarray(s, dtype=float)[..., None]
    work = np.broadcast_to(b, np.broadcast_shapes(b.shape, s.shape[:-1] + (b.shape[-1],)))
    for _ in range(b.shape[-1] - 1):
        work = (1 - s) * work[..., :-1] + s * work[..., 1:]
    return work[..., 0]


@lru_cache(maxsize=64)
def binomials(n: int) -> tuple[float, ...]:
    """The binomial coefficients ``C(n, k)``, k = 0..n, as floats."""
    return tuple(float(comb(n, k)) for k in range(n + 1))


def basis(n: int, s: np.ndarray | float) -> np.ndarray:
    """Degree-n Bernstein basis ``C(n,k) s^k (1-s)^(n-k)`` at ``s``: shape ``np.shape(s) + (n+1,)``.

    The terms are non-negative and sum to 1 on [0, 1], so ``basis(n, s) @ b`` evaluates
    a polynomial with an error of at most about ``n * eps * max|b|`` at any degree.
    """
    return np.moveaxis(_basis_first(n, s), 0, -1)


def _basis_first(n: int, s: np.ndarray | float) -> np.ndarray:
    """:func:`basis` with the k axis first: shape ``(n+1,) + np.shape(s)``."""
    s = np.asarray(s, dtype=float)
    # s^k and (1-s)^k by running products (plain IEEE multiplies, so every element is computed
    # the same way in any batch), then C(n,k) s^k (1-s)^(n-k)
    powers = np.empty((n + 1, 2) + s.shape)
    powers[0] = 1.0
    powers[1:, 0] = s
    powers[1:, 1] = 1.0 - s
    for k in range(2, n + 1):
        np.multiply(powers[k - 1], powers[1], out=powers[k])
    c = _binomial_array(n).reshape((n + 1,) + (1,) * s.ndim)
    return c * powers[:, 0] * powers[::-1, 1]


@lru_cache(maxsize=64)
def _binomial_array(n: int) -> np.ndarray:
    out = np.array(binomials(n))
    out.setflags(write=False)
    return out


def values(b: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """p(s) from Bernstein coefficients: the one evaluator of tubes (verifier, env, controller).

    Parameters
    ----------
    b : ndarray, shape (..., n+1)
        Bernstein coefficients on [0, 1].
    s : float or ndarray
        Normalised times in [0, 1], broadcastable against ``b.shape[:-1]``.

    Returns
    -------
    ndarray, shape ``broadcast(b.shape[:-1], s.shape)``

    The basis terms are non-negative and sum to 1, so the error is about ``(n+2) eps max|b|``
    at any degree (the power basis loses up to ~2^n of that). The sum runs over k in a fixed
    order, elementwise: a value never depends on the other entries of a batch.
    """
    b = np.asarray(b, dtype=float)
    n = b.shape[-1] - 1
    w = _basis_first(n, s)  # (n+1,) + s.shape
    out = w[0] * b[..., 0]
    term = np.empty_like(out)
    for k in range(1, n + 1):
        np.multiply(w[k], b[..., k], out=term)
        out += term
    return out


def derivative(b: np.ndarray) -> np.ndarray:
    """Bernstein coefficients of dp/ds, degree n-1: ``n (b_{k+1} - b_k)``. Degree 0 -> [0]."""
    b = np.asarray(b, dtype=float)
    n = b.shape[-1] - 1
    if n == 0:
        return np.zeros_like(b)
    return n * np.diff(b, axis=-1)


def elevate(b: np.ndarray, m: int) -> np.ndarray:
    """The same polynomial written with degree ``m >= n`` coefficients."""
    b = np.asarray(b, dtype=float)
    n = b.shape[-1] - 1
    if m < n:
        raise ValueError(f"cannot elevate degree {n} to lower degree {m}")
    for d in range(n, m):
        k = np.arange(1, d + 1) / (d + 1)
        inner = k * b[..., :-1] + (1 - k) * b[..., 1:]
        b = np.concatenate([b[..., :1], inner, b[..., -1:]], axis=-1)
    return b


def split(b: np.ndarray, s: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """De Casteljau split at ``s``: coefficients on [0, s] and on [s, 1] (each rescaled to [0,
    1])."""
    work = np.array(b, dtype=float)
    n = work.shape[-1] - 1
    left = np.empty_like(work)
    right = np.empty_like(work)
    left[..., 0] = work[..., 0]
    right[..., n] = work[..., n]
    for r in range(1, n + 1):
        work = (1 - s) * work[..., :-1] + s * work[..., 1:]
        left[..., r] = work[..., 0]
        right[..., n - r] = work[..., -1]
    return left, right


@lru_cache(maxsize=512)
def _subdivision_matrix(n: int, a: float, b: float) -> np.ndarray:
    rows = np.eye(n + 1)  # row i: the image of the i-th unit coefficient vector
    if b < 1.0:
        rows, _ = split(rows, b)  # coefficients on [0, b]
    if a > 0.0:
        _, rows = split(rows, a / b)  # then [a, b] inside [0, b]
    return rows.T


def subdivision_matrix(n: int, a: float, b: float) -> np.ndarray:
    """Matrix S, shape (n+1, n+1), with ``coeffs on [a, b] = S @ coeffs on [0, 1]``."""
    if not 0.0 <= a < b <= 1.0:
        raise ValueError(f"need 0 <= a < b <= 1, got a={a}, b={b}")
    return _subdivision_matrix(int(n), float(a), float(b)).copy()


def linear(c0: np.ndarray | float, c1: np.ndarray | float, n: int) -> np.ndarray:
    """Degree-n Bernstein coefficients of ``c0 + c1 s``; shape broadcast(c0, c1) + (n+1,)."""
    k = np.arange(n + 1) / max(n, 1)
    return np.asarray(c0, dtype=float)[..., None] + np.asarray(c1, dtype=float)[..., None] * k


@dataclass(frozen=True)
class MinResult:
    """Enclosure of ``min over s in [0,1] of max_k p_k(s)``.

    Attributes
    ----------
    lower : float
        Proven lower bound on the minimum.
    value : float
        The function's value at ``s`` (an upper bound on the minimum); ``value - lower <= tol``.
    s : float
        Where ``value`` is attained, in [0, 1].
    """

    lower: float
    value: float
    s: float


def _max_at_ends(c: np.ndarray) -> tuple[float, float]:
    return float(np.max(c[:, 0])), float(np.max(c[:, -1]))


def min_of_max(coeffs: np.ndarray, tol: float = 1e-10, max_pieces: int = 200_000) -> MinResult:
    """Sound minimum over s in [0, 1] of ``max_k p_k(s)`` by Bernstein branch-and-bound.

    Parameters
    ----------
    coeffs : ndarray, shape (K, n+1) or (n+1,)
        Bernstein coefficients of the K polynomials (a common degree n).
    tol : float
        Width of the returned enclosure ``value - lower``. It is raised to at least
        ``4 * ROUNDING * max(1, max|coeffs|)``, below which rounding hides the answer.
    max_pieces : int
        Subdivision budget; ``RuntimeError`` if the enclosure is not reached within it.

    On each piece the maximum of the per-polynomial minimum coefficients bounds
    ``max_k p_k`` from below; pieces whose bound cannot beat the best value found are
    pruned, and the smallest pruned bound is kept so that ``lower`` bounds every piece.
    Rounding is covered by subtracting ``ROUNDING * scale`` from every bound.
    """
    c = np.atleast_2d(np.asarray(coeffs, dtype=float))
    slack = ROUNDING * max(1.0, float(np.max(np.abs(c))))
    tol = max(float(tol), 4.0 * slack)
    left_val, right_val = _max_at_ends(c)
    best_val, best_s = (left_val, 0.0) if left_val <= right_val else (right_val, 1.0)
    heap = [(float(np.max(np.min(c, axis=1))) - slack, 0.0, 1.0, 0, c)]
    floor = np.inf  # smallest lower bound of a pruned piece
    counter = 1
    pieces = 0
    while heap:
        lb, a, b, _, cc = heap[0]
        if lb >= best_val - tol:
            return MinResult(lower=min(lb, floor, best_val), value=best_val, s=best_s)
        heapq.heappop(heap)
        pieces += 1
        if pieces > max_pieces:
            raise RuntimeError(
                f"min_of_max: no enclosure of width {tol} within {max_pieces} pieces"
            )
        mid = 0.5 * (a + b)
        lc, rc = split(cc, 0.5)
        mid_val = float(np.max(lc[:, -1]))
        if mid_val < best_val:
            best_val, best_s = mid_val, mid
        for child, ca, cb in ((lc, a, mid), (rc, mid, b)):
            clb = float(np.max(np.min(child, axis=1))) - slack
            if clb < best_val - tol:
                heapq.heappush(heap, (clb, ca, cb, counter, child))
                counter += 1
            else:
                floor = min(floor, clb)
    return MinResult(lower=min(floor, best_val), value=best_val, s=best_s)
