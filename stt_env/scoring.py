"""Scoring of B envs at once: tube, target, contacts, safety cost, episode statistics, reward.

Over a leading batch axis: every array is ``(B, M)`` (envs by agents) unless stated. The
work is done per env by the compiled kernels of :mod:`stt_env.kernels.scoring`, so an env's
score never depends on the other envs of the batch; :class:`StepScore` fields are columns of
the kernel's output blocks, and :meth:`StepScore.info_dicts` turns one env's into the
PettingZoo view's info dicts.

Rewards (:data:`REWARDS`, the env option ``reward``), per agent and step:

``"dense"`` (default, :func:`dense_reward`): parts of comparable size over an episode:
    progress / initial distance d0 to the target centre (sums to 1 - d_end / d0: +1 on
    arrival), ``-1/T`` per step with a contact, an unsafe state or a tube exit (any of them,
    charged once: the penalty sums to [-1, 0]; T = the task's steps), and ``+1`` at t_c when
    in the target.
``"shaped"`` (:func:`shaped_reward`, the first release's default)
    ``PROGRESS_WEIGHT`` x (decrease of the distance to the target centre, m)
    ``- COLLISION_PENALTY`` if it touched anything ``- UNSAFE_PENALTY`` if unsafe
    ``+ TARGET_BONUS`` at the step reaching t_c when in the target.
``"sparse"`` (:func:`sparse_reward`): the T-RAS task itself: ``+1`` at the task's last step
    (t_c + stay) when ``tras_satisfied``, else 0.
"""

from __future__ import annotations

import operator

import numpy as np

from .dynamics import contacts
from .geometry import last_axis_norm
from .kernels import scoring as kernels
from .kernels.scoring import score_envs

__all__ = [
    "Scorer",
    "StepScore",
    "EpisodeStats",
    "shaped_reward",
    "dense_reward",
    "sparse_reward",
    "REWARDS",
    "INFO_FIELDS",
    "PROGRESS_WEIGHT",
    "COLLISION_PENALTY",
    "UNSAFE_PENALTY",
    "TARGET_BONUS",
]

PROGRESS_WEIGHT = 1.0  # per metre of progress to the target centre
COLLISION_PENALTY = 1.0  # per step with a contact (agent, obstacle, wall, floor)
UNSAFE_PENALTY = 1.0  # per step within r of an active unsafe box
TARGET_BONUS = 10.0  # at t = t_c, when the centre is in the target box

#: Every per-agent info key with its meaning; each value is a number or a bool.
INFO_FIELDS = {
    "t": "time after the step (s)",
    "in_tube": "centre strictly inside its tube at t (bool)",
    "tube_margin": "signed distance (m) from the centre to its tube's boundary, > 0 inside "
    "(largest axis)",
    "tube_violation": "not in_tube (bool)",
    "in_target": "centre in its target box (bool)",
    "reached": "in_target at some step so far (bool)",
    "reach_time": "first time in the target (s); inf until reached (not NaN, so equal infos "
    "compare equal)",
    "contact": "contact code of the step: 0 none, 1 wall, 2 floor, 3 unsafe box, 4 agent (highest "
    "wins)",
    "contact_with": "index of the agent or box of `contact`; -1 otherwise",
    "unsafe": "within r of an active unsafe box (by more than 1e-9 m), or touching one (bool)",
    "min_separation": "distance to the nearest other agent minus 2r (m); inf for one agent",
    "cost": "safety cost of the step: 1.0 if contact, unsafe or out of tube, else 0.0",
    "cost_collision": "1.0 if the agent touched anything this step",
    "cost_unsafe": "1.0 if unsafe this step",
    "cost_tube": "1.0 if out of its tube at t",
    "effort": "|u|^2 dt of the step's (clipped) action",
    "tube_violations": "steps out of tube so far this episode",
    "collisions": "steps with any contact so far this episode",
    "agent_collisions": "steps with an agent contact so far this episode",
    "unsafe_steps": "unsafe steps so far this episode",
    "episode_min_separation": "smallest min_separation so far this episode (m)",
    "episode_effort": "sum of effort so far this episode",
    "tras_satisfied": "T-RAS verdict so far: in the target at t_c and after, never unsafe, no "
    "agent contact (bool)",
    "spec_satisfied": "STL verdict so far (stt_env.stl.monitor): the T-RAS part and every spec "
    "clause on the "
    "samples seen, never unsafe, no agent contact (bool; equals tras_satisfied without a spec)",
    "spec_robustness": "STL space robustness so far (m) of the T-RAS part and the spec clauses; "
    "-inf before t_c",
    "steps": "steps taken this episode",
}

