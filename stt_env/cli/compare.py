"""``stt-env compare SCENARIO``: score policies side by side (table, CSV, JSON, figures)."""

from __future__ import annotations

from .. import compare as comparison
from .common import (
    DEFAULT_POLICIES,
    add_execution_options,
    check_output,
    policy_list,
    scenario_from_arg,
    tubes_for,
)

__all__ = ["add", "run", "run_comparison"]


def add(sub) -> None:
    """The ``compare`` subparser."""
    p = sub.add_parser(
        "compare", help="score policies side by side on a scenario (table, CSV, JSON, figures)"
    )
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument("--episodes", type=int, default=10, help="episodes per policy (default 10)")
    p.add_argument(
        "--policies",
        default=DEFAULT_POLICIES,
        help=f"comma-separated names or import paths pkg.module:Name / file.py:Name "
        f"(default {DEFAULT_POLICIES})",
    )
    add_execution_options(p, workers=1)
    p.add_argument(
        "--num-envs",
        type=int,
        default=1,
        help="episodes side by side on the vector env, with --workers 1 or in each Ray task "
        "(results do not depend on it)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode i uses seed + i")
    p.add_argument("--out", default=None, help="output directory (default out/compare/<scenario>)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--obs-tube",
        action="store_true",
        help="env option obs_tube=True: tube bounds in observations",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run_comparison(
    scenario,
    policies,
    episodes,
    workers,
    seed,
    out,
    figures,
    progress,
    num_envs=1,
    backend="local",
    **env_options,
) -> int:
    """Compare ``policies`` on ``scenario``, print the table and the first errors, write ``out``."""
    tubes = tubes_for(scenario)
    results = comparison.compare(
        policies,
        scenario,
        episodes=episodes,
        seed=seed,
        workers=workers,
        progress=progress,
        record_trajectories=figures,
        num_envs=num_envs,
        backend=backend,
        tubes=tubes,
        **env_options,
    )
    print(f"{scenario.name}: {episodes} episodes per policy, seeds {seed}..{seed + episodes - 1}\n")
    print(comparison.markdown_table(results))
    errors = {
        k: next(r.error for r in v.records if r.error)
        for k, v in results.items()
        if v.summary["errors"]
    }
    for label, err in errors.items():
        print(
            f"\n{label}: {results[label].summary['errors']} episode(s) failed, first error: {err}"
        )
    written = comparison.write_outputs(results, scenario, out, figures=figures, tubes=tubes)
    print(f"\nwrote {len(written)} files to {out}/: " + ", ".join(p.name for p in written))
    return 0


def run(args) -> int:
    """``compare``: check the output directory, then compare."""
    scenario = scenario_from_arg(args.scenario)
    out = args.out or f"out/compare/{scenario.name}"
    check_output(out, "--out", directory=True)
    return run_comparison(
        scenario,
        policy_list(args.policies),
        args.episodes,
        args.workers,
        args.seed,
        out,
        not args.no_figures,
        False if args.quiet else True,
        num_envs=args.num_envs,
        backend=args.backend,
        **({"obs_tube": True} if args.obs_tube else {}),
    )
