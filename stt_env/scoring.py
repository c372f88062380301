"""Scoring of B envs at once: tube, target, contacts, safety cost, episode statistics, reward.

Over a leading batch axis: every array is ``(B, M)`` (envs by agents) unless stated. The
work is done per env by the compiled kernels of :mod:`stt_env.kernels.scoring`, so an env's
score never depends on the other envs of the batch; :class:`StepScore` fields are rows of
the kernel's output blocks, and :meth:`StepScore.info_dicts` turns one env's into the
PettingZoo view's info dicts.

Rewards (:data:`REWARDS`, the env option ``reward``), per agent and step:

``"dense"`` (default, :func:`dense_reward`): parts of comparable size over an episode:
    progress / initial distance d0 to the target centre (sums to 1 - d_end / d0: +1 on
    arrival), ``-1/T`` per step with a contact, ``-1/T`` per unsafe step, ``-1/T`` per step
    out of the tube (each penalty sums to [-1, 0]; T = the task's steps), and ``+1`` at t_c
    when in the target.
``"shaped"`` (:func:`shaped_reward`, the first release's default)
    ``PROGRESS_WEIGHT`` x (decrease of the distance to the target centre, m)
    ``- COLLISION_PENALTY`` if it touched anything ``- UNSAFE_PENALTY`` if unsafe
    ``+ TARGET_BONUS`` at the step reaching t_c when in the target.
``"sparse"`` (:func:`sparse_reward`): the T-RAS task itself: ``+1`` at the task's last step
    (t_c + stay) when ``tras_satisfied``, else 0.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, fields

import numpy as np

from .dynamics import contacts
from .geometry import last_axis_norm
from .kernels import scoring as kernels
from .kernels.scoring import score_envs

__all__ = [
    "Scorer", "StepScore", "EpisodeStats", "shaped_reward", "dense_reward", "sparse_reward", "REWARDS",
    "INFO_FIELDS",
    "PROGRESS_WEIGHT", "COLLISION_PENALTY", "UNSAFE_PENALTY", "TARGET_BONUS",
]

PROGRESS_WEIGHT = 1.0  # per metre of progress to the target centre
COLLISION_PENALTY = 1.0  # per step with a contact (agent, obstacle, wall, floor)
UNSAFE_PENALTY = 1.0  # per step within r of an active unsafe box
TARGET_BONUS = 10.0  # at t = t_c, when the centre is in the target box

#: Every per-agent info key with its meaning; each value is a number or a bool.
INFO_FIELDS = {
    "t": "time after the step (s)",
    "in_tube": "centre strictly inside its tube at t (bool)",
    "tube_margin": "signed distance (m) from the centre to its tube's boundary, > 0 inside (largest axis)",
    "tube_violation": "not in_tube (bool)",
    "in_target": "centre in its target box (bool)",
    "reached": "in_target at some step so far (bool)",
    "reach_time": "first time in the target (s); inf until reached (not NaN, so equal infos compare equal)",
    "contact": "contact code of the step: 0 none, 1 wall, 2 floor, 3 unsafe box, 4 agent (highest wins)",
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
    "tras_satisfied": "T-RAS verdict so far: in the target at t_c and after, never unsafe, no agent contact (bool)",
    "steps": "steps taken this episode",
}

#: Rows of the score blocks (:mod:`stt_env.kernels.scoring`): float, int64 and bool fields.
FLOAT_ROWS = ("t", "tube_margin", "reach_time", "min_separation", "cost", "cost_collision", "cost_unsafe",
              "cost_tube", "effort", "episode_min_separation", "episode_effort", "distance", "progress",
              "initial_distance")
INT_ROWS = ("contact", "contact_with", "tube_violations", "collisions", "agent_collisions", "unsafe_steps", "steps")
BOOL_ROWS = ("in_tube", "tube_violation", "in_target", "reached", "unsafe", "tras_satisfied")
#: Picks the INFO_FIELDS values, in order, from a block row (float, then int, then bool values).
_INFO_ORDER = operator.itemgetter(*[(FLOAT_ROWS + INT_ROWS + BOOL_ROWS).index(k) for k in INFO_FIELDS])


@dataclass
class EpisodeStats:
    """Per-episode counters of B envs, updated by :meth:`Scorer.score`; arrays (B, M) unless stated."""

    reached: np.ndarray
    reach_time: np.ndarray
    tube_violations: np.ndarray
    collisions: np.ndarray
    agent_collisions: np.ndarray
    unsafe_steps: np.ndarray
    min_separation: np.ndarray
    effort: np.ndarray
    target_ok: np.ndarray
    distance: np.ndarray  # distance to the target centre at the last step (m)
    initial_distance: np.ndarray  # at the episode's start (m)

    @classmethod
    def zeros(cls, B: int, M: int) -> "EpisodeStats":
        """Counters for B envs of M agents, all as at a fresh episode."""
        return cls(
            reached=np.zeros((B, M), bool), reach_time=np.full((B, M), np.inf),
            tube_violations=np.zeros((B, M), np.int64), collisions=np.zeros((B, M), np.int64),
            agent_collisions=np.zeros((B, M), np.int64), unsafe_steps=np.zeros((B, M), np.int64),
            min_separation=np.full((B, M), np.inf), effort=np.zeros((B, M)),
            target_ok=np.zeros((B, M), bool), distance=np.zeros((B, M)), initial_distance=np.zeros((B, M)),
        )

    def clear(self, env_ids: np.ndarray) -> None:
        """Start fresh episodes in envs ``env_ids``."""
        fresh = EpisodeStats.zeros(1, self.reached.shape[1])
        for f in fields(self):
            getattr(self, f.name)[env_ids] = getattr(fresh, f.name)[0]


@dataclass
class StepScore:
    """The score of one step (or of a reset) of S envs; arrays (S, M) unless stated.

    ``clearance`` (S, M, K): Euclidean distance (m) from each centre to each unsafe box minus
    r, negative inside; ``active`` (S, K): which boxes are active at t. The rest are the
    info keys of :data:`INFO_FIELDS` (``t`` and ``steps`` are (S,)).
    """

    t: np.ndarray
    in_tube: np.ndarray
    tube_margin: np.ndarray
    in_target: np.ndarray
    reached: np.ndarray
    reach_time: np.ndarray
    contact: np.ndarray
    contact_with: np.ndarray
    unsafe: np.ndarray
    min_separation: np.ndarray
    cost: np.ndarray
    cost_collision: np.ndarray
    cost_unsafe: np.ndarray
    cost_tube: np.ndarray
    effort: np.ndarray
    tube_violations: np.ndarray
    collisions: np.ndarray
    agent_collisions: np.ndarray
    unsafe_steps: np.ndarray
    episode_min_separation: np.ndarray
    episode_effort: np.ndarray
    tras_satisfied: np.ndarray
    steps: np.ndarray
    distance: np.ndarray
    progress: np.ndarray
    initial_distance: np.ndarray
    at_horizon: np.ndarray
    at_end: np.ndarray
    clearance: np.ndarray
    active: np.ndarray

    @property
    def tube_violation(self) -> np.ndarray:
        """``~in_tube``."""
        return ~self.in_tube

    @classmethod
    def from_blocks(cls, fb, ib, bb, at_horizon, at_end, clearance, active) -> "StepScore":
        """The score whose fields are rows of the blocks of :func:`stt_env.kernels.scoring.score_envs`."""
        rows = {name: fb[k] for k, name in enumerate(FLOAT_ROWS)}
        rows.update({name: ib[k] for k, name in enumerate(INT_ROWS)})
        rows.update({name: bb[k] for k, name in enumerate(BOOL_ROWS) if name != "tube_violation"})
        rows["t"], rows["steps"] = fb[0, :, 0], ib[INT_ROWS.index("steps"), :, 0]
        score = cls(**rows, at_horizon=at_horizon, at_end=at_end, clearance=clearance, active=active)
        score._blocks = (fb, ib, bb)
        return score

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Every key of :data:`INFO_FIELDS` as an (S, M) array."""
        blocks = getattr(self, "_blocks", None)
        if blocks is not None:
            views = {}
            for names, block in zip((FLOAT_ROWS, INT_ROWS, BOOL_ROWS), blocks):
                views.update({name: block[k] for k, name in enumerate(names)})
            return {key: views[key] for key in INFO_FIELDS}
        M = self.in_tube.shape[1]
        out = {}
        for key in INFO_FIELDS:
            value = getattr(self, key)
            out[key] = np.repeat(value[:, None], M, axis=1) if value.ndim == 1 else value
        return out

    def info_dicts(self, env: int, names) -> dict[str, dict]:
        """Env ``env``'s info dicts: agent name -> {key of :data:`INFO_FIELDS`: Python number or bool}."""
        fb, ib, bb = self._blocks
        columns = (fb[:, env].T.tolist(), ib[:, env].T.tolist(), bb[:, env].T.tolist())
        return {name: dict(zip(INFO_FIELDS, _INFO_ORDER(f + i + b))) for name, f, i, b in zip(names, *columns)}