#: Fields (columns) of the score blocks (:mod:`stt_env.kernels.scoring`): float, int64 and bool.
FLOAT_ROWS = (
    "t",
    "tube_margin",
    "reach_time",
    "min_separation",
    "cost",
    "cost_collision",
    "cost_unsafe",
    "cost_tube",
    "effort",
    "episode_min_separation",
    "episode_effort",
    "distance",
    "progress",
    "initial_distance",
    "spec_robustness",
)
INT_ROWS = (
    "contact",
    "contact_with",
    "tube_violations",
    "collisions",
    "agent_collisions",
    "unsafe_steps",
    "steps",
)
BOOL_ROWS = (
    "in_tube",
    "tube_violation",
    "in_target",
    "reached",
    "unsafe",
    "tras_satisfied",
    "spec_satisfied",
)
#: Rows of the core's STL monitor (stt_env.stl.monitor), last in their blocks: the scoring kernel
#: writes the T-RAS part (``Scorer.score(..., tras=...)``), the monitor adds the spec clauses.
MONITOR_ROWS = ("spec_robustness", "spec_satisfied")
#: Picks the INFO_FIELDS values, in order, from an agent's rows of the blocks (float, int, bool).
_INFO_KEYS = tuple(INFO_FIELDS)
_BLOCK_ROWS = (FLOAT_ROWS, INT_ROWS, BOOL_ROWS)
_INFO_ORDER = operator.itemgetter(
    *[(FLOAT_ROWS + INT_ROWS + BOOL_ROWS).index(k) for k in INFO_FIELDS]
)

#: (key, block, row) of every INFO_FIELDS key, in order: its row of block 0 (float), 1 or 2.
_INFO_ROWS = tuple(
    next((key, i, rows.index(key)) for i, rows in enumerate(_BLOCK_ROWS) if key in rows)
    for key in INFO_FIELDS
)

#: Rows of the statistics blocks of :class:`EpisodeStats`: float, int64 and bool counters.
STAT_ROWS = (
    ("reach_time", "min_separation", "effort", "distance", "initial_distance"),
    ("tube_violations", "collisions", "agent_collisions", "unsafe_steps"),
    ("reached", "target_ok"),
)
_STAT_START = {"reach_time": np.inf, "min_separation": np.inf}


class EpisodeStats:
    """Per-episode counters of B envs, updated by :meth:`Scorer.score`; arrays (B, M), rows of
    three blocks ``blocks`` (float, int64, bool; see :data:`STAT_ROWS`).

    ``reached``, ``reach_time`` (s), ``tube_violations``, ``collisions``, ``agent_collisions``,
    ``unsafe_steps``, ``min_separation`` (m), ``effort``, ``target_ok`` (in the target at t_c
    and since), ``distance`` (to the target centre at the last step, m), ``initial_distance``
    (at the episode's start, m).
    """

    def __init__(self, B: int, M: int) -> None:
        self.blocks = (
            np.zeros((5, B, M)),
            np.zeros((4, B, M), np.int64),
            np.zeros((2, B, M), np.bool_),
        )
        self.clear(slice(None))

    @classmethod
    def zeros(cls, B: int, M: int) -> "EpisodeStats":
        """Counters for B envs of M agents, all as at a fresh episode."""
        return cls(B, M)

    def clear(self, env_ids) -> None:
        """Start fresh episodes in envs ``env_ids``."""
        for names, block in zip(STAT_ROWS, self.blocks):
            for name, row in zip(names, block):
                row[env_ids] = _STAT_START.get(name, 0)


def _stat_row(k: int, j: int, name: str) -> property:
    return property(lambda self: self.blocks[k][j], doc=f"{name}: row {j} of block {k}, (B, M)")


# the counters are views of the blocks, derived on access: a copy or a pickle of the stats keeps
# one array per block (attributes bound to views would come back as separate, stale copies)
for _k, _names in enumerate(STAT_ROWS):
    for _j, _name in enumerate(_names):
        setattr(EpisodeStats, _name, _stat_row(_k, _j, _name))


