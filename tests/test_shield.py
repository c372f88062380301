"""The tube shield (stt_env.shielding) and its env wrapper (stt_env.shield_wrapper)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from env_fixtures import assert_batch_matches_singles
from pettingzoo.test import parallel_api_test

import stt_env
from stt_env.evaluation import resolve_policy, run_episode
from stt_env.scenarios import get_scenario
from stt_env.shield_wrapper import ShieldWrapper, shield_env
from stt_env.shielding import (
    SHIELD_SETTINGS,
    Shield,
    ShieldedFactory,
    TubeAdversary,
    blend_actions,
    layer_weight,
    smoothstep,
    tube_distance,
)
from stt_env.stt_law import funnel_width


def started(name, policy, seed, agent):
    """An env after reset(seed), a shield of ``policy`` reset on it, and ``agent``'s layout."""
    env = stt_env.parallel_env(name)
    obs, _ = env.reset(seed=seed)
    sh = stt_env.shield(policy)
    sh.reset(env)
    return env, obs, sh, env.observation_layout(agent)


def episode(name, policy, seed, **settings):
    scenario = get_scenario(name)
    env = stt_env.parallel_env(scenario)
    sh = stt_env.shield(policy, **settings)
    rec = run_episode(env, sh, scenario, seed, seed)
    return rec, sh


# -- the pure array functions --------------------------------------------------------------
def test_smoothstep_is_a_c1_step():
    z = np.array([-1.0, 0.0, 0.5, 1.0, 2.0])
    assert smoothstep(z).tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]
    h = 1e-6
    assert (
        abs((smoothstep(h) - smoothstep(0.0)) / h) < 1e-5
        and abs((smoothstep(1.0) - smoothstep(1 - h)) / h) < 1e-5
    )


def test_weight_is_one_deep_inside_and_zero_in_the_layer():
    lo, hi = np.zeros(2), np.full(2, 2.0)  # half-width 1
    layer, blend = 0.3, 0.3
    e = np.linspace(-0.999, 0.999, 801)
    x = 1.0 + e  # normalised error e on dimension 0, centre on dimension 1
    pos = np.stack([x, np.ones_like(x)], axis=1)
    d, h = tube_distance(pos, lo, hi)
    w = layer_weight(d, h, layer, blend)
    assert np.all(w[np.abs(e) <= 1 - layer - blend] == 1.0)
    assert np.all(w[np.abs(e) >= 1 - layer] == 0.0)
    mid = (np.abs(e) > 1 - layer - blend + 1e-9) & (np.abs(e) < 1 - layer - 1e-9)
    assert np.all((w[mid] > 0) & (w[mid] < 1))
    half = e >= 0
    assert np.all(np.diff(w[half]) <= 0)  # monotone towards the face
    # min_layer (m) widens the layer where the tube is narrow
    assert (
        layer_weight(np.array([[0.05]]), np.array([[0.1]]), 0.0, 0.5, min_layer=0.06).item() == 0.0
    )
    assert layer_weight(np.array([[-0.01]]), np.array([[0.1]]), 0.0, 0.5).item() == 0.0  # outside


def test_blend_works_over_leading_axes():
    rng = np.random.default_rng(0)
    B, M, dim, k = 3, 4, 2, 3
    lo = rng.uniform(0, 1, (B, M, dim))
    hi = lo + rng.uniform(0.5, 1, (B, M, dim))
    x = lo + rng.uniform(0, 1, (B, M, dim)) * (hi - lo)
    w = layer_weight(*tube_distance(x, lo, hi), 0.3, 0.3)
    assert w.shape == (B, M)
    for b in range(B):  # the batch is the per-env result stacked
        assert np.array_equal(w[b], layer_weight(*tube_distance(x[b], lo[b], hi[b]), 0.3, 0.3))
    a_pi, a_stt = rng.uniform(-3, 3, (B, M, k)), rng.uniform(-1, 1, (B, M, k))
    low, high = -np.ones(k) * 2, np.ones(k) * 2
    assert np.array_equal(
        blend_actions(a_pi, a_stt, np.ones((B, M)), low, high), np.clip(a_pi, low, high)
    )
    assert np.array_equal(blend_actions(a_pi, a_stt, np.zeros((B, M)), low, high), a_stt)
    wk = rng.uniform(0, 1, (B, M, k))
    # the policy's action is saturated before the blend
    expected = np.clip(wk * np.clip(a_pi, low, high) + (1 - wk) * a_stt, low, high)
    assert np.allclose(blend_actions(a_pi, a_stt, wk, low, high), expected)
    a_pi[0, 0, 0] = np.nan
    out = blend_actions(a_pi, a_stt, np.ones((B, M)), low, high)
    assert np.isfinite(out).all() and out[0, 0, 0] == a_stt[0, 0, 0]
    assert funnel_width(np.full((B, M, 1), 2.0), 0.5, 1.0, np.zeros((B, M, 1))).shape == (B, M, 1)


