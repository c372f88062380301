"""Contacts of disc/ball agents with boxes, each other and the arena, over a batch of envs.

Every function works on a batch ``(S, M, ...)`` of S envs with M agents each and does the
same floating-point operations for an env whatever S is (elementwise numpy only, sums over
agents in a fixed order), so an env's contacts never depend on the other envs of a batch.

Contact codes (``int8``), in increasing priority: when an agent touches several things in a
step, the highest code is reported (ties: the first found), with ``contact_with`` naming
the other agent's or box's index (-1 for walls, floor and none).

====  ============  =====================================================
code  name          meaning
====  ============  =====================================================
0     ``NONE``      no contact
1     ``WALL``      an arena face (for drones: any face but the floor)
2     ``FLOOR``     the arena face z = arena.lo[2] (drones)
3     ``OBSTACLE``  an active unsafe box (``contact_with`` = its index k)
4     ``AGENT``     another agent (``contact_with`` = its index j)
====  ============  =====================================================

A resolution *round* clamps every agent into the arena shrunk by r, pushes it out of the
active boxes (one box after the other, to the nearest point of the box inflated by r), then
apart from the agents it overlaps (each by half the overlap, along the line of centres,
all pairs at once; the part of an agent's push that the arena or a box would undo goes to
its partner, so an agent pinned against a face does not halve the convergence).
Second-order agents also lose the velocity component into what they hit. An overlap counts
(is pushed out and reported) when it is deeper than :data:`CONTACT_TOLERANCE`, so an agent
resting against a face is not in contact. Rounds repeat, at most :data:`CONTACT_ITERATIONS`,
while the box or agent step of a round found an overlap (those steps check the arena
clamp of their own round). Contacts are thus inelastic and frictionless.
"""

from __future__ import annotations

import numpy as np

from ..kernels.contacts import resolve_envs, workspace
from .pairs import AgentPairs

__all__ = [
    "NONE",
    "WALL",
    "FLOOR",
    "OBSTACLE",
    "AGENT",
    "CONTACT_NAMES",
    "CONTACT_ITERATIONS",
    "CONTACT_TOLERANCE",
    "ArenaGeometry",
    "resolve",
    "contact_label",
]

NONE, WALL, FLOOR, OBSTACLE, AGENT = 0, 1, 2, 3, 4
#: Code -> name, for tables and labels.
CONTACT_NAMES = {NONE: "none", WALL: "wall", FLOOR: "floor", OBSTACLE: "obstacle", AGENT: "agent"}
#: Most resolution rounds per substep.
CONTACT_ITERATIONS = 32
#: Overlap (m) below which no further round is run.
CONTACT_TOLERANCE = 1e-9


def contact_label(code: int, partner: int, names) -> str | None:
    """A readable label: None, ``"wall"``, ``"floor"``, ``"obstacle:<k>"`` or the other agent's
    name."""
    code = int(code)
    if code == OBSTACLE:
        return f"obstacle:{int(partner)}"
    if code == AGENT:
        return names[int(partner)]
    return None if code == NONE else CONTACT_NAMES[code]


