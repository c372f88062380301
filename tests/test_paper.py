"""The paper's printed tubes (Tables 3 and 4) against the paper's own tasks.

What the verifier finds is asserted exactly, and each finding is cross-checked by an
independent evaluation of the printed power-basis polynomials (numpy ``polyval``) and
by the dense per-condition evaluation of ``test_verify``.
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from test_verify import check_against_dense, dense_slacks

from stt_env import get_scenario, paper_tubes, verify
from stt_env.paper import PAPER_TABLES

#: SHA-256 of the published coefficient table (canonical JSON: sorted keys, no spaces), taken
#: from the paper's source when the table was copied in: the shipped copy must not drift.
PUBLISHED_SHA256 = "421fca0cc04e189a53b90e3399dce84c5465f79bb97dcaf48877f806c07c83b7"
TABLES = json.loads(resources.files("stt_env").joinpath("data/paper_tubes.json").read_text())


def _printed(name: str, agent: str, side: str, dim: int) -> np.ndarray:
    """The printed power coefficients (lowest first) of one boundary."""
    return np.asarray(TABLES[name]["tubes"][agent][side][dim], dtype=float)


def _keys(report) -> set:
    return {(v.kind, "/".join(v.agents), v.dim, v.side) for v in report.violations}


def _amounts(report) -> dict:
    return {
        (v.kind, "/".join(v.agents), v.dim, v.side): (v.time, v.amount) for v in report.violations
    }


def _endpoint_violations(name: str, r: float = 0.0) -> dict:
    """Target and arena violations at t_c, straight from the printed polynomials."""
    scn = get_scenario(name, agent_radius=r)
    T = scn.horizon
    out = {}
    for a in scn.agents:
        for i in range(scn.dim):
            lo = P.polyval(T, _printed(name, a.name, "lower", i))
            hi = P.polyval(T, _printed(name, a.name, "upper", i))
            for key, slack in (
                (("target", a.name, i, "lower"), lo - a.target.lo[i]),
                (("target", a.name, i, "upper"), a.target.hi[i] - hi),
            ):
                if slack < -1e-9:
                    out[key] = -slack
    return out


def test_shipped_table_is_the_published_one():
    canonical = json.dumps(TABLES, sort_keys=True, separators=(",", ":")).encode()
    assert hashlib.sha256(canonical).hexdigest() == PUBLISHED_SHA256


@pytest.mark.parametrize("name", PAPER_TABLES)
def test_paper_tubes_reproduce_the_printed_coefficients(name):
    tubes = paper_tubes(name)
    scn = get_scenario(name)
    assert list(tubes) == scn.agent_names and tubes.horizon == scn.horizon and tubes.dim == scn.dim
    for agent in tubes:
        lo, hi = tubes[agent].to_power_coefficients()
        for i in range(scn.dim):
            for side, got in (("lower", lo[i]), ("upper", hi[i])):
                want = _printed(name, agent, side, i)
                np.testing.assert_allclose(got[: want.size], want, atol=1e-12)
                np.testing.assert_allclose(got[want.size :], 0.0, atol=1e-12)
    with pytest.raises(KeyError, match="omni4_dynamic"):
        paper_tubes("omni4_dynamic")


# -- omni4, point agents ----------------------------------------------------------------
OMNI4_R0 = {
    ("target", "R4", 0, "upper"): 0.031,  # R4 ends 0.031 m right of its target (and of the arena)
    ("arena", "R4", 0, "upper"): 0.031,
    ("target", "R4", 1, "lower"): 0.027,
    ("target", "R4", 0, "lower"): 0.007,
    ("target", "R1", 0, "lower"): 0.005,
    ("arena", "R1", 0, "lower"): 0.005,
    ("target", "R1", 0, "upper"): 0.005,  # R1's tube is 0.51 m wide at t_c: wider than its target
    ("target", "R3", 1, "lower"): 0.005,
    ("target", "R2", 1, "upper"): 0.004,
    ("target", "R2", 0, "lower"): 0.003,
    ("target", "R3", 0, "upper"): 0.002,
    ("arena", "R3", 1, "upper"): 0.0105**2
    / (4 * 0.0211),  # y upper peaks above 5 m at t = 0.2488 s
}


def test_omni4_point_agents():
    scn = get_scenario("omni4", agent_radius=0.0)
    tubes = paper_tubes("omni4")
    rep = verify(scn, tubes)
    assert not rep.ok and rep.checked == 66
    assert _keys(rep) == set(OMNI4_R0)
    got = _amounts(rep)
    for key, amount in OMNI4_R0.items():
        assert got[key][1] == pytest.approx(amount, abs=1e-9), key
    assert rep.margin == pytest.approx(-0.031, abs=1e-9)
    assert (rep.worst.kind, rep.worst.time) in {("target", 10.0), ("arena", 10.0)}
    # no obstacle, collision or width violation: the tubes are safe, they just miss targets
    assert not any(v.kind in ("obstacle", "collision", "width", "start") for v in rep.violations)
    # independent cross-checks
    assert _endpoint_violations("omni4") == pytest.approx(
        {k: v for k, v in OMNI4_R0.items() if k[0] == "target"}, abs=1e-12
    )
    a, b, c = _printed("omni4", "R3", "upper", 1)
    t_peak = -b / (2 * c)
    # a smooth minimum fixes its time only to ~sqrt(tol / curvature)
    assert got[("arena", "R3", 1, "upper")][0] == pytest.approx(t_peak, abs=2e-4)
    assert P.polyval(t_peak, [a, b, c]) - 5.0 == pytest.approx(
        OMNI4_R0[("arena", "R3", 1, "upper")], abs=1e-12
    )
    check_against_dense(scn, tubes, rep)


# -- drone4, point agents ---------------------------------------------------------------
DRONE4_R0_TARGET = {
    ("target", "D1", 0, "lower"): 0.020,
    ("target", "D1", 1, "lower"): 0.014,
    ("target", "D1", 2, "lower"): 0.012,
    ("target", "D2", 0, "upper"): 0.002,
    ("target", "D2", 1, "lower"): 0.016,
    ("target", "D3", 0, "upper"): 0.002,
    ("target", "D3", 1, "lower"): 0.016,
    ("target", "D3", 2, "lower"): 0.004,
    ("target", "D4", 0, "lower"): 0.002,
    ("target", "D4", 1, "lower"): 0.002,
    ("target", "D4", 2, "lower"): 0.010,
}
DRONE4_R0_ARENA = {
    ("arena", "D1", 2, "lower"): 0.012,
    ("arena", "D3", 0, "upper"): 0.002,
    ("arena", "D3", 1, "lower"): 0.016,
    ("arena", "D3", 2, "lower"): 0.004,
    ("arena", "D4", 0, "lower"): 0.002,
    ("arena", "D4", 1, "lower"): 0.002,
    ("arena", "D4", 2, "lower"): 0.010,
}


def test_drone4_point_agents():
    scn = get_scenario("drone4", agent_radius=0.0)
    tubes = paper_tubes("drone4")
    rep = verify(scn, tubes)
    assert not rep.ok and rep.checked == 94
    expected = (
        set(DRONE4_R0_TARGET)
        | set(DRONE4_R0_ARENA)
        | {
            ("arena", "D3", 1, "upper"),
            ("collision", "D2/D4", None, ""),
        }
    )
    assert _keys(rep) == expected
    got = _amounts(rep)
    for key, amount in {**DRONE4_R0_TARGET, **DRONE4_R0_ARENA}.items():
        assert got[key] == pytest.approx((20.0, amount), abs=1e-9), key
    # D2 and D4 overlap by 9.1 mm around t = 7.05 s
    t_col, overlap = got[("collision", "D2/D4", None, "")]
    assert t_col == pytest.approx(7.0503, abs=1e-3) and overlap == pytest.approx(0.009096, abs=1e-6)
    # D3's y upper boundary pokes 0.1 mm out of the arena near t = 0.12 s
    t_out, out = got[("arena", "D3", 1, "upper")]
    assert t_out == pytest.approx(0.1215, abs=1e-3) and out == pytest.approx(1.0321e-4, abs=1e-7)
    assert not any(v.kind in ("obstacle", "width", "start") for v in rep.violations)
    assert rep.margin == pytest.approx(-0.020, abs=1e-9)
    # independent cross-checks: printed polynomials at t_c, and a dense grid alone
    assert _endpoint_violations("drone4") == pytest.approx(DRONE4_R0_TARGET, abs=1e-12)
    t, s = dense_slacks(scn, tubes)[("collision", ("D2", "D4"), None, "", None)]
    assert s.min() < -0.009 and abs(t[np.argmin(s)] - 7.05) < 0.01
    d2, d4 = tubes["D2"].bounds(t_col), tubes["D4"].bounds(t_col)
    gap = np.max(np.maximum(d4[0] - d2[1], d2[0] - d4[1]))
    assert gap == pytest.approx(-overlap, abs=1e-12)
    check_against_dense(scn, tubes, rep)


# -- the built-in radii -----------------------------------------------------------------
def test_omni4_with_builtin_radius():
    scn = get_scenario("omni4")
    assert scn.agent_radius == 0.1
    tubes = paper_tubes("omni4")
    rep = verify(scn, tubes)
    assert len(rep.violations) == 36
    got = _amounts(rep)
    # two pairs of discs collide; the tubes' clearance is below 2r = 0.2 m
    assert {k for k in got if k[0] == "collision"} == {
        ("collision", "R3/R4", None, ""),
        ("collision", "R1/R4", None, ""),
    }
    assert got[("collision", "R3/R4", None, "")] == pytest.approx((8.3108, 0.150799), abs=1e-4)
    assert got[("collision", "R1/R4", None, "")] == pytest.approx((1.0399, 0.108186), abs=1e-4)
    assert rep.worst.kind == "collision" and rep.margin == pytest.approx(-0.150799, abs=1e-6)
    # tubes start on the paper's boxes, which touch the walls: the centre boxes are 0.1 m smaller
    starts = [v for v in rep.violations if v.kind == "start"]
    assert len(starts) == 7 and all(v.amount == pytest.approx(0.1, abs=1e-12) for v in starts)
    assert not any(v.kind in ("obstacle", "width") for v in rep.violations)
    check_against_dense(scn, tubes, rep)
    # the collision slack shifts by exactly 2 * (change of r): at r = 0.05 the overlap is 0.1 m less
    half = _amounts(verify(get_scenario("omni4", agent_radius=0.05), tubes))
    t, amount = got[("collision", "R3/R4", None, "")]
    assert half[("collision", "R3/R4", None, "")] == pytest.approx((t, amount - 0.1), abs=1e-9)


def test_drone4_with_builtin_radius():
    scn = get_scenario("drone4")
    assert scn.agent_radius == 0.05
    tubes = paper_tubes("drone4")
    rep = verify(scn, tubes)
    assert len(rep.violations) == 50
    got = _amounts(rep)
    assert got[("collision", "D2/D4", None, "")] == pytest.approx(
        (7.0503, 0.009096 + 0.1), abs=1e-4
    )
    # drone 1 clears the wall by only 4.85 mm, less than its 5 cm radius
    (ob,) = [v for v in rep.violations if v.kind == "obstacle"]
    assert ob.agents == ("D1",) and ob.obstacle == 0
    assert ob.time == pytest.approx(2.7449, abs=1e-3) and ob.amount == pytest.approx(
        0.0014768, abs=1e-6
    )
    assert rep.worst.kind == "collision"
    check_against_dense(scn, tubes, rep)
