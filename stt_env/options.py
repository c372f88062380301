"""The environment's options: one frozen, validated dataclass shared by every env view.

``parallel_env(scenario, render_mode, **options)`` and ``vector_env(scenario, num_envs,
**options)`` both build an :class:`EnvOptions` from their keywords; unknown keywords raise
``TypeError`` naming them, bad values ``ValueError``/``TypeError`` naming value and
expectation. :func:`options_table` renders the table in the docs from the fields' metadata.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Callable

import numpy as np

from .dynamics import DISTURBANCE_MODELS
from .scenarios import max_steps

__all__ = ["EnvOptions", "options_table", "OPTION_NAMES", "MAX_SUBSTEPS", "MAX_RENDER_SIZE"]

#: Most physics substeps per control step (each substep is a full contact resolution).
MAX_SUBSTEPS = 1000

#: Largest frame side (pixels) of ``render_size``.
MAX_RENDER_SIZE = 8192


def _doc(text: str, default_text: str | None = None) -> dict:
    return {"doc": text, "default": default_text}


@dataclass(frozen=True)
class EnvOptions:
    """Options of the STT environments (see each field's ``doc`` metadata)."""

    tubes: Any = field(
        default=None,
        metadata=_doc(
            "TubeSet to score against",
            "the scenario's shipped or cached tubes (never synthesised here: NoTubesError)",
        ),
    )
    max_cycles: int | None = field(
        default=None,
        metadata=_doc(
            "episode length in steps (at most the scenario's step cap, scenarios.max_steps())",
            "ceil((t_c + stay_time) / dt)",
        ),
    )
    stay_time: float | None = field(
        default=None,
        metadata=_doc(
            "extra time (s) after t_c in which agents must stay in their targets; tubes are held "
            "at t_c",
            "the scenario's stay_time",
        ),
    )
    substeps: int = field(
        default=1,
        metadata=_doc(
            "physics substeps per control step, 1 to MAX_SUBSTEPS = 1000 (both integrations are "
            "exact for piecewise-constant inputs)"
        ),
    )
    disturbance: str = field(
        default="random",
        metadata=_doc(
            "disturbance model: "
            + ", ".join(repr(m) for m in DISTURBANCE_MODELS)
            + " (bound: Scenario.disturbance)"
        ),
    )
    obs_tube: bool = field(
        default=False, metadata=_doc("append the agent's tube bounds at t to its observation")
    )
    obs_obstacles: bool = field(
        default=False,
        metadata=_doc(
            "append, per unsafe box, the vector from the centre to its nearest point and its "
            "velocity (zero while inactive)"
        ),
    )
    reward: str = field(
        default="dense",
        metadata=_doc(
            "reward: 'dense' (progress / initial distance, -1/T per contact, unsafe and "
            "out-of-tube step, +1 at t_c), "
            "'shaped' (progress, -1 per contact / unsafe step, +10 at t_c in the target) or "
            "'sparse' (+1 at the task's end when T-RAS holds)"
        ),
    )
    reward_fn: Callable | None = field(
        default=None,
        metadata=_doc(
            "parallel_env only: reward_fn(env, agent, info) -> float replaces the default reward"
        ),
    )
    init_margin: float = field(
        default=0.1,
        metadata=_doc(
            "start positions are uniform in the start box shrunk by this fraction of its half-size"
        ),
    )
    heading_noise: float = field(
        default=0.0,
        metadata=_doc("omni: initial headings uniform in [-heading_noise, heading_noise] rad"),
    )
    render_size: tuple = field(
        default=(480, 480),
        metadata=_doc("frame width and height in pixels, 16 to MAX_RENDER_SIZE = 8192 each"),
    )
    broadphase: str = field(
        default="numpy",
        metadata=_doc(
            "omni: which arenas get exact contact resolution, all ('numpy', faster for every "
            "shipped scenario) or those "
            "pymunk's collision detection flags ('pymunk'); the same result"
        ),
    )

    def __post_init__(self) -> None:
        if not isinstance(self.disturbance, str) or self.disturbance not in DISTURBANCE_MODELS:
            hint = ""
            if isinstance(self.disturbance, (int, float)) and not isinstance(
                self.disturbance, bool
            ):
                hint = (
                    "; to change the bound use get_scenario(name, "
                    f"disturbance={self.disturbance!r})"
                )
            raise ValueError(
                f"disturbance must be a model name, one of {list(DISTURBANCE_MODELS)}, got "
                f"{self.disturbance!r}{hint}"
            )
        if self.stay_time is not None:
            stay = _number("stay_time", self.stay_time)
            if not (math.isfinite(stay) and stay >= 0):
                raise ValueError(
                    f"stay_time must be a finite number >= 0 s, got {self.stay_time!r}"
                )
            object.__setattr__(self, "stay_time", stay)
        if self.reward not in ("dense", "shaped", "sparse"):
            raise ValueError(f"reward must be 'dense', 'shaped' or 'sparse', got {self.reward!r}")
        if self.reward_fn is not None and not callable(self.reward_fn):
            raise TypeError(
                "reward_fn must be callable (env, agent, info) -> float, got "
                f"{type(self.reward_fn).__name__}"
            )
        margin = _number("init_margin", self.init_margin)
        if not (0.0 <= margin < 1.0):
            raise ValueError(f"init_margin must be in [0, 1), got {self.init_margin!r}")
        object.__setattr__(self, "init_margin", margin)
        noise = _number("heading_noise", self.heading_noise)
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"heading_noise must be >= 0 rad, got {self.heading_noise!r}")
        object.__setattr__(self, "heading_noise", noise)
        object.__setattr__(self, "substeps", _count("substeps", self.substeps, MAX_SUBSTEPS))
        if self.max_cycles is not None:
            cycles = _count("max_cycles", self.max_cycles, max_steps())
            object.__setattr__(self, "max_cycles", cycles)
        size = self.render_size
        ints = hasattr(size, "__len__") and not isinstance(size, (str, bytes)) and len(size) == 2
        ints = ints and all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in size
        )
        if not ints:
            raise ValueError(
                f"render_size must be (width, height), two integers in pixels, got {size!r}"
            )
        width, height = (int(v) for v in size)
        if not (16 <= width <= MAX_RENDER_SIZE and 16 <= height <= MAX_RENDER_SIZE):
            raise ValueError(
                f"render_size must be between 16 x 16 and {MAX_RENDER_SIZE} x {MAX_RENDER_SIZE} "
                f"pixels, got {size!r}"
            )
        object.__setattr__(self, "render_size", (width, height))
        for name in ("obs_tube", "obs_obstacles"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {value!r}")
            object.__setattr__(self, name, bool(value))
        if self.broadphase not in ("pymunk", "numpy"):
            raise ValueError(f"broadphase must be 'pymunk' or 'numpy', got {self.broadphase!r}")

    @classmethod
    def from_kwargs(cls, options: dict[str, Any]) -> "EnvOptions":
        """Build from keywords; ``TypeError`` naming unknown ones."""
        unknown = sorted(set(options) - set(OPTION_NAMES))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown}; valid options: {list(OPTION_NAMES)}")
        return cls(**options)


def _number(name: str, value: Any) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        and not hasattr(value, "__float__")
    ):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _count(name: str, value: Any, cap: int) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        and not hasattr(value, "__index__")
    ):
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if value != value or value in (math.inf, -math.inf) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if value > cap:
        raise ValueError(f"{name} must be at most {cap}, got {value!r}")
    return int(value)


#: Option names, in declaration order.
OPTION_NAMES = tuple(f.name for f in fields(EnvOptions))


def options_table() -> str:
    """A Markdown table of the options: name, default, meaning (generated from the dataclass)."""
    rows = ["| option | default | meaning |", "| --- | --- | --- |"]
    for f in fields(EnvOptions):
        default = f.metadata.get("default") or repr(f.default)
        rows.append(f"| `{f.name}` | {default} | {f.metadata['doc']} |")
    return "\n".join(rows)
