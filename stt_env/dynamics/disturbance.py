"""Bounded additive disturbances w(t) for the environment's dynamics.

Every model returns, for a time t (s), an array of shape ``(M, k)`` whose every component
lies in ``[-bound, bound]`` (``bound`` = :attr:`Scenario.disturbance`): k = 3 for omni
robots ([w_x, w_y, w_theta] in m/s and rad/s), k = 6 for drones ([w1 (m/s), w2 (m/s^2)]).
The environment samples w once per control step, at the step's start time, and holds it
over the step. All randomness comes from the generator passed to :meth:`reset`.

Models
------
``"random"``
    Independent uniform samples in [-bound, bound] per component and step.
``"sinusoidal"``
    Smooth: ``bound * sin(2 pi f t + phi)`` per component, with frequencies f uniform in
    [0.05, 0.5] Hz and phases phi uniform in [0, 2 pi), drawn anew at every reset.
``"none"``
    Zero (the nominal system). A scenario with ``disturbance=0`` is nominal under any model.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Disturbance", "DISTURBANCE_MODELS", "make_disturbance"]

#: Names accepted by :func:`make_disturbance`.
DISTURBANCE_MODELS = ("random", "sinusoidal", "none")

#: Frequency range (Hz) of the sinusoidal model.
SINE_FREQUENCIES = (0.05, 0.5)


class Disturbance:
    """A bounded disturbance model (see the module docstring).

    Parameters
    ----------
    kind : {"random", "sinusoidal", "none"}
        The model.
    bound : float
        Largest magnitude of any component (>= 0).
    shape : (int, int)
        ``(M, k)``: agents by disturbance components.
    """

    def __init__(self, kind: str, bound: float, shape: tuple[int, int]) -> None:
        if kind not in DISTURBANCE_MODELS:
            raise ValueError(f"disturbance model must be one of {list(DISTURBANCE_MODELS)}, got {kind!r}")
        bound = float(bound)
        if not np.isfinite(bound) or bound < 0:
            raise ValueError(f"disturbance bound must be finite and >= 0, got {bound}")
        self.kind = kind
        self.bound = bound
        self.shape = (int(shape[0]), int(shape[1]))
        self._rng: np.random.Generator | None = None
        self._omega = np.zeros(self.shape)
        self._phase = np.zeros(self.shape)
        self._zero = np.zeros(self.shape)

    @property
    def nominal(self) -> bool:
        """Whether w is identically zero."""
        return self.kind == "none" or self.bound == 0.0

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode drawing from ``rng`` (the environment's generator)."""
        self._rng = rng
        if self.kind == "sinusoidal":
            f = rng.uniform(*SINE_FREQUENCIES, size=self.shape)
            self._omega = 2.0 * np.pi * f
            self._phase = rng.uniform(0.0, 2.0 * np.pi, size=self.shape)

    def sample(self, t: float) -> np.ndarray:
        """w at time ``t`` (s): shape ``(M, k)``, components in ``[-bound, bound]``."""
        if self.nominal:
            return self._zero
        if self.kind == "random":
            if self._rng is None:
                raise RuntimeError("Disturbance.sample called before reset(rng)")
            return self._rng.uniform(-self.bound, self.bound, size=self.shape)
        return self.bound * np.sin(self._omega * t + self._phase)

    def __repr__(self) -> str:
        return f"Disturbance({self.kind!r}, bound={self.bound}, shape={self.shape})"


def make_disturbance(kind: str, bound: float, n_agents: int, components: int) -> Disturbance:
    """A :class:`Disturbance` of ``kind`` for ``n_agents`` agents with ``components`` each."""
    return Disturbance(kind, bound, (n_agents, components))
