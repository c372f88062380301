"""MILP tube synthesis with HiGHS, safe for all t in [0, t_c] by construction.

Unknowns are the Bernstein coefficients (on [0, t_c], degree d) of every agent's lower
and upper boundary in every dimension. [0, t_c] is cut into S equal segments plus the
activation times of the unsafe boxes; the coefficients on a segment are a fixed linear
map of the global ones (:func:`stt_env.bernstein.subdivision_matrix`) and bound the
polynomial there (convex hull). So every condition below is linear and every feasible
point is a valid tube set for all t, with no sampling and no Lipschitz estimate:

* start: ``tube(0) = start box`` (every start in the box is covered);
* target: ``tube(t_c)`` inside the target box; after t_c the tube is held at that box
  for the scenario's ``stay_time``, safe because :class:`~stt_env.scenarios.Scenario`
  requires every target to be clear of the unsafe boxes (inflated by r) and of the other
  targets over [t_c, t_c + stay] (``verify()`` checks the held boxes too);
* arena: global coefficients inside the arena shrunk by r;
* width: ``min_width <= upper - lower <= width cap`` (coefficient-wise);
* speed / acceleration: derivative coefficients bounded by :data:`TUBE_LIMITS`, so the
  reference controller can follow the tube with bounded input;
* unsafe box k, agent j, segment s: one binary per face (2n), at least one face holds,
  big-M on ``upper_i + r + m <= box_lo_i(t)`` or ``lower_i >= box_hi_i(t) + r + m``
  (a moving box's position is linear in t, exactly a Bernstein polynomial);
* agents j < k, segment s: one binary per (dimension, order),
  ``upper_j_i + 2r + m <= lower_k_i`` or the reverse.

``m`` is the clearance margin (metres, ``0 <= m <= margin_cap``). Objective ``"margin"``
(the default) maximises ``m - smooth_weight * sum_j L_j + width_weight * sum_j W_j``
where ``L_j`` bounds the derivative coefficients of agent j (an upper bound on its
Lipschitz constant, m/s) and ``W_j`` is its mean width coefficient (m). With the default
weights (1e-3 each) one millimetre of clearance is worth 1 m/s of summed Lipschitz bound
or 1 m of summed mean width, so the solver first buys clearance up to the cap
(robustness to tracking error and disturbance), then spends the remaining freedom on
slow, smooth tubes (low control effort), trading 0.1 m/s of speed for 0.1 m of width
(room for the controller). Objective ``"smooth"`` minimises ``sum_j L_j`` subject to
``m >= margin_floor`` (same width tie-break).

When a template is infeasible (Remark 3.3 of the paper) the degree and the number of
segments are escalated along :data:`DEFAULT_SCHEDULE`; then the conflict is localised
(each agent alone, each pair) and :class:`InfeasibleSpecError` raised. By default agents
are solved by prioritised planning (one at a time, longest trip first, earlier tubes
becoming moving polynomial obstacles, linear in the new agent's coefficients; an agent
that does not fit escalates alone, one that fails at every template moves to the front)
with the joint MILP as fallback. A final LP with every disjunct choice fixed adds the
width reward. Every result is checked by :func:`stt_env.verification.verify` before it is
returned.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from functools import cached_property, lru_cache
from typing import Sequence

import highspy
import numpy as np

from .. import bernstein
from ..dynamics.spec import DYNAMICS
from ..scenarios import Scenario
from ..stl import encoding as stl_encoding
from ..tubes import Tube, TubeSet
from ..verification import verify
from .errors import InfeasibleSpecError, SynthesisTimeout
from .input_bound import inward_speed
from .lazy import Hulls, straight_tube

__all__ = [
    "synthesize_milp",
    "infeasible_alone",
    "MilpSettings",
    "TUBE_LIMITS",
    "DEFAULT_SCHEDULE",
    "OBJECTIVES",
    "STRATEGIES",
]

#: Caps on the tube boundaries' speed (m/s) and acceleration (m/s^2, None = no cap) per
#: dynamics, read from each model's :class:`~stt_env.dynamics.DynamicsSpec`. Omni robots take
#: velocity inputs up to 2 m/s per
#: body axis (a 2 m/s disc in the world frame); a 1 m/s per-axis tube (<= 1.42 m/s
#: diagonally) leaves the rest for correcting disturbances. Drones are double
#: integrators with |u_i| <= 5 m/s^2: slow (1 m/s) and gently accelerating (0.5 m/s^2)
#: tubes keep the funnel controller's accelerations far from saturation, and their
#: tubes start at rest (zero boundary velocity at t = 0: the drones start at rest, and a
#: boundary already moving would leave a drone on it no time to accelerate) and end at rest
#: (zero boundary velocity at t_c, so a drone can *stay* in its target after t_c instead of
#: having to brake out of a tube that arrives moving).
TUBE_LIMITS: dict[str, dict[str, float | bool | None]] = {
    name: dict(spec.tube_limits) for name, spec in DYNAMICS.items()
}

#: (degree, segments) templates tried in order when neither is given.
#: (7, 8) comes before (7, 12): drone tubes at rest at both ends fix two coefficients at
#: each end, and a higher degree, not more segments, is what they need first.
DEFAULT_SCHEDULE: tuple[tuple[int, int], ...] = ((5, 8), (7, 8), (7, 12), (9, 16))

OBJECTIVES = ("margin", "smooth")
STRATEGIES = ("auto", "joint", "prioritised")

#: Agents up to which strategy "auto" solves the joint MILP directly; above it,
#: prioritised planning first (on the built-ins it is 5x faster and within 1% of the
#: joint optimum), with the joint MILP as fallback.
JOINT_MAX_AGENTS = 1

#: Lazy constraint generation: after this many rounds the solve encodes every disjunction.
LAZY_ROUNDS = 30

#: Polish LP, lazily: it starts with the disjunctions the MILP's solution meets with less
#: than this slack (m) beyond its margin.
POLISH_SLACK = 0.25

#: HiGHS options set on every solve besides those of :class:`MilpSettings` (part of the
#: cache's settings key). The feasibility-jump heuristic runs before the root LP of every
#: MIP; the per-agent MILPs here are solved at the root node anyway, and on 4-agent random
#: tasks it took about a quarter of the synthesis time while finding nothing the root did not.
HIGHS_OPTIONS: dict[str, bool | int | float | str] = {"mip_heuristic_run_feasibility_jump": False}

#: Safety buffer (metres) added to every inequality so that HiGHS's feasibility
#: tolerances (1e-7 primal, 1e-7 integrality times big-M <= 1e-5) cannot make a returned
#: solution violate a condition.
BUFFER = 1e-5


@dataclass(frozen=True)
class MilpSettings:
    """Settings of the MILP backend (SI units); recorded in the certificate.

    Attributes
    ----------
    objective : {"margin", "smooth"}
        See the module docstring.
    margin_cap : float
        Largest clearance margin sought (m).
    margin_floor : float
        Smallest margin accepted by objective "smooth" (m).
    smooth_weight : float
        Weight of the summed Lipschitz bounds (per m/s) against the margin (m).
    width_weight : float
        Weight of each agent's mean tube width (per m) against the margin (m): among
        equally smooth tubes, prefer wide ones (more room for the controller).
    speed_limit, accel_limit : float or None
        Caps on boundary speed (m/s) and acceleration (m/s^2); None takes
        :data:`TUBE_LIMITS` of the scenario's dynamics (accel None there = no cap).
    width_cap : float or None
        Largest tube width (m) in every dimension; None: the larger of the start and
        target box sizes in that dimension (keeps the controller's funnel tight).
    rest_start : bool or None
        Zero boundary velocity at t = 0; None takes :data:`TUBE_LIMITS`.
    rest_end : bool or None
        Zero boundary velocity at t = t_c; None takes :data:`TUBE_LIMITS`.
    strategy : {"auto", "joint", "prioritised"}
        "auto": prioritised planning with the joint MILP as fallback (joint directly
        for at most :data:`JOINT_MAX_AGENTS` agents).
    mip_rel_gap : float
        HiGHS relative optimality gap of each MILP. The polish LP afterwards re-optimises
        smoothness and width with the disjunct choices fixed, so 1 % costs little: on a
        16-agent task it halved the time for a 5 % higher mean Lipschitz constant.
    max_nodes : int or None
        Branch-and-bound node limit per MILP (deterministic, unlike a time limit): the
        best solution found by then is used (status "feasible"); None = no limit.
    seed : int
        HiGHS random seed (the solve is single-threaded and deterministic).
    lazy : bool
        Lazy constraint generation (:mod:`stt_env.synthesis.lazy`): each solve starts with
        the disjunctions a straight tube breaks and adds only those its solution breaks,
        re-solving until none is; False encodes every disjunction up front.
    corridor : float or None
        Prioritised planning tries each template first with the agent's tube kept inside
        the box round its start and target grown by ``corridor`` (m), then without; None:
        never (the corridor shrinks big-M and drops the boxes and tubes far from the trip).
    input_bound : bool
        Certify that the STT law can follow the tubes inside the action bounds under the
        disturbance bound (:mod:`stt_env.synthesis.input_bound`: every boundary moves inward
        slower than ``v_in``; first-order models only); recorded in the certificate.
    heading_error : float
        The heading error (rad, < pi/4) the input bound assumes (the controller's
        ``theta_max`` must not exceed it).
    """

    objective: str = "margin"
    margin_cap: float = 0.05
    margin_floor: float = 0.01
    smooth_weight: float = 1e-3
    width_weight: float = 1e-3
    speed_limit: float | None = None
    accel_limit: float | None = None
    width_cap: float | None = None
    rest_start: bool | None = None
    rest_end: bool | None = None
    strategy: str = "auto"
    mip_rel_gap: float = 1e-2
    max_nodes: int | None = 2000
    seed: int = 0
    lazy: bool = True
    corridor: float | None = 1.0
    input_bound: bool = False
    heading_error: float = math.pi / 12

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {self.objective!r}")
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {list(STRATEGIES)}, got {self.strategy!r}")
        for name in ("margin_cap", "margin_floor", "smooth_weight", "width_weight", "mip_rel_gap"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not isinstance(self.input_bound, bool):
            raise ValueError(f"input_bound must be True or False, got {self.input_bound!r}")
        if self.margin_floor > self.margin_cap:
            raise ValueError(
                f"margin_floor={self.margin_floor} exceeds margin_cap={self.margin_cap}"
            )
        if self.max_nodes is not None and (
            isinstance(self.max_nodes, bool)
            or not isinstance(self.max_nodes, int)
            or self.max_nodes < 1
        ):
            raise ValueError(f"max_nodes must be None or an integer >= 1, got {self.max_nodes!r}")
        for name in ("rest_start", "rest_end"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, bool):
                raise ValueError(f"{name} must be None, True or False, got {v!r}")
        for name in ("speed_limit", "accel_limit", "width_cap", "corridor"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be None or a finite number > 0, got {v!r}")


# -- HiGHS plumbing --------------------------------------------------------------------------
def _new_highs():
    """A ``highspy.Highs`` without the banner its first construction prints on stdout."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        return highspy.Highs()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    try:
        return highspy.Highs()
    finally:
        try:
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):
            pass
        os.dup2(saved, 1)
        os.close(saved)


