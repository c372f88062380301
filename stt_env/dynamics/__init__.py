"""Dynamics of the environment's agents: batch step functions in SI units, no drawing.

Each model is a :class:`DynamicsSpec` in :data:`DYNAMICS` (``omni``: pymunk contacts,
:class:`~stt_env.dynamics.omni.OmniDynamics`; ``drone``: numpy,
:class:`~stt_env.dynamics.drone.DroneDynamics`); :mod:`.contacts` resolves contacts for
both, :mod:`.disturbance` gives bounded disturbances. pymunk is imported only when omni
dynamics are built.
"""

from __future__ import annotations

from .disturbance import DISTURBANCE_MODELS, Disturbance, make_disturbance
from .spec import DYNAMICS, DynamicsSpec, get_dynamics

__all__ = ["DYNAMICS", "DynamicsSpec", "get_dynamics", "Disturbance", "DISTURBANCE_MODELS", "make_disturbance"]
