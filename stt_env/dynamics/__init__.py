"""Dynamics of the environment's agents: batch step functions in SI units, no drawing.

Each model is a :class:`DynamicsSpec` in :data:`DYNAMICS`, and says which physics it uses:
``omni``, the paper's kinematic robots (exact numpy contacts; pymunk only as the optional
``broadphase="pymunk"`` collision detection), :class:`~stt_env.dynamics.omni.OmniDynamics`;
``drone``, 3-D double integrators (numpy contacts), :class:`~stt_env.dynamics.drone.DroneDynamics`;
``rigid``, force/torque rigid-body robots simulated by pymunk (mass, friction, damping),
:class:`~stt_env.dynamics.rigid.RigidDynamics`. :mod:`.contacts` resolves the numpy contacts,
:mod:`.disturbance` gives bounded disturbances. pymunk is imported only by the rigid model
(and the optional omni broadphase), when its dynamics are built.
"""

from __future__ import annotations

from .disturbance import DISTURBANCE_MODELS, Disturbance, make_disturbance
from .spec import DYNAMICS, DynamicsSpec, get_dynamics

__all__ = [
    "DYNAMICS",
    "DynamicsSpec",
    "get_dynamics",
    "Disturbance",
    "DISTURBANCE_MODELS",
    "make_disturbance",
]
