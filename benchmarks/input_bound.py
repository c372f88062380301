"""Input-bound tubes against plain ones: saturated agent-steps and tube violations of plain STT.

Usage::

    .venv/bin/python benchmarks/input_bound.py --episodes 10

For omni4 with the disturbance bound w raised to each value of ``--disturbances``, tubes are
synthesised with ``input_bound=True`` (heading error pi/12, see
:mod:`stt_env.synthesis.input_bound`) and without (the default caps), and the STT controller
(``theta_max = pi/12``, the input bound's assumption, for both) runs ``--episodes`` seeded
episodes of each. Printed per (w, tubes): whether synthesis succeeded, v_in, the share of
saturated agent-steps (any action component clipped to its bound), agent-steps out of the
tube, episodes with a tube violation and T-RAS successes.
"""

from __future__ import annotations

import argparse
import math

import stt_env
from stt_env import STTController, get_scenario
from stt_env.synthesis import InfeasibleSpecError, synthesize

HEADING = math.pi / 12


def _episodes(sc, tubes, episodes: int, model: str) -> dict:
    steps = sat = out = bad_eps = tras = 0
    for seed in range(episodes):
        env = stt_env.parallel_env(sc, tubes=tubes, disturbance=model)
        obs, _ = env.reset(seed=seed)
        ctl = STTController(gains={"theta_max": HEADING})
        ctl.reset(env)
        left = False
        while env.agents:
            obs, _, _, _, info = env.step(ctl.act(obs))
            steps += len(info)
            bad = sum(not i["in_tube"] for i in info.values())
            out += bad
            left |= bad > 0
        sat += ctl.stats["saturations"]
        bad_eps += left
        tras += all(i["tras_satisfied"] for i in info.values())
    return {"sat": sat / steps, "out": out, "steps": steps, "bad_eps": bad_eps, "tras": tras}


def _row(model: str, w: float, episodes: int) -> None:
    sc = get_scenario("omni4", disturbance=w)
    for label, opts in (
        ("input bound", {"input_bound": True, "heading_error": HEADING}),
        ("plain", {}),
    ):
        try:
            tubes = synthesize(sc, **opts)
        except InfeasibleSpecError as exc:
            print(
                f"| {model} | {w:g} | {label} | - | infeasible: {str(exc)[:60]} | | | |", flush=True
            )
            continue
        v_in = (tubes.certificate.get("input_bound") or {}).get("v_in")
        r = _episodes(sc, tubes, episodes, model)
        print(
            f"| {model} | {w:g} | {label} | {'-' if v_in is None else f'{v_in:.3f}'} | "
            f"{100 * r['sat']:.2f} % | "
            f"{r['out']} / {r['steps']} | {r['bad_eps']} / {episodes} | {r['tras']} / {episodes} |",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument(
        "--disturbances", default="0.05,0.5,0.8,0.85", help="comma-separated w (m/s)"
    )
    parser.add_argument(
        "--models", default="random,sinusoidal", help="disturbance models (env option)"
    )
    args = parser.parse_args()
    print(
        "| disturbance | w (m/s) | tubes | v_in (m/s) | saturated agent-steps | out-of-tube "
        "agent-steps | episodes with a violation | T-RAS |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for model in args.models.split(","):
        for w in (float(x) for x in args.disturbances.split(",")):
            _row(model, w, args.episodes)


if __name__ == "__main__":
    main()
