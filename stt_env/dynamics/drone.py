"""3-D drones, B envs at once: the paper's double integrator xdot = v + w1, vdot = u + w2.

State per drone: position p (m) and velocity v (m/s); input u (m/s^2); disturbance
``w = [w1 (m/s), w2 (m/s^2)]``. Inputs and disturbances are held over a control step and
integrated exactly in every substep: ``p += (v + w1) h + (u + w2) h^2 / 2``,
``v += (u + w2) h``. Each drone is a ball of the scenario's radius. After every substep,
contacts are resolved inelastically (compiled: :mod:`stt_env.kernels.motion`; active
boxes, then other drones, then the arena; the face z = arena.lo[2] is the floor), which
also removes the velocity into whatever was hit. Each velocity component is finally
clipped to the spec's velocity bound, ``sqrt(2 (u_max + d) L_i) + d`` for arena side L_i,
which keeps observations bounded.
"""

from __future__ import annotations

import numpy as np

from ..kernels.motion import drone_step
from . import contacts
from .spec import DYNAMICS

__all__ = ["DroneDynamics", "ACCEL_LIMIT", "default_speed_limit"]

#: Bound on each input component |u_i| (m/s^2), from the spec.
ACCEL_LIMIT = DYNAMICS["drone"].action_high[0]


def default_speed_limit(scenario) -> np.ndarray:
    """Per-axis speed limit (m/s), shape (3,): ``sqrt(2 (u_max + d) L_i) + d``."""
    return DYNAMICS["drone"].velocity_bound(scenario)


class DroneDynamics:
    """``num_envs`` copies of the drones of ``scenario`` (``dynamics == "drone"``).

    Parameters
    ----------
    scenario : Scenario
        The task.
    num_envs : int
        B, the number of independent copies.
    substeps : int
        Integration substeps per control step (>= 1).

    Attributes
    ----------
    positions, velocities : ndarray, shape (B, M, 3)
        Centres (m) and velocities (m/s).
    """

    spec = DYNAMICS["drone"]

    def __init__(self, scenario, num_envs: int = 1, substeps: int = 1) -> None:
        self.spec.check_integrator_args(type(self).__name__, scenario, substeps)
        self.scenario = scenario
        self.num_envs = B = int(num_envs)
        self.substeps = int(substeps)
        self.n_agents = M = len(scenario.agents)
        self.geometry = contacts.ArenaGeometry(scenario, floor=True)
        self.speed_limit = default_speed_limit(scenario)
        self.positions = np.zeros((B, M, 3))
        self.velocities = np.zeros((B, M, 3))
        self._ready = np.zeros(B, dtype=bool)
        self._all_ready = False  # every env reset once (then _ready stays all True)

    def reset(
        self, env_ids: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None = None
    ) -> None:
        """Place the drones of envs ``env_ids`` (n,) at ``positions`` (n, M, 3), ``velocities``
        (default 0)."""
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        shape = (env_ids.size, self.n_agents, 3)
        p = np.asarray(positions, dtype=float).reshape(shape)
        v = (
            np.zeros(shape)
            if velocities is None
            else np.asarray(velocities, dtype=float).reshape(shape)
        )
        self.positions[env_ids], self.velocities[env_ids] = p, v
        self._ready[env_ids] = True

    def reset_episode(
        self, env_ids: np.ndarray, positions: np.ndarray, rngs: list, heading_noise: float
    ) -> None:
        """Start episodes at ``positions`` (n, M, 3), at rest; drones have no heading (no draw)."""
        self.reset(env_ids, positions)

    def per_env_tasks(self) -> None:
        """Give each env its own task (its unsafe boxes; the arena is shared): see
        :meth:`set_tasks`."""
        self.geometry.per_env(self.num_envs)

    def set_tasks(self, env_ids, scenarios) -> None:
        """Envs ``env_ids[i]`` play ``scenarios[i]`` (same arena, radius and box count) from
        their next reset."""
        self.geometry.set_tasks(env_ids, scenarios)

    def observed(self, ids) -> dict[str, np.ndarray]:
        """Observed state fields besides position and velocity: none."""
        return {}

    def step(
        self, action: np.ndarray, w: np.ndarray, t: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance every env by ``dt`` (s) from its time ``t`` (B,) with ``action`` (B, M, 3), ``w``
        (B, M, 6).

        Returns the step's contact codes and partners, each (B, M) (see
        :mod:`stt_env.dynamics.contacts`).
        """
        if not self._all_ready:
            self._all_ready = bool(self._ready.all())
        if not self._all_ready:
            raise RuntimeError(
                "DroneDynamics.step called before reset() of env(s) "
                f"{np.flatnonzero(~self._ready).tolist()}"
            )
        B, M = self.num_envs, self.n_agents
        code = np.empty((B, M), dtype=np.int8)  # written by the kernel (from 0 and -1)
        partner = np.empty((B, M), dtype=np.int16)
        action, w = np.ascontiguousarray(action, dtype=float), np.ascontiguousarray(w, dtype=float)
        t = np.ascontiguousarray(t, dtype=float)
        p, v = np.empty(self.positions.shape), np.empty(self.velocities.shape)
        drone_step(
            self.positions,
            self.velocities,
            action,
            w,
            t,
            float(dt),
            self.substeps,
            self.geometry.kernel_args,
            contacts.CONTACT_ITERATIONS,
            contacts.CONTACT_TOLERANCE,
            self.speed_limit,
            code,
            partner,
            p,
            v,
            self.geometry.workspace,
        )
        self.positions, self.velocities = p, v
        return code, partner
