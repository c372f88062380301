"""STT, the shield and the baselines on the pymunk rigid-body robots (docs/rigid.md).

    PYTHONPATH=. python benchmarks/rigid.py [--episodes 100] [--out benchmarks/results/rigid]

Tables (printed, and written as JSON + Markdown under ``--out``):

1. STT on ``omni4_rigid`` and ``omni4_dynamic_rigid`` with the documented parameter ranges
   (mass 0.5-4 kg = 0.5x-4x the nominal 1 kg, the other parameters over their ranges).
   Then ``shield:TubeAdversary`` on omni4_rigid (same episodes).
2. The disturbance sweep (``disturbance`` in m/s^2, rad/s^2) and the mass-range sweep (what
   if the robots were lighter/heavier than the spec documents) on ``omni4_rigid``.
3. ``shield:TubeAdversary`` (full push out of the tube, full torque) on omni4_dynamic_rigid.
4. The baselines on ``omni4_rigid``.

``--episodes`` (100) for tables 1 and the omni4_rigid shield, ``--sweep-episodes`` (20) for
the rest.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import stt_env
from stt_env.dynamics import rigid
from stt_env.scenarios import get_scenario
from stt_env.shielding import TubeAdversary


def row(label, policy, scenario, episodes, **extra):
    t0 = time.time()
    res = stt_env.evaluate(policy, scenario, episodes=episodes, seed=0, progress=False)
    recs = res.records
    s = res.summary
    out = {
        "case": label,
        "episodes": episodes,
        "tras_success_rate": s["tras_success_rate"],
        "out_of_tube_episodes": int(sum(r.out_of_tube_step_share > 0 for r in recs)),
        "out_of_tube_step_share": s["out_of_tube_step_share"],
        "collision_rate": s["collision_rate"],
        "unsafe_rate": s["unsafe_rate"],
        "seconds": round(time.time() - t0, 1),
        **extra,
    }
    print(json.dumps(out), flush=True)
    return out


def confirm(d: float, lo: float, hi: float, episodes: int) -> None:
    """The sweep's largest holding disturbance and mass range again, and the shield on
    omni4_dynamic_rigid, on ``episodes`` seeds."""
    row(
        "shield:TubeAdversary omni4_dynamic_rigid",
        stt_env.shield(TubeAdversary()),
        "omni4_dynamic_rigid",
        episodes,
    )
    row(f"d={d}", "stt", get_scenario("omni4_rigid", disturbance=d), episodes, disturbance=d)
    default = dict(rigid.PHYSICS)
    try:
        rigid.PHYSICS["mass"] = (lo, hi)
        row(f"mass {lo}-{hi} kg", "stt", "omni4_rigid", episodes, mass=[lo, hi])
    finally:
        rigid.PHYSICS.clear()
        rigid.PHYSICS.update(default)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--sweep-episodes", type=int, default=20)
    ap.add_argument("--out", default="benchmarks/results/rigid")
    ap.add_argument(
        "--confirm",
        nargs=3,
        type=float,
        metavar=("D", "M_LO", "M_HI"),
        help="only: STT on omni4_rigid at disturbance D and at mass M_LO-M_HI kg, and the "
        "shield on omni4_dynamic_rigid, --episodes each",
    )
    args = ap.parse_args()
    if args.confirm:
        return confirm(*args.confirm, args.episodes)
    n, ns = args.episodes, args.sweep_episodes
    tables: dict[str, list] = {
        "stt": [],
        "disturbance": [],
        "mass": [],
        "shield": [],
        "baselines": [],
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def save() -> None:  # after every row: a partial run keeps what it measured
        (out / "rigid.json").write_text(json.dumps(tables, indent=1) + "\n")

    for name in ("omni4_rigid", "omni4_dynamic_rigid"):
        tables["stt"].append(row(name, "stt", name, n, scenario_name=name))
        save()
    tables["shield"].append(
        row(
            "shield:TubeAdversary omni4_rigid",
            stt_env.shield(TubeAdversary()),
            "omni4_rigid",
            n,
            scenario_name="omni4_rigid",
        )
    )
    save()
    for d in (0.5, 1.0, 2.0, 4.0, 8.0):
        sc = get_scenario("omni4_rigid", disturbance=d)
        tables["disturbance"].append(row(f"d={d}", "stt", sc, ns, disturbance=d))
        save()
    default = dict(rigid.PHYSICS)
    try:
        for lo, hi in ((0.25, 8.0), (0.1, 16.0), (0.05, 32.0)):
            rigid.PHYSICS["mass"] = (lo, hi)
            tables["mass"].append(
                row(f"mass {lo}-{hi} kg", "stt", "omni4_rigid", ns, mass=[lo, hi])
            )
            save()
    finally:
        rigid.PHYSICS.clear()
        rigid.PHYSICS.update(default)
    tables["shield"].append(
        row(
            "shield:TubeAdversary omni4_dynamic_rigid",
            stt_env.shield(TubeAdversary()),
            "omni4_dynamic_rigid",
            ns,
            scenario_name="omni4_dynamic_rigid",
        )
    )
    save()
    for pol in ("go_to_goal", "potential_field", "cbf", "shield:go_to_goal"):
        tables["baselines"].append(row(pol, pol, "omni4_rigid", ns))
        save()
    lines = []
    for key, rows in tables.items():
        lines += [
            f"### {key}",
            "",
            "| case | episodes | T-RAS | episodes out of tube | out-of-tube share | "
            "collision rate | s |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['case']} | {r['episodes']} | {100 * r['tras_success_rate']:.0f} % "
            f"| {r['out_of_tube_episodes']} | {100 * r['out_of_tube_step_share']:.2f} % "
            f"| {100 * r['collision_rate']:.0f} % | {r['seconds']} |"
            for r in rows
        ]
        lines.append("")
    (out / "rigid.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
