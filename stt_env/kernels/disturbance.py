"""Compiled disturbance sampling: the per-step work of :class:`stt_env.dynamics.Disturbance`."""

from __future__ import annotations

import math

from numba import njit

from .bitgen import next_double

__all__ = ["uniform_draws", "sine"]


#: Envs whose draws are interleaved: their generators' chains of dependent state updates
#: overlap in the CPU (measured 1.35x over one env at a time; 1.25x with 2, 1.27x with 8).
_INTERLEAVE = 4


@njit(cache=True, inline="always")
def _draw_groups(functions, states, low, span, rows, G):
    """Rows b of ``rows`` (B, q) := ``low + span * random()`` of env b's generator, for groups of
    ``G`` envs drawing in turn (a literal ``G``), the envs past the last full group alone."""
    B, Q = rows.shape
    grouped = B - B % G
    for b0 in range(0, grouped, G):
        for q in range(Q):
            for g in range(G):
                b = b0 + g
                rows[b, q] = low + span * next_double(functions[b], states[b])
    for b in range(grouped, B):
        for q in range(Q):
            rows[b, q] = low + span * next_double(functions[b], states[b])


@njit(cache=True, _nrt=False)
def uniform_draws(functions, states, low, high, out, own=True):
    """Env b's ``uniform(low, high, size=(M, k))`` from its own bit generator into ``out[b]``
    (B, M, k), C-contiguous, for every b; ``functions``, ``states`` (B,) int64: its
    ``next_double`` and state addresses (:func:`stt_env.kernels.bitgen.addresses`).

    numpy's formula ``low + (high - low) * random()``, the doubles drawn in ``out[b]``'s C order:
    the same numbers as ``Generator.uniform``, which the generators' states advance by. When
    every env has a generator of its own (``own``), groups of :data:`_INTERLEAVE` envs draw in
    turn (each env's sequence unchanged); envs sharing one draw one env after another, in env
    order, as one ``uniform`` call of their rows would."""
    B, M, K = out.shape
    rows = out.reshape(B, M * K)
    if own:
        _draw_groups(functions, states, low, high - low, rows, _INTERLEAVE)
    else:
        _draw_groups(functions, states, low, high - low, rows, 1)


@njit(cache=True, _nrt=False)
def sine(omega, phase, t, bound, out):
    """``bound * sin(omega * t + phase)`` (B, M, k) at per-env times ``t`` (B,) (s) into
    ``out`` (B, M, k)."""
    B, M, K = omega.shape
    for b in range(B):
        for i in range(M):
            for k in range(K):
                out[b, i, k] = bound * math.sin(omega[b, i, k] * t[b] + phase[b, i, k])
