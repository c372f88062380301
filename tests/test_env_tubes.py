"""Tubes handed to the env: shipped or cached ones are found, else a clear error; never a MILP."""

import dataclasses

import pytest

import stt_env
from stt_env.synthesis import milp, reference
from stt_env.synthesis.reference import NoTubesError


def _custom():
    base = stt_env.get_scenario("omni4")
    return dataclasses.replace(base, name="omni2_custom", agents=base.agents[:2])


@pytest.fixture
def no_synthesis(monkeypatch, tmp_path):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))

    def boom(*args, **kwargs):
        raise AssertionError("building an env ran a synthesis")

    monkeypatch.setattr(milp, "synthesize_milp", boom)
    monkeypatch.setattr(reference, "synthesize_milp", boom)
    return tmp_path


@pytest.mark.parametrize(
    "make", [stt_env.parallel_env, lambda sc: stt_env.vector_env(sc, num_envs=2)]
)
def test_an_env_without_tubes_for_a_custom_scenario_says_how_to_get_them(make, no_synthesis):
    with pytest.raises(
        NoTubesError, match=r"omni2_custom.*no shipped or cached tubes.*reference_tubes\(scenario\)"
    ):
        make(_custom())


def test_builtins_use_their_shipped_tubes_without_synthesis(no_synthesis):
    env = stt_env.parallel_env("omni4")
    assert env.tubes == reference.stored_tubes("omni4")
    assert list(no_synthesis.iterdir()) == []  # nothing cached either


def test_explicit_synthesis_is_cached_and_then_found_by_the_env(monkeypatch, tmp_path):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    sc = _custom()
    tubes = stt_env.reference_tubes(sc)  # the explicit call: synthesises and caches
    monkeypatch.setattr(
        reference, "synthesize_milp", lambda *a, **k: pytest.fail("synthesised twice")
    )
    env = stt_env.parallel_env(sc)
    assert env.tubes == tubes and stt_env.verify(sc, env.tubes).ok


def test_evaluate_on_a_custom_scenario_without_tubes_fails_clearly(no_synthesis):
    with pytest.raises(NoTubesError, match="reference_tubes"):
        stt_env.evaluate("go_to_goal", _custom(), episodes=1)
