"""The rollout engine: the vector core at B = 1, at B > 1 and any PettingZoo env score alike."""

import pytest

import stt_env
from stt_env.environment import parallel_env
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
