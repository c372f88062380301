"""The physics figure of docs/rigid.md: head-on, push and corner scenes, kinematic vs rigid.

    PYTHONPATH=. MPLBACKEND=Agg python benchmarks/plot_rigid_physics.py [--out PNG]

Left: the kinematic ``omni`` model (velocity inputs, exact numpy contacts: frictionless,
massless). Right: the pymunk ``rigid`` model (force inputs) in two variants per scene, so
that mass and friction show: head-on with a 5 cm offset at friction 0 and 0.9; a robot
pushing a standing one that is light (0.5 kg) or heavy (4 kg); four robots driven into a
corner at friction 0 and 0.9. Trajectories over 3 s, dots every 0.5 s.
"""

from __future__ import annotations

import argparse

import matplotlib.pyplot as plt
import numpy as np

from stt_env.dynamics.omni import OmniDynamics
from stt_env.dynamics.rigid import RigidDynamics
from stt_env.scenarios import get_scenario

DT, STEPS = 0.02, 150
PARK = [[0.3, 4.7], [4.7, 4.7], [0.3, 0.3], [4.7, 0.3]]  # unused robots sit in the corners

SCENES = {
    # name: positions (4, 2), world velocity command per robot (4, 2) (m/s), rigid variants
    "head-on, 5 cm offset": (
        [[1.5, 2.5], [3.5, 2.55], PARK[2], PARK[3]],
        [[0.8, 0], [-0.8, 0], [0, 0], [0, 0]],
        [("friction 0", {"friction": 0.0}), ("friction 0.9", {"friction": 0.9})],
    ),
    "push a standing robot": (
        [[1.5, 2.5], [2.0, 2.5], PARK[2], PARK[3]],
        [[0.8, 0], [0, 0], [0, 0], [0, 0]],
        [
            ("pushed 0.5 kg", {"mass": [2.0, 0.5, 1, 1]}),
            ("pushed 4 kg", {"mass": [2.0, 4.0, 1, 1]}),
        ],
    ),
    "corner jam": (
        [[1.2, 1.0], [1.0, 1.3], [1.5, 1.4], [1.3, 1.7]],
        [[-0.7, -0.7]] * 4,
        [("friction 0", {"friction": 0.0}), ("friction 0.9", {"friction": 0.9})],
    ),
}


def kinematic(pos, cmd):
    sc = get_scenario("omni4", obstacles=())
    dyn = OmniDynamics(sc, 1, 1)
    dyn.reset(np.array([0]), np.asarray(pos, float)[None], np.zeros((1, 4)))
    a = np.concatenate([np.asarray(cmd, float), np.zeros((4, 1))], axis=1)[None]
    path = [dyn.positions[0].copy()]
    for k in range(STEPS):
        dyn.step(a, np.zeros((1, 4, 3)), np.array([k * DT]), DT)
        path.append(dyn.positions[0].copy())
    return np.array(path)


def rigid(pos, cmd, params):
    sc = get_scenario("omni4_rigid", obstacles=())
    dyn = RigidDynamics(sc, 1, 1)
    dyn.reset_episode(np.array([0]), np.asarray(pos, float)[None], [np.random.default_rng(0)], 0.0)
    base = {
        "mass": 1.0,
        "moment_factor": 1.0,
        "linear_damping": 0.5,
        "angular_damping": 0.5,
        "friction": 0.5,
        "elasticity": 0.0,
        "motor_limit": 1.0,
    }
    for k, v in {**base, **params}.items():
        dyn.params[k][0] = v
    dyn.params["moment"][0] = 0.5 * dyn.params["mass"][0] * sc.agent_radius**2
    dyn._build_space(0)
    cmd = np.asarray(cmd, float)
    path = [dyn.positions[0].copy()]
    for k in range(STEPS):
        # a velocity loop in force, F = 4 kg/s (v_cmd - v) turned into the body frame, torque
        # damping the turn rate; robots without a command are left alone
        f = 4.0 * (cmd - dyn.velocities[0]) * (np.linalg.norm(cmd, axis=1, keepdims=True) > 0)
        c, s = np.cos(dyn.headings[0]), np.sin(dyn.headings[0])
        body = np.stack([c * f[:, 0] + s * f[:, 1], -s * f[:, 0] + c * f[:, 1]], axis=1)
        tau = -0.02 * dyn.turn_rates[0][:, None]
        a = np.concatenate([np.clip(body, -10, 10), np.clip(tau, -0.2, 0.2)], axis=1)[None]
        dyn.step(a, np.zeros((1, 4, 3)), np.array([k * DT]), DT)
        path.append(dyn.positions[0].copy())
    return np.array(path)


LIMITS = {
    "head-on, 5 cm offset": ((0.8, 4.2), (2.0, 3.1)),
    "push a standing robot": ((1.0, 4.6), (2.0, 3.1)),
    "corner jam": ((-0.05, 1.8), (-0.05, 1.9)),
}


def draw(ax, path, style, label=None):
    for j in range(path.shape[1]):
        if np.ptp(path[:, j], axis=0).max() < 1e-9:  # a parked robot
            continue
        ax.plot(
            path[:, j, 0],
            path[:, j, 1],
            style,
            color=f"C{j}",
            lw=1.4,
            label=label if j == 0 else None,
        )
        ax.plot(path[::25, j, 0], path[::25, j, 1], ".", color=f"C{j}", ms=4)
        ax.add_patch(plt.Circle(path[-1, j], 0.1, fill=False, color=f"C{j}", ls=style))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/rigid_physics.png")
    args = ap.parse_args()
    fig, axes = plt.subplots(len(SCENES), 2, figsize=(10, 3.2 * len(SCENES)))
    for row, (name, (pos, cmd, variants)) in enumerate(SCENES.items()):
        ax = axes[row, 0]
        draw(ax, kinematic(pos, cmd), "-")
        ax.set_title(f"{name}: kinematic omni (numpy contacts)", fontsize=9)
        ax = axes[row, 1]
        for (label, params), style in zip(variants, ("--", "-")):
            draw(ax, rigid(pos, cmd, params), style, label)
        ax.set_title(f"{name}: rigid (pymunk)", fontsize=9)
        ax.legend(fontsize=8, loc="upper right")
        for ax in axes[row]:
            ax.set_xlim(*LIMITS[name][0])
            ax.set_ylim(*LIMITS[name][1])
            ax.axhline(0.0, color="k", lw=2)
            ax.axvline(0.0, color="k", lw=2)
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
