"""The rollout engine: the vector core at B = 1, at B > 1 and any PettingZoo env score alike."""

import numpy as np
import pytest

import stt_env
from stt_env.environment import parallel_env
from stt_env.results import summarize
from stt_env.rollout import EpisodeAccumulator, RolloutTask


def pettingzoo_env(scenario, **options):
    return parallel_env(scenario, **options)


@pytest.mark.parametrize("policy", ["stt", "go_to_goal", "shield:go_to_goal", "random"])
def test_vector_core_at_b1_equals_the_pettingzoo_path_and_b3(policy):
    vector_b1 = stt_env.evaluate(policy, "omni4_dynamic", episodes=3, seed=5)
    dicts = stt_env.evaluate(policy, "omni4_dynamic", episodes=3, seed=5, env_fn=pettingzoo_env)
    vector_b3 = stt_env.evaluate(policy, "omni4_dynamic", episodes=3, seed=5, num_envs=3)
    assert [r.to_dict() for r in vector_b1.records] == [r.to_dict() for r in dicts.records]
    assert [r.to_dict() for r in vector_b3.records] == [r.to_dict() for r in dicts.records]
    assert all(r.error is None for r in dicts.records)


def test_a_task_runs_any_contiguous_chunk_with_its_own_indices_and_seeds():
    task = RolloutTask("go_to_goal", stt_env.get_scenario("omni4"), seed=10, num_envs=2)
    whole = task.run(range(4))
    parts = task.run([0, 1]) + task.run([2, 3])
    assert [r.to_dict() for r in whole] == [r.to_dict() for r in parts]
    assert [(r.index, r.seed) for r in whole] == [(0, 10), (1, 11), (2, 12), (3, 13)]


def test_an_accumulator_without_steps_is_a_failed_episode():
    acc = EpisodeAccumulator(0, 0, ["a", "b"])
    acc.record.started_in_start = True
    rec = acc.finish()
    assert not rec.tras_success and rec.steps == 0 and rec.reach_time == {"a": None, "b": None}


def test_per_agent_tras_marks_only_the_agent_that_failed():
    """Agent b is unsafe once, agent c starts outside its start box: the episode fails T-RAS,
    agent a alone meets its own, and the summary's per-agent share is 1/3."""
    acc = EpisodeAccumulator(0, 0, ["a", "b", "c"])
    acc.set_started([True, True, False])
    info = {
        "in_tube": np.ones(3, bool),
        "contact": np.zeros(3, int),
        "unsafe": np.array([False, True, False]),
        "effort": np.zeros(3),
        "min_separation": np.ones(3),
        "cost": np.zeros(3),
        "reached": np.ones(3, bool),
        "reach_time": np.ones(3),
        "in_target": np.ones(3, bool),
        "tras_satisfied": [True, True, True],
    }
    acc.add_step([0, 1, 2], info, 0.0)
    rec = acc.finish()
    assert rec.tras_agents == {"a": True, "b": False, "c": False}
    assert not rec.tras_success and not rec.started_in_start
    assert summarize([rec])["tras_agent_share"] == pytest.approx(1 / 3)


@pytest.mark.parametrize("num_envs", [1, 2])
def test_stt_meets_every_agents_tras_and_go_to_goal_not(num_envs):
    res = {
        p: stt_env.evaluate(p, "omni4", episodes=2, seed=0, num_envs=num_envs)
        for p in ("stt", "go_to_goal")
    }
    assert res["stt"].summary["tras_agent_share"] == 1.0
    assert res["stt"].summary["tras_success_rate"] == 1.0
    assert res["go_to_goal"].summary["tras_agent_share"] < 1.0
