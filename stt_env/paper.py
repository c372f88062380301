"""The paper's printed tube tables (Basu, Das, Jagtap: Tables 3 and 4) as TubeSets.

The coefficients are those printed (power basis in t); ``stt_env/data/paper_tubes.json``
records how each entry was read. Robots R1..R4 and drones D1..D4 carry the same names
as the agents of the built-in ``omni4`` and ``drone4`` scenarios.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

from .tubes import TubeSet

__all__ = ["PAPER_TABLES", "paper_tubes"]

#: Scenarios with a printed tube table.
PAPER_TABLES = ("omni4", "drone4")


@lru_cache(maxsize=None)
def _tables() -> dict:
    return json.loads(resources.files("stt_env").joinpath("data/paper_tubes.json").read_text())


def paper_tubes(name: str) -> TubeSet:
    """The paper's tubes for ``"omni4"`` or ``"drone4"``; ``KeyError`` for any other name."""
    if name not in PAPER_TABLES:
        raise KeyError(f"the paper prints tubes only for {list(PAPER_TABLES)}, not {name!r}")
    tubes = TubeSet.from_power_table(_tables()[name])
    tubes.certificate["source"] = f"paper table ({name}), printed coefficients"
    return tubes
