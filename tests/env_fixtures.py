"""Shared helpers for the environment tests: a straight-line tube source independent of
synthesis."""

from __future__ import annotations

import numpy as np

from stt_env.scenarios import Scenario
from stt_env.tubes import Tube, TubeSet


def straight_tubes(scenario: Scenario, half_width: float = 0.4) -> TubeSet:
    """Per agent a linear tube from its start-box centre to its target-box centre, +-half_width
    (m)."""
    T = scenario.horizon
    tubes = {}
    for a in scenario.agents:
        c0, c1 = a.start.center, a.target.center
        slope = (c1 - c0) / T
        lower = [[c0[i] - half_width, slope[i]] for i in range(scenario.dim)]
        upper = [[c0[i] + half_width, slope[i]] for i in range(scenario.dim)]
        tubes[a.name] = Tube.from_power_coefficients(lower, upper, T)
    return TubeSet(tubes, scenario_digest=scenario.digest())


def tracking_actions(env, obs: dict, gain: float = 3.0) -> dict:
    """A simple proportional policy driving each agent to its tube centre (omni: world -> body
    frame)."""
    lay = env.observation_layout()
    out = {}
    for j, name in enumerate(env.agents):
        lo, hi = env.tubes[name].bounds(env.t)
        centre = (lo + hi) / 2
        tube = env.tubes[name]
        dlo, dhi = tube.derivative(env.t)
        ff = (dlo + dhi) / 2
        o = obs[name]
        p = o[lay["position"]]
        u = ff + gain * (centre - p)
        if env.scenario.dynamics == "omni":
            s, c = o[lay["heading"]]
            out[name] = np.array([c * u[0] + s * u[1], -s * u[0] + c * u[1], 0.0], dtype=np.float32)
        else:
            v = o[lay["velocity"]]
            out[name] = (gain * (u - v)).astype(np.float32)
    return out


def assert_batch_matches_singles(
    name, batched, make_single, num_envs=3, seed=0, steps=40, on_step=None, **options
):
    """Run ``batched.act_batch`` on a vector env and ``make_single().act`` on each sub-env's own
    parallel env (seeded seed + b); assert the actions agree exactly at every step.

    ``on_step(infos)`` is called with the vector env's info arrays after every step.
    """
    import stt_env

    venv = stt_env.vector_env(name, num_envs, seed=seed, **options)
    obs, infos = venv.reset()
    batched.reset(venv)
    singles = []
    for b in range(num_envs):
        env = stt_env.parallel_env(name, **options)
        env.reset(seed=seed + b)
        policy = make_single()
        policy.reset(env)
        singles.append(policy)
    for _ in range(steps):
        a = batched.act_batch(obs)
        for b, policy in enumerate(singles):
            rows = policy.act(dict(zip(venv.possible_agents, obs[b])))
            np.testing.assert_array_equal(np.stack([rows[n] for n in venv.possible_agents]), a[b])
        obs, _, _, _, infos = venv.step(a)
        if on_step is not None:
            on_step(infos)
