"""Command-line interface: ``python -m stt_env`` and the ``stt-env`` console script.

Each subcommand is a pair ``_add_<name>(subparsers)`` / ``_run_<name>(args) -> int``.
Errors are printed as one line on stderr with exit code 2, never a traceback; ``--debug``
(or the environment variable ``STT_ENV_DEBUG=1``) prints the traceback first. Output
paths are checked before any work is done.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["main"]


class CLIError(Exception):
    """An error reported to the user as one line."""


def _check_output(path: str, option: str, directory: bool = False, make_parents: bool = True) -> None:
    """``CLIError`` now, before any work, when ``path`` cannot be written as a file (as a
    directory when ``directory``); missing parent directories are fine if ``make_parents``."""
    p = Path(path)
    if directory and p.exists() and not p.is_dir():
        raise CLIError(f"{option} {path!r} exists and is not a directory")
    if not directory and p.is_dir():
        raise CLIError(f"{option} {path!r} is a directory; expected a file name")
    if not directory and p.exists() and not os.access(p, os.W_OK):
        raise CLIError(f"{option} {path!r} exists and is not writable")
    folder = Path(os.path.abspath(p if directory else p.parent))
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CLIError(f"{option} {path!r}: {str(existing)!r} is a file, not a directory")
    if existing != folder and not make_parents:
        raise CLIError(f"{option} {path!r}: directory {str(p.parent)!r} does not exist")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CLIError(f"{option} {path!r}: directory {str(existing)!r} is not writable")


# -- verify ------------------------------------------------------------------------------
def _add_verify(sub) -> None:
    p = sub.add_parser("verify", help="verify a tube set (JSON file, 'paper' or 'shipped') against a scenario")
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument(
        "tubes", nargs="?", default="paper",
        help="tube set JSON file, 'paper' (the paper's printed tubes, default) or 'shipped' (the built-in's JSON)",
    )
    p.add_argument("--radius", type=float, default=None, help="override the agent radius (m)")
    p.set_defaults(run=_run_verify)


def _scenario_from_arg(name: str, **overrides):
    from .scenarios import get_scenario, load_scenario

    if name.endswith(".json") or Path(name).is_file():
        scenario = load_scenario(name)
        return get_scenario(scenario, **overrides)
    return get_scenario(name, **overrides)


def _tubes_from_arg(scenario, spec: str):
    from .paper import paper_tubes
    from .tubes import TubeSet
    from .validate import read_json

    if not spec.strip():
        raise CLIError(f"tubes argument {spec!r} is empty; expected a tube set JSON file, 'paper' or 'shipped'")
    if spec == "paper":
        return paper_tubes(scenario.name)
    if spec == "shipped":
        from .synthesis.reference import shipped_path

        path = shipped_path(scenario.name)
        if not path.is_file():
            raise CLIError(f"no shipped tubes for scenario {scenario.name!r} (looked for {path})")
        spec = path
    data = read_json(spec)
    try:
        return TubeSet.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{spec}: {exc}") from None


def _run_verify(args) -> int:
    from .verification import verify

    overrides = {} if args.radius is None else {"agent_radius": args.radius}
    scenario = _scenario_from_arg(args.scenario, **overrides)
    report = verify(scenario, _tubes_from_arg(scenario, args.tubes))
    print(f"{scenario.name} (r = {scenario.agent_radius} m) with tubes {args.tubes}:")
    print(report.summary())
    return 0 if report.ok else 1


# -- demo --------------------------------------------------------------------------------
def _add_demo(sub) -> None:
    p = sub.add_parser("demo", help="verify omni4's tubes and compare every policy on it (what `make demo` runs)")
    p.add_argument("--episodes", type=int, default=10, help="episodes per policy (default 10)")
    p.add_argument("--num-envs", type=int, default=10,
                   help="episodes run side by side on the vector env (default 10; results do not depend on it)")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=_run_demo)


def _run_demo(args) -> int:
    """Verify omni4's reference tubes, then compare every policy on omni4."""
    from .scenarios import get_scenario
    from .synthesis import reference_tubes
    from .verification import verify

    _check_output(args.out, "--out", directory=True)
    scenario = get_scenario("omni4")
    report = verify(scenario, reference_tubes(scenario))
    print(f"omni4 reference tubes, verified for all t in [0, {scenario.horizon:g}] s: {report.summary().splitlines()[0]}")
    print("(the paper's printed tables: python -m stt_env verify omni4 paper --radius 0)\n")
    return _comparison(scenario, _policy_list(DEMO_POLICIES), args.episodes, 1, 0, args.out,
                       not args.no_figures, None, num_envs=args.num_envs)


