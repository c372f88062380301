"""The tube shield as a PettingZoo wrapper: shield the actions an RL library sends.

``ShieldWrapper(env)`` is a ``pettingzoo.ParallelEnv`` around an stt_env environment. Each
``step(actions)`` treats ``actions`` as the wrapped policy's output and applies the tube shield
of :mod:`stt_env.shielding` (same blend, same settings) using the observations the library
was given last, so training runs with the shield in the loop (safe exploration): every
executed action is the shielded one.

What the library learns from is the user's choice (``learn_from``): ``info[agent]["action"]``
holds the shielded action (``"shielded"``, the default: what was executed, e.g. for
off-policy replay) or the raw one (``"raw"``: what the policy sampled, e.g. for on-policy
log-probabilities). ``info[agent]`` also holds ``shield_weight`` (the policy's smallest
per-component weight this step, 1 = untouched), ``shield_intervened`` (the action was changed)
and ``shield_change`` (Euclidean norm of the change): numbers and bools, like every other info
value. ``intervention_penalty`` c > 0 subtracts ``c * change`` from each agent's reward, so a
policy can learn to need the shield less.

:class:`VectorShieldWrapper` does the same for the vector env: actions (B, M, act_dim) in, the
same five returns out, with ``infos["action"]`` (B, M, act_dim) and ``shield_weight``,
``shield_intervened``, ``shield_change`` as (B, M) arrays; envs reset by the autoreset start
their shield state over.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from pettingzoo.utils import BaseParallelWrapper

from .environment import parallel_env
from .shielding import Shield

__all__ = ["ShieldWrapper", "VectorShieldWrapper", "shield_env"]


class _Pending:
    """The wrapped 'policy' of the wrapper's shield: the actions the library just sent."""

    def __init__(self) -> None:
        self.actions: Mapping[str, np.ndarray] = {}

    def reset(self, env: Any) -> None:
        self.actions = {}

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: self.actions[a] for a in observations}

    def act_batch(
        self, observations: np.ndarray, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        return self.actions


class ShieldWrapper(BaseParallelWrapper):
    """Applies the tube shield to every action sent to ``env`` (see the module docstring).

    Parameters
    ----------
    env : STTParallelEnv
        An stt_env parallel environment (anything with ``scenario``, ``tubes``,
        ``observation_layout`` and the PettingZoo parallel API).
    tubes : TubeSet, optional
        Tubes the shield keeps the agents in (default ``env.tubes``).
    learn_from : {"shielded", "raw"}
        Which action ``info[agent]["action"]`` reports.
    intervention_penalty : float
        Reward penalty per unit of action change (>= 0).
    **settings
        Shield settings (:data:`stt_env.shielding.SHIELD_SETTINGS`), ``stt_gains``.
    """

    def __init__(
        self,
        env: Any,
        tubes: Any = None,
        learn_from: str = "shielded",
        intervention_penalty: float = 0.0,
        **settings: Any,
    ) -> None:
        super().__init__(env)
        if learn_from not in ("shielded", "raw"):
            raise ValueError(f"learn_from must be 'shielded' or 'raw', got {learn_from!r}")
        penalty = float(intervention_penalty)
        if not (np.isfinite(penalty) and penalty >= 0):
            raise ValueError(
                f"intervention_penalty must be finite and >= 0, got {intervention_penalty!r}"
            )
        self.learn_from = learn_from
        self.intervention_penalty = penalty
        self._pending = _Pending()
        self.shield = Shield(self._pending, tubes, **settings)
        self._obs: dict[str, np.ndarray] | None = None
        self._row: dict[str, int] = {}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.shield.reset(self.env)
        self._row = {a: j for j, a in enumerate(self.env.scenario.agent_names)}
        self._obs = obs
        return obs, infos

    def step(self, actions: Mapping[str, Any]):
        if self._obs is None:
            raise RuntimeError("ShieldWrapper.step called before reset()")
        raw = {}
        for agent, action in actions.items():
            if agent not in self._obs:
                raise KeyError(
                    f"action for agent {agent!r}, which has no current observation "
                    f"(agents: {sorted(self._obs)})"
                )
            shape = self.env.action_space(agent).shape
            a = np.asarray(action, dtype=float)
            if a.shape != shape or not np.isfinite(a).all():
                raise ValueError(
                    f"action of agent {agent!r} must be a finite array of shape {shape}, got "
                    f"{action!r}"
                )
            raw[agent] = a
        self._pending.actions = raw
        shielded = self.shield.act({a: self._obs[a] for a in raw})
        obs, rewards, terminations, truncations, infos = self.env.step(shielded)
        weights = self.shield.last_weights
        for agent in raw:
            if agent not in infos:
                continue
            bounds = self.env.action_space(agent)
            change = float(
                np.linalg.norm(shielded[agent] - np.clip(raw[agent], bounds.low, bounds.high))
            )
            info = infos[agent]
            info["action"] = (
                shielded[agent]
                if self.learn_from == "shielded"
                else raw[agent].astype(bounds.dtype)
            )
            info["shield_weight"] = float(np.min(weights[self._row[agent]]))
            info["shield_intervened"] = change > self.shield.settings["tol"]
            info["shield_change"] = change
            if self.intervention_penalty and agent in rewards:
                rewards[agent] = float(rewards[agent]) - self.intervention_penalty * change
        self._obs = obs
        return obs, rewards, terminations, truncations, infos


class VectorShieldWrapper:
    """The tube shield on the actions sent to an :class:`~stt_env.vector.STTVectorEnv` (see the
    module).

    Parameters are those of :class:`ShieldWrapper`; ``venv`` must autoreset (the default).
    """

    def __init__(
        self,
        venv: Any,
        tubes: Any = None,
        learn_from: str = "shielded",
        intervention_penalty: float = 0.0,
        **settings: Any,
    ) -> None:
        if learn_from not in ("shielded", "raw"):
            raise ValueError(f"learn_from must be 'shielded' or 'raw', got {learn_from!r}")
        penalty = float(intervention_penalty)
        if not (np.isfinite(penalty) and penalty >= 0):
            raise ValueError(
                f"intervention_penalty must be finite and >= 0, got {intervention_penalty!r}"
            )
        if not getattr(venv, "autoreset", False):
            raise ValueError("VectorShieldWrapper needs a vector env with autoreset=True")
        self.venv = venv
        self.learn_from = learn_from
        self.intervention_penalty = penalty
        self._pending = _Pending()
        self.shield = Shield(self._pending, tubes, **settings)
        self._obs: np.ndarray | None = None
        self._start: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:  # scenario, tubes, spaces, layout of the vector env
        if name in ("venv", "_obs", "_start", "_pending", "shield"):
            raise AttributeError(name)
        return getattr(self.venv, name)

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        obs, infos = self.venv.reset(seed=seed, options=options)
        self.shield.reset(self.venv)
        self._obs, self._start = obs, np.ones(self.venv.num_envs, dtype=bool)
        return obs, infos

    def step(self, actions: np.ndarray):
        if self._obs is None:
            raise RuntimeError("VectorShieldWrapper.step called before reset()")
        raw = self.venv.core.check_actions(actions, self.venv.possible_agents).astype(
            float
        )  # before any state changes; a copy, in float64
        self._pending.actions = raw
        shielded = self.shield.act_batch(self._obs, episode_start=self._start)
        obs, rewards, terminations, truncations, infos = self.venv.step(shielded)
        high = self.venv.single_action_space.high
        change = np.linalg.norm(shielded - np.clip(raw, -high, high), axis=-1)
        infos["action"] = shielded if self.learn_from == "shielded" else raw.astype(np.float32)
        infos["shield_weight"] = self.shield.last_weights.min(axis=-1)
        infos["shield_intervened"] = change > self.shield.settings["tol"]
        infos["shield_change"] = change
        if self.intervention_penalty:
            rewards = rewards - self.intervention_penalty * change
        self._obs, self._start = obs, terminations[:, 0] | truncations[:, 0]
        return obs, rewards, terminations, truncations, infos


def shield_env(env: Any, **kwargs: Any) -> ShieldWrapper:
    """``ShieldWrapper(env, **kwargs)``; ``env`` may also be a scenario name or ``Scenario``."""
    if isinstance(env, str) or not hasattr(env, "step"):
        env = parallel_env(env)
    return ShieldWrapper(env, **kwargs)
