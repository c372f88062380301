"""The policy interface shared by the STT controller, the baselines, ``evaluate`` and users.

A policy is anything with ``reset(env)`` and ``act(observations) -> actions``; a plain
callable ``observations -> actions`` is accepted wherever a policy is (see
:func:`as_policy`). Observations and actions are dicts keyed by agent name holding
float32 arrays shaped as the environment's spaces.

A policy may also offer the batched method ``act_batch(observations, episode_start=None)``
for a vector env (``reset(venv)`` first): arrays (B, M, obs_dim) in, (B, M, act_dim) out,
``episode_start`` (B,) marking envs whose episode begins at this observation (after an
autoreset). :class:`PerEnvPolicy` gives any policy that method.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy", "CallablePolicy", "as_policy", "PerEnvPolicy"]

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


class PerEnvPolicy:
    """Any policy on a vector env: one fresh copy per env and episode, fed that env's dicts.

    Parameters
    ----------
    factory : callable
        ``factory() -> Policy``, called for every env at each episode start.
    """

    def __init__(self, factory: Callable[[], Any]) -> None:
        if not callable(factory):
            raise TypeError(f"factory must be callable () -> Policy, got {type(factory).__name__}")
        self.factory = factory
        self._policies: list = []

    def reset(self, venv: Any) -> None:
        """Bind to a vector env (``num_envs``, ``possible_agents``); copies are made at the first
        act."""
        self.venv = venv
        self.names = list(venv.possible_agents)
        self._policies = [None] * int(venv.num_envs)

    def act_batch(
        self, observations: np.ndarray, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """Actions (B, M, act_dim) float32 from each env's copy (new copies where
        ``episode_start``)."""
        B = len(self._policies)
        start = (
            np.zeros(B, bool)
            if episode_start is None
            else np.asarray(episode_start, bool).reshape(B)
        )
        out = []
        for b in range(B):
            if self._policies[b] is None or start[b]:
                self._policies[b] = as_policy(self.factory())
                self._policies[b].reset(self.venv)
            act = self._policies[b].act(dict(zip(self.names, observations[b])))
            out.append(np.stack([np.asarray(act[n], dtype=np.float32) for n in self.names]))
        return np.stack(out)
