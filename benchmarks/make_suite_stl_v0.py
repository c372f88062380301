"""Build the scenario files of the frozen suite ``stl-v0`` (provenance only).

Multi-agent versions of stlpy's seven benchmark tasks (reach-avoid, either-or, narrow
passage, multi-target, random multi-target, key-door, stepping stones) plus a drone
sequence and an eight-robot patrol, as STL specs (:mod:`stt_env.stl`). The JSON files in
``stt_env/data/suites/stl-v0/`` are the suite's definition; re-running this script must
reproduce them byte for byte; a change means ``stl-v1``.

    python benchmarks/make_suite_stl_v0.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stt_env import stl
from stt_env.geometry import Box
from stt_env.scenarios import AgentSpec, Obstacle, Scenario, save_scenario
from stt_env.suites import write_manifest

DT, MIN_WIDTH = 0.02, 0.1
OMNI_W, DRONE_W = 0.2, 0.5  # 10 % of the action bound, as standard-v0


def sq(cx, cy, half=0.25):
    return Box((cx - half, cy - half), (cx + half, cy + half))


def rect(x0, y0, x1, y1):
    return Box((x0, y0), (x1, y1))


def reach(box, a, b, stay=0.0):
    return stl.Reach(box if isinstance(box, tuple) else (box,), (a, b), stay)


def omni(name, arena, horizon, agents, obstacles=(), r=0.1):
    return Scenario(
        name=name,
        dynamics="omni",
        arena=Box((0.0, 0.0), arena),
        horizon=horizon,
        dt=DT,
        agents=tuple(agents),
        obstacles=tuple(Obstacle(b) for b in obstacles),
        agent_radius=r,
        min_width=MIN_WIDTH,
        disturbance=OMNI_W,
    )


def reach_avoid4() -> Scenario:
    """Four robots cross diagonally around a pillar, arrive by [6, 8.5] s and stay 1.5 s; each
    keeps off a puddle on its way during [0, 6] s."""
    corners = [(0.5, 0.5), (5.5, 0.5), (5.5, 5.5), (0.5, 5.5)]
    puddles = [
        rect(3.6, 1.0, 4.6, 2.0),
        rect(4.0, 3.6, 5.0, 4.6),
        rect(1.4, 4.0, 2.4, 5.0),
        rect(1.0, 1.4, 2.0, 2.4),
    ]
    agents = []
    for k in range(4):
        goal = sq(*corners[(k + 2) % 4])
        agents.append(
            AgentSpec(
                f"A{k}",
                sq(*corners[k]),
                goal,
                (reach(goal, 6.0, 8.5, 1.5), stl.Avoid(puddles[k], (0.0, 6.0))),
            )
        )
    return omni("stl0_reach_avoid4", (6.0, 6.0), 10.0, agents, [rect(2.5, 2.5, 3.5, 3.5)])


def either_or3() -> Scenario:
    """Three robots cross left to right; each visits one of two waystations (north, south of a
    pillar) within [3, 7] s and stays there 1 s."""
    north, south = rect(2.4, 4.3, 3.6, 5.5), rect(2.4, 0.5, 3.6, 1.7)
    ys = (1.2, 3.0, 4.8)
    agents = [
        AgentSpec(
            f"E{k}",
            sq(0.5, y),
            sq(5.5, ys[2 - k]),
            (stl.Either((reach(north, 3.0, 7.0, 1.0), reach(south, 3.0, 7.0, 1.0))),),
        )
        for k, y in enumerate(ys)
    ]
    return omni("stl0_either_or3", (6.0, 6.0), 12.0, agents, [rect(2.4, 2.2, 3.6, 3.8)])


def narrow4() -> Scenario:
    """A wall with one 1 m passage and two pillars; two robots each way must reach one of two
    goal rooms on the other side within [5, 11] s, then park."""
    wall = [
        rect(2.8, 0.0, 3.2, 2.5),
        rect(2.8, 3.5, 3.2, 6.0),
        rect(1.2, 1.0, 1.8, 1.6),
        rect(4.2, 4.4, 4.8, 5.0),
    ]
    east = (rect(4.4, 4.2, 5.6, 5.6), rect(4.4, 0.4, 5.6, 1.8))
    west = (rect(0.4, 4.2, 1.6, 5.6), rect(0.4, 0.4, 1.6, 1.8))
    agents = [
        AgentSpec("L0", sq(0.5, 2.4), sq(5.5, 3.4), (reach(east, 5.0, 11.0),)),
        AgentSpec("L1", sq(0.5, 4.0), sq(5.5, 2.4), (reach(east, 5.0, 11.0),)),
        AgentSpec("R0", sq(5.5, 2.0), sq(0.5, 3.6), (reach(west, 5.0, 11.0),)),
        AgentSpec("R1", sq(5.5, 3.6), sq(0.5, 2.4), (reach(west, 5.0, 11.0),)),
    ]
    return omni("stl0_narrow4", (6.0, 6.0), 16.0, agents, wall)


def _multi(name, arena, horizon, homes, kinds, obstacles, window) -> Scenario:
    agents = []
    for k, (s, g) in enumerate(homes):
        spec = tuple(stl.Either(tuple(reach(b, *window) for b in boxes)) for boxes in kinds)
        agents.append(AgentSpec(f"M{k}", sq(*s), sq(*g), spec))
    return omni(name, arena, horizon, agents, obstacles)


def multi_target3() -> Scenario:
    """Three robots each visit one target of each of three types (two targets per type)."""
    kinds = [
        (sq(1.5, 5.0, 0.4), sq(4.5, 1.0, 0.4)),
        (sq(4.8, 4.8, 0.4), sq(1.2, 1.2, 0.4)),
        (sq(3.0, 5.2, 0.4), sq(3.0, 0.8, 0.4)),
    ]
    homes = [((0.5, 3.0), (0.6, 4.2)), ((5.5, 3.0), (5.4, 1.8)), ((2.0, 3.0), (4.0, 3.0))]
    return _multi(
        "stl0_multi_target3",
        (6.0, 6.0),
        16.0,
        homes,
        kinds,
        [rect(2.6, 2.6, 3.4, 3.4)],
        (0.5, 15.0),
    )


def random_multi_target4(seed: int = 0) -> Scenario:
    """Four robots, three target types of two boxes each and three pillars, drawn from a
    seeded generator on a 6 m grid of 1 m cells (one thing per cell)."""
    rng = np.random.default_rng(seed)
    cells = rng.permutation(36)
    xy = [(float(c % 6) + 0.5, float(c // 6) + 0.5) for c in cells]
    homes = [(xy[2 * k], xy[2 * k + 1]) for k in range(4)]
    kinds = [tuple(sq(*xy[8 + 2 * t + i], 0.35) for i in range(2)) for t in range(3)]
    pillars = [sq(*xy[14 + i], 0.3) for i in range(3)]
    return _multi("stl0_random_multi_target4", (6.0, 6.0), 20.0, homes, kinds, pillars, (0.5, 19.0))


def key_door2() -> Scenario:
    """Two rooms at the top, each behind a door in its wall right above its robot; a robot may
    pass its door only after fetching its key from the bottom middle, and must be home in its
    room within [9, 13] s and at t_c."""
    walls = [
        rect(0.0, 3.4, 0.8, 3.6),
        rect(1.6, 3.4, 2.6, 3.6),
        rect(2.4, 3.6, 2.6, 6.0),
        rect(3.4, 3.4, 4.4, 3.6),
        rect(5.2, 3.4, 6.0, 3.6),
        rect(3.4, 3.6, 3.6, 6.0),
    ]
    doors = (rect(0.8, 3.3, 1.6, 3.7), rect(4.4, 3.3, 5.2, 3.7))
    keys = (rect(2.0, 0.3, 2.8, 1.1), rect(3.2, 0.3, 4.0, 1.1))
    agents = [
        AgentSpec(
            "K0",
            sq(1.0, 2.2),
            sq(1.2, 5.2),
            (stl.AvoidUntil(doors[0], keys[0]), reach(rect(0.3, 4.2, 2.1, 5.7), 9.0, 13.0)),
        ),
        AgentSpec(
            "K1",
            sq(5.0, 2.2),
            sq(4.8, 5.2),
            (stl.AvoidUntil(doors[1], keys[1]), reach(rect(3.9, 4.2, 5.7, 5.7), 9.0, 13.0)),
        ),
    ]
    return omni("stl0_key_door2", (6.0, 6.0), 14.0, agents, walls)


def stepping_stones2() -> Scenario:
    """Two robots cross a pond on stepping stones (always inside the union of the stones),
    one east-west, one north-south, sharing the middle stone."""
    row = tuple(rect(x, 2.4, x + 1.2, 3.6) for x in (0.0, 0.7, 1.4, 2.4, 3.4, 4.1, 4.8))
    col = tuple(rect(2.4, y, 3.6, y + 1.2) for y in (0.0, 0.7, 1.4, 3.4, 4.1, 4.8))
    stones = row + col
    agents = [
        AgentSpec("S0", sq(0.4, 3.0), sq(5.6, 3.0), (stl.Stay(stones, (0.0, 12.0)),)),
        AgentSpec("S1", sq(3.0, 0.4), sq(3.0, 5.6), (stl.Stay(stones, (0.0, 12.0)),)),
    ]
    return omni("stl0_stepping_stones2", (6.0, 6.0), 12.0, agents)


def drone_sequence4() -> Scenario:
    """Four drones visit a high waypoint within [5, 9] s, then a low one over the far side of
    a wall within [11, 15] s and hover there 1 s, then settle at their targets by 20 s."""

    def b3(c, h=0.2):
        return Box(tuple(v - h for v in c), tuple(v + h for v in c))

    wall = Obstacle(Box((1.8, 0.0, 0.0), (2.2, 4.0, 1.2)))
    starts = [(0.4, 0.5), (0.4, 1.5), (0.4, 2.5), (0.4, 3.5)]
    agents = []
    for k, (x, y) in enumerate(starts):
        high = Box((1.5, y - 0.4, 1.6), (2.5, y + 0.4, 2.4))
        low = b3((3.0, 4.0 - y, 0.9), 0.3)
        agents.append(
            AgentSpec(
                f"D{k}",
                b3((x, y, 0.5), 0.3),  # wide and 0.1 m clear of the floor plane z = r: room to
                b3((3.6, 4.0 - y, 0.4), 0.15),  # absorb the 0.5 m/s position disturbance at t = 0
                (reach(high, 5.0, 9.0), reach(low, 11.0, 15.0, 1.0)),
            )
        )
    return Scenario(
        name="stl0_drone_sequence4",
        dynamics="drone",
        arena=Box((0.0, 0.0, 0.0), (4.0, 4.0, 3.0)),
        horizon=20.0,
        dt=DT,
        agents=tuple(agents),
        obstacles=(wall,),
        agent_radius=0.1,
        min_width=MIN_WIDTH,
        disturbance=DRONE_W,
    )


def patrol8() -> Scenario:
    """Eight robots: each checks in at a checkpoint within [2, 6] s, the central plaza is closed
    in [5, 8] s for the four driving east, and all park on the far side by t_c."""
    plaza = rect(3.0, 3.0, 5.0, 5.0)
    agents = []
    for k in range(4):
        y = 1.5 + 1.6 * k
        agents.append(
            AgentSpec(
                f"E{k}",
                sq(0.5, y),
                sq(7.5, 8.0 - y),
                (reach(sq(2.0, y, 0.35), 2.0, 6.0), stl.Avoid(plaza, (5.0, 8.0))),
            )
        )
        agents.append(
            AgentSpec(f"N{k}", sq(y, 0.5), sq(8.0 - y, 7.5), (reach(sq(y, 2.0, 0.35), 2.0, 6.0),))
        )
    return omni("stl0_patrol8", (8.0, 8.0), 14.0, agents)


BUILDERS = (
    reach_avoid4,
    either_or3,
    narrow4,
    multi_target3,
    random_multi_target4,
    key_door2,
    stepping_stones2,
    drone_sequence4,
    patrol8,
)

#: (entry, builder, level, env options, what it tests); entry k has episode seeds 5000 + 100 k + i.
ENTRIES = (
    (
        "reach_avoid4",
        "stl0_reach_avoid4",
        1,
        {"disturbance": "random"},
        (
            "stlpy reach-avoid: reach the opposite corner in [6, 8.5] s and stay 1.5 s, off a "
            "private puddle during [0, 6] s, around a pillar"
        ),
    ),
    (
        "either_or3",
        "stl0_either_or3",
        1,
        {"disturbance": "random"},
        "stlpy either-or: one of two waystations within [3, 7] s for 1 s, then across",
    ),
    (
        "narrow4",
        "stl0_narrow4",
        2,
        {"disturbance": "random"},
        "stlpy narrow passage: one of two goal rooms through one 1 m passage, two robots each way",
    ),
    (
        "multi_target3",
        "stl0_multi_target3",
        2,
        {"disturbance": "random"},
        "stlpy multi-target: one target of each of three types (either per type) before parking",
    ),
    (
        "random_multi_target4",
        "stl0_random_multi_target4",
        2,
        {"disturbance": "random"},
        "stlpy random multi-target: the same, generated (seed 0) with pillars, four robots",
    ),
    (
        "key_door2",
        "stl0_key_door2",
        2,
        {"disturbance": "random"},
        "stlpy door puzzle: a room's door only after its key (avoid until), the keys side by side "
        "below",
    ),
    (
        "stepping_stones2",
        "stl0_stepping_stones2",
        3,
        {"disturbance": "random"},
        "stlpy stepping stones: always inside a union of 13 overlapping stones, two robots "
        "crossing",
    ),
    (
        "drone_sequence4",
        "stl0_drone_sequence4",
        3,
        {"disturbance": "random"},
        "sequence with windows: four drones visit a high then a low waypoint (hover 1 s) over a "
        "wall",
    ),
    (
        "patrol8",
        "stl0_patrol8",
        3,
        {"disturbance": "random"},
        "eight robots: checkpoints in windows, a plaza closed in [5, 8] s for four of them",
    ),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out", default=str(Path(__file__).resolve().parents[1] / "stt_env/data/suites/stl-v0")
    )
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    by_name = {}
    for build in BUILDERS:
        sc = build()
        save_scenario(sc, out / f"{sc.name}.json")
        by_name[sc.name] = sc
        print(sc.name, len(sc.agents), "agents")
    entries = [
        (name, level, by_name[scenario], env, 5000 + 100 * k, tests)
        for k, (name, scenario, level, env, tests) in enumerate(ENTRIES)
    ]
    write_manifest(
        out,
        "stl-v0",
        "9 STL tasks (issue 19): multi-agent versions of stlpy's seven benchmarks, "
        "a drone sequence and an eight-robot patrol; disturbance 10 % of the action bound",
        entries,
    )


if __name__ == "__main__":
    main()
