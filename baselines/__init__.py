"""Baseline policies for the stt_env benchmark, all following :class:`stt_env.policy.Policy`.

``POLICIES`` is the policy registry (:data:`stt_env.policy_registry.POLICIES`): name -> class
or factory, filled from the ``stt_env.policies`` entry points (pyproject.toml); ``"stt"`` is the
paper's controller (:class:`stt_env.controller.STTController`).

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

from stt_env.policy_registry import POLICIES, make_policy

from .base import ReactivePolicy, saturate
from .cbf_filter import CBFSafetyFilter, project_halfspaces
from .go_to_goal import GoToGoal
from .learned import LearnedPolicy, ppo_shield_trained
from .potential_field import PotentialField
from .random_policy import RandomPolicy, seeded_random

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
    "seeded_random",
    "ppo_shield_trained",
]
