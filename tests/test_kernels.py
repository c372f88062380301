"""The compiled kernels against the numpy oracles they replaced (tests/oracle_*.py).

Random states are crowded on purpose (agents overlapping each other, boxes and walls,
centres inside boxes, coincident centres), so every branch of the resolver runs; results
must be bit for bit the oracle's, contact codes and partners included.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import oracle_contacts
import oracle_dynamics
import oracle_monitor
import oracle_observe
import oracle_scoring
import pytest

from stt_env import vector_env
from stt_env.dynamics import DYNAMICS, contacts
from stt_env.kernels import trig
from stt_env.kernels.contacts import SWEEP_MIN_PAIRS
from stt_env.kernels.motion import omni_finish
from stt_env.scenarios import get_scenario, random_scenario
from stt_env.scoring import INFO_FIELDS, REWARDS, STAT_ROWS, EpisodeStats, Scorer
from stt_env.stl.monitor import SpecMonitor


def crowded_states(sc, S, seed):
    """(S, M, dim) centres: half spread over the arena (beyond it by 2r), half bunched near a
    box."""
    rng = np.random.default_rng(seed)
    M, d, r = len(sc.agents), sc.dim, sc.agent_radius
    lo, hi = sc.arena.lo_array - 2 * r, sc.arena.hi_array + 2 * r
    p = rng.uniform(lo, hi, size=(S, M, d))
    if sc.obstacles:
        box = sc.obstacles[0].box
        near = rng.uniform(box.lo_array - 3 * r, box.lo_array + 3 * r, size=(S, M, d))
        p[::2] = near[::2]
    p[3::7, 1] = p[3::7, 0]  # coincident centres
    return p


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
@pytest.mark.parametrize("with_v", [False, True])
def test_resolve_equals_the_numpy_oracle(name, with_v):
    sc = get_scenario(name)
    g = contacts.ArenaGeometry(sc, floor=sc.dynamics == "drone")
    S = 400
    p = crowded_states(sc, S, seed=len(name) + with_v)
    rng = np.random.default_rng(1)
    v = rng.normal(size=p.shape) if with_v else None
    t = rng.uniform(0, sc.horizon + 2, size=S)
    code, partner = np.zeros((S, p.shape[1]), np.int8), np.full((S, p.shape[1]), -1, np.int16)
    q1, w1 = contacts.resolve(g, p, None if v is None else v.copy(), t, code, partner)
    assert code.any() and (code == contacts.AGENT).any()  # the states do collide
    for b in range(S):  # the oracle env by env: its arena clamp is all-or-nothing over a batch
        c2, k2 = np.zeros((1, p.shape[1]), np.int8), np.full((1, p.shape[1]), -1, np.int16)
        q2, w2 = oracle_contacts.resolve(
            g, p[b : b + 1], None if v is None else v[b : b + 1].copy(), t[b : b + 1], c2, k2
        )
        np.testing.assert_array_equal(code[b], c2[0])
        np.testing.assert_array_equal(partner[b], k2[0])
        np.testing.assert_array_equal(q1[b], q2[0])
        if with_v:
            np.testing.assert_array_equal(w1[b], w2[0])


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_a_step_of_the_integrator_equals_the_numpy_oracle(name, substeps):
    """Each env of a batch, from crowded states under large random inputs, stepped by the
    compiled integrator and (alone) by the numpy oracle: the same states and contacts."""
    sc = get_scenario(name)
    S = 60
    spec = DYNAMICS[sc.dynamics]
    dyn = spec.make(sc, S, substeps)
    rng = np.random.default_rng(substeps)
    p = crowded_states(sc, S, seed=substeps)
    p = np.clip(p, sc.arena.lo_array, sc.arena.hi_array)
    M = p.shape[1]
    extra = rng.uniform(-4, 4, size=(S, M)) if spec.heading else rng.normal(size=p.shape)
    dyn.reset(np.arange(S), p, extra)
    t = rng.uniform(0, sc.horizon + 2, size=S)
    for _ in range(3):
        a = rng.uniform(-spec.action_bound, spec.action_bound, size=(S, M, spec.action_dim)) * 3
        a = np.clip(a, -spec.action_bound, spec.action_bound)
        w = rng.uniform(-0.3, 0.3, size=(S, M, spec.disturbance_dim))
        before = (dyn.positions.copy(), (dyn.headings if spec.heading else dyn.velocities).copy())
        code, partner = dyn.step(a, w, t, sc.dt)
        for b in range(S):
            sl = slice(b, b + 1)
            if spec.heading:
                q, th, vel, c, k = oracle_dynamics.omni_step(
                    dyn, before[0][sl], before[1][sl], a[sl], w[sl], t[sl], sc.dt
                )
                np.testing.assert_array_equal(th[0], dyn.headings[b])
            else:
                q, vel, c, k = oracle_dynamics.drone_step(
                    dyn, before[0][sl], before[1][sl], a[sl], w[sl], t[sl], sc.dt
                )
            np.testing.assert_array_equal(q[0], dyn.positions[b])
            np.testing.assert_array_equal(vel[0], dyn.velocities[b])
            np.testing.assert_array_equal(c[0], code[b])
            np.testing.assert_array_equal(k[0], partner[b])
        t = t + sc.dt
    assert (code != contacts.NONE).any()


@pytest.mark.parametrize("substeps", [1, 2])
def test_turns_past_the_polynomials_ranges_equal_the_oracle(substeps):
    """Mid headings past trig.FAST_MAX and half turns past trig.SINC_POLY_MAX (fast spins,
    headings near +-4 rad) take the kernel's scalar path: still the oracle's states."""
    sc = get_scenario("omni4")
    S, M = 40, len(sc.agents)
    dyn = DYNAMICS["omni"].make(sc, S, substeps)
    rng = np.random.default_rng(7)
    p = np.clip(crowded_states(sc, S, seed=7), sc.arena.lo_array, sc.arena.hi_array)
    headings = rng.choice([-1.0, 1.0], size=(S, M)) * rng.uniform(3.0, 4.5, size=(S, M))
    dyn.reset(np.arange(S), p, headings)
    a = rng.uniform(-1.0, 1.0, size=(S, M, 3))
    h = sc.dt / substeps
    spin = rng.choice([-6.0, -0.5, 0.5, 6.0], size=(S, M)) / h  # half turns up to ~3 rad
    a[..., 2] = spin
    w = rng.uniform(-0.1, 0.1, size=(S, M, 3))
    t = np.zeros(S)
    half = 0.5 * (a[..., 2] + w[..., 2]) * h
    assert (np.abs(half) > trig.SINC_POLY_MAX).any()
    assert (np.abs(headings + half) > trig.FAST_MAX).any()
    before = dyn.positions.copy(), dyn.headings.copy()
    code, partner = dyn.step(a, w, t, sc.dt)
    for b in range(S):
        sl = slice(b, b + 1)
        q, th, vel, c, k = oracle_dynamics.omni_step(
            dyn, before[0][sl], before[1][sl], a[sl], w[sl], t[sl], sc.dt
        )
        np.testing.assert_array_equal(th[0], dyn.headings[b])
        np.testing.assert_array_equal(q[0], dyn.positions[b])
        np.testing.assert_array_equal(c[0], code[b])


def _random_score_inputs(sc, S, rng):
    M, d = len(sc.agents), sc.dim
    pos = crowded_states(sc, S, seed=int(rng.integers(1000)))
    pos[1::3] = [a.target.center for a in sc.agents]  # some in their targets
    steps = rng.integers(0, 260, size=S)
    steps[::5] = 250  # at the horizon of a 250-step task
    t = steps * sc.dt
    half = rng.uniform(0.05, 1.0, size=(S, M, d))
    centre = pos + rng.normal(scale=0.3, size=(S, M, d))
    code = rng.integers(0, 5, size=(S, M)).astype(np.int8)
    return (
        pos,
        t,
        steps,
        centre - half,
        centre + half,
        code,
        rng.integers(-1, M, size=(S, M)),
        rng.uniform(0, 1, size=(S, M)),
    )


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_scoring_and_rewards_equal_the_numpy_oracle(name):
    """Scores, statistics and the three rewards over several steps of random states."""
    sc = get_scenario(name)
    S, M = 300, len(sc.agents)
    g = contacts.ArenaGeometry(sc, floor=sc.dynamics == "drone")
    scorer = Scorer(sc, 250, 275, g)
    stats = [EpisodeStats.zeros(S + 5, M), EpisodeStats.zeros(S + 5, M)]
    rng = np.random.default_rng(len(name))
    ids = rng.permutation(S + 5)[:S]
    for step in range(4):
        args = _random_score_inputs(sc, S, rng)
        first = step == 0
        if first:
            for st in stats:
                st.distance[ids] = st.initial_distance[ids] = scorer.distance(args[0])
        got = scorer.score(ids, stats[0], *args, first=first)
        want = oracle_scoring.score(scorer, ids, stats[1], *args, first=first)
        for key, value in vars(want).items():
            np.testing.assert_array_equal(getattr(got, key), value, err_msg=key)
            assert getattr(got, key).shape == value.shape, key
        np.testing.assert_array_equal(got.tube_violation, ~want.in_tube)
        for name in sum(STAT_ROWS, ()):
            np.testing.assert_array_equal(
                getattr(stats[0], name), getattr(stats[1], name), err_msg=name
            )
        for kind in REWARDS:
            np.testing.assert_array_equal(
                REWARDS[kind](got, 275), getattr(oracle_scoring, f"{kind}_reward")(want, 275)
            )
        info = got.info_arrays()
        assert list(info) == list(INFO_FIELDS)
        dicts = got.info_dicts(3, sc.agent_names)
        for j, agent in enumerate(sc.agent_names):
            assert list(dicts[agent]) == list(INFO_FIELDS)
            for key, value in dicts[agent].items():
                assert value == info[key][3, j] and type(value) is type(info[key][3, j].item()), key
    assert got.unsafe.any() and got.in_target.any() and got.tras_satisfied.any()


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
@pytest.mark.parametrize("extra", [{}, {"obs_tube": True, "obs_obstacles": True}])
def test_observations_equal_the_numpy_oracle(name, extra):
    """Observations of a batch over an episode's first steps, and of a subset of its envs."""
    venv = vector_env(name, 16, seed=3, **extra)
    venv.reset()
    rng = np.random.default_rng(0)
    high = venv.single_action_space.high
    for step in range(40):
        np.testing.assert_array_equal(venv.core.observe(), oracle_observe.observe(venv.core))
        ids = np.array([5, 0, 11])
        np.testing.assert_array_equal(
            venv.core.observe(ids), oracle_observe.observe(venv.core, ids)
        )
        venv.step(rng.uniform(-high, high, size=(16, len(venv.possible_agents), high.size)))


