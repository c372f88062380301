"""A control-barrier-function (CBF-QP) safety filter on the go-to-goal velocity."""

from __future__ import annotations

import numpy as np

from .geometry_terms import clearances
from .go_to_goal import GoToGoal

__all__ = ["CBFSafetyFilter", "project_halfspaces"]


def project_halfspaces(
    v_nom: np.ndarray, a: np.ndarray, b: np.ndarray, sweeps: int = 200, tol: float = 1e-10
) -> tuple[np.ndarray, bool]:
    """Solve ``min |v - v_nom|^2  s.t.  a_i . v >= b_i`` by Hildreth's dual coordinate ascent.

    Each step enforces one constraint in closed form (a Lagrange multiplier update); the
    sweeps converge to the exact QP solution when the constraints are feasible.

    Parameters
    ----------
    v_nom : ndarray, shape (n,)
    a : ndarray, shape (m, n)
    b : ndarray, shape (m,)

    Returns
    -------
    v : ndarray, shape (n,)
        The filtered vector (the last iterate if not converged).
    converged : bool
        Whether a sweep changed no multiplier by more than ``tol``.
    """
    v = np.array(v_nom, dtype=float)
    a = np.asarray(a, dtype=float).reshape(-1, v.size)
    b = np.asarray(b, dtype=float)
    norms = np.einsum("ij,ij->i", a, a)
    lam = np.zeros(len(b))
    for _ in range(sweeps):
        change = 0.0
        for i in range(len(b)):
            if norms[i] == 0.0:
                continue
            new = max(0.0, lam[i] + (b[i] - a[i] @ v) / norms[i])
            step = new - lam[i]
            if step:
                v += step * a[i]
                lam[i] = new
                change = max(change, abs(step))
        if change <= tol:
            return v, True
    return v, False


class CBFSafetyFilter(GoToGoal):
    """Go-to-goal filtered through a decentralised CBF-QP (Wang, Ames, Egerstedt 2017 style).

    For the velocity ``v`` of a single integrator and each clearance ``h`` (unsafe boxes
    inflated by r, arena walls, other agents at 2r; see :mod:`stt_env.baselines.geometry_terms`)
    with unit normal ``n`` and set velocity ``u``, the filter enforces
    ``n . (v - u) >= -alpha * h + w * |n|_1`` (agents: ``-alpha/2 * h``, each agent taking
    half of the pairwise constraint), plus the per-axis speed limits, with the smallest
    change ``|v - v_goal|``. ``w`` is the scenario's disturbance bound. The QP is solved
    by Hildreth's method: closed form per constraint, swept to convergence. Drones
    apply it to their velocity reference (tracked by the velocity loop), so the
    guarantee is only approximate there. Like every CBF filter it can deadlock where
    the goal direction points straight into a constraint.

    Parameters
    ----------
    alpha : float
        Class-K gain (1/s).
    margin : float
        Extra clearance (m) subtracted from every ``h``.
    gain, min_time, velocity_gain
        As in :class:`GoToGoal`.
    """

    def __init__(
        self,
        alpha: float = 2.0,
        margin: float = 0.02,
        gain: float = 1.5,
        min_time: float = 0.5,
        velocity_gain: float = 3.0,
    ) -> None:
        super().__init__(gain=gain, min_time=min_time, velocity_gain=velocity_gain)
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be a positive number (1/s), got {alpha!r}")
        if not np.isfinite(margin) or margin < 0:
            raise ValueError(f"margin must be a non-negative number (m), got {margin!r}")
        self.alpha, self.margin = float(alpha), float(margin)

    def desired_velocity(self, agent: str, obs: np.ndarray) -> np.ndarray:
        v_nom = self.goal_velocity(agent, obs)
        terms = clearances(
            self.scenario,
            self.field(agent, obs, "position"),
            self.time(agent, obs),
            self.field(agent, obs, "others_rel_pos"),
        )
        w = self.scenario.disturbance
        limit = self.speed_limit(agent)
        rows, rhs = [], []
        for term in terms:
            alpha = self.alpha / 2.0 if term.kind == "agent" else self.alpha
            b = -alpha * (term.h - self.margin) + term.n @ term.u + w * np.abs(term.n).sum()
            # implied by the speed limits (|n . v| <= |n|_1 * limit): dropping it leaves the QP
            # unchanged
            if b > -np.abs(term.n) @ limit:
                rows.append(term.n)
                rhs.append(b)
        eye = np.eye(v_nom.size)
        rows.extend(eye)
        rhs.extend(-limit)
        rows.extend(-eye)
        rhs.extend(-limit)
        v, _ = project_halfspaces(v_nom, np.array(rows), np.array(rhs))
        return np.clip(v, -limit, limit)

    def __repr__(self) -> str:
        return f"CBFSafetyFilter(alpha={self.alpha}, margin={self.margin})"