class ArenaGeometry:
    """The geometry of a batch: one arena and agent radius, the unsafe boxes per task slot.

    By default every env plays ``scenario`` (one slot: ``slots`` is empty). After
    :meth:`per_env`, env b plays slot b, whose boxes :meth:`set_tasks` writes (tasks of the
    same arena, radius and box count; the caller checks). The attributes ``box_lo`` ...
    ``moving`` are ``scenario``'s (the template); the kernels read :attr:`kernel_args`.

    Parameters
    ----------
    scenario : Scenario
        Arena, agent radius, unsafe boxes.
    floor : bool
        Report the face z = arena.lo[2] as ``FLOOR`` (drones).
    """

    def __init__(self, scenario, floor: bool = False) -> None:
        d = scenario.dim
        r = scenario.agent_radius
        self.radius = r
        self.lo = scenario.arena.lo_array + r  # the centre's free space
        self.hi = scenario.arena.hi_array - r
        self.floor = floor
        obs = scenario.obstacles
        self.n_boxes = len(obs)
        self.box_lo = np.array([o.box.lo for o in obs], dtype=float).reshape(-1, d)
        self.box_hi = np.array([o.box.hi for o in obs], dtype=float).reshape(-1, d)
        self.box_vel = np.array([o.velocity for o in obs], dtype=float).reshape(-1, d)
        self.box_on = np.array([o.active[0] for o in obs], dtype=float)
        self.box_off = np.array([o.active[1] for o in obs], dtype=float)
        self.moving = np.array([o.moving for o in obs], dtype=bool)
        self.any_moving = bool(self.moving.any())
        #: The agent pairs (i, j), i < j, and their index tables.
        self.agent_pairs = AgentPairs(len(scenario.agents), d)
        #: Scratch arrays of the contact kernels (:func:`stt_env.kernels.contacts.workspace`).
        self.workspace = workspace(len(scenario.agents), d, len(self.agent_pairs.first))
        #: Per task slot: box corners and velocities (T, K, dim), windows (T, K) (s), moving (T, K).
        self.slot_boxes = tuple(
            a[None].copy()
            for a in (self.box_lo, self.box_hi, self.box_vel, self.box_on, self.box_off)
        )
        self.slot_moving = self.moving[None].copy()
        #: Each env's task slot (B,), or empty: every env plays slot 0.
        self.slots = np.zeros(0, dtype=np.int64)
        self._pack()

    def _pack(self) -> None:
        """:attr:`kernel_args`: the geometry as the compiled kernels take it
        (:mod:`stt_env.kernels.contacts`)."""
        pairs = self.agent_pairs
        #: Whether any slot has a moving box (the kernels' ``any_moving``).
        self.slots_any_moving = bool(self.slot_moving.any())
        self.kernel_args = (
            self.lo,
            self.hi,
            float(self.radius),
            bool(self.floor),
            *self.slot_boxes,
            self.slots_any_moving,
            pairs.first.astype(np.int64),
            pairs.second.astype(np.int64),
            self.slots,
        )

    @property
    def per_env_tasks(self) -> bool:
        """Whether each env has its own task slot (:meth:`per_env`)."""
        return self.slots.size > 0

    def per_env(self, num_envs: int) -> None:
        """Give each of ``num_envs`` envs its own slot (env b plays slot b), all filled with the
        template's boxes."""
        B = int(num_envs)
        self.slot_boxes = tuple(np.repeat(a, B, axis=0) for a in self.slot_boxes)
        self.slot_moving = np.repeat(self.slot_moving, B, axis=0)
        self.slots = np.arange(B, dtype=np.int64)
        self._pack()

    def set_tasks(self, env_ids, scenarios) -> None:
        """Write the boxes of ``scenarios[i]`` into env ``env_ids[i]``'s slot (after
        :meth:`per_env`; each scenario has the template's box count and dimension)."""
        lo, hi, vel, on, off = self.slot_boxes
        for b, sc in zip(np.asarray(env_ids).reshape(-1).tolist(), scenarios):
            k = self.slots[b]
            for j, o in enumerate(sc.obstacles):
                lo[k, j], hi[k, j], vel[k, j] = o.box.lo, o.box.hi, o.velocity
                on[k, j], off[k, j] = o.active
                self.slot_moving[k, j] = o.moving
        self._pack()

    def boxes_at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Corners (S or 1, K, dim) and activity (S, K) of the unsafe boxes at per-env times ``t``
        (S,)."""
        t = np.asarray(t, dtype=float)
        active = (self.box_on <= t[:, None]) & (t[:, None] <= self.box_off)
        if self.any_moving:
            shift = self.box_vel * t[:, None, None]
            return self.box_lo + shift, self.box_hi + shift, active
        return self.box_lo[None], self.box_hi[None], active  # (1, K, dim): broadcast over envs


def resolve(
    geom: ArenaGeometry,
    p: np.ndarray,
    v: np.ndarray | None,
    t: np.ndarray,
    code: np.ndarray,
    partner: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """End every overlap of S envs: rounds of box, agent and arena projection (compiled:
    :func:`stt_env.kernels.contacts.resolve_envs`).

    Parameters
    ----------
    geom : ArenaGeometry
    p : ndarray, shape (S, M, dim)
        Agent centres (m) after the free motion.
    v : ndarray, shape (S, M, dim), or None
        Velocities (m/s) of second-order agents, changed by contacts; None for first order.
    t : ndarray, shape (S,)
        Each env's time (s): where the boxes are and which are active.
    code, partner : ndarray of int, shape (S, M)
        The step's contacts so far, updated in place (see the module docstring).

    Returns
    -------
    (p, v)
        Positions and velocities with every overlap ended (new arrays).
    """
    p = np.array(p, dtype=float)
    has_v = v is not None
    v = np.array(v, dtype=float) if has_v else np.zeros_like(p)
    t = np.ascontiguousarray(t, dtype=float).reshape(-1)
    c = np.ascontiguousarray(code, dtype=np.int8)
    w = np.ascontiguousarray(partner, dtype=np.int16)
    resolve_envs(
        p,
        v,
        has_v,
        t,
        np.ones(p.shape[0], np.bool_),
        geom.kernel_args,
        CONTACT_ITERATIONS,
        CONTACT_TOLERANCE,
        c,
        w,
        geom.workspace,
    )
    code[...], partner[...] = c, w
    return p, (v if has_v else None)
