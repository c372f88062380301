"""benchmarks/shield.py: the shield table on the vector env, built-ins and suite entries, JSON +
markdown."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from stt_env import baselines
from stt_env.evaluation import evaluate
from stt_env.suites import get_suite

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "shield_benchmark", ROOT / "benchmarks" / "shield.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_builtin_cells_are_evaluates_numbers_and_unknown_policies_are_skipped_with_a_note(
    bench, tmp_path, capsys
):
    assert "no_such_policy" not in baselines.POLICIES
    assert (
        bench.main(
            [
                "--episodes",
                "2",
                "--num-envs",
                "2",
                "--scenarios",
                "omni4",
                "--policies",
                "go_to_goal,no_such_policy",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert "policy 'no_such_policy' is not registered" in capsys.readouterr().err
    data = json.loads((tmp_path / "builtins.json").read_text())
    assert data["skipped_policies"] == ["no_such_policy"] and data["failures"] == []
    cells = {c["policy"]: c for c in data["cells"]}
    assert sorted(cells) == ["go_to_goal", "stt"]
    sh = cells["go_to_goal"]
    # the shield saw every agent-step of the episodes, and the cell is evaluate's single-env result
    assert sh["shield_agent_steps"] == sh["env_agent_steps"] == 2 * 500 * 4
    ref = evaluate("shield:go_to_goal", "omni4", episodes=2, seed=0)
    assert sh["tras_episodes"] == 2 and sh["violation_steps"] == 0
    assert sh["effort_mean"] == pytest.approx(ref.summary["effort_mean"], rel=1e-12)
    assert (
        0 < sh["changed_step_share"] <= 1 and 0 < sh["weight_mean"] <= 1 and sh["change_mean"] > 0
    )
    assert cells["stt"]["changed_step_share"] is None
    md = (tmp_path / "builtins.md").read_text()
    assert (
        "| shield:go_to_goal | 2 | 2/2 | 0 | 2/2 |" in md
        and "Skipped (not registered): no_such_policy." in md
    )


def test_a_registered_ppo_is_run_shielded(bench, tmp_path, monkeypatch):
    monkeypatch.setitem(baselines.POLICIES, "ppo", baselines.GoToGoal)
    assert (
        bench.main(
            [
                "--episodes",
                "2",
                "--num-envs",
                "2",
                "--scenarios",
                "omni4",
                "--policies",
                "ppo",
                "--no-stt",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads((tmp_path / "builtins.json").read_text())
    assert [c["label"] for c in data["cells"]] == ["shield:ppo"] and data["skipped_policies"] == []


def test_a_suite_entry_runs_with_its_tubes_options_and_seed(bench, tmp_path):
    assert (
        bench.main(
            [
                "--episodes",
                "2",
                "--num-envs",
                "2",
                "--suite",
                "standard-v0",
                "--scenarios",
                "rush4",
                "--policies",
                "random",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads((tmp_path / "standard-v0.json").read_text())
    entry = get_suite("standard-v0").entry("rush4")
    for cell in data["cells"]:
        assert cell["scenario"] == "rush4" and cell["seeds"] == [entry.seed, entry.seed + 1]
        assert cell["tras_episodes"] == 2 and cell["violation_steps"] == 0
    ref = evaluate(
        "shield:random",
        entry.scenario,
        episodes=2,
        seed=entry.seed,
        tubes=entry.tubes(),
        **entry.env,
    )
    assert data["cells"][1]["effort_mean"] == pytest.approx(ref.summary["effort_mean"], rel=1e-12)


@pytest.mark.parametrize(
    "args, match",
    [
        (["--episodes", "0"], "--episodes must be >= 1, got 0"),
        (["--num-envs", "-3"], "--num-envs must be >= 1, got -3"),
        (["--seed", "-1"], "--seed must be >= 0, got -1"),
    ],
)
def test_bad_options_name_the_value_and_write_nothing(bench, tmp_path, args, match):
    with pytest.raises(ValueError, match=match):
        bench.main([*args, "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_slots_divide_the_episodes(bench):
    assert [bench.divisor_at_most(100, k) for k in (1, 7, 25, 30, 200)] == [1, 5, 25, 25, 100]
    assert bench.divisor_at_most(7, 4) == 1


def test_a_learned_policy_without_weights_for_an_entry_is_skipped_there(bench, tmp_path, capsys):
    """ppo ships weights for the built-ins only: on a suite entry its cell is skipped, named."""
    assert (
        bench.main(
            [
                "--suite",
                "standard-v0",
                "--scenarios",
                "rush4",
                "--episodes",
                "1",
                "--num-envs",
                "1",
                "--policies",
                "go_to_goal,ppo",
                "--no-stt",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert "ppo skipped on rush4" in capsys.readouterr().err
    data = json.loads((tmp_path / "standard-v0.json").read_text())
    assert [c["policy"] for c in data["cells"]] == ["go_to_goal"] and data["failures"] == []
    assert len(data["skipped_cells"]) == 1 and "std0_rush4" in data["skipped_cells"][0]
    assert "Skipped cells" in (tmp_path / "standard-v0.md").read_text()
