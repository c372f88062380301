"""Record a video of the Gymnasium vector view: env 0's frames as a GIF (or MP4 with ffmpeg).

    python examples/record_video.py [--out episode.gif] [--frames 100] [--stride 5]

``gymnasium.make_vec("stt_env/omni4-v0", num_envs=B, render_mode="rgb_array")`` renders every
row (the M rows of an env share its frame); Gymnasium's ``RecordVideo`` wrapper of
``gymnasium.wrappers.vector`` records them when moviepy is installed. This script needs only
Pillow (through matplotlib): it collects env 0's frames itself.
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import stt_env  # noqa: F401  (registers the stt_env/... ids)
from stt_env.render import save_episode_gif


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--out", default="episode.gif", help="output file (.gif, or .mp4 where ffmpeg exists)"
    )
    p.add_argument("--frames", type=int, default=100, help="frames to record")
    p.add_argument("--stride", type=int, default=5, help="control steps per frame")
    args = p.parse_args(argv)
    envs = gymnasium.make_vec("stt_env/omni4-v0", num_envs=2, render_mode="rgb_array")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    frames = [envs.render()[0]]
    while len(frames) < args.frames:
        for _ in range(args.stride):
            envs.step(rng.uniform(-1.0, 1.0, size=envs.action_space.shape).astype(np.float32))
        frames.append(envs.render()[0])
    path = save_episode_gif(frames, args.out, fps=25.0 / args.stride)
    print(f"wrote {path}: {len(frames)} frames of {frames[0].shape[1]} x {frames[0].shape[0]} px")
    envs.close()


if __name__ == "__main__":
    main()
