"""CLI: compare / render / bench / demo write what they say; errors are one line, exit 2."""

from __future__ import annotations

import csv
import json

import pytest

from stt_env.cli import main

POLICY_FILE = '''
import numpy as np


class Still:
    """Never moves."""

    def reset(self, env):
        self.dim = env.action_space(env.possible_agents[0]).shape

    def act(self, obs):
        return {a: np.zeros(self.dim, np.float32) for a in obs}
'''


def test_compare_writes_table_csv_json_and_figures(tmp_path, capsys):
    policy_file = tmp_path / "mine.py"
    policy_file.write_text(POLICY_FILE)
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "omni4",
            "--episodes",
            "1",
            "--policies",
            f"stt,go_to_goal,{policy_file}:Still",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "| policy | T-RAS success |" in text and "| stt | 100% |" in text
    assert f"| {policy_file}:Still | 0% |" in text
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["policy"] for r in rows] == ["stt", "go_to_goal", f"{policy_file}:Still"]
    assert float(rows[0]["tras_success_rate"]) == 1.0 and float(rows[1]["tras_success_rate"]) == 0.0
    data = json.loads((out / "results.json").read_text())
    assert (
        data["scenario"]["name"] == "omni4" and data["results"]["stt"]["summary"]["episodes"] == 1
    )
    episodes = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(episodes) == 3
    assert [episodes[0][f"tras_R{k}"] for k in range(1, 5)] == ["True"] * 4  # stt, per agent
    for name in (
        "rates.png",
        "trajectories_stt.png",
        "tubes_stt.png",
        "trajectories_go_to_goal.png",
    ):
        assert (out / name).stat().st_size > 1000


@pytest.mark.parametrize(
    "argv, match",
    [
        (["compare", "omni4", "--policies", "nope", "--episodes", "1"], "unknown policy 'nope'"),
        (
            ["compare", "omni4", "--policies", "no_mod_xyz:P", "--episodes", "1"],
            "cannot import module 'no_mod_xyz'",
        ),
        (["compare", "omni4", "--episodes", "0"], "episodes must be an int >= 1"),
        (["compare", "nowhere", "--episodes", "1"], "unknown scenario 'nowhere'"),
        (
            ["compare", "omni4", "--policies", ",", "--episodes", "1"],
            "--policies needs at least one name",
        ),
        (["render", "omni4", "--out", "x.mp4"], "--out must end in .gif"),
        (["bench", "omni4", "--policies", "nope"], "unknown policy 'nope'"),
        (
            ["compare", "omni4", "--policies", "stt_env/none.py:P", "--episodes", "1"],
            "does not exist",
        ),
        (
            ["compare", "omni4", "--policies", "math:pi", "--episodes", "1"],
            "names a float, not a policy",
        ),
        (["bench", "omni4", "--policies", "os:sep"], "names a str, not a policy"),
        (["bench", "omni4", "--episodes", "0"], "--episodes must be >= 1"),
        (["synth", "omni4", "--backend", "z3", "--segments", "4", "-o", "x.json"], "milp settings"),
        (
            ["synth", "omni4", "-o", "no_such_dir_xyz/x.json"],
            "directory 'no_such_dir_xyz' does not exist",
        ),
        (
            ["render", "omni4", "--policy", "os:path", "--out", "x.gif"],
            "names a module, not a policy",
        ),
    ],
)
def test_errors_are_one_line_with_exit_2(argv, match, capsys, tmp_path):
    assert main(argv + (["--out", str(tmp_path / "o")] if argv[0] == "compare" else [])) == 2
    out, err = capsys.readouterr()
    err = err.strip()
    assert argv[0] != "bench" or not out  # bench validates before printing its table
    assert (
        match in err and len(err.splitlines()) == 1 and err.startswith(f"stt-env {argv[0]}: error:")
    )


def test_render_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "ep.gif"
    assert (
        main(
            [
                "render",
                "omni4",
                "--policy",
                "go_to_goal",
                "--out",
                str(out),
                "--fps",
                "10",
                "--max-frames",
                "5",
            ]
        )
        == 0
    )
    assert out.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    text = capsys.readouterr().out
    assert "T-RAS violated" in text and "; 5 frames," in text  # --max-frames is a maximum
    assert (
        main(["render", "omni4", "--policy", "go_to_goal", "--out", str(out), "--max-frames", "1"])
        == 0
    )
    assert "; 1 frames," in capsys.readouterr().out


