"""Per-env tasks: the batch core with one task per env, the vector bank env and its seeding
contract, STT and the shield on it, and held-out splits of a bank."""

from __future__ import annotations

import numpy as np
import pytest
from stt_env.baselines.learned_features import FeatureMap
from stt_env.baselines.learned_weights import MLPWeights

import stt_env
from stt_env import STTController, vector_env
from stt_env.bank_env import BankParallelEnv
from stt_env.core import BatchCore
from stt_env.options import EnvOptions
from stt_env.scenarios import get_scenario, random_scenario
from stt_env.shield_wrapper import VectorShieldWrapper
from stt_env.task_bank import BankSpec, TaskBank, build_bank
from stt_env.tube_batch import TubeBatch
from stt_env.tubes import Tube, TubeSet
from stt_env.vector import AgentVectorEnv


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

    sc = get_scenario("omni4_rigid")
    lo, hi = sc.arena.lo_array[:, None], sc.arena.hi_array[:, None]
    tubes = TubeSet({a: Tube(lo, hi, sc.horizon) for a in sc.agent_names})
    with pytest.raises(ValueError, match="rigid model"):
        BatchCore(sc, 2, EnvOptions.from_kwargs({"tubes": tubes}), per_env_tasks=True)


# -- the vector env over a bank ---------------------------------------------------------------
def _pz_rows(obs, rew, term, trunc, infos, names):
    """A parallel env's dict outputs as (M, ...) arrays, agent order ``names``."""
    return (
        np.stack([obs[a] for a in names]),
        np.array([rew[a] for a in names]),
        np.array([term[a] for a in names]),
        np.array([trunc[a] for a in names]),
        {k: np.array([infos[a][k] for a in names]) for k in infos[names[0]]},
    )


def test_sub_env_b_of_seed_k_plays_the_bank_env_of_seed_k_plus_b(bank):
    """The seeding contract, step for step under the same actions, across autoresets (whose
    tasks and seeds follow the bank env's unseeded resets)."""

    B, k = 4, 11
    opts = {"obs_tube": True, "max_cycles": 40}  # short episodes: several autoresets
    venv = vector_env(bank, B, seed=k, **opts)
    obs, _ = venv.reset()
    names = venv.possible_agents
    pz = [BankParallelEnv(bank, **opts) for _ in range(B)]
    first = [e.reset(seed=k + b)[0] for b, e in enumerate(pz)]
    for b in range(B):
        np.testing.assert_array_equal(obs[b], np.stack([first[b][a] for a in names]))
        assert venv.task_index[b] == pz[b].task_index == bank.index(k + b)
        assert venv.scenario_of(b) == pz[b].scenario and venv.tubes.of(b) == pz[b].tubes
    rng = np.random.default_rng(1)
    high = venv.single_action_space.high
    tasks = set()
    for step in range(130):
        a = rng.uniform(-high, high, size=(B, len(names), high.size)).astype(np.float32)
        obs, rew, term, trunc, infos = venv.step(a)
        for b, env in enumerate(pz):
            out = env.step({n: a[b, j] for j, n in enumerate(names)})
            o, r, te, tr, inf = _pz_rows(*out, names)
            done = te.all() or tr.all()
            np.testing.assert_array_equal(infos["final_obs"][b] if done else obs[b], o)
            np.testing.assert_array_equal(rew[b], r)
            np.testing.assert_array_equal(term[b], te)
            np.testing.assert_array_equal(trunc[b], tr)
            for key, value in inf.items():
                np.testing.assert_array_equal(infos[key][b], value, err_msg=key)
            if done:  # the vector env autoreset: the bank env's next unseeded reset
                o2, _ = env.reset()
                np.testing.assert_array_equal(obs[b], np.stack([o2[n] for n in names]))
                assert venv.task_index[b] == env.task_index
                assert venv.scenario_of(b) == env.scenario
            tasks.add(int(venv.task_index[b]))
    assert len(tasks) >= 4  # the autoresets drew other tasks


