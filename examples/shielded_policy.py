"""A shielded policy: any policy inside its tube, the STT law at the boundary; figure to PNG.

    .venv/bin/python examples/shielded_policy.py [--out out/shield] [--scenario omni4]
                                                 [--policy go_to_goal] [--seed 0]

Runs ``stt_env.shield(policy)`` for one episode, prints the T-RAS verdict, the tube
violations and how much of the policy survived, and writes ``<out>/shield_<scenario>_<policy>.png``:
left, the agents' paths (colour = the policy's weight lambda: 1 = the policy's action,
0 = the STT law alone) with the tube boxes at a few times; middle, each agent's normalised
error e = (2x - gamma_s) / gamma_d per dimension against the band (-1, 1) and the shield's
boundary layer; right, the blend factor lambda over time per agent (omni: position weight,
heading weight dashed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import stt_env
from stt_env.evaluation import resolve_policy


def rollout(scenario_name: str, policy_name: str, seed: int):
    """One shielded episode; positions, times, weights (steps, M, act_dim) and the shield."""
    scenario = stt_env.get_scenario(scenario_name)
    env = stt_env.parallel_env(scenario)
    obs, _ = env.reset(seed=seed)
    sh = stt_env.shield(resolve_policy(policy_name)())
    sh.reset(env)
    lay = env.observation_layout(env.possible_agents[0])
    positions = [np.stack([obs[a][lay["position"]] for a in env.possible_agents])]
    weights = []
    while env.agents:
        obs, _, _, _, infos = env.step(sh.act(obs))
        weights.append(sh.last_weights.copy())
        positions.append(np.stack([obs[a][lay["position"]] for a in env.possible_agents]))
    env.close()
    times = np.arange(len(positions)) * scenario.dt
    return scenario, env.tubes, np.array(positions, float), times, np.array(weights), sh, infos


def figure(scenario, tubes, positions, times, weights, sh, title):
    """The three-panel figure (matplotlib Figure, no pyplot)."""
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    names = scenario.agent_names
    colors = [f"C{j}" for j in range(len(names))]
    fig = Figure(figsize=(15, 4.6), constrained_layout=True)
    ax_xy, ax_e, ax_w = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.1, 1.2, 1.2]})
    lam = weights[:, :, :2].min(axis=2) if scenario.dynamics == "omni" else weights.min(axis=2)
    # left: paths coloured by the position weight, tube boxes at a few times (x-y; drones x-z)
    ax = [0, 1] if scenario.dim == 2 else [0, 2]
    a, b = np.asarray(scenario.arena.lo)[ax], np.asarray(scenario.arena.hi)[ax]
    ax_xy.add_patch(Rectangle(a, *(b - a), fill=False, color="k", lw=1))
    for ob in scenario.obstacles:  # where it is at t = 0
        lo_b, hi_b = np.asarray(ob.box.lo)[ax], np.asarray(ob.box.hi)[ax]
        ax_xy.add_patch(Rectangle(lo_b, *(hi_b - lo_b), color="0.5", alpha=0.5))
    for t in np.linspace(0.0, scenario.horizon, 6):
        lo, hi = tubes.bounds(t)
        for j in range(len(names)):
            ax_xy.add_patch(
                Rectangle(
                    lo[j, ax],
                    *(hi[j, ax] - lo[j, ax]),
                    fill=False,
                    color=colors[j],
                    lw=0.6,
                    alpha=0.6,
                )
            )
    lines = None
    for j, n in enumerate(names):
        p = positions[:, j][:, ax]
        segs = np.stack([p[:-1], p[1:]], axis=1)
        lines = LineCollection(segs, array=lam[:, j], cmap="viridis", norm=None, lw=2.2)
        lines.set_clim(0, 1)
        ax_xy.add_collection(lines)
        ax_xy.annotate(n, p[0], fontsize=8, color=colors[j])
    fig.colorbar(lines, ax=ax_xy, label="policy weight lambda (1 policy, 0 STT)", shrink=0.8)
    top = b[1] if scenario.dim == 2 else min(b[1], float(np.nanmax(positions[:, :, 2])) + 1.0)
    ax_xy.set_xlim(a[0] - 0.1, b[0] + 0.1)
    ax_xy.set_ylim(a[1] - 0.1, top + 0.1)
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("xyz"[ax[1]] + " (m)")
    ax_xy.set_title(f"paths in their tubes (x-{'xyz'[ax[1]]}; tube boxes at 6 times)")
    # middle: normalised error per agent and dimension
    tt = np.minimum(times, scenario.horizon)
    lo, hi = (
        np.stack(side, axis=1) for side in zip(*(tubes[n].bounds(tt) for n in names))
    )  # (N, M, dim)
    e = (2 * positions - (hi + lo)) / (hi - lo)
    inner = 1 - sh.settings["layer"]
    full = inner - sh.settings["blend"]
    ax_e.axhspan(
        inner, 1, color="tab:red", alpha=0.15, label="layer: pure STT (wider where min_layer binds)"
    )
    ax_e.axhspan(-1, -inner, color="tab:red", alpha=0.15)
    ax_e.axhspan(full, inner, color="tab:orange", alpha=0.08, label="blend")
    ax_e.axhspan(-inner, -full, color="tab:orange", alpha=0.08)
    ax_e.axhline(1, color="k", lw=1)
    ax_e.axhline(-1, color="k", lw=1)
    styles = ["-", "--", ":"]
    for j, n in enumerate(names):
        for i in range(scenario.dim):
            ax_e.plot(times, e[:, j, i], styles[i], color=colors[j], lw=1, label=f"{n} {'xyz'[i]}")
    ax_e.set_ylim(-1.1, 1.1)
    ax_e.set_xlabel("t (s)")
    ax_e.set_ylabel("e = (2x - gamma_s) / gamma_d")
    ax_e.set_title("normalised position in the tube (tube = (-1, 1))")
    ax_e.legend(fontsize=6, ncol=2, loc="lower left")
    # right: blend factor over time
    tw = times[1:]
    for j, n in enumerate(names):
        ax_w.plot(
            tw,
            lam[:, j],
            color=colors[j],
            lw=1.2,
            label=f"{n} position" if scenario.dynamics == "omni" else n,
        )
        if scenario.dynamics == "omni":
            ax_w.plot(tw, weights[:, j, 2], "--", color=colors[j], lw=0.8, alpha=0.7)
    ax_w.set_ylim(-0.05, 1.05)
    ax_w.set_xlabel("t (s)")
    ax_w.set_ylabel("lambda")
    ax_w.set_title(
        "blend factor (1 policy, 0 STT)"
        + ("; dashed: heading" if scenario.dynamics == "omni" else "")
    )
    ax_w.legend(fontsize=7, loc="lower left")
    fig.suptitle(title)
    return fig


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/shield", help="output directory")
    parser.add_argument("--scenario", default="omni4")
    parser.add_argument(
        "--policy", default="go_to_goal", help="policy to shield (registry name or import path)"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    scenario, tubes, positions, times, weights, sh, infos = rollout(
        args.scenario, args.policy, args.seed
    )
    ep = {a: infos[a] for a in scenario.agent_names}  # the last step's info: the episode's counters
    ok = all(e["tras_satisfied"] for e in ep.values())
    violations = sum(e["tube_violations"] for e in ep.values())
    st = sh.stats
    print(
        f"{scenario.name} / shield:{args.policy}, seed {args.seed}: "
        f"{'T-RAS satisfied' if ok else 'T-RAS violated'}, "
        f"{violations} tube violations; the shield changed {st['changed'] / st['agent_steps']:.0%} "
        f"of the agent-steps, mean policy weight {st['weight_sum'] / st['agent_steps']:.2f}"
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"shield_{scenario.name}_{args.policy.replace(':', '_')}.png"
    fig = figure(
        scenario,
        tubes,
        positions,
        times,
        weights,
        sh,
        f"{scenario.name}: shield({args.policy}), seed {args.seed}: "
        f"{'T-RAS satisfied' if ok else 'T-RAS violated'}, {violations} tube violations",
    )
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
