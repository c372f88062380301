"""The learned policies' output: a command in [-1, 1]^dim turned into the model's action.

The network of :mod:`stt_env.baselines.learned` outputs a mean ``mu`` (B, M, dim); the deterministic
command is ``u = tanh(mu)`` (training samples ``z ~ N(mu, sigma)`` and executes ``tanh(z)``).
:class:`CommandMap` maps ``u`` to the env's action, batch-shaped, as the reactive baselines do
(:mod:`stt_env.baselines.base`):

- omni (action ``[v1, v2, omega]``): ``u`` is a world-frame velocity ``u * v_lim`` with
  ``v_lim = min(v1max, v2max) / sqrt(2)`` per axis (realisable at any heading), rotated into
  the body frame with the observed heading; ``omega = 0``.
- drone (action ``[ux, uy, uz]`` in m/s^2): ``u`` is a world-frame velocity ``u * 2 m/s``
  tracked by the loop ``a = k_v (v_ref - v)``, scaled uniformly (direction kept) into the
  acceleration bounds.

A world-velocity command keeps what is learned independent of the heading and of the
model's order; every action is within the action space.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stt_env.dynamics import DYNAMICS

__all__ = ["CommandMap", "DRONE_CRUISE_SPEED", "DRONE_VELOCITY_GAIN"]

DRONE_CRUISE_SPEED = 2.0  # m/s per axis at |u_i| = 1
DRONE_VELOCITY_GAIN = 3.0  # 1/s


class CommandMap:
    """Commands (B, M, dim) in [-1, 1] -> actions (B, M, act_dim) of ``scenario``'s model.

    Parameters
    ----------
    scenario : Scenario
    layout : mapping of str to slice
        The env's observation layout (heading and velocity are read from observations).
    high : array_like, shape (act_dim,), optional
        Action bounds (default: the model's ``action_bound``).
    """

    def __init__(self, scenario: Any, layout: dict[str, slice], high: Any = None) -> None:
        spec = DYNAMICS[scenario.dynamics]
        self.high = spec.action_bound if high is None else np.asarray(high, dtype=float).reshape(spec.action_dim)
        if not np.all(np.isfinite(self.high) & (self.high > 0)):
            raise ValueError(f"action bounds must be finite and > 0, got {self.high.tolist()}")
        self.dim, self.heading, self.order = int(scenario.dim), bool(spec.heading), int(spec.order)
        self.layout = dict(layout)
        if self.heading:
            self.speed = float(np.min(self.high[:2])) / np.sqrt(2.0)
        else:
            self.speed = DRONE_CRUISE_SPEED

    def __call__(self, command: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Actions for ``command`` (B, M, dim), clipped to [-1, 1], given observations (B, M, obs_dim).

        Returns
        -------
        ndarray, shape (B, M, act_dim), float32, within ``[-high, high]``.
        """
        u = np.clip(np.asarray(command, dtype=np.float64), -1.0, 1.0)
        v_world = u * self.speed
        if self.heading:
            h = obs[..., self.layout["heading"]].astype(np.float64)
            s, c = h[..., 0], h[..., 1]
            vx, vy = v_world[..., 0], v_world[..., 1]
            body = np.stack([c * vx + s * vy, -s * vx + c * vy], axis=-1)
            body = np.clip(body, -self.high[:2], self.high[:2])  # a no-op up to rounding
            action = np.concatenate([body, np.zeros(body.shape[:-1] + (1,))], axis=-1)
        else:
            vel = obs[..., self.layout["velocity"]].astype(np.float64)
            accel = DRONE_VELOCITY_GAIN * (v_world - vel)
            ratio = np.max(np.abs(accel) / self.high, axis=-1, keepdims=True)
            action = accel / np.maximum(ratio, 1.0)
        return action.astype(np.float32)
