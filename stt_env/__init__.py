"""stt_env: spatiotemporal-tube (STT) control for multi-agent temporal reach-avoid-stay tasks.

Reference implementation of Basu, Das, Jagtap, *Spatiotemporal Tubes based Control of
Unknown Multi-Agent Systems for Temporal Reach-Avoid-Stay Tasks*: scenarios as data,
polynomial tubes, a sound continuous-time verifier, tube synthesis, the closed-form STT
controller and a PettingZoo benchmark environment. Nothing heavy happens at import.
"""

from . import _checkout

_checkout.install()  # before anything can import stt_env.baselines from a checkout

from . import gym_registry  # noqa: F401 - registers stt_env/<name>-v0 for gymnasium.make_vec
from .bank_env import BankParallelEnv, parallel_env
from .controller import STTController

# Every public function lives in a module of another name (``stt_env.environment``,
# ``stt_env.evaluation``, ``stt_env.verification``), so no name hides its module. The env
# imports pettingzoo/gymnasium; pymunk only when a rigid env is built, matplotlib when rendered.
from .environment import STTParallelEnv, env, raw_env
from .evaluation import EvalResult, evaluate
from .geometry import Box
from .paper import paper_tubes
from .scenarios import (
    SCENARIOS,
    AgentSpec,
    Obstacle,
    Scenario,
    get_scenario,
    load_scenario,
    random_scenario,
    register_scenario,
    save_scenario,
)
from .shielding import Shield, shield
from .suites import SUITES, get_suite, register_suite
from .synthesis import InfeasibleSpecError, SynthesisTimeout, reference_tubes, synthesize
from .task_bank import BankSpec, TaskBank, build_bank
from .tube_batch import TubeBatch
from .tubes import Tube, TubeSet
from .vector import AgentVectorEnv, STTVectorEnv, vector_env
from .verification import VerificationReport, Violation, verify

__version__ = "0.1.0"

__all__ = [
    "Box",
    "AgentSpec",
    "Obstacle",
    "Scenario",
    "SCENARIOS",
    "get_scenario",
    "load_scenario",
    "save_scenario",
    "random_scenario",
    "register_scenario",
    "SUITES",
    "get_suite",
    "register_suite",
    "Tube",
    "TubeSet",
    "paper_tubes",
    "verify",
    "VerificationReport",
    "Violation",
    "synthesize",
    "reference_tubes",
    "InfeasibleSpecError",
    "SynthesisTimeout",
    "parallel_env",
    "env",
    "raw_env",
    "STTParallelEnv",
    "BankParallelEnv",
    "BankSpec",
    "TaskBank",
    "build_bank",
    "TubeBatch",
    "vector_env",
    "STTVectorEnv",
    "AgentVectorEnv",
    "evaluate",
    "EvalResult",
    "shield",
    "Shield",
    "STTController",
]
