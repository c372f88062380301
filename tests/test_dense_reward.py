"""The dense reward the scoring kernel computes with the score, and when it is recomputed."""

from __future__ import annotations

import numpy as np
import oracle_scoring
from test_kernels import _random_score_inputs

from stt_env.dynamics import contacts
from stt_env.scenarios import get_scenario
from stt_env.scoring import EpisodeStats, Scorer, dense_reward


def _scored(task_steps: int = 275):
    sc = get_scenario("omni4_dynamic")
    S, M = 200, len(sc.agents)
    scorer = Scorer(sc, 250, task_steps, contacts.ArenaGeometry(sc))
    stats, want_stats = EpisodeStats.zeros(S, M), EpisodeStats.zeros(S, M)
    rng = np.random.default_rng(5)
    args = _random_score_inputs(sc, S, rng)
    before = scorer.distance(args[0]) + rng.uniform(-0.3, 0.3, (S, M))  # progress either way
    for st in (stats, want_stats):
        st.distance[:] = st.initial_distance[:] = before
    got = scorer.score(slice(None), stats, *args)
    want = oracle_scoring.score(scorer, slice(None), want_stats, *args)
    return got, want


def test_the_kernels_dense_reward_is_the_formula_of_the_step_and_recomputed_for_another_t():
    got, want = _scored(275)
    reward = dense_reward(got, 275)
    np.testing.assert_array_equal(reward, oracle_scoring.dense_reward(want, 275))
    assert reward is got._dense[1]  # the array the kernel wrote: no second pass
    # the penalties and the bonus all occur, so every term of the formula is exercised
    assert (reward < 0).any() and (reward > 0.5).any()
    other = dense_reward(got, 100)  # another task length: computed from the blocks
    np.testing.assert_array_equal(other, oracle_scoring.dense_reward(want, 100))
    assert not np.array_equal(other, reward)


def test_set_progress_makes_the_dense_reward_use_the_new_progress():
    got, want = _scored(275)
    rng = np.random.default_rng(1)
    progress = rng.uniform(-0.1, 0.1, got.progress.shape)
    base = rng.uniform(0.5, 2.0, got.progress.shape)
    got.set_progress(progress, base)
    want.progress, want.initial_distance = progress, base
    np.testing.assert_array_equal(got.progress, progress)
    np.testing.assert_array_equal(dense_reward(got, 275), oracle_scoring.dense_reward(want, 275))
