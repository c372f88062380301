"""The rollout engine: seeded episodes of a policy, scored as records (:mod:`stt_env.results`).

Every episode is scored by one :class:`EpisodeAccumulator` fed per-step arrays over agents.
:func:`run_vector` runs episodes on the vector core (:class:`~stt_env.vector.STTVectorEnv`,
``autoreset=False``): slot b runs one episode after another, episode i reset with seed
``seed + i``; the single-env case is ``num_envs = 1`` of it. A policy with
``act_batch(observations, episode_start)`` runs once for all slots; any other policy runs as
one fresh copy per episode, fed its slot's observations as a dict. :func:`run_episode` is the
adapter for any other PettingZoo parallel env (an ``env_fn``, a step callback for rendering):
it turns the per-agent info dicts into the same arrays. :class:`RolloutTask` is the picklable
unit of work every execution backend (:mod:`stt_env.execution`) runs.

A policy that raises, or whose action the environment rejects, fails only its own episode;
the error string is kept in :attr:`EpisodeRecord.error`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .dynamics.contacts import AGENT, NONE
from .environment import check_actions
from .policy_registry import resolve_policy
from .results import EpisodeRecord
from .scenarios import Scenario
from .vector import STTVectorEnv

__all__ = ["EpisodeAccumulator", "run_episode", "run_vector", "RolloutTask"]


class EpisodeAccumulator:
    """The running score of one episode of ``names`` (M agents); :meth:`finish` gives the record.

    Attributes
    ----------
    record : EpisodeRecord
        The record being filled (``error`` is set by the caller, the start check through
        :meth:`set_started`).
    """

    def __init__(
        self, index: int, seed: int, names: Sequence[str], record_positions: bool = False
    ) -> None:
        self.record = EpisodeRecord(index=index, seed=seed)
        self.names = list(names)
        M = len(self.names)
        self.effort = np.zeros(M)
        self.out_of_tube = 0
        self.agent_steps = 0
        self.reached = np.zeros(M, dtype=bool)
        self.reach_time = np.full(M, np.nan)
        self.in_target = np.zeros(M, dtype=bool)
        self.tras: list[bool | None] = [None] * M
        self.started = np.ones(M, dtype=bool)
        self.harmed = np.zeros(M, dtype=bool)  # in an agent collision or unsafe at some step
        self.positions: list[np.ndarray] | None = [] if record_positions else None

    def set_started(self, in_start: Sequence[bool]) -> None:
        """Whether each agent's initial position lies in its start box (M,)."""
        self.started = np.asarray(in_start, dtype=bool).reshape(len(self.names))
        self.record.started_in_start = bool(np.all(self.started))

    def add_positions(self, positions: np.ndarray) -> None:
        """Positions (M, dim), m, NaN for agents no longer present (kept when recording)."""
        if self.positions is not None:
            self.positions.append(np.asarray(positions, dtype=float))

    def add_step(self, rows: Sequence[int], info: Mapping[str, np.ndarray], reward: float) -> None:
        """One env step of the agents ``rows`` (indices into ``names``).

        ``info`` holds arrays over ``rows``: ``in_tube``, ``contact``, ``unsafe``, ``effort``,
        ``min_separation``, ``cost``, ``reached``, ``reach_time``, ``in_target`` and
        ``tras_satisfied`` (``None`` where the env has no verdict); ``reward`` is the step's
        sum over agents.
        """
        rec = self.record
        rec.steps += 1
        self.agent_steps += len(rows)
        self.out_of_tube += int(np.count_nonzero(~np.asarray(info["in_tube"], dtype=bool)))
        contact = np.asarray(info["contact"])
        rec.contacts += int(np.count_nonzero(contact != NONE))
        rec.collisions += int(np.count_nonzero(contact == AGENT))
        unsafe = np.asarray(info["unsafe"], dtype=bool)
        rec.unsafe_steps += int(np.count_nonzero(unsafe))
        rows = list(rows)
        self.harmed[rows] |= (contact == AGENT) | unsafe
        self.effort[rows] += np.asarray(info["effort"], dtype=float)
        if len(rows):
            rec.min_separation = min(rec.min_separation, float(np.min(info["min_separation"])))
        for c in np.asarray(info["cost"], dtype=float):
            rec.cost += float(c)
        rec.reward += float(reward)
        self.reached[rows] = info["reached"]
        self.reach_time[rows] = info["reach_time"]
        self.in_target[rows] = info["in_target"]
        for k, j in enumerate(rows):
            v = info["tras_satisfied"][k]
            self.tras[j] = None if v is None else bool(v)

    def finish(self) -> EpisodeRecord:
        """The finished record: per-agent reach, effort, tube fraction and the T-RAS verdicts."""
        rec = self.record
        for j, a in enumerate(self.names):
            rec.reached[a] = bool(self.reached[j])
            t = float(self.reach_time[j])
            rec.reach_time[a] = t if math.isfinite(t) else None
        rec.effort = float(np.mean(self.effort))
        rec.out_of_tube_step_share = (
            self.out_of_tube / self.agent_steps if self.agent_steps else 0.0
        )
        if all(v is not None for v in self.tras):  # the env's own verdict (target at t_c and after)
            satisfied = np.array(self.tras, dtype=bool)
        else:  # an env without one: in the target at the last step
            satisfied = self.in_target
        # agent j's T-RAS: started in S, its task met, never unsafe nor in an agent collision
        agents = (rec.error is None) & self.started & satisfied & ~self.harmed
        rec.tras_agents = {a: bool(agents[j]) for j, a in enumerate(self.names)}
        rec.tras_success = bool(
            rec.error is None
            and rec.started_in_start
            and np.all(satisfied)
            and rec.collisions == 0
            and rec.unsafe_steps == 0
        )
        if self.positions is not None:
            rec.trajectory = np.stack(self.positions)
        return rec