def test_bench_prints_a_timing_table(capsys):
    assert main(["bench", "omni4", "--policies", "go_to_goal"]) == 0
    out = capsys.readouterr().out
    assert (
        "| policy | wall time (s) | env steps/s | T-RAS success |" in out
        and "| go_to_goal |" in out
    )


def test_demo_verifies_and_compares(tmp_path, capsys):
    assert (
        main(["demo", "--episodes", "2", "--num-envs", "2", "--out", str(tmp_path), "--no-figures"])
        == 0
    )
    out = capsys.readouterr().out
    assert "omni4 reference tubes, verified for all t" in out and ": OK:" in out
    for name in ("stt", "go_to_goal", "potential_field", "cbf", "random"):
        assert f"| {name} |" in out
    assert f"to {tmp_path}/" in out and (tmp_path / "summary.csv").exists()


def test_a_policy_constructor_error_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.py"
    bad.write_text("class NeedsArg:\n    def __init__(self, x):\n        pass\n")
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('broken at import')\n")
    assert (
        main(
            [
                "compare",
                "omni4",
                "--policies",
                f"{bad}:NeedsArg",
                "--episodes",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "cannot create policy" in capsys.readouterr().err
    assert (
        main(
            [
                "compare",
                "omni4",
                "--policies",
                f"{broken}:P",
                "--episodes",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert "RuntimeError: broken at import" in err and len(err.splitlines()) == 1


# -- issue 13: outputs checked before the work, clear messages, --debug --------------------
@pytest.fixture
def no_work(monkeypatch):
    """Episodes and synthesis fail loudly: an output error must come before them."""
    import stt_env.compare
    import stt_env.evaluation
    import stt_env.synthesis

    def boom(*args, **kwargs):
        raise AssertionError("the work ran before the output path was checked")

    monkeypatch.setattr(stt_env.compare, "compare", boom)
    monkeypatch.setattr(stt_env.evaluation, "run_episode", boom)
    monkeypatch.setattr(stt_env.synthesis, "synthesize", boom)


def _one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_outputs_are_checked_before_any_work(tmp_path, capsys, no_work):
    afile = tmp_path / "afile"
    afile.write_text("x")
    (tmp_path / "old.gif").mkdir()
    cases = [
        (
            ["compare", "omni4", "--out", str(afile / "sub"), "--episodes", "1"],
            f"{str(afile)!r} is a file, not a directory",
        ),
        (
            ["compare", "omni4", "--out", str(afile), "--episodes", "1"],
            "exists and is not a directory",
        ),
        (["demo", "--out", str(afile)], "exists and is not a directory"),
        (
            ["render", "omni4", "--out", str(tmp_path / "old.gif")],
            "is a directory; expected a file name",
        ),
        (
            ["render", "omni4", "--out", str(afile / "x.gif")],
            f"{str(afile)!r} is a file, not a directory",
        ),
        (
            ["synth", "omni4", "-o", str(afile / "o.json")],
            f"{str(afile)!r} is a file, not a directory",
        ),
    ]
    for argv, message in cases:
        assert message in _one_line_error(capsys, argv), argv


def test_empty_nested_and_non_utf8_tube_files_are_named(tmp_path, capsys):
    assert "tubes argument '' is empty; expected a tube set JSON file" in _one_line_error(
        capsys, ["verify", "omni4", ""]
    )
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    assert f"{deep}: JSON nested too deeply" in _one_line_error(
        capsys, ["verify", "omni4", str(deep)]
    )
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"tubes": {"R\xe91": 1}}')
    assert f"{latin}: not UTF-8 text" in _one_line_error(capsys, ["verify", "omni4", str(latin)])


def test_a_scenario_name_with_a_path_is_refused(tmp_path, capsys):
    from stt_env import get_scenario

    data = get_scenario("omni4").to_dict()
    data["name"] = "../../../../etc/x"
    (tmp_path / "evil.json").write_text(json.dumps(data))
    err = _one_line_error(capsys, ["verify", str(tmp_path / "evil.json"), "shipped"])
    assert "Scenario.name must be 1-64 letters" in err and '"../../../../etc/x"' in err


def test_debug_prints_the_traceback_first(capsys, monkeypatch):
    assert main(["--debug", "verify", "omni9"]) == 2
    err = capsys.readouterr().err
    from stt_env.scenarios import SCENARIOS

    assert err.startswith("Traceback") and err.rstrip().endswith(f"registered: {sorted(SCENARIOS)}")
    monkeypatch.setenv("STT_ENV_DEBUG", "1")
    assert main(["verify", "omni9"]) == 2
    assert capsys.readouterr().err.startswith("Traceback")
