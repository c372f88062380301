"""Shipped tubes and the on-disk tube cache (stt_env.synthesis.reference)."""

from __future__ import annotations

import dataclasses
import json
import warnings

import pytest

from stt_env import SCENARIOS, TubeSet, get_scenario, reference_tubes, verify
from stt_env.synthesis import milp, reference
from stt_env.task_bank import BankSpec


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_builtin_ships_tubes_that_verify_and_match_its_digest(name):
    path = reference.shipped_path(name)
    assert path.is_file(), f"missing shipped tubes {path}; run `python -m stt_env synth {name}`"
    tubes = TubeSet.from_json(path)
    scenario = get_scenario(name)
    assert tubes.scenario_digest == scenario.digest(), (
        f"{path} is stale; run `python -m stt_env synth {name}`"
    )
    report = verify(scenario, tubes)
    assert report.ok, report.summary()
    cert = tubes.certificate
    assert cert["backend"] == "milp" and cert["verification"]["ok"] is True
    assert cert["margin"] >= 0.0
    assert set(cert["lipschitz"]) == set(scenario.agent_names)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_reference_tubes_of_a_builtin_are_the_shipped_ones(name, tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    tubes = reference_tubes(get_scenario(name))
    assert tubes == TubeSet.from_json(reference.shipped_path(name))
    assert list(tmp_path.iterdir()) == []  # nothing synthesised, nothing cached


def _small():
    # a changed built-in: not shipped, so synthesised and cached (two agents keep it fast)
    base = get_scenario("omni4")
    return dataclasses.replace(base, name="omni2_small", agents=base.agents[:2])


def test_other_scenarios_are_synthesised_once_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    sc = _small()
    first = reference_tubes(sc)
    path = reference.cache_path(sc)
    assert path.parent == tmp_path and path.is_file()
    assert sc.digest() in path.name
    assert verify(sc, first).ok and first.scenario_digest == sc.digest()
    mtime = path.stat().st_mtime_ns
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        second = reference_tubes(sc)
    assert second == first and path.stat().st_mtime_ns == mtime  # served from the cache


def _corrupt_json(path):
    path.write_text("{not json")


def _wrong_digest(path):
    data = json.loads(path.read_text())
    data["scenario_digest"] = "0000000000000000"
    path.write_text(json.dumps(data))


def _unsafe_tubes(path):
    data = json.loads(path.read_text())
    tube = next(iter(data["tubes"].values()))
    tube["upper"][0] = [c + 50.0 for c in tube["upper"][0]]  # leaves the arena
    path.write_text(json.dumps(data))


def _deeply_nested(path):
    path.write_text("[" * 200_000 + "]" * 200_000)


def _not_utf8(path):
    path.write_bytes(b'{"tubes": "\xe9"}')


@pytest.mark.parametrize(
    "corrupt", [_corrupt_json, _wrong_digest, _unsafe_tubes, _deeply_nested, _not_utf8]
)
def test_corrupt_cache_entries_are_reported_and_rebuilt(corrupt, tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    sc = _small()
    good = reference_tubes(sc)
    path = reference.cache_path(sc)
    corrupt(path)
    with pytest.warns(UserWarning, match="corrupt tube cache entry"):
        rebuilt = reference_tubes(sc)
    assert verify(sc, rebuilt).ok and rebuilt == good
    assert TubeSet.from_json(path) == good  # the entry was rewritten


def test_cache_entries_are_readable_by_others_sharing_the_cache(tmp_path, monkeypatch):
    import os
    import stat

    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path))
    old = os.umask(0o022)
    try:
        reference_tubes(_small())
    finally:
        os.umask(old)
    mode = stat.S_IMODE(reference.cache_path(_small()).stat().st_mode)
    assert mode == 0o644, oct(mode)  # mkstemp alone gives 0600


def test_cache_dir_honours_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("STT_ENV_CACHE", str(tmp_path / "c"))
    assert reference.cache_dir() == tmp_path / "c"
    monkeypatch.delenv("STT_ENV_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert reference.cache_dir() == tmp_path / "x" / "stt_env"


def test_reference_tubes_rejects_bad_input():
    with pytest.raises(KeyError, match="unknown scenario"):
        reference_tubes("no_such_scenario")
    with pytest.raises(TypeError, match="Scenario"):
        reference_tubes(42)


def test_the_settings_key_covers_the_highs_options(monkeypatch):
    key, digest = reference.settings_key(), BankSpec(size=3).digest()
    monkeypatch.setitem(milp.HIGHS_OPTIONS, "mip_heuristic_run_feasibility_jump", True)
    assert reference.settings_key() != key  # other solver options: other cache entries
    assert BankSpec(size=3).digest() != digest  # and another bank