class StepScore:
    """The score of one step (or of a reset) of S envs; arrays (S, M) unless stated.

    The info keys of :data:`INFO_FIELDS` (``t`` and ``steps`` are (S,)) and ``distance``
    (to the target centre, m), ``progress`` (its decrease, m), ``initial_distance`` (m) are
    read-only columns of the kernel's blocks (see :mod:`stt_env.kernels.scoring`; change
    the last two with :meth:`set_progress`);
    ``at_horizon`` and ``at_end`` (S,) mark the step reaching t_c and the task's end;
    ``clearance`` (S, M, K): Euclidean distance (m) from each centre to each unsafe box minus
    r, negative inside; ``active`` (S, K): which boxes are active at t. The score of a core's
    step of all envs holds these two in the core's caches: valid until its next step or reset.
    """

    __slots__ = ("_fb", "_ib", "_bb", "at_horizon", "at_end", "clearance", "active", "_dense")

    def __init__(self, fb, ib, bb, at_horizon, at_end, clearance, active, dense=None) -> None:
        self._fb, self._ib, self._bb = fb, ib, bb
        self.at_horizon, self.at_end = at_horizon, at_end
        self.clearance, self.active = clearance, active
        self._dense = dense  # (per_step, (S, M)): the kernel's dense reward, or None

    def set_progress(self, progress: np.ndarray, initial_distance: np.ndarray) -> None:
        """Replace ``progress`` and ``initial_distance`` (S, M) (m), e.g. towards an STL goal;
        the dense reward is then computed from them."""
        self.progress[...], self.initial_distance[...] = progress, initial_distance
        self._dense = None

    @property
    def t(self) -> np.ndarray:
        """Time after the step (s), (S,)."""
        return self._fb[:, 0, 0]

    @property
    def steps(self) -> np.ndarray:
        """Steps taken, (S,)."""
        return self._ib[:, 0, _STEPS_ROW]

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Every key of :data:`INFO_FIELDS` as an (S, M) array (columns of the blocks: strided
        views, no copies)."""
        rows = (
            self._fb.transpose(2, 0, 1),
            self._ib.transpose(2, 0, 1),
            self._bb.transpose(2, 0, 1),
        )
        return {key: rows[block][k] for key, block, k in _INFO_ROWS}

    def info_dicts(self, env: int, names) -> dict[str, dict]:
        """Env ``env``'s info dicts: agent name -> {INFO_FIELDS key: Python number or bool}."""
        fb, ib, bb = self._fb[env].tolist(), self._ib[env].tolist(), self._bb[env].tolist()
        keys, order = _INFO_KEYS, _INFO_ORDER
        return {name: dict(zip(keys, order(f + i + b))) for name, f, i, b in zip(names, fb, ib, bb)}


def _row(block: str, k: int, name: str) -> property:
    return property(lambda self: getattr(self, block)[..., k], doc=INFO_FIELDS.get(name, name))


for _block, _names in (("_fb", FLOAT_ROWS), ("_ib", INT_ROWS), ("_bb", BOOL_ROWS)):
    for _k, _name in enumerate(_names):
        if _name not in ("t", "steps"):
            setattr(StepScore, _name, _row(_block, _k, _name))
_STEPS_ROW = INT_ROWS.index("steps")


