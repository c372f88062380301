"""Omnidirectional robots in pymunk: the paper's model xdot = R(theta) v + w.

State per robot: position (x, y) (m) and heading theta (rad). The input [v1, v2, omega]
is the body-frame velocity (m/s) and turn rate (rad/s); ``w = [w_x, w_y, w_theta]`` is the
additive disturbance (world frame). Each robot is a pymunk dynamic circle of the scenario's
radius with infinite moment of inertia and zero friction; the arena border is four thick
static boxes outside the arena; unsafe boxes are static boxes (kinematic bodies when they
move). An unsafe box takes part in contacts only while it is active: its shape is added to
the space when its window opens and removed when it closes.

Translation is left to pymunk so contacts are physical: in every substep of length h the
robot's velocity is set to the exact mean velocity of the nominal model over the substep,
``R(theta + omega' h / 2) v * sinc(omega' h / 2) + w_xy`` with ``omega' = omega + w_theta``,
so without contacts the position is integrated exactly for piecewise-constant inputs.
pymunk integrates positions *before* it detects and solves contacts, so a velocity set
every substep would never feel a contact; each substep is therefore a predictor-corrector:
pymunk moves the robots with the commanded velocity, detects the contacts and solves them,
and the robots are then re-placed at ``p + h * (v_solved + v_bias)`` with the
contact-respecting velocity and pymunk's own penetration-correcting bias (a robot pushing
into a wall slides along it at distance r; small overlaps from corners heal in a few steps).
The heading never interacts with contacts (infinite moment) and is integrated exactly in
numpy, ``theta += omega' h``. pymunk is imported by this module only.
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
#: Allowed shape overlap (m) before pymunk corrects it (pymunk's default 0.1 is too large in metres).
COLLISION_SLOP = 1e-4
#: Fraction of an overlap left uncorrected after 1 s (pymunk default 0.9**60 heals too slowly).
COLLISION_BIAS = 1e-12

_TWO_PI = 2.0 * math.pi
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
        """Build a fresh space (no handler survives) with robots at ``positions`` (M, 2), ``headings`` (M,)."""
        sc = self.scenario
        space = pymunk.Space()
        space.collision_slop = COLLISION_SLOP
        space.collision_bias = COLLISION_BIAS
        # the log, not self, is referenced by the space: no reference cycle through this object
        self._log = _ContactLog(self.scenario.agent_names)
        space.on_collision(begin=self._log.begin, separate=self._log.separate)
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
        self._obstacles = []  # (obstacle, body, shape, present)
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
            self._obstacles.append([ob, body, shape, False])
        self.space = space
        self._bind_accessors()
        self.positions = np.array(positions, dtype=float).reshape(self.n_agents, 2)
        self.headings = np.array(headings, dtype=float).reshape(self.n_agents)
        self.velocities = np.zeros((self.n_agents, 2))
        self._sync_obstacles(0.0)

    def _bind_accessors(self) -> None:
        """Per-body get/set callables for position and velocity.

        These are the chipmunk calls that ``Body.position``/``Body.velocity`` make, bound
        once per body through pymunk's own cffi module (4x less overhead on the hot path);
        the public properties are the fallback if that module changes.
        """
        lib = getattr(getattr(pymunk, "_chipmunk", None), "lib", None)
        if lib is not None and all(hasattr(b, "_body") for b in self._bodies):
            ptrs = [b._body for b in self._bodies]
            self._set_vel = [partial(lib.cpBodySetVelocity, p) for p in ptrs]
            self._get_vel = [partial(lib.cpBodyGetVelocity, p) for p in ptrs]
            self._set_pos = [partial(lib.cpBodySetPosition, p) for p in ptrs]
            self._get_pos = [partial(lib.cpBodyGetPosition, p) for p in ptrs]
        else:  # pragma: no cover - public-API fallback
            self._set_vel = [partial(setattr, b, "velocity") for b in self._bodies]
            self._get_vel = [partial(getattr, b, "velocity") for b in self._bodies]
            self._set_pos = [partial(setattr, b, "position") for b in self._bodies]
            self._get_pos = [partial(getattr, b, "position") for b in self._bodies]

    def _sync_obstacles(self, t: float) -> None:
        """Place moving boxes exactly at their position at ``t`` and add/remove by active window."""
        for entry in self._obstacles:
            ob, body, shape, present = entry
            if ob.moving:
                body.position = tuple(ob.box_at(t).center.tolist())
            active = ob.is_active(t)
            if active and not present:
                self.space.add(shape)
                entry[3] = True
            elif present and not active:
                self.space.remove(shape)
                entry[3] = False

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
        set_vel, get_vel, set_pos, get_pos = self._set_vel, self._get_vel, self._set_pos, self._get_pos
        cmd = [(0.0, 0.0)] * M
        cos, sin = math.cos, math.sin
        for _ in range(self.substeps):
            for j in range(M):
                mid = theta[j] + half[j]
                c, s = cos(mid), sin(mid)
                g = gain[j]
                (v1, v2, _), (wx, wy, _) = act[j], dist[j]
                vx = (c * v1 - s * v2) * g + wx
                vy = (s * v1 + c * v2) * g + wy
                cmd[j] = (vx, vy)
                set_vel[j]((vx, vy))
            space.step(h)
            # predictor-corrector: pymunk moved the bodies with the commanded velocity, found
            # the contacts and solved them; re-place them with the contact-respecting velocity
            # (p + h v_solved), keeping pymunk's penetration-correcting bias (moved - p - h v_cmd).
            for j in range(M):
                moved, solved, (cx, cy) = get_pos[j](), get_vel[j](), cmd[j]
                p = (moved.x + h * (solved.x - cx), moved.y + h * (solved.y - cy))
                set_pos[j](p)
                pos[j] = p
                theta[j] += om[j] * h
            if self._log.touching:
                self._log.collect(contacts, priority)
        self.headings = np.array([math.remainder(x, _TWO_PI) for x in theta])
        self.positions = np.array(pos)
        self.velocities = (self.positions - start) / dt
        self._contacts = contacts
        return self._contacts


class _ContactLog:
    """Pairs in contact, kept by pymunk's begin/separate callbacks (a robot-side record per pair)."""

    def __init__(self, names: list[str]) -> None:
        self.names = list(names)
        self.touching: dict[tuple[int, int, int], tuple[int, str, int]] = {}

    def _records(self, arbiter: pymunk.Arbiter) -> list[tuple[tuple[int, int, int], tuple[int, str, int]]]:
        a, b = arbiter.shapes
        out = []
        n = len(self.names)
        for me, other in ((a, b), (b, a)):
            j = me.collision_type - _AGENT0
            if not 0 <= j < n or me.collision_type >= _OBSTACLE0:
                continue
            ct = other.collision_type
            if ct == _WALL:
                label, prio = "wall", _PRIORITY["wall"]
            elif ct >= _OBSTACLE0:
                label, prio = f"obstacle:{ct - _OBSTACLE0}", _PRIORITY["obstacle"]
            else:
                label, prio = self.names[ct - _AGENT0], _PRIORITY["agent"]
            out.append(((me.collision_type, ct, id(other)), (j, label, prio)))
        return out

    def begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        for key, rec in self._records(arbiter):
            self.touching[key] = rec

    def separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        for key, _ in self._records(arbiter):
            self.touching.pop(key, None)

    def collect(self, contacts: list, priority: list) -> None:
        """Raise each robot's label in ``contacts`` to its highest-priority current contact."""
        for j, label, prio in self.touching.values():
            if prio > priority[j]:
                contacts[j] = label
                priority[j] = prio


def _xy(v) -> tuple[float, float]:
    """(x, y) of a chipmunk cpVect or a pymunk Vec2d."""
    return (v.x, v.y)