# -- synth -------------------------------------------------------------------------------
def _add_synth(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="synthesise tubes; for a built-in name this regenerates its shipped JSON (--all: every built-in)",
    )
    p.add_argument("scenario", nargs="?", help="registered scenario name or a scenario JSON file")
    p.add_argument("--all", action="store_true", help="regenerate the shipped tubes of every built-in scenario")
    p.add_argument("--backend", default="milp", help="milp (default) or z3")
    p.add_argument("--degree", type=int, default=None, help="polynomial degree (default: escalate automatically)")
    p.add_argument("--segments", type=int, default=None, help="time segments (milp; default: escalate)")
    p.add_argument("--objective", default="margin", help="margin (default) or smooth (milp)")
    p.add_argument("--time-limit", type=float, default=None, help="wall-clock limit in seconds")
    p.add_argument("--output", "-o", default=None, help="output JSON (default: the shipped file for a built-in, "
                                                        "else <name>.tubes.json)")
    p.add_argument("--progress", action="store_true",
                   help="print solver progress (milp: per agent its template, lazy rounds and the best margin)")
    p.set_defaults(run=_run_synth)


def _write_whole(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: Ctrl-C or an error
    leaves either the old file or the new one, never half of it."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _run_synth(args) -> int:
    from .scenarios import SCENARIOS
    from .synthesis import synthesize
    from .synthesis.reference import shipped_path

    if args.all == (args.scenario is not None):
        raise CLIError("give either a scenario or --all")
    if args.all and args.output:
        raise CLIError("--output cannot be combined with --all")
    names = sorted(SCENARIOS) if args.all else [args.scenario]
    scenarios = [_scenario_from_arg(name) for name in names]
    outs = [args.output or (shipped_path(sc.name) if name in SCENARIOS else f"{sc.name}.tubes.json")
            for name, sc in zip(names, scenarios)]
    for out in outs:  # fail before the synthesis, not after
        _check_output(str(out), "--output", make_parents=False)
    for scenario, out in zip(scenarios, outs):
        tubes = synthesize(
            scenario, backend=args.backend, degree=args.degree, segments=args.segments,
            time_limit=args.time_limit, objective=args.objective, progress=args.progress,
        )
        _write_whole(str(out), tubes.to_json())
        cert = tubes.certificate
        print(
            f"{scenario.name}: {cert.get('backend', args.backend)} in {cert.get('solve_time', float('nan')):.3f} s, "
            f"margin {cert.get('margin', float('nan')):.4g} m, "
            f"verified {cert.get('verification', {}).get('ok')}, wrote {out}"
        )
    return 0


# -- compare / render / bench (baselines and scoring) -------------------------------------
DEFAULT_POLICIES = "stt,go_to_goal,potential_field,cbf,random"
#: The demo adds the learned baselines (weights are shipped for the built-ins).
DEMO_POLICIES = DEFAULT_POLICIES + ",ppo,ppo_shield_trained"


def _policy_list(text: str) -> list[str]:
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise CLIError(f"--policies needs at least one name, got {text!r}")
    return names


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="score policies side by side on a scenario (table, CSV, JSON, figures)")
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument("--episodes", type=int, default=10, help="episodes per policy (default 10)")
    p.add_argument("--policies", default=DEFAULT_POLICIES,
                   help=f"comma-separated names or import paths pkg.module:Name / file.py:Name (default {DEFAULT_POLICIES})")
    p.add_argument("--workers", type=int, default=1,
                   help="worker processes, or with --backend ray 2 x W Ray tasks (results do not depend on it)")
    p.add_argument("--num-envs", type=int, default=1,
                   help="episodes side by side on the vector env, with --workers 1 or in each Ray task "
                        "(results do not depend on it)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local (default: this process or a process pool) or ray (Ray tasks: a running Ray "
                        "found via RAY_ADDRESS, else a local one with W CPUs; pip install ray)")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode i uses seed + i")
    p.add_argument("--out", default=None, help="output directory (default out/compare/<scenario>)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--obs-tube", action="store_true", help="env option obs_tube=True: tube bounds in observations")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_run_compare)


def _comparison(scenario, policies, episodes, workers, seed, out, figures, progress, num_envs=1,
                backend="local", **env_options) -> int:
    from .compare import compare, markdown_table, write_outputs

    results = compare(policies, scenario, episodes=episodes, seed=seed, workers=workers, progress=progress,
                      record_trajectories=figures, num_envs=num_envs, backend=backend, **env_options)
    print(f"{scenario.name}: {episodes} episodes per policy, seeds {seed}..{seed + episodes - 1}\n")
    print(markdown_table(results))
    errors = {k: next(r.error for r in v.records if r.error) for k, v in results.items() if v.summary["errors"]}
    for label, err in errors.items():
        print(f"\n{label}: {results[label].summary['errors']} episode(s) failed, first error: {err}")
    written = write_outputs(results, scenario, out, figures=figures)
    print(f"\nwrote {len(written)} files to {out}/: " + ", ".join(p.name for p in written))
    return 0


