"""The docs stay in step with the code: generated tables, README size, the MkDocs nav and build."""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: The design notes that live outside the repository: no page may cite them (spelled in two parts
#: so that this file does not cite them either).
MISSING_DESIGN_NOTES = "DESIGN" + ".md"


def _gen_tables():
    spec = importlib.util.spec_from_file_location("gen_tables", DOCS / "gen_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _nav_pages() -> list[str]:
    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    nav = text[text.index("\nnav:") :]
    return re.findall(r"^\s*-\s*[^:\n]+:\s*(\S+\.md)\s*$", nav, re.M)


def test_generated_tables_match_the_code():
    problems = _gen_tables().check()
    assert not problems, "\n".join(problems)


def test_each_table_is_rendered_from_its_source():
    g = _gen_tables()
    from stt_env.controller import GAIN_DOC
    from stt_env.dynamics.contacts import CONTACT_NAMES
    from stt_env.evaluation import SUMMARY_FIELDS
    from stt_env.options import OPTION_NAMES
    from stt_env.scoring import INFO_FIELDS

    for name, keys in (
        ("options", OPTION_NAMES),
        ("info", INFO_FIELDS),
        ("gains", GAIN_DOC),
        ("summary", SUMMARY_FIELDS),
        ("contacts", CONTACT_NAMES.values()),
    ):
        table = g.TABLES[name][1]()
        for key in keys:
            assert f"`{key}`" in table, (name, key)
        assert len(table.splitlines()) == 2 + len(list(keys)), name


def test_a_stale_table_is_detected(tmp_path, monkeypatch):
    g = _gen_tables()
    page = (DOCS / "environment.md").read_text(encoding="utf-8")
    stale = page.replace("| `broadphase` |", "| `broadphase_old` |")
    assert stale != page
    (tmp_path / "environment.md").write_text(stale, encoding="utf-8")
    for other in sorted(set(g.pages()) - {"environment.md"}):
        shutil.copy(DOCS / other, tmp_path / other)
    monkeypatch.setattr(g, "DOCS", tmp_path)
    problems = g.check()
    assert len(problems) == 1 and "options" in problems[0]
    assert g.write() == ["environment.md"]
    assert g.check() == []


def test_readme_is_short_and_self_contained():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 220
    assert MISSING_DESIGN_NOTES not in text
    assert "make demo" in text and "make test" in text
    assert "<!-- leaderboard -->" in text
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).exists(), link


def test_no_page_mentions_design_md():
    for page in DOCS.glob("*.md"):
        assert MISSING_DESIGN_NOTES not in page.read_text(encoding="utf-8"), page.name


def test_every_nav_page_exists_and_every_page_is_in_the_nav():
    nav = _nav_pages()
    assert nav and nav[0] == "index.md"
    for page in nav:
        assert (DOCS / page).is_file(), page
    assert sorted(nav) == sorted(p.name for p in DOCS.glob("*.md"))
    for required in (
        "scenarios.md",
        "verification.md",
        "synthesis.md",
        "environment.md",
        "controller.md",
        "evaluation.md",
        "cli.md",
        "benchmarks.md",
    ):
        assert required in nav


def test_benchmarks_page_has_the_env_speed_placeholder():
    assert "<!-- env-speed-table -->" in (DOCS / "benchmarks.md").read_text(encoding="utf-8")


def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--quiet",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(tmp_path / "site"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "site" / "environment" / "index.html").exists()


def test_rl_sample_outputs_are_checked_against_their_files(tmp_path, monkeypatch):
    g = _gen_tables()
    for name in ("rl_sb3", "rl_torchrl", "rl_rllib"):
        assert (g.RL_OUTPUTS / f"{name}.txt").read_text(encoding="utf-8").strip() in (
            g.TABLES[name][1]()
        )
    page = (DOCS / "rl.md").read_text(encoding="utf-8")
    assert page.count("mean return -0.88") == 1
    for page_name in g.pages():
        shutil.copy(DOCS / page_name, tmp_path / page_name)
    (tmp_path / "rl.md").write_text(page.replace("mean return -0.88", "mean return -0.5"))
    monkeypatch.setattr(g, "DOCS", tmp_path)
    problems = g.check()
    assert len(problems) == 1 and "rl.md" in problems[0] and "rl_sb3" in problems[0]
    monkeypatch.setattr(g, "RL_OUTPUTS", tmp_path / "nowhere")
    assert any("missing" in p and "rl_outputs.py" in p for p in g.check())
