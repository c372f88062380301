"""Tube synthesis: turn a Scenario into a TubeSet that passes verify().

Backends (one module each): ``milp`` (HiGHS, Bernstein-segment encoding, guaranteed over
continuous time; the default) and ``z3`` (the paper's scenario optimisation, eq. (9)).
"""

from __future__ import annotations

from ..bernstein import check_degree
from ..scenarios import Scenario
from ..tubes import TubeSet
from .errors import InfeasibleSpecError, SynthesisTimeout
from .milp import synthesize_milp
from .precheck import check_connected
from .reference import reference_tubes
from .stl_precheck import check_spec_reachable
from .z3_sop import synthesize_z3

__all__ = ["synthesize", "reference_tubes", "InfeasibleSpecError", "SynthesisTimeout", "BACKENDS"]

BACKENDS = ("milp", "z3")


def synthesize(
    scenario: Scenario,
    backend: str = "milp",
    degree: int | None = None,
    segments: int | None = None,
    time_limit: float | None = None,
    objective: str = "margin",
    progress: bool = False,
    **options,
) -> TubeSet:
    """Synthesise tubes for every agent of ``scenario``; the result passes ``verify()``.

    Parameters
    ----------
    scenario : Scenario
        The task.
    backend : {"milp", "z3"}
        ``"milp"`` (default): HiGHS, Bernstein-segment encoding, valid for all t by
        construction (:mod:`stt_env.synthesis.milp`); ``"z3"``: the paper's scenario
        optimisation (:mod:`stt_env.synthesis.z3_sop`).
    degree, segments : int, optional
        Polynomial degree and number of time segments (milp); None escalates automatically.
    time_limit : float, optional
        Wall-clock limit (s).
    objective : {"margin", "smooth"}
        milp: maximise clearance (then smoothness), or minimise the Lipschitz bounds.
        z3 accepts neither ``segments`` nor an objective other than the default.
    progress : bool
        Print solver progress lines.
    **options
        Backend-specific settings (milp: see :class:`stt_env.synthesis.milp.MilpSettings`).

    Raises
    ------
    InfeasibleSpecError
        A static box separates an agent's start from its target (found before any solve:
        :mod:`stt_env.synthesis.precheck`), an agent has no tubes even alone, or no tubes
        within the templates tried (names conflicts and what was tried).
    SynthesisTimeout
        ``time_limit`` ran out (``.best``: the best verified set, if any).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown synthesis backend {backend!r}; choose one of {list(BACKENDS)}")
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if degree is not None:
        check_degree(degree)  # before any solver: no MILP with a degree no tube can have
    check_connected(scenario)  # a fast proof of infeasibility for walls, before any solver
    stl_agents = [a.name for a in scenario.agents if a.spec]
    if stl_agents and backend == "z3":
        raise ValueError(
            f"the z3 backend is T-RAS only; agents {stl_agents} of {scenario.name!r} carry STL "
            "clauses (spec): use backend='milp'"
        )
    check_spec_reachable(scenario, options.get("speed_limit"))  # STL windows too early to reach
    if backend == "milp":
        return synthesize_milp(
            scenario,
            degree=degree,
            segments=segments,
            time_limit=time_limit,
            objective=objective,
            progress=progress,
            **options,
        )
    if backend == "z3":
        if segments is not None or objective != "margin":
            raise ValueError(
                f"segments={segments!r} and objective={objective!r} are milp settings; the z3 "
                "backend has neither (it samples time with epsilon and minimises eta)"
            )

        return synthesize_z3(
            scenario, degree=degree, time_limit=time_limit, progress=progress, **options
        )
    raise ValueError(f"unknown synthesis backend {backend!r}; choose one of {list(BACKENDS)}")
