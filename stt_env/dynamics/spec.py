"""One :class:`DynamicsSpec` per agent model: everything the package needs to know about it.

The protocol. ``scenarios`` (output dimension), ``core`` (action space, observed state
fields and their bounds, integrator, velocity bound), ``controller`` and ``shielding``
(the STT cascade's stages and default gains, :class:`STTStages`; the guaranteed
acceleration), ``synthesis`` (tube limits) and ``baselines`` (:meth:`DynamicsSpec.cruise_speed`
and :meth:`DynamicsSpec.command_from_velocity`: how a world velocity becomes an action)
read the spec instead of branching on a model name. The integrator (``integrator``) has
``reset_episode``, ``step``, ``observed(ids)`` and the ``positions``/``velocities`` arrays.
Adding a model is one integrator module plus one entry in :data:`DYNAMICS`. Specs import
nothing heavy: the integrator is imported when :meth:`DynamicsSpec.make` is called.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

__all__ = ["DynamicsSpec", "STTStages", "DYNAMICS", "get_dynamics"]


@dataclass(frozen=True)
class STTStages:
    """The stages of a model's STT cascade (the paper's N-stage law, section IV).

    Stage 1 is always the position tube -> a world-frame velocity reference r_2.

    Attributes
    ----------
    heading_tube : bool
        A constant heading tube ``c +- theta_max`` (c the quarter turn nearest the first heading)
        gives a turn-rate reference; world-frame commands are turned by R(-c) into the body frame.
    velocity_funnel : bool
        A funnel on ``v - r_2`` (m/s) turns r_2 into the position channel's input (else r_2 is it).
    turn_rate_funnel : bool
        A funnel on ``omega - omega_ref`` (rad/s) turns the turn-rate reference into the input.
    gains : mapping
        Default gains (see :data:`stt_env.controller.GAIN_DOC`).
    """

    heading_tube: bool
    velocity_funnel: bool
    turn_rate_funnel: bool
    gains: Mapping[str, float | None]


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
    state_fields : tuple of str
        Observed state fields after ``position``, in order: ``heading`` (sin, cos),
        ``velocity`` (dim, m/s, world frame), ``turn_rate`` (1, rad/s).
    stt : STTStages
        The STT cascade for this model.
    accel_bound : tuple of float or None
        Per axis, the world-frame acceleration (m/s^2) the action can always produce for
        second-order models (used by the r_2 cap and the shield's braking distance); None
        for first-order ones.
    turn_rate_bound : float
        Bound (rad/s) on an observed ``turn_rate``.
    physics : mapping
        Model constants documented with the model (e.g. parameter ranges), read by its integrator.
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
    state_fields: tuple[str, ...] = ("velocity",)
    stt: STTStages | None = None
    accel_bound: tuple[float, ...] | None = None
    turn_rate_bound: float = 0.0
    physics: Mapping[str, Any] = field(default_factory=dict)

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
            speed += max(
                (float(np.max(np.abs(o.velocity))) for o in scenario.obstacles), default=0.0
            )
            return np.full(self.dim, speed)
        # a double integrator accelerating across the arena: sqrt(2 (a_max + d) L_i) + d, with
        # a_max the action bound of an acceleration input or the documented ``max_accel``
        accel = np.asarray(self.physics.get("max_accel", self.action_high))
        return np.sqrt(2.0 * (accel + d) * scenario.arena.size) + d

    @property
    def action_channels(self) -> tuple[str, ...]:
        """Per action component, the STT channel it belongs to: ``"position"`` or ``"heading"``."""
        if self.stt.heading_tube:
            return ("position",) * (self.action_dim - 1) + ("heading",)
        return ("position",) * self.action_dim

    def state_bounds(self, scenario: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """``(field, low, high)`` of every state field in :attr:`state_fields` order."""
        vmax = self.velocity_bound(scenario)
        known = {
            "heading": (-np.ones(2), np.ones(2)),
            "velocity": (-vmax, vmax),
            "turn_rate": (np.array([-self.turn_rate_bound]), np.array([self.turn_rate_bound])),
        }
        return [(f, *known[f]) for f in self.state_fields]

    def cruise_speed(self, high: np.ndarray) -> np.ndarray:
        """Per-axis world speed (m/s), shape (dim,), that the actions ``|a| <= high`` always
        realise.

        First order with heading: ``min(v1max, v2max) / sqrt(2)`` (any heading); otherwise the
        documented cruise speed ``physics["cruise_speed"]``.
        """
        if self.order == 1 and self.heading:
            return np.full(
                self.dim, float(np.min(np.asarray(high, float)[: self.dim])) / np.sqrt(2.0)
            )
        return np.full(self.dim, float(self.physics["cruise_speed"]))

    def command_from_velocity(
        self, v_world: np.ndarray, fields: Mapping[str, np.ndarray], high: np.ndarray, gain: float
    ) -> np.ndarray:
        """The action realising world velocity ``v_world`` (..., dim) (m/s), within ``+-high``.

        ``fields`` holds the observed ``heading`` (..., 2) (sin, cos), ``velocity`` (..., dim) and
        ``turn_rate`` (..., 1) the model observes. First order: the body-frame velocity (heading
        models: ``R(theta)^T v``, omega = 0). Second order: a velocity loop, acceleration
        ``gain (v_world - v)`` (1/s), times ``physics["nominal_mass"]`` for force inputs, turned
        into the body frame for heading models, with the turn rate damped to 0. The vector is
        scaled uniformly (direction kept) into the bounds, shape (..., act_dim).
        """
        v = np.asarray(v_world, dtype=float)
        high = np.asarray(high, dtype=float)
        if self.order == 1:
            cmd = v
        else:
            cmd = (
                gain
                * (v - np.asarray(fields["velocity"], dtype=float))
                * self.physics.get("nominal_mass", 1.0)
            )
        if self.heading:
            h = np.asarray(fields["heading"], dtype=float)
            s, c = h[..., 0], h[..., 1]
            body = np.stack(
                [c * cmd[..., 0] + s * cmd[..., 1], -s * cmd[..., 0] + c * cmd[..., 1]], axis=-1
            )
            lin = _scale_into(body, high[..., :2])
            if self.order == 1:
                turn = np.zeros(lin.shape[:-1] + (1,))
            else:
                rate = np.asarray(fields["turn_rate"], dtype=float)
                turn = np.clip(
                    -gain * rate * self.physics.get("nominal_moment", 1.0),
                    -high[..., 2:],
                    high[..., 2:],
                )
            return np.concatenate([lin, turn], axis=-1)
        return _scale_into(cmd, high)

    def check_integrator_args(self, integrator: str, scenario: Any, substeps: Any) -> int:
        """``substeps`` as an int after checking that ``scenario`` is of this model and
        ``substeps`` an integer >= 1; ``ValueError`` naming the offending value otherwise
        (``integrator`` names the class in the message)."""
        if scenario.dynamics != self.name:
            article = "an" if self.name[0] in "aeiou" else "a"
            raise ValueError(
                f"{integrator} needs {article} {self.name!r} scenario, "
                f"got dynamics={scenario.dynamics!r}"
            )
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        return int(substeps)

    def make(self, scenario: Any, num_envs: int, substeps: int, **options: Any) -> Any:
        """The batch integrator for ``num_envs`` copies of ``scenario``; ``options`` of the model
        (:attr:`options`) that are not in ``options`` keep their defaults, others are dropped."""
        module, cls = self.integrator.split(":")
        mine = {k: v for k, v in options.items() if k in self.options}
        return getattr(importlib.import_module(module), cls)(scenario, num_envs, substeps, **mine)


def _scale_into(vec: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """``vec`` (..., k) scaled by the largest factor in (0, 1] that puts it within ``+-bound``."""
    ratio = np.max(np.abs(vec) / bound, axis=-1, keepdims=True)
    return vec / np.maximum(ratio, 1.0)


_OMNI_GAINS = MappingProxyType(
    {
        "kappa_1": 0.5,
        "kappa_theta": 1.0,
        "theta_max": math.pi / 3,
        "max_loop_gain": 0.5,
        "feedforward": 0.0,
    }
)
_DRONE_GAINS = MappingProxyType(
    {
        "kappa_1": 0.5,
        "kappa_2": 5.0,
        "mu": 1.0,
        "q": 0.3,
        "p_ratio": 2.0,
        "p_min": 0.5,
        "max_loop_gain": 0.15,
        "max_loop_gain_2": 0.5,
        "feedforward": 1.0,
        "r2_cap": 1.0,
    }
)

_RIGID_GAINS = MappingProxyType(
    {
        "kappa_1": 0.5,
        "max_loop_gain": 0.15,
        "feedforward": 1.0,
        "r2_cap": 1.0,
        "kappa_theta": 1.0,
        "theta_max": math.pi / 3,
        "kappa_2": 5.0,
        "mu": 1.0,
        "q": 0.3,
        "p_ratio": 2.0,
        "p_min": 0.5,
        "max_loop_gain_2": 0.5,
        "kappa_w": 1.0,
        "mu_w": 1.0,
        "q_w": 0.5,
        "p_min_w": 1.0,
        "max_loop_gain_w": 0.004,
    }
)

#: The rigid model's documented physics: each drawn parameter uniform in (low, high) per robot
#: and episode (mass kg; moment = 0.5 m r^2 * moment_factor; damping 1/s; motor_limit a
#: fraction of the action bound), and the constants other layers may read.
_RIGID_PHYSICS = MappingProxyType(
    {
        "mass": (0.5, 4.0),
        "moment_factor": (0.8, 1.2),
        "linear_damping": (0.0, 0.5),
        "angular_damping": (0.0, 0.5),
        "friction": (0.3, 0.9),
        "elasticity": (0.0, 0.2),
        "motor_limit": (0.8, 1.0),
        "nominal_mass": 1.0,  # kg, for the baselines' velocity loop (command_from_velocity)
        "nominal_moment": 0.005,  # kg m^2 (a 1 kg disc of radius 0.1 m)
        "cruise_speed": 0.5,  # m/s per axis
        "max_accel": 29.0,  # m/s^2: sqrt(2) * 10 N / 0.5 kg, for the velocity observation bound
    }
)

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
            tube_limits=MappingProxyType(
                {"speed": 1.0, "accel": None, "rest_start": False, "rest_end": False}
            ),
            options=("broadphase",),
            state_fields=("heading", "velocity"),
            stt=STTStages(
                heading_tube=True, velocity_funnel=False, turn_rate_funnel=False, gains=_OMNI_GAINS
            ),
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
            tube_limits=MappingProxyType(
                {"speed": 1.0, "accel": 0.5, "rest_start": True, "rest_end": True}
            ),
            state_fields=("velocity",),
            stt=STTStages(
                heading_tube=False, velocity_funnel=True, turn_rate_funnel=False, gains=_DRONE_GAINS
            ),
            accel_bound=(5.0, 5.0, 5.0),
            physics=MappingProxyType({"cruise_speed": 2.0}),
        ),
        "rigid": DynamicsSpec(
            name="rigid",
            dim=2,
            action_names=("F1 (N, body frame)", "F2 (N, body frame)", "tau (N m)"),
            action_high=(10.0, 10.0, 0.2),
            disturbance_dim=3,
            heading=True,
            order=2,
            integrator="stt_env.dynamics.rigid:RigidDynamics",
            tube_limits=MappingProxyType(
                {"speed": 1.0, "accel": 0.8, "rest_start": True, "rest_end": True}
            ),
            state_fields=("heading", "velocity", "turn_rate"),
            stt=STTStages(
                heading_tube=True, velocity_funnel=True, turn_rate_funnel=True, gains=_RIGID_GAINS
            ),
            # 0.8 (smallest motor) * 10 N / 4 kg (largest mass) * cos(pi/3) (heading tube edge)
            accel_bound=(1.0, 1.0),
            turn_rate_bound=4 * math.pi,
            physics=_RIGID_PHYSICS,
        ),
    }
)


def get_dynamics(name: str) -> DynamicsSpec:
    """The spec of model ``name``; ``ValueError`` naming the known models otherwise."""
    try:
        return DYNAMICS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown dynamics {name!r}; expected one of {sorted(DYNAMICS)}") from None
