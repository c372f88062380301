"""The PPO trainer's numpy parts (no torch needed): GAE cut at episode ends, the return scale."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _trainer():
    spec = importlib.util.spec_from_file_location("train_ppo", ROOT / "benchmarks" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_gae_with_lambda_one_is_the_discounted_return_cut_at_episode_ends():
    g = _trainer()
    rng = np.random.default_rng(0)
    T, N, gamma = 7, 3, 0.9
    r, v, nv = rng.normal(size=(3, T, N))
    d = np.zeros((T, N))
    d[2, 0] = d[5, 1] = 1.0  # episode ends after steps 2 (row 0) and 5 (row 1)
    nv[:-1] = np.where(
        d[:-1] > 0, nv[:-1], v[1:]
    )  # as in a rollout: V(s_{t+1}) is the next step's value
    adv, ret = g.gae(r, v, nv, d, gamma, 1.0)
    for n in range(N):
        for t in range(T):
            total, discount, k = 0.0, 1.0, t
            while True:  # rewards to the episode's end, else bootstrap from the last next-value
                total += discount * r[k, n]
                if d[k, n]:
                    break
                if k == T - 1:
                    total += discount * gamma * nv[k, n]
                    break
                discount *= gamma
                k += 1
            np.testing.assert_allclose(ret[t, n], total, rtol=1e-12)
    np.testing.assert_allclose(adv, ret - v)


def test_gae_never_bootstraps_across_an_episode_end():
    g = _trainer()
    r, v = np.zeros((2, 1)), np.zeros((2, 1))
    nv = np.array([[100.0], [0.0]])  # the next episode's first value must not leak into step 0
    adv, _ = g.gae(r, v, nv, np.array([[1.0], [0.0]]), 0.99, 0.95)
    assert adv[0, 0] == 0.0


def test_running_std_matches_the_stream():
    g = _trainer()
    rng = np.random.default_rng(1)
    stream = [rng.normal(3.0, 2.0, size=50) for _ in range(40)]
    rs = g.RunningStd()
    for x in stream:
        rs.update(x)
    np.testing.assert_allclose(rs.std, np.concatenate(stream).std(), rtol=1e-3)


def test_held_out_evaluation_scores_each_policy_on_every_held_out_task(tmp_path, monkeypatch):
    """``--bank``'s evaluation (no torch): STT, the exported policy and its shielded form on
    one episode of each held-out task; bank-tagged weights load on every task."""
    from stt_env.baselines.learned_features import FeatureMap
    from stt_env.baselines.learned_weights import MLPWeights

    import stt_env
    from stt_env.task_bank import BankSpec, build_bank

    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    g = _trainer()
    bank = build_bank(BankSpec(size=3, n_agents=2, n_obstacles=1))
    _, held = bank.split(2)
    sc, tubes = held[0]
    layout = stt_env.parallel_env(sc, tubes=tubes).observation_layout()
    F = FeatureMap(sc, tubes, layout).size_out
    meta = {"scenario": "bank3", "training_steps": 0, "seed": 0, "bank": dict(vars(bank.spec))}
    path = MLPWeights([np.zeros((F, 2))], [np.full(2, 3.0)], np.zeros(2), meta).save(
        tmp_path / "w.npz"
    )
    ev = g.evaluate_held_out(path, held)
    assert list(ev) == ["stt", "ppo", "shield:ppo"]
    assert all(s["episodes"] == 2 and s["errors"] == 0 for s in ev.values())
    assert ev["stt"]["tras_success_rate"] == 1.0 and ev["stt"]["out_of_tube_step_share"] == 0
    # the policy drives every agent at full speed towards +x +y: out of its tube, unshielded
    assert ev["ppo"]["out_of_tube_step_share"] > 0.2
    assert ev["shield:ppo"]["out_of_tube_step_share"] == 0.0
    assert ev["shield:ppo"]["shield_intervention_step_share"] > 0.2
    assert ev["ppo"]["shield_intervention_step_share"] is None
    table = g.held_out_table(ev, 2)
    assert "| shield:ppo | 100% |" in table and "2 held-out tasks" in table
