"""Build the frozen suite ``rigid-v0``: omni4 and omni4_dynamic on pymunk rigid-body robots.

Provenance only: the files in ``stt_env/data/suites/rigid-v0/`` are the suite's definition.
The scenarios are the built-ins ``omni4_rigid`` and ``omni4_dynamic_rigid`` (the documented
switch: the scenario's ``dynamics`` field) under suite names, with the rigid model's tube
limits; their tubes come from the default MILP synthesis and are verified.

    PYTHONPATH=. python benchmarks/make_suite_rigid_v0.py [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stt_env.scenarios import get_scenario, save_scenario
from stt_env.suites import write_manifest
from stt_env.synthesis import synthesize
from stt_env.verification import verify

ENTRIES = (
    # name, built-in, level, env options, seed, what it tests
    (
        "rigid4",
        "omni4_rigid",
        1,
        {"disturbance": "random"},
        3000,
        "omni4 on force/torque rigid bodies with mass 0.5-4 kg, damping and friction drawn "
        "per episode",
    ),
    (
        "rigid4_dynamic",
        "omni4_dynamic_rigid",
        2,
        {"disturbance": "random"},
        3100,
        "omni4_dynamic on rigid bodies: the sweeping box is a kinematic pymunk body the robots "
        "can hit",
    ),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="stt_env/data/suites/rigid-v0")
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for name, builtin, level, env, seed, tests in ENTRIES:
        sc = get_scenario(builtin, name=f"rig0_{name}")
        tubes = synthesize(sc)
        if not verify(sc, tubes).ok:
            raise SystemExit(f"tubes of {sc.name} fail verification")
        save_scenario(sc, out / f"{sc.name}.json")
        tubes.to_json(out / f"{sc.name}.tubes.json")
        entries.append((name, level, sc, env, seed, tests))
    write_manifest(
        out,
        "rigid-v0",
        "omni4 and omni4_dynamic on pymunk rigid-body robots (dynamics 'rigid')",
        entries,
    )


if __name__ == "__main__":
    main()
