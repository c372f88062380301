"""Bounded additive disturbances w(t) for B envs at once, one seeded stream per env.

Every model returns, for per-env times t (B,) (s), an array of shape ``(B, M, k)`` whose
every component lies in ``[-bound, bound]`` (``bound`` = :attr:`Scenario.disturbance`):
k = 3 for omni robots ([w_x, w_y, w_theta] in m/s and rad/s), k = 6 for drones
([w1 (m/s), w2 (m/s^2)]). The environment samples w once per control step, at the step's
start time, and holds it over the step. Env b draws only from its own generator (the one
passed to :meth:`Disturbance.reset` for it), so its disturbances do not depend on the
other envs of the batch.

Models
------
``"random"``
    Independent uniform samples in [-bound, bound] per component and step: env b's w is
    ``rng.uniform(-bound, bound, size=(M, k))`` of its generator, drawn at the step (so the
    generator has advanced by exactly M k doubles per step). A compiled kernel draws every
    env's numbers through its bit generator's C interface (:mod:`stt_env.kernels.bitgen`),
    straight into w: one call per step for the batch, any BitGenerator type per env.
``"sinusoidal"``
    Smooth: ``bound * sin(2 pi f t + phi)`` per component, with frequencies f uniform in
    [0.05, 0.5] Hz and phases phi uniform in [0, 2 pi), drawn anew at every reset.
``"none"``
    Zero (the nominal system). A scenario with ``disturbance=0`` is nominal under any model.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..kernels.bitgen import addresses
from ..kernels.disturbance import sine, uniform_draws

__all__ = ["Disturbance", "DISTURBANCE_MODELS", "make_disturbance"]

#: Names accepted by :func:`make_disturbance`.
DISTURBANCE_MODELS = ("random", "sinusoidal", "none")

#: Frequency range (Hz) of the sinusoidal model.
SINE_FREQUENCIES = (0.05, 0.5)


class Disturbance:
    """A bounded disturbance model for B envs (see the module docstring).

    Parameters
    ----------
    kind : {"random", "sinusoidal", "none"}
        The model.
    bound : float
        Largest magnitude of any component (>= 0).
    shape : (int, int, int)
        ``(B, M, k)``: envs by agents by disturbance components.
    reuse_output : bool
        :meth:`sample` writes every w into one array and returns it (each valid until the next
        sample), for an owner that consumes w within its step (the core); default: a fresh
        array per sample.
    """

    def __init__(
        self, kind: str, bound: float, shape: tuple[int, int, int], reuse_output: bool = False
    ) -> None:
        if kind not in DISTURBANCE_MODELS:
            raise ValueError(
                f"disturbance model must be one of {list(DISTURBANCE_MODELS)}, got {kind!r}"
            )
        bound = float(bound)
        if not np.isfinite(bound) or bound < 0:
            raise ValueError(f"disturbance bound must be finite and >= 0, got {bound}")
        self.kind = kind
        self.bound = bound
        self.shape = tuple(int(n) for n in shape)
        B, M, k = self.shape
        self._rngs: list[np.random.Generator | None] = [None] * B
        self._zero = np.zeros(self.shape)
        self._out = np.empty(self.shape) if reuse_output else None
        if kind == "sinusoidal":
            self._omega = np.zeros(self.shape)
            self._phase = np.zeros(self.shape)
        # random model, per env: its generator's next_double and state addresses (B,), valid
        # while _rngs holds the generators (taken again by __setstate__); 0 before a reset
        self._functions = np.zeros(B, dtype=np.int64)
        self._states = np.zeros(B, dtype=np.int64)
        self._unset = B  # envs never reset
        self._own = None  # whether every env has a generator of its own (None: not yet known)

    @property
    def nominal(self) -> bool:
        """Whether w is identically zero."""
        return self.kind == "none" or self.bound == 0.0

    def reset(self, env_ids: Sequence[int], rngs: Sequence[np.random.Generator]) -> None:
        """Start new episodes in envs ``env_ids``, env ``env_ids[i]`` drawing from ``rngs[i]``
        (a ``numpy.random.Generator``: ``TypeError`` otherwise, before any env changes)."""
        size = self.shape[1:]
        env_ids = env_ids.tolist() if isinstance(env_ids, np.ndarray) else list(env_ids)
        rngs = list(rngs)
        if self.kind == "random":
            # an env continuing its generator (an autoreset) keeps its addresses: look up only
            # the others', all before any env changes
            held = self._rngs
            new = [
                i
                for i, (b, rng) in enumerate(zip(env_ids, rngs))
                if held[b] is not rng or rng is None  # (None: the TypeError below)
            ]
            if not new:
                return
            if len(set(env_ids)) < len(env_ids):  # a repeated env: every entry, in order
                new = range(len(env_ids))
            env_ids, rngs = [env_ids[i] for i in new], [rngs[i] for i in new]
            calls = [
                None if rng is not None and held[b] is rng else addresses(rng)
                for b, rng in zip(env_ids, rngs)
            ]
            for b, rng, call in zip(env_ids, rngs, calls):
                if held[b] is not rng:  # (a repeated env: its held generator may have changed)
                    self._functions[b], self._states[b] = call or addresses(rng)
                    self._unset -= held[b] is None
                    held[b] = rng
            self._own = None  # checked at the next draw
            return
        for b, rng in zip(env_ids, rngs):
            if self.kind == "sinusoidal":
                self._omega[b] = 2.0 * np.pi * rng.uniform(*SINE_FREQUENCIES, size=size)
                self._phase[b] = rng.uniform(0.0, 2.0 * np.pi, size=size)
            self._rngs[b] = rng

    def sample(self, t: np.ndarray) -> np.ndarray:
        """w at per-env times ``t`` (B,) (s): shape ``(B, M, k)``, components in ``[-bound,
        bound]``."""
        if self.nominal:
            return self._zero
        out = np.empty(self.shape) if self._out is None else self._out
        if self.kind == "random":
            if self._unset:
                raise RuntimeError("Disturbance.sample called before reset")
            if self._own is None:  # envs sharing a generator draw one env after another
                self._own = bool(np.unique(self._states).size == self._states.size)
            uniform_draws(self._functions, self._states, -self.bound, self.bound, out, self._own)
        else:
            sine(self._omega, self._phase, np.ascontiguousarray(t, dtype=float), self.bound, out)
        return out

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_functions"], state["_states"]  # addresses: this process's generators only
        state["_out"] = self._out is not None  # the reused output: only whether there is one
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        B = self.shape[0]
        self._out = np.empty(self.shape) if state.get("_out") else None
        self._functions = np.zeros(B, dtype=np.int64)
        self._states = np.zeros(B, dtype=np.int64)
        self._own = None
        for b, rng in enumerate(self._rngs):
            if rng is not None and self.kind == "random":
                self._functions[b], self._states[b] = addresses(rng)

    def __repr__(self) -> str:
        return f"Disturbance({self.kind!r}, bound={self.bound}, shape={self.shape})"


def make_disturbance(
    kind: str,
    bound: float,
    num_envs: int,
    n_agents: int,
    components: int,
    reuse_output: bool = False,
) -> Disturbance:
    """A :class:`Disturbance` of ``kind`` for ``num_envs`` envs of ``n_agents`` agents with
    ``components`` each (``reuse_output``: see :class:`Disturbance`)."""
    return Disturbance(kind, bound, (num_envs, n_agents, components), reuse_output)
