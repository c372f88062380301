"""``python -m stt_env verify``: exit 0 (ok), 1 (violations), 2 (bad input, one line)."""

import json
import subprocess
import sys

import pytest

from stt_env import get_scenario, paper_tubes, save_scenario
from stt_env.cli import main


def _run(capsys, *argv):
    code = main(["verify", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_paper_tubes_fail_with_exit_1(capsys):
    code, out, err = _run(capsys, "omni4", "paper", "--radius", "0")
    assert code == 1 and not err
    assert out.startswith("omni4 (r = 0.0 m) with tubes paper:")
    assert "FAILED: 66 conditions, margin -0.031 m" in out
    assert "target    R4       dim 0 upper at t=10.0000 s by 0.031 m" in out
    code, out, _ = _run(capsys, "drone4", "--radius", "0")  # 'paper' is the default
    assert code == 1 and "collision D2/D4    at t=7.0503 s by 0.00909607 m" in out


def test_shipped_tubes_pass_with_exit_0(capsys):
    code, out, err = _run(capsys, "omni4", "shipped")
    assert code == 0 and not err and "\nOK: 66 conditions" in out


def test_files_for_scenario_and_tubes(capsys, tmp_path):
    scenario_file, tubes_file = tmp_path / "task.json", tmp_path / "tubes.json"
    save_scenario(get_scenario("drone4", agent_radius=0.0), scenario_file)
    paper_tubes("drone4").to_json(tubes_file)
    code, out, _ = _run(capsys, str(scenario_file), str(tubes_file))
    assert code == 1 and "drone4 (r = 0.0 m)" in out and "FAILED: 94 conditions" in out


def _error(capsys, *argv) -> str:
    code, out, err = _run(capsys, *argv)
    assert code == 2 and not out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("stt-env verify: error: ")
    return lines[0]


def test_unknown_scenario(capsys):
    from stt_env.scenarios import SCENARIOS

    assert f"unknown scenario 'omni9'; registered: {sorted(SCENARIOS)}" in _error(capsys, "omni9")


@pytest.mark.parametrize(
    "content, message",
    [
        ("{not json", "not valid JSON"),
        (
            json.dumps({"tubes": {"R1": {"lower": [[0, 1]]}}}),
            "tubes['R1'] is missing key(s) ['horizon', 'upper']",
        ),
        (json.dumps({"tubes": {"R1": 5}}), "tubes['R1'] must be an object"),
        (json.dumps({"format": "x/9", "tubes": {}}), "format 'x/9'"),
        (
            json.dumps({"tubes": {"R1": {"horizon": 10, "lower": [[0, "a"]], "upper": [[1, 1]]}}}),
            "tubes['R1']",
        ),
    ],
)
def test_malformed_tube_json(capsys, tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    assert message in _error(capsys, "omni4", str(path))


def test_other_bad_inputs(capsys, tmp_path):
    paper_tubes("drone4").to_json(tmp_path / "drone.json")
    assert "does not match scenario 'omni4'" in _error(
        capsys, "omni4", str(tmp_path / "drone.json")
    )
    assert "No such file" in _error(capsys, "omni4", str(tmp_path / "missing.json"))
    assert "prints tubes only for ['omni4', 'drone4']" in _error(capsys, "omni4_dynamic", "paper")
    assert "agent_radius" in _error(capsys, "omni4", "--radius", "-1")
    save_scenario(get_scenario("omni4"), tmp_path / "mine.json")
    text = (tmp_path / "mine.json").read_text().replace('"name": "omni4"', '"name": "mine"')
    (tmp_path / "mine.json").write_text(text)
    assert "no shipped tubes for scenario 'mine'" in _error(
        capsys, str(tmp_path / "mine.json"), "shipped"
    )


def test_module_entry_point_exit_codes():
    ok = subprocess.run(
        [sys.executable, "-m", "stt_env", "verify", "omni4", "shipped"],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "stt_env", "verify", "omni4", "paper", "--radius", "0"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1 and "margin -0.031 m" in bad.stdout
    err = subprocess.run(
        [sys.executable, "-m", "stt_env", "verify", "nope"], capture_output=True, text=True
    )
    assert (
        err.returncode == 2
        and err.stderr.count("\n") == 1
        and "unknown scenario 'nope'" in err.stderr
    )
