"""Run the three RL recipes as docs/rl.md shows them and store what each prints.

    PYTHONPATH=$PWD .venv-rl/bin/python benchmarks/rl_outputs.py [--only rl_sb3 ...]

Each recipe runs in its own process (``python examples/<recipe>.py``, the page's arguments);
its stdout goes to ``benchmarks/results/rl/<name>.txt`` under a header of ``#`` lines: the
command, the Python and the library versions. ``docs/gen_tables.py`` copies these files into
docs/rl.md's sample-output blocks and ``--check`` fails when the page and the files disagree.
Run it with the RL venv's Python (``make test-rl`` builds ``.venv-rl``); stderr (library
warnings) is shown, not stored.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "rl"

SB3 = ("stable-baselines3", "supersuit", "torch", "gymnasium", "pettingzoo", "numpy")

#: Output name -> (arguments after ``python``, the distributions whose versions head the file).
RECIPES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "rl_sb3": (("examples/rl_sb3.py",), SB3),
    "rl_torchrl": (
        ("examples/rl_torchrl.py",),
        ("torchrl", "tensordict", "torch", "pettingzoo", "numpy"),
    ),
    "rl_rllib": (("examples/rl_rllib.py",), ("ray", "torch", "gymnasium", "pettingzoo", "numpy")),
}


def versions(dists) -> str:
    """``name==version`` for each distribution (``name missing`` if not installed)."""
    out = []
    for d in dists:
        try:
            out.append(f"{d}=={metadata.version(d)}")
        except metadata.PackageNotFoundError:
            out.append(f"{d} missing")
    return ", ".join(out)


def run(recipe: str) -> str:
    """The recipe's stdout under its header; ``RuntimeError`` naming the recipe if it fails."""
    args, dists = RECIPES[recipe]
    cmd = [sys.executable, *args]
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", RAY_USAGE_STATS_ENABLED="0")
    env["TORCHRL_CONSOLE_STREAM"] = "stderr"  # its log lines carry a clock time
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    sys.stderr.write(proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"{recipe}: exit status {proc.returncode}, expected 0 (stderr above)")
    header = [
        f"# PYTHONPATH=$PWD .venv-rl/bin/python {' '.join(args)}",
        f"# python {platform.python_version()}, {versions(dists)}",
    ]
    return "\n".join(header) + "\n" + proc.stdout.rstrip("\n") + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(RECIPES), default=list(RECIPES))
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    for recipe in args.only:
        text = run(recipe)
        (OUT / f"{recipe}.txt").write_text(text, encoding="utf-8")
        print(f"wrote {(OUT / f'{recipe}.txt').relative_to(ROOT)}")
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
