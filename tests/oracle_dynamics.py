"""The numpy integrators that :mod:`stt_env.kernels.motion` replaced: the test oracle.

``omni_step`` / ``drone_step`` advance copies of a dynamics object's state exactly as
``OmniDynamics.step`` / ``DroneDynamics.step`` did in numpy, contacts by the oracle resolver.
"""

from __future__ import annotations

import math

import numpy as np
import oracle_contacts
import oracle_trig

from stt_env.geometry import last_axis_clip


def omni_step(dyn, positions, headings, action, w, t, dt):
    """(positions, headings, velocities, code, partner) after one step of ``dyn``'s robots."""
    B, M = positions.shape[:2]
    code = np.zeros((B, M), dtype=np.int8)
    partner = np.full((B, M), -1, dtype=np.int16)
    h = dt / dyn.substeps
    om = action[..., 2] + w[..., 2]
    half = 0.5 * om * h
    gain = oracle_trig.sinc(half)
    v1, v2 = action[..., 0] * gain, action[..., 1] * gain
    theta = headings
    p = start = positions
    for s in range(dyn.substeps):
        mid = theta + half
        sn, c = oracle_trig.sin_cos(mid)
        vel = np.stack([c * v1 - sn * v2 + w[..., 0], sn * v1 + c * v2 + w[..., 1]], axis=-1)
        p = p + vel * h
        theta = theta + om * h
        t_end = t + (s + 1) * h
        p, _ = oracle_contacts.resolve(dyn.geometry, p, None, t_end, code, partner)
    theta = theta - (2.0 * math.pi) * np.round(theta / (2.0 * math.pi))
    return p, theta, (p - start) / dt, code, partner


def drone_step(dyn, positions, velocities, action, w, t, dt):
    """(positions, velocities, code, partner) after one step of ``dyn``'s drones."""
    B, M = positions.shape[:2]
    code = np.zeros((B, M), dtype=np.int8)
    partner = np.full((B, M), -1, dtype=np.int16)
    h = dt / dyn.substeps
    acc = action + w[..., 3:]
    drift = w[..., :3]
    p, v = positions, velocities
    for s in range(dyn.substeps):
        dv = acc * h
        p = p + (v + drift + 0.5 * dv) * h
        v = v + dv
        p, v = oracle_contacts.resolve(dyn.geometry, p, v, t + (s + 1) * h, code, partner)
    return p, last_axis_clip(v, -dyn.speed_limit, dyn.speed_limit), code, partner
