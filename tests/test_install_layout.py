"""How the package installs: the top-level ``baselines/`` folder is ``stt_env.baselines``."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_a_foreign_top_level_baselines_does_not_shadow_ours(tmp_path):
    foreign = tmp_path / "baselines"
    foreign.mkdir()
    (foreign / "__init__.py").write_text("FOREIGN = True\nPOLICIES = {}\n")
    (foreign / "go_to_goal.py").write_text(
        "raise ImportError('the foreign baselines were imported')\n"
    )
    code = textwrap.dedent("""
        import baselines
        assert baselines.FOREIGN
        import stt_env
        from stt_env.baselines import GoToGoal
        from stt_env.baselines.go_to_goal import GoToGoal as G2
        from stt_env.evaluation import resolve_policy
        import stt_env.baselines as ours
        assert GoToGoal is G2
        assert type(resolve_policy("go_to_goal")()) is GoToGoal
        assert ours.__file__ != baselines.__file__
        assert {"stt", "go_to_goal", "cbf", "ppo"} <= set(ours.POLICIES)
        print(ours.__file__)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()).resolve().parent != foreign.resolve()


def test_pyproject_lists_every_package_and_maps_baselines():
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = config.get("package-dir", {})
    assert mapping.get("stt_env.baselines") == "baselines"
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "stt_env").rglob("__init__.py")
    }
    found |= {
        "stt_env.baselines"
        + "".join("." + q for q in p.parent.relative_to(ROOT / "baselines").parts)
        for p in (ROOT / "baselines").rglob("__init__.py")
    }
    assert set(config["packages"]) == found
    assert "baselines" not in config["packages"]
