"""Compiled free motion + contacts of one control step, per env: omni robots and drones.

The integrators of :mod:`stt_env.dynamics.omni` and :mod:`stt_env.dynamics.drone` (see
their docstrings for the models), with contacts resolved after every substep by
:func:`stt_env.kernels.contacts.resolve_env`. Shapes: B envs, M agents; positions and
velocities (B, M, dim) (m, m/s), headings (B, M) (rad), actions (B, M, 3), disturbances
(B, M, 3) (omni) or (B, M, 6) (drone), times ``t`` (B,) (s) at the step's start; contact
codes / partners (B, M), written (:func:`omni_step`, :func:`drone_step`: from none, 0 / -1).
``geom`` is the tuple :attr:`stt_env.dynamics.contacts.ArenaGeometry.kernel_args`, ``ws``
:attr:`~stt_env.dynamics.contacts.ArenaGeometry.workspace`. The kernels run without NRT
(:mod:`stt_env.kernels`): they allocate nothing. The robots' rotations use the project's own
sin, cos and sinc (:mod:`.trig`), so trajectories are the same bits on every platform (for
mid headings and half turns within 4 rad: every wrapped heading under the shipped bounds).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contacts import settle_env
from .trig import FAST_MAX, SINC_POLY_MAX, reduced_sin_cos, sin_cos, sinc, sinc_poly

__all__ = ["omni_step", "omni_substep", "omni_finish", "omni_turns", "drone_step"]


@njit(cache=True, inline="always")
def _turn_of(action, w, theta, h, n):
    """(half-angle, mid heading) of robot n (flat) for a substep of ``h`` (s)."""
    half = 0.5 * (action[n, 2] + w[n, 2]) * h
    return half, theta[n] + half


@njit(cache=True, inline="always")
def omni_turns(theta, action, w, h, rot):
    """``rot`` (3, B, M) := every robot's sinc of its half turn (the exact mean of the rotation
    over the substep ``h`` (s)) and sin and cos of its mid heading, for the robots' actions and
    disturbances (B, M, 3) and headings (B, M).

    One flat loop over the B M robots whose polynomials the compiler vectorises (no calls, no
    branches it cannot turn into selects), then the scalar :func:`~.trig.sinc` /
    :func:`~.trig.sin_cos` for the rare arguments past the polynomials' ranges (libm's past
    ``FAST_MAX``): the values of those two functions, bit for bit. Arrays C-contiguous."""
    n_all = theta.size
    th, turn = theta.reshape(n_all), rot.reshape(3, n_all)
    a, dw = action.reshape(n_all, action.shape[2]), w.reshape(n_all, w.shape[2])
    past = False
    for n in range(n_all):
        half, mid = _turn_of(a, dw, th, h, n)
        turn[0, n] = sinc_poly(min(max(half, -SINC_POLY_MAX), SINC_POLY_MAX))
        sn, cs, _ = reduced_sin_cos(min(max(mid, -FAST_MAX), FAST_MAX))
        turn[1, n], turn[2, n] = sn, cs
        past |= not (abs(half) <= SINC_POLY_MAX and abs(mid) <= FAST_MAX)
    if past:
        for n in range(n_all):
            half, mid = _turn_of(a, dw, th, h, n)
            if not abs(half) <= SINC_POLY_MAX:
                turn[0, n] = sinc(half)
            if not abs(mid) <= FAST_MAX:
                turn[1, n], turn[2, n] = sin_cos(mid)


@njit(cache=True, inline="always")
def _omni_advance(p, theta, action, w, h, b, rot):
    """One substep ``h`` (s) of free motion of env b's robots (in place), their turns in
    ``rot`` (:func:`omni_turns`)."""
    for i in range(p.shape[1]):
        om = action[b, i, 2] + w[b, i, 2]
        gain = rot[0, b, i]
        v1, v2 = action[b, i, 0] * gain, action[b, i, 1] * gain
        sn, c = rot[1, b, i], rot[2, b, i]
        p[b, i, 0] = p[b, i, 0] + (c * v1 - sn * v2 + w[b, i, 0]) * h
        p[b, i, 1] = p[b, i, 1] + (sn * v1 + c * v2 + w[b, i, 1]) * h
        theta[b, i] = theta[b, i] + om * h


@njit(cache=True, inline="always")
def _omni_finish(start, p, theta, dt, b, vel):
    """Wrap env b's headings to [-pi, pi] and set its velocities to displacement / dt."""
    two_pi = 2.0 * math.pi
    for i in range(p.shape[1]):
        th = theta[b, i]
        theta[b, i] = th - two_pi * np.rint(th / two_pi)
        vel[b, i, 0] = (p[b, i, 0] - start[b, i, 0]) / dt  # the plane's two axes, written out:
        vel[b, i, 1] = (p[b, i, 1] - start[b, i, 1]) / dt  # a loop over them costs alias checks


