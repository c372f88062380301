"""The leaderboard: every policy on every entry of a benchmark suite, scored with the same seeds.

:func:`run_benchmark` calls :func:`stt_env.evaluate` for each (entry, policy) with the
entry's frozen seed, shipped tubes and env options; :func:`write_leaderboard` writes

* ``scenarios.csv`` -- one row per entry and policy: every summary metric of ``evaluate``;
* ``overall.csv`` -- one row per policy: means over the entries (:data:`OVERALL_COLUMNS`);
* ``leaderboard.json`` -- both, plus the suite, its digest, the settings and the wall time;
* ``leaderboard.md`` -- the two tables as markdown;
* ``heatmap.png`` -- T-RAS success per policy x entry.

``stt-env benchmark --suite standard-v0 --policies stt,cbf --episodes 20 --workers 2 --out DIR``
is the command line (:mod:`stt_env.cli.benchmark`).
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .evaluation import BACKENDS, evaluate
from .outputs import replace_outputs
from .policy_registry import policy_label, resolve_policy
from .results import EvalResult, json_ready
from .suites import Suite, get_suite
from .tables import cell

__all__ = [
    "run_benchmark",
    "write_leaderboard",
    "Leaderboard",
    "OVERALL_COLUMNS",
    "DEFAULT_POLICIES",
]

#: The policies of the default leaderboard (``random`` is left out: it fails everything).
DEFAULT_POLICIES = "stt,go_to_goal,potential_field,cbf"

#: (key, header, format) of the overall table: means over the suite's entries.
#: Each rate's header names what it counts (episodes, agents or agent-steps).
OVERALL_COLUMNS = (
    ("tras_success_rate", "T-RAS success (episodes)", "{:.1%}"),
    ("solved", "entries at 100%", "{}"),
    ("collision_rate", "collision (episodes)", "{:.1%}"),
    ("unsafe_rate", "unsafe (episodes)", "{:.1%}"),
    ("reach_agent_share", "reach (agents)", "{:.1%}"),
    ("reach_time_mean", "reach time (s)", "{:.2f}"),
    ("effort_mean", "effort", "{:.1f}"),
    ("out_of_tube_step_share", "out of tube (agent-steps)", "{:.1%}"),
    ("errors", "errors", "{:d}"),
)


@dataclass
class Leaderboard:
    """Results of a suite run: ``results[entry][policy]`` is an :class:`EvalResult`."""

    suite: Suite
    entries: list[str]
    policies: list[str]
    episodes: int
    workers: int
    results: dict[str, dict[str, EvalResult]]
    wall_time: float
    backend: str = "local"

    def overall(self) -> dict[str, dict[str, Any]]:
        """Per policy: the mean over entries of each rate, reach time and effort; entries solved."""
        table = {}
        for p in self.policies:
            sums = [self.results[e][p].summary for e in self.entries]
            row: dict[str, Any] = {}
            for key in (
                "tras_success_rate",
                "collision_rate",
                "unsafe_rate",
                "reach_agent_share",
                "effort_mean",
                "out_of_tube_step_share",
            ):
                row[key] = sum(s[key] for s in sums) / len(sums)
            times = [
                s["reach_time_mean"]
                for s in sums
                if s["reach_time_mean"] is not None and math.isfinite(s["reach_time_mean"])
            ]
            row["reach_time_mean"] = sum(times) / len(times) if times else None
            row["solved"] = sum(s["tras_success_rate"] == 1.0 for s in sums)
            row["errors"] = int(sum(s["errors"] for s in sums))
            table[p] = row
        return table

    def markdown(self) -> str:
        """The overall table, then T-RAS success per entry (policy columns)."""
        n = len(self.entries)
        head = "| policy | " + " | ".join(h for _, h, _ in OVERALL_COLUMNS) + " |"
        lines = [head, "|---|" + "|".join("---:" for _ in OVERALL_COLUMNS) + "|"]
        for p, row in self.overall().items():
            cells = [
                cell(row[k], f) + (f"/{n}" if k == "solved" else "") for k, _, f in OVERALL_COLUMNS
            ]
            lines.append(f"| {p} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "| entry | level | " + " | ".join(self.policies) + " |",
            "|---|---:|" + "|".join("---:" for _ in self.policies) + "|",
        ]
        for e in self.entries:
            level = self.suite.entry(e).level
            lines.append(
                f"| {e} | {level} | "
                + " | ".join(
                    f"{self.results[e][p].summary['tras_success_rate']:.0%}" for p in self.policies
                )
                + " |"
            )
        return "\n".join(lines)


class _Bar:
    """One progress line on stderr over all (entry, policy) runs."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done, self.start = total, enabled, 0, time.monotonic()

    def draw(self, what: str) -> None:
        if not self.enabled:
            return
        fill = int(24 * self.done / max(self.total, 1))
        sys.stderr.write(
            f"\r[{'#' * fill}{'.' * (24 - fill)}] {self.done}/{self.total} runs "
            f"{time.monotonic() - self.start:6.0f} s  {what:<32}"
        )
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def run_benchmark(
    suite: str | Suite = "standard-v0",
    policies: Sequence[Any] = tuple(DEFAULT_POLICIES.split(",")),
    episodes: int = 20,
    workers: int = 1,
    entries: Sequence[str] | None = None,
    progress: bool | None = None,
    backend: str = "local",
    num_envs: int = 1,
) -> Leaderboard:
    """Run every policy on every (selected) entry of ``suite``; a :class:`Leaderboard`.

    Entry ``e`` runs episodes with seeds ``e.seed .. e.seed + episodes - 1``, its shipped
    tubes (checked: digest and :func:`~stt_env.verify`, before any episode) and its env
    options, so a result depends only on the suite version, the policy and ``episodes``
    (not on ``workers``, ``backend`` or ``num_envs``, passed to :func:`~stt_env.evaluate`).
    """
    suite = get_suite(suite) if isinstance(suite, str) else suite
    selected = suite.select(list(entries) if entries else None)
    if isinstance(policies, str) or not policies:
        raise ValueError(f"policies must be a non-empty sequence, got {policies!r}")
    labels = [policy_label(p) for p in policies]
    if len(set(labels)) != len(labels):
        raise ValueError(f"duplicate policies {labels}")
    for p in policies:
        resolve_policy(p)  # a bad name fails before any episode
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {sorted(BACKENDS)}")
    t0 = time.perf_counter()
    tube_sets = {e.name: e.tubes() for e in selected}
    bar = _Bar(
        len(selected) * len(policies), sys.stderr.isatty() if progress is None else bool(progress)
    )
    results: dict[str, dict[str, EvalResult]] = {}
    for e in selected:
        tubes = tube_sets[e.name]
        results[e.name] = {}
        for p, label in zip(policies, labels):
            bar.draw(f"{e.name} / {label}")
            results[e.name][label] = evaluate(
                p,
                e.scenario,
                episodes=episodes,
                seed=e.seed,
                workers=workers,
                num_envs=num_envs,
                backend=backend,
                progress=False,
                label=label,
                tubes=tubes,
                **e.env,
            )
            bar.done += 1
        bar.draw("")
    return Leaderboard(
        suite,
        [e.name for e in selected],
        labels,
        int(episodes),
        int(workers),
        results,
        time.perf_counter() - t0,
        backend,
    )


