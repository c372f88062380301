"""Per-env tasks: the batch core with one task per env, the vector bank env and its seeding
contract, STT and the shield on it, and held-out splits of a bank."""

from __future__ import annotations

import numpy as np
import pytest

from stt_env.core import BatchCore
from stt_env.options import EnvOptions
from stt_env.task_bank import BankSpec, build_bank


@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    """Five verified 3-agent omni tasks with one unsafe box each (built once, ~1 s)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("STT_ENV_CACHE", str(tmp_path_factory.mktemp("bank-cache")))
    yield build_bank(BankSpec(size=5, n_agents=3, n_obstacles=1))
    mp.undo()


def _assert_scores_equal(got, want, b, where):
    for key, value in want.info_arrays().items():
        np.testing.assert_array_equal(
            got.info_arrays()[key][b], value[0], err_msg=f"{where}: {key}"
        )


@pytest.mark.parametrize("reward", ["dense", "shaped", "sparse"])
def test_a_per_env_core_steps_each_env_as_a_single_core_of_its_task(bank, reward):
    """Env b of a per-env core, its task set, steps bit for bit as a single-scenario core of that
    task (starts, observations with the tube and obstacle fields, scores, rewards), across a
    change of task in some envs."""
    opts = {"obs_tube": True, "obs_obstacles": True, "reward": reward}
    template, tubes0 = bank[0]
    B = 6
    core = BatchCore(template, B, EnvOptions.from_kwargs({**opts, "tubes": tubes0}), True)
    tasks = [bank[b % len(bank)] for b in range(B)]
    core.set_tasks(np.arange(B), tasks)
    singles = [BatchCore(sc, 1, EnvOptions.from_kwargs({**opts, "tubes": t})) for sc, t in tasks]
    rng = np.random.default_rng(0)
    high = core.act_high

    def reset(ids, seeds):
        got = core.reset(ids, [np.random.default_rng(s) for s in seeds])
        for i, (b, s) in enumerate(zip(ids, seeds)):
            want = singles[b].reset([0], [np.random.default_rng(s)])
            for key, value in want.info_arrays().items():
                np.testing.assert_array_equal(got.info_arrays()[key][i], value[0], err_msg=key)

    reset(list(range(B)), [10 + b for b in range(B)])
    for step in range(120):
        if step == 60:  # envs 1 and 4 change task and start over
            new = [bank[3], bank[0]]
            core.set_tasks([1, 4], new)
            singles[1] = BatchCore(
                new[0][0], 1, EnvOptions.from_kwargs({**opts, "tubes": new[0][1]})
            )
            singles[4] = BatchCore(
                new[1][0], 1, EnvOptions.from_kwargs({**opts, "tubes": new[1][1]})
            )
            reset([1, 4], [7, 8])
        a = rng.uniform(-high, high, size=(B, 3, high.size))
        score = core.step(a)
        obs, rew = core.observe(), core.reward(score)
        for b in range(B):
            want = singles[b].step(a[b : b + 1])
            _assert_scores_equal(score, want, b, f"step {step} env {b}")
            np.testing.assert_array_equal(rew[b], singles[b].reward(want)[0])
            np.testing.assert_array_equal(obs[b], singles[b].observe()[0])
    assert core.task_of(1)[0] == bank[3][0] and core.task_of(2)[0] == bank[2][0]


def test_set_tasks_refuses_an_unlike_task_and_changes_nothing(bank):
    from stt_env.scenarios import random_scenario

    template, tubes0 = bank[0]
    core = BatchCore(template, 3, EnvOptions.from_kwargs({"tubes": tubes0}), per_env_tasks=True)
    core.set_tasks([0, 1, 2], [bank[1], bank[2], bank[3]])
    before = (core._obs_templates.copy(), core._tube_tables.copy(), core.scorer._targets.copy())
    other = random_scenario(3, 2, seed=1, horizon=template.horizon)
    with pytest.raises(ValueError, match="2 unsafe boxes"):
        core.set_tasks([0, 1], [bank[4], (other, tubes0)])
    longer = random_scenario(3, 1, seed=1, horizon=template.horizon + 1)
    with pytest.raises(ValueError, match="horizon"):
        core.set_tasks([2], [(longer, tubes0)])
    after = (core._obs_templates, core._tube_tables, core.scorer._targets)
    for x, y in zip(before, after):
        np.testing.assert_array_equal(x, y)
    assert core.task_of(0)[0] == bank[1][0]
    single = BatchCore(template, 2, EnvOptions.from_kwargs({"tubes": tubes0}))
    with pytest.raises(RuntimeError, match="per_env_tasks=True"):
        single.set_tasks([0], [bank[1]])


def test_the_rigid_model_refuses_per_env_tasks():
    pytest.importorskip("pymunk")
    from stt_env.scenarios import get_scenario
    from stt_env.tubes import Tube, TubeSet

    sc = get_scenario("omni4_rigid")
    lo, hi = sc.arena.lo_array[:, None], sc.arena.hi_array[:, None]
    tubes = TubeSet({a: Tube(lo, hi, sc.horizon) for a in sc.agent_names})
    with pytest.raises(ValueError, match="rigid model"):
        BatchCore(sc, 2, EnvOptions.from_kwargs({"tubes": tubes}), per_env_tasks=True)
