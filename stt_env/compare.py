"""Side-by-side comparison of policies on one scenario: table, CSV, JSON and figures.

:func:`compare` runs :func:`stt_env.evaluation.evaluate` for each policy with the same
seeds; :func:`write_outputs` writes ``summary.csv``, ``episodes.csv``, ``results.json``,
``rates.png`` (bar chart of the rates) and, for episode 0 of each policy,
``trajectories_<policy>.png`` and ``tubes_<policy>.png`` (paths and the reference tubes,
drawn by :mod:`stt_env.plot`). matplotlib is imported only when figures are drawn.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import plot
from .evaluation import evaluate
from .names import share_label
from .outputs import replace_outputs
from .policy_registry import policy_label
from .results import EvalResult, json_ready
from .scenarios import Scenario, get_scenario
from .synthesis.reference import NoTubesError, stored_tubes
from .tables import cell

__all__ = [
    "compare",
    "markdown_table",
    "write_outputs",
    "plot_rates",
    "plot_episode",
    "TABLE_COLUMNS",
    "OUTPUT_PATTERNS",
]

#: (summary key, column header, format) of the markdown table.
TABLE_COLUMNS = (
    ("tras_success_rate", "T-RAS success", "{:.0%}"),
    ("collision_rate", "collision", "{:.0%}"),
    ("contact_rate", "contact", "{:.0%}"),
    ("unsafe_rate", "unsafe", "{:.0%}"),
    ("reach_agent_share", "reach", "{:.0%}"),
    ("reach_time_mean", "reach time mean (s)", "{:.2f}"),
    ("reach_time_p95", "reach time p95 (s)", "{:.2f}"),
    ("out_of_tube_step_share", "out of tube", "{:.1%}"),
    ("effort_mean", "effort", "{:.1f}"),
    ("min_separation", "min sep. (m)", "{:.3f}"),
    ("errors", "errors", "{:d}"),
)

#: Shares drawn in the bar chart (of episodes, agents or agent-steps: stt_env.names).
RATE_KEYS = (
    "tras_success_rate",
    "reach_agent_share",
    "collision_rate",
    "unsafe_rate",
    "out_of_tube_step_share",
)


def compare(
    policies: Sequence[Any],
    scenario: Scenario | str = "omni4",
    episodes: int = 10,
    seed: int = 0,
    workers: int = 1,
    progress: bool | None = None,
    record_trajectories: bool = True,
    num_envs: int = 1,
    backend: str = "local",
    **env_options: Any,
) -> dict[str, EvalResult]:
    """Evaluate each policy on the same seeds; label -> :class:`EvalResult`, in input order.

    ``policies`` holds anything :func:`evaluate` accepts (names, import paths, objects);
    ``num_envs > 1`` runs each policy's episodes side by side on the vector env, ``backend="ray"``
    as Ray tasks (same records; see :func:`evaluate`). Duplicate labels get a ``#2``, ``#3`` suffix.
    """
    if isinstance(policies, str) or not len(policies):
        raise ValueError(f"policies must be a non-empty sequence of policies, got {policies!r}")
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    results: dict[str, EvalResult] = {}
    for spec in policies:
        label = policy_label(spec)
        k = 2
        while label in results:
            label = f"{policy_label(spec)}#{k}"
            k += 1
        results[label] = evaluate(
            spec,
            scenario,
            episodes=episodes,
            seed=seed,
            workers=workers,
            progress=progress,
            record_trajectories=record_trajectories,
            label=label,
            num_envs=num_envs,
            backend=backend,
            **env_options,
        )
    return results


def markdown_table(results: Mapping[str, EvalResult]) -> str:
    """The summaries as a markdown table, one row per policy."""
    header = "| policy | " + " | ".join(h for _, h, _ in TABLE_COLUMNS) + " |"
    rule = "|---|" + "|".join("---:" for _ in TABLE_COLUMNS) + "|"
    rows = []
    for label, res in results.items():
        s = res.summary
        rows.append(f"| {label} | " + " | ".join(cell(s[k], f) for k, _, f in TABLE_COLUMNS) + " |")
    return "\n".join([header, rule, *rows])


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "policy"


#: The files :func:`write_outputs` owns in its directory (an earlier run's are replaced).
OUTPUT_PATTERNS = (
    "summary.csv",
    "episodes.csv",
    "results.json",
    "rates.png",
    "trajectories_*.png",
    "tubes_*.png",
)


def write_outputs(
    results: Mapping[str, EvalResult],
    scenario: Scenario,
    out_dir: str | Path,
    figures: bool = True,
    tubes: Any = None,
) -> list[Path]:
    """Write CSV, JSON and (optionally) figures for ``results`` into ``out_dir``; the paths written.

    ``tubes`` (a TubeSet) is drawn in the trajectory figures; by default the scenario's
    shipped or cached tubes, if any. The files of an earlier run in ``out_dir``
    (:data:`OUTPUT_PATTERNS`) that this run does not write are removed, and every file is
    replaced atomically (:func:`stt_env.outputs.replace_outputs`).
    """
    return replace_outputs(
        out_dir,
        OUTPUT_PATTERNS,
        lambda stage: _write_outputs(results, scenario, stage, figures, tubes),
    )


def _write_outputs(
    results: Mapping[str, EvalResult], scenario: Scenario, out: Path, figures: bool, tubes: Any
) -> list[Path]:
    written = []
    summary_csv = out / "summary.csv"
    keys = list(next(iter(results.values())).summary)
    with summary_csv.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", *keys])
        for label, res in results.items():
            w.writerow([label, *(res.summary[k] for k in keys)])
    written.append(summary_csv)
    episodes_csv = out / "episodes.csv"
    names = scenario.agent_names
    with episodes_csv.open("w", newline="") as fh:
        w = csv.writer(fh)
        scalar = [
            "index",
            "seed",
            "tras_success",
            "started_in_start",
            "collisions",
            "contacts",
            "unsafe_steps",
            "out_of_tube_step_share",
            "effort",
            "min_separation",
            "cost",
            "reward",
            "steps",
        ]
        w.writerow(
            [
                "policy",
                *scalar,
                *(f"tras_{a}" for a in names),
                *(f"reached_{a}" for a in names),
                *(f"reach_time_{a}" for a in names),
                "error",
            ]
        )
        for label, res in results.items():
            for r in res.records:
                d = r.to_dict()
                w.writerow(
                    [
                        label,
                        *(d[k] for k in scalar),
                        *(r.tras_agents.get(a) for a in names),
                        *(r.reached.get(a) for a in names),
                        *("" if r.reach_time.get(a) is None else r.reach_time[a] for a in names),
                        r.error or "",
                    ]
                )
    written.append(episodes_csv)
    results_json = out / "results.json"
    payload = {
        "scenario": scenario.to_dict(),
        "results": {k: v.to_dict() for k, v in results.items()},
    }
    results_json.write_text(json.dumps(json_ready(payload), indent=1) + "\n")
    written.append(results_json)
    if figures:
        if tubes is None:
            tubes = _reference_tubes_or_none(scenario)
        written.append(plot_rates(results, out / "rates.png"))
        for label, res in results.items():
            rec = next((r for r in res.records if r.trajectory is not None), None)
            if rec is not None:
                written.extend(
                    plot_episode(
                        scenario,
                        rec.trajectory,
                        out,
                        _slug(label),
                        tubes=tubes,
                        title=f"{scenario.name}: {label}, seed {rec.seed}",
                    )
                )
    return written


def _reference_tubes_or_none(scenario: Scenario) -> Any:
    try:
        return stored_tubes(scenario)
    except NoTubesError:  # figures are drawn without tubes then (never a synthesis for a figure)
        return None


def plot_rates(results: Mapping[str, EvalResult], path: str | Path) -> Path:
    """Grouped bar chart of :data:`RATE_KEYS` per policy, saved to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    labels = list(results)
    x = np.arange(len(RATE_KEYS))
    width = 0.8 / max(len(labels), 1)
    fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
    for k, label in enumerate(labels):
        s = results[label].summary
        ax.bar(
            x + (k - (len(labels) - 1) / 2) * width,
            [s[key] for key in RATE_KEYS],
            width,
            label=label,
        )
    ax.set_xticks(x, [share_label(key) for key in RATE_KEYS])
    ax.set_ylim(0, 1.3)
    ax.set_ylabel("share")
    n = next(iter(results.values())).summary["episodes"]
    ax.set_title(f"{next(iter(results.values())).scenario}: {n} episodes per policy")
    ax.legend(fontsize=8, ncol=min(len(labels), 5), loc="upper center")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_episode(
    scenario: Scenario,
    trajectory: np.ndarray,
    out_dir: str | Path,
    stem: str,
    tubes: Any = None,
    title: str | None = None,
) -> list[Path]:
    """Figures of one episode with :mod:`stt_env.plot`; the paths written.

    ``trajectories_<stem>.png``: :func:`~stt_env.plot.plot_spatial` (arena, unsafe sets,
    paths, tube boxes at snapshot times); ``tubes_<stem>.png`` (when ``tubes`` is given):
    :func:`~stt_env.plot.plot_tubes` (each dimension against time inside the tube).

    Parameters
    ----------
    trajectory : ndarray, shape (steps+1, M, dim)
        Positions (m) at t = k * dt, agent order (NaN once an agent is done).
    """
    traj = np.asarray(trajectory, dtype=float)
    times = np.arange(traj.shape[0]) * scenario.dt
    paths = {a: traj[:, j] for j, a in enumerate(scenario.agent_names)}
    out = Path(out_dir)
    written = [
        plot.save(
            plot.plot_spatial(scenario, tubes, paths, times, title=title),
            out / f"trajectories_{stem}.png",
        )
    ]
    if tubes is not None:
        written.append(
            plot.save(plot.plot_tubes(tubes, paths, times, title=title), out / f"tubes_{stem}.png")
        )
    return written
