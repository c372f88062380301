"""Tube synthesis: turn a Scenario into a TubeSet that passes verify().

Backends (one module each): ``milp`` (HiGHS, Bernstein-segment encoding, guaranteed over
continuous time; the default) and ``z3`` (the paper's scenario optimisation, eq. (9)).
"""

from __future__ import annotations

from ..scenarios import Scenario
from ..tubes import TubeSet
from .errors import InfeasibleSpecError, SynthesisTimeout

__all__ = ["synthesize", "InfeasibleSpecError", "SynthesisTimeout", "BACKENDS"]

BACKENDS = ("milp", "z3")


def synthesize(
    scenario: Scenario,
    backend: str = "milp",
    degree: int | None = None,
    segments: int | None = None,
    time_limit: float | None = None,
    objective: str = "margin",
    progress: bool = False,
) -> TubeSet:
    """Synthesise tubes for every agent of ``scenario``; see the backend modules for details."""
    if backend == "milp":
        from .milp import synthesize_milp

        return synthesize_milp(
            scenario, degree=degree, segments=segments, time_limit=time_limit, objective=objective, progress=progress
        )
    if backend == "z3":
        from .z3_sop import synthesize_z3

        return synthesize_z3(scenario, degree=degree, time_limit=time_limit, progress=progress)
    raise ValueError(f"unknown synthesis backend {backend!r}; choose one of {list(BACKENDS)}")
