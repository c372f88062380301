"""T-RAS scenarios as data: frozen dataclasses, a registry, JSON load/save, built-ins.

A :class:`Scenario` is everything Definition 2.1 of the paper needs for M agents: the
output space (arena), the horizon t_c, per-agent start and target boxes, the unsafe
boxes U(t) (static or moving), plus the physical agent radius, the minimum tube width,
the control period and the disturbance bound used by the environment.

Radius convention: an agent is a disc/ball of radius ``agent_radius`` centred at its
output y. Start and target boxes constrain the centre; the centre keeps ``r`` from the
arena walls and unsafe boxes and ``2r`` from other agents. Built-ins take the paper's
boxes and intersect them with the arena shrunk by r, so ``r = 0`` gives them exactly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import bernstein, stl
from .dynamics.spec import DYNAMICS
from .geometry import Box
from .validate import check_keys, integer, number, numbers_list, read_json, show, string

__all__ = [
    "AgentSpec",
    "Obstacle",
    "Scenario",
    "SCENARIOS",
    "get_scenario",
    "register_scenario",
    "load_scenario",
    "save_scenario",
    "random_scenario",
    "random_horizon",
    "HORIZON_FACTOR",
    "DYNAMICS_DIM",
    "MAX_STEPS",
    "max_steps",
    "steps_to",
]

#: Output dimension of each dynamics model.
#: Output dimension per dynamics model, read from the :data:`stt_env.dynamics.DYNAMICS` specs.
DYNAMICS_DIM = {name: spec.dim for name, spec in DYNAMICS.items()}

#: Default cap on an episode's control steps ``(horizon + stay_time) / dt``; the
#: environment variable ``STT_ENV_MAX_STEPS`` (a positive integer) overrides it.
MAX_STEPS = 1_000_000

#: Scenario names: used in file names (shipped tubes, cache, outputs), so no separators.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")

_FLOAT32_MAX = float(np.finfo(np.float32).max)


def steps_to(t: float, dt: float) -> int:
    """Control steps of ``dt`` (s) until time ``t`` (s) is reached: ``ceil(t / dt)``, a quotient
    within 1e-9 of an integer counting as that integer (10 / 0.02: 500 steps; 10 / 0.03: 334)."""
    q = t / dt
    return max(int(round(q)) if abs(q - round(q)) <= 1e-9 * max(1.0, q) else math.ceil(q), 0)


def max_steps() -> int:
    """The step cap: ``$STT_ENV_MAX_STEPS`` if set, else :data:`MAX_STEPS`."""
    text = os.environ.get("STT_ENV_MAX_STEPS", "").strip()
    if not text:
        return MAX_STEPS
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ValueError(f"STT_ENV_MAX_STEPS must be a positive integer, got {text!r}")
    return value


@dataclass(frozen=True)
class AgentSpec:
    """One agent's task: start box S^(j) and target box T^(j) for its centre (metres).

    ``spec``: further STL clauses (:mod:`stt_env.stl`) that must hold too; empty = the
    T-RAS task alone (in the target at t_c and during the stay).
    """

    name: str
    start: Box
    target: Box
    spec: tuple[stl.Clause, ...] = ()

    def __post_init__(self) -> None:
        string(self.name, "AgentSpec.name")
        object.__setattr__(self, "spec", stl.clauses.as_spec(self.spec, self.name))
        if self.start.dim != self.target.dim:
            raise ValueError(
                f"agent {self.name!r}: start is {self.start.dim}-D but target is "
                f"{self.target.dim}-D"
            )


@dataclass(frozen=True)
class Obstacle:
    """An unsafe box, possibly moving: ``box`` at t = 0 translated by ``velocity * t``.

    Parameters
    ----------
    box : Box
        The unsafe box at time 0 (metres).
    velocity : tuple of float, shape (n,)
        Constant velocity (m/s); zeros for a static box.
    active : (float, float)
        The time window [t_on, t_off] (s) in which the box is unsafe; ``(0, inf)`` = always.
    """

    box: Box
    velocity: tuple[float, ...] | None = None
    active: tuple[float, float] = (0.0, math.inf)

    def __post_init__(self) -> None:
        n = self.box.dim
        vel = (
            (0.0,) * n
            if self.velocity is None
            else numbers_list(self.velocity, "Obstacle.velocity", n)
        )
        act = self.active
        if isinstance(act, (str, bytes, dict)) or not hasattr(act, "__len__") or len(act) != 2:
            raise ValueError(
                "Obstacle.active must be [t_on, t_off] (s; t_off null = never off), got "
                f"{show(act)}"
            )
        t_on = number(act[0], "Obstacle.active[0]")
        t_off = math.inf if act[1] is None else number(act[1], "Obstacle.active[1]", finite=False)
        if math.isnan(t_off) or not 0 <= t_on < t_off:
            raise ValueError(
                "Obstacle.active must be [t_on, t_off] with 0 <= t_on < t_off (s), got "
                f"{show(list(act))}"
            )
        act = (t_on, t_off)
        object.__setattr__(self, "velocity", vel)
        object.__setattr__(self, "active", act)

    @property
    def moving(self) -> bool:
        """Whether the box moves."""
        return any(v != 0.0 for v in self.velocity)

    def box_at(self, t: float) -> Box:
        """The unsafe box at time ``t`` (s), whether or not it is active then."""
        return self.box.shifted(np.asarray(self.velocity) * float(t))

    def is_active(self, t: float) -> bool:
        """Whether the box is unsafe at time ``t``."""
        return self.active[0] <= t <= self.active[1]

    def window(self, horizon: float, start: float = 0.0) -> tuple[float, float] | None:
        """The active window clipped to [start, horizon], or None when it misses it."""
        a, b = max(self.active[0], start), min(self.active[1], horizon)
        return (a, b) if a <= b else None

    def clearance(self, lo, hi, t0: float, t1: float) -> tuple[float, float, float] | None:
        """Smallest axis gap (m) between the fixed box ``[lo, hi]`` and this box while it is
        active in [t0, t1]: ``(proven lower bound, value, time)``, or None when it is not active
        then."""
        win = self.window(t1, t0)
        if win is None:
            return None
        a, b = win
        vel = np.asarray(self.velocity)
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        below = bernstein.linear(
            self.box.lo_array + vel * a - hi, vel * (b - a), 1
        )  # box above [lo, hi]
        above = bernstein.linear(
            lo - self.box.hi_array - vel * a, -vel * (b - a), 1
        )  # box below it
        res = bernstein.min_of_max(np.concatenate([below, above]))
        return res.lower, res.value, a + res.s * (b - a)


@dataclass(frozen=True)
class Scenario:
    """A multi-agent T-RAS task.

    Parameters
    ----------
    name : str
        Identifier.
    dynamics : {"omni", "drone", "rigid"}
        ``"omni"``: 2-D omnidirectional kinematic robots (exact numpy contacts); ``"drone"``:
        3-D double integrators (numpy contacts); ``"rigid"``: 2-D force/torque rigid bodies
        simulated by pymunk (mass, friction, damping drawn per episode).
    arena : Box
        The output space Y (metres); its faces are walls.
    horizon : float
        t_c (s): every agent must be in its target at this time.
    dt : float
        Control period of the environment (s).
    agents : tuple of AgentSpec
        Start and target boxes of each agent's centre.
    obstacles : tuple of Obstacle
        The unsafe set U(t) as a union of boxes.
    agent_radius : float
        r (metres): agents are discs/balls of this radius.
    min_width : float
        Smallest allowed tube width gamma_U - gamma_L (metres), every dimension.
    disturbance : float
        Bound on each component of the additive disturbance w (m/s for omni and the
        drone position equation, m/s^2 for the drone velocity equation).
    stay_time : float
        How long (s) after t_c every agent must stay in its target: the task covers
        [0, t_c + stay_time]. The target boxes must be clear of the unsafe boxes (inflated
        by r) over [t_c, t_c + stay_time].

    ``name`` is used in file names, so it must match :data:`NAME_PATTERN` (letters,
    digits, ``_``, ``.``, ``-``; at most 64 characters; not starting with ``.`` or ``-``).
    An episode may have at most :func:`max_steps` control steps
    ``(horizon + stay_time) / dt`` (default :data:`MAX_STEPS`; set the environment
    variable ``STT_ENV_MAX_STEPS`` to allow more), and the arena must fit in float32.
    """

    name: str
    dynamics: str
    arena: Box
    horizon: float
    dt: float
    agents: tuple[AgentSpec, ...]
    obstacles: tuple[Obstacle, ...] = ()
    agent_radius: float = 0.0
    min_width: float = 0.1
    disturbance: float = 0.0
    stay_time: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ValueError(
                "Scenario.name must be 1-64 letters, digits, '_', '.' or '-' (not starting with "
                f"'.' or '-'), got {show(self.name)}"
            )
        for fname in ("agents", "obstacles"):
            value = getattr(self, fname)
            if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
                raise ValueError(f"Scenario.{fname} must be a list, got {show(value)}")
            object.__setattr__(self, fname, tuple(value))
        for fname in ("horizon", "dt", "agent_radius", "min_width", "disturbance", "stay_time"):
            object.__setattr__(self, fname, number(getattr(self, fname), f"Scenario.{fname}"))
        self._validate()

    # -- validation -------------------------------------------------------------------
    def _validate(self) -> None:
        n = self.dim
        if not isinstance(self.dynamics, str) or self.dynamics not in DYNAMICS_DIM:
            raise ValueError(
                f"Scenario.dynamics must be one of {sorted(DYNAMICS_DIM)}, got "
                f"{show(self.dynamics)}"
            )
        if n != DYNAMICS_DIM[self.dynamics]:
            raise ValueError(
                f"Scenario.arena is {n}-D but dynamics {self.dynamics!r} needs "
                f"{DYNAMICS_DIM[self.dynamics]}-D"
            )
        if self.horizon <= 0:
            raise ValueError(f"Scenario.horizon must be > 0 s, got {self.horizon}")
        if self.dt <= 0 or self.dt > self.horizon:
            raise ValueError(f"Scenario.dt must be in (0, horizon={self.horizon}] s, got {self.dt}")
        if self.agent_radius < 0:
            raise ValueError(f"Scenario.agent_radius must be >= 0 m, got {self.agent_radius}")
        if self.min_width <= 0:
            raise ValueError(f"Scenario.min_width must be > 0 m, got {self.min_width}")
        if self.disturbance < 0:
            raise ValueError(f"Scenario.disturbance must be >= 0, got {self.disturbance}")
        if self.stay_time < 0:
            raise ValueError(f"Scenario.stay_time must be >= 0 s, got {self.stay_time}")
        steps, cap = (self.horizon + self.stay_time) / self.dt, max_steps()
        if steps > cap:
            raise ValueError(
                f"Scenario has (horizon + stay_time) / dt = ({self.horizon:g} + "
                f"{self.stay_time:g}) / {self.dt:g} "
                f"= {steps:.3g} control steps, more than the cap of {cap}; lengthen dt, shorten "
                "the horizon, or set STT_ENV_MAX_STEPS to allow more"
            )
        extent = max(
            np.max(np.abs(self.arena.lo_array)),
            np.max(np.abs(self.arena.hi_array)),
            math.hypot(*self.arena.size),
        )
        if not extent <= _FLOAT32_MAX:
            raise ValueError(
                f"Scenario.arena {self.arena} does not fit in float32 (observations): its "
                f"coordinates and diagonal must be at most {_FLOAT32_MAX:.3g} m"
            )
        if not self.agents:
            raise ValueError("Scenario.agents is empty: a task needs at least one agent")
        names = [a.name for a in self.agents]
        dupes = sorted({x for x in names if names.count(x) > 1})
        if dupes:
            raise ValueError(f"Scenario.agents has duplicate names: {dupes}")
        r = self.agent_radius
        try:
            free = self.arena.inflated(-r)
        except ValueError:
            raise ValueError(
                f"Scenario.agent_radius={r} leaves no room in arena {self.arena}"
            ) from None
        for a in self.agents:
            for which in ("start", "target"):
                box = getattr(a, which)
                if box.dim != n:
                    raise ValueError(
                        f"agent {a.name!r}: {which} box is {box.dim}-D, arena is {n}-D"
                    )
                if not free.contains_box(box):
                    raise ValueError(
                        f"agent {a.name!r}: {which} box {box} is outside the arena shrunk by the "
                        f"radius r={r}: {free}"
                    )
                if np.any(box.size < self.min_width):
                    raise ValueError(
                        f"agent {a.name!r}: {which} box {box} is narrower than "
                        f"min_width={self.min_width}"
                    )
        for which in ("start", "target"):
            for j, a in enumerate(self.agents):
                for b in self.agents[j + 1 :]:
                    gap = getattr(a, which).gap(getattr(b, which))
                    if gap < 2 * r or gap <= 0:
                        raise ValueError(
                            f"{which} boxes of agents {a.name!r} and {b.name!r} are {gap:.6g} m "
                            "apart; "
                            f"they must be separated by more than 0 and at least 2r={2 * r} m "
                            "along some axis"
                        )
        stay_end = self.end_time
        for a in self.agents:
            if a.spec:
                stl.clauses.check_in_scenario(
                    a.spec, a.name, self.arena, r, self.min_width, self.obstacles, stay_end
                )
        for k, ob in enumerate(self.obstacles):
            if ob.box.dim != n:
                raise ValueError(f"obstacle {k}: box is {ob.box.dim}-D, arena is {n}-D")
            reach = max(np.max(np.abs(ob.box.lo_array)), np.max(np.abs(ob.box.hi_array)))
            speed = float(np.max(np.abs(ob.velocity)))
            if not (speed <= _FLOAT32_MAX and reach + speed * stay_end <= _FLOAT32_MAX):
                raise ValueError(
                    f"obstacle {k}: velocity {show(list(ob.velocity))} m/s overflows float32: it "
                    f"carries the box beyond +-{_FLOAT32_MAX:.3g} m by t = {stay_end:g} s, where "
                    "observations and the verifier's bounds would be inf or NaN"
                )
            for a in self.agents:
                for which, t0, t1 in (("start", 0.0, 0.0), ("target", self.horizon, stay_end)):
                    box = getattr(a, which)
                    hit = ob.clearance(box.lo, box.hi, t0, t1)
                    if hit is not None and hit[1] < r:
                        t = hit[2]
                        during = f" (the stay interval [{t0:g}, {t1:g}] s)" if t1 > t0 else ""
                        raise ValueError(
                            f"agent {a.name!r}: {which} box {box} meets unsafe box {k} "
                            f"({ob.box_at(t)} at t={t:.6g} s{during}, inflated by r={r})"
                        )

    # -- convenience ------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Output dimension n."""
        return self.arena.dim

    @property
    def agent_names(self) -> list[str]:
        """Agent names in order."""
        return [a.name for a in self.agents]

    @property
    def target_corners(self) -> tuple[np.ndarray, np.ndarray]:
        """The agents' target boxes: lower and upper corners (M, dim) (m), fresh arrays."""
        lo = np.array([a.target.lo for a in self.agents], dtype=float)
        return lo, np.array([a.target.hi for a in self.agents], dtype=float)

    @property
    def horizon_steps(self) -> int:
        """Environment steps to the horizon: ``ceil(horizon / dt)`` (:func:`steps_to`), so the
        last one is at or after t_c even when dt does not divide it. Not the env's
        ``max_cycles`` (the episode length, t_c plus the stay by default)."""
        return steps_to(self.horizon, self.dt)

    @property
    def max_cycles(self) -> int:
        """Deprecated alias of :attr:`horizon_steps` (warns); the env's ``max_cycles`` is the
        episode length, a different number."""
        warnings.warn(
            "Scenario.max_cycles is deprecated: it is Scenario.horizon_steps (steps to t_c); "
            "the env's max_cycles is the episode length (t_c plus the stay)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.horizon_steps

    @property
    def end_time(self) -> float:
        """End of the task (s): ``horizon + stay_time``."""
        return self.horizon + self.stay_time

    def agent(self, name: str) -> AgentSpec:
        """The agent called ``name``; ``KeyError`` naming the known agents otherwise."""
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(f"unknown agent {name!r}; scenario {self.name!r} has {self.agent_names}")

    def to_dict(self) -> dict:
        """JSON-ready description (the format of :func:`save_scenario`).

        ``stay_time`` is included only when nonzero, so digests of tasks without a stay
        interval are unchanged.
        """
        out = {
            "name": self.name,
            "dynamics": self.dynamics,
            "arena": self.arena.to_dict(),
            "horizon": self.horizon,
            "dt": self.dt,
            "agent_radius": self.agent_radius,
            "min_width": self.min_width,
            "disturbance": self.disturbance,
            "agents": [_agent_dict(a) for a in self.agents],
            "obstacles": [
                {
                    **o.box.to_dict(),
                    "velocity": list(o.velocity),
                    "active": [o.active[0], o.active[1] if math.isfinite(o.active[1]) else None],
                }
                for o in self.obstacles
            ],
        }
        if self.stay_time:
            out["stay_time"] = self.stay_time
        return out

    def digest(self) -> str:
        """A short hash of the task's definition (hex), used to key tubes to a scenario."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict) -> "Scenario":
        """Inverse of :meth:`to_dict`; ``ValueError`` naming the offending key.

        Strict: every object may hold only its known keys, numbers must be JSON numbers
        and names strings.
        """
        required = ("name", "dynamics", "arena", "horizon", "dt", "agents")
        numeric = ("agent_radius", "min_width", "disturbance", "stay_time")
        data = check_keys(data, "scenario JSON", required, ("obstacles",) + numeric)
        agents = []
        for i, a in enumerate(_json_list(data["agents"], "agents")):
            where = f"agents[{i}]"
            a = check_keys(a, where, ("name", "start", "target"), ("spec",))
            name = string(a["name"], f"{where}.name")
            spec = stl.parse_spec(a["spec"], name) if "spec" in a else ()
            agents.append(
                AgentSpec(
                    name,
                    Box.from_dict(a["start"], f"{where}.start"),
                    Box.from_dict(a["target"], f"{where}.target"),
                    spec,
                )
            )
        obstacles = []
        for i, o in enumerate(_json_list(data.get("obstacles", []), "obstacles")):
            where = f"obstacles[{i}]"
            o = check_keys(o, where, ("lo", "hi"), ("velocity", "active"))
            box = Box.from_dict({"lo": o["lo"], "hi": o["hi"]}, where)
            velocity = (
                numbers_list(o["velocity"], f"{where}.velocity", box.dim)
                if "velocity" in o
                else None
            )
            active = o.get("active", [0.0, None])
            if not isinstance(active, list) or len(active) != 2:
                raise ValueError(
                    f"{where}.active must be [t_on, t_off or null] (s), got {show(active)}"
                )
            active = (
                number(active[0], f"{where}.active[0]"),
                math.inf if active[1] is None else number(active[1], f"{where}.active[1]"),
            )
            try:
                obstacles.append(Obstacle(box, velocity=velocity, active=active))
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        kwargs = {k: number(data[k], k) for k in ("horizon", "dt") + numeric if k in data}
        return cls(
            name=string(data["name"], "name"),
            dynamics=string(data["dynamics"], "dynamics"),
            arena=Box.from_dict(data["arena"], "arena"),
            agents=tuple(agents),
            obstacles=tuple(obstacles),
            **kwargs,
        )


def _agent_dict(a: AgentSpec) -> dict:
    out = {"name": a.name, "start": a.start.to_dict(), "target": a.target.to_dict()}
    if a.spec:  # only when present: digests of T-RAS tasks are unchanged
        out["spec"] = stl.spec_to_json(a.spec)
    return out


def _json_list(value, key: str) -> list:
    if not isinstance(value, list):
        raise ValueError(f"scenario JSON key {key!r} must be a list, got {show(value)}")
    return value


# -- JSON files -------------------------------------------------------------------------
def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write ``scenario`` to ``path`` as JSON (see the README for the format)."""
    Path(path).write_text(json.dumps(scenario.to_dict(), indent=1) + "\n")


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a JSON file; ``ValueError`` naming the file and the key on malformed
    input."""
    data = read_json(path)
    try:
        return Scenario.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


# -- built-ins --------------------------------------------------------------------------
def _centre_box(paper_box: Box, arena: Box, r: float) -> Box:
    """The paper's box for a point agent, intersected with the arena shrunk by r."""
    box = paper_box.intersection(arena.inflated(-r))
    if box is None:
        raise ValueError(f"agent_radius={r} leaves nothing of box {paper_box} inside the arena")
    return box


def _build(
    name,
    dynamics,
    arena,
    horizon,
    dt,
    tasks,
    obstacles,
    agent_radius,
    min_width,
    disturbance,
    overrides,
):
    agent_radius = _check_radius(agent_radius, arena)
    agents = tuple(
        AgentSpec(
            agent_name,
            _centre_box(Box(*s), arena, agent_radius),
            _centre_box(Box(*g), arena, agent_radius),
        )
        for agent_name, s, g in tasks
    )
    base = Scenario(
        name=name,
        dynamics=dynamics,
        arena=arena,
        horizon=horizon,
        dt=dt,
        agents=agents,
        obstacles=tuple(obstacles),
        agent_radius=agent_radius,
        min_width=min_width,
        disturbance=disturbance,
    )
    return _replace(base, overrides)


def _check_radius(r, arena: Box) -> float:
    """``r`` as a float if it is a usable agent radius for ``arena``, else ``ValueError``."""
    try:
        r = float(r)
    except (TypeError, ValueError):
        raise ValueError(f"agent_radius must be a number (m), got {r!r}") from None
    if not (math.isfinite(r) and r >= 0):
        raise ValueError(f"agent_radius must be finite and >= 0 m, got {r}")
    if np.any(2 * r >= arena.size):
        raise ValueError(
            f"agent_radius={r} m leaves no room in arena {arena} (needs 2r < every side)"
        )
    return r


def _replace(base: Scenario, overrides: dict) -> Scenario:
    fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise TypeError(f"unknown scenario field(s) {unknown}; valid fields: {sorted(fields)}")
    return dataclasses.replace(base, **overrides) if overrides else base


#: Paper Table 2 with robots 2 and 3 swapped into the assignment its own Table 3 tubes fit
#: (docs/scenarios.md).
OMNI4_TASKS = (
    ("R1", ((4.5, 0.0), (5.0, 0.5)), ((0.0, 0.0), (0.5, 0.5))),
    ("R2", ((0.0, 2.5), (0.5, 3.0)), ((4.5, 0.0), (5.0, 0.5))),
    ("R3", ((4.5, 4.5), (5.0, 5.0)), ((0.0, 2.5), (0.5, 3.0))),
    ("R4", ((0.0, 0.0), (0.5, 0.5)), ((4.5, 4.5), (5.0, 5.0))),
)
OMNI4_UNSAFE = Box((1.0, 1.0), (2.5, 2.0))

#: Paper Table 4.
DRONE4_TASKS = (
    ("D1", ((0.0, 0.0, 0.0), (0.25, 0.25, 0.25)), ((2.75, 2.75, 0.0), (3.0, 3.0, 0.25))),
    ("D2", ((2.75, 0.0, 0.0), (3.0, 0.25, 0.25)), ((0.0, 2.75, 0.0), (0.25, 3.0, 0.25))),
    ("D3", ((0.0, 2.75, 0.0), (0.25, 3.0, 0.25)), ((2.75, 0.0, 0.0), (3.0, 0.25, 0.25))),
    ("D4", ((2.75, 2.75, 0.0), (3.0, 3.0, 0.25)), ((0.0, 0.0, 0.0), (0.25, 0.25, 0.25))),
)
DRONE4_WALL = Box((1.0, 0.0, 0.0), (2.0, 3.0, 3.0))


def omni4(agent_radius: float = 0.1, **overrides) -> Scenario:
    """The paper's four omnidirectional robots in a 5 m x 5 m arena, t_c = 10 s."""
    return _build(
        "omni4",
        "omni",
        Box((0.0, 0.0), (5.0, 5.0)),
        10.0,
        0.02,
        OMNI4_TASKS,
        (Obstacle(OMNI4_UNSAFE),),
        agent_radius,
        0.1,
        0.05,
        overrides,
    )


def omni4_dynamic(agent_radius: float = 0.1, **overrides) -> Scenario:
    """omni4 plus a 0.6 m box sweeping left to right at 0.4 m/s through the upper band.

    Its path crosses the routes of robots R3 and R4, which must yield to it.
    """
    sweeper = Obstacle(Box((0.0, 3.3), (0.6, 3.9)), velocity=(0.4, 0.0))
    return _build(
        "omni4_dynamic",
        "omni",
        Box((0.0, 0.0), (5.0, 5.0)),
        10.0,
        0.02,
        OMNI4_TASKS,
        (Obstacle(OMNI4_UNSAFE), sweeper),
        agent_radius,
        0.1,
        0.05,
        overrides,
    )


def omni4_rigid(agent_radius: float = 0.1, **overrides) -> Scenario:
    """omni4 on pymunk rigid-body robots (``dynamics="rigid"``: force/torque inputs, random
    mass)."""
    return omni4(agent_radius, **{"name": "omni4_rigid", "dynamics": "rigid", **overrides})


def omni4_dynamic_rigid(agent_radius: float = 0.1, **overrides) -> Scenario:
    """omni4_dynamic on pymunk rigid-body robots; the sweeping box is a kinematic body."""
    return omni4_dynamic(
        agent_radius, **{"name": "omni4_dynamic_rigid", "dynamics": "rigid", **overrides}
    )


def drone4(agent_radius: float = 0.05, **overrides) -> Scenario:
    """The paper's four drones crossing over a wall in a 3 x 3 x 15 m arena, t_c = 20 s."""
    return _build(
        "drone4",
        "drone",
        Box((0.0, 0.0, 0.0), (3.0, 3.0, 15.0)),
        20.0,
        0.02,
        DRONE4_TASKS,
        (Obstacle(DRONE4_WALL),),
        agent_radius,
        0.1,
        0.05,
        overrides,
    )


#: Minimum tube width (m) of :func:`random_scenario` tasks.
RANDOM_MIN_WIDTH = 0.1

#: Horizon of :func:`random_scenario` per metre of its longest trip (s per m/s of tube speed).
HORIZON_FACTOR = 2.5


def _random_side(n_agents: int, n_obstacles: int) -> int:
    """Side (m, whole cells) of :func:`random_scenario`'s square arena."""
    return max(3, int(math.ceil(math.sqrt((2 * n_agents + n_obstacles) * 2.0))))


def _trip_horizon(trip: float, dynamics: str) -> float:
    """:func:`random_scenario`'s t_c (s) for a longest per-axis trip of ``trip`` m."""
    speed = float(DYNAMICS[dynamics].tube_limits["speed"])
    floor = 20.0 if DYNAMICS[dynamics].dim == 3 else 10.0
    return float(max(floor, math.ceil(HORIZON_FACTOR * (trip + 1.0) / speed)))


def random_horizon(n_agents: int, n_obstacles: int, dynamics: str = "omni") -> float:
    """A t_c (s) long enough for every :func:`random_scenario` of these counts: the horizon
    its rule gives a trip across the whole arena (side ``L`` m), ``max(T0, HORIZON_FACTOR
    (L + 1) / v)``. A task bank plays all its tasks with this one horizon
    (``random_scenario(..., horizon=random_horizon(...))``), so their episodes, spaces and
    time normalisation agree."""
    if not isinstance(dynamics, str) or dynamics not in DYNAMICS_DIM:
        raise ValueError(f"dynamics must be one of {sorted(DYNAMICS_DIM)}, got {show(dynamics)}")
    n_agents = integer(n_agents, "random_horizon: n_agents", 1)
    n_obstacles = integer(n_obstacles, "random_horizon: n_obstacles", 0)
    return _trip_horizon(float(_random_side(n_agents, n_obstacles)), dynamics)


def random_scenario(
    n_agents: int,
    n_obstacles: int,
    seed: int,
    dynamics: str = "omni",
    agent_radius: float = 0.1,
    **overrides,
) -> Scenario:
    """A seeded random task for scale tests.

    The arena is a grid of 1 m cells, large enough for every start, target and obstacle
    cell; starts and targets are 0.5 m boxes in distinct cells, obstacles boxes in other
    cells keeping ``lane = r + min_width / 2 + 0.01`` m from their cell's edges (0.34-0.68 m
    for r = 0.1; 3-D models: walls 0.8-1.5 m tall in a 4 m tall arena). Same arguments, same
    scenario.

    Feasible by construction, alone: lanes ``2 lane`` wide run along every cell edge, so a
    tube (``2 r + min_width`` wide with the agent) can pass between any two obstacles and
    the arena walls, and every start is joined to every target; the horizon grows with the
    trips, ``t_c = max(T0, HORIZON_FACTOR * (L + 1 m) / v)`` with ``T0`` = 10 s for planar models or
    20 s for 3-D ones, ``L`` the longest per-axis distance (m) between an agent's start and target
    centres, ``v`` the tube speed cap of the dynamics (m/s, ``tube_limits["speed"]``).
    A tube moving at ``v / HORIZON_FACTOR`` on average covers the trip plus a 1 m detour
    round an obstacle cell, so every agent alone has room to reach its target (the drone's
    rest-to-rest degree-5 tubes reach only 0.6 of ``v t_c``); agents share the arena and
    may wait for each other within that slack.
    """
    if not isinstance(dynamics, str) or dynamics not in DYNAMICS_DIM:
        raise ValueError(f"dynamics must be one of {sorted(DYNAMICS_DIM)}, got {show(dynamics)}")
    n_agents = integer(n_agents, "random_scenario: n_agents", 1)
    n_obstacles = integer(n_obstacles, "random_scenario: n_obstacles", 0)
    seed = integer(seed, "random_scenario: seed", 0)
    rng = np.random.default_rng(seed)
    cells_needed = 2 * n_agents + n_obstacles
    side = _random_side(n_agents, n_obstacles)
    cells = rng.permutation(side * side)[:cells_needed]
    coords = np.stack([cells % side, cells // side], axis=1).astype(float)
    drone = DYNAMICS[dynamics].dim == 3  # a 3-D model flies over the boxes
    height = 4.0

    def cell_box(c, size, margin):
        off = rng.uniform(margin, 1.0 - margin - size, size=2)
        lo = c + off
        if drone:
            return Box(tuple(lo) + (0.05,), tuple(lo + size) + (0.05 + size,))
        return Box(tuple(lo), tuple(lo + size))

    tasks = []
    for j in range(n_agents):
        tasks.append(
            (f"a{j}", cell_box(coords[2 * j], 0.5, 0.2), cell_box(coords[2 * j + 1], 0.5, 0.2))
        )
    arena = Box((0.0,) * (3 if drone else 2), (float(side),) * 2 + ((height,) if drone else ()))
    agent_radius = _check_radius(agent_radius, arena)
    # every obstacle keeps `lane` from its cell's edges: lanes 2 * lane wide run along all
    # cell edges, room for a tube (2r + min_width) between any two obstacles and the walls
    lane = agent_radius + RANDOM_MIN_WIDTH / 2 + 0.01
    if 2 * lane >= 1.0:
        raise ValueError(
            f"random_scenario: agent_radius={agent_radius} m leaves no lanes between obstacles "
            f"in 1 m cells (needs 2 r + {RANDOM_MIN_WIDTH} m + 0.02 m < 1 m)"
        )
    obstacles = []
    for k in range(n_obstacles):
        size = rng.uniform(0.5, 1.0) * (1.0 - 2 * lane)
        b = cell_box(coords[2 * n_agents + k], size, lane)
        if drone:  # walls the drones must climb over
            b = Box(b.lo[:2] + (0.0,), b.hi[:2] + (rng.uniform(0.8, 1.5),))
        obstacles.append(Obstacle(b))
    agents = tuple(
        AgentSpec(name, _centre_box(s, arena, agent_radius), _centre_box(g, arena, agent_radius))
        for name, s, g in tasks
    )
    trip = max(float(np.max(np.abs(a.target.center - a.start.center))) for a in agents)
    horizon = _trip_horizon(trip, dynamics)
    base = Scenario(
        name=f"random_{dynamics}_{n_agents}a_{n_obstacles}o_s{seed}",
        dynamics=dynamics,
        arena=arena,
        horizon=float(horizon),
        dt=0.02,
        agents=agents,
        obstacles=tuple(obstacles),
        agent_radius=agent_radius,
        min_width=RANDOM_MIN_WIDTH,
        disturbance=0.05,
    )
    return _replace(base, overrides)


#: Registry of built-in scenario factories: name -> factory(**overrides) -> Scenario.
SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "omni4": omni4,
    "omni4_dynamic": omni4_dynamic,
    "drone4": drone4,
    "omni4_rigid": omni4_rigid,
    "omni4_dynamic_rigid": omni4_dynamic_rigid,
}


def register_scenario(name: str, factory: Callable[..., Scenario]) -> None:
    """Add a scenario factory to :data:`SCENARIOS` (``ValueError`` if the name is taken)."""
    if name in SCENARIOS:
        raise ValueError(f"scenario {name!r} is already registered")
    SCENARIOS[name] = factory


def get_scenario(name: str | Scenario, /, **overrides) -> Scenario:
    """A registered scenario by name, with field overrides (e.g. ``agent_radius=0.0``).

    Built-ins are functions of their parameters, so ``agent_radius`` recomputes the
    centre boxes; any other field is replaced with :func:`dataclasses.replace`.
    A ``Scenario`` passed in is returned with the overrides applied.
    """
    if isinstance(name, Scenario):
        return _replace(name, overrides)
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; registered: {sorted(SCENARIOS)}")
    return SCENARIOS[name](**overrides)
