"""3-D drones: the paper's double integrator xdot = v + w1, vdot = u + w2, in numpy.

State per drone: position p (m) and velocity v (m/s); input u (m/s^2); disturbance
``w = [w1 (m/s), w2 (m/s^2)]``. Inputs and disturbances are held over a control step and
integrated exactly in every substep: ``p += (v + w1) h + (u + w2) h^2 / 2``,
``v += (u + w2) h``. Each drone is a ball of the scenario's radius. After every substep,
contacts are resolved inelastically by projection, in this order:

1. active unsafe boxes (where they are at the end of the substep): a ball overlapping a box
   is pushed out along the shortest way and loses its velocity into the box (relative to
   a moving box);
2. other drones: overlapping balls are pushed apart equally along the line of centres and
   lose their approaching relative velocity;
3. the arena: the centre is clamped to the arena shrunk by r and the velocity into the
   face is zeroed. The face z = arena.lo[2] is the floor (label ``"floor"``), the other
   faces are walls (``"wall"``).

The rounds repeat (at most ``CONTACT_ITERATIONS``) while one of them moved a ball, since
ending one overlap can start another in a crowd.

Each velocity component is finally clipped to ``speed_limit`` (m/s), by default
``sqrt(2 (u_max + d) L_i) + d`` for arena side L_i, which keeps observations bounded.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import Scenario

__all__ = ["DroneDynamics", "ACCEL_LIMIT", "default_speed_limit"]

#: Bound on each input component |u_i| (m/s^2).
ACCEL_LIMIT = 5.0

#: Most contact-resolution rounds per substep (a round runs again only if the last one moved a ball).
CONTACT_ITERATIONS = 8

_PRIORITY = {"wall": 1, "floor": 1, "obstacle": 2, "agent": 3}


def default_speed_limit(scenario: Scenario, accel_limit: float = ACCEL_LIMIT) -> np.ndarray:
    """Per-axis speed limit (m/s), shape (3,): ``sqrt(2 (u_max + d) L_i) + d``."""
    d = scenario.disturbance
    return np.sqrt(2.0 * (accel_limit + d) * scenario.arena.size) + d


class DroneDynamics:
    """Numpy double integrators for the drones of ``scenario`` (``dynamics == "drone"``).

    Parameters
    ----------
    scenario : Scenario
        The task.
    substeps : int
        Integration substeps per control step (>= 1).

    Attributes
    ----------
    positions, velocities : ndarray, shape (M, 3)
        Centres (m) and velocities (m/s) after the last step.
    """

    input_dim = 3
    disturbance_dim = 6

    def __init__(self, scenario: Scenario, substeps: int = 1) -> None:
        if scenario.dynamics != "drone":
            raise ValueError(f"DroneDynamics needs a 'drone' scenario, got dynamics={scenario.dynamics!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.scenario = scenario
        self.substeps = int(substeps)
        self.n_agents = len(scenario.agents)
        r = scenario.agent_radius
        self._lo = scenario.arena.lo_array + r
        self._hi = scenario.arena.hi_array - r
        self.speed_limit = default_speed_limit(scenario)
        obs = scenario.obstacles
        self._n_obstacles = len(obs)
        self._any_moving = any(o.moving for o in obs)
        self._ob_lo = np.array([o.box.lo for o in obs]).reshape(-1, 3)
        self._ob_hi = np.array([o.box.hi for o in obs]).reshape(-1, 3)
        self._ob_vel = np.array([o.velocity for o in obs]).reshape(-1, 3)
        self._ob_on = np.array([o.active[0] for o in obs])
        self._ob_off = np.array([o.active[1] for o in obs])
        self._pairs_i, self._pairs_j = np.triu_indices(self.n_agents, k=1)
        self.positions = np.zeros((self.n_agents, 3))
        self.velocities = np.zeros((self.n_agents, 3))
        self._ready = False

    def reset(self, positions: np.ndarray, velocities: np.ndarray | None = None) -> None:
        """Place the drones at ``positions`` (M, 3) with ``velocities`` (M, 3; default 0).

        Inputs of the wrong size raise ``ValueError`` before any state changes.
        """
        positions = np.array(positions, dtype=float).reshape(self.n_agents, 3)
        velocities = (
            np.zeros((self.n_agents, 3)) if velocities is None else np.array(velocities, float).reshape(self.n_agents, 3)
        )
        self.positions, self.velocities = positions, velocities
        self._ready = True

    def step(self, action: np.ndarray, w: np.ndarray, t: float, dt: float) -> list[str | None]:
        """Advance by ``dt`` (s) from ``t`` with accelerations ``action`` (M, 3) and ``w`` (M, 6).

        Returns
        -------
        list of (str or None), length M
            Per drone, what it touched: another drone's name, ``"obstacle:<k>"``,
            ``"floor"``, ``"wall"``, or None (priority in that order).
        """
        if not self._ready:
            raise RuntimeError("DroneDynamics.step called before reset()")
        contacts: list[str | None] = [None] * self.n_agents
        prio = [0] * self.n_agents
        h = dt / self.substeps
        acc = action + w[:, 3:]
        p, v = self.positions, self.velocities
        for i in range(self.substeps):
            dv = acc * h
            p = p + (v + w[:, :3] + 0.5 * dv) * h
            v = v + dv
            for _ in range(CONTACT_ITERATIONS):  # repeat while resolving one contact made another
                p, v, hit = self._resolve(p, v, t + (i + 1) * h, contacts, prio)
                if not hit:
                    break
        self.positions = p
        self.velocities = np.minimum(np.maximum(v, -self.speed_limit), self.speed_limit)
        return contacts

    # -- contacts ---------------------------------------------------------------------
    def _resolve(self, p, v, t, contacts, prio):
        """One round of contact resolution; returns (p, v, whether anything overlapped)."""
        r = self.scenario.agent_radius
        hit = False
        if self._n_obstacles:
            active = (self._ob_on <= t) & (t <= self._ob_off)
            if active.any():
                if self._any_moving:
                    lo, hi = self._ob_lo + self._ob_vel * t, self._ob_hi + self._ob_vel * t
                else:
                    lo, hi = self._ob_lo, self._ob_hi
                pk = p[:, None]
                diff = pk - np.minimum(np.maximum(pk, lo), hi)  # (M, K, 3)
                dist2 = np.einsum("mkd,mkd->mk", diff, diff)
                hits = np.argwhere((dist2 < r * r) & active)
                if hits.size:
                    hit = True
                    p, v = p.copy(), v.copy()
                    for j, k in hits.tolist():
                        p[j], v[j] = self._out_of_box(p[j], v[j], lo[k], hi[k], self._ob_vel[k], r)
                        self._mark(contacts, prio, j, f"obstacle:{k}", "obstacle")
        if self._pairs_i.size:
            d = p[self._pairs_j] - p[self._pairs_i]
            hits = np.flatnonzero(np.einsum("ij,ij->i", d, d) < (2 * r) ** 2)
            if hits.size:
                hit = True
                p, v = p.copy(), v.copy()
                names = self.scenario.agent_names
                for h in hits.tolist():
                    i, j = int(self._pairs_i[h]), int(self._pairs_j[h])
                    dij = p[j] - p[i]
                    dist = float(np.linalg.norm(dij))
                    n = dij / dist if dist > 0 else np.array([1.0, 0.0, 0.0])
                    overlap = 2 * r - dist
                    p[i] -= 0.5 * overlap * n
                    p[j] += 0.5 * overlap * n
                    rel = float((v[j] - v[i]) @ n)
                    if rel < 0:
                        v[i] += 0.5 * rel * n
                        v[j] -= 0.5 * rel * n
                    self._mark(contacts, prio, i, names[j], "agent")
                    self._mark(contacts, prio, j, names[i], "agent")
        below, above = p < self._lo, p > self._hi
        if below.any() or above.any():
            hit = True
            p = np.minimum(np.maximum(p, self._lo), self._hi)
            v = np.where(below, np.maximum(v, 0.0), np.where(above, np.minimum(v, 0.0), v))
            for j in np.flatnonzero(below.any(axis=1) | above.any(axis=1)).tolist():
                label = "floor" if below[j, 2] else "wall"
                self._mark(contacts, prio, j, label, label)
        return p, v, hit

    @staticmethod
    def _out_of_box(p, v, lo, hi, vel, r):
        """Ball centre ``p`` (3,) pushed out of box [lo, hi] inflated by r; velocity into it removed."""
        q = np.minimum(np.maximum(p, lo), hi)
        diff = p - q
        dist = float(np.linalg.norm(diff))
        if dist > 0:
            n = diff / dist
            p = q + n * r
        else:  # centre inside the box: leave through the nearest face
            depth = np.concatenate([p - lo, hi - p])
            f = int(np.argmin(depth))
            axis, sign = f % 3, (-1.0 if f < 3 else 1.0)
            n = np.zeros(3)
            n[axis] = sign
            p = p.copy()
            p[axis] = (lo[axis] - r) if sign < 0 else (hi[axis] + r)
        vn = float((v - vel) @ n)
        if vn < 0:
            v = v - vn * n
        return p, v

    @staticmethod
    def _mark(contacts, prio, j, label, kind):
        if _PRIORITY[kind] > prio[j]:
            contacts[j] = label
            prio[j] = _PRIORITY[kind]
