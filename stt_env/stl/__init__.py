"""STL tasks beyond T-RAS: sequences, windows, choices and until.

One concept per module: :mod:`~stt_env.stl.clauses` (the language: frozen clauses, JSON,
validation), :mod:`~stt_env.stl.semantics` (verdict and robustness of a sampled
trajectory), :mod:`~stt_env.stl.tube_check` (what a tube must satisfy, over continuous
time), :mod:`~stt_env.stl.encoding` (the MILP encoding), :mod:`~stt_env.stl.monitor`
(the environment's per-step monitor), :mod:`~stt_env.stl.rtamt_text` (the spec as rtamt
text, the tests' oracle) and :mod:`~stt_env.stl.figure` (tubes against clause windows).
See docs/stl.md.
"""

from __future__ import annotations

from .clauses import (
    MAX_DEPTH,
    Avoid,
    AvoidUntil,
    Clause,
    Either,
    Reach,
    SpecError,
    Stay,
    parse_spec,
    spec_horizon,
    spec_to_json,
    tras_clauses,
)
from .semantics import clause_robustness, robustness, verdict

__all__ = [
    "MAX_DEPTH",
    "Avoid",
    "AvoidUntil",
    "Clause",
    "Either",
    "Reach",
    "SpecError",
    "Stay",
    "agent_clauses",
    "clause_robustness",
    "parse_spec",
    "robustness",
    "spec_horizon",
    "spec_to_json",
    "tras_clauses",
    "verdict",
]


def agent_clauses(scenario, name: str) -> tuple[Clause, ...]:
    """Agent ``name``'s whole task as clauses: its T-RAS pair (:func:`tras_clauses` of its
    target at the scenario's t_c and stay time), then its ``spec``."""
    agent = scenario.agent(name)
    return tras_clauses(agent.target, scenario.horizon, scenario.stay_time) + tuple(agent.spec)
