"""The policy interface shared by the STT controller, the baselines, ``evaluate`` and users.

A policy is anything with ``reset(env)`` and ``act(observations) -> actions``; a plain
callable ``observations -> actions`` is accepted wherever a policy is (see
:func:`as_policy`). Observations and actions are dicts keyed by agent name holding
float32 arrays shaped as the environment's spaces.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy", "CallablePolicy", "as_policy"]

Observations = Mapping[str, np.ndarray]
Actions = dict[str, np.ndarray]


@runtime_checkable
class Policy(Protocol):
    """A multi-agent policy.

    ``reset(env)`` is called after every ``env.reset()``; it may read ``env.scenario``,
    ``env.tubes``, ``env.observation_layout(agent)`` and the spaces. ``act`` maps the
    observation dict of one step to the action dict of that step.
    """

    def reset(self, env: Any) -> None: ...

    def act(self, observations: Observations) -> Actions: ...


class CallablePolicy:
    """Adapts a plain callable ``observations -> actions`` to :class:`Policy`."""

    def __init__(self, fn: Callable[[Observations], Actions]) -> None:
        if not callable(fn):
            raise TypeError(f"a policy must be callable or have reset/act, got {type(fn).__name__}")
        self.fn = fn

    def reset(self, env: Any) -> None:
        """Nothing to reset."""

    def act(self, observations: Observations) -> Actions:
        """Call the wrapped function."""
        return self.fn(observations)

    def __repr__(self) -> str:
        return f"CallablePolicy({getattr(self.fn, '__name__', self.fn)!r})"


def as_policy(obj: Any) -> Policy:
    """``obj`` itself if it has ``reset`` and ``act``; a :class:`CallablePolicy` if callable."""
    if hasattr(obj, "act") and hasattr(obj, "reset"):
        return obj
    return CallablePolicy(obj)
