"""Synthesis at scale: lazy constraint generation, feasible random tasks, progress, time limit."""

from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np
import pytest

import stt_env.synthesis.milp as milp
from stt_env.cli import main
from stt_env.geometry import Box
from stt_env.scenarios import (
    DYNAMICS,
    HORIZON_FACTOR,
    AgentSpec,
    Obstacle,
    Scenario,
    random_scenario,
    save_scenario,
)
from stt_env.synthesis import SynthesisTimeout, synthesize
from stt_env.synthesis.lazy import Hulls, straight_tube
from stt_env.synthesis.milp import infeasible_alone
from stt_env.tubes import TubeSet
from stt_env.verification import verify


def _two(start_b, target_b, obstacles=(), min_width=0.1) -> Scenario:
    return Scenario(
        name="two",
        dynamics="omni",
        arena=Box((0.0, 0.0), (5.0, 5.0)),
        horizon=10.0,
        dt=0.02,
        agents=(
            AgentSpec("A", Box((0.2, 2.2), (0.7, 2.7)), Box((4.2, 2.2), (4.7, 2.7))),
            AgentSpec("B", Box(*start_b), Box(*target_b)),
        ),
        obstacles=tuple(obstacles),
        agent_radius=0.1,
        min_width=min_width,
        disturbance=0.05,
    )


def test_hulls_find_the_crossing_pair_and_the_box_on_the_way():
    crossing = _two(
        ((2.2, 0.2), (2.7, 0.7)), ((2.2, 4.2), (2.7, 4.7)), [Obstacle(Box((3.0, 2.0), (3.5, 2.9)))]
    )
    hulls = Hulls(crossing, [(t, t + 1.0) for t in range(10)])
    tubes = {0: straight_tube(crossing, 0), 1: straight_tube(crossing, 1)}
    broken = hulls.broken(tubes, 0.0)
    # the two straight tubes meet in the middle of [0, 10] s, A drives through the box
    assert {("pair", 0, 1, 4), ("pair", 0, 1, 5)} <= broken
    assert ("ob", 0, 0, 6) in broken and not any(k[0] == "ob" and k[1] == 1 for k in broken)
    assert ("pair", 0, 1, 0) not in broken  # far apart at the start
    # as a fixed tube the same conflict is found, and already-active keys are skipped
    fixed = hulls.broken({0: tubes[0]}, 0.0, fixed={1: tubes[1]}, skip={("fix", 0, 1, 4)})
    assert ("fix", 0, 1, 5) in fixed and ("fix", 0, 1, 4) not in fixed
    # parallel lanes 1.5 m apart never conflict
    apart = _two(((0.2, 0.7), (0.7, 1.2)), ((4.2, 0.7), (4.7, 1.2)))
    lanes = {0: straight_tube(apart, 0), 1: straight_tube(apart, 1)}
    assert Hulls(apart, [(t, t + 1.0) for t in range(10)]).broken(lanes, 0.05) == set()


@pytest.mark.parametrize("dynamics", ["omni", "drone"])
def test_lazy_and_full_encodings_both_verify(dynamics):
    sc = random_scenario(6, 3, seed=2, dynamics=dynamics)
    lazy = synthesize(sc)
    full = synthesize(sc, lazy=False, corridor=None)
    for tubes in (lazy, full):
        assert verify(sc, tubes).ok
        assert tubes.certificate["margin"] > 0
    assert (
        lazy.certificate["settings"]["lazy"] is True
        and full.certificate["settings"]["lazy"] is False
    )


@pytest.mark.parametrize("n", [4, 16, 64])
@pytest.mark.parametrize("dynamics", ["omni", "drone"])
def test_random_horizon_follows_the_stated_rule(n, dynamics):
    speed = DYNAMICS[dynamics].tube_limits["speed"]
    for seed in range(5):
        sc = random_scenario(n, n // 2, seed, dynamics=dynamics)
        trip = max(float(np.max(np.abs(a.target.center - a.start.center))) for a in sc.agents)
        assert sc.horizon == max(
            20.0 if dynamics == "drone" else 10.0, math.ceil(HORIZON_FACTOR * (trip + 1) / speed)
        )
        assert sc.horizon * speed >= 2 * trip  # room for twice the longest trip at the speed cap


@pytest.mark.parametrize("dynamics", ["omni", "drone"])
def test_every_agent_of_a_large_random_task_has_a_tube_alone(dynamics):
    sc = random_scenario(24, 12, seed=0, dynamics=dynamics)
    assert infeasible_alone(sc, time_limit=300) == {}


def test_infeasible_alone_names_an_agent_that_cannot_make_it_in_time():
    sc = dataclasses.replace(random_scenario(4, 2, seed=0), horizon=1.0)
    far = infeasible_alone(sc)
    assert far and all("speed cap" in why or "cannot" in why for why in far.values())


def test_time_limit_is_honoured_within_seconds():
    sc = random_scenario(48, 24, seed=0)
    t0 = time.perf_counter()
    with pytest.raises(SynthesisTimeout):
        synthesize(sc, time_limit=2.0)
    assert time.perf_counter() - t0 < 2.0 + 5.0


def test_cli_synth_progress_and_time_limit(tmp_path, capsys):
    small = tmp_path / "small.json"
    save_scenario(random_scenario(5, 2, seed=1), small)
    out = tmp_path / "small.tubes.json"
    assert main(["synth", str(small), "--progress", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "(5/5 agents" in text and "lazy round" in text and "best margin so far" in text
    assert verify(random_scenario(5, 2, seed=1), TubeSet.from_json(out)).ok

    big = tmp_path / "big.json"
    save_scenario(random_scenario(48, 24, seed=0), big)
    out = tmp_path / "big.tubes.json"
    t0 = time.perf_counter()
    assert main(["synth", str(big), "--time-limit", "2", "-o", str(out)]) == 2
    assert time.perf_counter() - t0 < 2.0 + 5.0
    assert "time limit" in capsys.readouterr().err and not out.exists()


def test_cli_synth_ctrl_c_leaves_no_half_written_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "omni.tubes.json"
    out.write_text("old")
    calls = []
    real = milp._Model.solve

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, *args)

    monkeypatch.setattr(milp._Model, "solve", interrupted)
    sc = tmp_path / "s.json"
    save_scenario(random_scenario(5, 2, seed=1), sc)
    assert main(["synth", str(sc), "-o", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert out.read_text() == "old" and not list(tmp_path.glob("*.tmp"))

    # interrupted while writing: the old file stays whole
    monkeypatch.setattr(milp._Model, "solve", real)

    def replace_interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", replace_interrupted)
    assert main(["synth", str(sc), "-o", str(out)]) == 130
    assert out.read_text() == "old" and not list(tmp_path.glob("*.tmp"))


def test_time_limit_stops_building_a_huge_joint_model():
    sc = random_scenario(96, 48, seed=0, dynamics="drone")
    prob = milp._Problem.build(sc, 5, 8, milp.MilpSettings())
    t0 = time.perf_counter()
    att = milp._solve(prob, range(96), {}, milp._Clock(1.0), False)
    assert att.status == "timeout" and time.perf_counter() - t0 < 1.0 + 3.0
