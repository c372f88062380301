"""Tube / TubeSet: evaluation shapes and values, derivative, Lipschitz, JSON."""

import json

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from stt_env import Tube, TubeSet
from stt_env import bernstein as B

T = 10.0
# power coefficients in t (lowest first), per dimension; degrees 2 and 3 mixed
LOWER = [[4.5, -0.8955, 0.0445], [0.0, 0.4283, 0.0009, 0.0001]]
UPPER = [[5.0, -1.0515, 0.0602], [0.5, 0.3, 0.0011, 0.0002]]


def _padded(rows, n):
    return np.array([r + [0.0] * (n + 1 - len(r)) for r in rows])


@pytest.fixture
def tube() -> Tube:
    return Tube.from_power_coefficients(LOWER, UPPER, T)


def _random_tube(seed: int, dim: int = 2, degree: int = 4, horizon: float = 7.0) -> Tube:
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-2.0, 2.0, size=(dim, degree + 1))
    return Tube(lo, lo + rng.uniform(0.1, 1.0, size=lo.shape), horizon)


def test_bounds_shapes(tube):
    lo, hi = tube.bounds(3.0)
    assert lo.shape == hi.shape == (2,)
    lo, hi = tube.bounds(np.linspace(0, T, 7))
    assert lo.shape == hi.shape == (7, 2)
    lo, hi = tube.bounds([0.0, 1.0])
    assert lo.shape == (2, 2)
    lo, hi = tube.bounds(np.array(2.0))
    assert lo.shape == (2,)
    for f in (tube.center, tube.width):
        assert f(1.0).shape == (2,) and f(np.zeros(5)).shape == (5, 2)
    dlo, dhi = tube.derivative(np.linspace(0, T, 4))
    assert dlo.shape == dhi.shape == (4, 2)
    assert tube.derivative(1.0)[0].shape == (2,)


def test_values_match_the_power_form(tube):
    t = np.linspace(0.0, T, 1001)
    lo, hi = tube.bounds(t)
    dlo, dhi = tube.derivative(t)
    for i in range(2):
        np.testing.assert_allclose(lo[:, i], P.polyval(t, LOWER[i]), atol=1e-12)
        np.testing.assert_allclose(hi[:, i], P.polyval(t, UPPER[i]), atol=1e-12)
        np.testing.assert_allclose(dlo[:, i], P.polyval(t, P.polyder(LOWER[i])), atol=1e-12)
        np.testing.assert_allclose(dhi[:, i], P.polyval(t, P.polyder(UPPER[i])), atol=1e-12)
    np.testing.assert_allclose(tube.center(t), (lo + hi) / 2)
    np.testing.assert_allclose(tube.width(t), hi - lo)
    # scalar evaluation equals the vectorised one
    np.testing.assert_allclose(tube.bounds(t[123])[1], hi[123], atol=1e-15)


def test_power_coefficients_round_trip(tube):
    assert tube.dim == 2 and tube.degree == 3
    lo, hi = tube.to_power_coefficients()
    np.testing.assert_allclose(lo, _padded(LOWER, 3), atol=1e-12)
    np.testing.assert_allclose(hi, _padded(UPPER, 3), atol=1e-12)
    # the stored Bernstein coefficients are the power form converted on s = t / T
    scale = T ** np.arange(4)
    np.testing.assert_allclose(
        tube.lower, B.power_to_bernstein(_padded(LOWER, 3) * scale), atol=1e-12
    )


def test_contains(tube):
    c = tube.center(2.0)
    assert tube.contains(2.0, c)
    assert not tube.contains(2.0, tube.bounds(2.0)[1])  # the boundary is not strictly inside
    assert not tube.contains(2.0, c + np.array([0.0, 10.0]))


@pytest.mark.parametrize("seed", range(12))
def test_lipschitz_is_exact_and_an_upper_bound(seed):
    tube = _random_tube(seed, degree=1 + seed % 8)
    t = np.linspace(0.0, tube.horizon, 20_001)
    dlo, dhi = tube.derivative(t)
    for boundary, dense in (
        ("lower", np.abs(dlo).max()),
        ("upper", np.abs(dhi).max()),
        ("both", max(np.abs(dlo).max(), np.abs(dhi).max())),
    ):
        lip = tube.lipschitz(boundary)
        assert lip >= dense - 1e-13
        # the grid misses the true maximum by at most max|second derivative| * h^2 / 8
        assert lip <= dense + 1e-6


