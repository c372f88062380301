"""The naming rule (stt_env.names) holds for every key the code reports, and the docs say it."""

import re
import sys
import warnings
from pathlib import Path

import pytest

import stt_env
from stt_env.names import (
    COUNT_SUFFIXES,
    DEPRECATED_SUMMARY_KEYS,
    NAMES,
    SUMMARY_PLAIN,
    SUMMARY_SUFFIXES,
    check_info_key,
    share_label,
    summary_kind,
)
from stt_env.results import SUMMARY_FIELDS, EpisodeRecord, summarize
from stt_env.scoring import INFO_FIELDS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
RESULTS = ROOT / "benchmarks" / "results"


def _gen_tables():
    sys.path.insert(0, str(DOCS))
    try:
        import gen_tables
    finally:
        sys.path.remove(str(DOCS))
    return gen_tables


@pytest.fixture(scope="module")
def run():
    return stt_env.evaluate(
        "go_to_goal", "omni4", episodes=2, seed=3, max_cycles=40, progress=False
    )


def test_every_summary_key_follows_the_rule(run):
    assert list(run.summary) == list(SUMMARY_FIELDS)
    for key in SUMMARY_FIELDS:
        summary_kind(key)  # raises on a key of no documented form
    assert not set(DEPRECATED_SUMMARY_KEYS) & set(SUMMARY_FIELDS)
    assert set(DEPRECATED_SUMMARY_KEYS.values()) <= set(SUMMARY_FIELDS)


def test_shares_are_counted_over_what_their_suffix_says():
    # two episodes of two agents, 10 steps each: the three denominators differ
    recs = [
        EpisodeRecord(
            0,
            0,
            tras_success=True,
            reached={"a": True, "b": True},
            reach_time={"a": 1.0, "b": 2.0},
            out_of_tube_step_share=0.0,
            steps=10,
        ),
        EpisodeRecord(
            1,
            1,
            collisions=3,
            reached={"a": True, "b": False},
            reach_time={"a": 1.0, "b": None},
            out_of_tube_step_share=0.5,
            steps=10,
        ),
    ]
    s = summarize(recs)
    assert s["tras_success_rate"] == 0.5 and s["collision_rate"] == 0.5  # of 2 episodes
    assert s["reach_agent_share"] == 0.75  # 3 of 4 agents
    assert s["out_of_tube_step_share"] == 0.25  # 10 of 40 agent-steps
    assert s["episodes"] == 2


def test_a_key_of_no_form_is_refused_by_name():
    for bad in ("reach_rate_x", "out_of_tube_fraction", "tube_share", "_rate"):
        with pytest.raises(ValueError, match=re.escape(repr(bad))):
            summary_kind(bad)
    with pytest.raises(ValueError, match="'tras_satisfied_rate'"):
        check_info_key("tras_satisfied_rate")
    with pytest.raises(ValueError, match="'effort_mean'.*not a share"):
        share_label("effort_mean")
    assert share_label("out_of_tube_step_share") == "out of tube\n(of agent-steps)"


def test_every_info_key_is_in_info_fields_documented_and_per_agent():
    env = stt_env.parallel_env("omni4", max_cycles=3)
    _, infos = env.reset(seed=0)
    seen = [infos]
    while env.agents:
        seen.append(env.step({a: env.action_space(a).sample() for a in env.agents})[4])
    for step in seen:
        for agent, info in step.items():
            assert list(info) == list(INFO_FIELDS), agent
    venv = stt_env.vector_env("omni4", 2, max_cycles=3)
    _, vinfos = venv.reset(seed=0)
    assert set(INFO_FIELDS) <= set(vinfos)
    assert all(
        vinfos[k].shape == (2, len(env.possible_agents))
        for k in INFO_FIELDS
        if k not in ("t", "steps")
    )
    for key in INFO_FIELDS:
        check_info_key(key)
    info_doc = (DOCS / "environment.md").read_text(encoding="utf-8")
    assert all(f"| `{k}` |" in info_doc for k in INFO_FIELDS)


def test_the_documented_table_is_the_rule():
    g = _gen_tables()
    assert g.TABLES["names"][0] == "names.md" and not g.check()
    page = (DOCS / "names.md").read_text(encoding="utf-8")
    table = g.names_table()
    assert table in page and g.deprecated_table() in page
    rows = table.splitlines()[2:]
    assert len(rows) == len(NAMES)

    def keys(kind):
        cells = [r.split(" | ")[2] for r in rows if r.startswith(f"| {kind}")]
        return re.findall(r"`([a-z_0-9]+)`", "\n".join(cells))

    # each summary key under its one form; the info examples are real info keys
    assert sorted(keys("summary")) == sorted(SUMMARY_FIELDS)
    assert keys("info") and set(keys("info")) <= set(INFO_FIELDS)
    # the benchmark examples are keys of the shipped results, and end in a count suffix
    shipped = "\n".join(p.read_text(encoding="utf-8") for p in RESULTS.rglob("*.json"))
    for key in keys("benchmark"):
        assert f'"{key}":' in shipped and key.endswith(tuple(COUNT_SUFFIXES)), key
    assert len(keys("summary")) + len(keys("info")) + len(keys("benchmark")) == len(
        re.findall(r"`([a-z_0-9]+)`", "\n".join(r.split(" | ")[2] for r in rows))
    )
    for suffix in SUMMARY_SUFFIXES:
        assert f"`*{suffix}`" in table, suffix
    for old, new in DEPRECATED_SUMMARY_KEYS.items():
        assert f"| `{old}` | `{new}` |" in page
    assert set(SUMMARY_PLAIN) <= set(SUMMARY_FIELDS)
    assert "names.md" in (ROOT / "mkdocs.yml").read_text(encoding="utf-8")


def test_old_keys_still_read_with_a_warning_and_are_never_written(run):
    s = run.summary
    for old, new in DEPRECATED_SUMMARY_KEYS.items():
        with pytest.warns(DeprecationWarning, match=f"{old}.*{new}"):
            assert s[old] == s[new]
        with pytest.warns(DeprecationWarning):
            assert s.get(old) == s[new]
        assert old not in s and old not in run.to_json()
    assert s.get("no_such_key", 7) == 7
    with pytest.raises(KeyError, match="no_such_key"):
        s["no_such_key"]
    rec = run.records[1]
    with pytest.warns(DeprecationWarning, match="out_of_tube_step_share"):
        assert rec.out_of_tube_fraction == rec.out_of_tube_step_share
    assert "out_of_tube_fraction" not in rec.to_dict()


def test_horizon_steps_is_not_the_episode_length():
    env = stt_env.parallel_env("omni4", stay_time=1.0)
    sc = env.scenario
    assert sc.horizon_steps == round(sc.horizon / sc.dt) == 500
    assert env.max_cycles == sc.horizon_steps + round(1.0 / sc.dt) == 550
    with pytest.warns(DeprecationWarning, match="horizon_steps"):
        assert sc.max_cycles == sc.horizon_steps
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sc.horizon_steps == 500  # the new name does not warn


def test_shipped_results_use_the_new_names():
    old = [
        *DEPRECATED_SUMMARY_KEYS,
        "tras_success_agent",
        "tube_violation_rate",
        "shield_intervention_rate",
        "episodes_with_violation",
        "tras_satisfied_rate",
    ]
    pattern = re.compile(r"\b(" + "|".join(old) + r")\b")
    for path in (ROOT / "benchmarks").rglob("*"):
        if path.suffix in (".json", ".jsonl", ".csv", ".md", ".py"):
            hits = pattern.findall(path.read_text(encoding="utf-8"))
            assert not hits, (path, sorted(set(hits)))
