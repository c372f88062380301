"""Score any policy on a scenario: seeded rollouts, per-episode records and a summary.

``evaluate(policy, scenario, episodes, seed, workers)`` runs episode ``i`` with
``env.reset(seed=seed + i)`` on a fresh copy of the policy, so results depend only on
the seeds: ``workers > 1`` (processes; "fork" on Linux, else "spawn"), ``num_envs > 1`` (the
vector env) and ``backend="ray"`` (Ray tasks, :mod:`stt_env.ray_backend`) give exactly the
records of ``workers = 1``. A policy that raises, or whose action the environment rejects, fails
only its own episode; the error string is kept in :attr:`EpisodeRecord.error`.

Metrics are read from the environment's per-step ``info`` (the info keys in
docs/environment.md): ``in_tube``, ``in_target``, ``reached``, ``reach_time``, ``contact`` (a contact
code of :mod:`stt_env.dynamics.contacts`: 4 = another agent), ``unsafe``,
``min_separation``, ``effort``, ``cost`` and, at the last step, ``tras_satisfied``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .dynamics.contacts import AGENT, NONE
from .policy_registry import policy_label, resolve_policy
from .scenarios import Scenario, get_scenario

__all__ = ["evaluate", "EvalResult", "EpisodeRecord", "resolve_policy", "policy_label", "SUMMARY_FIELDS", "BACKENDS"]

#: Where :func:`evaluate` runs the episodes, with the meaning of ``workers`` there.
BACKENDS = {
    "local": "this process (workers=1, or num_envs>1 on the vector env) or a pool of workers processes",
    "ray": "Ray tasks, 2 x workers chunks of episodes (each on the vector env with num_envs>1), on the "
           "cluster the caller connected to with ray.init(address=...) or a local Ray with num_cpus=workers",
}

#: Summary keys in table order, with their meaning.
SUMMARY_FIELDS = {
    "episodes": "episodes run",
    "errors": "episodes ended by a policy or action error",
    "tras_success_rate": "episodes where every agent started in S, was in T at t_c, never unsafe, no collision",
    "collision_rate": "episodes with at least one inter-agent collision",
    "contact_rate": "episodes where some agent touched anything (agent, wall or unsafe box)",
    "unsafe_rate": "episodes with at least one unsafe step (within r of, or touching, an active unsafe box)",
    "reach_rate": "agents (over all episodes) that were in their target at some step",
    "reach_time_mean": "mean first time in the target (s), reached agents only",
    "reach_time_p95": "95th percentile of the reach time (s)",
    "out_of_tube_fraction": "agent-steps outside the reference tube",
    "effort_mean": "mean per agent of sum |u|^2 dt per episode",
    "min_separation": "smallest min_separation reported in any episode (m)",
    "cost_mean": "mean per episode of the summed safety cost",
}


# -- records ----------------------------------------------------------------------------
@dataclass
class EpisodeRecord:
    """The outcome of one episode.

    Attributes
    ----------
    index, seed : int
        Episode number and the seed given to ``env.reset``.
    tras_success : bool
        Every agent started in its start box, was in its target at the last step,
        was never unsafe, and no collision happened (and the episode had no error).
    started_in_start : bool
        Every agent's initial position lies in its start box.
    collisions : int
        Agent-steps in collision with another agent (``info["contact"] == 4``).
    contacts : int
        Agent-steps touching anything (``info["contact"] != 0``: agents, walls, boxes).
    unsafe_steps : int
        Agent-steps with ``info["unsafe"]`` true.
    reached : dict of str to bool
        ``info["reached"]`` of each agent at its last step.
    reach_time : dict of str to float or None
        First time in the target (s), ``None`` when never reached.
    out_of_tube_fraction : float
        Fraction of agent-steps with ``info["in_tube"]`` false.
    effort : float
        Sum over steps of ``info["effort"]``, averaged over agents.
    min_separation : float
        Smallest ``info["min_separation"]`` over agents and steps (m); ``inf`` if none.
    cost, reward : float
        Sums over agents and steps of ``info["cost"]`` and the rewards.
    steps : int
        Environment steps taken.
    error : str or None
        ``"<where>: <ExceptionType>: <message>"`` when the policy or the env raised.
    trajectory : ndarray or None, shape (steps+1, M, dim)
        Agent positions (m) after reset and after every step (NaN once an agent is
        done), when requested with ``record_trajectories=True``.
    """

    index: int
    seed: int
    tras_success: bool = False
    started_in_start: bool = False
    collisions: int = 0
    contacts: int = 0
    unsafe_steps: int = 0
    reached: dict = field(default_factory=dict)
    reach_time: dict = field(default_factory=dict)
    out_of_tube_fraction: float = 0.0
    effort: float = 0.0
    min_separation: float = math.inf
    cost: float = 0.0
    reward: float = 0.0
    steps: int = 0
    error: str | None = None
    trajectory: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        """JSON-ready dict (without the trajectory)."""
        d = asdict(self)
        d.pop("trajectory")
        return d


@dataclass
class EvalResult:
    """Records and summary of :func:`evaluate`.

    Attributes
    ----------
    policy : str
        Label of the policy (registry name, import path or class name).
    scenario : str
        Scenario name.
    records : list of EpisodeRecord
        One per episode, in seed order.
    """

    policy: str
    scenario: str
    records: list[EpisodeRecord]

    @property
    def summary(self) -> dict[str, float]:
        """Aggregate metrics; keys and meanings in :data:`SUMMARY_FIELDS`."""
        return summarize(self.records)

    def to_dict(self) -> dict:
        """JSON-ready dict: policy, scenario, summary and every record."""
        return {
            "policy": self.policy,
            "scenario": self.scenario,
            "summary": self.summary,
            "records": [r.to_dict() for r in self.records],
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """JSON text (``inf``/``nan`` written as ``null``); also written to ``path`` when given."""
        text = json.dumps(_finite(self.to_dict()), indent=1) + "\n"
        if path is not None:
            Path(path).write_text(text)
        return text

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"EvalResult(policy={self.policy!r}, scenario={self.scenario!r}, episodes={s['episodes']}, "
            f"tras_success_rate={s['tras_success_rate']:.3g}, errors={s['errors']})"
        )


def _finite(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def summarize(records: Sequence[EpisodeRecord]) -> dict[str, float]:
    """The summary of a list of records (see :data:`SUMMARY_FIELDS`)."""
    n = len(records)
    if n == 0:
        raise ValueError("cannot summarise zero episodes")
    reach_flags = [bool(v) for r in records for v in r.reached.values()]
    times = np.array([t for r in records for t in r.reach_time.values() if t is not None], dtype=float)
    return {
        "episodes": n,
        "errors": sum(r.error is not None for r in records),
        "tras_success_rate": float(np.mean([r.tras_success for r in records])),
        "collision_rate": float(np.mean([r.collisions > 0 for r in records])),
        "contact_rate": float(np.mean([r.contacts > 0 for r in records])),
        "unsafe_rate": float(np.mean([r.unsafe_steps > 0 for r in records])),
        "reach_rate": float(np.mean(reach_flags)) if reach_flags else 0.0,
        "reach_time_mean": float(times.mean()) if times.size else math.nan,
        "reach_time_p95": float(np.percentile(times, 95)) if times.size else math.nan,
        "out_of_tube_fraction": float(np.mean([r.out_of_tube_fraction for r in records])),
        "effort_mean": float(np.mean([r.effort for r in records])),
        "min_separation": float(min(r.min_separation for r in records)),
        "cost_mean": float(np.mean([r.cost for r in records])),
    }


# -- rollouts ---------------------------------------------------------------------------
def _default_env_fn(scenario: Scenario, **options: Any) -> Any:
    from .environment import parallel_env

    return parallel_env(scenario, **options)


def _position(env: Any, agent: str, obs: np.ndarray) -> np.ndarray:
    return np.asarray(obs[env.observation_layout(agent)["position"]], dtype=float)


def run_episode(
    env: Any, policy: Any, scenario: Scenario, index: int, seed: int, record_trajectory: bool = False,
    callback: Callable[[Any, int], None] | None = None,
) -> EpisodeRecord:
    """Roll out one episode of ``policy`` on ``env`` from ``env.reset(seed=seed)``.

    ``callback(env, step)`` is called after the reset (step 0) and after every step
    (e.g. to render frames).
    """
    rec = EpisodeRecord(index=index, seed=seed)
    names = scenario.agent_names
    obs, _ = env.reset(seed=seed)
    positions = [] if record_trajectory else None

    def snapshot(current: Mapping[str, np.ndarray]) -> None:
        if positions is not None:
            row = np.full((len(names), scenario.dim), np.nan)
            for j, a in enumerate(names):
                if a in current:
                    row[j] = _position(env, a, current[a])
            positions.append(row)

    snapshot(obs)
    if callback is not None:
        callback(env, 0)
    rec.started_in_start = all(
        a in obs and scenario.agent(a).start.contains(_position(env, a, obs[a]), tol=1e-9) for a in names
    )
    last: dict[str, Mapping[str, Any]] = {}
    effort = dict.fromkeys(names, 0.0)
    out_of_tube = agent_steps = 0
    try:
        policy.reset(env)
    except Exception as exc:  # noqa: BLE001 - any policy failure is this episode's result
        rec.error = f"policy.reset: {type(exc).__name__}: {exc}"
    cap = int(getattr(env, "max_cycles", scenario.max_cycles)) + 1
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
        rec.steps += 1
        snapshot(obs)
        if callback is not None:
            callback(env, rec.steps)
        for a, info in infos.items():
            last[a] = info
            agent_steps += 1
            out_of_tube += not info.get("in_tube", True)
            contact = int(info.get("contact", NONE))
            rec.contacts += contact != NONE
            rec.collisions += contact == AGENT
            rec.unsafe_steps += bool(info.get("unsafe", False))
            effort[a] += float(info.get("effort", 0.0))
            rec.min_separation = min(rec.min_separation, float(info.get("min_separation", math.inf)))
            rec.cost += float(info.get("cost", 0.0))
        rec.reward += float(sum(rewards.values()))
    for a in names:
        info = last.get(a, {})
        rec.reached[a] = bool(info.get("reached", False))
        t_reach = info.get("reach_time")
        rec.reach_time[a] = None if t_reach is None or not math.isfinite(float(t_reach)) else float(t_reach)
    rec.effort = float(np.mean(list(effort.values())))
    rec.out_of_tube_fraction = out_of_tube / agent_steps if agent_steps else 0.0
    verdicts = [last.get(a, {}).get("tras_satisfied") for a in names]
    if all(v is not None for v in verdicts):  # the env's own T-RAS verdict (target at t_c and after)
        satisfied = all(verdicts)
    else:
        satisfied = all(bool(last.get(a, {}).get("in_target", False)) for a in names)
    rec.tras_success = bool(
        rec.error is None and rec.started_in_start and satisfied and rec.collisions == 0 and rec.unsafe_steps == 0
    )
    if positions is not None:
        rec.trajectory = np.stack(positions)
    return rec


def _run_chunk(
    spec: Any, scenario: Scenario, indices: Sequence[int], seed: int, env_fn: Callable | None,
    env_options: Mapping[str, Any], record: bool,
) -> list[EpisodeRecord]:
    """Episodes ``indices`` with one env and a fresh policy each (a worker task)."""
    factory = resolve_policy(spec)
    env = (env_fn or _default_env_fn)(scenario, **env_options)
    try:
        return [run_episode(env, factory(), scenario, i, seed + i, record) for i in indices]
    finally:
        close = getattr(env, "close", None)
        if close is not None:
            close()


def _check_picklable(policy: Any, env_fn: Callable | None, where: str) -> None:
    """``TypeError`` unless the policy and the env_fn shipped to other processes pickle."""
    import pickle

    for what, obj in (("policy", policy), ("env_fn", env_fn)):
        try:
            pickle.dumps(obj)
        except Exception as exc:  # noqa: BLE001 - pickling raises several types
            raise TypeError(
                f"{where} the {what} must be picklable ({type(exc).__name__}: {exc}); define it at "
                f"module level, pass the policy as 'package.module:Name', or use workers=1 on the local backend"
            ) from None


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled, self.done = total, label, enabled, 0
        self.start = time.monotonic()
        self._draw()

    def update(self, n: int) -> None:
        self.done += n
        self._draw()
        if self.enabled and self.done >= self.total:
            sys.stderr.write("\n")
            sys.stderr.flush()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 24
        fill = int(width * self.done / max(self.total, 1))
        elapsed = time.monotonic() - self.start
        sys.stderr.write(
            f"\r{self.label:<18} [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} episodes  {elapsed:5.1f} s"
        )
        sys.stderr.flush()


def evaluate(
    policy: Any,
    scenario: Scenario | str = "omni4",
    episodes: int = 10,
    seed: int = 0,
    workers: int = 1,
    *,
    num_envs: int = 1,
    backend: str = "local",
    progress: bool | None = None,
    record_trajectories: bool = False,
    env_fn: Callable[..., Any] | None = None,
    label: str | None = None,
    **env_options: Any,
) -> EvalResult:
    """Run ``episodes`` seeded episodes of ``policy`` on ``scenario`` and score them.

    Parameters
    ----------
    policy : str, Policy, callable or class
        A registry name (``"stt"``, ``"go_to_goal"``, ``"potential_field"``, ``"cbf"``,
        ``"random"``), an import path ``"pkg.module:Name"`` or ``"file.py:Name"``, a
        Policy object (deep-copied for every episode), a plain callable
        ``obs -> actions`` or a policy class. With ``workers > 1`` or ``backend="ray"`` it
        must be picklable.
    scenario : Scenario or str
        The task (a registered name or a Scenario).
    episodes : int
        Number of episodes (>= 1); episode ``i`` resets the env with ``seed + i``.
    seed : int
        Seed of the first episode.
    workers : int
        Processes (>= 1); with ``backend="ray"``, the episodes are split into ``2 * workers``
        Ray tasks (and a local Ray started here gets ``num_cpus=workers``). Results are
        identical for any value.
    num_envs : int
        Episodes run side by side on the vector env (>= 1; with the default ``env_fn``, and
        with ``workers=1`` on the local backend, or inside each task with ``backend="ray"``);
        results are identical for any value. A policy with ``act_batch`` is called once per
        step for all of them.
    backend : {"local", "ray"}
        ``"local"`` (default): this process or a local process pool. ``"ray"``: Ray remote
        tasks (:mod:`stt_env.ray_backend`) on the cluster of an earlier
        ``ray.init(address=...)``, else on a local Ray started here with ``num_cpus=workers``
        that stays up for later calls until the interpreter exits or ``ray.shutdown()``.
        Needs ``pip install ray``. Records are identical to the local backend's.
    progress : bool, optional
        Draw a progress bar on stderr; default: when stderr is a terminal.
    record_trajectories : bool
        Keep each episode's positions in :attr:`EpisodeRecord.trajectory`.
    env_fn : callable, optional
        ``env_fn(scenario, **env_options) -> ParallelEnv``; default ``stt_env.parallel_env``.
        Must be picklable (module level) with ``workers > 1`` or ``backend="ray"``.
    label : str, optional
        Name for the result; default derived from ``policy``.
    **env_options
        Passed to the environment factory.

    Returns
    -------
    EvalResult
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {sorted(BACKENDS)}")
    if num_envs > 1 and env_fn is not None:
        raise ValueError(f"num_envs={num_envs} runs on the vector env, which has no env_fn: use num_envs=1 with env_fn")
    if num_envs > 1 and workers > 1 and backend == "local":
        raise ValueError(f"num_envs={num_envs} runs on the vector env in this process: use it with workers=1 "
                         f"(or with backend='ray', where each task runs its episodes on the vector env)")
    if backend == "ray":
        from .ray_backend import import_ray

        import_ray()  # ImportError naming the install command, before anything runs
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario or a registered name, got {type(scenario).__name__}")
    factory = resolve_policy(policy)  # fail fast on a bad spec or constructor, before any process starts
    try:
        factory()
    except Exception as exc:  # noqa: BLE001 - a constructor may raise anything
        raise ValueError(f"cannot create policy {policy_label(policy)!r}: {type(exc).__name__}: {exc}") from exc
    if backend == "ray":
        _check_picklable(policy, env_fn, "with backend='ray'")  # before a progress bar or a Ray start
    label = label or policy_label(policy)
    episodes, workers, seed = int(episodes), int(workers), int(seed)
    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = _Progress(episodes, label, show)
    if backend == "ray":
        from .ray_backend import run_ray

        records = run_ray(policy, scenario, episodes, seed, workers, int(num_envs), record_trajectories, env_fn,
                          env_options, bar)
        return EvalResult(label, scenario.name, records)
    if num_envs > 1:
        from .vector_evaluation import run_vector

        records = run_vector(factory, scenario, episodes, seed, int(num_envs), record_trajectories, env_options, bar)
        return EvalResult(label, scenario.name, records)
    if workers == 1:
        env = (env_fn or _default_env_fn)(scenario, **env_options)
        records = []
        try:
            for i in range(episodes):
                records.append(run_episode(env, factory(), scenario, i, seed + i, record_trajectories))
                bar.update(1)
        finally:
            close = getattr(env, "close", None)
            if close is not None:
                close()
        return EvalResult(label, scenario.name, records)
    import multiprocessing

    _check_picklable(policy, env_fn, f"with workers={workers}")
    n_chunks = min(episodes, workers * 2)
    chunks = [list(c) for c in np.array_split(np.arange(episodes), n_chunks) if len(c)]
    records = []
    # fork where the platform has it: workers inherit the caller's modules, so a script
    # without an ``if __name__ == "__main__":`` guard, and policies defined in ``__main__``
    # or ``python -c``, work; spawn (which re-runs the main script) elsewhere
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    ctx = multiprocessing.get_context(method)
    with ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=ctx) as pool:
        futures = {
            pool.submit(_run_chunk, policy, scenario, [int(i) for i in c], seed, env_fn, env_options,
                        record_trajectories): len(c)
            for c in chunks
        }
        for fut in as_completed(futures):
            records.extend(fut.result())
            bar.update(futures[fut])
    records.sort(key=lambda r: r.index)
    return EvalResult(label, scenario.name, records)