class Scorer:
    """Scores B envs against their tubes (the static parts precomputed): of one scenario, or
    of one task per env after :meth:`per_env` (the task slots of ``geometry``).

    ``target_lo``, ``target_hi``, ``target_center`` (M, dim) are ``scenario``'s (the
    template); the kernel reads the per-slot targets.

    Parameters
    ----------
    scenario : Scenario
    horizon_steps : int
        The step at which t = t_c (the target must hold from then on).
    task_steps : int, optional
        The task's last step (t_c + stay; default ``horizon_steps``).
    geometry : ArenaGeometry, optional
        The scenario's boxes and arena, e.g. the integrator's (default: built here).
    """

    def __init__(
        self,
        scenario,
        horizon_steps: int,
        task_steps: int | None = None,
        geometry: contacts.ArenaGeometry | None = None,
    ) -> None:
        self.scenario = scenario
        self.horizon_steps = int(horizon_steps)
        self.task_steps = self.horizon_steps if task_steps is None else int(task_steps)
        self.radius = scenario.agent_radius
        self.target_lo, self.target_hi = scenario.target_corners
        self.target_center = (self.target_lo + self.target_hi) / 2
        targets = np.stack([self.target_lo, self.target_hi, self.target_center])
        self._targets = np.ascontiguousarray(targets[None])  # per task slot: (T, 3, M, dim)
        self.geometry = contacts.ArenaGeometry(scenario) if geometry is None else geometry
        self._all_rows: np.ndarray | None = None
        M = len(scenario.agents)
        D = scenario.dim  # the kernel's scratch (it has no NRT)
        # and an empty array of ndim D, which compiles the kernel for D dimensions
        scratch = (np.empty(M), np.empty(M, np.int64), np.empty(2 * D), np.empty(M, np.bool_))
        self._scratch = scratch + (np.empty((0,) * D),)
        self._per_step = _dense_penalty(self.task_steps)

    def per_env(self, num_envs: int) -> None:
        """One target slot per env (the geometry's slots, after its ``per_env``), all the
        template's."""
        self._targets = np.repeat(self._targets, int(num_envs), axis=0)

    def set_tasks(self, env_ids, scenarios) -> None:
        """Write the targets of ``scenarios[i]`` into env ``env_ids[i]``'s slot."""
        slots = self.geometry.slots
        for b, sc in zip(np.asarray(env_ids).reshape(-1).tolist(), scenarios):
            lo, hi = sc.target_corners
            self._targets[slots[b]] = lo, hi, (lo + hi) / 2

    def distance(self, pos: np.ndarray, env_ids=None) -> np.ndarray:
        """Distance (m) from each centre (S, M, dim) of envs ``env_ids`` (S,) to its target
        centre, (S, M); ``env_ids`` matters only with per-env tasks."""
        if self.geometry.per_env_tasks:
            ids = np.arange(len(pos)) if env_ids is None else env_ids
            d = pos - self._targets[self.geometry.slots[ids], 2]
        else:
            d = pos - self.target_center
        return last_axis_norm(d)

    def score(
        self,
        env_ids,
        stats: EpisodeStats,
        pos: np.ndarray,
        t: np.ndarray,
        steps: np.ndarray,
        tube_lo: np.ndarray,
        tube_hi: np.ndarray,
        contact: np.ndarray,
        contact_with: np.ndarray,
        effort: np.ndarray,
        first: bool = False,
        tras=None,
    ) -> StepScore:
        """Score S envs (rows ``env_ids`` of ``stats``, updated in place) after a step or a reset.

        Parameters
        ----------
        pos, tube_lo, tube_hi : ndarray, shape (S, M, dim)
            Centres and the tubes at t (m).
        t : ndarray, shape (S,)
            Time after the step (s); ``steps`` (S,) steps taken.
        contact, contact_with : ndarray of int, shape (S, M)
            The step's contacts (:mod:`stt_env.dynamics.contacts`).
        effort : ndarray, shape (S, M)
            |u|^2 dt of the step.
        first : bool
            A reset: counters other than reach and separation are not advanced.
        tras : (ndarray, float, float), optional
            The STL monitor's T-RAS state (2, B, M) and its window (s)
            (:meth:`stt_env.stl.monitor.SpecMonitor.tras_args`): updated in place and the
            :data:`MONITOR_ROWS` written from it (else those rows are -inf and False).
        """
        S = pos.shape[0]
        both = tube_lo.base
        if (
            both is not None
            and both is tube_hi.base
            and both.shape == (S, 2) + pos.shape[1:]
            and both.flags.c_contiguous
            and both.dtype == float
        ):
            tubes = both  # rows [:, 0] and [:, 1] of one (S, 2, M, dim) array: the core's
        else:
            tubes = np.stack([tube_lo, tube_hi], axis=1).astype(float)
        c = np.ascontiguousarray
        return self.score_rows(
            self._rows(env_ids, S),
            stats,
            c(pos, dtype=float),
            c(t, dtype=float),
            c(steps, dtype=np.int64),
            tubes,
            c(contact, dtype=np.int8),  # the dynamics' dtypes
            c(contact_with, dtype=np.int16),
            c(effort, dtype=float),
            first,
            tras,
        )

    def score_rows(
        self,
        idx,
        stats,
        pos,
        t,
        steps,
        tubes,
        contact,
        contact_with,
        effort,
        first,
        tras,
        geometry_out=None,
    ) -> StepScore:
        """:meth:`score` of envs ``idx`` (S,) int64 from arrays already as the kernel takes them
        (the core's step path): C-contiguous float ``pos`` (S, M, dim), ``t``, ``effort``,
        ``tubes`` (S, 2, M, dim), int64 ``steps``, int8 ``contact``, int16 ``contact_with``.
        ``geometry_out``: the arrays (clearance (S, M, K) float, active (S, K) bool) the score's
        ``clearance`` and ``active`` are written into (default: fresh ones)."""
        S, M = pos.shape[:2]
        g = self.geometry
        if geometry_out is not None and (
            geometry_out[0].shape != (S, M, g.n_boxes) or geometry_out[1].shape != (S, g.n_boxes)
        ):
            raise ValueError(
                f"geometry_out must be arrays of shapes {(S, M, g.n_boxes)} and {(S, g.n_boxes)}, "
                f"got {geometry_out[0].shape} and {geometry_out[1].shape}"
            )
        blocks = _blocks(S, M, g.n_boxes, geometry_out)
        fb, ib, bb, at_horizon, at_end, clearance, active = blocks
        dense = np.empty((S, M))
        score_envs(
            idx,
            pos,
            t,
            steps,
            tubes,
            contact,
            contact_with,
            effort,
            bool(first),
            self._targets,
            float(self.radius),
            contacts.CONTACT_TOLERANCE,
            *g.kernel_args[4:],
            self.horizon_steps,
            self.task_steps,
            *stats.blocks,
            *blocks,
            *(_NO_TRAS if tras is None else tras),
            self._per_step,
            dense,
            *self._scratch,
        )
        return StepScore(*blocks, (self._per_step, dense))

    def _rows(self, env_ids, S: int) -> np.ndarray:
        """``env_ids`` (a slice of all, or indices) as int64 indices (S,)."""
        if isinstance(env_ids, slice):
            if self._all_rows is None or self._all_rows.size != S:
                self._all_rows = np.arange(S, dtype=np.int64)
            return self._all_rows
        return np.ascontiguousarray(env_ids, dtype=np.int64).reshape(-1)


