"""Scoring of B envs at once: tube, target, contacts, safety cost, episode statistics, reward.

Pure numpy over a leading batch axis: every array is ``(B, M)`` (envs by agents) unless
stated. Nothing here builds dicts; the PettingZoo view does that from :class:`StepScore`.
Every operation is elementwise or reduces over agents or boxes only, so an env's score
never depends on the other envs of the batch.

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

from dataclasses import dataclass, fields

import numpy as np

from .dynamics import contacts
from .geometry import last_axis_max, last_axis_norm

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
    "spec_satisfied": "STL verdict so far (stt_env.stl.monitor): the T-RAS part and every spec clause on the "
                      "samples seen, never unsafe, no agent contact (bool; equals tras_satisfied without a spec)",
    "spec_robustness": "STL space robustness so far (m) of the T-RAS part and the spec clauses; -inf before t_c",
    "steps": "steps taken this episode",
}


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
    spec_satisfied: np.ndarray | None = None  # set by the core's STL monitor
    spec_robustness: np.ndarray | None = None

    @property
    def tube_violation(self) -> np.ndarray:
        """``~in_tube``."""
        return ~self.in_tube

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Every key of :data:`INFO_FIELDS` as an (S, M) array."""
        M = self.in_tube.shape[1]
        out = {}
        for key in INFO_FIELDS:
            value = getattr(self, key)
            out[key] = np.repeat(value[:, None], M, axis=1) if value.ndim == 1 else value
        return out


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
        tube_depth = last_axis_max(np.maximum(tube_lo - pos, pos - tube_hi))
        in_tube = tube_depth < 0.0
        target_depth = last_axis_max(np.maximum(self.target_lo - pos, pos - self.target_hi))
        in_target = target_depth <= 0.0
        # clearance to each unsafe box: Euclidean outside, minus the depth to the nearest face inside
        g = self.geometry
        if g.n_boxes:
            lo, hi, active = g.boxes_at(t)
            per = np.maximum(lo[:, None] - pos[:, :, None], pos[:, :, None] - hi[:, None])  # (S, M, K, dim)
            gap = np.maximum(per, 0.0)
            outside = last_axis_norm(gap)
            deepest = last_axis_max(per)
            clearance = np.where(deepest > 0.0, outside, deepest) - self.radius
            # a centre resting on the inflated face (physics leaves it within 1e-9 m) is not unsafe
            unsafe = np.any((clearance < -contacts.CONTACT_TOLERANCE) & active[:, None, :], axis=-1)
        else:
            clearance, active = np.zeros((S, M, 0)), np.zeros((S, 0), bool)
            unsafe = np.zeros((S, M), bool)
        unsafe |= contact == contacts.OBSTACLE
        sep = g.agent_pairs.nearest(last_axis_norm(g.agent_pairs.differences(pos))) - 2.0 * self.radius
        touched = contact != contacts.NONE
        idx = env_ids
        if not first:
            stats.tube_violations[idx] += ~in_tube
            stats.collisions[idx] += touched
            stats.agent_collisions[idx] += contact == contacts.AGENT
            stats.unsafe_steps[idx] += unsafe
            stats.effort[idx] += effort
        stats.min_separation[idx] = np.minimum(stats.min_separation[idx], sep)
        new = in_target & ~stats.reached[idx]
        stats.reach_time[idx] = np.where(new, t[:, None], stats.reach_time[idx])
        stats.reached[idx] |= in_target
        at_horizon = steps == self.horizon_steps
        after = steps > self.horizon_steps
        ok = stats.target_ok[idx]
        stats.target_ok[idx] = np.where(at_horizon[:, None], in_target, np.where(after[:, None], ok & in_target, ok))
        dist_target = self.distance(pos)
        progress = stats.distance[idx] - dist_target
        stats.distance[idx] = dist_target
        c_col = touched.astype(float)
        c_uns = unsafe.astype(float)
        c_tub = (~in_tube).astype(float)
        return StepScore(
            t=t, in_tube=in_tube, tube_margin=-tube_depth, in_target=in_target,
            reached=stats.reached[idx].copy(), reach_time=stats.reach_time[idx].copy(),
            contact=contact.astype(np.int64), contact_with=contact_with.astype(np.int64), unsafe=unsafe,
            min_separation=sep, cost=np.maximum(np.maximum(c_col, c_uns), c_tub),
            cost_collision=c_col, cost_unsafe=c_uns, cost_tube=c_tub, effort=effort,
            tube_violations=stats.tube_violations[idx].copy(), collisions=stats.collisions[idx].copy(),
            agent_collisions=stats.agent_collisions[idx].copy(), unsafe_steps=stats.unsafe_steps[idx].copy(),
            episode_min_separation=stats.min_separation[idx].copy(), episode_effort=stats.effort[idx].copy(),
            tras_satisfied=stats.target_ok[idx] & (stats.unsafe_steps[idx] == 0) & (stats.agent_collisions[idx] == 0),
            steps=np.asarray(steps).copy(), distance=dist_target, progress=progress,
            initial_distance=stats.initial_distance[idx].copy(), at_horizon=at_horizon,
            at_end=steps == self.task_steps, clearance=clearance, active=active,
        )


def shaped_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The shaped reward of a step, (S, M) (see the module docstring)."""
    r = PROGRESS_WEIGHT * score.progress
    r = r - COLLISION_PENALTY * (score.contact != contacts.NONE)
    r = r - UNSAFE_PENALTY * score.unsafe
    return r + TARGET_BONUS * (score.at_horizon[:, None] & score.in_target)


def dense_reward(score: StepScore, task_steps: int) -> np.ndarray:
    """The scale-balanced dense reward of a step, (S, M) (see the module docstring)."""
    per_step = 1.0 / max(int(task_steps), 1)
    r = score.progress / np.maximum(score.initial_distance, 1e-9)
    r = r - per_step * ((score.contact != contacts.NONE) + score.unsafe + ~score.in_tube)
    return r + 1.0 * (score.at_horizon[:, None] & score.in_target)


def sparse_reward(score: StepScore, task_steps: int | None = None) -> np.ndarray:
    """The T-RAS reward, (S, M): 1 at the task's last step when the agent's task was met, else 0."""
    return (score.at_end[:, None] & score.tras_satisfied).astype(float)


#: Reward name -> function(score, task_steps) -> (S, M) array.
REWARDS = {"dense": dense_reward, "shaped": shaped_reward, "sparse": sparse_reward}
