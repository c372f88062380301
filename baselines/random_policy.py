"""Uniformly random actions: the floor every other policy should beat."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

__all__ = ["RandomPolicy", "seeded_random"]


class RandomPolicy:
    """Actions drawn uniformly from each agent's action space (a float32 ``Box``).

    Parameters
    ----------
    seed : int or None
        Seed of the ``np.random.Generator``. With a seed the generator is re-created on
        every :meth:`reset`, so each episode sees the same action stream; with ``None``
        it is seeded from the OS once, at construction.
    """

    def __init__(self, seed: int | None = None) -> None:
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
        self.seed = None if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed)
        self._spaces: dict[str, Any] = {}

    def reset(self, env: Any) -> None:
        """Read the action spaces; reseed when the policy has a seed."""
        self._spaces = {a: env.action_space(a) for a in env.scenario.agent_names}
        if self.seed is not None:
            self.rng = np.random.default_rng(self.seed)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """A uniform sample of every observed agent's action space."""
        if not self._spaces:
            raise RuntimeError("RandomPolicy.act called before reset(env)")
        out = {}
        for agent in observations:
            space = self._spaces[agent]
            out[agent] = self.rng.uniform(space.low, space.high).astype(np.float32)
        return out

    def __repr__(self) -> str:
        return f"RandomPolicy(seed={self.seed})"


def seeded_random(**kwargs: Any) -> RandomPolicy:
    """The registered ``"random"`` policy: :class:`RandomPolicy` with ``seed=0`` unless given."""
    kwargs.setdefault("seed", 0)
    return RandomPolicy(**kwargs)
