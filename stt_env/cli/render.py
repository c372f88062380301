"""``stt-env render SCENARIO --out FILE.gif``: one episode of a policy as an animated GIF."""

from __future__ import annotations

from .. import rollout
from ..environment import parallel_env
from ..policy_registry import policy_label, resolve_policy
from ..render import save_episode_gif
from .common import CLIError, check_output, scenario_from_arg, tubes_for

__all__ = ["add", "run"]


def add(sub) -> None:
    """The ``render`` subparser."""
    p = sub.add_parser(
        "render", help="roll out one episode of a policy and save it as an animated GIF"
    )
    p.add_argument("scenario", help="registered scenario name or a scenario JSON file")
    p.add_argument("--policy", default="stt", help="policy name or import path (default stt)")
    p.add_argument("--out", required=True, help="output file (.gif)")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    p.add_argument("--fps", type=int, default=25, help="frames per second of the GIF")
    p.add_argument(
        "--max-frames", type=int, default=125, help="frames drawn (every k-th step; default 125)"
    )
    p.set_defaults(run=run)


def run(args) -> int:
    """Roll out, grab at most ``--max-frames`` frames, write the GIF, print the verdict."""
    if not args.out.lower().endswith(".gif"):
        raise CLIError(f"--out must end in .gif, got {args.out!r}")
    if args.fps < 1 or args.max_frames < 1:
        raise CLIError(f"--fps and --max-frames must be >= 1, got {args.fps} and {args.max_frames}")
    check_output(args.out, "--out")
    scenario = scenario_from_arg(args.scenario)
    policy = resolve_policy(args.policy)()
    env = parallel_env(scenario, render_mode="rgb_array", tubes=tubes_for(scenario))
    # steps 0, stride, 2 stride, ... and the last: at most max_frames frames in all
    stride = max(1, -(-env.max_cycles // max(args.max_frames - 1, 1)))
    frames = []

    def grab(env, step: int) -> None:
        if (step % stride == 0 or step == env.max_cycles) and len(frames) < args.max_frames:
            frames.append(env.render())

    rec = rollout.run_episode(env, policy, scenario, 0, args.seed, callback=grab)
    env.close()
    path = save_episode_gif(frames, args.out, fps=args.fps)
    verdict = "T-RAS satisfied" if rec.tras_success else "T-RAS violated"
    print(
        f"{scenario.name} / {policy_label(args.policy)}, seed {args.seed}: {verdict}"
        + (f" ({rec.error})" if rec.error else "")
        + f"; {len(frames)} frames, wrote {path}"
    )
    return 0
