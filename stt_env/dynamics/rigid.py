"""Rigid-body robots on pymunk, B envs at once: the paper's unknown N = 2 strict-feedback model.

Every robot is a pymunk dynamic circle body (the scenario's radius) with a mass m, a moment
I, linear and angular damping c_v, c_w (1/s), friction and elasticity, and a motor limit
(a fraction of the action bound). The action ``[F1, F2, tau]`` is the body-frame force (N)
and the torque (N m); per substep of length h pymunk integrates

    m vdot = R(theta) sat(F) - c_v m v + m w_xy,    I omegadot = sat(tau) - c_w I omega + I w_theta,

with ``w = [w_x, w_y, w_theta]`` the additive disturbance (m/s^2, rad/s^2), and solves the
contacts (robot-robot, robot-wall, robot-box) with friction and restitution. The command
enters as pymunk body forces and torques, never as a velocity set before ``Space.step``
(which the next command overwrites and which tunnels through walls). Walls and static
unsafe boxes are static shapes, moving boxes kinematic bodies (an inactive box is a sensor);
the collision slop is :data:`COLLISION_SLOP`, far below any robot radius. Velocities and turn
rates are clamped to the spec's observation bounds (reached only when forced by contacts).

Bit identity: each env has its own :class:`pymunk.Space` (its own coordinates), so an env's
motion is the same whatever batch it is in. At every episode start the robots' physical
parameters are drawn from :data:`~stt_env.dynamics.spec.DYNAMICS` ``["rigid"].physics``
ranges with the env's generator (after the headings); neither the STT law nor the shield
reads them. The observation adds the velocity and the turn rate. pymunk is imported by this
module only: without pymunk exactly this model fails, with a message saying so.
"""

from __future__ import annotations

import math

import numpy as np

from . import contacts
from .spec import DYNAMICS

try:
    import pymunk
    import pymunk.batch
except ImportError as exc:  # pragma: no cover - exercised with sys.modules["pymunk"] = None
    raise ImportError(
        "the 'rigid' dynamics model needs pymunk (pip install 'pymunk>=7'); "
        "the kinematic 'omni' and the "
        f"'drone' models do not: {exc}"
    ) from exc

__all__ = ["RigidDynamics", "COLLISION_SLOP", "PHYSICS_SUBSTEPS", "PARAMETERS", "PHYSICS"]

SPEC = DYNAMICS["rigid"]
#: pymunk's allowed overlap (m): the default 0.1 m lets 0.1 m robots overlap by 2-3 cm.
COLLISION_SLOP = 1e-3
#: pymunk steps per env substep (h = dt / (substeps * PHYSICS_SUBSTEPS)).
PHYSICS_SUBSTEPS = 4
#: The drawn parameters, in draw order, each uniform in ``SPEC.physics[name]`` (low, high).
PARAMETERS = (
    "mass",
    "moment_factor",
    "linear_damping",
    "angular_damping",
    "friction",
    "elasticity",
    "motor_limit",
)
#: The ranges drawn from (default: the spec's documented ``physics``); a what-if study may
#: replace this mapping (benchmarks/rigid.py widens the mass range), the spec stays as it is.
PHYSICS = dict(SPEC.physics)
_WALL = 1.0  # thickness (m) of the static wall boxes outside the arena


