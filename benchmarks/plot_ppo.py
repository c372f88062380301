"""Figure of the PPO learning curves against the STT controller: docs/img/ppo_learning_curve.png.

    MPLBACKEND=Agg .venv/bin/python benchmarks/plot_ppo.py [--episodes 20]

Reads the curves ``benchmarks/results/ppo/<scenario>_dense_s0.csv`` (and the shielded and
shaped-reward omni4 runs when present) written by ``benchmarks/train_ppo.py``. Top row: T-RAS
success of the finished episodes (every agent's task met; thin line: share of agent-episodes
meeting their own task) vs env steps; bottom row: share of agent-steps out of the
tube; third row, for the shielded runs: agent-steps in which the shield changed the policy's
action. The STT controller's level is measured here with :func:`stt_env.evaluate` (``--episodes``
episodes per scenario, seeds 1000...), not assumed. Also prints the markdown table of the runs'
evaluations (their JSON summaries).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import stt_env  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "ppo"
OUT = ROOT / "docs" / "img" / "ppo_learning_curve.png"
SCENARIOS = ("omni4", "omni4_dynamic", "drone4")
#: (file suffix, label, line style) of the runs drawn per scenario; the extra omni4 runs when
#: present.
RUNS = (
    ("dense_s0", "PPO (dense reward)", "-", "C0"),
    ("dense_shield_s0", "PPO + shield in the loop", "--", "C1"),
    ("dense_shield_pen0.002_s0", "PPO + shield + intervention penalty", "-.", "C2"),
    ("shaped_s0", "PPO (shaped reward)", ":", "C3"),
)


def read_curve(path: Path) -> dict[str, list[float]]:
    """Columns of a learning-curve CSV as float lists."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {key: [float(r[key]) for r in rows] for key in rows[0]} if rows else {}


def stt_levels(episodes: int) -> dict[str, dict[str, float]]:
    """T-RAS success (of episodes) and out-of-tube share (of agent-steps) of the STT controller
    per scenario (measured)."""
    out = {}
    for s in SCENARIOS:
        summary = stt_env.evaluate(
            "stt", s, episodes=episodes, seed=1000, num_envs=episodes
        ).summary
        out[s] = {key: summary[key] for key in ("tras_success_rate", "out_of_tube_step_share")}
    return out


def results_table() -> str:
    """Markdown table of the runs' JSON summaries: budget, wall time, evaluation of the exported
    policy."""
    rows = [
        "| run | env steps | wall (min) | policy | T-RAS | out of tube | collision | unsafe | "
        "reach | reach time (s) |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for path in sorted(RESULTS.glob("*_s0.json")):
        summary = json.loads(path.read_text())
        meta = summary["metadata"]
        for label, ev in summary.get("evaluation", {}).items():
            rows.append(
                f"| {summary['name']} | {meta['training_steps']:,} | {meta['wall_s'] / 60:.0f} | "
                f"{label} | {ev['tras_success_rate']:.0%} | {ev['out_of_tube_step_share']:.1%} | "
                f"{ev['collision_rate']:.0%} "
                f"| {ev['unsafe_rate']:.0%} | {ev['reach_agent_share']:.0%} | "
                f"{ev['reach_time_mean']:.2f} |"
            )
    return "\n".join(rows)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--episodes", type=int, default=20, help="STT episodes per scenario for its reference line"
    )
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stt = stt_levels(args.episodes)
    (RESULTS / "stt_reference.json").write_text(json.dumps(stt, indent=1) + "\n")
    fig, axes = plt.subplots(
        3, len(SCENARIOS), figsize=(4.2 * len(SCENARIOS), 8.6), sharex="col", squeeze=False
    )
    for col, s in enumerate(SCENARIOS):
        top, bottom, shield = axes[0, col], axes[1, col], axes[2, col]
        for suffix, label, style, color in RUNS:
            path = RESULTS / f"{s}_{suffix}.csv"
            if not path.is_file():
                continue
            c = read_curve(path)
            if not c:
                continue
            steps = [x / 1e6 for x in c["env_steps"]]
            top.plot(
                steps, [100 * v for v in c["tras_success_rate"]], style, color=color, label=label
            )
            top.plot(
                steps,
                [100 * v for v in c["tras_agent_share"]],
                style,
                color=color,
                lw=0.8,
                alpha=0.5,
            )
            bottom.plot(
                steps, [100 * v for v in c["tube_violation_step_share"]], style, color=color
            )
            if "shield" in suffix:
                shield.plot(
                    steps,
                    [100 * v for v in c["shield_intervention_step_share"]],
                    style,
                    color=color,
                )
        for ax, key in ((top, "tras_success_rate"), (bottom, "out_of_tube_step_share")):
            ax.axhline(
                100 * stt[s][key],
                color="0.5",
                lw=4,
                alpha=0.35,
                zorder=0,
                label="STT controller (measured)",
            )
        top.set_title(s)
        top.set_ylim(-3, 103)
        bottom.set_ylim(-3, 103)
        shield.set_ylim(-3, 103)
        shield.set_xlabel("env steps (millions)")
        for ax in (top, bottom, shield):
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("T-RAS success (%): episodes; thin: agents")
    axes[1, 0].set_ylabel("agent-steps out of tube (%)")
    axes[2, 0].set_ylabel("agent-steps the shield changed (%)")
    axes[0, 0].legend(fontsize=8, loc="center right")
    fig.suptitle("PPO (parameter-shared, 4 agents) vs the STT controller")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}\n")
    print(results_table())


if __name__ == "__main__":
    main()
