"""Compiled episode ends: :meth:`stt_env.core.BatchCore.agent_episode_ends`, one flag per env
and agent, as the vector env returns them."""

from __future__ import annotations

from numba import njit

__all__ = ["episode_ends"]


@njit(cache=True, _nrt=False)
def episode_ends(steps, max_cycles, task_steps, terminated, truncated):
    """``terminated`` / ``truncated`` (B, M) := per env (repeated over agents) whether its
    episode ended after ``steps`` (B,) steps: at ``max_cycles``, as a termination when the
    task's last step ``task_steps`` is reached by then, else as a truncation. Returns whether
    any env ended."""
    B, M = terminated.shape
    ended = False
    for b in range(B):
        over = steps[b] >= max_cycles
        term = over and steps[b] >= task_steps
        trunc = over and not term
        ended = ended or over
        for i in range(M):
            terminated[b, i] = term
            truncated[b, i] = trunc
    return ended