_NO_TRAS = (np.zeros((0, 0, 0)), 0.0, 0.0)


def _blocks(S: int, M: int, K: int, geometry_out=None) -> tuple:
    """Output arrays of :func:`stt_env.kernels.scoring.score_envs` for S envs, M agents, K
    boxes: fresh, but for clearance and active when ``geometry_out`` gives them."""
    if geometry_out is None:
        geometry_out = (np.empty((S, M, K)), np.empty((S, K), np.bool_))
    return (
        np.empty((S, M, len(FLOAT_ROWS))),
        np.empty((S, M, len(INT_ROWS)), np.int64),
        np.empty((S, M, len(BOOL_ROWS)), np.bool_),
        np.empty(S, np.bool_),
        np.empty(S, np.bool_),
        *geometry_out,
    )


def shaped_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The shaped reward of a step, (S, M) (see the module docstring)."""
    out = np.empty(score._fb.shape[:2])
    kernels.shaped_reward(
        score._fb,
        score._ib,
        score._bb,
        score.at_horizon,
        PROGRESS_WEIGHT,
        COLLISION_PENALTY,
        UNSAFE_PENALTY,
        TARGET_BONUS,
        out,
    )
    return out


def _dense_penalty(task_steps: int) -> float:
    """The dense reward's penalty per step with a contact, unsafe or out of the tube: 1/T."""
    return 1.0 / max(int(task_steps), 1)


def dense_reward(score: StepScore, task_steps: int) -> np.ndarray:
    """The scale-balanced dense reward of a step, (S, M) (see the module docstring).

    A step with a contact, an unsafe state or a tube exit (any of them) costs 1/T. The scoring
    kernel computes it with the score, and this returns that very array (the step's reward:
    write into a copy); it computes it from the blocks when ``task_steps`` differs or
    :meth:`StepScore.set_progress` changed them (the only way to change progress or initial
    distance that the cached reward follows)."""
    per_step = _dense_penalty(task_steps)
    if score._dense is not None and score._dense[0] == per_step:
        return score._dense[1]
    out = np.empty(score._fb.shape[:2])
    kernels.dense_reward(score._fb, score._ib, score._bb, score.at_horizon, per_step, out)
    return out


def sparse_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The T-RAS reward, (S, M): 1 at the task's last step when the agent's task was met, else 0."""
    out = np.empty(score._bb.shape[:2])
    kernels.sparse_reward(score._bb, score.at_end, out)
    return out


#: Reward name -> function(score, task_steps) -> (S, M) array.
REWARDS = {"dense": dense_reward, "shaped": shaped_reward, "sparse": sparse_reward}
