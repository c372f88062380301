"""The learned baseline: an MLP trained with PPO, run in numpy alone (no torch needed).

``LearnedPolicy()`` (registered as ``"ppo"`` in :data:`stt_env.baselines.POLICIES`) loads, at
``reset(env)``, the shipped weights for ``env.scenario`` (``stt_env/data/policies/ppo_<name>.npz``,
made by ``benchmarks/train_ppo.py``) or a file given as ``weights=``. Each step it computes the
portable features of :mod:`stt_env.baselines.learned_features` from the default observation and the
env's tubes, runs the network (:class:`stt_env.baselines.learned_weights.MLPWeights`) and acts with
the deterministic command ``tanh(mu)`` mapped to an action by
:class:`stt_env.baselines.learned_actions.CommandMap`. It keeps no state between steps, so ``act``
and ``act_batch`` give the same actions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .learned_actions import CommandMap
from .learned_features import FeatureMap
from .learned_weights import MLPWeights, shipped_weights

__all__ = ["LearnedPolicy", "ppo_shield_trained"]

_CACHE: dict[tuple[str, float], MLPWeights] = {}


def _load(path: Path, scenario: Any, features: int, dim: int) -> MLPWeights:
    """Weights from ``path``, cached by (path, modification time)."""
    if not path.is_file():
        raise FileNotFoundError(f"no weights file {str(path)!r}")
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _CACHE:
        _CACHE[key] = MLPWeights.load(path)
    return _CACHE[key].require(scenario, features, dim)


class LearnedPolicy:
    """A trained MLP policy (see the module docstring).

    Parameters
    ----------
    weights : str or Path, optional
        A weights ``.npz``; default: the weights shipped for the env's scenario.
    algorithm : str
        Prefix of the shipped file name: ``"ppo"`` (plain PPO) or ``"ppo-shield"`` (PPO trained
        with the tube shield in the loop and an intervention penalty; registered as
        ``"ppo_shield_trained"``).
    """

    def __init__(self, weights: str | Path | None = None, algorithm: str = "ppo") -> None:
        self.weights_path = None if weights is None else Path(weights)
        self.algorithm = str(algorithm)
        self.scenario: Any = None
        self.net: MLPWeights | None = None

    def reset(self, env: Any) -> None:
        """Load the weights for ``env.scenario`` and build the feature and action maps.

        Raises
        ------
        FileNotFoundError
            No weights are shipped for the scenario (named) and none were given.
        ValueError
            The weights were trained for another scenario, feature version or size.
        """
        scenario = env.scenario
        names = list(scenario.agent_names)
        layout = dict(env.observation_layout(names[0]))
        self.features = FeatureMap(scenario, env.tubes, layout)
        space = env.action_space(names[0]) if hasattr(env, "action_space") else None
        self.commands = CommandMap(scenario, layout, getattr(space, "high", None))
        path = self.weights_path or shipped_weights(scenario.name, self.algorithm)
        self.net = _load(path, scenario, self.features.size_out, int(scenario.dim))
        self.scenario, self.names = scenario, names

    def act_batch(
        self, observations: np.ndarray, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """Actions (B, M, act_dim) float32 for observations (B, M, obs_dim); ``episode_start`` is
        unused."""
        if self.net is None:
            raise RuntimeError("LearnedPolicy.act_batch called before reset(env)")
        obs = np.asarray(observations)
        command = np.tanh(self.net.mean(self.features(obs)))
        return self.commands(command, obs)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One action per agent; needs every agent's observation (the features use all tubes)."""
        if self.net is None:
            raise RuntimeError("LearnedPolicy.act called before reset(env)")
        missing = [n for n in self.names if n not in observations]
        if missing:
            raise KeyError(f"LearnedPolicy needs every agent's observation; missing {missing}")
        obs = np.stack([np.asarray(observations[n]) for n in self.names])[None]
        actions = self.act_batch(obs)[0]
        return {n: actions[j] for j, n in enumerate(self.names) if n in observations}

    def __repr__(self) -> str:
        return (
            f"LearnedPolicy(weights={str(self.weights_path) if self.weights_path else None!r}, "
            f"algorithm={self.algorithm!r})"
        )


def ppo_shield_trained(**kwargs: Any) -> LearnedPolicy:
    """The registered ``"ppo_shield_trained"`` policy: the weights trained with the shield in the
    loop."""
    kwargs.setdefault("algorithm", "ppo-shield")
    return LearnedPolicy(**kwargs)
