"""Gymnasium conformance of the vector view (issue 21 items 1-5): autoreset modes, Gymnasium's
own info keys, every vector wrapper that applies to Box spaces, reset seeds and masks, the
public normalisation, the registry and rgb_array rendering."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as W

import stt_env
from stt_env.gym_registry import make_agent_vector_env, suite_entry_ids
from stt_env.vector import AgentVectorEnv, ObsNormalization

ROOT = Path(__file__).resolve().parents[1]
STEPS = 40  # max_cycles of the short episodes below: every run crosses an episode end

# Every wrapper of gymnasium.wrappers.vector that applies to Box observation/action spaces
# (FilterObservation needs Dict/Tuple spaces, Grayscale/ResizeObservation images, the array
# conversions jax/torch, HumanRendering a window; RecordVideo: test_record_video below).
WRAPPERS = {
    "TransformObservation": lambda e: W.TransformObservation(e, lambda o: 2.0 * o),
    "VectorizeTransformObservation": lambda e: W.VectorizeTransformObservation(
        e, gymnasium.wrappers.TransformObservation, func=lambda o: o + 1.0, observation_space=None
    ),
    "FlattenObservation": W.FlattenObservation,
    "ReshapeObservation": lambda e: W.ReshapeObservation(
        e, (1, e.single_observation_space.shape[0])
    ),
    "RescaleObservation": lambda e: W.RescaleObservation(e, -1.0, 1.0),
    "DtypeObservation": lambda e: W.DtypeObservation(e, np.float64),
    "NormalizeObservation": W.NormalizeObservation,
    "TransformAction": lambda e: W.TransformAction(e, lambda a: 0.5 * a),
    "VectorizeTransformAction": lambda e: W.VectorizeTransformAction(
        e, gymnasium.wrappers.TransformAction, func=lambda a: 0.5 * a, action_space=None
    ),
    "ClipAction": W.ClipAction,
    "RescaleAction": lambda e: W.RescaleAction(e, -1.0, 1.0),
    "TransformReward": lambda e: W.TransformReward(e, lambda r: 2.0 * r),
    "VectorizeTransformReward": lambda e: W.VectorizeTransformReward(
        e, gymnasium.wrappers.TransformReward, func=lambda r: 2.0 * r
    ),
    "ClipReward": lambda e: W.ClipReward(e, -0.01, 0.01),
    "NormalizeReward": W.NormalizeReward,
    "RecordEpisodeStatistics": W.RecordEpisodeStatistics,
    "DictInfoToList": W.DictInfoToList,
}
#: Gymnasium refuses these on same-step envs (they need next-step or disabled autoreset).
NEXT_STEP_ONLY = {
    "TransformObservation",
    "VectorizeTransformObservation",
    "FlattenObservation",
    "ReshapeObservation",
    "RescaleObservation",
    "DtypeObservation",
    "NormalizeObservation",
}


def _agents(mode, num_envs=2, **options):
    return make_agent_vector_env(
        num_envs, "omni4", autoreset_mode=mode, max_cycles=STEPS, **options
    )


@pytest.mark.parametrize("mode", ["next-step", "same-step"])
@pytest.mark.parametrize("name", sorted(WRAPPERS))
def test_every_box_wrapper_runs_a_whole_episode(name, mode):
    if mode == "same-step" and name in NEXT_STEP_ONLY:
        with pytest.raises((ValueError, AssertionError)):
            WRAPPERS[name](_agents(mode))
        return
    env = WRAPPERS[name](_agents(mode))
    obs, _ = env.reset(seed=3)
    N = env.num_envs
    episodes_done = 0
    for k in range(STEPS + 3):  # the episode, its end and the first steps of the next one
        obs, rew, term, trunc, infos = env.step(env.action_space.sample())
        assert np.shape(rew) == (N,) and np.shape(term) == (N,)
        if not isinstance(infos, dict):  # DictInfoToList
            assert len(infos) == N
        assert np.all(np.isfinite(np.asarray(obs, dtype=float)))
        if name not in ("TransformObservation", "VectorizeTransformObservation"):
            assert env.observation_space.contains(np.asarray(obs, env.observation_space.dtype))
        if np.any(term | trunc):
            assert k == STEPS - 1 and np.all(
                trunc
            )  # max_cycles < the task: truncated, all rows at once
            episodes_done += 1
            if name == "RecordEpisodeStatistics":
                assert np.all(infos["_episode"]) and np.all(infos["episode"]["l"] == STEPS)
    assert episodes_done == 1
    env.close()


def test_next_step_mode_gives_the_same_episodes_as_same_step_mode():
    same, nxt = _agents("same-step"), _agents("next-step")
    o_same, _ = same.reset(seed=11)
    o_next, _ = nxt.reset(seed=11)
    rng = np.random.default_rng(0)
    for k in range(2 * STEPS + 1):
        a = rng.uniform(-2, 2, size=same.action_space.shape).astype(np.float32)
        o_same, r_same, t_same, tr_same, i_same = same.step(a)
        o_next, r_next, t_next, tr_next, i_next = nxt.step(a)
        if (k + 1) % STEPS == 0:  # an ending step: next-step returns the last observation
            assert tr_next.all() and "final_obs" not in i_next
            np.testing.assert_array_equal(o_next, i_same["final_obs"])
            np.testing.assert_array_equal(r_next, r_same)
            idle = nxt.step(a)  # resets instead of stepping: the same first observation
            np.testing.assert_array_equal(idle[0], o_same)
            assert not idle[1].any() and not idle[2].any() and not idle[3].any()
        else:
            np.testing.assert_array_equal(o_next, o_same)
            np.testing.assert_array_equal(r_next, r_same)


def test_same_step_mode_uses_gymnasiums_keys():
    env = _agents("same-step")
    env.reset(seed=0)
    for _ in range(STEPS):
        obs, _, _, trunc, infos = env.step(env.action_space.sample())
    assert trunc.all()
    assert (
        infos["final_obs"].shape == obs.shape
        and infos["_final_obs"].all()
        and infos["_final"].all()
    )
    assert infos["_final_info"].all() and set(infos["final_info"]) >= {
        "tube_margin",
        "tras_satisfied",
    }
    np.testing.assert_array_equal(infos["final_info"]["steps"], np.full(env.num_envs, STEPS))
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert (
        AgentVectorEnv(stt_env.vector_env("omni4", 1)).autoreset_mode == AutoresetMode.SAME_STEP
    )  # default


def test_reset_takes_seed_lists_and_reset_masks():
    env = _agents("next-step", num_envs=3)
    M = 4
    ref, _ = env.reset(seed=[5] * M + [6] * M + [7] * M)
    again, _ = env.reset(seed=5)  # int k: env b seeded k + b
    np.testing.assert_array_equal(ref, again)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    mask = np.zeros(env.num_envs, bool)
    mask[M : 2 * M] = True
    out, infos = env.reset(seed=[None] * M + [6] * M + [None] * M, options={"reset_mask": mask})
    np.testing.assert_array_equal(out[M : 2 * M], ref[M : 2 * M])  # env 1 restarted with seed 6
    np.testing.assert_array_equal(out[:M], obs[:M])  # the others untouched
    np.testing.assert_array_equal(out[2 * M :], obs[2 * M :])
    assert np.all(infos["steps"][M : 2 * M] == 0) and np.all(infos["steps"][:M] == 3)
    for bad, match in [
        ({"reset_mask": np.zeros(env.num_envs, bool)}, "at least one True"),
        ({"reset_mask": np.ones(5, bool)}, r"shape \(12,\)"),
        (
            {"reset_mask": np.eye(1, env.num_envs, 1, dtype=bool)[0]},
            "must all be True or all False",
        ),
        ({"other": 1}, "at most the key 'reset_mask'"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.reset(options=bad)
    with pytest.raises(ValueError, match="their seeds must agree"):
        env.reset(seed=list(range(env.num_envs)))
    with pytest.raises(ValueError, match="needs 12 seeds"):
        env.reset(seed=[1, 2])


def test_the_fixed_normalisation_is_public():
    env = AgentVectorEnv(stt_env.vector_env("drone4", 2), normalize=True)
    obs, _ = env.reset(seed=1)
    raw = stt_env.parallel_env("drone4")
    single, _ = raw.reset(seed=1)
    norm = env.normalization
    assert isinstance(norm, ObsNormalization) and norm.space == env.single_observation_space
    np.testing.assert_array_equal(norm(single["D1"]), obs[0])  # evaluation applies the training map
    np.testing.assert_allclose(norm.invert(obs[0]), single["D1"], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(env.normalize_obs(single["D2"]), obs[1])


def test_registry_make_vec_for_builtins_and_suite_entries():
    for name in stt_env.SCENARIOS:
        env = gymnasium.make_vec(f"stt_env/{name}-v0", num_envs=2)
        M = len(stt_env.get_scenario(name).agents)
        assert isinstance(env, AgentVectorEnv) and env.num_envs == 2 * M
        assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # Gymnasium's default
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
    ids = suite_entry_ids("standard-v0")
    assert ids["rush4"] == "stt_env/standard.rush4-v0" and len(ids) == len(
        stt_env.get_suite("standard-v0").entries
    )
    env = gymnasium.make_vec(ids["dock6"], num_envs=1, autoreset_mode="same-step")
    assert (
        env.venv.stay_time == 3.0
        if hasattr(env.venv, "stay_time")
        else env.venv.core.stay_time == 3.0
    )
    assert env.autoreset_mode == AutoresetMode.SAME_STEP
    with pytest.raises(gymnasium.error.Error, match="multi-agent: use gymnasium.make_vec"):
        gymnasium.make("stt_env/omni4-v0")


def test_vector_env_renders_rgb_array_frames():
    env = _agents("next-step", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frames = env.render()
    assert len(frames) == env.num_envs
    f0, f4 = frames[0], frames[4]
    assert f0.shape == (480, 480, 3) and f0.dtype == np.uint8 and f0.std() > 0
    assert frames[3] is f0 and not np.array_equal(f0, f4)  # rows share their env's frame
    single = stt_env.parallel_env("omni4", render_mode="rgb_array", max_cycles=STEPS)
    assert single.render_size == (480, 480)
    with pytest.raises(ValueError, match="render_mode"):
        stt_env.vector_env("omni4", 1, render_mode="human")


@pytest.mark.skipif(
    importlib.util.find_spec("moviepy") is None,
    reason="moviepy not installed (RecordVideo needs it)",
)
def test_record_video(tmp_path):
    env = W.RecordVideo(
        _agents("next-step", render_mode="rgb_array"),
        str(tmp_path),
        record_first_only=True,
        episode_trigger=lambda e: True,
    )
    env.reset(seed=0)
    for _ in range(STEPS + 1):
        env.step(env.action_space.sample())
    env.close()
    assert any(p.suffix == ".mp4" for p in tmp_path.iterdir())


def test_disabled_mode_waits_for_a_masked_reset():
    env = _agents("disabled")
    env.reset(seed=2)
    for _ in range(STEPS):
        obs, _, _, trunc, infos = env.step(env.action_space.sample())
    assert trunc.all() and "final_obs" not in infos and np.all(infos["steps"] == STEPS)
    out, infos = env.reset(options={"reset_mask": np.ones(env.num_envs, bool)})
    assert np.all(infos["steps"] == 0) and np.all(out[:, env.venv.core.layout["time"]] == 0.0)
    with pytest.raises(ValueError, match="autoreset=False"):
        AgentVectorEnv(stt_env.vector_env("omni4", 1), autoreset_mode="next-step")
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        make_agent_vector_env(1, "omni4", autoreset_mode="sometimes")


def test_record_video_example_writes_a_gif(tmp_path):
    out = tmp_path / "ep.gif"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "record_video.py"),
            "--out",
            str(out),
            "--frames",
            "4",
            "--stride",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (
        out.read_bytes()[:6] in (b"GIF89a", b"GIF87a") and "4 frames of 480 x 480 px" in proc.stdout
    )
