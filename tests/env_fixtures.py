"""Shared helpers for the environment tests: a straight-line tube source independent of synthesis."""

from __future__ import annotations

import numpy as np

from stt_env.scenarios import Scenario
from stt_env.tubes import Tube, TubeSet


def straight_tubes(scenario: Scenario, half_width: float = 0.4) -> TubeSet:
    """Per agent a linear tube from its start-box centre to its target-box centre, +-half_width (m)."""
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
    """A simple proportional policy driving each agent to its tube centre (omni: world -> body frame)."""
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
