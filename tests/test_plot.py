"""Tests of stt_env.plot and examples/plot_tubes.py (headless, Agg)."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stt_env.paper import paper_tubes
from stt_env.plot import (
    check_trajectories,
    normalised_error,
    plot_spatial,
    plot_tubes,
    save,
    tube_series,
)
from stt_env.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"


def _centre_paths(tubes, n=51):
    times = np.linspace(0.0, tubes.horizon, n)
    return times, {a: tubes[a].center(times) for a in tubes}


def test_importing_plot_does_not_import_matplotlib():
    code = (
        "import sys, stt_env, stt_env.plot; assert 'matplotlib' not in sys.modules, "
        "'matplotlib imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_series_and_normalised_error():
    tubes = paper_tubes("omni4")
    times, paths = _centre_paths(tubes)
    lo, hi = tube_series(tubes, times)["R1"]
    assert lo.shape == hi.shape == (51, 2) and np.all(hi > lo)
    err = normalised_error(tubes, paths, times)
    np.testing.assert_allclose(err["R2"], 0.0, atol=1e-12)
    err = normalised_error(tubes, {"R1": lo}, times)
    np.testing.assert_allclose(err["R1"], -1.0, atol=1e-12)


def test_plot_tubes_grid_and_save(tmp_path):
    tubes = paper_tubes("drone4")
    times, paths = _centre_paths(tubes)
    fig = plot_tubes(tubes, paths, times, title="drone4")
    assert len(fig.axes) == 3 * 4
    assert any(len(ax.lines) == 3 for ax in fig.axes)  # two boundaries and the trajectory
    out = save(fig, tmp_path / "sub" / "tubes.png")
    assert out.read_bytes()[:8] == PNG
    fig = plot_tubes(tubes, paths, times, normalised=True)
    assert len(fig.axes) == 12
    assert plot_tubes(tubes).axes  # tubes alone


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_plot_spatial(name, tmp_path):
    sc = get_scenario(name)
    tubes = paper_tubes("drone4" if name == "drone4" else "omni4")
    times, paths = _centre_paths(tubes)
    fig = plot_spatial(sc, tubes, paths, times)
    assert len(fig.axes) == (3 if name == "drone4" else 1)
    plane = fig.axes[-1]  # path, start, end and snapshot markers per agent
    assert len(plane.lines) == 4 * len(sc.agents)
    if name == "drone4":
        assert fig.axes[0].name == "3d"
    assert save(fig, tmp_path / f"{name}.png").read_bytes()[:8] == PNG
    assert plot_spatial(sc).axes  # the scenario alone


def test_bad_inputs_raise_named_errors(tmp_path):
    tubes = paper_tubes("omni4")
    times = np.linspace(0.0, 10.0, 11)
    with pytest.raises(KeyError, match="R9"):
        check_trajectories(tubes, {"R9": np.zeros((11, 2))}, times)
    with pytest.raises(ValueError, match="shape"):
        plot_tubes(tubes, {"R1": np.zeros((11, 3))}, times)
    with pytest.raises(ValueError, match="different lengths"):
        check_trajectories(tubes, {"R1": np.zeros((11, 2)), "R2": np.zeros((12, 2))}, None)
    with pytest.raises(ValueError, match="snapshots"):
        plot_spatial(get_scenario("omni4"), tubes, snapshots=-1)
    with pytest.raises(ValueError, match="PNG"):
        save(plot_tubes(tubes), tmp_path / "fig.pdf")


def test_example_plot_tubes_writes_pngs(tmp_path, monkeypatch):
    pytest.importorskip("stt_env.environment")
    monkeypatch.setattr(
        sys, "argv", ["plot_tubes.py", str(tmp_path), "--scenarios", "omni4,drone4"]
    )
    runpy.run_path(str(ROOT / "examples" / "plot_tubes.py"), run_name="__main__")
    for name in ("omni4", "drone4"):
        for kind in ("tubes", "tubes_normalised", "spatial"):
            assert (tmp_path / f"{name}_{kind}.png").read_bytes()[:8] == PNG


def test_the_unsafe_legend_entry_survives_an_obstacle_inactive_at_t0():
    import dataclasses

    from stt_env.geometry import Box
    from stt_env.scenarios import Obstacle

    sc = get_scenario("omni4")
    late = Obstacle(Box((1.0, 1.0), (2.5, 2.0)), velocity=(0.05, 0.0), active=(3.0, 6.0))
    sc = dataclasses.replace(sc, obstacles=(late,))
    fig = plot_spatial(sc)
    assert "unsafe" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_the_flown_height_ignores_nan_positions_of_finished_agents():
    from stt_env.plot import _flown_top

    sc = get_scenario("drone4")
    path = np.zeros((5, 3))
    path[:, 2] = [1.0, 2.0, 3.0, np.nan, np.nan]
    assert _flown_top(sc, {"D1": path}) == pytest.approx(3.0 * 1.3 + 0.5)
    assert _flown_top(sc, {"D1": np.full((3, 3), np.nan)}) == sc.arena.hi[2]


def test_the_end_marker_sits_at_the_last_position_before_the_agent_was_done():
    sc = get_scenario("omni4")
    path = np.array([[4.7, 0.2], [3.0, 0.3], [0.2, 0.2], [np.nan, np.nan]])
    fig = plot_spatial(sc, trajectories={"R1": path}, snapshots=0)
    ends = [ln.get_xydata() for ln in fig.axes[0].lines if ln.get_marker() == "s"]
    assert len(ends) == 1 and np.allclose(ends[0], [[0.2, 0.2]])