class Scorer:
    """Scores B envs of one scenario against their tubes (the static parts precomputed).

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

    def __init__(self, scenario, horizon_steps: int, task_steps: int | None = None,
                 geometry: contacts.ArenaGeometry | None = None) -> None:
        self.scenario = scenario
        self.horizon_steps = int(horizon_steps)
        self.task_steps = self.horizon_steps if task_steps is None else int(task_steps)
        self.radius = scenario.agent_radius
        self.target_lo = np.array([a.target.lo for a in scenario.agents], dtype=float)
        self.target_hi = np.array([a.target.hi for a in scenario.agents], dtype=float)
        self.target_center = (self.target_lo + self.target_hi) / 2
        self.geometry = contacts.ArenaGeometry(scenario) if geometry is None else geometry
        self._all_rows: np.ndarray | None = None

    def distance(self, pos: np.ndarray) -> np.ndarray:
        """Distance (m) from each centre (S, M, dim) to its target centre, (S, M)."""
        d = pos - self.target_center
        return last_axis_norm(d)

    def score(
        self, env_ids, stats: EpisodeStats, pos: np.ndarray, t: np.ndarray, steps: np.ndarray,
        tube_lo: np.ndarray, tube_hi: np.ndarray, contact: np.ndarray, contact_with: np.ndarray,
        effort: np.ndarray, first: bool = False,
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
        """
        S, M = pos.shape[:2]
        g = self.geometry
        idx = self._rows(env_ids, S)
        blocks = _blocks(S, M, g.n_boxes)
        fb, ib, bb, at_horizon, at_end, clearance, active = blocks
        st = stats
        score_envs(idx, np.ascontiguousarray(pos, dtype=float), np.ascontiguousarray(t, dtype=float),
                   np.ascontiguousarray(steps, dtype=np.int64), np.ascontiguousarray(tube_lo, dtype=float),
                   np.ascontiguousarray(tube_hi, dtype=float), np.ascontiguousarray(contact, dtype=np.int64),
                   np.ascontiguousarray(contact_with, dtype=np.int64), np.ascontiguousarray(effort, dtype=float),
                   bool(first), self.target_lo, self.target_hi, self.target_center, float(self.radius),
                   contacts.CONTACT_TOLERANCE, *g.kernel_args[4:], self.horizon_steps, self.task_steps,
                   st.reached, st.reach_time, st.tube_violations, st.collisions, st.agent_collisions,
                   st.unsafe_steps, st.min_separation, st.effort, st.target_ok, st.distance, st.initial_distance,
                   *blocks)
        return StepScore.from_blocks(fb, ib, bb, at_horizon, at_end, clearance, active)

    def _rows(self, env_ids, S: int) -> np.ndarray:
        """``env_ids`` (a slice of all, or indices) as int64 indices (S,)."""
        if isinstance(env_ids, slice):
            if self._all_rows is None or self._all_rows.size != S:
                self._all_rows = np.arange(S, dtype=np.int64)
            return self._all_rows
        return np.ascontiguousarray(env_ids, dtype=np.int64).reshape(-1)