# -- any PettingZoo parallel env ----------------------------------------------------------
def _position(env: Any, agent: str, obs: np.ndarray) -> np.ndarray:
    return np.asarray(obs[env.observation_layout(agent)["position"]], dtype=float)


def _info_arrays(infos: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The per-agent info dicts of one step as the arrays of :meth:`EpisodeAccumulator.add_step`."""
    rows = list(infos.values())
    reach = [i.get("reach_time") for i in rows]
    return {
        "in_tube": np.array([bool(i.get("in_tube", True)) for i in rows], dtype=bool),
        "contact": np.array([int(i.get("contact", NONE)) for i in rows], dtype=np.int64),
        "unsafe": np.array([bool(i.get("unsafe", False)) for i in rows], dtype=bool),
        "effort": np.array([float(i.get("effort", 0.0)) for i in rows]),
        "min_separation": np.array([float(i.get("min_separation", math.inf)) for i in rows]),
        "cost": np.array([float(i.get("cost", 0.0)) for i in rows]),
        "reached": np.array([bool(i.get("reached", False)) for i in rows], dtype=bool),
        "reach_time": np.array([math.nan if t is None else float(t) for t in reach]),
        "in_target": np.array([bool(i.get("in_target", False)) for i in rows], dtype=bool),
        "tras_satisfied": [i.get("tras_satisfied") for i in rows],
    }


def run_episode(
    env: Any,
    policy: Any,
    scenario: Scenario,
    index: int,
    seed: int,
    record_trajectory: bool = False,
    callback: Callable[[Any, int], None] | None = None,
) -> EpisodeRecord:
    """One episode of ``policy`` on a PettingZoo parallel ``env`` from ``env.reset(seed=seed)``.

    ``callback(env, step)`` is called after the reset (step 0) and after every step
    (e.g. to render frames).
    """
    names = scenario.agent_names
    index_of = {a: j for j, a in enumerate(names)}
    acc = EpisodeAccumulator(index, seed, names, record_trajectory)
    rec = acc.record
    obs, _ = env.reset(seed=seed)

    def snapshot(current: Mapping[str, np.ndarray]) -> None:
        if acc.positions is not None:
            row = np.full((len(names), scenario.dim), np.nan)
            for a in current:
                if a in index_of:
                    row[index_of[a]] = _position(env, a, current[a])
            acc.add_positions(row)

    snapshot(obs)
    if callback is not None:
        callback(env, 0)
    acc.set_started(
        [
            a in obs and scenario.agent(a).start.contains(_position(env, a, obs[a]), tol=1e-9)
            for a in names
        ]
    )
    try:
        policy.reset(env)
    except Exception as exc:  # noqa: BLE001 - any policy failure is this episode's result
        rec.error = f"policy.reset: {type(exc).__name__}: {exc}"
    cap = int(getattr(env, "max_cycles", scenario.horizon_steps)) + 1
    while rec.error is None and env.agents and rec.steps < cap:
        try:
            actions = policy.act(obs)
        except Exception as exc:  # noqa: BLE001
            rec.error = f"policy.act (step {rec.steps}): {type(exc).__name__}: {exc}"
            break
        try:
            obs, rewards, _, _, infos = env.step(actions)
        except Exception as exc:  # noqa: BLE001 - malformed actions are the policy's fault
            rec.error = f"env.step (step {rec.steps}): {type(exc).__name__}: {exc}"
            break
        acc.add_step([index_of[a] for a in infos], _info_arrays(infos), sum(rewards.values()))
        snapshot(obs)
        if callback is not None:
            callback(env, rec.steps)
    return acc.finish()


# -- the vector core ----------------------------------------------------------------------
_VECTOR_INFO = (
    "in_tube",
    "contact",
    "unsafe",
    "effort",
    "min_separation",
    "cost",
    "reached",
    "reach_time",
    "in_target",
    "tras_satisfied",
)


class _Slot:
    """One slot's running episode: its accumulator and policy copy."""

    def __init__(self, acc: EpisodeAccumulator) -> None:
        self.acc = acc
        self.rec = acc.record
        self.policy: Any = None


def run_vector(
    factory: Callable[[], Any],
    scenario: Scenario,
    episodes: int,
    seed: int,
    num_envs: int,
    record: bool,
    env_options: Mapping[str, Any],
    progress: Any = None,
    first_index: int = 0,
) -> list[EpisodeRecord]:
    """Records of episodes ``first_index .. first_index + episodes - 1`` on ``num_envs`` slots.

    Episode ``i`` is reset with seed ``seed + i``; the records come back sorted by index.
    """
    n = min(int(num_envs), episodes)
    venv = STTVectorEnv(scenario, n, autoreset=False, **env_options)
    names = venv.possible_agents
    M = len(names)
    rows = list(range(M))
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
        i = first_index + next_episode
        next_episode += 1
        slot = _Slot(EpisodeAccumulator(i, seed + i, names, record))
        o, _ = venv.reset_envs([b], [seed + i])
        obs[b] = o[0]
        pos = o[0][:, lay].astype(float)
        slot.acc.add_positions(pos)
        slot.acc.set_started(
            [scenario.agents[j].start.contains(pos[j], tol=1e-9) for j in range(M)]
        )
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
        records.append(slots[b].acc.finish())
        if progress is not None:
            progress.update(1)
        start(b)

    def fail(b: int, where: str, exc: Exception) -> None:
        slots[b].rec.error = f"{where} (step {slots[b].rec.steps}): {type(exc).__name__}: {exc}"
        failed.append(b)

    try:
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
                        fail(b, "policy.act", exc)
                    batch = None
                if batch is not None:
                    arr = np.asarray(batch)
                    ok_shape = arr.shape == actions.shape and arr.dtype.kind in "fiu"
                    finite = np.isfinite(arr).all(axis=(1, 2)) if ok_shape else np.zeros(n, bool)
                    for b in live:
                        if ok_shape and finite[b]:
                            actions[b] = arr[b]
                            continue
                        row = arr[b] if arr.ndim >= 1 and arr.shape[0] == n else arr
                        try:
                            actions[b] = check_actions(
                                {a: row[j] for j, a in enumerate(names)}, names, dim
                            )
                        except Exception as exc:  # noqa: BLE001 - the policy's fault, as in env.step
                            fail(b, "env.step", exc)
            else:
                for b in live:
                    try:
                        act = slots[b].policy.act(dict(zip(names, obs[b])))
                    except Exception as exc:  # noqa: BLE001
                        fail(b, "policy.act", exc)
                        continue
                    try:
                        actions[b] = check_actions(act, names, dim)
                    except Exception as exc:  # noqa: BLE001
                        fail(b, "env.step", exc)
            for b in failed:
                finish(b)
            live = [
                b
                for b in live
                if b not in failed and slots[b] is not None and slots[b].rec.error is None
            ]
            if not live:
                continue
            new_obs, rewards, terminations, truncations, infos = venv.step(actions)
            obs[live] = new_obs[live]
            for b in live:
                slot = slots[b]
                slot.acc.add_step(
                    rows, {k: infos[k][b] for k in _VECTOR_INFO}, sum(rewards[b].tolist())
                )
                slot.acc.add_positions(new_obs[b][:, lay])
            for b in live:
                if terminations[b].any() or truncations[b].any():
                    finish(b)
    finally:
        venv.close()
    records.sort(key=lambda r: r.index)
    return records


# -- the unit of work of every backend ----------------------------------------------------
@dataclass(frozen=True)
class RolloutTask:
    """Picklable description of an evaluation; :meth:`run` plays a contiguous chunk of its episodes.

    Attributes
    ----------
    policy : Any
        The policy spec (name, import path, class or object; see
        :func:`~stt_env.policy_registry.resolve_policy`), resolved in the process that runs.
    scenario : Scenario
    seed : int
        Episode ``i`` is reset with ``seed + i``.
    env_fn : callable or None
        ``env_fn(scenario, **env_options) -> ParallelEnv``; ``None``: the vector core.
    env_options : dict
    record : bool
        Keep each episode's trajectory.
    num_envs : int
        Slots of the vector core (``env_fn=None``).
    """

    policy: Any
    scenario: Scenario
    seed: int
    env_fn: Callable[..., Any] | None = None
    env_options: Mapping[str, Any] = field(default_factory=dict)
    record: bool = False
    num_envs: int = 1

    def run(self, indices: Sequence[int], progress: Any = None) -> list[EpisodeRecord]:
        """Records of episodes ``indices`` (contiguous, ascending) with a fresh policy each."""
        indices = [int(i) for i in indices]
        if not indices:
            return []
        factory = resolve_policy(self.policy)
        if self.env_fn is None:
            return run_vector(
                factory,
                self.scenario,
                len(indices),
                self.seed,
                self.num_envs,
                self.record,
                dict(self.env_options),
                progress,
                first_index=indices[0],
            )
        env = self.env_fn(self.scenario, **self.env_options)
        records = []
        try:
            for i in indices:
                records.append(
                    run_episode(env, factory(), self.scenario, i, self.seed + i, self.record)
                )
                if progress is not None:
                    progress.update(1)
        finally:
            close = getattr(env, "close", None)
            if close is not None:
                close()
        return records