# -- settings -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "settings, text",
    [
        ({"layer": 1.5}, "layer must be < 1"),
        ({"layer": -0.1}, "-0.1"),
        ({"blend": 0.0}, "blend must be > 0"),
        ({"layer": 0.6, "blend": 0.6}, "layer + blend must be <= 1, got 0.6 + 0.6"),
        ({"min_layer": "wide"}, "'wide'"),
        ({"min_layer": math.nan}, "nan"),
        ({"heading_blend": 1.0}, "heading_blend must be in (0, heading_limit"),
        ({"funnel_blend": 0.0}, "funnel_blend must be > 0"),
        ({"tol": "x"}, "tol must be a number, got 'x'"),
        ({"braking": 1.5}, "braking must be in (0, 1]"),
    ],
)
def test_bad_settings_raise_value_error_naming_the_value(settings, text):
    with pytest.raises(ValueError) as exc:
        stt_env.shield("random", **settings)
    assert text in str(exc.value)


def test_unknown_setting_and_heading_limit_beyond_the_stt_heading_tube():
    with pytest.raises(TypeError, match="unknown setting"):
        stt_env.shield("random", layr=0.2)
    sh = stt_env.shield("random", heading_limit=1.2, heading_blend=0.2)  # theta_max = pi/3 = 1.047
    with pytest.raises(ValueError, match="heading_limit=1.2"):
        sh.reset(stt_env.parallel_env("omni4"))
    assert set(SHIELD_SETTINGS) >= {"layer", "blend", "min_layer", "heading_limit"}


# -- the combinator in the env ----------------------------------------------------------------
def test_weights_in_the_env_deep_inside_and_at_the_face():
    env, obs, sh, lay = started("omni4", "go_to_goal", 0, "R1")
    lo, hi = env.tubes.bounds(0.0)
    o = {a: obs[a].copy() for a in obs}
    for j, a in enumerate(env.possible_agents):
        o[a][lay["position"]] = 0.5 * (lo[j] + hi[j])
    sh.stt.act(o)
    w = sh.weights(o)
    assert np.all(w == 1.0)
    o["R1"][lay["position"]] = hi[0] - 0.01  # 1 cm from the upper faces
    w = sh.weights(o)
    assert np.all(w[0, :2] == 0.0) and w[0, 2] == 1.0 and np.all(w[1:] == 1.0)


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_shielded_random_stays_in_tube_and_reaches(name):
    # drone4 seed 7: D3 left its tube by 0.3 mm at t = 0.4 s before the layer held the braking
    # distance
    for seed in [0, 1, 2, 3, 4] + ([7] if name == "drone4" else []):
        rec, sh = episode(name, stt_env.evaluation.resolve_policy("random")(), seed)
        assert rec.error is None and rec.out_of_tube_step_share == 0.0 and rec.tras_success, (
            seed,
            rec,
        )
        assert 0 < sh.stats["changed"] <= sh.stats["agent_steps"]


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_an_adversary_pushing_out_of_the_tube_is_held_in(name):
    rec, sh = episode(name, TubeAdversary(), 0)
    assert rec.error is None and rec.out_of_tube_step_share == 0.0 and rec.tras_success
    assert sh.stats["changed"] / sh.stats["agent_steps"] > 0.5


def test_without_the_layer_the_adversary_leaves_the_tube():
    # what breaks the guarantee: no boundary layer (weight 0 only at the face) under sampling
    rec, _ = episode("omni4", TubeAdversary(), 0, layer=0.0, blend=0.05, min_layer=0.0)
    assert rec.out_of_tube_step_share > 0


