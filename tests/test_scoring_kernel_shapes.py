"""The scoring kernel's shape checks: each dimension compiles its own kernel (from the ndim of
its ``axes`` argument), which refuses arrays of another shape before writing anything."""

from __future__ import annotations

import numpy as np
import pytest

from stt_env.dynamics import contacts
from stt_env.kernels.scoring import score_envs
from stt_env.scenarios import get_scenario
from stt_env.scoring import EpisodeStats, Scorer, _blocks


def _kernel_args(sc, S=3, seed=0):
    """A Scorer's arguments of ``score_envs`` for S envs of ``sc`` at random positions."""
    rng = np.random.default_rng(seed)
    M, D = len(sc.agents), sc.dim
    scorer = Scorer(sc, 250, 275)
    stats = EpisodeStats.zeros(S, M)
    pos = rng.uniform(0, 1, size=(S, M, D))
    tubes = np.stack([pos - 0.5, pos + 0.5], axis=1)
    steps = np.full(S, 10, np.int64)
    g = scorer.geometry
    head = [np.arange(S, dtype=np.int64), pos, steps * sc.dt, steps, tubes]
    head += [np.zeros((S, M), np.int8), np.full((S, M), -1, np.int16), np.zeros((S, M))]
    head += [False, scorer._targets, float(scorer.radius), contacts.CONTACT_TOLERANCE]
    head += [*g.kernel_args[4:], scorer.horizon_steps, scorer.task_steps]
    tail = [np.zeros((0, 0, 0)), 0.0, 0.0, scorer._per_step, np.empty((S, M)), *scorer._scratch]
    return head, list(stats.blocks), list(_blocks(S, M, g.n_boxes)), tail


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_score_envs_refuses_arrays_of_other_shapes_and_writes_nothing(name):
    sc = get_scenario(name)
    head, stats, blocks, tail = _kernel_args(sc)
    score_envs(*head, *stats, *blocks, *tail)  # the right shapes: scores
    assert np.isfinite(blocks[0][..., 0]).all()
    before = [a.copy() for a in stats]
    wrong_axes = tail[:-1] + [np.empty((0,) * (5 - sc.dim))]  # the other dimension
    with pytest.raises(ValueError, match="axes.ndim"):
        score_envs(*head, *stats, *blocks, *wrong_axes)
    short = [np.empty(blocks[0].shape[:2] + (14,))] + blocks[1:]
    with pytest.raises(ValueError, match="15, 7 and 7 fields"):
        score_envs(*head, *stats, *short, *tail)
    fewer_envs = [stats[0], np.zeros((4, 2, len(sc.agents)), np.int64), stats[2]]
    with pytest.raises(ValueError, match="same number of envs"):
        score_envs(*head, *fewer_envs, *blocks, *tail)
    for a, b in zip(stats, before):
        np.testing.assert_array_equal(a, b)


def test_score_rows_refuses_geometry_out_of_other_shapes():
    sc = get_scenario("omni4")
    head, stats_blocks, _, _ = _kernel_args(sc)
    S, M, K = 3, len(sc.agents), len(sc.obstacles)
    scorer = Scorer(sc, 250, 275)
    stats = EpisodeStats.zeros(S, M)
    idx, pos, t, steps, tubes, code, partner, effort = head[:8]
    args = (idx, stats, pos, t, steps, tubes, code, partner, effort, False, None)
    good = (np.zeros((S, M, K)), np.zeros((S, K), bool))
    score = scorer.score_rows(*args, good)
    assert score.clearance is good[0] and score.active is good[1]
    for bad in ((np.zeros((S + 1, M, K)), good[1]), (good[0], np.zeros((S, K + 1), bool))):
        with pytest.raises(ValueError, match="geometry_out must be arrays of shapes"):
            scorer.score_rows(*args, bad)
