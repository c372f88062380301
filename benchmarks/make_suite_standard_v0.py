"""Build the scenario files of the frozen suite ``standard-v0`` (provenance only).

The JSON files in ``stt_env/data/suites/standard-v0/`` are the suite's definition; this
script is how they were made. Re-running it must reproduce them byte for byte; changing
it (or them) means a new suite version (``standard-v1``), never an edit of v0.

    python benchmarks/make_suite_standard_v0.py [--out DIR]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, save_scenario
from stt_env.suites import write_manifest

DT, MIN_WIDTH = 0.02, 0.1
OMNI_W, DRONE_W = 0.2, 0.5  # 10 % of the action bound: |v_i| <= 2 m/s, |u_i| <= 5 m/s^2


def box(cx, cy, half=0.2):
    return Box((cx - half, cy - half), (cx + half, cy + half))


def omni(name, arena, horizon, tasks, obstacles=(), r=0.1, w=OMNI_W):
    agents = tuple(AgentSpec(n, box(*s), box(*g)) for n, s, g in tasks)
    return Scenario(
        name=name,
        dynamics="omni",
        arena=Box((0.0, 0.0), arena),
        horizon=horizon,
        dt=DT,
        agents=agents,
        obstacles=tuple(obstacles),
        agent_radius=r,
        min_width=MIN_WIDTH,
        disturbance=w,
    )


def circle(n, centre, radius, phase=0.0):
    pts = []
    for k in range(n):
        a = phase + 2 * math.pi * k / n
        pts.append(
            (round(centre[0] + radius * math.cos(a), 3), round(centre[1] + radius * math.sin(a), 3))
        )
    return pts


def swap(name, n, side, radius, horizon, w=OMNI_W, obstacles=()):
    pts = circle(n, (side / 2, side / 2), radius, phase=0.1)
    tasks = [(f"a{k}", pts[k], pts[(k + n // 2) % n]) for k in range(n)]
    return omni(name, (side, side), horizon, tasks, obstacles, w=w)


def scenarios() -> list[Scenario]:
    out = []
    # L1 -- deadline: omni4's tasks (scaled to a 6 m arena) in 7 s instead of 10
    out.append(
        omni(
            "std0_rush4",
            (6.0, 6.0),
            7.0,
            [
                ("R1", (5.6, 0.4), (0.4, 0.4)),
                ("R2", (0.4, 3.2), (5.6, 0.4)),
                ("R3", (5.6, 5.6), (0.4, 3.2)),
                ("R4", (0.4, 0.4), (5.6, 5.6)),
            ],
            [Obstacle(Box((1.4, 1.2), (3.2, 2.4)))],
        )
    )
    # L1 -- stay: six robots park in a tight row of bays and must stay there 3 s after t_c
    bays = [(1.0 + 0.65 * k, 5.3) for k in range(6)]
    starts = [(0.5, 0.5), (1.7, 0.5), (2.9, 0.5), (4.1, 0.5), (5.3, 0.5), (5.3, 1.7)]
    order = [5, 3, 1, 4, 0, 2]
    out.append(
        omni(
            "std0_dock6",
            (6.0, 6.0),
            10.0,
            [(f"a{k}", starts[k], bays[order[k]]) for k in range(6)],
            [Obstacle(Box((2.2, 2.6), (3.8, 3.4)))],
        )
    )
    # L1 -- larger radius: four 0.3 m robots cross around a central pillar
    wide = [
        ("W1", (0.6, 0.6), (5.4, 5.4)),
        ("W2", (5.4, 5.4), (0.6, 0.6)),
        ("W3", (0.6, 5.4), (5.4, 0.6)),
        ("W4", (5.4, 0.6), (0.6, 5.4)),
    ]
    sc = Scenario(
        name="std0_wide4",
        dynamics="omni",
        arena=Box((0.0, 0.0), (6.0, 6.0)),
        horizon=12.0,
        dt=DT,
        agents=tuple(AgentSpec(n, box(*s, half=0.25), box(*g, half=0.25)) for n, s, g in wide),
        obstacles=(Obstacle(Box((2.5, 2.5), (3.5, 3.5))),),
        agent_radius=0.3,
        min_width=MIN_WIDTH,
        disturbance=OMNI_W,
    )
    out.append(sc)
    # L2 -- antipodal swap of 6 on a circle: every path crosses the centre
    out.append(swap("std0_swap6", 6, 6.0, 2.4, 10.0))
    # L2 -- crossing of 8: two lanes each way, horizontally and vertically, through one square
    lanes = (3.4, 4.6)
    cross = []
    for k, y in enumerate(lanes):
        cross.append((f"E{k}", (0.5, y), (7.5, y)))
        cross.append((f"W{k}", (7.5, 8.0 - y), (0.5, 8.0 - y)))
    for k, x in enumerate(lanes):
        cross.append((f"N{k}", (x, 0.5), (x, 7.5)))
        cross.append((f"S{k}", (8.0 - x, 7.5), (8.0 - x, 0.5)))
    out.append(omni("std0_cross8", (8.0, 8.0), 12.0, cross))
    # L2 -- one narrow gate (0.5 m: one tube at a time) in a wall, two robots each way
    gate = [Obstacle(Box((2.8, 0.0), (3.2, 1.75))), Obstacle(Box((2.8, 2.25), (3.2, 4.0)))]
    out.append(
        omni(
            "std0_gate4",
            (6.0, 4.0),
            12.0,
            [
                ("L1", (0.5, 0.6), (5.5, 3.4)),
                ("L2", (0.5, 3.4), (5.5, 0.6)),
                ("R1", (5.5, 1.6), (0.5, 2.4)),
                ("R2", (5.5, 2.4), (0.5, 1.6)),
            ],
            gate,
        )
    )
    # L2 -- two boxes sweep across the lanes of six robots driving north
    sweep = [(f"a{k}", (0.6 + 0.96 * k, 0.5), (0.6 + 0.96 * k, 5.5)) for k in range(6)]
    out.append(
        omni(
            "std0_sweep6",
            (6.0, 6.0),
            8.0,
            sweep,
            [
                Obstacle(Box((0.0, 1.6), (1.0, 2.4)), velocity=(0.6, 0.0)),
                Obstacle(Box((5.0, 2.8), (6.0, 3.6)), velocity=(-0.6, 0.0)),
                Obstacle(Box((0.0, 4.0), (1.0, 4.6)), velocity=(0.6, 0.0)),
            ],
        )
    )
    # L2 -- a barrier switches on across the middle in [3.5, 6.5] s: cross before or after
    lanes6 = [0.6, 1.6, 2.6, 3.4, 4.4, 5.4]
    blink = [
        (f"a{k}", (0.5, y), (5.5, y)) if k % 2 == 0 else (f"a{k}", (5.5, y), (0.5, y))
        for k, y in enumerate(lanes6)
    ]
    out.append(
        omni(
            "std0_blink6",
            (6.0, 6.0),
            12.0,
            blink,
            [
                Obstacle(Box((2.6, 0.2), (3.4, 5.8)), active=(3.5, 6.5)),
                Obstacle(Box((1.2, 2.8), (1.8, 3.2)), active=(0.0, 9.0)),
            ],
        )
    )
    # L3 -- antipodal swap of 12
    out.append(swap("std0_swap12", 12, 8.0, 3.4, 14.0))
    # L3 -- two gates, eight robots, tight deadline
    gates = [
        Obstacle(Box((2.8, 0.0), (3.2, 1.25))),
        Obstacle(Box((2.8, 1.75), (3.2, 4.25))),
        Obstacle(Box((2.8, 4.75), (3.2, 6.0))),
    ]
    g8 = []
    for k, (yl, yr) in enumerate(zip((0.5, 1.7, 4.3, 5.5), (1.1, 2.4, 3.6, 4.9))):
        g8.append((f"L{k}", (0.5, yl), (5.5, 6.0 - yl)))
        g8.append((f"R{k}", (5.5, yr), (0.5, 6.0 - yr)))
    out.append(omni("std0_gates8", (6.0, 6.0), 12.0, g8, gates))
    # L3 -- ten robots crossing while a box sweeps the crossing
    c10 = []
    for k, y in enumerate((2.6, 4.0, 5.4)):
        c10.append((f"E{k}", (0.5, y), (7.5, y)))
    for k, y in enumerate((3.3, 4.7)):
        c10.append((f"W{k}", (7.5, y), (0.5, y)))
    for k, x in enumerate((2.6, 4.0, 5.4)):
        c10.append((f"N{k}", (x, 0.5), (x, 7.5)))
    for k, x in enumerate((3.3, 4.7)):
        c10.append((f"S{k}", (x, 7.5), (x, 0.5)))
    out.append(
        omni(
            "std0_cross10_sweep",
            (8.0, 8.0),
            14.0,
            c10,
            [Obstacle(Box((0.0, 1.2), (0.7, 1.9)), velocity=(0.5, 0.5))],
        )
    )
    # L3 -- eight drones swap sides over two walls
    d8 = []
    ys = (0.5, 1.5, 2.5, 3.5)
    for k, y in enumerate(ys):
        d8.append(
            (
                f"D{k}",
                ((0.3, y - 0.15, 0.1), (0.6, y + 0.15, 0.4)),
                ((4.4, ys[3 - k] - 0.15, 0.1), (4.7, ys[3 - k] + 0.15, 0.4)),
            )
        )
        d8.append(
            (
                f"E{k}",
                ((4.4, y - 0.15, 0.1), (4.7, y + 0.15, 0.4)),
                ((0.3, y - 0.15, 0.1), (0.6, y + 0.15, 0.4)),
            )
        )
    out.append(
        Scenario(
            name="std0_drone8",
            dynamics="drone",
            arena=Box((0.0, 0.0, 0.0), (5.0, 4.0, 6.0)),
            horizon=20.0,
            dt=DT,
            agents=tuple(AgentSpec(n, Box(*s), Box(*g)) for n, s, g in d8),
            obstacles=(
                Obstacle(Box((1.5, 0.0, 0.0), (1.9, 4.0, 2.0))),
                Obstacle(Box((3.1, 0.0, 0.0), (3.5, 4.0, 2.0))),
            ),
            agent_radius=0.1,
            min_width=MIN_WIDTH,
            disturbance=DRONE_W,
        )
    )
    return out


#: (entry, scenario, level, env options, what it tests); entry k has episode seeds 1000 + 100 k + i.
ENTRIES = (
    (
        "rush4",
        "std0_rush4",
        1,
        {"disturbance": "random"},
        "deadline: omni4's four crossing tasks in a 6 m arena in 7 s (tubes need degree 7); a "
        "detour or a yield costs the deadline",
    ),
    (
        "dock6",
        "std0_dock6",
        1,
        {"disturbance": "sinusoidal", "stay_time": 3.0},
        "stay: six robots park in a row of bays 0.25 m apart and must stay inside 3 s after t_c "
        "while their neighbours do the same",
    ),
    (
        "wide4",
        "std0_wide4",
        1,
        {"disturbance": "sinusoidal"},
        "large radius: four 0.3 m robots cross diagonally around a 1 m pillar; there is room for "
        "only one at a time beside it",
    ),
    (
        "swap6",
        "std0_swap6",
        2,
        {"disturbance": "random"},
        "swap: six robots on a circle swap with their antipodes; every path crosses the centre",
    ),
    ("swap6_nominal", "std0_swap6", 2, {"disturbance": "none"}, "swap6 without disturbance"),
    (
        "cross8",
        "std0_cross8",
        2,
        {"disturbance": "random"},
        "crossing: two lanes each way, east-west and north-south, through one central square",
    ),
    (
        "gate4",
        "std0_gate4",
        2,
        {"disturbance": "random"},
        "narrow gate: a wall with one 0.5 m gate (one tube at a time), two robots each way; only "
        "timing gets everyone through",
    ),
    (
        "sweep6",
        "std0_sweep6",
        2,
        {"disturbance": "random"},
        "moving obstacles: three boxes sweep across the lanes of six robots driving north, 8 s "
        "deadline",
    ),
    (
        "blink6",
        "std0_blink6",
        2,
        {"disturbance": "random"},
        "time windows: a barrier across the middle is unsafe in [3.5, 6.5] s (and a small box "
        "until 9 s); cross before or after",
    ),
    (
        "swap12",
        "std0_swap12",
        3,
        {"disturbance": "random"},
        "swap of twelve robots on a circle through the centre",
    ),
    (
        "gates8",
        "std0_gates8",
        3,
        {"disturbance": "random"},
        "two 0.5 m gates, eight robots (four each way) that must change sides of the arena",
    ),
    (
        "cross10_sweep",
        "std0_cross10_sweep",
        3,
        {"disturbance": "sinusoidal"},
        "ten robots crossing in both axes while a box sweeps diagonally through the crossing",
    ),
    (
        "drone8",
        "std0_drone8",
        3,
        {"disturbance": "random"},
        "eight drones swap sides over two 2 m walls (disturbance 0.5 = 10 % of 5 m/s^2)",
    ),
    ("drone8_nominal", "std0_drone8", 3, {"disturbance": "none"}, "drone8 without disturbance"),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        default=str(Path(__file__).resolve().parents[1] / "stt_env/data/suites/standard-v0"),
    )
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    by_name = {}
    for sc in scenarios():
        save_scenario(sc, out / f"{sc.name}.json")
        by_name[sc.name] = sc
        print(sc.name, len(sc.agents), "agents")
    entries = [
        (name, level, by_name[scenario], env, 1000 + 100 * k, tests)
        for k, (name, scenario, level, env, tests) in enumerate(ENTRIES)
    ]
    write_manifest(
        out,
        "standard-v0",
        "12 T-RAS tasks in three levels plus 2 nominal variants; disturbance 10 % "
        "of the action bound (omni 0.2 m/s, drones 0.5 m/s^2)",
        entries,
    )


if __name__ == "__main__":
    main()