def test_observations_of_cores_observed_in_turn_equal_the_oracle():
    """observe_envs picks a compiled kernel per dimension and field set (remembered for the last
    offsets array): cores of different models and fields, observed in turn, each get theirs."""
    venvs = [
        vector_env("omni4", 8, seed=0, obs_tube=True),
        vector_env("drone4", 8, seed=1),
        vector_env("omni4_dynamic", 8, seed=2, obs_obstacles=True),
        vector_env("omni4", 8, seed=3),
    ]
    for venv in venvs:
        venv.reset()
    for step in range(10):
        for venv in venvs + venvs[::-1]:
            got = venv.core.observe()
            np.testing.assert_array_equal(got, oracle_observe.observe(venv.core))
        for venv in venvs:
            high = venv.single_action_space.high
            shape = (8, len(venv.possible_agents), high.size)
            venv.step(np.random.default_rng(step).uniform(-high, high, size=shape))


@pytest.mark.parametrize("name", ["omni4", "omni4_dynamic", "drone4"])
def test_observations_clip_out_of_bounds_states_as_the_oracle(name):
    """States beyond the observation space (agents off the arena and fast, late times, headings
    past the fast sine's range, tubes and clearances past their bounds, both signs): the kernel
    rounds each value to float32, then clips it, as the oracle's float32 store and clip do,
    per env and for a subset of envs."""
    venv = vector_env(name, 16, seed=5, obs_tube=True, obs_obstacles=True)
    venv.reset()
    core, rng = venv.core, np.random.default_rng(2)
    size = core.scenario.arena.size
    for trial in range(6):
        spread = 0.5 + trial  # from mostly inside the bounds to mostly outside
        core.positions[:] = rng.normal(size / 2, spread * size, core.positions.shape)
        core.velocities[:] = rng.normal(0.0, spread * 2.0, core.velocities.shape)
        if core.headings is not None:
            core.headings[:] = rng.normal(0.0, spread * 3.0, core.headings.shape)
        core.steps[:] = rng.integers(0, 3 * core.max_cycles, core.steps.shape)
        core._tubes[:] = rng.normal(size / 2, spread * size, core._tubes.shape)
        core._clearance[:] = rng.normal(0.0, spread * core._diag, core._clearance.shape)
        core._active[:] = rng.random(core._active.shape) < 0.7
        want = oracle_observe.observe(core)
        np.testing.assert_array_equal(core.observe(), want)
        ids = np.array([9, 2, 2, 15])
        np.testing.assert_array_equal(core.observe(ids), oracle_observe.observe(core, ids))
    low, high = (
        np.broadcast_to(core.obs_low, want.shape),
        np.broadcast_to(core.obs_high, want.shape),
    )
    assert (want == low)[low < 0].any() and (want == high)[high > 0].any()  # clipping ran


