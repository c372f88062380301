"""Rendering: rgb_array frames (2-D and 3-D), headless human mode, GIF export, lazy matplotlib."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import stt_env
from stt_env.render import save_episode_gif


def rollout_frames(name, n_frames, size=(160, 120)):
    env = stt_env.parallel_env(name, render_mode="rgb_array", render_size=size)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    frames = [env.render()]
    for _ in range(n_frames - 1):
        for _ in range(5):
            env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
        frames.append(env.render())
    assert len(env.trail) == 5 * (n_frames - 1) + 1
    env.close()
    return frames


@pytest.mark.parametrize("name", ["omni4_dynamic", "drone4"])
def test_rgb_array_frames(name):
    frames = rollout_frames(name, 3)
    for f in frames:
        assert f.shape == (120, 160, 3) and f.dtype == np.uint8
        assert f.min() < 100 and f.max() > 200  # something is drawn on a light background
    assert not np.array_equal(frames[0], frames[-1])  # agents (and the sweeping box) moved


def test_human_mode_is_headless_safe():
    env = stt_env.parallel_env("omni4", render_mode="human", render_size=(100, 100), max_cycles=2)
    env.reset(seed=0)
    assert env.render() is None
    env.step({a: np.zeros(3, np.float32) for a in env.agents})  # human mode renders every step
    env.close()


def test_render_without_mode_and_before_reset():
    env = stt_env.parallel_env("omni4")
    env.reset(seed=0)
    with pytest.warns(Warning, match="render_mode"):
        assert env.render() is None
    env = stt_env.parallel_env("omni4", render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        env.render()
    with pytest.raises(ValueError, match="render_size"):
        stt_env.parallel_env("omni4", render_size=(4, 4))


def test_save_episode_gif(tmp_path):
    from PIL import Image

    frames = rollout_frames("omni4", 4)
    path = save_episode_gif(frames, tmp_path / "ep.gif", fps=10)
    with Image.open(path) as im:
        assert im.n_frames == 4 and im.size == (160, 120)


def test_save_episode_gif_rejects_bad_input(tmp_path):
    good = np.zeros((20, 30, 3), np.uint8)
    with pytest.raises(ValueError, match="at least one frame"):
        save_episode_gif([], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="frame 1"):
        save_episode_gif([good, np.zeros((20, 31, 3), np.uint8)], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="frame 0"):
        save_episode_gif([good.astype(float)], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="fps"):
        save_episode_gif([good], tmp_path / "a.gif", fps=0)
    with pytest.raises(ValueError, match=".avi"):
        save_episode_gif([good], tmp_path / "a.avi")


def test_save_mp4_or_clear_error(tmp_path):
    from matplotlib import animation

    good = np.zeros((20, 30, 3), np.uint8)
    if animation.writers.is_available("ffmpeg"):
        assert save_episode_gif([good, good], tmp_path / "a.mp4").stat().st_size > 0
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            save_episode_gif([good], tmp_path / "a.mp4")


@pytest.mark.parametrize("broadphase, pymunk_loaded", [("numpy", "False"), ("pymunk", "True")])
def test_import_and_env_do_not_import_matplotlib(broadphase, pymunk_loaded):
    code = (
        f"import sys, stt_env; e = stt_env.parallel_env('omni4', broadphase={broadphase!r}); "
        "e.reset(seed=0); e.step({a: [0.0, 0.0, 0.0] for a in e.agents}); "
        "print('matplotlib' in sys.modules, 'pymunk' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", pymunk_loaded]  # pymunk only for its broadphase
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, stt_env; print('pymunk' in sys.modules or 'matplotlib' in sys.modules)",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert out == "False"
