"""Figure of PPO trained on a task bank: docs/img/ppo_bank.png.

    MPLBACKEND=Agg .venv/bin/python benchmarks/plot_bank_ppo.py [RUN ...]

Reads the runs ``benchmarks/results/ppo/<RUN>.json`` and their curves (default: every
``bank*.json`` there) written by ``benchmarks/train_ppo.py --bank N``. Left: the shield's
intervention share (agent-steps in which it changed the policy's action) and the mean agent
return during training, against env steps. Right: the evaluation on the held-out tasks (one
episode each): T-RAS success, collision rate and out-of-tube agent-steps of STT, the
exported policy (``ppo``) and the shielded policy (``shield:ppo``). Also prints each run's
held-out table.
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

from benchmarks.train_ppo import held_out_table  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "ppo"
OUT = ROOT / "docs" / "img" / "ppo_bank.png"
METRICS = (
    ("tras_success_rate", "T-RAS success"),
    ("collision_rate", "collision rate"),
    ("out_of_tube_step_share", "out-of-tube agent-steps"),
)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", help="run names (default: every bank*.json)")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = [RESULTS / f"{r}.json" for r in args.runs] or sorted(RESULTS.glob("bank*.json"))
    runs = [json.loads(path.read_text()) for path in paths]
    fig, axes = plt.subplots(1, 1 + len(runs), figsize=(5.2 * (1 + len(runs)), 3.8))
    curve = axes[0]
    twin = curve.twinx()
    for k, run in enumerate(runs):
        with open(ROOT / run["curve"], newline="") as fh:
            rows = list(csv.DictReader(fh))
        x = [int(r["env_steps"]) / 1e6 for r in rows]
        color = f"C{k}"
        share = [100 * float(r["shield_intervention_step_share"]) for r in rows]
        budget = run["metadata"]["training_steps"] / 1e6
        curve.plot(x, share, color=color, label=f"{budget:g}M-step run")
        twin.plot(x, [float(r["mean_return"]) for r in rows], color=color, ls="--", lw=1)
        tasks = run["metadata"].get("bank_training_tasks")
        print(f"\n{run['name']}: {run['metadata']['training_steps']:,} env steps, {tasks} tasks")
        print(held_out_table(run["evaluation"], run["evaluation"]["stt"]["episodes"]))
        ax = axes[1 + k]
        labels = list(run["evaluation"])
        width = 0.8 / len(METRICS)
        for j, (key, name) in enumerate(METRICS):
            values = [100 * run["evaluation"][lab][key] for lab in labels]
            pos = [i + (j - 1) * width for i in range(len(labels))]
            bars = ax.bar(pos, values, width, label=name, color=f"C{j + 2}")
            ax.bar_label(bars, fmt="%.0f", fontsize=7)
        ax.set_xticks(range(len(labels)), labels)
        ax.set_ylim(0, 110)
        ax.set_ylabel("% (held-out tasks)")
        n = run["evaluation"]["stt"]["episodes"]
        ax.set_title(f"{n} held-out tasks, {run['metadata']['training_steps'] / 1e6:g}M steps")
        ax.legend(fontsize=7, loc="center right")
    curve.set_xlabel("env steps (millions)")
    curve.set_ylabel("shield changes (% of agent-steps), solid")
    twin.set_ylabel("mean agent return, dashed")
    curve.set_ylim(0, 100)
    curve.set_title("training on the bank (shield in the loop)")
    curve.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
