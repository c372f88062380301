"""benchmarks/stlpy_compare.py on stlpy's reach-avoid task (skipped without the stlpy extra)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from stt_env import stl
from stt_env.stl.polyline import polyline_holds
from stt_env.synthesis.milp import synthesize_milp
from stt_env.verification import verify

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("stlpy")
pytest.importorskip("gurobipy")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "stlpy_compare", ROOT / "benchmarks" / "stlpy_compare.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    if module.STLPY_ERROR:
        pytest.skip(module.STLPY_ERROR)
    yield module
    sys.modules.pop(spec.name, None)


def test_stlpy_reach_avoid_holds_at_its_samples_and_on_its_polyline_as_densely_sampled(bench):
    task = bench.reach_avoid()
    y, secs = bench.solve_stlpy(task)
    if y is None and "licen" in str(secs):
        pytest.skip(secs)
    assert y is not None, secs
    assert y.shape == (task["T"] + 1, 2)
    assert np.allclose(y[0], task["x0"][:2])
    t = np.arange(y.shape[0], dtype=float)
    spec = task["clauses"]
    assert stl.verdict(spec, t, y)  # stlpy's own semantics at the samples, in ours
    s = np.linspace(0.0, 1.0, 200, endpoint=False)
    td = np.concatenate([k + s for k in range(len(t) - 1)] + [t[-1:]])
    yd = np.concatenate(
        [y[k] + s[:, None] * (y[k + 1] - y[k]) for k in range(len(t) - 1)] + [y[-1:]]
    )
    assert polyline_holds(spec, t, y) == stl.verdict(spec, td, yd)


def test_the_equivalent_stt_env_scenario_synthesises_and_verifies_for_all_t(bench):
    sc = bench.scenario(bench.reach_avoid())
    tubes = synthesize_milp(sc, time_limit=120, **bench.SYNTH)
    assert verify(sc, tubes).ok
