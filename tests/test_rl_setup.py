"""The setup of the RL recipes agrees with itself: the rl extra, make test-rl and the core's
requirements.

Light (no RL library needed): ``make test-rl`` installs its pinned torch before the extra, so the
extra's torch bound must accept that build and no newer one, and ray[rllib]'s gymnasium pin must
lie inside the core's gymnasium requirement (docs/rl.md).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RAY_GYMNASIUM_PIN = "1.2.2"  # ray[rllib] 2.61 requires gymnasium==1.2.2


def _project() -> dict:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _requirement(requirements: list[str], name: str):
    from packaging.requirements import Requirement

    found = [Requirement(r) for r in requirements if Requirement(r).name == name]
    assert len(found) == 1, (name, requirements)
    return found[0]


def test_make_test_rl_installs_a_torch_the_rl_extra_keeps():
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    pinned = re.search(r"^TORCH := torch==(\S+)$", makefile, re.M)
    assert pinned, "Makefile: TORCH := torch==<version>"
    version = pinned.group(1)
    torch = _requirement(_project()["project"]["optional-dependencies"]["rl"], "torch")
    assert torch.specifier.contains(version) and torch.specifier.contains(f"{version}+cpu")
    major, minor = (int(x) for x in version.split(".")[:2])
    assert not torch.specifier.contains(f"{major}.{minor + 1}.0"), (
        "the extra must not let pip pick a newer torch"
    )
    # the venv of make test-rl is its own, installed torch first, then the extra with the tests
    recipe = makefile[
        makefile.index("$(RL_STAMP): pyproject.toml") : makefile.index("test-rl: $(RL_STAMP)")
    ]
    assert recipe.index("'$(TORCH)'\n") < recipe.index("-e '.[test,rl]'")
    assert "RL_VENV := .venv-rl" in makefile and ".venv-rl/" in (ROOT / ".gitignore").read_text(
        encoding="utf-8"
    )


def test_rllib_gymnasium_pin_is_inside_the_core_requirement():
    gymnasium = _requirement(_project()["project"]["dependencies"], "gymnasium")
    assert gymnasium.specifier.contains(RAY_GYMNASIUM_PIN)
    assert not gymnasium.specifier.contains(
        "1.0.0"
    )  # stt_env.vector needs gymnasium.vector.AutoresetMode


def test_the_rl_marker_is_registered():
    markers = _project()["tool"]["pytest"]["ini_options"]["markers"]
    assert any(m.startswith("rl:") for m in markers)