#: Columns of ``scenarios.csv`` before the summary metrics.
ENTRY_COLUMNS = (
    "suite",
    "entry",
    "level",
    "scenario",
    "agents",
    "dynamics",
    "disturbance",
    "model",
    "stay_time",
    "seed",
    "policy",
)


#: The files :func:`write_leaderboard` owns in its directory (an earlier run's are replaced).
OUTPUT_PATTERNS = (
    "scenarios.csv",
    "overall.csv",
    "leaderboard.json",
    "leaderboard.md",
    "heatmap.png",
)


def write_leaderboard(board: Leaderboard, out_dir: str | Path, figure: bool = True) -> list[Path]:
    """Write the CSV, JSON, markdown and (optionally) the heat map; the paths written.

    An earlier run's files (:data:`OUTPUT_PATTERNS`) not written again are removed; every file
    is replaced atomically (:func:`stt_env.outputs.replace_outputs`).
    """
    return replace_outputs(
        out_dir, OUTPUT_PATTERNS, lambda stage: _write_leaderboard(board, stage, figure)
    )


def _write_leaderboard(board: Leaderboard, out: Path, figure: bool) -> list[Path]:
    written = []
    keys = list(next(iter(next(iter(board.results.values())).values())).summary)
    rows = []
    for name in board.entries:
        e = board.suite.entry(name)
        for p in board.policies:
            meta = [
                board.suite.name,
                name,
                e.level,
                e.scenario.name,
                len(e.scenario.agents),
                e.scenario.dynamics,
                e.scenario.disturbance,
                e.env.get("disturbance", "random"),
                e.env.get("stay_time", 0.0),
                e.seed,
                p,
            ]
            rows.append(dict(zip(ENTRY_COLUMNS, meta)) | board.results[name][p].summary)
    path = out / "scenarios.csv"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=[*ENTRY_COLUMNS, *keys])
        w.writeheader()
        w.writerows(rows)
    written.append(path)
    overall = board.overall()
    path = out / "overall.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", *(k for k, _, _ in OVERALL_COLUMNS), "entries"])
        for p, row in overall.items():
            w.writerow(
                [
                    p,
                    *("" if row[k] is None else row[k] for k, _, _ in OVERALL_COLUMNS),
                    len(board.entries),
                ]
            )
    written.append(path)
    payload = {
        "suite": board.suite.name,
        "suite_digest": board.suite.digest,
        "episodes": board.episodes,
        "workers": board.workers,
        "backend": board.backend,
        "cpu_count": os.cpu_count(),
        "wall_time_s": round(board.wall_time, 1),
        "policies": board.policies,
        "entries": board.entries,
        "overall": overall,
        "scenarios": rows,
    }
    path = out / "leaderboard.json"
    path.write_text(json.dumps(json_ready(payload), indent=1) + "\n")
    written.append(path)
    path = out / "leaderboard.md"
    path.write_text(board.markdown() + "\n")
    written.append(path)
    if figure:
        written.append(plot_heatmap(board, out / "heatmap.png"))
    return written


def plot_heatmap(board: Leaderboard, path: str | Path) -> Path:
    """Policy x entry heat map of T-RAS success, saved to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # optional-heavy: only when a figure is drawn

    grid = np.array(
        [
            [board.results[e][p].summary["tras_success_rate"] for e in board.entries]
            for p in board.policies
        ]
    )
    fig = Figure(
        figsize=(1.0 + 0.62 * len(board.entries), 1.2 + 0.45 * len(board.policies)),
        constrained_layout=True,
    )
    ax = fig.subplots()
    im = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
    ax.set_xticks(range(len(board.entries)), board.entries, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(board.policies)), board.policies, fontsize=9)
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            ax.text(j, i, f"{grid[i, j]:.0%}", ha="center", va="center", fontsize=7)
    ax.set_title(
        f"{board.suite.name}: T-RAS success, {board.episodes} episodes per cell", fontsize=10
    )
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.savefig(path, dpi=110)
    return Path(path)