def test_the_shield_reads_the_laws_r2_and_funnel_which_reproduce_the_stt_action():
    # the law's r_2 (eq. 11 with cap and feed-forward) and gamma_2, recomputed here from the
    # paper's formulas, give u = sat(-kappa_2(t) eps_2 xi_2): the value the STT law returns
    env, obs, sh, lay = started("drone4", "random", 3, "D1")
    g, dt, delta = sh.stt.gains["D1"], env.scenario.dt, sh.stt.delta
    p = None
    for _ in range(60):
        actions = sh.act(obs)
        o = obs["D1"]
        expected = sh.stt.act({"D1": o})["D1"]
        law = sh.stt.last
        t = float(o[lay["time"]][0]) * env.scenario.horizon
        x, v = (np.asarray(o[lay[k]], float) for k in ("position", "velocity"))
        lo, hi = (b[0] for b in env.tubes.bounds(np.array([t]), np.array([0])))
        dlo, dhi = (b[0] for b in env.tubes.derivative(np.array([t]), np.array([0])))
        w = hi - lo
        e1 = np.clip((2 * x - hi - lo) / w, -1 + delta, 1 - delta)
        k1 = np.minimum(g["kappa_1"], g["max_loop_gain"] * w**2 / (16 * dt))
        r2 = -k1 * (np.log1p(e1) - np.log1p(-e1)) * 4 / w / (1 - e1**2)
        cap = g["r2_cap"] * np.sqrt(5.0 * w)
        r2 = np.clip(r2, -cap, cap) + g["feedforward"] * 0.5 * (dlo + dhi)
        np.testing.assert_allclose(law["r2"][0], r2, rtol=1e-12, atol=1e-12)
        if (
            p is None
        ):  # the funnel's p from the first sight: gamma_2(0) = max(p_ratio |v - r_2|, p_min)
            p = np.maximum(g["p_ratio"] * np.abs(v - r2), g["p_min"])
        g2 = (p - g["q"]) * np.exp(-g["mu"] * t) + g["q"]
        np.testing.assert_allclose(law["gamma_v"][0], g2, rtol=1e-12)
        e2 = np.clip((v - r2) / g2, -1 + delta, 1 - delta)
        k2 = np.minimum(g["kappa_2"], g["max_loop_gain_2"] * g2**2 / (8 * dt))
        u = np.clip(-k2 * (np.log1p(e2) - np.log1p(-e2)) * 4 / g2 / (1 - e2**2), -5, 5)
        assert np.allclose(u, expected, atol=1e-4), (u, expected)
        obs, *_ = env.step(actions)


def test_policy_errors_are_named():
    env = stt_env.parallel_env("omni4")
    obs, _ = env.reset(seed=0)
    sh = stt_env.shield(lambda o: {})
    with pytest.raises(RuntimeError, match="before reset"):
        sh.act(obs)
    sh.reset(env)
    with pytest.raises(KeyError, match="no action for agent"):
        sh.act(obs)


# -- registry name, evaluate, CLI ---------------------------------------------------------------
def test_shield_prefix_resolves_and_pickles():
    factory = resolve_policy("shield:go_to_goal")
    assert isinstance(factory, ShieldedFactory)
    policy = pickle.loads(pickle.dumps(factory))()
    assert isinstance(policy, Shield) and "GoToGoal" in repr(policy)
    with pytest.raises(KeyError, match="unknown policy 'nope'"):
        resolve_policy("shield:nope")
    with pytest.raises(ValueError, match="shield:<policy>"):
        resolve_policy("shield:")
    res = stt_env.evaluate("shield:potential_field", "omni4", episodes=1)
    assert res.summary["tras_success_rate"] == 1.0 and res.summary["out_of_tube_step_share"] == 0.0