def test_stt_on_a_vector_bank_env_stays_in_every_sub_envs_tubes(bank):
    """STT's batch actions on the vector bank env equal STT's on each matching bank env, and
    every agent of every sub-env stays in its own task's tube and reaches its target."""

    B = 5
    venv = vector_env(bank, B, seed=3, autoreset=False)
    obs, _ = venv.reset()
    ctl = STTController()
    ctl.reset(venv)
    names = venv.possible_agents
    pz = [BankParallelEnv(bank) for _ in range(B)]
    pobs = [e.reset(seed=3 + b)[0] for b, e in enumerate(pz)]
    ctls = [STTController() for _ in range(B)]
    for c, e in zip(ctls, pz):
        c.reset(e.env)
    assert len({venv.scenario_of(b).name for b in range(B)}) >= 3
    done = np.zeros(B, bool)
    while not done.all():
        act = ctl.act_batch(obs)
        for b in range(B):
            want = ctls[b].act(pobs[b])
            np.testing.assert_array_equal(act[b], np.stack([want[n] for n in names]))
            pobs[b] = pz[b].step(want)[0]
        obs, _, term, trunc, infos = venv.step(act)
        assert infos["in_tube"].all() and not infos["unsafe"].any()
        done = term[:, 0] | trunc[:, 0]
    assert infos["tras_satisfied"].all()


def test_the_shield_on_a_vector_bank_env_keeps_a_bad_policy_in_each_tube(bank):
    """The vector shield wrapper on a bank env (autoresets included) keeps the adversary's
    agents in their own sub-env's tubes."""

    B = 3
    venv = VectorShieldWrapper(vector_env(bank, B, seed=0, max_cycles=60))
    obs, _ = venv.reset()
    high = venv.single_action_space.high
    rng = np.random.default_rng(0)
    for _ in range(150):
        raw = np.sign(rng.normal(size=(B, 3, high.size))) * high  # full bang-bang
        obs, _, _, _, infos = venv.step(raw)
        assert infos["in_tube"].all()
    assert infos["shield_intervened"].any()


def test_a_vector_bank_env_refuses_tubes_and_unlike_tasks_and_changes_nothing(bank):

    with pytest.raises(TypeError, match="tubes="):
        vector_env(bank, 2, tubes=bank[0][1])
    venv = vector_env(bank, 2, seed=0)
    obs, _ = venv.reset()
    # a bank whose task 1 has two unsafe boxes: another observation space
    other = random_scenario(3, 2, seed=1, horizon=bank[0][0].horizon)
    mixed = TaskBank(bank.spec, [bank._tasks[0], bank._tasks[1]] * 2 + [bank._tasks[2]], {}, 0)
    mixed._checked = {0: bank[0], 1: (other, bank[1][1])}
    venv = vector_env(mixed, 2, seed=0)
    seed = next(s for s in range(100) if mixed.index(s) == 1)
    state = (venv.core.positions.copy(), venv.task_index.copy(), venv.tubes.of(0))
    with pytest.raises(ValueError, match="2 unsafe boxes"):
        venv.reset_envs([0], [seed])
    assert venv.tubes.of(0) is state[2]
    np.testing.assert_array_equal(venv.task_index, state[1])


def test_parallel_env_of_a_bank_is_the_bank_env(bank):

    env = stt_env.parallel_env(bank, obs_tube=True)
    assert isinstance(env, BankParallelEnv)
    assert isinstance(stt_env.parallel_env("omni4"), stt_env.STTParallelEnv)


# -- held-out splits --------------------------------------------------------------------------
def test_a_split_is_deterministic_disjoint_and_draws_from_its_own_tasks(bank):
    train, held = bank.split(2)
    assert (len(train), len(held)) == (3, 2)
    assert train.indices == (0, 1, 2) and held.indices == (3, 4)
    again = bank.split(2)
    assert [again[0][i][0] for i in range(3)] == [train[i][0] for i in range(3)]
    names = {train[i][0].name for i in range(3)}
    assert names.isdisjoint({held[i][0].name for i in range(2)})
    assert names | {held[i][0].name for i in range(2)} == {bank[i][0].name for i in range(5)}
    assert {held.draw(k)[0].name for k in range(30)} == {held[i][0].name for i in range(2)}
    with pytest.raises(IndexError):
        held[2]
    for bad in (0, 5, -1):
        with pytest.raises(ValueError, match="held_out"):
            bank.split(bad)
    with pytest.raises(ValueError, match="view"):
        held.to_dict()


