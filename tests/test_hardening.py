"""Hostile inputs found by the adversarial run of issue 21 (items 13, 15-20, 22, 24): each is
refused up front with a clear error naming the value, or handled as documented."""

import dataclasses
import json
import math
import os
import time
import warnings

import numpy as np
import pytest

import stt_env
from stt_env import bernstein, get_scenario, validate
from stt_env.cli import main
from stt_env.environment import CoarseControlPeriodWarning, check_control_period
from stt_env.geometry import Box
from stt_env.options import MAX_RENDER_SIZE, MAX_SUBSTEPS
from stt_env.scenarios import Obstacle, max_steps, steps_to
from stt_env.synthesis import reference, reference_tubes, synthesize
from stt_env.tubes import Tube, TubeSet
from stt_env.vector import MAX_NUM_ENVS


def _cli(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    _, err = capsys.readouterr()
    return code, err.strip()


def _high_degree_file(path, degree: int):
    data = reference_tubes(get_scenario("omni4")).to_dict()
    for tube in data["tubes"].values():
        for side in ("lower", "upper"):
            tube[side] = bernstein.elevate(np.array(tube[side]), min(degree, 60)).tolist()
            tube[side] = (
                [row + [row[-1]] * (degree - 60) for row in tube[side]]
                if degree > 60
                else tube[side]
            )
    path.write_text(json.dumps(data))
    return path


# -- item 13: degree caps ---------------------------------------------------------------
def test_degree_cap_is_a_value_error_everywhere(tmp_path, capsys):
    path = _high_degree_file(tmp_path / "d1100.json", 1100)
    with pytest.raises(ValueError, match=r"degree 1100.*<= 200"):
        TubeSet.from_json(path)
    with pytest.raises(ValueError, match="Tube degree must be in"):
        Tube(np.zeros((2, 1002)), np.ones((2, 1002)), 10.0)
    code, err = _cli(capsys, "verify", "omni4", str(path))
    assert (
        code == 2 and "degree 1100" in err and len(err.splitlines()) == 1 and "Traceback" not in err
    )
    start = time.perf_counter()
    code, err = _cli(capsys, "synth", "omni4", "--degree", "1100", "-o", str(tmp_path / "o.json"))
    assert code == 2 and "degree must be in [0, 200]" in err and len(err.splitlines()) == 1
    assert time.perf_counter() - start < 5.0  # refused before any solver (it ran 43 s before)
    with pytest.raises(ValueError, match="degree must be in"):
        synthesize(get_scenario("omni4"), degree=201)


def test_degree_at_the_cap_still_verifies_and_evaluates(tmp_path):
    path = _high_degree_file(tmp_path / "d200.json", 200)
    tubes = TubeSet.from_json(path)
    assert next(iter(tubes.values())).degree == 200
    lo, hi = tubes.bounds(5.0)
    assert np.all(np.isfinite(lo)) and np.all(hi > lo)


# -- item 15: env options that change the task get the scenario's validation ------------
def test_stay_time_option_is_checked_like_the_scenario():
    """A box moving onto R1's target arrives after t_c = 10 s (at about 11.2 s): fine without a
    stay, a conflict with a 3 s stay, whether the stay comes from the scenario or the env."""
    base = get_scenario("omni4")
    mover = Obstacle(Box((2.0, 0.0), (2.2, 0.3)), (-0.13, 0.0))
    sc = get_scenario("omni4", obstacles=[*base.obstacles, mover])
    with pytest.raises(ValueError, match="stay interval") as plain:
        dataclasses.replace(sc, stay_time=3.0)
    tubes = reference_tubes(base)  # never reached: the check comes first
    for make in (
        lambda: stt_env.parallel_env(sc, stay_time=3.0, tubes=tubes),
        lambda: stt_env.vector_env(sc, 2, stay_time=3.0, tubes=tubes),
    ):
        with pytest.raises(
            ValueError, match=r"stay_time=3\.0 does not fit scenario 'omni4'"
        ) as exc:
            make()
        assert str(plain.value) in str(exc.value)
    assert stt_env.parallel_env("omni4_dynamic", stay_time=0.5).stay_time == 0.5  # a stay that fits


# -- item 16: episodes end at t_c; coarse control periods are flagged ----------------------
@pytest.mark.parametrize(
    "dt, steps", [(0.02, 500), (0.03, 334), (0.3, 34), (0.1, 100), (10 / 3, 3)]
)
def test_episodes_reach_t_c_when_dt_does_not_divide_it(dt, steps):
    assert steps_to(10.0, dt) == steps
    sc = get_scenario("omni4", dt=dt)
    assert sc.horizon_steps == steps and sc.horizon_steps * dt >= sc.horizon - 1e-9
    assert (sc.horizon_steps - 1) * dt < sc.horizon
    tubes = reference_tubes(get_scenario("omni4"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseControlPeriodWarning)
        env = stt_env.parallel_env(sc, tubes=tubes, max_cycles=None)
    env.reset(seed=0)
    t_end, infos = 0.0, None
    while env.agents:
        _, _, _, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
        t_end = env.t
    assert t_end >= sc.horizon - 1e-9 and env.core.steps[0] == steps
    assert all(i["t"] >= sc.horizon - 1e-9 for i in infos.values())


def test_coarse_control_period_warns_with_the_criterion():
    tubes = reference_tubes(get_scenario("omni4"))
    limit = check_control_period(get_scenario("omni4"), tubes)
    assert 0.02 < limit < 0.1  # omni4: w_min / (4 L) = 0.131 m / (4 * 0.733 m/s) = 0.045 s
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stt_env.parallel_env("omni4")  # the default dt passes
        stt_env.vector_env("omni4", 2)
    for make in (stt_env.parallel_env, lambda sc, **kw: stt_env.vector_env(sc, 2, **kw)):
        with pytest.warns(
            CoarseControlPeriodWarning, match=r"dt=0\.1 s is too coarse.*dt <= w_min / \(4 L\)"
        ):
            make(get_scenario("omni4", dt=0.1), tubes=tubes)


# -- item 17: seeds accepted and refused alike -------------------------------------------
@pytest.mark.parametrize("seed", [0, 2**63 - 1, 2**63, 2**64 - 1, 2**64, 2**100])
def test_large_seeds_work_alike_in_vector_and_parallel_env(seed):
    venv = stt_env.vector_env("omni4", 2)
    obs, _ = venv.reset(seed=seed)
    for b in range(2):
        env = stt_env.parallel_env("omni4")
        single, _ = env.reset(seed=seed + b)
        np.testing.assert_array_equal(obs[b], np.stack([single[a] for a in env.possible_agents]))


@pytest.mark.parametrize("seed", [-1, 1.0, True, "3", np.float64(2.0)])
def test_bad_seeds_are_refused_alike(seed):
    for reset in (stt_env.vector_env("omni4", 2).reset, stt_env.parallel_env("omni4").reset):
        with pytest.raises(ValueError, match="seed must be a non-negative integer"):
            reset(seed=seed)


# -- item 18: non-regular files --------------------------------------------------------------
@pytest.mark.parametrize("kind", ["device", "fifo", "dir"])
def test_non_regular_files_are_refused(tmp_path, kind, capsys):
    link = tmp_path / "tubes.json"
    if kind == "device":
        link.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(link)
    else:
        link.mkdir()
    for load in (TubeSet.from_json, stt_env.load_scenario):
        with pytest.raises(ValueError, match="not a regular file"):
            load(link)
    code, err = _cli(capsys, "verify", "omni4", str(link))
    assert code == 2 and "not a regular file" in err


def test_oversized_files_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(validate, "MAX_JSON_BYTES", 1000)
    path = tmp_path / "big.json"
    path.write_text(" " * 2000 + "{}")
    with pytest.raises(ValueError, match="larger than 1000 bytes"):
        validate.read_json(path)


# -- item 19: bool options --------------------------------------------------------------------
@pytest.mark.parametrize("option", ["obs_tube", "obs_obstacles"])
@pytest.mark.parametrize("value", ["no", 1, 0.0, None])
def test_bool_options_take_only_bools(option, value):
    with pytest.raises(ValueError, match=f"{option} must be True or False"):
        stt_env.parallel_env("omni4", **{option: value})
    with pytest.raises(ValueError, match=f"{option} must be True or False"):
        stt_env.vector_env("omni4", 1, **{option: value})
    assert (
        getattr(stt_env.parallel_env("omni4", **{option: np.bool_(True)}).options, option) is True
    )


# -- item 20: a failed cache write leaves nothing behind --------------------------------------
def test_failed_cache_write_removes_its_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "entry.json"

    def fail(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(reference.os, "replace", fail)
    with pytest.warns(UserWarning, match="could not write tube cache entry"):
        reference._write_atomic(target, "{}")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    reference._write_atomic(target, "{}")
    assert [p.name for p in tmp_path.iterdir()] == ["entry.json"]


# -- item 22: caps up front -------------------------------------------------------------------
@pytest.mark.parametrize(
    "options, match",
    [
        ({"substeps": MAX_SUBSTEPS + 1}, f"substeps must be at most {MAX_SUBSTEPS}"),
        ({"substeps": 10**9}, "substeps must be at most"),
        ({"max_cycles": 10**12}, f"max_cycles must be at most {max_steps()}"),
        ({"max_cycles": math.inf}, "max_cycles must be an integer"),
        ({"stay_time": 1e9}, "more than the cap"),
        ({"render_size": (10**6, 10**6)}, f"between 16 x 16 and {MAX_RENDER_SIZE}"),
        ({"render_size": (480.5, 480)}, "two integers"),
    ],
)
def test_caps_with_clear_errors(options, match):
    with pytest.raises(ValueError, match=match):
        stt_env.parallel_env("omni4", **options)


def test_num_envs_cap():
    with pytest.raises(ValueError, match=f"num_envs must be at most {MAX_NUM_ENVS}"):
        stt_env.vector_env("omni4", num_envs=10**9)


# -- item 24: obstacle velocities, masked and ragged actions ---------------------------------------
@pytest.mark.parametrize("velocity", [(1e308, 0.0), (math.inf, 0.0), (0.0, math.nan), (4e38, 0.0)])
def test_unbounded_obstacle_velocity_is_refused(velocity):
    sc = get_scenario("omni4_dynamic")
    ob = sc.obstacles[0]
    with pytest.raises(ValueError, match="velocity"):
        get_scenario(
            "omni4_dynamic", obstacles=[Obstacle(ob.box, velocity, ob.active), *sc.obstacles[1:]]
        )


def test_masked_actions_are_refused():
    env = stt_env.parallel_env("omni4")
    env.reset(seed=0)
    before = env.positions
    actions = {a: np.zeros(3, np.float32) for a in env.agents}
    actions["R2"] = np.ma.masked_array([1.0, 1.0, 0.0], mask=[True, False, False])
    with pytest.raises(ValueError, match="action for agent 'R2' is a masked array"):
        env.step(actions)
    np.testing.assert_array_equal(env.positions, before)
    venv = stt_env.vector_env("omni4", 2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions is a masked array"):
        venv.step(np.ma.masked_array(np.zeros((2, 4, 3)), mask=False))


def test_ragged_action_names_the_agent():
    env = stt_env.parallel_env("omni4")
    env.reset(seed=0)
    actions = {a: np.zeros(3, np.float32) for a in env.agents}
    actions["R3"] = [1.0, [2.0, 3.0], 0.0]
    with pytest.raises(
        ValueError, match="action for agent 'R3' must be real numbers with shape \\(3,\\)"
    ):
        env.step(actions)