def test_cli_compare_takes_a_shielded_policy(capsys, tmp_path):
    from stt_env.cli import main

    assert (
        main(
            [
                "compare",
                "omni4",
                "--episodes",
                "1",
                "--policies",
                "shield:go_to_goal",
                "--no-figures",
                "--quiet",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    row = next(
        line
        for line in capsys.readouterr().out.splitlines()
        if line.startswith("| shield:go_to_goal")
    )
    assert "| shield:go_to_goal | 100% |" in row and "| 0.0% |" in row


# -- the env wrapper
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_wrapper_passes_the_parallel_api_test(name):
    parallel_api_test(ShieldWrapper(stt_env.parallel_env(name, max_cycles=30)), num_cycles=40)


def test_wrapper_shields_random_actions_over_an_episode():
    env = shield_env("omni4", learn_from="raw", intervention_penalty=0.5)
    obs, _ = env.reset(seed=1)
    plain = stt_env.parallel_env("omni4")
    plain.reset(seed=1)
    rng = np.random.default_rng(0)
    intervened = 0
    while env.agents:
        raw = {a: rng.uniform(-2, 2, 3).astype(np.float32) for a in env.agents}
        obs, rewards, _, _, infos = env.step(raw)
        for a in raw:
            assert np.array_equal(infos[a]["action"], raw[a])  # learn_from="raw"
            i = infos[a]
            assert 0.0 <= i["shield_weight"] <= 1.0 and i["shield_change"] >= 0.0
            assert type(i["shield_intervened"]) is bool and type(i["shield_weight"]) is float
            intervened += i["shield_intervened"]
    assert all(infos[a]["tube_violations"] == 0 for a in infos)
    assert all(infos[a]["tras_satisfied"] for a in infos)
    assert intervened > 0


def test_wrapper_reports_the_shielded_action_and_rejects_bad_input():
    env = shield_env("drone4")
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({})
    obs, _ = env.reset(seed=0)
    actions = {a: np.full(3, 5.0, np.float32) for a in env.agents}
    _, _, _, _, infos = env.step(actions)
    assert infos["D1"]["shield_intervened"] and not np.array_equal(
        infos["D1"]["action"], actions["D1"]
    )
    with pytest.raises(ValueError, match="agent 'D1'"):
        env.step({"D1": np.array([np.nan, 0, 0])})
    with pytest.raises(KeyError, match="'X'"):
        env.step({"X": np.zeros(3)})
    with pytest.raises(ValueError, match="learn_from"):
        shield_env("omni4", learn_from="both")
    with pytest.raises(ValueError, match="intervention_penalty"):
        shield_env("omni4", intervention_penalty=-1)


def test_example_writes_the_shield_figure(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, str(root / "examples" / "shielded_policy.py"), "--out", str(tmp_path)],
        cwd=root,
        env=dict(os.environ, MPLBACKEND="Agg"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "T-RAS satisfied, 0 tube violations" in proc.stdout
    assert (tmp_path / "shield_omni4_go_to_goal.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("name,policy", [("omni4_dynamic", "go_to_goal"), ("drone4", "random")])
def test_shield_on_the_vector_env_equals_the_single_env_path(name, policy):
    """act_batch on 3 envs = act on each env alone; evaluate(num_envs) gives the same records."""
    from stt_env.shielding import shield

    def in_tube(infos):
        assert infos["in_tube"].all()

    assert_batch_matches_singles(
        name, shield(policy), lambda: shield(policy), seed=2, on_step=in_tube
    )
    one = stt_env.evaluate(f"shield:{policy}", name, episodes=2, seed=5)
    many = stt_env.evaluate(f"shield:{policy}", name, episodes=2, seed=5, num_envs=2)
    assert [r.to_dict() for r in one.records] == [r.to_dict() for r in many.records]


def test_vector_shield_wrapper_keeps_random_actions_in_the_tubes():
    from stt_env.shield_wrapper import VectorShieldWrapper

    venv = VectorShieldWrapper(
        stt_env.vector_env("omni4_dynamic", 4, seed=3), learn_from="raw", intervention_penalty=0.1
    )
    obs, _ = venv.reset()
    rng = np.random.default_rng(0)
    high = venv.single_action_space.high
    steps = venv.max_cycles + 20  # through the autoreset: the shield state starts over
    for _ in range(steps):
        raw = rng.uniform(-high, high, size=(4, 4, 3)).astype(np.float32)
        obs, rewards, term, trunc, infos = venv.step(raw)
        assert infos["in_tube"].all() and not infos["unsafe"].any()
        np.testing.assert_array_equal(infos["action"], raw)
        assert infos["shield_weight"].shape == (4, 4) and infos["shield_intervened"].any()
    with pytest.raises(ValueError, match="not finite"):
        venv.step(np.full((4, 4, 3), np.nan))


def test_an_unbounded_hostile_policy_is_saturated_before_the_blend_at_large_disturbance():
    # drone4 at disturbance 0.5, a policy pushing along its velocity at 1e6 (unbounded): before
    # the fix its output outweighed the STT action at any weight > 0 (seed 6 left the tube)
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parent.parent / "benchmarks" / "shield_disturbance.py"
    spec = importlib.util.spec_from_file_location("shield_disturbance", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    sc = get_scenario("drone4", disturbance=0.5)
    env = stt_env.parallel_env(sc, tubes=stt_env.reference_tubes(get_scenario("drone4")))
    for seed in (6, 9):
        stt = run_episode(env, stt_env.STTController(), sc, seed, seed).out_of_tube_step_share
        for hostile in (bench.VelocityPusher(), bench.NeighbourPusher()):
            assert (
                run_episode(env, stt_env.shield(hostile), sc, seed, seed).out_of_tube_step_share
                <= stt
            ), (seed, hostile)
    low, high = -np.ones(3), np.ones(3)
    assert np.array_equal(
        blend_actions(np.full((1, 3), 1e6), np.zeros((1, 3)), np.full(1, 0.01), low, high),
        np.full((1, 3), 0.01),
    )
