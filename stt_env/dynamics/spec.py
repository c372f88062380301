"""One :class:`DynamicsSpec` per agent model: everything the package needs to know about it.

``scenarios`` (output dimension), ``environment``/``core`` (action space, observation
fields, integrator, velocity bound), ``controller`` (which STT law), ``synthesis`` (tube
speed limits) and ``baselines`` (how a world velocity becomes an action) read the spec
instead of branching on a model name. Adding a model is one integrator module plus one
entry in :data:`DYNAMICS`. Specs import nothing heavy: the integrator is imported when
:meth:`DynamicsSpec.make` is called.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

__all__ = ["DynamicsSpec", "DYNAMICS", "get_dynamics"]


@dataclass(frozen=True)
class DynamicsSpec:
    """An agent model.

    Attributes
    ----------
    name : str
        The name used in :attr:`Scenario.dynamics`.
    dim : int
        Output (position) dimension n.
    action_names : tuple of str
        Meaning of each action component, in order.
    action_high : tuple of float
        Symmetric action bounds: ``|a_i| <= action_high[i]`` (SI units).
    disturbance_dim : int
        Components of the additive disturbance w per agent.
    heading : bool
        The state has a heading theta (observed as sin, cos); the action is body-frame.
    order : int
        1: the action drives the position (velocity input); 2: it drives the velocity
        (acceleration input), so the STT law needs a velocity stage.
    integrator : str
        ``"module:Class"`` of the batch integrator (see :meth:`make`).
    tube_limits : mapping
        Caps on tube boundaries for synthesis: ``speed`` (m/s), ``accel`` (m/s^2 or None),
        ``rest_start``/``rest_end`` (zero boundary velocity at 0 / t_c).
    options : tuple of str
        Environment options the integrator takes (e.g. ``broadphase``).
    """

    name: str
    dim: int
    action_names: tuple[str, ...]
    action_high: tuple[float, ...]
    disturbance_dim: int
    heading: bool
    order: int
    integrator: str
    tube_limits: Mapping[str, Any] = field(default_factory=dict)
    options: tuple[str, ...] = ()

    def __reduce__(self):  # pickled by name: the registry's spec comes back
        return (get_dynamics, (self.name,))

    @property
    def action_dim(self) -> int:
        """Number of action components."""
        return len(self.action_high)

    @property
    def action_bound(self) -> np.ndarray:
        """``action_high`` as a float array, shape (action_dim,)."""
        return np.array(self.action_high, dtype=float)

    def velocity_bound(self, scenario: Any) -> np.ndarray:
        """A per-axis bound (m/s) on any agent's world-frame velocity, shape (dim,)."""
        d = scenario.disturbance
        if self.order == 1:
            speed = math.hypot(*self.action_high[: self.dim]) + d
            speed += max((float(np.max(np.abs(o.velocity))) for o in scenario.obstacles), default=0.0)
            return np.full(self.dim, speed)
        # a double integrator accelerating across the arena: sqrt(2 (u_max + d) L_i) + d
        return np.sqrt(2.0 * (np.asarray(self.action_high) + d) * scenario.arena.size) + d

    def make(self, scenario: Any, num_envs: int, substeps: int, **options: Any) -> Any:
        """The batch integrator for ``num_envs`` copies of ``scenario``; ``options`` of the model
        (:attr:`options`) that are not in ``options`` keep their defaults, others are dropped."""
        module, cls = self.integrator.split(":")
        mine = {k: v for k, v in options.items() if k in self.options}
        return getattr(importlib.import_module(module), cls)(scenario, num_envs, substeps, **mine)


#: The agent models by name.
DYNAMICS: Mapping[str, DynamicsSpec] = MappingProxyType(
    {
        "omni": DynamicsSpec(
            name="omni",
            dim=2,
            action_names=("v1 (m/s, body frame)", "v2 (m/s, body frame)", "omega (rad/s)"),
            action_high=(2.0, 2.0, math.pi),
            disturbance_dim=3,
            heading=True,
            order=1,
            integrator="stt_env.dynamics.omni:OmniDynamics",
            tube_limits=MappingProxyType({"speed": 1.0, "accel": None, "rest_start": False, "rest_end": False}),
            options=("broadphase",),
        ),
        "drone": DynamicsSpec(
            name="drone",
            dim=3,
            action_names=("ux (m/s^2)", "uy (m/s^2)", "uz (m/s^2)"),
            action_high=(5.0, 5.0, 5.0),
            disturbance_dim=6,
            heading=False,
            order=2,
            integrator="stt_env.dynamics.drone:DroneDynamics",
            tube_limits=MappingProxyType({"speed": 1.0, "accel": 0.5, "rest_start": True, "rest_end": True}),
        ),
    }
)


def get_dynamics(name: str) -> DynamicsSpec:
    """The spec of model ``name``; ``ValueError`` naming the known models otherwise."""
    try:
        return DYNAMICS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown dynamics {name!r}; expected one of {sorted(DYNAMICS)}") from None
