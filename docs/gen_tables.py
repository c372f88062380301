"""Render the docs' reference tables from the code, and rewrite or check them in the pages.

    python docs/gen_tables.py           # rewrite every table between its markers
    python docs/gen_tables.py --check   # exit 1 naming each page whose table differs

A page holds a generated table between ``<!-- BEGIN name -->`` and ``<!-- END name -->``
(``name`` a key of :data:`TABLES`; blank lines around the table, so Markdown sees it);
everything else on the page is hand-written.
``tests/test_docs.py`` runs the check, so a changed option, info key, contact code, gain
or summary field fails the tests until the pages are regenerated.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import Callable

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: Meaning of each contact code (the names come from stt_env.dynamics.contacts.CONTACT_NAMES).
CONTACT_MEANINGS = {
    "none": "no contact",
    "wall": "an arena face (drones: any face but the floor)",
    "floor": "the arena face z = arena.lo[2] (drones)",
    "obstacle": "an active unsafe box; `contact_with` = its index k",
    "agent": "another agent; `contact_with` = its index j",
}


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def options_table() -> str:
    """The env options (stt_env.options.EnvOptions)."""
    from stt_env.options import options_table as render

    return render()


def info_table() -> str:
    """The per-agent info keys (stt_env.scoring.INFO_FIELDS)."""
    from stt_env.scoring import INFO_FIELDS

    rows = ["| key | meaning |", "| --- | --- |"]
    rows += [f"| `{k}` | {_cell(v)} |" for k, v in INFO_FIELDS.items()]
    return "\n".join(rows)


def contacts_table() -> str:
    """The contact codes (stt_env.dynamics.contacts.CONTACT_NAMES), in priority order."""
    from stt_env.dynamics.contacts import CONTACT_NAMES

    missing = sorted(set(CONTACT_NAMES.values()) - set(CONTACT_MEANINGS))
    if missing:
        raise KeyError(
            f"docs/gen_tables.py: no meaning for contact name(s) {missing}; add them to "
            "CONTACT_MEANINGS"
        )
    rows = ["| code | name | meaning |", "| --- | --- | --- |"]
    rows += [
        f"| {code} | `{name}` | {CONTACT_MEANINGS[name]} |"
        for code, name in sorted(CONTACT_NAMES.items())
    ]
    return "\n".join(rows)


def _gain(value) -> str:
    if value is None:
        return "None"
    for k in range(1, 7):
        if math.isclose(value, math.pi / k):
            return "pi" if k == 1 else f"pi/{k}"
    return f"{value:g}"


def gains_table() -> str:
    """The controller's default gains per dynamics (DEFAULT_GAINS) with their meaning (GAIN_DOC)."""
    from stt_env.controller import DEFAULT_GAINS, GAIN_DOC

    models = list(DEFAULT_GAINS)
    rows = [
        "| gain | " + " | ".join(models) + " | meaning |",
        "| --- |" + " --- |" * len(models) + " --- |",
    ]
    for name, doc in GAIN_DOC.items():
        values = [
            _gain(DEFAULT_GAINS[m][name]) if name in DEFAULT_GAINS[m] else "-" for m in models
        ]
        rows.append(f"| `{name}` | " + " | ".join(values) + f" | {_cell(doc)} |")
    return "\n".join(rows)


def summary_table() -> str:
    """The summary keys of an evaluation (stt_env.evaluation.SUMMARY_FIELDS)."""
    from stt_env.evaluation import SUMMARY_FIELDS

    rows = ["| key | meaning |", "| --- | --- |"]
    rows += [f"| `{k}` | {_cell(v)} |" for k, v in SUMMARY_FIELDS.items()]
    return "\n".join(rows)


def names_table() -> str:
    """The naming rule (stt_env.names.NAMES); a summary form lists every key of that form."""
    from stt_env.names import NAMES, summary_kind
    from stt_env.results import SUMMARY_FIELDS

    rows = ["| form of key | one value per | keys |", "| --- | --- | --- |"]
    for form, over, examples, suffixes in NAMES:
        if suffixes is not None:  # a summary form: every key of SUMMARY_FIELDS that has it
            examples = [k for k in SUMMARY_FIELDS if summary_kind(k) in suffixes]
        rows.append(f"| {form} | {_cell(over)} | " + ", ".join(f"`{k}`" for k in examples) + " |")
    return "\n".join(rows)


