"""Errors raised by tube synthesis."""

from __future__ import annotations

from typing import Any

__all__ = ["InfeasibleSpecError", "SynthesisTimeout"]


class InfeasibleSpecError(ValueError):
    """No tube set was found for the scenario within the templates tried.

    Attributes
    ----------
    conflicts : list of str
        Agents, obstacles or pairs that conflict, as far as can be told.
    tried : list of dict
        The template settings (degree, segments, ...) that were tried.
    """

    def __init__(
        self, message: str, conflicts: list[str] | None = None, tried: list[dict] | None = None
    ) -> None:
        super().__init__(message)
        self.conflicts = list(conflicts or [])
        self.tried = list(tried or [])


class SynthesisTimeout(TimeoutError):
    """The time limit ran out.

    Attributes
    ----------
    best : TubeSet or None
        The best tube set found that passes ``verify()``, if any.
    """

    def __init__(self, message: str, best: Any = None) -> None:
        super().__init__(message)
        self.best = best