# -- per-env tubes and features ---------------------------------------------------------------
def test_a_tube_batch_evaluates_each_envs_tubes_as_its_tube_set(bank):

    names = bank[0][0].agent_names
    sets = [bank[i][1] for i in (0, 3, 1)]
    batch = TubeBatch(sets, names)
    M, rng = len(names), np.random.default_rng(0)
    t = rng.uniform(-1, bank[0][0].horizon + 1, size=9 * M)
    rows = rng.integers(0, 3 * M, size=t.size)
    for fn in ("bounds", "derivative"):
        lo, hi = getattr(batch, fn)(t, rows)
        for i, r in enumerate(rows):
            want = getattr(sets[r // M], fn)(t[i : i + 1], np.array([r % M]))
            np.testing.assert_array_equal(lo[i], want[0][0])
            np.testing.assert_array_equal(hi[i], want[1][0])
    lo, hi = batch.bounds_grid(t[:3])
    for b in range(3):
        want = sets[b].bounds_grid(t[b : b + 1])
        np.testing.assert_allclose(lo[b], want[0][0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(hi[b], want[1][0], rtol=0, atol=1e-12)
    # a set of another degree or without every agent is refused, nothing changed
    arena = bank[0][0].arena
    flat = TubeSet(
        {a: Tube(arena.lo_array[:, None], arena.hi_array[:, None], sets[0].horizon) for a in names}
    )
    with pytest.raises(ValueError, match="degree"):
        batch.set([1], [flat])
    with pytest.raises(KeyError, match="no tube"):
        batch.set([1], [TubeSet({names[0]: sets[0][names[0]]})])
    assert batch.of(1) is sets[1] and list(batch) == list(names) and names[0] in batch


def test_learned_features_on_a_vector_bank_env_are_each_tasks_features(bank):
    """FeatureMap over the vector bank env (per-env tubes and boxes) equals FeatureMap of each
    sub-env's task alone on the matching bank env's observations."""

    B = 4
    venv = vector_env(bank, B, seed=2)
    obs, _ = venv.reset()
    layout = venv.observation_layout()
    fmap = FeatureMap(venv.scenario, venv.tubes, layout)
    fmap.use_tasks([venv.scenario_of(b) for b in range(B)])
    rng = np.random.default_rng(0)
    high = venv.single_action_space.high
    for _ in range(3):
        obs, *_ = venv.step(rng.uniform(-high, high, size=(B, 3, high.size)))
    got = fmap(obs)
    for b in range(B):
        env = BankParallelEnv(bank)
        env.reset(seed=2 + b)
        alone = FeatureMap(env.scenario, env.tubes, layout)(obs[b : b + 1])
        np.testing.assert_allclose(got[b], alone[0], rtol=0, atol=1e-6)
    other = FeatureMap(venv.scenario, venv.tubes, layout)  # the template's boxes everywhere
    assert not np.allclose(other(obs), got)


def test_bank_trained_weights_load_on_any_task_of_the_bank_only(bank):

    spec = bank.spec
    meta = {"scenario": "bank5", "bank": {**vars(spec)}, "algorithm": "ppo"}
    w = MLPWeights([np.zeros((4, 2))], [np.zeros(2)], np.zeros(2), meta)
    for i in range(len(bank)):
        assert w.require(bank[i][0], 4, 2) is w
    with pytest.raises(ValueError, match="bank of omni tasks with 3 agents"):
        w.require(get_scenario("omni4"))


def test_the_agent_vector_env_over_a_bank_resets_into_the_bank_envs_next_tasks(bank):
    """Gymnasium's next-step autoreset over a bank: the idle step draws nothing, so each env's
    next episode is its bank env's next unseeded reset, as in same-step mode."""
    B, cycles = 2, 20
    venv = vector_env(bank, B, seed=5, autoreset=False, max_cycles=cycles)
    agents = AgentVectorEnv(venv, autoreset_mode="next-step")
    agents.reset(seed=5)
    pz = [BankParallelEnv(bank, max_cycles=cycles) for _ in range(B)]
    for b, env in enumerate(pz):
        env.reset(seed=5 + b)
    zeros = np.zeros(agents.action_space.shape, np.float32)
    for episode in range(3):
        for _ in range(cycles):
            agents.step(zeros)
        obs, *_ = agents.step(zeros)  # the idle step: the reset
        for b, env in enumerate(pz):
            first, _ = env.reset()
            assert venv.task_index[b] == env.task_index
            np.testing.assert_array_equal(
                venv.core.observe([b])[0], np.stack([first[a] for a in venv.possible_agents])
            )


def test_a_vector_bank_env_renders_each_sub_envs_current_task(bank):
    pytest.importorskip("matplotlib")
    venv = vector_env(bank, 2, seed=0, render_mode="rgb_array")
    venv.reset()
    frame = venv.render(1)
    assert frame.ndim == 3 and frame.shape[2] == 3
    seed = next(s for s in range(100) if bank.index(s) != venv.task_index[1])
    venv.reset_envs([1], [seed])  # another task: its boxes and targets, drawn anew
    again = venv.render(1)
    assert venv._renderers[1].env.scenario == venv.scenario_of(1)
    assert not np.array_equal(frame, again)
    venv.close()
