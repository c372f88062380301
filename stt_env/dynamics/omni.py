"""Omnidirectional robots, B envs at once: the paper's model xdot = R(theta) v + w.

State per robot: position (x, y) (m) and heading theta (rad). The input [v1, v2, omega]
is the body-frame velocity (m/s) and turn rate (rad/s); ``w = [w_x, w_y, w_theta]`` is the
additive disturbance (world frame). Inputs and disturbances are held over a control step.
In every substep of length h a robot moves with the exact mean velocity of the nominal
model over the substep, ``R(theta + omega' h / 2) v * sinc(omega' h / 2) + w_xy`` with
``omega' = omega + w_theta``, so without contacts the motion is exact for piecewise-constant
inputs; the heading is integrated exactly, ``theta += omega' h``, and never takes part in
contacts.

Contacts. After the free motion of a substep the overlaps are ended exactly by the compiled
:func:`stt_env.kernels.contacts.resolve_env`, each env in its own coordinates, so an env's
motion is bit-for-bit the same whatever batch it is in. Which envs are resolved is the
*broadphase*: ``"numpy"`` (the default) resolves all of them; ``"pymunk"`` resolves only
those that pymunk's collision detection flags. There every robot is a pymunk circle in one
:class:`pymunk.Space` that holds all B arenas side by side on a grid (walls and static
unsafe boxes as static polygons); positions are written in bulk (:mod:`pymunk.batch`), one
``Space.step`` detects for all arenas, the arbiters are read in bulk, and an arena with no
arbiter (and no robot near a moving box, which pymunk does not hold) is left as it is. The
circles are ``DETECTION_MARGIN`` larger than the robots, so pymunk finds every true overlap
despite the rounding of far-away arena coordinates. Both give the same result (tested);
measured on every shipped omni scenario (4-12 robots) at B = 1 to 1,024, pymunk's detection
alone costs more than resolving every arena in numpy (``benchmarks/env_speed.py``), so it
pays only for crowds far larger than these. pymunk is imported by this module only.
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels.contacts import resolve_envs
from ..kernels.motion import omni_finish, omni_step, omni_substep
from . import contacts
from .spec import DYNAMICS

__all__ = ["OmniDynamics", "WALL_THICKNESS", "DETECTION_MARGIN", "BROADPHASES"]

#: Thickness (m) of the static wall boxes built outside each arena's border.
WALL_THICKNESS = 1.0
#: How much larger (m) pymunk's circles are than the robots: a candidate margin far above
#: the rounding error of arena coordinates placed up to ~1e4 m away.
DETECTION_MARGIN = 1e-6
#: Accepted values of ``broadphase``.
BROADPHASES = ("pymunk", "numpy")


class OmniDynamics:
    """``num_envs`` copies of the robots of ``scenario`` (``scenario.dynamics == "omni"``).

    Parameters
    ----------
    scenario : Scenario
        The task: arena, radius, obstacles, agents.
    num_envs : int
        B, the number of independent copies.
    substeps : int
        Integration and contact substeps per control step (>= 1).
    broadphase : {"numpy", "pymunk"}
        Which arenas to resolve: all (the default), or those with a pymunk arbiter (same result).

    Attributes
    ----------
    positions : ndarray, shape (B, M, 2)
        Robot centres (m).
    headings : ndarray, shape (B, M)
        Headings theta (rad), wrapped to [-pi, pi].
    velocities : ndarray, shape (B, M, 2)
        Realised world-frame velocities over the last step (m/s): displacement / dt.
    """

    spec = DYNAMICS["omni"]

    def __init__(
        self, scenario, num_envs: int = 1, substeps: int = 1, broadphase: str = "numpy"
    ) -> None:
        self.spec.check_integrator_args(type(self).__name__, scenario, substeps)
        if broadphase not in BROADPHASES:
            raise ValueError(f"broadphase must be one of {list(BROADPHASES)}, got {broadphase!r}")
        self.scenario = scenario
        self.num_envs = B = int(num_envs)
        self.substeps = int(substeps)
        self.broadphase = broadphase
        self.n_agents = M = len(scenario.agents)
        self.geometry = contacts.ArenaGeometry(scenario)
        self.positions = np.zeros((B, M, 2))
        self.headings = np.zeros((B, M))
        self.velocities = np.zeros((B, M, 2))
        self._rot = np.empty((3, B, M))  # the motion kernels' scratch: sinc, sin, cos per robot
        self._space = None
        self._ready = np.zeros(B, dtype=bool)
        self._all_ready = False  # every env reset once (then _ready stays all True)

    # -- pymunk broadphase ------------------------------------------------------------
    def _build_space(self) -> None:
        """One Space with all B arenas on a grid; robots as circles, walls and static boxes as
        polygons."""
        import pymunk
        import pymunk.batch

        sc, B, M = self.scenario, self.num_envs, self.n_agents
        space = pymunk.Space()
        # robots are sensors: pymunk detects their overlaps (and keeps them as cached arbiters
        # for one step only) but solves nothing; positions are written every substep
        space.collision_persistence = 3
        w = WALL_THICKNESS
        size = sc.arena.size
        pitch = float(np.max(size)) + 2.0 * w + 1.0
        cols = int(math.ceil(math.sqrt(B)))
        self._offsets = np.array([[(b % cols) * pitch, (b // cols) * pitch] for b in range(B)])
        # pymunk's spatial hash with cells of 2 m and about two cells per robot: measured
        # 1.5-2x faster than its bounding-box tree or finer hashes at B = 1,024-4,096
        space.use_spatial_hash(2.0, max(1000, 2 * B * M))
        r = sc.agent_radius + DETECTION_MARGIN
        robots = []
        for _ in range(B * M):
            body = pymunk.Body(1.0, math.inf)
            circle = pymunk.Circle(body, r)
            circle.sensor = True
            space.add(body, circle)
            robots.append(body)
        lo, hi = sc.arena.lo, sc.arena.hi
        rects = [
            (lo[0] - w, lo[1] - w, lo[0], hi[1] + w),
            (hi[0], lo[1] - w, hi[0] + w, hi[1] + w),
            (lo[0] - w, lo[1] - w, hi[0] + w, lo[1]),
            (lo[0] - w, hi[1], hi[0] + w, hi[1] + w),
        ]
        rects += [(*o.box.lo, *o.box.hi) for o in sc.obstacles if not o.moving]
        for b in range(B):
            ox, oy = self._offsets[b]
            body = pymunk.Body(body_type=pymunk.Body.STATIC)
            shapes = [
                pymunk.Poly(
                    body,
                    [
                        (x0 + ox, y0 + oy),
                        (x1 + ox, y0 + oy),
                        (x1 + ox, y1 + oy),
                        (x0 + ox, y1 + oy),
                    ],
                )
                for x0, y0, x1, y1 in rects
            ]
            space.add(body, *shapes)
        # robots are the first B*M bodies in pymunk's native order (checked): their records
        # are [x, y, vx, vy]; body ids map arbiters back to envs
        buf = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(space, pymunk.batch.BodyFields.BODY_ID, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)[: B * M]
        if not np.array_equal(
            ids, np.array([b.id for b in robots], dtype=np.uintp)
        ):  # pragma: no cover
            raise RuntimeError(
                "pymunk's body order changed; the omni broadphase needs the robots first"
            )
        order = np.argsort(ids)
        self._ids_sorted, self._ids_env = ids[order], (order // M)
        self._records = np.zeros((B * M, 4))
        self._write = pymunk.batch.Buffer()
        self._arbiters = pymunk.batch.Buffer()
        self._batch = pymunk.batch
        self._fields_set = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
        self._fields_arb = (
            pymunk.batch.ArbiterFields.BODY_A_ID | pymunk.batch.ArbiterFields.BODY_B_ID
        )
        self._space = space

    def _candidates(self, p: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Envs (sorted indices, or a slice of all) where some robot may touch something at
        positions ``p`` (B, M, 2), times ``t`` (B,)."""
        if self.broadphase == "numpy":
            return slice(None)
        if self._space is None:
            self._build_space()
        rec = self._records
        rec[:, :2] = (p + self._offsets[:, None]).reshape(-1, 2)
        self._write.set_float_buf(rec.ravel())
        self._batch.set_space_bodies(self._space, self._fields_set, self._write)
        self._space.step(1e-9)  # detection only: every body is at rest
        self._arbiters.clear()
        self._batch.get_space_arbiters(self._space, self._fields_arb, self._arbiters)
        ids = np.frombuffer(self._arbiters.int_buf(), dtype=np.uintp)
        hit = np.zeros(self.num_envs, dtype=bool)
        if ids.size:
            k = np.minimum(np.searchsorted(self._ids_sorted, ids), self._ids_sorted.size - 1)
            found = self._ids_sorted[k] == ids
            hit[self._ids_env[k[found]]] = True
        g = self.geometry
        if g.any_moving:  # moving boxes are not in pymunk: any robot within reach of one
            for k in np.flatnonzero(g.moving):
                lo = g.box_lo[k] + g.box_vel[k] * t[:, None] - g.radius - DETECTION_MARGIN
                hi = g.box_hi[k] + g.box_vel[k] * t[:, None] + g.radius + DETECTION_MARGIN
                hit |= np.any(np.all((p >= lo[:, None]) & (p <= hi[:, None]), axis=-1), axis=1)
        return np.flatnonzero(hit)

    # -- state ------------------------------------------------------------------------
    def reset(self, env_ids: np.ndarray, positions: np.ndarray, headings: np.ndarray) -> None:
        """Place the robots of envs ``env_ids`` (n,) at ``positions`` (n, M, 2) with ``headings``
        (n, M)."""
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        p = np.asarray(positions, dtype=float).reshape(env_ids.size, self.n_agents, 2)
        h = np.asarray(headings, dtype=float).reshape(env_ids.size, self.n_agents)
        self.positions[env_ids], self.headings[env_ids], self.velocities[env_ids] = p, h, 0.0
        self._ready[env_ids] = True

    def reset_episode(
        self, env_ids: np.ndarray, positions: np.ndarray, rngs: list, heading_noise: float
    ) -> None:
        """Start episodes: positions (n, M, 2) given, headings uniform in ``+-heading_noise`` (rad)
        from each env's generator ``rngs[i]`` (0 and no draw when the noise is 0)."""
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        h = np.zeros((env_ids.size, self.n_agents))
        if heading_noise:
            for i, rng in enumerate(rngs):
                h[i] = rng.uniform(-heading_noise, heading_noise, size=self.n_agents)
        self.reset(env_ids, positions, h)

    def per_env_tasks(self) -> None:
        """Give each env its own task (its unsafe boxes; the arena is shared): see
        :meth:`set_tasks`. ``ValueError`` with the pymunk broadphase, whose Space holds one
        scenario's static boxes."""
        if self.broadphase != "numpy":
            raise ValueError(
                f"broadphase={self.broadphase!r} holds one scenario's boxes; per-env tasks (a "
                "task bank) need broadphase='numpy'"
            )
        self.geometry.per_env(self.num_envs)

    def set_tasks(self, env_ids, scenarios) -> None:
        """Envs ``env_ids[i]`` play ``scenarios[i]`` (same arena, radius and box count) from
        their next reset."""
        self.geometry.set_tasks(env_ids, scenarios)

    def observed(self, ids) -> dict[str, np.ndarray]:
        """Observed state fields besides position and velocity for envs ``ids``: heading (n, M,
        2)."""
        h = self.headings[ids]
        return {"heading": np.stack([np.sin(h), np.cos(h)], axis=-1)}

    def step(
        self, action: np.ndarray, w: np.ndarray, t: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance every env by ``dt`` (s) from its time ``t`` (B,).

        Parameters
        ----------
        action : ndarray, shape (B, M, 3)
            ``[v1, v2, omega]`` per robot, already within the bounds.
        w : ndarray, shape (B, M, 3)
            Disturbance ``[w_x, w_y, w_theta]``.

        Returns
        -------
        (code, partner) : ndarrays of int, shape (B, M)
            The step's contact per robot (see :mod:`stt_env.dynamics.contacts`).
        """
        if not self._all_ready:
            self._all_ready = bool(self._ready.all())
        if not self._all_ready:
            raise RuntimeError(
                "OmniDynamics.step called before reset() of env(s) "
                f"{np.flatnonzero(~self._ready).tolist()}"
            )
        B, M = self.num_envs, self.n_agents
        code = np.empty((B, M), dtype=np.int8)  # written by the kernels (from 0 and -1)
        partner = np.empty((B, M), dtype=np.int16)
        action, w = np.ascontiguousarray(action, dtype=float), np.ascontiguousarray(w, dtype=float)
        t = np.ascontiguousarray(t, dtype=float)
        start, theta = self.positions, self.headings.copy()
        p, vel = np.empty(start.shape), np.empty(start.shape)
        geom, iters = self.geometry.kernel_args, contacts.CONTACT_ITERATIONS
        tol = contacts.CONTACT_TOLERANCE
        if self.broadphase == "numpy":
            omni_step(
                start,
                theta,
                action,
                w,
                t,
                float(dt),
                self.substeps,
                geom,
                iters,
                tol,
                code,
                partner,
                p,
                vel,
                self.geometry.workspace,
                self._rot,
            )
        else:  # pymunk picks the envs to resolve after each substep's free motion
            h = dt / self.substeps
            code.fill(0)
            partner.fill(-1)
            p[:] = start
            for s in range(self.substeps):
                omni_substep(p, theta, action, w, h, self._rot)
                t_end = t + (s + 1) * h
                mask = np.zeros(B, np.bool_)
                mask[self._candidates(p, t_end)] = True
                ws = self.geometry.workspace
                resolve_envs(p, vel, False, t_end, mask, geom, iters, tol, code, partner, ws)
            omni_finish(start, p, theta, float(dt), vel)
        self.headings = theta
        self.positions = p
        self.velocities = vel
        return code, partner

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        for key in (
            "_space",
            "_write",
            "_arbiters",
            "_batch",
            "_fields_set",
            "_fields_arb",
            "_records",
            "_ids_sorted",
            "_ids_env",
            "_offsets",
        ):
            state.pop(key, None)
        state["_space"] = None
        return state
