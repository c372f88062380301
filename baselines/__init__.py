"""Baseline policies for the stt_env benchmark, all following :class:`stt_env.policy.Policy`.

``POLICIES`` maps a name to a zero-argument factory; ``"stt"`` is the paper's
controller (:class:`stt_env.controller.STTController`, imported on first use).

======================  ===========================================================
name                    policy
======================  ===========================================================
``random``              :class:`RandomPolicy` -- uniform in the action space
``go_to_goal``          :class:`GoToGoal` -- proportional, paced to arrive by t_c
``potential_field``     :class:`PotentialField` -- attraction plus repulsion
``cbf``                 :class:`CBFSafetyFilter` -- go-to-goal through a CBF-QP filter
``stt``                 the STT controller of the paper
``ppo``                 :class:`LearnedPolicy` -- an MLP trained with PPO (shipped weights, numpy)
``ppo_shield_trained``  the same network trained with the tube shield in the loop (run unshielded)
======================  ===========================================================
"""

from __future__ import annotations

from typing import Any, Callable

from .base import ReactivePolicy, saturate
from .cbf_filter import CBFSafetyFilter, project_halfspaces
from .go_to_goal import GoToGoal
from .learned import LearnedPolicy
from .potential_field import PotentialField
from .random_policy import RandomPolicy

__all__ = [
    "POLICIES",
    "make_policy",
    "RandomPolicy",
    "GoToGoal",
    "PotentialField",
    "CBFSafetyFilter",
    "LearnedPolicy",
    "ReactivePolicy",
    "saturate",
    "project_halfspaces",
]


def _stt(**kwargs: Any) -> Any:
    from stt_env.controller import STTController

    return STTController(**kwargs)


def _ppo_shield_trained(**kwargs: Any) -> LearnedPolicy:
    kwargs.setdefault("algorithm", "ppo-shield")
    return LearnedPolicy(**kwargs)


def _random(**kwargs: Any) -> RandomPolicy:
    kwargs.setdefault("seed", 0)
    return RandomPolicy(**kwargs)


#: Policy name -> factory (keyword arguments go to the constructor).
POLICIES: dict[str, Callable[..., Any]] = {
    "stt": _stt,
    "go_to_goal": GoToGoal,
    "potential_field": PotentialField,
    "cbf": CBFSafetyFilter,
    "random": _random,
    "ppo": LearnedPolicy,
    "ppo_shield_trained": _ppo_shield_trained,
}


def make_policy(name: str, **kwargs: Any) -> Any:
    """A new policy from :data:`POLICIES`; ``KeyError`` listing the names otherwise."""
    try:
        factory = POLICIES[name]
    except KeyError:
        raise KeyError(f"unknown policy {name!r}; known policies: {sorted(POLICIES)}") from None
    return factory(**kwargs)
