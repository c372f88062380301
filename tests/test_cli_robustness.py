"""The command line under stress: SIGTERM with workers, Ray that cannot start, a re-used --out."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stt_env.cli import main

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(
    "argv",
    [
        [
            "compare",
            "omni4",
            "--policies",
            "stt,go_to_goal",
            "--episodes",
            "40",
            "--workers",
            "2",
            "--quiet",
            "--no-figures",
        ],
        [
            "benchmark",
            "--scenarios",
            "rush4",
            "--policies",
            "stt",
            "--episodes",
            "40",
            "--workers",
            "2",
            "--quiet",
            "--no-figure",
        ],
    ],
    ids=["compare", "benchmark"],
)
def test_sigterm_stops_the_pool_workers_too(argv, tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "stt_env", *argv, "--out", str(tmp_path / "out")],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    workers: list[int] = []
    deadline = time.monotonic() + 120
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = _children(proc.pid)
    assert len(workers) >= 2, f"no pool workers seen (exit {proc.poll()})"
    time.sleep(1.0)  # the workers are inside their episodes
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)  # the pipes close: no orphan holds them open
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err, err
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "pool workers outlived the main process"


def test_ray_that_cannot_start_is_one_line_and_exit_2(tmp_path):
    pytest.importorskip("ray")
    env = dict(ENV, RAY_ADDRESS="127.0.0.1:1")  # nobody listens on port 1
    t0 = time.monotonic()
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "stt_env",
            "compare",
            "omni4",
            "--backend",
            "ray",
            "--episodes",
            "1",
            "--policies",
            "go_to_goal",
            "--quiet",
            "--out",
            str(tmp_path / "o"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    elapsed = time.monotonic() - t0
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and "RAY_ADDRESS='127.0.0.1:1'" in lines[0]
        and "Traceback" not in out.stderr
    ), lines
    assert elapsed < 30, f"took {elapsed:.0f} s"


def test_compare_twice_into_one_directory_leaves_only_the_second_run(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    common = ["--episodes", "1", "--quiet", "--out", str(out)]
    assert main(["compare", "omni4", "--policies", "stt,go_to_goal", *common]) == 0
    first = {p.name for p in out.iterdir()}
    assert {"trajectories_stt.png", "trajectories_go_to_goal.png", "tubes_stt.png"} <= first
    assert main(["compare", "omni4", "--policies", "cbf", *common]) == 0
    second = {p.name for p in out.iterdir()}
    assert second == {
        "notes.txt",
        "summary.csv",
        "episodes.csv",
        "results.json",
        "rates.png",
        "trajectories_cbf.png",
        "tubes_cbf.png",
    }
    assert main(["compare", "omni4", "--policies", "cbf", "--no-figures", *common]) == 0
    assert {p.name for p in out.iterdir()} == {
        "notes.txt",
        "summary.csv",
        "episodes.csv",
        "results.json",
    }
    assert (out / "notes.txt").read_text() == "mine"
    assert (
        "cbf" in (out / "summary.csv").read_text()
        and "go_to_goal" not in (out / "summary.csv").read_text()
    )
