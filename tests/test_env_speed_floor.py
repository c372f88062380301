"""benchmarks/env_speed.py's floor kernel does the env's own irreducible work: from the same
state and actions (the disturbance off, so w = 0 in both) it moves the robots exactly as
omni4's integrator does (when nothing touches) and writes the env's observation, column for
column, bit for bit."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import stt_env

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("env_speed", ROOT / "benchmarks" / "env_speed.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_floor_kernel_writes_the_envs_observation_from_the_envs_motion(bench):
    B = 6
    venv = stt_env.vector_env("omni4", B, seed=3, disturbance="none")
    venv.reset()
    core = venv.core
    f = bench.floor_state(B)
    w = np.zeros((B, 4, 3))
    rng = np.random.default_rng(0)
    for k in range(12):
        # small actions from the start boxes: free motion, nothing touches (asserted)
        a = rng.uniform(-0.3, 0.3, size=(B, 4, 3))
        f["p"][...], f["theta"][...] = core.positions, core.headings
        obs, *_, infos = venv.step(a)
        assert not infos["contact"].any()
        f["t"][...] = infos["t"][:, 0]
        tail = [f[key] for key in ("dt", "lo", "hi", "box_lo", "box_hi", "r", "horizon")]
        tail += [f[key] for key in ("fixed", "low", "high", "sep", "obs", "rot", "heading")]
        bench.floor_step(f["p"], f["theta"], f["vel"], a, w, f["t"], *tail)
        np.testing.assert_array_equal(f["p"], core.positions)
        np.testing.assert_array_equal(f["theta"], core.headings)
        np.testing.assert_array_equal(f["obs"], obs)
        np.testing.assert_array_equal(f["sep"] - 2 * f["r"], infos["min_separation"])