def deprecated_table() -> str:
    """Old summary keys and their names now (stt_env.names.DEPRECATED_SUMMARY_KEYS)."""
    from stt_env.names import DEPRECATED_SUMMARY_KEYS

    rows = ["| old key (warns) | key now |", "| --- | --- |"]
    rows += [f"| `{old}` | `{new}` |" for old, new in DEPRECATED_SUMMARY_KEYS.items()]
    return "\n".join(rows)


def backends_table() -> str:
    """The backends of evaluate (stt_env.evaluation.BACKENDS)."""
    from stt_env.evaluation import BACKENDS

    rows = ["| backend | where the episodes run (`workers`, `num_envs`) |", "| --- | --- |"]
    rows += [f'| `"{k}"` | {_cell(v)} |' for k, v in BACKENDS.items()]
    return "\n".join(rows)


#: Where benchmarks/rl_outputs.py stores what each RL recipe printed.
RL_OUTPUTS = ROOT / "benchmarks" / "results" / "rl"


def rl_output(recipe: str) -> str:
    """A fenced block of ``benchmarks/results/rl/<recipe>.txt`` (written by
    ``benchmarks/rl_outputs.py`` in ``.venv-rl``: the RL libraries are not in the docs build)."""
    path = RL_OUTPUTS / f"{recipe}.txt"
    if not path.exists():
        raise ValueError(f"{path} missing; run benchmarks/rl_outputs.py in .venv-rl")
    return "```\n" + path.read_text(encoding="utf-8").rstrip("\n") + "\n```"


#: Table name -> (page under docs/, renderer).
TABLES: dict[str, tuple[str, Callable[[], str]]] = {
    "options": ("environment.md", options_table),
    "info": ("environment.md", info_table),
    "contacts": ("environment.md", contacts_table),
    "gains": ("controller.md", gains_table),
    "summary": ("evaluation.md", summary_table),
    "backends": ("evaluation.md", backends_table),
    "names": ("names.md", names_table),
    "deprecated": ("names.md", deprecated_table),
    "rl_sb3": ("rl.md", lambda: rl_output("rl_sb3")),
    "rl_torchrl": ("rl.md", lambda: rl_output("rl_torchrl")),
    "rl_rllib": ("rl.md", lambda: rl_output("rl_rllib")),
}


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- BEGIN {name} -->\n)(.*?)(<!-- END {name} -->)", re.S)


def render_page(text: str, names) -> str:
    """``text`` with the tables ``names`` regenerated; ``ValueError`` if a marker pair is
    missing."""
    for name in names:
        pat = _pattern(name)
        if len(pat.findall(text)) != 1:
            raise ValueError(
                f"expected exactly one '<!-- BEGIN {name} -->' ... '<!-- END {name} -->' block"
            )
        table = TABLES[name][1]()
        text = pat.sub(lambda m: m.group(1) + "\n" + table + "\n\n" + m.group(3), text)
    return text


def pages() -> dict[str, list[str]]:
    """Page -> names of the tables it holds."""
    out: dict[str, list[str]] = {}
    for name, (page, _) in TABLES.items():
        out.setdefault(page, []).append(name)
    return out


def check() -> list[str]:
    """One message per page whose tables are missing or differ from the generated ones."""
    problems = []
    for page, names in pages().items():
        path = DOCS / page
        if not path.exists():
            problems.append(f"docs/{page}: missing")
            continue
        text = path.read_text(encoding="utf-8")
        try:
            expected = render_page(text, names)
        except ValueError as exc:
            problems.append(f"docs/{page}: {exc}")
            continue
        if expected != text:
            stale = [n for n in names if render_page(text, [n]) != text]
            problems.append(
                f"docs/{page}: table(s) {stale} differ from the code; run python docs/gen_tables.py"
            )
    return problems


def write() -> list[str]:
    """Rewrite every page's tables; returns the pages changed."""
    changed = []
    for page, names in pages().items():
        path = DOCS / page
        text = path.read_text(encoding="utf-8")
        new = render_page(text, names)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="do not write; exit 1 if a table is stale"
    )
    args = parser.parse_args(argv)
    if args.check:
        problems = check()
        for p in problems:
            print(p, file=sys.stderr)
        if not problems:
            print("docs tables: up to date")
        return 1 if problems else 0
    for page in write():
        print(f"rewrote docs/{page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
