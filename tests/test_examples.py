"""Every example runs, at small sizes, and prints what it promises."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(script: str, *args: str) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_quickstart_prints_the_last_info():
    out = run("quickstart.py")
    assert (
        "R1 last-step info" in out and '"in_tube": true' in out and '"tras_satisfied": true' in out
    )


def test_plug_in_policy_scores_a_user_policy_against_stt():
    out = run("plug_in_policy.py", "--episodes", "1")
    assert "| stt | 100% |" in out and "| tube_follower |" in out


def test_train_policy_runs_a_cem_loop_and_evaluates():
    out = run(
        "train_policy.py",
        "--iterations",
        "1",
        "--population",
        "2",
        "--elite",
        "1",
        "--episodes",
        "1",
    )
    assert "iteration 1/1" in out and "| cem_linear |" in out and "| stt | 100% |" in out


def test_drones_3d_writes_its_figure(tmp_path):
    png = tmp_path / "d.png"
    out = run("drones_3d.py", "--out", str(png))
    assert "T-RAS satisfied" in out and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "script",
    [
        "quickstart.py",
        "plug_in_policy.py",
        "train_policy.py",
        "drones_3d.py",
        "rl_sb3.py",
        "rl_torchrl.py",
        "rl_rllib.py",
    ],
)
def test_examples_have_a_usage_docstring(script):
    text = (ROOT / "examples" / script).read_text()
    assert (
        text.startswith('"""')
        and f"examples/{script}" in text
        and 'if __name__ == "__main__":' in text
    )


def test_rl_examples_are_run_by_the_rl_suite_only():
    """The RL recipes need the 'rl' extra: tests/test_rl_recipes.py runs them (make test-rl),
    skipping without it."""
    recipes = sorted(p.name for p in (ROOT / "examples").glob("rl_*.py"))
    assert recipes == ["rl_rllib.py", "rl_sb3.py", "rl_torchrl.py"]
    suite = (ROOT / "tests" / "test_rl_recipes.py").read_text()
    assert "pytestmark = pytest.mark.rl" in suite
    for name in recipes:
        assert f'load_example("{name[:-3]}")' in suite, name


def test_vector_env_example_keeps_every_env_in_its_tubes():
    out = run("vector_env.py", "--num-envs", "8", "--episodes", "2")
    assert out.count("8/8 envs in tube every step, 8/8 T-RAS satisfied") == 2
