"""The compiled kernels against the numpy oracles they replaced (tests/oracle_*.py).

Random states are crowded on purpose (agents overlapping each other, boxes and walls,
centres inside boxes, coincident centres), so every branch of the resolver runs; results
must be bit for bit the oracle's, contact codes and partners included.
"""

from __future__ import annotations

import numpy as np
import pytest

import oracle_contacts
import oracle_dynamics
from stt_env.dynamics import DYNAMICS, contacts
from stt_env.scenarios import get_scenario


def crowded_states(sc, S, seed):
    """(S, M, dim) centres: half spread over the arena (beyond it by 2r), half bunched near a box."""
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
        q2, w2 = oracle_contacts.resolve(g, p[b:b + 1], None if v is None else v[b:b + 1].copy(), t[b:b + 1], c2, k2)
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
                q, th, vel, c, k = oracle_dynamics.omni_step(dyn, before[0][sl], before[1][sl], a[sl], w[sl], t[sl],
                                                             sc.dt)
                np.testing.assert_array_equal(th[0], dyn.headings[b])
            else:
                q, vel, c, k = oracle_dynamics.drone_step(dyn, before[0][sl], before[1][sl], a[sl], w[sl], t[sl], sc.dt)
            np.testing.assert_array_equal(q[0], dyn.positions[b])
            np.testing.assert_array_equal(vel[0], dyn.velocities[b])
            np.testing.assert_array_equal(c[0], code[b])
            np.testing.assert_array_equal(k[0], partner[b])
        t = t + sc.dt
    assert (code != contacts.NONE).any()
