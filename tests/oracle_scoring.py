"""The numpy scoring and rewards that :mod:`stt_env.kernels.scoring` replaced: the test oracle.

``score(scorer, ...)`` is the former ``Scorer.score`` (same arguments after ``scorer``);
the rewards are the former ``dense_reward``, ``shaped_reward`` and ``sparse_reward``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from stt_env.dynamics import contacts
from stt_env.geometry import last_axis_max, last_axis_norm
from stt_env.scoring import (
    COLLISION_PENALTY,
    PROGRESS_WEIGHT,
    TARGET_BONUS,
    UNSAFE_PENALTY,
    EpisodeStats,
)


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
) -> SimpleNamespace:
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
        per = np.maximum(
            lo[:, None] - pos[:, :, None], pos[:, :, None] - hi[:, None]
        )  # (S, M, K, dim)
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
    stats.target_ok[idx] = np.where(
        at_horizon[:, None], in_target, np.where(after[:, None], ok & in_target, ok)
    )
    dist_target = self.distance(pos)
    progress = stats.distance[idx] - dist_target
    stats.distance[idx] = dist_target
    c_col = touched.astype(float)
    c_uns = unsafe.astype(float)
    c_tub = (~in_tube).astype(float)
    return SimpleNamespace(
        t=t,
        in_tube=in_tube,
        tube_margin=-tube_depth,
        in_target=in_target,
        reached=stats.reached[idx].copy(),
        reach_time=stats.reach_time[idx].copy(),
        contact=contact.astype(np.int64),
        contact_with=contact_with.astype(np.int64),
        unsafe=unsafe,
        min_separation=sep,
        cost=np.maximum(np.maximum(c_col, c_uns), c_tub),
        cost_collision=c_col,
        cost_unsafe=c_uns,
        cost_tube=c_tub,
        effort=effort,
        tube_violations=stats.tube_violations[idx].copy(),
        collisions=stats.collisions[idx].copy(),
        agent_collisions=stats.agent_collisions[idx].copy(),
        unsafe_steps=stats.unsafe_steps[idx].copy(),
        episode_min_separation=stats.min_separation[idx].copy(),
        episode_effort=stats.effort[idx].copy(),
        tras_satisfied=stats.target_ok[idx]
        & (stats.unsafe_steps[idx] == 0)
        & (stats.agent_collisions[idx] == 0),
        steps=np.asarray(steps).copy(),
        distance=dist_target,
        progress=progress,
        initial_distance=stats.initial_distance[idx].copy(),
        at_horizon=at_horizon,
        at_end=steps == self.task_steps,
        clearance=clearance,
        active=active,
    )


def shaped_reward(score, task_steps: int | None = None) -> np.ndarray:
    """The shaped reward of a step, (S, M) (see the module docstring)."""
    r = PROGRESS_WEIGHT * score.progress
    r = r - COLLISION_PENALTY * (score.contact != contacts.NONE)
    r = r - UNSAFE_PENALTY * score.unsafe
    return r + TARGET_BONUS * (score.at_horizon[:, None] & score.in_target)


def dense_reward(score, task_steps: int) -> np.ndarray:
    """The scale-balanced dense reward of a step, (S, M) (see the module docstring)."""
    per_step = 1.0 / max(int(task_steps), 1)
    r = score.progress / np.maximum(score.initial_distance, 1e-9)
    r = r - per_step * ((score.contact != contacts.NONE) + score.unsafe + ~score.in_tube)
    return r + 1.0 * (score.at_horizon[:, None] & score.in_target)


def sparse_reward(score, task_steps: int | None = None) -> np.ndarray:
    """The T-RAS reward, (S, M): 1 at the task's last step when the agent's task was met, else 0."""
    return (score.at_end[:, None] & score.tras_satisfied).astype(float)
