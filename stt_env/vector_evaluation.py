"""Episodes of a policy on the vector env: the records of :func:`stt_env.evaluate` with ``num_envs``.

Slot b of a :class:`~stt_env.vector.STTVectorEnv` (``autoreset=False``) runs one episode
after another; episode i is reset with seed ``seed + i``, as in the single-env path, and
its :class:`~stt_env.evaluation.EpisodeRecord` is accumulated from the info arrays in the
same order of operations, so the records are identical to ``num_envs=1``. A policy with
``act_batch(observations, episode_start)`` runs once for all slots; any other policy runs
as one fresh copy per episode, fed its slot's observations as a dict.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .dynamics.contacts import AGENT, NONE
from .environment import check_actions
from .evaluation import EpisodeRecord
from .vector import STTVectorEnv

__all__ = ["run_vector"]


class _Slot:
    """One slot's running episode: its record, policy copy and accumulators."""

    def __init__(self, index: int, seed: int, M: int) -> None:
        self.rec = EpisodeRecord(index=index, seed=seed)
        self.policy: Any = None
        self.effort = np.zeros(M)
        self.out_of_tube = 0
        self.agent_steps = 0
        self.last: dict[str, np.ndarray] | None = None
        self.positions: list | None = None


def run_vector(
    factory: Callable[[], Any], scenario, episodes: int, seed: int, num_envs: int, record: bool,
    env_options: dict, progress: Any = None,
) -> list[EpisodeRecord]:
    """Records of ``episodes`` episodes of ``factory()`` policies on ``num_envs`` slots (see the module)."""
    n = min(int(num_envs), episodes)
    venv = STTVectorEnv(scenario, n, autoreset=False, **env_options)
    names = venv.possible_agents
    M = len(names)
    lay = venv.observation_layout()["position"]
    dim = venv.single_action_space.shape[0]
    shared = factory()
    native = hasattr(shared, "act_batch")
    shared_error = None
    if native:
        try:
            shared.reset(venv)
        except Exception as exc:  # noqa: BLE001 - reported on every episode
            shared_error = f"policy.reset: {type(exc).__name__}: {exc}"
    slots: list[_Slot | None] = [None] * n
    records: list[EpisodeRecord] = []
    obs = np.zeros((n, M) + venv.single_observation_space.shape, dtype=np.float32)
    starting = np.zeros(n, dtype=bool)
    next_episode = 0

    def start(b: int) -> None:
        nonlocal next_episode
        if next_episode >= episodes:
            slots[b] = None
            return
        i = next_episode
        next_episode += 1
        slot = _Slot(i, seed + i, M)
        o, _ = venv.reset_envs([b], [seed + i])
        obs[b] = o[0]
        pos = o[0][:, lay].astype(float)
        slot.positions = [pos] if record else None
        slot.rec.started_in_start = all(scenario.agents[j].start.contains(pos[j], tol=1e-9) for j in range(M))
        if native:
            slot.rec.error = shared_error
            starting[b] = True
        else:
            slot.policy = factory()
            try:
                slot.policy.reset(venv)
            except Exception as exc:  # noqa: BLE001
                slot.rec.error = f"policy.reset: {type(exc).__name__}: {exc}"
        slots[b] = slot
        if slot.rec.error is not None:
            finish(b)

    def finish(b: int) -> None:
        slot = slots[b]
        rec = slot.rec
        last = slot.last
        for j, a in enumerate(names):
            rec.reached[a] = bool(last["reached"][j]) if last is not None else False
            t_reach = float(last["reach_time"][j]) if last is not None else float("nan")
            rec.reach_time[a] = t_reach if np.isfinite(t_reach) else None
        rec.effort = float(np.mean(slot.effort))
        rec.out_of_tube_fraction = slot.out_of_tube / slot.agent_steps if slot.agent_steps else 0.0
        satisfied = bool(np.all(last["tras_satisfied"])) if last is not None else False
        rec.tras_success = bool(
            rec.error is None and rec.started_in_start and satisfied and rec.collisions == 0 and rec.unsafe_steps == 0
        )
        if slot.positions is not None:
            rec.trajectory = np.stack(slot.positions)
        records.append(rec)
        if progress is not None:
            progress.update(1)
        start(b)

    for b in range(n):
        start(b)
    while any(s is not None for s in slots):
        live = [b for b in range(n) if slots[b] is not None]
        actions = np.zeros((n, M, dim))
        failed: list[int] = []
        if native:
            try:
                batch = shared.act_batch(obs, episode_start=starting.copy())
                starting[:] = False
            except Exception as exc:  # noqa: BLE001 - every running episode fails with it
                for b in live:
                    slots[b].rec.error = f"policy.act (step {slots[b].rec.steps}): {type(exc).__name__}: {exc}"
                    failed.append(b)
                batch = None
            if batch is not None:
                arr = np.asarray(batch)
                ok_shape = arr.shape == actions.shape and arr.dtype.kind in "fiu"
                finite = np.isfinite(arr).all(axis=(1, 2)) if ok_shape else np.zeros(n, bool)
                for b in live:
                    if b in failed:
                        continue
                    if ok_shape and finite[b]:
                        actions[b] = arr[b]
                        continue
                    row = arr[b] if arr.ndim >= 1 and arr.shape[0] == n else arr
                    try:
                        actions[b] = check_actions({a: row[j] for j, a in enumerate(names)}, names, dim)
                    except Exception as exc:  # noqa: BLE001 - the policy's fault, as in env.step
                        slots[b].rec.error = f"env.step (step {slots[b].rec.steps}): {type(exc).__name__}: {exc}"
                        failed.append(b)
        else:
            for b in live:
                slot = slots[b]
                try:
                    act = slot.policy.act(dict(zip(names, obs[b])))
                except Exception as exc:  # noqa: BLE001
                    slot.rec.error = f"policy.act (step {slot.rec.steps}): {type(exc).__name__}: {exc}"
                    failed.append(b)
                    continue
                try:
                    actions[b] = check_actions(act, names, dim)
                except Exception as exc:  # noqa: BLE001
                    slot.rec.error = f"env.step (step {slot.rec.steps}): {type(exc).__name__}: {exc}"
                    failed.append(b)
        for b in failed:
            finish(b)
        live = [b for b in live if b not in failed and slots[b] is not None and slots[b].rec.error is None]
        if not live:
            continue
        new_obs, rewards, terminations, truncations, infos = venv.step(actions)
        obs[live] = new_obs[live]
        contact = infos["contact"]
        for b in live:
            slot = slots[b]
            rec = slot.rec
            rec.steps += 1
            if slot.positions is not None:
                slot.positions.append(new_obs[b][:, lay].astype(float))
            slot.agent_steps += M
            slot.out_of_tube += int(np.count_nonzero(~infos["in_tube"][b]))
            rec.contacts += int(np.count_nonzero(contact[b] != NONE))
            rec.collisions += int(np.count_nonzero(contact[b] == AGENT))
            rec.unsafe_steps += int(np.count_nonzero(infos["unsafe"][b]))
            slot.effort += infos["effort"][b]
            rec.min_separation = min(rec.min_separation, float(infos["min_separation"][b].min()))
            for j in range(M):
                rec.cost += float(infos["cost"][b, j])
            rec.reward += float(sum(rewards[b].tolist()))
            slot.last = {k: infos[k][b] for k in ("reached", "reach_time", "tras_satisfied")}
        for b in live:
            if terminations[b].any() or truncations[b].any():
                finish(b)
    venv.close()
    records.sort(key=lambda r: r.index)
    return records