def test_lipschitz_prunes_rows_only_by_sound_bounds():
    # derivative coefficients per row (T = 1, degree 3): [1, 1, 1] (max 1 at the ends, exact),
    # [0, 3, 0] (max 1.5 inside, coefficient bound 3), [0, 1.8, 0] (max 0.9, bound 1.8 > 1.5)
    lower = np.array([[0.0, 1 / 3, 2 / 3, 1.0], [0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.6, 0.6]])
    tube = Tube(lower, lower + 1.0, 1.0)
    assert tube.lipschitz() == pytest.approx(1.5, abs=1e-9) and tube.lipschitz() >= 1.5
    ends = Tube(lower[:1], lower[:1] + 1.0, 1.0)  # the end coefficient attains the bound
    assert ends.lipschitz() == pytest.approx(1.0, abs=1e-12)


def test_lipschitz_of_a_steep_tube_terminates():
    # Regression: derivatives above ~10 m/s used to exhaust the subdivision budget.
    tube = Tube.from_power_coefficients([[0.0, 30.0, -2.0]], [[1.0, 30.0, -2.0]], 10.0)
    assert tube.lipschitz() == pytest.approx(30.0, abs=1e-9)
    assert tube.lipschitz() >= 30.0


def test_lipschitz_rejects_bad_boundary(tube):
    with pytest.raises(ValueError, match="'middle'"):
        tube.lipschitz("middle")