@pytest.mark.parametrize("kind", ["random", "sinusoidal"])
def test_disturbance_samples_equal_the_numpy_formulas(kind):
    """The compiled sampler returns each env's ``uniform(-bound, bound)`` draw of the step / the
    sinusoid of numpy, env by env, across a reset of some envs."""
    from stt_env.dynamics.disturbance import Disturbance

    d = Disturbance(kind, 0.2, (5, 3, 6))
    d.reset(range(5), [np.random.default_rng(b) for b in range(5)])
    streams = [np.random.default_rng(b) for b in range(5)]
    for step in range(80):
        if step == 20:  # envs 1 and 3 start a new episode
            d.reset([1, 3], [np.random.default_rng(11), np.random.default_rng(13)])
            streams[1], streams[3] = np.random.default_rng(11), np.random.default_rng(13)
        t = np.full(5, step * 0.04)
        w = d.sample(t)
        for b in range(5):
            if kind == "random":
                np.testing.assert_array_equal(w[b], streams[b].uniform(-0.2, 0.2, size=(3, 6)))
            else:
                np.testing.assert_array_equal(w[b], 0.2 * np.sin(d._omega[b] * t[b] + d._phase[b]))


@pytest.mark.parametrize("M", [16, 32])
def test_the_sweep_broadphase_of_crowds_equals_the_all_pairs_oracle(M):
    """From SWEEP_MIN_PAIRS pairs on, candidate pairs come from a sort and sweep on x: a
    crowd packed into a corner resolves exactly as the numpy all-pairs oracle does."""
    assert M * (M - 1) // 2 >= SWEEP_MIN_PAIRS
    sc = random_scenario(M, 2, seed=M)
    g = contacts.ArenaGeometry(sc)
    rng = np.random.default_rng(M)
    S = 12
    side = 2.5 * sc.agent_radius * np.sqrt(M)  # about one robot per (2.5 r)^2: many overlaps
    p = sc.arena.lo_array + rng.uniform(0, side, size=(S, M, 2))
    p[1::3] += sc.obstacles[0].box.lo_array - sc.arena.lo_array  # and some around a box
    t = np.zeros(S)
    code, partner = np.zeros((S, M), np.int8), np.full((S, M), -1, np.int16)
    q, _ = contacts.resolve(g, p, None, t, code, partner)
    assert (code == contacts.AGENT).sum() > S * M // 4
    for b in range(S):
        c2, k2 = np.zeros((1, M), np.int8), np.full((1, M), -1, np.int16)
        q2, _ = oracle_contacts.resolve(g, p[b : b + 1], None, t[b : b + 1], c2, k2)
        np.testing.assert_array_equal(q[b], q2[0])
        np.testing.assert_array_equal(code[b], c2[0])
        np.testing.assert_array_equal(partner[b], k2[0])