def _run_compare(args) -> int:
    scenario = _scenario_from_arg(args.scenario)
    out = args.out or f"out/compare/{scenario.name}"
    _check_output(out, "--out", directory=True)
    return _comparison(scenario, _policy_list(args.policies), args.episodes, args.workers, args.seed, out,
                       not args.no_figures, False if args.quiet else True, num_envs=args.num_envs,
                       backend=args.backend,
                       **({"obs_tube": True} if args.obs_tube else {}))


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="roll out one episode of a policy and save it as an animated GIF")
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument("--policy", default="stt", help="policy name or import path (default stt)")
    p.add_argument("--out", required=True, help="output file (.gif)")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    p.add_argument("--fps", type=int, default=25, help="frames per second of the GIF")
    p.add_argument("--max-frames", type=int, default=125, help="frames drawn (every k-th step; default 125)")
    p.set_defaults(run=_run_render)


def _run_render(args) -> int:
    from .environment import parallel_env
    from .evaluation import policy_label, resolve_policy, run_episode
    from .render import save_episode_gif

    if not args.out.lower().endswith(".gif"):
        raise CLIError(f"--out must end in .gif, got {args.out!r}")
    if args.fps < 1 or args.max_frames < 1:
        raise CLIError(f"--fps and --max-frames must be >= 1, got {args.fps} and {args.max_frames}")
    _check_output(args.out, "--out")
    scenario = _scenario_from_arg(args.scenario)
    policy = resolve_policy(args.policy)()
    env = parallel_env(scenario, render_mode="rgb_array")
    # steps 0, stride, 2 stride, ... and the last: at most max_frames frames in all
    stride = max(1, -(-env.max_cycles // max(args.max_frames - 1, 1)))
    frames = []

    def grab(env, step: int) -> None:
        if (step % stride == 0 or step == env.max_cycles) and len(frames) < args.max_frames:
            frames.append(env.render())

    rec = run_episode(env, policy, scenario, 0, args.seed, callback=grab)
    env.close()
    path = save_episode_gif(frames, args.out, fps=args.fps)
    verdict = "T-RAS satisfied" if rec.tras_success else "T-RAS violated"
    print(f"{scenario.name} / {policy_label(args.policy)}, seed {args.seed}: {verdict}"
          + (f" ({rec.error})" if rec.error else "") + f"; {len(frames)} frames, wrote {path}")
    return 0


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="time env steps per policy (built-in), or run the benchmarks/ scripts")
    p.add_argument("scenario", nargs="?", default="omni4", help="scenario for the built-in timing (default omni4)")
    p.add_argument("--policies", default=DEFAULT_POLICIES, help="comma-separated policies to time")
    p.add_argument("--episodes", type=int, default=1, help="episodes per policy (default 1)")
    p.add_argument("--scripts", action="store_true", help="run every benchmarks/*.py instead (long)")
    p.set_defaults(run=_run_bench)


def _run_bench(args) -> int:
    import subprocess
    import time
    from pathlib import Path

    if args.scripts:
        scripts = sorted(Path("benchmarks").glob("*.py"))
        if not scripts:
            raise CLIError("no benchmarks/*.py here; run from the repository root")
        status = 0
        for script in scripts:
            print(f"== {script} ==", flush=True)
            status = max(status, subprocess.call([sys.executable, str(script)]))
        return status
    from .evaluation import evaluate, resolve_policy

    scenario = _scenario_from_arg(args.scenario)
    names = _policy_list(args.policies)
    if args.episodes < 1:
        raise CLIError(f"--episodes must be >= 1, got {args.episodes}")
    for name in names:
        resolve_policy(name)  # a bad name fails before the table starts
    print(f"{scenario.name}: {args.episodes} episode(s) of {scenario.max_cycles} steps, {len(scenario.agents)} agents\n")
    print("| policy | wall time (s) | env steps/s | T-RAS success |")
    print("|---|---:|---:|---:|")
    for name in names:
        t0 = time.perf_counter()
        res = evaluate(name, scenario, episodes=args.episodes)
        wall = time.perf_counter() - t0
        steps = sum(r.steps for r in res.records)
        print(f"| {name} | {wall:.2f} | {steps / wall:,.0f} | {res.summary['tras_success_rate']:.0%} |", flush=True)
    return 0


def _add_benchmark(sub) -> None:
    from .leaderboard import add_cli  # the suite leaderboard (stt_env/leaderboard.py)

    add_cli(sub)


# -- entry point -------------------------------------------------------------------------
_SUBCOMMANDS: Sequence[Callable] = (
    _add_demo, _add_verify, _add_synth, _add_compare, _add_render, _add_bench, _add_benchmark,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="stt-env",
        description="Spatiotemporal-tube control: verify and synthesise tubes, score policies against the "
        "STT controller on multi-agent reach-avoid-stay tasks.",
    )
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an error before its one-line message (or set STT_ENV_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in _SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        print("stt-env: interrupted", file=sys.stderr)
        return 130
    except (CLIError, ValueError, KeyError, OSError, TimeoutError) as exc:
        if args.debug or os.environ.get("STT_ENV_DEBUG", "").strip() not in ("", "0"):
            traceback.print_exc()
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"stt-env {args.command}: error: {msg}", file=sys.stderr)
        return 2
