"""``stt-env benchmark --suite NAME``: every policy on every entry of a suite, the leaderboard."""

from __future__ import annotations

import os
from pathlib import Path

from .. import leaderboard
from ..policy_registry import resolve_policy
from ..ray_backend import import_ray
from ..suites import get_suite
from .common import add_execution_options

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``benchmark`` subparser."""
    p = sub.add_parser(
        "benchmark",
        help="run every policy on every scenario of a suite: leaderboard CSV/JSON/figure",
    )
    p.add_argument("--suite", default="standard-v0", help="suite name (default standard-v0)")
    p.add_argument(
        "--policies",
        default=leaderboard.DEFAULT_POLICIES,
        help=f"comma-separated names or import paths (default {leaderboard.DEFAULT_POLICIES})",
    )
    p.add_argument(
        "--episodes", type=int, default=20, help="episodes per policy and entry (default 20)"
    )
    add_execution_options(p, workers=2)
    p.add_argument(
        "--scenarios", default=None, help="comma-separated entries to run (default: all)"
    )
    p.add_argument("--out", default=None, help="output directory (default out/benchmark/<suite>)")
    p.add_argument("--no-figure", action="store_true", help="skip heatmap.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _writable_dir(path: Path) -> None:
    """``ValueError`` unless ``path`` is (or can be made) a directory we can write into."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".stt_env_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"--out {str(path)!r} is not writable ({exc.strerror or exc})") from None


def run(args) -> int:
    """Validate everything, run, print the tables, write the files."""
    if args.episodes < 1 or args.workers < 1:
        raise ValueError(
            f"--episodes and --workers must be >= 1, got {args.episodes} and {args.workers}"
        )
    suite = get_suite(args.suite)
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()] if args.scenarios else None
    suite.select(names)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    if not policies:
        raise ValueError(f"--policies needs at least one name, got {args.policies!r}")
    for p in policies:
        resolve_policy(p)
    out = Path(args.out or f"out/benchmark/{suite.name}")
    _writable_dir(out)
    if args.backend == "ray":
        import_ray()  # the install hint before the tubes are checked
    board = leaderboard.run_benchmark(
        suite,
        policies,
        args.episodes,
        args.workers,
        names,
        progress=not args.quiet,
        backend=args.backend,
    )
    where = "Ray tasks" if args.backend == "ray" else f"worker(s) on {os.cpu_count()} cores"
    print(
        f"{suite.name}: {len(board.entries)} entries x {len(policies)} policies, "
        f"{args.episodes} episodes "
        f"each, {args.workers} {where}, {board.wall_time:.0f} s\n"
    )
    print(board.markdown())
    written = leaderboard.write_leaderboard(board, out, figure=not args.no_figure)
    print(f"\nwrote {len(written)} files to {out}/: " + ", ".join(p.name for p in written))
    return 0
