"""Bar chart of a saved ``benchmarks/env_speed.py`` table: env steps/s per subject (log scale).

Usage::

    .venv/bin/python benchmarks/env_speed.py > benchmarks/results/env_speed.txt
    .venv/bin/python benchmarks/plot_env_speed.py benchmarks/results/env_speed.txt \
        docs/img/env_speed.png
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_table(path: str) -> list[tuple[str, float]]:
    """(subject, env steps/s) rows of the printed table."""
    rows = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) == 4 and cells[1].replace(",", "").isdigit():
                rows.append((cells[0], float(cells[1].replace(",", ""))))
    return rows


def main(argv: list[str] | None = None) -> None:
    src, out = (argv or sys.argv[1:])[:2]
    rows = read_table(src)
    colours = [
        "tab:red"
        if s.startswith(("MPE2", "VMAS", "bare"))
        else "tab:grey"
        if s.startswith(("floor", "minimal floor"))
        else "tab:blue"
        for s, _ in rows
    ]
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(rows) + 1.2))
    ax.barh([s for s, _ in rows][::-1], [v for _, v in rows][::-1], color=colours[::-1])
    ax.set_xscale("log")
    ax.set_xlabel("env steps per second (log scale; one run, medians of rounds)")
    ax.set_title("blue: stt_env; grey: the floor kernels; red: references", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