@njit(cache=True, _nrt=False)
def omni_step(
    start, theta, action, w, t, dt, substeps, geom, iterations, tol, code, partner, p, vel, ws, rot
):
    """A control step ``dt`` (s) of every env: ``p`` / ``vel`` (B, M, 2) are written, ``theta``
    (B, M) is advanced in place, from centres ``start``; ``ws`` the contacts' workspace,
    ``rot`` (3, B, M) float scratch; ``substeps`` >= 1. Each substep turns all robots
    (:func:`omni_turns`), then moves and settles env after env (starting it in the first
    substep, finishing it in the last: one pass over each env's arrays per substep)."""
    h = dt / substeps
    B, M = start.shape[:2]
    for s in range(substeps):
        omni_turns(theta, action, w, h, rot)
        for b in range(B):
            if s == 0:
                for i in range(M):
                    code[b, i], partner[b, i] = 0, -1
                    p[b, i, 0], p[b, i, 1] = start[b, i, 0], start[b, i, 1]
            _omni_advance(p, theta, action, w, h, b, rot)
            te = t[b] + (s + 1) * h
            settle_env(p, vel, False, b, te, geom, iterations, tol, code, partner, ws)
            if s == substeps - 1:
                _omni_finish(start, p, theta, dt, b, vel)


@njit(cache=True, _nrt=False)
def omni_substep(p, theta, action, w, h, rot):
    """Free motion of one substep ``h`` (s) of every env, in place (for an outside broadphase);
    ``rot`` (3, B, M) float scratch."""
    omni_turns(theta, action, w, h, rot)
    for b in range(p.shape[0]):
        _omni_advance(p, theta, action, w, h, b, rot)


@njit(cache=True, _nrt=False)
def omni_finish(start, p, theta, dt, vel):
    """After :func:`omni_substep`: wrap every heading and write ``vel`` = (p - start) / dt."""
    for b in range(p.shape[0]):
        _omni_finish(start, p, theta, dt, b, vel)


@njit(cache=True, _nrt=False)
def drone_step(
    start,
    start_v,
    action,
    w,
    t,
    dt,
    substeps,
    geom,
    iterations,
    tol,
    speed_limit,
    code,
    partner,
    p,
    v,
    ws,
):
    """A control step ``dt`` (s) of every env's drones: ``p`` / ``v`` (B, M, 3) are written,
    velocities finally clipped to ``speed_limit`` (3,) (m/s) per axis; ``ws`` the contacts'
    workspace."""
    h = dt / substeps
    B, M = start.shape[:2]
    D = 3  # a drone's space: loops of a known trip count, without vectorised versions and
    # their alias checks per robot
    for b in range(B):
        for i in range(M):
            code[b, i], partner[b, i] = 0, -1
            for d in range(D):
                p[b, i, d] = start[b, i, d]
                v[b, i, d] = start_v[b, i, d]
        for s in range(substeps):
            for i in range(M):
                for d in range(D):
                    du = (action[b, i, d] + w[b, i, D + d]) * h
                    p[b, i, d] = p[b, i, d] + (v[b, i, d] + w[b, i, d] + 0.5 * du) * h
                    v[b, i, d] = v[b, i, d] + du
            te = t[b] + (s + 1) * h
            settle_env(p, v, True, b, te, geom, iterations, tol, code, partner, ws)
        for i in range(M):
            for d in range(D):
                v[b, i, d] = min(max(v[b, i, d], -speed_limit[d]), speed_limit[d])
