"""The random disturbance drawn in a compiled kernel through each env's bit generator.

w of env b at a step is ``rng.uniform(-bound, bound, size=(M, k))`` of its own generator, bit
for bit and in order, for any BitGenerator type; the generator advances by exactly M k doubles
per step (so the next reset's draws follow on); copies and pickles draw from their own
generators; the kernel's cached machine code works in a fresh interpreter.
"""

import copy
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stt_env
from stt_env.dynamics.disturbance import Disturbance
from stt_env.kernels.bitgen import addresses
from stt_env.kernels.disturbance import uniform_draws

ROOT = Path(__file__).resolve().parents[1]

BIT_GENERATORS = (np.random.PCG64, np.random.Philox, np.random.MT19937, np.random.SFC64)


def same_state(a, b) -> bool:
    """Whether two ``bit_generator.state`` dicts are equal (their arrays elementwise)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_state(a[k], b[k]) for k in a)
    return bool(np.array_equal(a, b))


@pytest.mark.parametrize("bitgen", BIT_GENERATORS, ids=lambda c: c.__name__)
def test_random_draws_are_numpy_uniform_of_each_envs_generator_over_episodes(bitgen):
    """Envs of mixed generator types (``bitgen`` and PCG64), resets of some envs to new
    generators and of one to its own generator after other draws (as a core reset does); six
    envs: a group of four drawn interleaved and two after it."""
    B, M, K, bound = 6, 3, 6, 0.3
    d = Disturbance("random", bound, (B, M, K))
    gens = [np.random.Generator(bitgen(b) if b % 2 else np.random.PCG64(b)) for b in range(B)]
    d.reset(range(B), gens)
    refs = [copy.deepcopy(g) for g in gens]
    for step in range(150):
        if step == 40:  # envs 1 and 3: new episodes on new generators (types swapped)
            new = [np.random.Generator(np.random.PCG64(11)), np.random.Generator(bitgen(13))]
            d.reset([1, 3], new)
            gens[1], gens[3] = new
            refs[1], refs[3] = (copy.deepcopy(g) for g in new)
        if step == 90:  # env 0: a new episode on its generator after a reset's own draws
            gens[0].random(5)
            refs[0].random(5)
            d.reset([0], [gens[0]])
        w = d.sample(np.zeros(B))
        assert w.shape == (B, M, K) and np.abs(w).max() <= bound
        for b in range(B):
            np.testing.assert_array_equal(w[b], refs[b].uniform(-bound, bound, size=(M, K)))
    for g, ref in zip(gens, refs):  # each generator advanced exactly as its reference
        assert same_state(g.bit_generator.state, ref.bit_generator.state)


def test_the_kernel_equals_one_uniform_call_of_all_steps():
    """Step by step, the draws are ``uniform(-bound, bound, size=(steps, M, k))`` of one call."""
    steps, M, K, bound = 37, 4, 3, 0.05
    d = Disturbance("random", bound, (2, M, K))
    d.reset([0, 1], [np.random.default_rng(7), np.random.Generator(np.random.Philox(8))])
    w = np.stack([d.sample(np.zeros(2)) for _ in range(steps)], axis=1)
    for b, ref in enumerate([np.random.default_rng(7), np.random.Generator(np.random.Philox(8))]):
        np.testing.assert_array_equal(w[b], ref.uniform(-bound, bound, size=(steps, M, K)))


@pytest.mark.parametrize("bitgen", [None, np.random.Philox, np.random.MT19937])
def test_an_envs_disturbance_and_next_episode_follow_its_generator(bitgen):
    """parallel_env: each step's w is the next ``uniform(-bound, bound, (M, 3))`` of the env's
    generator (copied after the reset's draws), and an unseeded reset draws from where the
    steps left it, over three episodes; a non-default generator is set as ``np_random``."""
    env = stt_env.parallel_env("omni4", max_cycles=12)
    if bitgen is None:
        env.reset(seed=3)
    else:
        env.np_random = np.random.Generator(bitgen(3))
        env.reset()
    d = env.core.disturbance
    recorded = []
    sample = d.sample
    d.sample = lambda t: recorded.append(sample(t).copy()) or recorded[-1]
    zero = {a: np.zeros(3, np.float32) for a in env.possible_agents}
    M, bound = len(env.possible_agents), env.core.scenario.disturbance
    for episode in range(3):
        ref = copy.deepcopy(env.np_random)
        recorded.clear()
        for _ in range(12):
            env.step(zero)
        assert len(recorded) == 12
        np.testing.assert_array_equal(
            np.stack(recorded)[:, 0], ref.uniform(-bound, bound, size=(12, M, 3))
        )
        assert same_state(env.np_random.bit_generator.state, ref.bit_generator.state)
        positions = env.core.positions.copy()
        env.reset()
        again = copy.deepcopy(env)  # the same reset drawn from the reference generator
        again.np_random = ref
        again.reset()
        np.testing.assert_array_equal(again.core.positions, env.core.positions)
        assert not np.array_equal(positions, env.core.positions)


def test_a_vector_envs_generators_advance_by_m_k_doubles_per_step():
    B, N = 3, 9
    venv = stt_env.vector_env("omni4", B, seed=5)
    venv.reset()
    refs = [copy.deepcopy(venv.core.rng(b)) for b in range(B)]
    M = len(venv.possible_agents)
    zeros = np.zeros((B, M, 3), np.float32)
    for _ in range(N):
        venv.step(zeros)
    for b, ref in enumerate(refs):
        ref.random(N * M * 3)
        assert same_state(venv.core.rng(b).bit_generator.state, ref.bit_generator.state)


@pytest.mark.parametrize(
    "make_copy", [lambda d: pickle.loads(pickle.dumps(d)), copy.deepcopy], ids=["pickle", "copy"]
)
def test_a_copied_disturbance_draws_the_same_numbers_from_its_own_generators(make_copy):
    d = Disturbance("random", 0.2, (3, 2, 3))
    d.reset(range(3), [np.random.Generator(c(b)) for b, c in enumerate(BIT_GENERATORS[:3])])
    for _ in range(4):
        d.sample(np.zeros(3))
    clone = make_copy(d)
    originals = [copy.deepcopy(g) for g in d._rngs]
    for _ in range(6):
        np.testing.assert_array_equal(clone.sample(np.zeros(3)), d.sample(np.zeros(3)))
    for g, c, o in zip(d._rngs, clone._rngs, originals):
        assert g is not c
        o.random(6 * 2 * 3)  # the clone's draws did not advance the original's generators
        assert same_state(g.bit_generator.state, o.bit_generator.state)
    fresh = make_copy(Disturbance("random", 0.2, (1, 2, 3)))  # copied before any reset
    with pytest.raises(RuntimeError, match="reset"):
        fresh.sample(np.zeros(1))


def test_a_restored_generator_state_is_what_the_next_draws_use():
    """Setting ``bit_generator.state`` (the next-step autoreset's idle step) rewinds the
    kernel's draws too: the state lives in the generator, not in the disturbance."""
    d = Disturbance("random", 0.1, (1, 4, 3))
    g = np.random.Generator(np.random.MT19937(2))
    d.reset([0], [g])
    saved = g.bit_generator.state
    first = d.sample(np.zeros(1))
    g.bit_generator.state = saved
    np.testing.assert_array_equal(d.sample(np.zeros(1)), first)


def test_a_reset_with_a_non_generator_raises_and_changes_nothing():
    d = Disturbance("random", 0.1, (2, 1, 3))
    good = np.random.default_rng(0)
    with pytest.raises(TypeError, match="numpy.random.Generator, got RandomState"):
        d.reset([0, 1], [good, np.random.RandomState(0)])
    assert d._rngs == [None, None]
    with pytest.raises(RuntimeError, match="reset"):
        d.sample(np.zeros(2))


@pytest.mark.parametrize("make_env", ["parallel", "vector"])
def test_an_env_reset_with_a_non_generator_raises_before_any_change(make_env):
    """The core checks every env's generator before it draws anything (positions, headings,
    disturbances): the env steps on exactly as a twin that never saw the bad reset."""
    envs = [
        stt_env.parallel_env("omni4") if make_env == "parallel" else stt_env.vector_env("omni4", 2)
        for _ in range(2)
    ]
    for env in envs:
        env.reset(seed=3)
    core = envs[0].core
    positions, steps = core.positions.copy(), core.steps.copy()
    with pytest.raises(TypeError, match="numpy.random.Generator, got RandomState"):
        core.reset([0], [np.random.RandomState(0)])
    np.testing.assert_array_equal(core.positions, positions)
    np.testing.assert_array_equal(core.steps, steps)
    assert core.rng(0) is not None and isinstance(core.rng(0), np.random.Generator)
    rng = np.random.default_rng(0)
    for _ in range(5):
        if make_env == "parallel":
            a = {n: rng.uniform(-1, 1, 3) for n in envs[0].possible_agents}
        else:
            a = rng.uniform(-1, 1, (2, 4, 3))
        out = [env.step(a) for env in envs]
        np.testing.assert_array_equal(envs[0].core.positions, envs[1].core.positions)
        assert str(out[0][1]) == str(out[1][1])


def test_the_cached_kernel_draws_correctly_in_a_fresh_interpreter():
    """The kernel's machine code, loaded from numba's cache by another process (whose
    generators live at other addresses), calls each generator through its own pointers."""
    out = np.empty((1, 2, 3))
    g = np.random.default_rng(0)
    f, s = addresses(g)
    # compiled (or loaded) here, for the argument types the other process passes
    uniform_draws(np.array([f], np.int64), np.array([s], np.int64), -1.0, 1.0, out)
    code = (
        "import numpy as np\n"
        "from stt_env.kernels.bitgen import addresses\n"
        "from stt_env.kernels.disturbance import uniform_draws\n"
        "junk = [np.random.default_rng(i) for i in range(100)]\n"
        "gens = [np.random.Generator(c(4)) for c in (np.random.PCG64, np.random.Philox,"
        " np.random.MT19937)]\n"
        "refs = [np.random.Generator(c(4)) for c in (np.random.PCG64, np.random.Philox,"
        " np.random.MT19937)]\n"
        "f, s = (np.array(x, dtype=np.int64) for x in zip(*map(addresses, gens)))\n"
        "out = np.empty((3, 5, 3))\n"
        "for _ in range(3):\n"
        "    uniform_draws(f, s, -0.5, 0.5, out)\n"
        "    for b in range(3):\n"
        "        assert np.array_equal(out[b], refs[b].uniform(-0.5, 0.5, size=(5, 3)))\n"
        "print(sum(uniform_draws.stats.cache_hits.values()),"
        " sum(uniform_draws.stats.cache_misses.values()))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert run.returncode == 0, run.stderr
    hits, misses = (int(x) for x in run.stdout.split())
    assert hits >= 1 and misses == 0, run.stdout


@pytest.mark.parametrize(
    "make_copy", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy], ids=["pickle", "copy"]
)
def test_a_copied_env_draws_steps_and_resets_from_one_generator(make_copy):
    """A copy's disturbance and its resets share the copy's generator (not the original's):
    steps, an unseeded reset and more steps equal the original's."""
    env = stt_env.parallel_env("omni4", max_cycles=6)
    env.reset(seed=9)
    zero = {a: np.zeros(3, np.float32) for a in env.possible_agents}
    env.step(zero)
    clone = make_copy(env)
    assert clone.core.disturbance._rngs[0] is clone.core.rng(0) is clone.np_random
    assert clone.np_random is not env.np_random
    for e in (env, clone):
        for _ in range(5):
            e.step(zero)
        e.reset()
        for _ in range(3):
            e.step(zero)
    np.testing.assert_array_equal(clone.core.positions, env.core.positions)
    assert same_state(clone.np_random.bit_generator.state, env.np_random.bit_generator.state)


@pytest.mark.parametrize("kind", ["random", "sinusoidal"])
def test_a_reused_output_holds_the_fresh_samples_values(kind):
    """``reuse_output=True`` (the core's) writes each w into one array, with the values a
    default model returns as fresh arrays; a copy keeps reusing its own array."""
    fresh, reused = (Disturbance(kind, 0.2, (3, 2, 3), reuse) for reuse in (False, True))
    for d in (fresh, reused):
        d.reset(range(3), [np.random.default_rng(b) for b in range(3)])
    first = reused.sample(np.zeros(3)).copy()
    np.testing.assert_array_equal(first, fresh.sample(np.zeros(3)))
    a, b = fresh.sample(np.ones(3)), fresh.sample(np.ones(3))
    assert not np.shares_memory(a, b)
    out = reused.sample(np.ones(3))
    np.testing.assert_array_equal(out, a)
    assert reused.sample(np.ones(3)) is out
    np.testing.assert_array_equal(out, b)
    clone = pickle.loads(pickle.dumps(reused))
    np.testing.assert_array_equal(clone.sample(np.full(3, 2.0)), reused.sample(np.full(3, 2.0)))
    assert clone.sample(np.zeros(3)) is clone.sample(np.zeros(3))
    assert not np.shares_memory(clone.sample(np.zeros(3)), out)


def test_envs_sharing_one_generator_draw_one_env_after_another():
    """Five envs on one generator (a core reset may hand the same one to several): w is one
    ``uniform`` call of all their rows, in env order, as before the draws were interleaved."""
    B, M, K, bound = 5, 3, 2, 0.4
    d = Disturbance("random", bound, (B, M, K))
    g, ref = np.random.default_rng(3), np.random.default_rng(3)
    d.reset(range(B), [g] * B)
    for _ in range(3):
        np.testing.assert_array_equal(d.sample(np.zeros(B)), ref.uniform(-bound, bound, (B, M, K)))
    d.reset([1, 3], [np.random.default_rng(8), np.random.default_rng(9)])  # now partly shared
    refs = {1: np.random.default_rng(8), 3: np.random.default_rng(9)}
    w = d.sample(np.zeros(B))
    for b in (1, 3):
        np.testing.assert_array_equal(w[b], refs[b].uniform(-bound, bound, (M, K)))
    np.testing.assert_array_equal(w[[0, 2, 4]], ref.uniform(-bound, bound, (3, M, K)))