@pytest.mark.parametrize("name", ["omni4", "drone4"])
def test_the_monitor_rows_of_the_scoring_kernel_equal_the_numpy_monitor(name):
    """The T-RAS part of the STL monitor, updated by the scoring kernel, equals the monitor's
    numpy form step by step (envs at their own times, before, in and after the stay window);
    the verdict is that part's with no unsafe step and no agent collision so far."""
    sc = get_scenario(name)
    S, M = 64, len(sc.agents)
    mon = SpecMonitor(sc, S)
    mon.reset(slice(None))
    ref = copy.deepcopy(mon)
    scorer = Scorer(sc, round(mon.t_c / sc.dt), round(mon.end / sc.dt))
    stats = EpisodeStats.zeros(S, M)
    rng = np.random.default_rng(3)
    end = round(mon.end / sc.dt)
    seen = set()
    for k in range(end + 3):
        ids = np.sort(rng.choice(S, size=S // 2, replace=False)) if k % 3 else np.arange(S)
        args = list(_random_score_inputs(sc, ids.size, rng))
        args[2] = np.clip(end - 2 + rng.integers(-3, 4, size=ids.size), 0, None)  # steps
        args[1] = args[2] * sc.dt
        args[5][::4] = contacts.NONE  # some envs stay clean
        got = scorer.score(ids, stats, *args, first=k == 0, tras=mon.tras_args())
        rob, flag = oracle_monitor.tras_update(ref, ids, args[0], args[1])
        safe = (got.unsafe_steps == 0) & (got.agent_collisions == 0)
        np.testing.assert_array_equal(got.spec_robustness, rob)
        np.testing.assert_array_equal(got.spec_satisfied, (flag > 0) & safe)
        np.testing.assert_array_equal(mon.tras, ref.tras)
        seen |= {(bool(x), bool(y)) for x, y in zip(flag.ravel() > 0, safe.ravel())}
        seen.add(bool(np.isneginf(rob).any()))
    assert seen >= {(True, True), (True, False), (False, True), True}


@pytest.mark.parametrize("M", [16, 32, 64])
def test_crowd_separations_by_sweep_equal_the_all_pairs_oracle(M):
    """From SWEEP_MIN_PAIRS pairs on, each agent's nearest neighbour comes from a sort and
    sweep on x: separations (near and far, coincident x included) and every other score
    field equal the numpy all-pairs oracle's."""
    assert M * (M - 1) // 2 >= SWEEP_MIN_PAIRS
    sc = random_scenario(M, 2, seed=M)
    S = 40
    scorer = Scorer(sc, 250, 275)
    stats = [EpisodeStats.zeros(S, M), EpisodeStats.zeros(S, M)]
    rng = np.random.default_rng(M)
    ids = rng.permutation(S)
    for step in range(3):
        args = list(_random_score_inputs(sc, S, rng))
        pos = args[0]
        side = 2.5 * sc.agent_radius * np.sqrt(M)  # a packed crowd in a corner
        pos[::4] = sc.arena.lo_array + rng.uniform(0, side, size=(len(pos[::4]), M, 2))
        pos[2::4, :, 0] = pos[2::4, :1, 0]  # every agent on one vertical line: equal x
        pos[3::8, 1] = pos[3::8, 0]  # coincident centres
        got = scorer.score(ids, stats[0], *args, first=step == 0)
        want = oracle_scoring.score(scorer, ids, stats[1], *args, first=step == 0)
        for key, value in vars(want).items():
            np.testing.assert_array_equal(getattr(got, key), value, err_msg=key)
        for name in sum(STAT_ROWS, ()):
            np.testing.assert_array_equal(getattr(stats[0], name), getattr(stats[1], name))
    sep = got.min_separation + 2 * sc.agent_radius
    assert (sep == 0).any() and (sep > 4 * sc.agent_radius).any()


def test_the_heading_wrap_and_velocities_are_the_numpy_formulas_bit_for_bit():
    """omni_finish's heading wrap and velocities against the numpy formulas, compared as bit
    patterns (so -0.0 vs +0.0 counts), at the edges and at random."""
    pi = math.pi
    edges = [0.0, -0.0, pi, -pi, np.nextafter(pi, 0), np.nextafter(pi, 4), 2 * pi, -2 * pi]
    edges += [3 * pi, -3 * pi, np.nextafter(-pi, -4), 5e-324, -5e-324, 1e300, -1e300, np.nan]
    rng = np.random.default_rng(0)
    theta = np.concatenate([edges, rng.uniform(-10, 10, 4000), rng.uniform(-3.2, 3.2, 4000)])
    theta = theta.reshape(-1, 4)
    start = rng.uniform(-1, 1, size=(*theta.shape, 2))
    p = start + rng.uniform(-0.1, 0.1, size=start.shape)
    want = theta - (2.0 * pi) * np.rint(theta / (2.0 * pi))
    vel = np.empty_like(p)
    omni_finish(start, p, theta, 0.05, vel)
    assert np.isnan(theta.flat[15]) and np.isnan(want.flat[15])
    ok = ~np.isnan(want)
    np.testing.assert_array_equal(theta[ok].view(np.int64), want[ok].view(np.int64))
    np.testing.assert_array_equal(vel.view(np.int64), ((p - start) / 0.05).view(np.int64))