def test_constant_tube():
    tube = Tube([[0.0], [1.0]], [[1.0], [2.0]], 5.0)
    assert tube.degree == 0 and 0.0 <= tube.lipschitz() <= 1e-12  # proven bound, rounding included
    np.testing.assert_array_equal(tube.bounds(np.array([0.0, 5.0]))[1], [[1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_array_equal(tube.derivative(3.0)[0], [0.0, 0.0])


@pytest.mark.parametrize(
    "lower, upper, horizon, message",
    [
        (np.zeros((2, 3)), np.zeros((2, 4)), 1.0, r"shape \(dim, degree\+1\)"),
        (np.zeros((2, 3, 1)), np.zeros((2, 3, 1)), 1.0, r"shape \(dim, degree\+1\)"),
        (np.full((1, 2), np.nan), np.zeros((1, 2)), 1.0, "finite"),
        (np.zeros((1, 2)), np.zeros((1, 2)), 0.0, "horizon must be > 0"),
        (np.zeros((1, 2)), np.zeros((1, 2)), float("inf"), "horizon must be > 0"),
    ],
)
def test_bad_tubes_raise(lower, upper, horizon, message):
    with pytest.raises(ValueError, match=message):
        Tube(lower, upper, horizon)


def test_tube_is_immutable(tube):
    with pytest.raises(ValueError):
        tube.lower[0, 0] = 1.0


def _tube_set(seed: int = 0) -> TubeSet:
    return TubeSet(
        {f"a{k}": _random_tube(seed + k, dim=3, degree=5, horizon=20.0) for k in range(3)},
        scenario_digest="0123abcd",
        certificate={
            "backend": "test",
            "degree": 5,
            "solve_time": 0.1 + 0.2,
            "nested": {"ok": True},
        },
    )


def test_json_round_trip_is_bit_exact(tmp_path):
    ts = _tube_set()
    back = TubeSet.from_json(ts.to_json())
    assert back == ts
    assert list(back) == list(ts)
    for name in ts:
        assert np.array_equal(back[name].lower, ts[name].lower)
        assert np.array_equal(back[name].upper, ts[name].upper)
        assert back[name].lower.tobytes() == ts[name].lower.tobytes()
        assert back[name].horizon == ts[name].horizon
    assert back.scenario_digest == "0123abcd" and back.certificate == ts.certificate
    path = tmp_path / "tubes.json"
    ts.to_json(path)
    assert TubeSet.from_json(path) == ts and TubeSet.from_json(str(path)) == ts
    assert json.loads(path.read_text())["format"] == "stt_env.tubes/1"


def test_json_certificate_with_numpy_values():
    ts = TubeSet(
        {"a": _random_tube(1)}, certificate={"margin": np.float64(0.25), "widths": np.ones(2)}
    )
    back = TubeSet.from_json(ts.to_json())
    assert back.certificate == {"margin": 0.25, "widths": [1.0, 1.0]}


def test_equality_detects_any_change():
    ts = _tube_set()
    other = dict(ts)
    t = ts["a1"]
    lower = t.lower.copy()
    lower[2, 3] = np.nextafter(lower[2, 3], np.inf)
    other["a1"] = Tube(lower, t.upper, t.horizon)
    assert TubeSet(other) != ts
    assert TubeSet(dict(reversed(list(ts.items())))) != ts  # agent order matters


def _bad(mutate):
    data = json.loads(_tube_set().to_json())
    mutate(data)
    return json.dumps(data)


@pytest.mark.parametrize(
    "text, message",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "'tubes' object"),
        (_bad(lambda d: d.pop("tubes")), "'tubes' object"),
        (_bad(lambda d: d.update(format="other/2")), "format 'other/2'"),
        (
            _bad(lambda d: d["tubes"]["a1"].pop("horizon")),
            r"tubes\['a1'\] is missing key\(s\) \['horizon'\]",
        ),
        (
            _bad(lambda d: d["tubes"]["a2"].pop("upper")),
            r"tubes\['a2'\] is missing key\(s\) \['upper'\]",
        ),
        (_bad(lambda d: d["tubes"].update(a0=3)), r"tubes\['a0'\] must be an object"),
        # as strict as scenario JSON (issue 21 item 19): no strings or bools for numbers, no unknown
        # keys
        (
            _bad(lambda d: d["tubes"]["a0"].update(horizon="10")),
            r"tubes\['a0'\]\.horizon must be a number",
        ),
        (
            _bad(lambda d: d["tubes"]["a0"].update(horizon=True)),
            r"tubes\['a0'\]\.horizon must be a number",
        ),
        (
            _bad(lambda d: d["tubes"]["a0"]["lower"][0].__setitem__(0, "4.5")),
            r"tubes\['a0'\]\.lower\[0\]\[0\]",
        ),
        (
            _bad(lambda d: d["tubes"]["a0"]["upper"][1].__setitem__(1, False)),
            r"tubes\['a0'\]\.upper\[1\]\[1\]",
        ),
        (
            _bad(lambda d: d["tubes"]["a0"].update(colour=1)),
            r"tubes\['a0'\] has unknown key\(s\) \['colour'\]",
        ),
        (_bad(lambda d: d.update(extra=1)), r"unknown key\(s\) \['extra'\]"),
        # degree caps (item 13): a clear ValueError, not OverflowError, and before any work
        (_bad(lambda d: d["tubes"]["a0"].update(lower=[[0.0] * 1100] * 2)), r"degree 1099.*<= 200"),
        (_bad(lambda d: d["tubes"]["a0"].update(lower=[[1, 2], [3]])), r"tubes\['a0'\]"),
        (_bad(lambda d: d["tubes"]["a0"].update(lower="abc")), r"tubes\['a0'\]"),
        (
            _bad(lambda d: d["tubes"]["a0"].update(horizon=-1)),
            r"tubes\['a0'\]: Tube.horizon must be > 0",
        ),
        (_bad(lambda d: d["tubes"]["a0"].update(horizon=None)), r"tubes\['a0'\]"),
        (_bad(lambda d: d["tubes"]["a0"].update(horizon=5.0)), "share horizon"),
        (_bad(lambda d: d.update(tubes={})), "at least one tube"),
        (_bad(lambda d: d.update(certificate=[1])), "'certificate'"),
        (_bad(lambda d: d.update(scenario_digest=12)), "'scenario_digest'"),
    ],
)
def test_malformed_json_names_the_key(text, message):
    with pytest.raises(ValueError, match=message):
        TubeSet.from_json(text)


def test_missing_file_raises_oserror(tmp_path):
    with pytest.raises(OSError):
        TubeSet.from_json(tmp_path / "nope.json")


def test_tubeset_mapping_and_bounds():
    ts = _tube_set()
    assert len(ts) == 3 and ts.horizon == 20.0 and ts.dim == 3
    lo, hi = ts.bounds(4.0)
    assert lo.shape == hi.shape == (3, 3)
    np.testing.assert_allclose(lo[1], ts["a1"].bounds(4.0)[0], rtol=0, atol=1e-13)
    with pytest.raises(KeyError, match="'zz'.*'a0'"):
        ts["zz"]


def test_tubeset_vectorised_bounds_rows_and_hold():
    ts = _tube_set()
    names = list(ts)
    times = np.array([0.5, 7.0, 19.0])
    rows = np.array([2, 0, 1])
    lo, hi = ts.bounds(times, rows)
    dlo, dhi = ts.derivative(times, rows)
    for k, (j, t) in enumerate(zip(rows, times)):
        tube = ts[names[j]]
        np.testing.assert_allclose(lo[k], tube.bounds(t)[0], atol=1e-13)
        np.testing.assert_allclose(hi[k], tube.bounds(t)[1], atol=1e-13)
        np.testing.assert_allclose(dlo[k], tube.derivative(t)[0], atol=1e-13)
        np.testing.assert_allclose(dhi[k], tube.derivative(t)[1], atol=1e-13)
    # held at the end boxes outside [0, t_c], where they do not move
    for t, at in ((-3.0, 0.0), (25.0, ts.horizon)):
        np.testing.assert_array_equal(ts.bounds(t)[0], ts.bounds(at)[0])
        assert not np.any(ts.derivative(t)[0]) and not np.any(ts.derivative(np.full(3, t))[1])
    assert np.any(ts.derivative(0.0)[0] != 0.0)  # the right derivative at 0 is the tube's own
    with pytest.raises(ValueError, match=r"per-agent times must have shape \(3,\)"):
        ts.bounds(np.array([1.0, 2.0]))


def test_from_power_table_renames():
    table = {"horizon": T, "tubes": {"R1": {"lower": LOWER, "upper": UPPER}}}
    ts = TubeSet.from_power_table(table, names=["bot"])
    assert list(ts) == ["bot"] and ts["bot"] == Tube.from_power_coefficients(LOWER, UPPER, T)
    with pytest.raises(ValueError, match="2 names for 1 tubes"):
        TubeSet.from_power_table(table, names=["a", "b"])


def _exact_bernstein(coeffs, s):
    """sum_k b_k C(n,k) s^k (1-s)^(n-k) in exact rational arithmetic."""
    from fractions import Fraction
    from math import comb

    n, s = len(coeffs) - 1, Fraction(s)
    return float(
        sum(Fraction(b) * comb(n, k) * s**k * (1 - s) ** (n - k) for k, b in enumerate(coeffs))
    )


@pytest.mark.parametrize("degree", [3, 10, 16, 24])
def test_high_degree_evaluation_is_accurate(degree):
    # Regression: power-form Horner alone erred by 2e-9 m at degree 16 and 3e-5 m at 25.
    rng = np.random.default_rng(degree)
    lo = rng.uniform(0.0, 5.0, size=(2, degree + 1))
    tube = Tube(lo, lo + 1.0, 10.0)
    t = np.linspace(0.0, 10.0, 11)
    got_lo, got_hi = tube.bounds(t)
    for k, tk in enumerate(t):
        for i in range(2):
            assert got_lo[k, i] == pytest.approx(_exact_bernstein(lo[i], tk / 10.0), abs=1e-11)
            assert got_hi[k, i] == pytest.approx(
                _exact_bernstein(lo[i] + 1.0, tk / 10.0), abs=1e-11
            )
    d = B.derivative(lo) / 10.0
    dlo, _ = tube.derivative(t)
    for k, tk in enumerate(t):
        assert dlo[k, 0] == pytest.approx(_exact_bernstein(d[0], tk / 10.0), abs=1e-10)


def test_from_json_is_strict_and_names_the_problem(tmp_path):
    with pytest.raises(ValueError, match="empty file name"):
        TubeSet.from_json("")
    with pytest.raises(ValueError, match="nested too deeply"):
        TubeSet.from_json("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="duplicate"):
        TubeSet.from_json('{"horizon": 1, "horizon": 2}')
    bad = tmp_path / "t.json"
    bad.write_bytes(b"{\xff}")
    with pytest.raises(ValueError, match="t.json.*UTF-8"):
        TubeSet.from_json(bad)


@pytest.mark.parametrize("constant", [False, True])
def test_bounds_grid_rows_equal_bounds_bit_for_bit(constant):
    """The batch evaluation (B times at once, any B) gives exactly the per-time values."""
    if constant:
        ts = TubeSet(
            {
                "a": Tube([[0.0], [1.0]], [[1.0], [2.0]], 5.0),
                "b": Tube([[2.0], [3.0]], [[2.5], [3.5]], 5.0),
            }
        )
    else:
        ts = _tube_set()
    times = np.concatenate(
        [[-2.0, 0.0], np.random.default_rng(0).uniform(0.0, ts.horizon, 50), [ts.horizon, 40.0]]
    )
    rows = np.arange(len(ts))[::-1]
    for sel in (None, rows):
        lo, hi = ts.bounds_grid(times, sel)
        assert lo.shape == (times.size, len(ts), ts.dim)
        for b in (0, 1, 7, 33, times.size - 1):
            l1, h1 = ts.bounds(np.full(len(ts), times[b]), sel)
            np.testing.assert_array_equal(lo[b], l1)
            np.testing.assert_array_equal(hi[b], h1)
        lo3, _ = ts.bounds_grid(times[5:8], sel)  # a row does not depend on the batch
        np.testing.assert_array_equal(lo3, lo[5:8])
