"""The policy registry: stt_env's policies and a third-party package's register the same way."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from stt_env import baselines
from stt_env.controller import STTController
from stt_env.policy_registry import (
    BUILTIN,
    BUILTIN_WRAPPERS,
    ENTRY_POINT_GROUP,
    POLICIES,
    WRAPPER_GROUP,
    make_policy,
    register_policy,
    resolve_policy,
)

ROOT = Path(__file__).resolve().parents[1]


def test_builtin_table_is_what_pyproject_declares():
    tomllib = pytest.importorskip("tomllib")
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    assert eps[ENTRY_POINT_GROUP] == BUILTIN
    assert eps[WRAPPER_GROUP] == BUILTIN_WRAPPERS


def test_names_resolve_to_the_registered_classes():
    assert baselines.POLICIES is POLICIES
    assert isinstance(resolve_policy("stt")(), STTController)
    assert type(make_policy("go_to_goal")) is baselines.GoToGoal
    assert make_policy("random").seed == 0
    assert type(resolve_policy("shield:cbf")().policy) is baselines.CBFSafetyFilter
    with pytest.raises(KeyError, match="unknown policy 'nope'.*go_to_goal"):
        resolve_policy("nope")


def test_register_policy_refuses_a_taken_name_and_bad_names(monkeypatch):
    monkeypatch.setattr(POLICIES, "_loaded", dict(POLICIES._loaded))
    with pytest.raises(ValueError, match="'stt' is already registered"):
        register_policy("stt", baselines.GoToGoal)
    with pytest.raises(ValueError, match="without ':'"):
        register_policy("a:b", baselines.GoToGoal)
    with pytest.raises(TypeError, match="must be callable"):
        register_policy("x", 3)
    register_policy("mine", baselines.GoToGoal)
    assert type(resolve_policy("mine")()) is baselines.GoToGoal


def test_a_third_party_entry_point_is_found_by_evaluate(tmp_path):
    (tmp_path / "thirdparty_policy.py").write_text(
        textwrap.dedent("""
        from stt_env.baselines import GoToGoal

        class Hold(GoToGoal):
            name = "hold"
    """)
    )
    info = tmp_path / "thirdparty_policy-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: thirdparty-policy\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nhold = thirdparty_policy:Hold\n"
    )
    code = textwrap.dedent("""
        import stt_env
        from stt_env.policy_registry import POLICIES
        assert "hold" in POLICIES and "stt" in POLICIES, sorted(POLICIES)
        res = stt_env.evaluate("hold", "omni4", episodes=1)
        assert res.policy == "hold" and res.summary["errors"] == 0, res
        print(type(POLICIES["hold"]()).__module__)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]), MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "thirdparty_policy"