@lru_cache(maxsize=1)
def _highs_version() -> str:
    return _new_highs().version()


def _full(v, n: int) -> np.ndarray:
    """``v`` (a number or an array of ``n`` numbers) as a new float array of shape (n,)."""
    a = np.asarray(v, dtype=float)
    if a.size == 1:
        return np.full(n, float(a.reshape(-1)[0]))
    return a.reshape(n).copy()


class _Model:
    """Columns and rows of a MILP, collected as numpy blocks and handed to HiGHS."""

    def __init__(self) -> None:
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.cost: list[np.ndarray] = []
        self.integer: list[np.ndarray] = []
        self.n_cols = 0
        self.rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.n_rows = 0

    def add_vars(self, lb, ub, cost=0.0, integer: bool = False) -> np.ndarray:
        lb = np.asarray(lb, dtype=float).ravel()
        n = lb.size
        self.lb.append(lb)
        self.ub.append(_full(ub, n))
        self.cost.append(_full(cost, n))
        self.integer.append(np.full(n, integer))
        idx = np.arange(self.n_cols, self.n_cols + n)
        self.n_cols += n
        return idx

    def add_rows(self, idx, val, lo, hi) -> None:
        """Rows ``lo <= sum_k val[r, k] x[idx[r, k]] <= hi``; ``idx``, ``val`` shape (R, K)."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.ndim == 1:
            idx = idx[None, :]
        val = np.asarray(val, dtype=float)
        if val.shape != idx.shape:
            val = np.broadcast_to(val, idx.shape)
        R = idx.shape[0]
        self.rows.append((idx, val.copy(), _full(lo, R), _full(hi, R)))
        self.n_rows += R

    @property
    def n_integer(self) -> int:
        return int(sum(int(i.sum()) for i in self.integer))

    def solve(self, settings: MilpSettings, time_limit: float | None, progress: bool):
        """Maximise ``cost @ x``; returns (status, x or None, HiGHS time in s)."""
        import scipy.sparse as sp  # heavy (0.2 s): only when a MILP is solved

        h = _new_highs()
        h.setOptionValue("output_flag", bool(progress))
        h.setOptionValue("log_to_console", bool(progress))
        h.setOptionValue("threads", 1)
        h.setOptionValue("random_seed", int(settings.seed))
        h.setOptionValue("mip_rel_gap", float(settings.mip_rel_gap))
        h.setOptionValue("mip_feasibility_tolerance", 1e-7)
        for name, value in HIGHS_OPTIONS.items():
            h.setOptionValue(name, value)
        if settings.max_nodes is not None:
            h.setOptionValue("mip_max_nodes", int(settings.max_nodes))
        if time_limit is not None:
            h.setOptionValue("time_limit", max(float(time_limit), 1e-3))
        lp = highspy.HighsLp()
        lp.num_col_ = self.n_cols
        lp.num_row_ = self.n_rows
        lp.col_cost_ = np.concatenate(self.cost)
        lp.col_lower_ = np.concatenate(self.lb)
        lp.col_upper_ = np.concatenate(self.ub)
        if self.rows:
            offsets = np.cumsum([0] + [i.shape[0] for i, *_ in self.rows[:-1]])
            r_ids = np.concatenate(
                [
                    off + np.repeat(np.arange(i.shape[0]), i.shape[1])
                    for off, (i, *_) in zip(offsets, self.rows)
                ]
            )
            cols = np.concatenate([i.ravel() for i, *_ in self.rows])
            vals = np.concatenate([v.ravel() for _, v, *_ in self.rows])
            A = sp.csr_matrix((vals, (r_ids, cols)), shape=(self.n_rows, self.n_cols))
            A.sum_duplicates()
            A.eliminate_zeros()
            lp.row_lower_ = np.concatenate([lo for *_, lo, _ in self.rows])
            lp.row_upper_ = np.concatenate([hi for *_, hi in self.rows])
            lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
            lp.a_matrix_.start_ = A.indptr.astype(np.int32)
            lp.a_matrix_.index_ = A.indices.astype(np.int32)
            lp.a_matrix_.value_ = A.data
        integer = np.concatenate(self.integer)
        if integer.any():
            lp.integrality_ = [
                highspy.HighsVarType.kInteger if b else highspy.HighsVarType.kContinuous
                for b in integer
            ]
        lp.sense_ = highspy.ObjSense.kMaximize
        h.passModel(lp)
        t0 = time.perf_counter()
        h.run()
        status = h.getModelStatus()
        info = h.getInfo()
        has_x = info.primal_solution_status == 2
        x = np.array(h.getSolution().col_value) if has_x else None
        M = highspy.HighsModelStatus
        if status == M.kOptimal:
            kind = "optimal"
        elif status in (M.kInfeasible, M.kUnboundedOrInfeasible):
            kind = "infeasible"
        elif status in (M.kIterationLimit, M.kSolutionLimit) and x is not None:
            kind = "feasible"  # node limit: the incumbent is a valid (suboptimal) solution
        elif status in (M.kIterationLimit, M.kSolutionLimit):
            kind = "node limit"  # no solution within max_nodes: treated like infeasible, escalate
        elif status in (M.kTimeLimit, M.kInterrupt):
            kind = "timeout"
        else:
            kind = h.modelStatusToString(status)
        return kind, x, time.perf_counter() - t0


# -- the encoding -------------------------------------------------------------------------
class _Conflict(Exception):
    """A condition that no coefficient choice can meet (found while building)."""


class _OutOfTime(Exception):
    """The time limit ran out while a model was being built."""


@dataclass
class _Problem:
    """Shared data of one template: scenario, degree, segments, limits."""

    scenario: Scenario
    degree: int
    segments: list[tuple[float, float]]
    settings: MilpSettings
    speed: float
    accel: float | None
    rest_start: bool
    rest_end: bool
    corridor: float | None = None  # metres round start and target boxes each tube keeps to
    inward: float | None = None  # input bound: largest inward boundary speed (m/s), None = off

    @classmethod
    def build(
        cls, scenario: Scenario, degree: int, n_segments: int, settings: MilpSettings
    ) -> "_Problem":
        T = scenario.horizon
        cuts = set(np.linspace(0.0, T, n_segments + 1).tolist())
        for ob in scenario.obstacles:
            win = ob.window(T)
            if win is not None:
                cuts.update(w for w in win if 0.0 < w < T)
        for agent in scenario.agents:  # STL clause windows and witness candidates
            cuts.update(stl_encoding.cut_times(agent.spec, T))
        cuts = sorted(cuts)
        merged = [cuts[0]]
        for c in cuts[1:]:
            if c - merged[-1] > 1e-9 * T:
                merged.append(c)
        merged[-1] = T
        limits = TUBE_LIMITS[scenario.dynamics]
        speed = settings.speed_limit if settings.speed_limit is not None else limits["speed"]
        accel = settings.accel_limit if settings.accel_limit is not None else limits["accel"]
        rest = settings.rest_start if settings.rest_start is not None else limits["rest_start"]
        rest_end = settings.rest_end if settings.rest_end is not None else limits["rest_end"]
        inward = (
            inward_speed(scenario, settings.heading_error)["v_in"] if settings.input_bound else None
        )
        return cls(
            scenario,
            degree,
            list(zip(merged[:-1], merged[1:])),
            settings,
            float(speed),
            accel,
            bool(rest),
            bool(rest_end),
            inward=inward,
        )

    def seg_matrix(self, s: int) -> np.ndarray:
        return self.mats[s]

    @cached_property
    def hulls(self) -> Hulls:
        """Per-segment boxes for lazy constraint generation (:mod:`stt_env.synthesis.lazy`)."""
        return Hulls(self.scenario, self.segments)

    @cached_property
    def mats(self) -> list[np.ndarray]:
        """Subdivision matrices of every segment at the template's degree."""
        return self.hulls.mats(self.degree)

    def width_cap(self, j: int) -> np.ndarray:
        spec = self.scenario.agents[j]
        if self.settings.width_cap is not None:
            cap = np.full(self.scenario.dim, self.settings.width_cap)
        else:
            cap = np.maximum(spec.start.size, spec.target.size)
        return np.maximum(cap, np.maximum(spec.start.size, self.scenario.min_width + 2 * BUFFER))