def _blocks(S: int, M: int, K: int) -> tuple:
    """Fresh output arrays of :func:`stt_env.kernels.scoring.score_envs` for S envs, M agents, K boxes."""
    return (np.empty((len(FLOAT_ROWS), S, M)), np.empty((len(INT_ROWS), S, M), np.int64),
            np.empty((len(BOOL_ROWS), S, M), np.bool_), np.empty(S, np.bool_), np.empty(S, np.bool_),
            np.empty((S, M, K)), np.empty((S, K), np.bool_))


def shaped_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The shaped reward of a step, (S, M) (see the module docstring)."""
    return kernels.shaped_reward(score.progress, score.contact, score.unsafe, score.at_horizon, score.in_target,
                                 PROGRESS_WEIGHT, COLLISION_PENALTY, UNSAFE_PENALTY, TARGET_BONUS)


def dense_reward(score: StepScore, task_steps: int) -> np.ndarray:
    """The scale-balanced dense reward of a step, (S, M) (see the module docstring).

    A step with a contact, an unsafe state or a tube exit (any of them) costs 1/T."""
    per_step = 1.0 / max(int(task_steps), 1)
    return kernels.dense_reward(score.progress, score.initial_distance, score.contact, score.unsafe,
                                score.in_tube, score.at_horizon, score.in_target, per_step)


def sparse_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The T-RAS reward, (S, M): 1 at the task's last step when the agent's task was met, else 0."""
    return kernels.sparse_reward(score.at_end, score.tras_satisfied)


#: Reward name -> function(score, task_steps) -> (S, M) array.
REWARDS = {"dense": dense_reward, "shaped": shaped_reward, "sparse": sparse_reward}
