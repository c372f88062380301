"""What an evaluation makes: an :class:`EpisodeRecord` per episode, an :class:`EvalResult` per run.

:func:`summarize` turns records into the summary (keys and meanings in :data:`SUMMARY_FIELDS`,
named by the rule of :mod:`stt_env.names`: ``*_rate`` share of episodes, ``*_agent_share`` of
agents, ``*_step_share`` of agent-steps); :func:`json_ready` makes any of it JSON-safe
(``inf``/``nan`` as ``None``).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .names import DEPRECATED_SUMMARY_KEYS

__all__ = ["EpisodeRecord", "EvalResult", "Summary", "summarize", "json_ready", "SUMMARY_FIELDS"]

#: Summary keys in table order, with their meaning.
SUMMARY_FIELDS = {
    "episodes": "episodes run",
    "errors": "episodes ended by a policy or action error",
    "tras_success_rate": "episodes where every agent started in S, was in T at t_c, never unsafe, "
    "no collision",
    "tras_agent_share": "agents (over all episodes) that started in S, were in T at t_c, never "
    "unsafe, in no collision",
    "collision_rate": "episodes with at least one inter-agent collision",
    "contact_rate": "episodes where some agent touched anything (agent, wall or unsafe box)",
    "unsafe_rate": "episodes with at least one unsafe step "
    "(within r of, or touching, an active unsafe box)",
    "reach_agent_share": "agents (over all episodes) that were in their target at some step",
    "reach_time_mean": "mean first time in the target (s), reached agents only",
    "reach_time_p95": "95th percentile of the reach time (s)",
    "out_of_tube_step_share": "agent-steps outside the reference tube",
    "effort_mean": "mean per agent of sum |u|^2 dt per episode",
    "min_separation": "smallest min_separation reported in any episode (m)",
    "cost_mean": "mean per episode of the summed safety cost",
}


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
    tras_agents : dict of str to bool
        Each agent's own T-RAS: it started in its start box, met its task (the env's verdict,
        else in its target at the last step), was never unsafe nor in an agent collision,
        and the episode had no error (``tras_success`` is all of them).
    reach_time : dict of str to float or None
        First time in the target (s), ``None`` when never reached.
    out_of_tube_step_share : float
        Share of the episode's agent-steps with ``info["in_tube"]`` false (``out_of_tube_fraction``
        is a deprecated alias that warns).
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
    tras_agents: dict = field(default_factory=dict)
    reach_time: dict = field(default_factory=dict)
    out_of_tube_step_share: float = 0.0
    effort: float = 0.0
    min_separation: float = math.inf
    cost: float = 0.0
    reward: float = 0.0
    steps: int = 0
    error: str | None = None
    trajectory: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def out_of_tube_fraction(self) -> float:
        """Deprecated alias of :attr:`out_of_tube_step_share` (warns)."""
        _deprecated("EpisodeRecord.out_of_tube_fraction", "out_of_tube_step_share")
        return self.out_of_tube_step_share

    def to_dict(self) -> dict:
        """JSON-ready dict (without the trajectory)."""
        d = asdict(self)
        d.pop("trajectory")
        return d


@dataclass
class EvalResult:
    """Records and summary of :func:`stt_env.evaluate`.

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
    def summary(self) -> Summary:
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
        text = json.dumps(json_ready(self.to_dict()), indent=1) + "\n"
        if path is not None:
            Path(path).write_text(text)
        return text

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"EvalResult(policy={self.policy!r}, scenario={self.scenario!r}, "
            f"episodes={s['episodes']}, "
            f"tras_success_rate={s['tras_success_rate']:.3g}, errors={s['errors']})"
        )


def json_ready(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by ``None`` (in nested dicts, lists and tuples)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    return obj


def _deprecated(old: str, new: str) -> None:
    warnings.warn(
        f"{old} is deprecated: it is {new} (stt_env.names)", DeprecationWarning, stacklevel=3
    )


class Summary(dict):
    """The summary: a dict of the :data:`SUMMARY_FIELDS` keys. An old key of
    :data:`stt_env.names.DEPRECATED_SUMMARY_KEYS` still reads (``s[old]``, ``s.get(old)``,
    ``old in s`` is false) with a ``DeprecationWarning``; it is never stored or written."""

    def __missing__(self, key):
        new = DEPRECATED_SUMMARY_KEYS.get(key)
        if new is None:
            raise KeyError(key)
        _deprecated(f"summary key {key!r}", repr(new))
        return self[new]

    def get(self, key, default=None):
        """``self[key]`` (old keys warn), ``default`` when absent."""
        try:
            return self[key]
        except KeyError:
            return default


def summarize(records: Sequence[EpisodeRecord]) -> Summary:
    """The summary of a list of records (see :data:`SUMMARY_FIELDS`)."""
    n = len(records)
    if n == 0:
        raise ValueError("cannot summarise zero episodes")
    reach_flags = [bool(v) for r in records for v in r.reached.values()]
    agents = [bool(v) for r in records for v in r.tras_agents.values()]
    times = np.array(
        [t for r in records for t in r.reach_time.values() if t is not None], dtype=float
    )
    return Summary(
        {
            "episodes": n,
            "errors": sum(r.error is not None for r in records),
            "tras_success_rate": float(np.mean([r.tras_success for r in records])),
            "tras_agent_share": float(np.mean(agents)) if agents else 0.0,
            "collision_rate": float(np.mean([r.collisions > 0 for r in records])),
            "contact_rate": float(np.mean([r.contacts > 0 for r in records])),
            "unsafe_rate": float(np.mean([r.unsafe_steps > 0 for r in records])),
            "reach_agent_share": float(np.mean(reach_flags)) if reach_flags else 0.0,
            "reach_time_mean": float(times.mean()) if times.size else math.nan,
            "reach_time_p95": float(np.percentile(times, 95)) if times.size else math.nan,
            "out_of_tube_step_share": float(np.mean([r.out_of_tube_step_share for r in records])),
            "effort_mean": float(np.mean([r.effort for r in records])),
            "min_separation": float(min(r.min_separation for r in records)),
            "cost_mean": float(np.mean([r.cost for r in records])),
        }
    )
