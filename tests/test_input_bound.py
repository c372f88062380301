"""Input-bound tubes: every boundary moves inward slower than v_in, for all t; bad cases named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stt_env import get_scenario
from stt_env.synthesis import InfeasibleSpecError, synthesize
from stt_env.synthesis.input_bound import inward_speed
from stt_env.verification import verify


def test_input_bound_tubes_move_inward_slower_than_v_in_and_say_so():
    sc = get_scenario("omni4", disturbance=0.8)
    tubes = synthesize(sc, input_bound=True, heading_error=math.pi / 12)
    assert verify(sc, tubes).ok
    entry = tubes.certificate["input_bound"]
    v_in = 2.0 * (math.cos(math.pi / 12) - math.sin(math.pi / 12)) - 0.8
    assert entry["v_in"] == pytest.approx(v_in) and "gamma_L_i'(t) <= v_in" in entry["condition"]
    t = np.linspace(0.0, sc.horizon, 4001)
    for name in tubes:
        d_lo, d_up = tubes[name].derivative(t)
        assert d_lo.max() <= v_in + 1e-9 and d_up.min() >= -v_in - 1e-9
    # without it the same task's tubes are faster than that (the bound binds)
    plain = synthesize(sc)
    assert plain.certificate["input_bound"] is None
    fastest = max(
        max(plain[n].derivative(t)[0].max(), -plain[n].derivative(t)[1].min()) for n in plain
    )
    assert fastest > v_in


def test_input_bound_names_what_is_wrong():
    with pytest.raises(InfeasibleSpecError, match=r"v_in = .* <= 0"):
        inward_speed(get_scenario("omni4", disturbance=1.5), math.pi / 12)
    with pytest.raises(ValueError, match="first-order model; 'drone' has order 2"):
        synthesize(get_scenario("drone4"), input_bound=True)
    with pytest.raises(ValueError, match="heading_error must be in"):
        inward_speed(get_scenario("omni4"), math.pi / 2)
    with pytest.raises(ValueError, match="input_bound must be True or False"):
        synthesize(get_scenario("omni4"), input_bound="yes")