class RigidDynamics:
    """``num_envs`` copies of the robots of ``scenario`` (``scenario.dynamics == "rigid"``).

    Parameters
    ----------
    scenario : Scenario
    num_envs : int
        B.
    substeps : int
        Substeps per control step (>= 1), each :data:`PHYSICS_SUBSTEPS` pymunk steps.

    Attributes
    ----------
    positions, velocities : ndarray, shape (B, M, 2)
        Centres (m), world-frame velocities (m/s).
    headings, turn_rates : ndarray, shape (B, M)
        Headings (rad, wrapped to [-pi, pi]) and turn rates (rad/s).
    params : dict of str to ndarray (B, M)
        This episode's physical parameters (:data:`PARAMETERS`; ``moment`` in kg m^2 too).
    """

    spec = SPEC

    def __init__(self, scenario, num_envs: int = 1, substeps: int = 1) -> None:
        self.spec.check_integrator_args(type(self).__name__, scenario, substeps)
        self.scenario = scenario
        self.num_envs = B = int(num_envs)
        self.substeps = int(substeps)
        self.n_agents = M = len(scenario.agents)
        self.geometry = contacts.ArenaGeometry(scenario)
        self.positions = np.zeros((B, M, 2))
        self.velocities = np.zeros((B, M, 2))
        self.headings = np.zeros((B, M))
        self.turn_rates = np.zeros((B, M))
        self.params = {k: np.zeros((B, M)) for k in (*PARAMETERS, "moment")}
        self.speed_limit = SPEC.velocity_bound(scenario)
        self.turn_limit = float(SPEC.turn_rate_bound)
        self._spaces: list = [
            None
        ] * B  # per env: its Space, robots, boxes, walls and id -> contact table
        self._robots: list = [None] * B
        self._boxes: list = [None] * B
        self._walls: list = [None] * B
        self._kinds: list = [None] * B
        self._ready = np.zeros(B, dtype=bool)

    # -- state ------------------------------------------------------------------------
    def reset_episode(
        self, env_ids: np.ndarray, positions: np.ndarray, rngs: list, heading_noise: float
    ) -> None:
        """Start episodes: positions (n, M, 2) given; headings uniform in ``+-heading_noise`` and
        then the physical parameters drawn from each env's generator ``rngs[i]``; at rest."""
        env_ids = np.asarray(env_ids, dtype=int).reshape(-1)
        M, ranges = self.n_agents, PHYSICS
        for i, (b, rng) in enumerate(zip(env_ids.tolist(), rngs)):
            h = rng.uniform(-heading_noise, heading_noise, size=M) if heading_noise else np.zeros(M)
            for k in PARAMETERS:
                self.params[k][b] = rng.uniform(*ranges[k], size=M)
            self.params["moment"][b] = (
                0.5
                * self.params["mass"][b]
                * self.scenario.agent_radius**2
                * self.params["moment_factor"][b]
            )
            self.positions[b] = np.asarray(positions[i], dtype=float)
            self.headings[b] = h
            self.velocities[b] = 0.0
            self.turn_rates[b] = 0.0
            self._build_space(b)
            self._ready[b] = True

    def per_env_tasks(self) -> None:
        """Per-env tasks are refused (``ValueError``): each env's pymunk Space is built from
        ``scenario``'s static boxes."""
        raise ValueError(
            "the rigid model (pymunk) builds every env's Space from one scenario's boxes; a "
            "task bank needs the 'omni' or 'drone' model"
        )

    def set_tasks(self, env_ids, scenarios) -> None:
        """Refused, as :meth:`per_env_tasks`."""
        self.per_env_tasks()

    def observed(self, ids) -> dict[str, np.ndarray]:
        """Observed state fields besides position and velocity: heading (n, M, 2) and
        turn_rate (n, M, 1)."""
        h = self.headings[ids]
        return {
            "heading": np.stack([np.sin(h), np.cos(h)], axis=-1),
            "turn_rate": self.turn_rates[ids][..., None],
        }

    def _build_space(self, b: int) -> None:
        """Env ``b``'s Space: its robots (in agent order), walls, boxes."""
        sc, p = self.scenario, self.params
        space = pymunk.Space()
        space.collision_slop = COLLISION_SLOP
        robots = []
        for j in range(self.n_agents):
            body = pymunk.Body(float(p["mass"][b, j]), float(p["moment"][b, j]))
            body.position = tuple(self.positions[b, j])
            body.angle = float(self.headings[b, j])
            shape = pymunk.Circle(body, sc.agent_radius)
            shape.friction = float(p["friction"][b, j])
            shape.elasticity = float(p["elasticity"][b, j])
            space.add(body, shape)
            robots.append(body)
        lo, hi, w = sc.arena.lo, sc.arena.hi, _WALL
        walls = pymunk.Body(body_type=pymunk.Body.STATIC)
        rects = [
            (lo[0] - w, lo[1] - w, lo[0], hi[1] + w),
            (hi[0], lo[1] - w, hi[0] + w, hi[1] + w),
            (lo[0] - w, lo[1] - w, hi[0] + w, lo[1]),
            (lo[0] - w, hi[1], hi[0] + w, hi[1] + w),
        ]
        shapes = [_box(walls, (x0, y0), (x1, y1)) for x0, y0, x1, y1 in rects]
        space.add(walls, *shapes)
        boxes = []
        for k, o in enumerate(sc.obstacles):
            kind = pymunk.Body.KINEMATIC if o.moving else pymunk.Body.STATIC
            body = pymunk.Body(body_type=kind)
            centre = 0.5 * (np.asarray(o.box.lo) + np.asarray(o.box.hi))
            half = 0.5 * (np.asarray(o.box.hi) - np.asarray(o.box.lo))
            body.position = tuple(centre)
            shape = _box(body, -half, half)
            shape.sensor = not (o.active[0] <= 0.0 <= o.active[1])
            space.add(body, shape)
            boxes.append((body, shape, centre, o))
        self._spaces[b], self._robots[b], self._boxes[b], self._walls[b] = (
            space,
            robots,
            boxes,
            walls,
        )
        self._kinds[b] = self._kind_table(b)

    def _kind_table(self, b: int) -> dict:
        """Body id -> (contact code, index) for env ``b``: walls, box k, robot j."""
        kinds = {self._walls[b].id: (contacts.WALL, -1)}
        kinds.update({bx[0].id: (contacts.OBSTACLE, k) for k, bx in enumerate(self._boxes[b])})
        kinds.update({r.id: (contacts.AGENT, j) for j, r in enumerate(self._robots[b])})
        return kinds

    def step(
        self, action: np.ndarray, w: np.ndarray, t: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance every env by ``dt`` (s) from its time ``t`` (B,).

        ``action`` (B, M, 3): body force ``[F1, F2]`` (N) and torque (N m), within the bounds;
        ``w`` (B, M, 3): disturbance ``[w_x, w_y, w_theta]`` (m/s^2, rad/s^2). Returns the step's
        contact codes and partners, each (B, M) (see :mod:`stt_env.dynamics.contacts`).
        """
        if not self._ready.all():
            raise RuntimeError(
                "RigidDynamics.step called before reset() of env(s) "
                f"{np.flatnonzero(~self._ready).tolist()}"
            )
        B, M = self.num_envs, self.n_agents
        code = np.zeros((B, M), dtype=np.int8)
        partner = np.full((B, M), -1, dtype=np.int16)
        n = self.substeps * PHYSICS_SUBSTEPS
        h = dt / n
        p = self.params
        limit = p["motor_limit"][..., None] * SPEC.action_bound  # (B, M, 3): each robot's motor
        a = np.clip(action, -limit, limit)
        for b in range(B):
            self._step_env(b, a[b], w[b], float(t[b]), h, n, code[b], partner[b])
        return code, partner

    def _step_env(self, b, a, w, t0, h, n, code, partner) -> None:
        space, p = self._spaces[b], self.params
        m, inertia = p["mass"][b], p["moment"][b]
        cv, cw = p["linear_damping"][b], p["angular_damping"][b]
        robots, kinds = self._robots[b], self._kinds[b]
        for s in range(n):
            t = t0 + s * h
            for body, shape, centre, o in self._boxes[b]:
                if o.moving:
                    body.position = tuple(centre + np.asarray(o.velocity) * t)
                    body.velocity = tuple(o.velocity)  # kinematic: the box's own prescribed motion
                shape.sensor = not (o.active[0] <= t + h and t <= o.active[1])
            for j, body in enumerate(robots):
                c, sn = math.cos(body.angle), math.sin(body.angle)
                vx, vy = body.velocity
                fx = c * a[j, 0] - sn * a[j, 1] + m[j] * (w[j, 0] - cv[j] * vx)
                fy = sn * a[j, 0] + c * a[j, 1] + m[j] * (w[j, 1] - cv[j] * vy)
                body.force = (fx, fy)
                body.torque = a[j, 2] + inertia[j] * (w[j, 2] - cw[j] * body.angular_velocity)
            space.step(h)
            _contacts(space, kinds, code, partner)
        vmax, wmax = self.speed_limit, self.turn_limit
        for j, body in enumerate(robots):
            v = np.asarray(body.velocity)
            if (
                np.any(np.abs(v) > vmax) or abs(body.angular_velocity) > wmax
            ):  # only after a hard impact
                body.velocity = tuple(np.clip(v, -vmax, vmax))
                body.angular_velocity = float(np.clip(body.angular_velocity, -wmax, wmax))
            self.positions[b, j] = body.position
            self.velocities[b, j] = body.velocity
            self.turn_rates[b, j] = body.angular_velocity
            self.headings[b, j] = math.remainder(body.angle, 2.0 * math.pi)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_kinds")  # pymunk gives unpickled bodies new ids: rebuilt by __setstate__
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._kinds = [
            None if s is None else self._kind_table(b) for b, s in enumerate(self._spaces)
        ]


def _contacts(space, kinds: dict, code: np.ndarray, partner: np.ndarray) -> None:
    """Mark the robots' contacts of the last pymunk step in ``code``/``partner`` (M,): the highest
    code wins, ties the first found (as in :mod:`~stt_env.dynamics.contacts`)."""
    buf = pymunk.batch.Buffer()
    fields = pymunk.batch.ArbiterFields
    pymunk.batch.get_space_arbiters(space, fields.BODY_A_ID | fields.BODY_B_ID, buf)
    ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).reshape(-1, 2)
    for ia, ib in ids.tolist():
        ka, kb = kinds.get(ia), kinds.get(ib)
        if ka is None or kb is None:
            continue
        for (kind, j), (other_kind, other) in ((ka, kb), (kb, ka)):
            if kind == contacts.AGENT and other_kind > code[j]:
                code[j], partner[j] = other_kind, other


def _box(body, lo, hi):
    """A box shape on ``body`` with corners ``lo``, ``hi`` in body coordinates; static friction 1,
    elasticity 1, so the robots' own values decide (pymunk multiplies them)."""
    (x0, y0), (x1, y1) = lo, hi
    shape = pymunk.Poly(body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    shape.friction = 1.0
    shape.elasticity = 1.0
    return shape
