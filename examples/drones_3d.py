"""Four drones fly over a wall (the paper's drone4 task) with the STT controller; 3-D figure to PNG.

    .venv/bin/python examples/drones_3d.py [--out out/drones_3d.png] [--seed 0] [--compare 0]

The drones are double integrators driven by accelerations; their start and target boxes
lie on opposite sides of the unsafe wall [1, 2] x [0, 3] x [0, 3], so every tube has to
climb over it. ``--compare N`` also scores the CBF-QP filter and the potential field on
N episodes: both are purely reactive and stall in front of the wall.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import stt_env
from stt_env import plot
from stt_env.compare import markdown_table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/drones_3d.png", help="PNG file to write")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--compare", type=int, default=0, help="episodes of a comparison with two baselines"
    )
    args = parser.parse_args(argv)

    scenario = stt_env.get_scenario("drone4")
    result = stt_env.evaluate("stt", scenario, episodes=1, seed=args.seed, record_trajectories=True)
    rec = result.records[0]
    top = np.nanmax(rec.trajectory[:, :, 2])
    print(
        f"drone4 / stt, seed {rec.seed}: T-RAS {'satisfied' if rec.tras_success else 'violated'}, "
        f"highest altitude {top:.2f} m over a 3 m wall, reach times {rec.reach_time}"
    )

    times = np.arange(rec.trajectory.shape[0]) * scenario.dt
    paths = {a: rec.trajectory[:, j] for j, a in enumerate(scenario.agent_names)}
    fig = plot.plot_spatial(
        scenario,
        stt_env.reference_tubes(scenario),
        paths,
        times,
        title="drone4: STT controller over the wall",
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    print(f"wrote {plot.save(fig, args.out)}")

    if args.compare:
        results = {
            name: stt_env.evaluate(name, scenario, episodes=args.compare, seed=args.seed)
            for name in ("stt", "cbf", "potential_field")
        }
        print("\n" + markdown_table(results))


if __name__ == "__main__":
    main()
