"""The pymunk rigid-body model: optional pymunk, mass and friction matter, no tunnelling."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("pymunk")

from stt_env.dynamics import DYNAMICS  # noqa: E402
from stt_env.dynamics.rigid import PARAMETERS, RigidDynamics  # noqa: E402
from stt_env.scenarios import get_scenario  # noqa: E402


def test_without_pymunk_exactly_the_rigid_model_fails_with_a_clear_message():
    code = textwrap.dedent("""
        import sys
        sys.modules["pymunk"] = None
        import numpy as np, stt_env
        for name in ("omni4", "drone4"):
            env = stt_env.parallel_env(name)
            obs, _ = env.reset(seed=0)
            env.step({a: env.action_space(a).sample() for a in env.agents})
        venv = stt_env.vector_env("omni4_dynamic", 8, seed=0)
        venv.reset()
        venv.step(np.zeros((8, 4, 3)))
        try:
            stt_env.parallel_env("omni4_rigid")
        except ImportError as exc:
            print("RIGID-FAILS:", exc)
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert "RIGID-FAILS:" in out.stdout, out.stdout + out.stderr
    assert "'rigid' dynamics model needs pymunk" in out.stdout


def _robots(n_agents_pos, headings=None, seed=0, **params):
    """A 1-env RigidDynamics of omni4_rigid (no boxes) with robots at ``n_agents_pos`` (4, 2)."""
    sc = get_scenario("omni4_rigid", obstacles=())
    dyn = RigidDynamics(sc, 1, 1)
    dyn.reset_episode(
        np.array([0]), np.asarray(n_agents_pos, float)[None], [np.random.default_rng(seed)], 0.0
    )
    for k, v in params.items():
        dyn.params[k][0] = v
    dyn.params["moment"][0] = (
        0.5 * dyn.params["mass"][0] * sc.agent_radius**2 * dyn.params["moment_factor"][0]
    )
    dyn._build_space(0)
    return sc, dyn


def _run(dyn, action, steps, dt=0.02):
    w = np.zeros((1, dyn.n_agents, 3))
    for k in range(steps):
        dyn.step(np.asarray(action, float)[None], w, np.array([k * dt]), dt)


def test_parameters_are_drawn_from_the_documented_ranges_by_the_env_seed():
    sc = get_scenario("omni4_rigid")
    a, b = RigidDynamics(sc, 3, 1), RigidDynamics(sc, 1, 1)
    pos = np.tile(np.array([[4.75, 0.25], [0.25, 2.75], [4.75, 4.75], [0.25, 0.25]]), (3, 1, 1))
    a.reset_episode(np.arange(3), pos, [np.random.default_rng(s) for s in (5, 6, 7)], 0.0)
    b.reset_episode(np.array([0]), pos[:1], [np.random.default_rng(6)], 0.0)
    for k in PARAMETERS:
        lo, hi = DYNAMICS["rigid"].physics[k]
        assert np.all((a.params[k] >= lo) & (a.params[k] <= hi)), k
        np.testing.assert_array_equal(a.params[k][1], b.params[k][0])
    assert np.ptp(a.params["mass"]) > 0.5  # really drawn


def test_the_same_force_accelerates_a_light_robot_more_than_a_heavy_one():
    far = [[1.0, 1.0], [1.0, 4.0], [4.0, 4.0], [4.0, 1.0]]
    force = [[4.0, 0.0, 0.0]] * 4
    speeds = []
    for mass in (0.5, 4.0):
        _, dyn = _robots(far, mass=mass, linear_damping=0.0, motor_limit=1.0)
        _run(dyn, force, 10)
        speeds.append(dyn.velocities[0, 0, 0])
    np.testing.assert_allclose(speeds, [4.0 / 0.5 * 0.2, 4.0 / 4.0 * 0.2], rtol=1e-6)  # v = F t / m


def test_friction_decides_whether_offset_head_on_robots_slide_past():
    # R1 and R2 meet head-on with a 5 cm lateral offset, both driven at each other
    pos = [[2.0, 2.5], [3.0, 2.55], [0.5, 4.5], [4.5, 0.5]]
    push = [[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    passed = {}
    for friction in (0.0, 0.9):
        _, dyn = _robots(pos, friction=friction, mass=1.0, linear_damping=0.2, elasticity=0.0)
        dyn.headings[0, 1] = 0.0
        _run(dyn, [push[0], [3.0, 0.0, 0.0]] + push[2:], 1)  # settle
        _, dyn = _robots(pos, friction=friction, mass=1.0, linear_damping=0.2, elasticity=0.0)
        # R2 faces along -x by its force sign (heading 0): push left
        _run(dyn, push, 150)
        passed[friction] = dyn.positions[0, 0, 0] > dyn.positions[0, 1, 0]
    assert passed[0.0] and not passed[0.9], passed


def test_robots_driven_into_walls_at_full_force_stay_in_the_arena_and_barely_overlap():
    sc, dyn = _robots(
        [[0.3, 0.3], [0.6, 0.3], [0.3, 0.6], [0.6, 0.6]], mass=0.5, linear_damping=0.0
    )
    # pymunk has no continuous collision detection: the impact at ~3 m/s overlaps by one
    # step's travel (h = 5 ms), the resting contacts by about the slop
    high = DYNAMICS["rigid"].action_bound
    for k in range(100):
        _run(dyn, [[-high[0], -high[1], high[2]]] * 4, 1)
        p = dyn.positions[0]
        allowed = 1.2e-2 if k < 30 else 4e-3
        assert np.all(p >= sc.arena.lo_array + sc.agent_radius - allowed), (k, p)
        gaps = [
            np.linalg.norm(p[i] - p[j]) - 2 * sc.agent_radius for i in range(4) for j in range(i)
        ]
        assert min(gaps) > -allowed, (k, gaps)


def test_the_rigid_v0_suite_is_frozen_and_stt_keeps_its_robots_in_their_tubes():
    import stt_env
    from stt_env.evaluation import run_episode
    from stt_env.suites import FROZEN, get_suite, suite_digest, suite_dir

    suite = get_suite("rigid-v0")
    assert suite_digest(suite_dir("rigid-v0")) == FROZEN["rigid-v0"]
    assert len(suite.entries) >= 2 and all(e.scenario.dynamics == "rigid" for e in suite.entries)
    for e in suite.entries:
        env = stt_env.parallel_env(e.scenario, tubes=e.tubes(), **e.env)
        rec = run_episode(env, stt_env.STTController(), e.scenario, 0, e.seed)
        assert rec.tras_success and rec.out_of_tube_step_share == 0, (e.name, rec)


def test_learned_features_and_command_map_work_on_the_rigid_model():
    import stt_env
    from baselines.learned_actions import CommandMap
    from baselines.learned_features import FeatureMap

    venv = stt_env.vector_env("omni4_rigid", 2, seed=0)
    obs, _ = venv.reset()
    lay = venv.observation_layout()
    feats = FeatureMap(venv.scenario, venv.tubes, lay)
    cmd = CommandMap(venv.scenario, lay)
    rng = np.random.default_rng(0)
    for _ in range(30):
        f = feats(obs)
        assert (
            f.shape == (2, 4, feats.size_out)
            and np.all(np.abs(f) <= 1)
            and "turn_rate" in dict(feats.names())
        )
        a = cmd(rng.uniform(-1, 1, (2, 4, 2)), obs)
        assert a.shape == (2, 4, 3) and np.all(np.abs(a) <= DYNAMICS["rigid"].action_bound + 1e-6)
        obs, *_ = venv.step(a)
