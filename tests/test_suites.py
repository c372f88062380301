"""Benchmark suites (stt_env.suites) and the leaderboard (stt_env.leaderboard, `stt-env
benchmark`)."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stt_env import TubeSet, evaluate, reference_tubes, verify
from stt_env.cli import main
from stt_env.suites import FROZEN, SUITES, _load, get_suite, suite_digest, suite_dir
from stt_env.synthesis.reference import shipped_path

ROOT = Path(__file__).resolve().parents[1]
SUITE = get_suite("standard-v0")
SCENARIOS = sorted({e.scenario.name for e in SUITE.entries})

#: The frozen episode seeds of standard-v0 (episode i of an entry uses seed + i).
SEEDS_V0 = {
    "rush4": 1000,
    "dock6": 1100,
    "wide4": 1200,
    "swap6": 1300,
    "swap6_nominal": 1400,
    "cross8": 1500,
    "gate4": 1600,
    "sweep6": 1700,
    "blink6": 1800,
    "swap12": 1900,
    "gates8": 2000,
    "cross10_sweep": 2100,
    "drone8": 2200,
    "drone8_nominal": 2300,
}
#: 10 % of the action bound: omni |v_i| <= 2 m/s, drone |u_i| <= 5 m/s^2.
MIN_DISTURBANCE = {"omni": 0.2, "drone": 0.5}


def test_registry_lists_every_entry_with_three_levels_and_realistic_disturbance():
    assert "standard-v0" in SUITES
    assert [e.name for e in SUITE.entries] == list(SEEDS_V0)
    assert len(SCENARIOS) >= 12 and {e.level for e in SUITE.entries} == {1, 2, 3}
    for e in SUITE.entries:
        assert e.tests and e.scenario.name.startswith("std0_")
        assert e.scenario.disturbance >= MIN_DISTURBANCE[e.scenario.dynamics]
        model = e.env.get("disturbance", "random")
        assert model in ("random", "sinusoidal", "none")
        assert (model == "none") == e.name.endswith("_nominal")
    models = {e.env["disturbance"] for e in SUITE.entries}
    assert {"random", "sinusoidal", "none"} <= models
    assert any(e.env.get("stay_time", 0) > 0 for e in SUITE.entries)
    assert sum(
        e.scenario.dynamics == "drone"
        and len(e.scenario.agents) >= 8
        and len(e.scenario.obstacles) >= 2
        for e in SUITE.entries
    )
    assert max(e.scenario.agent_radius for e in SUITE.entries) > 0.1
    assert any(ob.moving for e in SUITE.entries for ob in e.scenario.obstacles)
    assert any(
        ob.active != (0.0, float("inf")) for e in SUITE.entries for ob in e.scenario.obstacles
    )
    with pytest.raises(KeyError, match="unknown suite"):
        get_suite("standard-v9")


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_tubes_verify_and_match_the_scenario_digest(name):
    entry = next(e for e in SUITE.entries if e.scenario.name == name)
    assert shipped_path(name) == entry.tubes_path and entry.tubes_path.parent == suite_dir(
        "standard-v0"
    )
    tubes = entry.tubes()
    assert tubes.scenario_digest == entry.scenario.digest(), (
        "stale; python -m stt_env.suites synth standard-v0"
    )
    report = verify(entry.scenario, tubes)
    assert report.ok, report.summary()
    assert tubes.certificate["backend"] == "milp" and tubes.certificate["margin"] >= 0.0


def test_reference_tubes_of_a_suite_scenario_are_the_shipped_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    entry = SUITE.entry("swap6")
    assert reference_tubes(entry.scenario) == TubeSet.from_json(entry.tubes_path)
    assert list(tmp_path.iterdir()) == []  # nothing synthesised


def test_the_suite_is_frozen_seeds_and_files(tmp_path):
    assert {e.name: e.seed for e in SUITE.entries} == SEEDS_V0
    assert suite_digest(suite_dir("standard-v0")) == FROZEN["standard-v0"] == SUITE.digest
    copy = tmp_path / "v0"
    shutil.copytree(suite_dir("standard-v0"), copy)
    manifest = json.loads((copy / "suite.json").read_text())
    manifest["entries"][0]["seed"] += 1
    (copy / "suite.json").write_text(json.dumps(manifest, indent=1) + "\n")
    with pytest.raises(ValueError, match="new version"):
        _load(copy, FROZEN["standard-v0"])
    assert _load(copy, None).entries[0].seed == SEEDS_V0["rush4"] + 1  # unfrozen: a new suite may


def test_the_generator_reproduces_the_scenario_files(tmp_path):
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks/make_suite_standard_v0.py"),
            "--out",
            str(tmp_path),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": ""},
    )
    for path in tmp_path.iterdir():
        assert path.read_bytes() == (suite_dir("standard-v0") / path.name).read_bytes(), path.name


def test_a_tiny_benchmark_writes_csv_json_and_figure(tmp_path, capsys):
    out = tmp_path / "lb"
    rc = main(
        [
            "benchmark",
            "--scenarios",
            "rush4",
            "--policies",
            "stt,go_to_goal",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "| stt | 100.0% | 1/1 |" in text and "| rush4 | 1 | 100% | 0% |" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "heatmap.png",
        "leaderboard.json",
        "leaderboard.md",
        "overall.csv",
        "scenarios.csv",
    ]
    rows = list(csv.DictReader((out / "scenarios.csv").open()))
    assert [(r["entry"], r["policy"]) for r in rows] == [("rush4", "stt"), ("rush4", "go_to_goal")]
    for col in (
        "suite",
        "level",
        "scenario",
        "seed",
        "model",
        "tras_success_rate",
        "collision_rate",
        "unsafe_rate",
        "reach_time_mean",
        "effort_mean",
        "out_of_tube_step_share",
    ):
        assert col in rows[0]
    assert rows[0]["seed"] == "1000" and float(rows[0]["tras_success_rate"]) == 1.0
    overall = list(csv.DictReader((out / "overall.csv").open()))
    assert [r["policy"] for r in overall] == ["stt", "go_to_goal"]
    assert {
        "tras_success_rate",
        "collision_rate",
        "unsafe_rate",
        "reach_time_mean",
        "effort_mean",
    } <= set(overall[0])
    data = json.loads((out / "leaderboard.json").read_text())
    assert data["suite_digest"] == FROZEN["standard-v0"] and data["entries"] == ["rush4"]
    assert data["overall"]["stt"]["solved"] == 1 and len(data["scenarios"]) == 2
    # the leaderboard's numbers are evaluate's on the entry's seed, tubes and env options
    entry = SUITE.entry("rush4")
    direct = evaluate(
        "stt", entry.scenario, episodes=1, seed=entry.seed, tubes=entry.tubes(), **entry.env
    )
    assert data["scenarios"][0]["effort_mean"] == pytest.approx(direct.summary["effort_mean"])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--suite", "nope"], "unknown suite 'nope'"),
        (["--policies", "stt,nope"], "unknown policy 'nope'"),
        (["--scenarios", "nope"], "has no entry 'nope'"),
        (["--episodes", "0"], "must be >= 1"),
        (["--out", "/proc/stt_env_cannot_write_here"], "is not writable"),
    ],
)
def test_bad_arguments_fail_in_one_line_before_any_work(args, message, capsys, monkeypatch):
    import stt_env.leaderboard as lb

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(lb, "run_benchmark", boom)
    assert main(["benchmark", "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and err.startswith("stt-env benchmark: error:")


def test_unwritable_out_file_in_the_way(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["benchmark", "--quiet", "--out", str(blocker / "sub")]) == 2
    assert "is not writable" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("entry", [e.name for e in SUITE.entries])
def test_stt_satisfies_every_entry(entry):
    e = SUITE.entry(entry)
    res = evaluate("stt", e.scenario, episodes=2, seed=e.seed, tubes=e.tubes(), **e.env)
    assert res.summary["tras_success_rate"] == 1.0 and res.summary["out_of_tube_step_share"] == 0.0


def test_stale_or_broken_shipped_tubes_are_refused(tmp_path):
    copy = tmp_path / "v0"
    shutil.copytree(suite_dir("standard-v0"), copy)
    path = copy / "std0_rush4.tubes.json"
    data = json.loads(path.read_text())
    data["scenario_digest"] = "0" * 16
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="another scenario digest"):
        _load(copy, None).entry("rush4").tubes()
    data = json.loads((suite_dir("standard-v0") / "std0_rush4.tubes.json").read_text())
    data["tubes"]["R1"]["lower"][0] = [
        v - 1.0 for v in data["tubes"]["R1"]["lower"][0]
    ]  # leaves its start box
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="fail verification"):
        _load(copy, None).entry("rush4").tubes()
