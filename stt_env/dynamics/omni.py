"""Omnidirectional robots in pymunk: the paper's model xdot = R(theta) v + w.

State per robot: position (x, y) (m) and heading theta (rad). The input [v1, v2, omega]
is the body-frame velocity (m/s) and turn rate (rad/s); ``w = [w_x, w_y, w_theta]`` is the
additive disturbance (world frame). Each robot is a pymunk dynamic circle of the scenario's
radius with infinite moment of inertia and zero friction; the arena border is four thick
static boxes outside the arena; unsafe boxes are static boxes (kinematic bodies when they
move). An unsafe box takes part in contacts only while it is active: its shape is added to
the space when its window opens and removed when it closes.

Translation is left to pymunk so contacts come from its collision detection: in every
substep of length h the robot's velocity is set to the exact mean velocity of the nominal
model over the substep, ``R(theta + omega' h / 2) v * sinc(omega' h / 2) + w_xy`` with
``omega' = omega + w_theta``, so without contacts the position is integrated exactly for
piecewise-constant inputs. pymunk moves the bodies and reports every overlap (pre_solve);
each overlap is then ended by projection: a robot is shifted out of a wall or box by the
penetration depth along the contact normal, two robots by half of it each. Where contacts
interact (a crowd, a robot pressed into a wall by another) detection is re-run with the
robots at rest and the projection repeated, until no overlap deeper than
``CONTACT_TOLERANCE`` remains (at most ``CONTACT_ITERATIONS`` rounds). Contacts are thus
inelastic and frictionless (a robot pushing into a wall slides along it at distance r);
pymunk's impulse solver is not used, as the velocities are commanded every substep.
The heading never interacts with contacts (infinite moment) and is integrated exactly,
``theta += omega' h``. pymunk is imported by this module only.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pymunk

from ..scenarios import Scenario

__all__ = ["OmniDynamics", "WALL_THICKNESS"]

#: Thickness (m) of the static wall boxes built outside the arena border.
WALL_THICKNESS = 1.0
#: Most rounds of overlap projection per substep when robots are in contact.
CONTACT_ITERATIONS = 32
#: Overlap (m) below which the projection rounds stop.
CONTACT_TOLERANCE = 1e-9
# a pymunk step this short only re-runs collision detection (robots are at rest, boxes move < 1e-9 m)
_DETECT_DT = 1e-9
#: pymunk's allowed overlap (m); its default 0.1 is far too large in metres.
COLLISION_SLOP = 1e-4

_TWO_PI = 2.0 * math.pi
# pymunk's own cffi bindings (ffi, lib), used on the hot path when present
_CP = (pymunk._chipmunk.ffi, pymunk._chipmunk.lib) if hasattr(getattr(pymunk, "_chipmunk", None), "lib") else None
_WALL = 1
_AGENT0 = 100
_OBSTACLE0 = 10_000
# priority when several contacts happen in one step: agent > obstacle > wall
_PRIORITY = {"wall": 1, "obstacle": 2, "agent": 3}


class OmniDynamics:
    """A pymunk world for the robots of ``scenario`` (``scenario.dynamics == "omni"``).

    Parameters
    ----------
    scenario : Scenario
        The task: arena, radius, obstacles, agents.
    substeps : int
        pymunk steps per control step (>= 1).

    Attributes
    ----------
    positions : ndarray, shape (M, 2)
        Robot centres (m) after the last step.
    headings : ndarray, shape (M,)
        Headings theta (rad), wrapped to [-pi, pi].
    velocities : ndarray, shape (M, 2)
        Realised world-frame velocities over the last step (m/s): displacement / dt.
    """

    input_dim = 3
    disturbance_dim = 3

    def __init__(self, scenario: Scenario, substeps: int = 1) -> None:
        if scenario.dynamics != "omni":
            raise ValueError(f"OmniDynamics needs an 'omni' scenario, got dynamics={scenario.dynamics!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.scenario = scenario
        self.substeps = int(substeps)
        self.n_agents = len(scenario.agents)
        self.positions = np.zeros((self.n_agents, 2))
        self.headings = np.zeros(self.n_agents)
        self.velocities = np.zeros((self.n_agents, 2))
        self.space: pymunk.Space | None = None
        self._contacts: list[str | None] = [None] * self.n_agents

    # -- world construction -----------------------------------------------------------
    def reset(self, positions: np.ndarray, headings: np.ndarray) -> None:
        """Build a fresh space (no handler survives) with robots at ``positions`` (M, 2), ``headings`` (M,).

        Inputs of the wrong size raise ``ValueError`` before any state changes.
        """
        positions = np.array(positions, dtype=float).reshape(self.n_agents, 2)
        headings = np.array(headings, dtype=float).reshape(self.n_agents)
        sc = self.scenario
        space = pymunk.Space()
        space.collision_slop = COLLISION_SLOP
        # the log, not self, is referenced by the space: no reference cycle through this object
        self._log = _ContactLog(self.scenario.agent_names)
        space.on_collision(pre_solve=self._log.pre_solve)
        r = sc.agent_radius
        self._bodies = []
        for j in range(self.n_agents):
            body = pymunk.Body(1.0, math.inf, body_type=pymunk.Body.DYNAMIC)
            body.position = (float(positions[j, 0]), float(positions[j, 1]))
            shape = pymunk.Circle(body, r if r > 0 else 1e-6)
            shape.friction = 0.0
            shape.elasticity = 0.0
            shape.collision_type = _AGENT0 + j
            space.add(body, shape)
            self._bodies.append(body)
        lo, hi, w = sc.arena.lo, sc.arena.hi, WALL_THICKNESS
        for bb in (
            (lo[0] - w, lo[1] - w, lo[0], hi[1] + w),
            (hi[0], lo[1] - w, hi[0] + w, hi[1] + w),
            (lo[0] - w, lo[1] - w, hi[0] + w, lo[1]),
            (lo[0] - w, hi[1], hi[0] + w, hi[1] + w),
        ):
            wall = pymunk.Poly.create_box_bb(space.static_body, pymunk.BB(*bb))
            wall.friction = 0.0
            wall.collision_type = _WALL
            space.add(wall)
        self._obstacles = []  # [moving, centre at t=0, velocity, (t_on, t_off), body, shape, present]
        for k, ob in enumerate(sc.obstacles):
            kind = pymunk.Body.KINEMATIC if ob.moving else pymunk.Body.STATIC
            body = pymunk.Body(body_type=kind)
            body.position = tuple(ob.box.center.tolist())
            if ob.moving:
                body.velocity = tuple(ob.velocity)
            shape = pymunk.Poly.create_box(body, tuple(ob.box.size.tolist()))
            shape.friction = 0.0
            shape.collision_type = _OBSTACLE0 + k
            space.add(body)
            centre = tuple(ob.box.center.tolist())
            self._obstacles.append([ob.moving, centre, tuple(ob.velocity), ob.active, body, shape, False])
        self.space = space
        self._bind_accessors()
        self.positions = positions
        self.headings = headings
        self.velocities = np.zeros((self.n_agents, 2))
        self._sync_obstacles(0.0)

    def _bind_accessors(self) -> None:
        """Per-body get/set callables for position and velocity.

        These are the chipmunk calls that ``Body.position``/``Body.velocity`` make, bound
        once per body through pymunk's own cffi module (4x less overhead on the hot path);
        the public properties are the fallback if that module changes.
        """
        if _CP is not None and all(hasattr(b, "_body") for b in self._bodies):
            lib = _CP[1]
            ptrs = [b._body for b in self._bodies]
            self._set_vel = [partial(lib.cpBodySetVelocity, p) for p in ptrs]
            self._set_pos = [partial(lib.cpBodySetPosition, p) for p in ptrs]
            self._get_pos = [partial(lib.cpBodyGetPosition, p) for p in ptrs]
        else:  # pragma: no cover - public-API fallback
            self._set_vel = [partial(setattr, b, "velocity") for b in self._bodies]
            self._set_pos = [partial(setattr, b, "position") for b in self._bodies]
            self._get_pos = [partial(getattr, b, "position") for b in self._bodies]

    def _sync_obstacles(self, t: float) -> None:
        """Place moving boxes exactly at their position at ``t`` and add/remove by active window."""
        for entry in self._obstacles:
            moving, (cx, cy), (vx, vy), (t_on, t_off), body, shape, present = entry
            if moving:
                body.position = (cx + vx * t, cy + vy * t)
            active = t_on <= t <= t_off
            if active and not present:
                self.space.add(shape)
                entry[6] = True
            elif present and not active:
                self.space.remove(shape)
                entry[6] = False

    # -- stepping ---------------------------------------------------------------------
    def step(self, action: np.ndarray, w: np.ndarray, t: float, dt: float) -> list[str | None]:
        """Advance by ``dt`` (s) from time ``t`` with inputs ``action`` (M, 3) and disturbance ``w`` (M, 3).

        Returns
        -------
        list of (str or None), length M
            Per robot, what it touched during the step: another robot's name,
            ``"obstacle:<k>"``, ``"wall"``, or None (priority in that order).
        """
        if self.space is None:
            raise RuntimeError("OmniDynamics.step called before reset()")
        contacts: list[str | None] = [None] * self.n_agents
        priority = [0] * self.n_agents
        self._sync_obstacles(t)
        h = dt / self.substeps
        M = self.n_agents
        act, dist = action.tolist(), w.tolist()
        om = [a[2] + d[2] for a, d in zip(act, dist)]
        half = [0.5 * o * h for o in om]
        gain = [math.sin(x) / x if x != 0.0 else 1.0 for x in half]  # sinc: exact mean of R over the substep
        theta = self.headings.tolist()
        start = self.positions
        pos = start.tolist()
        space = self.space
        set_vel, set_pos, get_pos = self._set_vel, self._set_pos, self._get_pos
        cos, sin = math.cos, math.sin
        log = self._log
        push = log.push
        for _ in range(self.substeps):
            for j in range(M):
                mid = theta[j] + half[j]
                c, s = cos(mid), sin(mid)
                g = gain[j]
                (v1, v2, _), (wx, wy, _) = act[j], dist[j]
                set_vel[j](((c * v1 - s * v2) * g + wx, (s * v1 + c * v2) * g + wy))
                theta[j] += om[j] * h
            space.step(h)
            # pymunk moved every robot with its commanded velocity and found the overlaps;
            # the contact callback summed, per robot, the shift that ends each overlap.
            if log.active:
                # end the overlaps; where several contacts interact (a crowd, a robot pressed
                # into a wall) re-detect with the robots at rest and repeat a few times
                for it in range(CONTACT_ITERATIONS):
                    for j in range(M):
                        moved, (dx, dy) = get_pos[j](), push[j]
                        p = (moved.x + dx, moved.y + dy)
                        set_pos[j](p)
                        pos[j] = p
                    deepest = log.deepest
                    log.collect(contacts, priority)
                    if it == CONTACT_ITERATIONS - 1 or deepest <= CONTACT_TOLERANCE:
                        break
                    for f in set_vel:
                        f((0.0, 0.0))
                    space.step(_DETECT_DT)  # detection only: nothing moves
                    if not log.active:
                        break
            else:
                for j in range(M):
                    moved = get_pos[j]()
                    pos[j] = (moved.x, moved.y)
        self.headings = np.array([math.remainder(x, _TWO_PI) for x in theta])
        self.positions = np.array(pos)
        self.velocities = (self.positions - start) / dt
        self._contacts = contacts
        return self._contacts


class _ContactLog:
    """Contacts of one substep, filled by pymunk's pre_solve callback.

    For every overlapping pair involving a robot it records the robot's label (what it
    touches) and the shift that ends the overlap: the full penetration depth along the
    contact normal against walls and boxes, half of it each between two robots. pymunk's
    impulse solver is skipped for these pairs (velocities are set every substep anyway).
    """

    def __init__(self, names: list[str]) -> None:
        self.names = list(names)
        self.push = [[0.0, 0.0] for _ in names]
        self.labels: list[tuple[int, str, int]] = []
        self.active = False
        self.deepest = 0.0

    def pre_solve(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if _CP is not None:  # the calls Arbiter.shapes/contact_point_set make, minus the wrappers
            ffi, lib = _CP
            arb = arbiter._arbiter
            lib.cpArbiterSetProcessCollision(arb, False)
            sa, sb = ffi.new("cpShape *[1]"), ffi.new("cpShape *[1]")
            lib.cpArbiterGetShapes(arb, sa, sb)
            ta, tb = lib.cpShapeGetCollisionType(sa[0]), lib.cpShapeGetCollisionType(sb[0])
            cps = lib.cpArbiterGetContactPointSet(arb)
            depth = -min(cps.points[i].distance for i in range(cps.count)) if cps.count else 0.0
            nx, ny = cps.normal.x, cps.normal.y
        else:  # pragma: no cover - public-API fallback
            arbiter.process_collision = False
            a, b = arbiter.shapes
            ta, tb = a.collision_type, b.collision_type
            cps = arbiter.contact_point_set
            depth = max((-p.distance for p in cps.points), default=0.0)
            nx, ny = cps.normal.x, cps.normal.y
        self.record(ta, tb, depth, nx, ny)

    def record(self, ta: int, tb: int, depth: float, nx: float, ny: float) -> None:
        """One overlap between shapes of collision types ``ta``, ``tb``; normal (nx, ny) from a to b."""
        n = len(self.names)
        ja, jb = ta - _AGENT0, tb - _AGENT0
        ra = 0 <= ja < n and ta < _OBSTACLE0
        rb = 0 <= jb < n and tb < _OBSTACLE0
        share = 0.5 if (ra and rb) else 1.0
        self.active = True
        if depth > self.deepest:
            self.deepest = depth
        for j, is_robot, ct, sign in ((ja, ra, tb, -1.0), (jb, rb, ta, 1.0)):
            if not is_robot:
                continue
            if depth > 0.0:
                self.push[j][0] += sign * share * depth * nx
                self.push[j][1] += sign * share * depth * ny
            if ct == _WALL:
                self.labels.append((j, "wall", _PRIORITY["wall"]))
            elif ct >= _OBSTACLE0:
                self.labels.append((j, f"obstacle:{ct - _OBSTACLE0}", _PRIORITY["obstacle"]))
            else:
                self.labels.append((j, self.names[ct - _AGENT0], _PRIORITY["agent"]))

    def collect(self, contacts: list, priority: list) -> None:
        """Merge this substep's labels into ``contacts`` (highest priority wins) and clear the log."""
        for j, label, prio in self.labels:
            if prio > priority[j]:
                contacts[j] = label
                priority[j] = prio
        self.labels.clear()
        for p in self.push:
            p[0] = p[1] = 0.0
        self.active = False
        self.deepest = 0.0