class _Encoder:
    """Builds the MILP for a set of free agents, with other agents' tubes held fixed."""

    def __init__(
        self,
        prob: _Problem,
        free: Sequence[int],
        fixed: dict[int, Tube],
        reserved: Sequence[int] = (),
        reference: tuple[dict[int, Tube], float] | None = None,
        active: set | None = None,
        clock: "_Clock | None" = None,
    ):
        """``reference = (tubes, margin)``: polish mode. Every disjunction keeps only the
        face the reference solution meets with most slack (no binaries: an LP), the margin
        may not drop below the reference's, and the objective gains the width reward.
        ``active``: encode only these disjunctions (:data:`stt_env.synthesis.lazy.Key` s;
        None = all of them), the rest left to lazy constraint generation."""
        self.p = prob
        self.active = active
        self.clock = clock
        self.reference = reference
        self.sc = prob.scenario
        self.free = list(free)
        self.fixed = fixed
        self.reserved = list(reserved)
        self.model = _Model()
        d = prob.degree
        cap = prob.settings.margin_cap
        smooth = prob.settings.objective == "smooth"
        m_lo = prob.settings.margin_floor if smooth else 0.0
        if reference is not None:
            m_lo = min(max(m_lo, reference[1] - 1e-9), cap)
        self.m = int(self.model.add_vars([m_lo], [cap], cost=0.0 if smooth else 1.0)[0])
        self.m_lo, self.m_hi = m_lo, cap
        self.var: dict[int, np.ndarray] = {}  # agent -> (2, n, d+1) column indices
        self.lb: dict[int, np.ndarray] = {}
        self.ub: dict[int, np.ndarray] = {}
        self.lip: dict[int, int] = {}
        for j in self.free:
            self._agent(j, smooth)
        self.xref = None
        if reference is not None:
            self.xref = np.zeros(self.model.n_cols)
            self.xref[self.m] = reference[1]
            for j in self.free:
                t = reference[0][j]
                self.xref[self.var[j]] = np.stack(
                    [bernstein.elevate(t.lower, d), bernstein.elevate(t.upper, d)]
                )
        self.mats = prob.mats
        for j in self.free:
            self._obstacles(j)
            stl_encoding.encode_agent(self, j, _Conflict)
        for a, j in enumerate(self.free):
            for k in self.free[a + 1 :]:
                self._pair(j, k)
            for k, tube in self.fixed.items():
                self._pair_fixed(j, k, tube)
            for k in self.reserved:
                self._reserve(j, k)

    # -- per agent: bounds, start/target, speed, width -----------------------------------
    def _agent(self, j: int, smooth: bool) -> None:
        sc, p, mdl = self.sc, self.p, self.model
        d, n, T, r = p.degree, sc.dim, sc.horizon, sc.agent_radius
        spec = sc.agents[j]
        wmin = sc.min_width + BUFFER
        a_lo, a_hi = sc.arena.lo_array + r + BUFFER, sc.arena.hi_array - r - BUFFER
        S_lo, S_hi = spec.start.lo_array, spec.start.hi_array
        if p.corridor is not None:  # the box round start and target grown by the corridor
            a_lo = np.maximum(a_lo, np.minimum(S_lo, spec.target.lo_array) - p.corridor)
            a_hi = np.minimum(a_hi, np.maximum(S_hi, spec.target.hi_array) + p.corridor)
        G_lo, G_hi = spec.target.lo_array + BUFFER, spec.target.hi_array - BUFFER
        delta = p.speed * T / max(d, 1)  # largest change between consecutive coefficients
        k = np.arange(d + 1)
        lb = np.empty((2, n, d + 1))
        ub = np.empty((2, n, d + 1))
        for side, (s0, glo, ghi) in enumerate(
            ((S_lo, G_lo, G_hi - wmin), (S_hi, G_lo + wmin, G_hi))
        ):
            base_lo = a_lo + (wmin if side else 0.0)
            base_hi = a_hi - (0.0 if side else wmin)
            lb[side] = np.maximum.reduce(
                [
                    np.broadcast_to(base_lo[:, None], (n, d + 1)),
                    s0[:, None] - k * delta,
                    glo[:, None] - (d - k) * delta,
                ]
            )
            ub[side] = np.minimum.reduce(
                [
                    np.broadcast_to(base_hi[:, None], (n, d + 1)),
                    s0[:, None] + k * delta,
                    ghi[:, None] + (d - k) * delta,
                ]
            )
            lb[side, :, 0] = ub[side, :, 0] = s0
            if p.rest_start and d >= 1:
                lb[side, :, 1] = ub[side, :, 1] = s0
        # a target (about) exactly min_width wide leaves no room for the buffers: end on it exactly
        tight = spec.target.size < sc.min_width + 4 * BUFFER
        lb[0, tight, d] = ub[0, tight, d] = spec.target.lo_array[tight]
        lb[1, tight, d] = ub[1, tight, d] = spec.target.hi_array[tight]
        if np.any(lb > ub + 1e-12):
            side, i, kk = (int(v[0]) for v in np.nonzero(lb > ub + 1e-12))
            raise _Conflict(
                f"agent {spec.name!r} cannot go from its start {spec.start} to its target "
                f"{spec.target} "
                f"inside the arena within t_c={T} s at the tube speed cap {p.speed} m/s (dimension "
                f"{i})"
            )
        ub = np.maximum(ub, lb)
        # width reward (polish LP only): width_weight per metre of mean width coefficient
        wc = p.settings.width_weight / (n * (d + 1)) if self.reference is not None else 0.0
        cost = np.concatenate([np.full(n * (d + 1), -wc), np.full(n * (d + 1), wc)])
        idx = mdl.add_vars(lb.ravel(), ub.ravel(), cost=cost).reshape(2, n, d + 1)
        if p.rest_end and d >= 2:  # zero end velocity: the last two coefficients coincide
            mdl.add_rows(
                np.stack([idx[..., d].ravel(), idx[..., d - 1].ravel()], 1), [1.0, -1.0], 0.0, 0.0
            )
        self.var[j], self.lb[j], self.ub[j] = idx, lb, ub
        lip = int(
            mdl.add_vars([0.0], [p.speed], cost=-1.0 if smooth else -p.settings.smooth_weight)[0]
        )
        self.lip[j] = lip
        if d >= 1:
            c = d / T
            a = idx[..., :-1].reshape(-1)
            b = idx[..., 1:].reshape(-1)
            L = np.full(a.size, lip)
            mdl.add_rows(np.stack([b, a, L], 1), [c, -c, -1.0], -np.inf, 0.0)
            mdl.add_rows(np.stack([b, a, L], 1), [-c, c, -1.0], -np.inf, 0.0)
            if (
                p.inward is not None
            ):  # input bound: lower boundaries rise, upper ones fall, slower than v_in
                lo_a, lo_b = idx[0, :, :-1].reshape(-1), idx[0, :, 1:].reshape(-1)
                mdl.add_rows(np.stack([lo_b, lo_a], 1), [c, -c], -np.inf, p.inward - BUFFER)
                up_a, up_b = idx[1, :, :-1].reshape(-1), idx[1, :, 1:].reshape(-1)
                mdl.add_rows(np.stack([up_b, up_a], 1), [c, -c], -p.inward + BUFFER, np.inf)
        if d >= 2 and p.accel is not None:
            c = d * (d - 1) / T**2
            mdl.add_rows(
                np.stack([idx[..., 2:].ravel(), idx[..., 1:-1].ravel(), idx[..., :-2].ravel()], 1),
                [c, -2 * c, c],
                -p.accel,
                p.accel,
            )
        cap = p.width_cap(j)
        free = np.ones(
            (n, d + 1), dtype=bool
        )  # coefficients fixed to the start/target box are exempt
        free[:, 0] = False
        if p.rest_start and d >= 1:
            free[:, 1] = False
        free[tight, d] = False
        lo_i, hi_i = idx[0][free], idx[1][free]
        if lo_i.size:
            mdl.add_rows(
                np.stack([hi_i, lo_i], 1),
                [1.0, -1.0],
                wmin,
                np.broadcast_to(cap[:, None], free.shape)[free],
            )

    # -- disjunctions -----------------------------------------------------------------------
    def _wanted(self, kind: str, j: int, k: int, s: int) -> bool:
        return self.active is None or (kind, j, k, s) in self.active

    def _seg_range(self, j: int, side: int, i: int, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return S @ self.lb[j][side, i], S @ self.ub[j][side, i]

    def _disjunction(self, faces: list[tuple], what: str) -> None:
        """At least one face holds. A face ``(idx (Q,K), val (Q,K), lo (Q,), hi (Q,), rhs (Q,))``
        means ``expr_q + m <= rhs_q`` for every q, with ``expr_q`` known to lie in [lo_q, hi_q];
        all faces of one disjunction have the same Q and K."""
        if self.clock is not None and self.clock.expired():
            raise _OutOfTime
        # every face of a disjunction has the same shape: test them all at once
        idx = np.stack([f[0] for f in faces])  # (F, Q, K)
        val = np.stack([f[1] for f in faces])
        lo, hi, rhs = (np.stack([f[k] for f in faces]) for k in (2, 3, 4))  # (F, Q)
        # rows whose expression is a constant (start boxes) are exact: no solver-tolerance buffer
        rhs = np.where(hi - lo <= 1e-15, rhs + BUFFER, rhs)
        if np.any(np.all(hi + self.m_hi <= rhs, axis=1)):
            return  # always satisfied
        live = ~np.any(lo + self.m_lo > rhs + 1e-12, axis=1)  # else never satisfiable
        if not live.any():
            raise _Conflict(what)
        idx, val, hi, rhs = idx[live], val[live], hi[live], rhs[live]
        if self.xref is not None:  # polish: the face the reference meets with most slack
            excess = np.max(np.sum(val * self.xref[idx], axis=2) + self.xref[self.m] - rhs, axis=1)
            f = int(np.argmin(excess))
            idx, val, hi, rhs = idx[f : f + 1], val[f : f + 1], hi[f : f + 1], rhs[f : f + 1]
        F, Q, K = idx.shape
        ones = np.ones((F, Q, 1))
        m_col = np.full((F, Q, 1), self.m)
        mdl = self.model
        if F == 1:
            mdl.add_rows(
                np.concatenate([idx, m_col], axis=2)[0],
                np.concatenate([val, ones], axis=2)[0],
                -np.inf,
                rhs[0],
            )
            return
        z = mdl.add_vars(np.zeros(F), np.ones(F), integer=True)
        mdl.add_rows(z[None, :], np.ones((1, F)), 1.0, np.inf)
        big = np.maximum(hi + self.m_hi - rhs, 0.0)
        z_col = np.broadcast_to(z[:, None, None], (F, Q, 1))
        mdl.add_rows(
            np.concatenate([idx, m_col, z_col], axis=2).reshape(F * Q, K + 2),
            np.concatenate([val, ones, big[..., None]], axis=2).reshape(F * Q, K + 2),
            -np.inf,
            (rhs + big).reshape(-1),
        )

    def _agent_faces(
        self, j: int, S: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray, clear: float
    ):
        """Faces 'agent j's tube is ``clear`` away from the box with coefficient rows
        ``box_lo``/``box_hi`` (n, d+1) on the segment', per dimension and side."""
        faces = []
        idx = self.var[j]
        for i in range(self.sc.dim):
            lo_u, hi_u = self._seg_range(j, 1, i, S)
            cols = np.broadcast_to(idx[1, i], S.shape)
            faces.append((cols, S, lo_u, hi_u, box_lo[i] - clear - BUFFER))  # upper below the box
            lo_l, hi_l = self._seg_range(j, 0, i, S)
            cols = np.broadcast_to(idx[0, i], S.shape)
            faces.append((cols, -S, -hi_l, -lo_l, -(box_hi[i] + clear + BUFFER)))  # lower above it
        return faces

    def _obstacles(self, j: int) -> None:
        sc, T, d = self.sc, self.sc.horizon, self.p.degree
        r = sc.agent_radius
        for k, ob in enumerate(sc.obstacles):
            win = ob.window(T)
            if win is None or win[1] - win[0] <= 0.0:
                continue  # an instant at 0 or t_c: covered by the start/target boxes
            vel = np.asarray(ob.velocity)
            for s, (a, b) in enumerate(self.p.segments):
                if b <= win[0] or a >= win[1] or not self._wanted("ob", j, k, s):
                    continue
                S = self.mats[s]
                lo = bernstein.linear(ob.box.lo_array + vel * a, vel * (b - a), d)
                hi = bernstein.linear(ob.box.hi_array + vel * a, vel * (b - a), d)
                self._disjunction(
                    self._agent_faces(j, S, lo, hi, r),
                    f"agent {sc.agents[j].name!r} cannot avoid unsafe box {k} during t in "
                    f"[{a:.4g}, {b:.4g}] s",
                )

    def _pair(self, j: int, k: int) -> None:
        sc = self.sc
        two_r = 2 * sc.agent_radius
        vj, vk = self.var[j], self.var[k]
        for s in range(len(self.p.segments)):
            if not self._wanted("pair", min(j, k), max(j, k), s):
                continue
            S = self.mats[s]
            faces = []
            for i in range(sc.dim):
                for a, b, va, vb in ((j, k, vj, vk), (k, j, vk, vj)):
                    # upper_a + 2r + m <= lower_b
                    lo_u, hi_u = self._seg_range(a, 1, i, S)
                    lo_l, hi_l = self._seg_range(b, 0, i, S)
                    cols = np.hstack(
                        [np.broadcast_to(va[1, i], S.shape), np.broadcast_to(vb[0, i], S.shape)]
                    )
                    faces.append(
                        (
                            cols,
                            np.hstack([S, -S]),
                            lo_u - hi_l,
                            hi_u - lo_l,
                            np.full(S.shape[0], -two_r - BUFFER),
                        )
                    )
            a0, b0 = self.p.segments[s]
            self._disjunction(
                faces,
                f"agents {sc.agents[j].name!r} and {sc.agents[k].name!r} cannot keep 2r apart "
                f"during t in [{a0:.4g}, {b0:.4g}] s",
            )

    def _pair_fixed(self, j: int, k: int, tube: Tube) -> None:
        d, T = self.p.degree, self.sc.horizon
        D = max(d, tube.degree)  # a fixed tube of higher degree: compare at degree D
        lo_k = bernstein.elevate(tube.lower, D)
        hi_k = bernstein.elevate(tube.upper, D)
        E = bernstein.elevate(np.eye(d + 1), D).T  # (D+1, d+1): degree-d coefficients -> degree D
        for s, (a, b) in enumerate(self.p.segments):
            if not self._wanted("fix", j, k, s):
                continue
            S_D = (
                self.mats[s] if D == d else bernstein.subdivision_matrix(D, a / T, min(b / T, 1.0))
            )
            S = (
                S_D @ E
            )  # nonnegative, rows sum to 1: still a convex-hull map of agent j's coefficients
            self._disjunction(
                self._agent_faces(j, S, lo_k @ S_D.T, hi_k @ S_D.T, 2 * self.sc.agent_radius),
                f"agent {self.sc.agents[j].name!r} cannot keep 2r from the fixed tube of "
                f"{self.sc.agents[k].name!r} during t in [{a:.4g}, {b:.4g}] s",
            )

    def _reserve(self, j: int, k: int) -> None:
        """Prioritised planning: keep off agent k's start box in the first segment and its
        target box in the last one (k is planned later and must be there then)."""
        d = self.p.degree
        spec = self.sc.agents[k]
        for s, box in ((0, spec.start), (len(self.p.segments) - 1, spec.target)):
            if not self._wanted("res", j, k, s):
                continue
            S = self.mats[s]
            lo = np.repeat(box.lo_array[:, None], d + 1, 1)
            hi = np.repeat(box.hi_array[:, None], d + 1, 1)
            self._disjunction(
                self._agent_faces(j, S, lo, hi, 2 * self.sc.agent_radius),
                f"agent {self.sc.agents[j].name!r} cannot stay off the "
                f"{'start' if s == 0 else 'target'} box of {spec.name!r}",
            )

    def tubes(self, x: np.ndarray) -> dict[int, Tube]:
        out = {}
        for j in self.free:
            c = x[self.var[j]]
            c[:, :, 0] = self.lb[j][:, :, 0]  # the fixed start columns, exactly
            out[j] = Tube(c[0], c[1], self.sc.horizon)
        return out

    def margin(self, x: np.ndarray) -> float:
        return float(x[self.m])

    def lipschitz_bounds(self, x: np.ndarray) -> dict[int, float]:
        return {j: float(x[v]) for j, v in self.lip.items()}


# -- solve strategies ---------------------------------------------------------------------
@dataclass
class _Attempt:
    status: str  # optimal | infeasible | timeout | conflict | unverified | <HiGHS status>
    tubes: dict[int, Tube] | None = None
    margin: float = 0.0
    lip_bounds: dict[int, float] | None = None
    reason: str = ""
    binaries: int = 0
    rows: int = 0
    polished: bool = False
    templates: dict[str, list[int]] | None = None
    stopped_at: _Problem | None = (
        None  # prioritised, no tube set: the template the last agent stopped at
    )
    rounds: int = 1  # lazy constraint generation: solves until no disjunction was broken
    corridors: dict[str, float] | None = None  # prioritised: agents solved inside a corridor (m)


class _Clock:
    def __init__(self, time_limit: float | None) -> None:
        self.start = time.perf_counter()
        self.deadline = None if time_limit is None else self.start + float(time_limit)

    def remaining(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.perf_counter()

    def expired(self) -> bool:
        rem = self.remaining()
        return rem is not None and rem <= 0.0

    def elapsed(self) -> float:
        return time.perf_counter() - self.start


def _seed(prob: _Problem, free, fixed: dict[int, Tube], reserved) -> set:
    """The disjunctions that straight start-to-target tubes break: a first active set."""
    straight = {j: straight_tube(prob.scenario, j) for j in free}
    return prob.hulls.broken(straight, prob.settings.margin_cap, fixed, reserved)


def _solve(
    prob: _Problem,
    free,
    fixed,
    clock: _Clock,
    progress: bool,
    reserved=(),
    reference: tuple[dict[int, Tube], float] | None = None,
) -> _Attempt:
    """Solve for the ``free`` agents with lazy constraint generation (``settings.lazy``):
    encode the disjunctions a straight tube breaks, solve, add every disjunction the
    solution breaks (:meth:`Hulls.broken`), re-solve, until none is broken."""
    free = list(free)
    lazy = prob.settings.lazy
    if not lazy:
        active = None
    elif reference is None:
        active = _seed(prob, free, fixed, reserved)
    else:  # polish: what the reference meets with under POLISH_SLACK to spare
        active = prob.hulls.broken(reference[0], reference[1] + POLISH_SLACK, fixed, reserved)
    binaries = rows = 0
    for rnd in range(1, LAZY_ROUNDS + 1):
        if clock.expired():
            return _Attempt(
                "timeout",
                reason="time limit reached before the solve",
                binaries=binaries,
                rows=rows,
            )
        try:
            enc = _Encoder(
                prob,
                free,
                fixed,
                reserved,
                reference=reference,
                active=active if rnd < LAZY_ROUNDS else None,
                clock=clock,
            )
        except _Conflict as exc:
            return _Attempt("conflict", reason=str(exc), binaries=binaries, rows=rows)
        except _OutOfTime:
            return _Attempt(
                "timeout",
                reason="time limit reached while building the model",
                binaries=binaries,
                rows=rows,
            )
        status, x, _ = enc.model.solve(prob.settings, clock.remaining(), progress)
        binaries, rows = binaries + enc.model.n_integer, rows + enc.model.n_rows
        att = _Attempt(status, binaries=binaries, rows=rows, rounds=rnd)
        if x is None or status not in ("optimal", "feasible", "timeout"):
            return att
        att.tubes, att.margin, att.lip_bounds = enc.tubes(x), enc.margin(x), enc.lipschitz_bounds(x)
        if enc.active is None or status == "timeout":
            return att
        broken = prob.hulls.broken(att.tubes, att.margin, fixed, reserved, skip=active)
        if not broken:
            return att
        active |= broken
    return att


def _joint(prob: _Problem, clock: _Clock, progress: bool) -> _Attempt:
    return _solve(prob, range(len(prob.scenario.agents)), {}, clock, progress)


def _polish(prob: _Problem, att: _Attempt, clock: _Clock) -> _Attempt:
    """The LP over all agents with ``att``'s disjunct choices fixed and the width reward on."""
    if prob.settings.width_weight == 0.0 or att.tubes is None or clock.expired():
        return att
    lp = _solve(
        prob, range(len(prob.scenario.agents)), {}, clock, False, reference=(att.tubes, att.margin)
    )
    if lp.status != "optimal" or lp.tubes is None:
        return att
    return _Attempt(
        att.status,
        lp.tubes,
        lp.margin,
        lp.lip_bounds,
        binaries=att.binaries,
        rows=att.rows,
        polished=True,
        templates=att.templates,
        rounds=att.rounds,
        corridors=att.corridors,
    )


def _travel(spec) -> float:
    return float(np.linalg.norm(spec.target.center - spec.start.center))


def _prioritised(
    probs: Sequence[_Problem], clock: _Clock, progress: bool, restarts: int = 3
) -> _Attempt:
    """Agents one at a time (longest travel first), each escalating through the templates
    ``probs`` until it fits among the tubes already fixed; a failing agent moves to the front."""
    sc = probs[0].scenario
    order = sorted(range(len(sc.agents)), key=lambda j: (-_travel(sc.agents[j]), j))
    last = _Attempt("infeasible")
    for attempt in range(restarts + 1):
        fixed: dict[int, Tube] = {}
        margin, lips, binaries, rows, templates, status = math.inf, {}, 0, 0, {}, "optimal"
        corridors: dict[str, float] = {}
        failed = None
        for pos, j in enumerate(order):
            for prob in probs:
                att = _solve(prob, [j], fixed, clock, False, reserved=order[pos + 1 :])
                binaries, rows = binaries + att.binaries, rows + att.rows
                if progress:
                    best = min(margin, att.margin) if att.tubes else margin
                    print(
                        f"milp:   agent {sc.agents[j].name!r} ({pos + 1}/{len(order)} agents, "
                        f"order {attempt + 1}), degree {prob.degree}, {len(prob.segments)} segments"
                        + (f", corridor {prob.corridor:g} m" if prob.corridor is not None else "")
                        + f": {att.status} after {att.rounds} lazy round(s), {att.binaries} "
                        "binaries"
                        + (f", margin {att.margin:.4g} m" if att.tubes else "")
                        + (f", best margin so far {best:.4g} m" if math.isfinite(best) else "")
                        + f", {clock.elapsed():.1f} s",
                        flush=True,
                    )
                if att.status in ("optimal", "feasible", "timeout"):
                    break
            if att.status not in ("optimal", "feasible") or att.tubes is None:
                att.stopped_at = prob
                if att.status == "timeout":
                    return att
                failed, last = pos, att
                break
            fixed[j] = att.tubes[j]
            if att.status == "feasible":
                status = "feasible"
            templates[sc.agents[j].name] = [prob.degree, len(prob.segments)]
            if prob.corridor is not None:
                corridors[sc.agents[j].name] = prob.corridor
            margin = min(margin, att.margin)
            lips.update(att.lip_bounds or {})
        if failed is None:
            return _Attempt(
                status,
                fixed,
                margin,
                lips,
                binaries=binaries,
                rows=rows,
                templates=templates,
                corridors=corridors,
            )
        if failed == 0:
            break
        if progress:
            print(
                f"milp: prioritised planning: agent {sc.agents[order[failed]].name!r} failed "
                f"({last.status}); moving it to the front",
                flush=True,
            )
        order = [order[failed]] + order[:failed] + order[failed + 1 :]
    return last


# -- diagnosis ------------------------------------------------------------------------------
def infeasible_alone(
    scenario: Scenario, time_limit: float | None = None, **options
) -> dict[str, str]:
    """The agents that have no tube even alone, each with the reason; {} if every agent alone
    has one (a necessary condition of feasibility, cheap: one small MILP per agent and
    template, escalating along :data:`DEFAULT_SCHEDULE`).

    ``TimeoutError`` when ``time_limit`` (s) runs out first; ``**options``: :class:`MilpSettings`
    fields.
    """
    settings = MilpSettings(**options)
    clock = _Clock(time_limit)
    probs = [_Problem.build(scenario, d, S, settings) for d, S in DEFAULT_SCHEDULE]
    probs = [
        q
        for p in probs
        for q in ((replace(p, corridor=settings.corridor), p) if settings.corridor else (p,))
    ]
    out: dict[str, str] = {}
    for j, spec in enumerate(scenario.agents):
        for prob in probs:
            att = _solve(prob, [j], {}, clock, False)
            if att.status == "timeout":
                raise TimeoutError(f"infeasible_alone({scenario.name!r}) ran out of {time_limit} s")
            if att.status in ("optimal", "feasible"):
                out.pop(spec.name, None)
                break
            out[spec.name] = att.reason or f"agent {spec.name!r}: {att.status} alone"
    return out


def _diagnose_alone(prob: _Problem, clock: _Clock) -> tuple[list[str], list[str], list[int]] | None:
    """Each agent alone (without, then with each unsafe box): (conflicts, details, agents
    feasible alone), or None at the time limit. An agent infeasible alone is a proof that
    the task is (within the template ``prob``)."""
    sc = prob.scenario
    conflicts: list[str] = []
    details: list[str] = []
    alone_ok = []
    for j, spec in enumerate(sc.agents):
        att = _solve(prob, [j], {}, clock, False)
        if att.status == "timeout":
            return None
        if att.status in ("optimal", "feasible"):
            alone_ok.append(j)
            continue
        bare = _solve(replace(prob, scenario=replace(sc, obstacles=())), [j], {}, clock, False)
        if bare.status not in ("optimal", "feasible"):
            conflicts.append(spec.name)
            details.append(
                bare.reason
                or f"agent {spec.name!r} cannot reach its target even without unsafe boxes"
            )
            continue
        hit = []
        for k, ob in enumerate(sc.obstacles):
            one = _solve(
                replace(prob, scenario=replace(sc, obstacles=(ob,))), [j], {}, clock, False
            )
            if one.status not in ("optimal", "feasible"):
                hit.append(k)
        conflicts.append(
            f"{spec.name} vs unsafe boxes {hit if hit else list(range(len(sc.obstacles)))}"
        )
        details.append(
            att.reason or f"agent {spec.name!r} cannot avoid unsafe box(es) {hit or 'together'}"
        )
    return conflicts, details, alone_ok


def _diagnose(prob: _Problem, clock: _Clock) -> tuple[list[str], str]:
    """Localise a conflict: each agent alone (:func:`_diagnose_alone`), then pairs."""
    sc = prob.scenario
    alone = _diagnose_alone(prob, clock)
    if alone is None:
        return [], "diagnosis stopped at the time limit"
    conflicts, details, alone_ok = alone
    if conflicts:
        return conflicts, "; ".join(details)
    for a, j in enumerate(alone_ok):
        for k in alone_ok[a + 1 :]:
            att = _solve(prob, [j, k], {}, clock, False)
            if att.status == "timeout":
                return conflicts, "diagnosis stopped at the time limit"
            if att.status not in ("optimal", "feasible"):
                conflicts.append(f"{sc.agents[j].name}/{sc.agents[k].name}")
                details.append(
                    att.reason
                    or f"agents {sc.agents[j].name!r} and {sc.agents[k].name!r} "
                    "cannot pass each other"
                )
    if conflicts:
        return conflicts, "; ".join(details)
    return (
        [],
        "every agent and every pair is feasible on its own; three or more agents conflict together",
    )


# -- entry point ----------------------------------------------------------------------------
def _schedule(degree: int | None, segments: int | None) -> list[tuple[int, int]]:
    for name, v in (("degree", degree), ("segments", segments)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1):
            raise ValueError(f"{name} must be a positive integer or None, got {v!r}")
    if degree is not None and segments is not None:
        return [(int(degree), int(segments))]
    if degree is not None:
        return list(dict.fromkeys((int(degree), s) for _, s in DEFAULT_SCHEDULE))
    if segments is not None:
        return list(dict.fromkeys((d, int(segments)) for d, _ in DEFAULT_SCHEDULE))
    return list(DEFAULT_SCHEDULE)


def _highest_needed(levels: Sequence[_Problem], templates: dict[str, list[int]]) -> _Problem:
    """The last template of ``levels`` (escalation order) that some agent needed.

    Not the highest degree: (7, 8) and (7, 12) share one, and an agent that needed 12
    segments must not be polished and certified on 8.
    """
    used = [list(t) for t in templates.values()]
    return [p for p in levels if [p.degree, len(p.segments)] in used][-1]


def _tubeset(sc: Scenario, tubes: dict[int, Tube]) -> TubeSet:
    return TubeSet(
        {sc.agents[j].name: tubes[j] for j in range(len(sc.agents))}, scenario_digest=sc.digest()
    )


def synthesize_milp(
    scenario: Scenario,
    degree: int | None = None,
    segments: int | None = None,
    time_limit: float | None = None,
    objective: str = "margin",
    progress: bool = False,
    **options,
) -> TubeSet:
    """Synthesise tubes with the Bernstein-segment MILP (HiGHS); valid for all t.

    Parameters
    ----------
    scenario : Scenario
        The task.
    degree : int, optional
        Polynomial degree of every boundary; None escalates along :data:`DEFAULT_SCHEDULE`.
    segments : int, optional
        Equal time segments of [0, t_c] (obstacle activation times are added); None escalates.
    time_limit : float, optional
        Wall-clock limit (s) for the whole synthesis.
    objective : {"margin", "smooth"}
        See the module docstring.
    progress : bool
        Print one line per template tried and HiGHS's log.
    **options
        Further :class:`MilpSettings` fields (margin_cap, margin_floor, smooth_weight,
        width_weight, speed_limit, accel_limit, width_cap, rest_start, rest_end, strategy,
        mip_rel_gap, max_nodes, seed).

    Returns
    -------
    TubeSet
        With ``scenario_digest`` and a ``certificate`` (backend, settings, templates tried,
        solve time (s), margin (m), exact and bounded Lipschitz constants (m/s), verification).

    Raises
    ------
    InfeasibleSpecError
        No template in the schedule admits tubes; names the conflicting agents/pairs.
    SynthesisTimeout
        ``time_limit`` ran out; ``.best`` holds a verified (possibly suboptimal) set, if any.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if time_limit is not None and not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise ValueError(f"time_limit must be None or a number > 0 s, got {time_limit!r}")
    fields = set(MilpSettings.__dataclass_fields__) - {"objective"}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise TypeError(f"unknown MILP option(s) {unknown}; valid: {sorted(fields)}")
    settings = MilpSettings(objective=objective, **options)
    schedule = _schedule(degree, segments)
    clock = _Clock(time_limit)
    M = len(scenario.agents)
    if settings.strategy == "auto":
        strategies = ["joint"] if M <= JOINT_MAX_AGENTS else ["prioritised", "joint"]
    else:
        strategies = [settings.strategy]
    tried: list[dict] = []
    best: TubeSet | None = None
    probs = [_Problem.build(scenario, d, S, settings) for d, S in schedule]
    # prioritised planning escalates per agent through all templates; the joint MILP per template
    # each agent tries a template in its corridor first (small big-M, far boxes drop out), then free
    levels = [
        q
        for p in probs
        for q in ((replace(p, corridor=settings.corridor), p) if settings.corridor else (p,))
    ]
    plan = [("prioritised", levels)] if "prioritised" in strategies else []
    plan += [("joint", [p]) for p in probs] if "joint" in strategies else []
    for strat, levels in plan:
        t0 = time.perf_counter()
        att = (
            _prioritised(levels, clock, progress)
            if strat == "prioritised"
            else _joint(levels[0], clock, progress)
        )
        top = levels[-1] if strat == "prioritised" else levels[0]
        if att.tubes is not None and att.templates:
            top = _highest_needed(levels, att.templates)
        elif att.stopped_at is not None:
            top = att.stopped_at
        label = (
            f"templates (degree, segments) {[(p.degree, len(p.segments)) for p in levels]} per "
            "agent"
            if strat == "prioritised"
            else f"degree {top.degree}, {len(top.segments)} segments"
        )
        record = {
            "degree": top.degree,
            "segments": len(top.segments),
            "strategy": strat,
            "status": att.status,
            "binaries": att.binaries,
            "rows": att.rows,
            "time": round(time.perf_counter() - t0, 4),
        }
        if att.templates:
            record["templates"] = att.templates
        tubeset = report = None
        if att.tubes is not None and len(att.tubes) == M:
            if att.status in ("optimal", "feasible"):
                polished = _polish(top, att, clock)
                if polished.polished:
                    candidate = _tubeset(scenario, polished.tubes)
                    candidate_report = verify(scenario, candidate)
                    if candidate_report.ok:  # keep the polish only when it verifies
                        att, tubeset, report = polished, candidate, candidate_report
            record["polished"] = att.polished
            if report is None:
                tubeset = _tubeset(scenario, att.tubes)
                report = verify(scenario, tubeset)
            if not report.ok:
                record["status"] = att.status = "unverified"
                record["verification"] = report.summary().splitlines()[0]
        if att.reason:
            record["reason"] = att.reason
        tried.append(record)
        if progress:
            print(
                f"milp: {strat}, {label}: "
                f"{record['status']} in {record['time']:.3f} s ({att.binaries} binaries, "
                f"{att.rows} rows)" + (f", margin {att.margin:.4g} m" if att.tubes else ""),
                flush=True,
            )
        if report is not None and report.ok:
            tubeset.certificate = _certificate(
                scenario, tubeset, settings, tried, clock, att, report, strat, top.degree, top
            )
            if att.status in ("optimal", "feasible"):
                return tubeset
            best = tubeset  # a verified incumbent at the time limit
        if att.status == "timeout" or clock.expired():
            raise SynthesisTimeout(
                f"MILP synthesis of {scenario.name!r} hit the time limit of {time_limit} s after "
                f"trying {[(t['degree'], t['segments'], t['strategy']) for t in tried]}; "
                + (
                    "the best verified tube set is in .best"
                    if best is not None
                    else "no verified tube set found"
                ),
                best=best,
            )
        if strat == "prioritised" and "joint" in strategies:
            # an agent with no tubes even alone is a proof: no joint MILP can do better
            alone = _diagnose_alone(probs[-1], clock)
            if alone is not None and alone[0]:
                raise _infeasible(
                    scenario, probs[-1], alone[0], "even alone, " + "; ".join(alone[1]), tried
                )
    prob = probs[-1]
    conflicts, detail = _diagnose(prob, clock)
    raise _infeasible(scenario, prob, conflicts, detail, tried)


def _infeasible(
    scenario: Scenario, prob: _Problem, conflicts: list[str], detail: str, tried: list[dict]
) -> InfeasibleSpecError:
    return InfeasibleSpecError(
        f"no tubes for scenario {scenario.name!r}: {detail}. Tried (degree, segments, strategy): "
        f"{[(t['degree'], t['segments'], t['strategy'], t['status']) for t in tried]} with tube "
        f"speed cap {prob.speed} m/s"
        + (f", acceleration cap {prob.accel} m/s^2" if prob.accel is not None else "")
        + ". Raise the degree/segments, relax the caps, lengthen the horizon or move the boxes.",
        conflicts=conflicts,
        tried=tried,
    )


def _certificate(sc, tubeset, settings, tried, clock, att, report, strategy, degree, prob) -> dict:
    lips = {name: tubeset[name].lipschitz() for name in tubeset}
    return {
        "backend": "milp",
        "solver": f"HiGHS {_highs_version()}",
        "settings": {
            **asdict(settings),
            "degree": degree,
            "segments": len(prob.segments),
            "speed_limit": prob.speed,
            "accel_limit": prob.accel,
            "rest_start": prob.rest_start,
            "rest_end": prob.rest_end,
            "buffer": BUFFER,
        },
        "strategy": strategy,
        "templates": att.templates or {name: [degree, len(prob.segments)] for name in tubeset},
        "corridors": dict(att.corridors or {}),
        "input_bound": inward_speed(sc, settings.heading_error) if settings.input_bound else None,
        "status": att.status,
        "tried": list(tried),
        "solve_time": round(clock.elapsed(), 4),
        "margin": float(att.margin),
        "lipschitz": lips,
        "lipschitz_bound": {sc.agents[j].name: v for j, v in (att.lip_bounds or {}).items()},
        "verification": report.to_dict(),  # a returned set always verifies: one summary line
        **(
            {"stl": report.witnesses} if report.witnesses else {}
        ),  # STL witness per agent and clause
    }
