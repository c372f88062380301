"""STT under coarse control periods: T-RAS against dt, next to the env's criterion w_min / (4 L).

For each scenario, the shipped reference tubes (made for dt = 0.02 s) are scored at a range of
control periods dt: ``stt_env.evaluate("stt", get_scenario(name, dt=dt), tubes=...)`` on the
vector env, seeded episodes ``--seed``.. Prints one markdown table per scenario (T-RAS success,
out-of-tube agent-steps, whether the env warns) and writes ``control_period.json`` and a plot
``docs/img/control_period.png``.

    .venv/bin/python benchmarks/control_period.py   # the built-ins, 20 episodes per dt
    .venv/bin/python benchmarks/control_period.py --episodes 4 --scenarios omni4 --out out/cp
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import stt_env
from stt_env.environment import CoarseControlPeriodWarning, check_control_period
from stt_env.synthesis import reference_tubes

ROOT = Path(__file__).resolve().parents[1]
DTS = (0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15, 0.2, 0.3)


def measure(name: str, episodes: int, seed: int) -> dict:
    """T-RAS rate and out-of-tube share at each dt of :data:`DTS` for scenario ``name``."""
    base = stt_env.get_scenario(name)
    tubes = reference_tubes(base)
    limit = check_control_period(base, tubes)
    rows = []
    for dt in DTS:
        sc = stt_env.get_scenario(name, dt=dt)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CoarseControlPeriodWarning)
            res = stt_env.evaluate(
                "stt", sc, episodes=episodes, seed=seed, num_envs=episodes, tubes=tubes
            )
        warned = any(issubclass(w.category, CoarseControlPeriodWarning) for w in caught)
        s = res.summary
        rows.append(
            {
                "dt": dt,
                "horizon_steps": sc.horizon_steps,
                "tras_success_rate": s["tras_success_rate"],
                "out_of_tube_step_share": s["out_of_tube_step_share"],
                "warned": warned,
            }
        )
        print(
            f"  {name} dt={dt:g}: T-RAS {s['tras_success_rate']:.0%}, warned {warned}", flush=True
        )
    return {"scenario": name, "limit": limit, "episodes": episodes, "seed": seed, "rows": rows}


def table(result: dict) -> str:
    lines = [
        f"**{result['scenario']}** (criterion dt <= w_min / (4 L) = {result['limit']:.3f} s, "
        f"{result['episodes']} episodes per dt)",
        "",
        "| dt (s) | steps to t_c | T-RAS | out-of-tube agent-steps | env warns |",
        "|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['dt']:g} | {r['horizon_steps']} | {r['tras_success_rate']:.0%} "
            f"| {r['out_of_tube_step_share']:.2%} | {'yes' if r['warned'] else 'no'} |"
        )
    return "\n".join(lines)


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.4), dpi=110)
    for res, colour in zip(results, ("tab:blue", "tab:orange", "tab:green")):
        dts = [r["dt"] for r in res["rows"]]
        ax.plot(
            dts,
            [100 * r["tras_success_rate"] for r in res["rows"]],
            "o-",
            color=colour,
            label=res["scenario"],
        )
        ax.axvline(res["limit"], color=colour, ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_xticks(DTS, [f"{dt:g}" for dt in DTS], fontsize=8)
    ax.minorticks_off()
    ax.set_xlabel("control period dt (s); dashed: the env's limit w_min / (4 L)")
    ax.set_ylabel("STT T-RAS success (%)")
    ax.set_ylim(-5, 105)
    ax.legend(loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", default="omni4,omni4_dynamic,drone4")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "control_period"))
    p.add_argument("--plot", default=str(ROOT / "docs" / "img" / "control_period.png"))
    args = p.parse_args(argv)
    start = time.perf_counter()
    results = [measure(name, args.episodes, args.seed) for name in args.scenarios.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "control_period.json").write_text(
        json.dumps({"results": results, "seconds": time.perf_counter() - start}, indent=1) + "\n"
    )
    text = "\n\n".join(table(r) for r in results)
    (out / "control_period.md").write_text(text + "\n")
    plot(results, Path(args.plot))
    print(text)
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
