"""The frozen STL suite stl-v0 (issue 19): its entries, shipped tubes and STT on them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stt_env import stl
from stt_env.evaluation import evaluate
from stt_env.stl.clauses import kind_of, walk
from stt_env.suites import FROZEN, get_suite, suite_digest, suite_dir

ROOT = Path(__file__).resolve().parents[1]
SUITE = get_suite("stl-v0")
STLPY_TASKS = (
    "reach_avoid",
    "either_or",
    "narrow",
    "multi_target",
    "random_multi_target",
    "key_door",
    "stepping_stones",
)


def test_entries_cover_the_stlpy_tasks_models_and_clause_kinds():
    names = [e.name for e in SUITE.entries]
    assert len(names) >= 8
    for task in STLPY_TASKS:
        assert any(n.startswith(task) for n in names), task
    assert {e.scenario.dynamics for e in SUITE.entries} == {"omni", "drone"}
    assert {len(e.scenario.agents) for e in SUITE.entries} <= set(range(2, 9))
    assert min(len(e.scenario.agents) for e in SUITE.entries) == 2
    assert max(len(e.scenario.agents) for e in SUITE.entries) == 8
    kinds = {kind_of(c) for e in SUITE.entries for a in e.scenario.agents for _, c in walk(a.spec)}
    assert kinds == {"reach", "stay", "avoid", "until", "either"}
    assert any(
        isinstance(c, stl.Stay) and len(c.boxes) > 1
        for e in SUITE.entries
        for a in e.scenario.agents
        for _, c in walk(a.spec)
    )  # stepping stones: a union
    for e in SUITE.entries:
        assert all(a.spec for a in e.scenario.agents) and e.tests
        assert e.scenario.disturbance >= {"omni": 0.2, "drone": 0.5}[e.scenario.dynamics]


def test_frozen_and_reproduced_by_the_generator(tmp_path):
    assert suite_digest(suite_dir("stl-v0")) == FROZEN["stl-v0"]
    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks/make_suite_stl_v0.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
        env={"PYTHONPATH": str(ROOT), "PATH": ""},
    )
    for f in sorted(tmp_path.glob("*.json")):
        assert f.read_bytes() == (suite_dir("stl-v0") / f.name).read_bytes(), f.name


@pytest.mark.parametrize("entry", [e.name for e in SUITE.entries])
def test_shipped_tubes_verify_every_clause_with_recorded_witnesses(entry):
    e = SUITE.entry(entry)
    tubes = e.tubes()  # digest and verify() checked
    assert set(tubes.certificate["stl"]) == {a.name for a in e.scenario.agents}
    for a in e.scenario.agents:
        assert len(tubes.certificate["stl"][a.name]) == len(a.spec)


@pytest.mark.parametrize(
    "entry", ["key_door2", "stepping_stones2", "drone_sequence4", "either_or3"]
)
def test_stt_satisfies_the_spec_on_a_few_seeds(entry):
    e = SUITE.entry(entry)
    res = evaluate(
        "stt",
        e.scenario,
        episodes=2,
        seed=e.seed,
        num_envs=2,
        record_trajectories=True,
        tubes=e.tubes(check=False),
        **e.env,
    )
    for rec in res.records:
        assert rec.error is None and rec.out_of_tube_step_share == 0 and rec.tras_success
        t = np.arange(rec.trajectory.shape[0]) * e.scenario.dt
        for j, a in enumerate(e.scenario.agents):
            assert stl.verdict(stl.agent_clauses(e.scenario, a.name), t, rec.trajectory[:, j]), (
                a.name
            )


def test_figure_of_tubes_and_clause_windows(tmp_path):
    pytest.importorskip("matplotlib")
    from stt_env.stl.figure import plot_spec_tubes

    e = SUITE.entry("key_door2")
    tubes = e.tubes(check=False)
    out = tmp_path / "fig.png"
    plot_spec_tubes(e.scenario, tubes, "K0", path=out, witnesses=tubes.certificate["stl"]["K0"])
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize("entry", ["key_door2", "stepping_stones2"])
def test_the_shield_works_on_stl_tubes_unchanged(entry):
    """go-to-goal breaks these specs alone; shielded by the STT law on the STL tubes it meets
    them."""
    e = SUITE.entry(entry)
    tubes = e.tubes(check=False)
    for policy, expect in (("go_to_goal", False), ("shield:go_to_goal", True)):
        res = evaluate(
            policy,
            e.scenario,
            episodes=2,
            seed=e.seed,
            num_envs=2,
            record_trajectories=True,
            tubes=tubes,
            **e.env,
        )
        for rec in res.records:
            t = np.arange(rec.trajectory.shape[0]) * e.scenario.dt
            ok = (
                rec.collisions == 0
                and rec.unsafe_steps == 0
                and all(
                    stl.verdict(stl.agent_clauses(e.scenario, a.name), t, rec.trajectory[:, j])
                    for j, a in enumerate(e.scenario.agents)
                )
            )
            assert ok == expect, (policy, rec.seed)
