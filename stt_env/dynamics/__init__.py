"""Dynamics of the environment's agents: pure SI-unit step functions, no drawing.

``omni`` (:class:`OmniDynamics`, pymunk) and ``drone`` (:class:`DroneDynamics`, numpy),
plus bounded disturbance models. pymunk is imported only when omni dynamics are built.
"""

from __future__ import annotations

from typing import Any

from .disturbance import DISTURBANCE_MODELS, Disturbance, make_disturbance

__all__ = ["make_dynamics", "Disturbance", "DISTURBANCE_MODELS", "make_disturbance", "DYNAMICS"]

#: Dynamics models by the name used in :attr:`Scenario.dynamics`.
DYNAMICS = ("omni", "drone")


def make_dynamics(scenario: Any, substeps: int) -> Any:
    """The dynamics object for ``scenario.dynamics`` with ``substeps`` substeps per step."""
    if scenario.dynamics == "omni":
        from .omni import OmniDynamics

        return OmniDynamics(scenario, substeps)
    if scenario.dynamics == "drone":
        from .drone import DroneDynamics

        return DroneDynamics(scenario, substeps)
    raise ValueError(f"unknown dynamics {scenario.dynamics!r}; expected one of {list(DYNAMICS)}")
