"""A figure of one agent's tube over time with its clause windows shaded (matplotlib)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .clauses import Avoid, AvoidUntil, Either, Reach, Stay, walk

__all__ = ["plot_spec_tubes"]

_COLOURS = {
    "reach": "tab:green",
    "stay": "tab:blue",
    "avoid": "tab:red",
    "until": "tab:purple",
    "key": "tab:orange",
}


def plot_spec_tubes(
    scenario,
    tubes,
    agent: str,
    trajectory: np.ndarray | None = None,
    path: Any = None,
    witnesses: list | None = None,
):
    """Per dimension, agent ``agent``'s tube bounds (m) against time (s), each clause's box
    drawn as a band over its window (reach: its window; the witness time as a line),
    optionally a sampled ``trajectory`` (K, dim) at t = k dt; saved to ``path`` if given.
    Returns the matplotlib figure."""
    import matplotlib.pyplot as plt

    spec = scenario.agent(agent).spec
    tube = tubes[agent]
    end = scenario.end_time
    t = np.linspace(0.0, end, 600)
    lo, hi = tube.bounds(np.minimum(t, tube.horizon))
    n = scenario.dim
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n), sharex=True, squeeze=False)
    witnesses = witnesses or [None] * len(spec)
    for i, ax in enumerate(axes[:, 0]):
        ax.fill_between(t, lo[:, i], hi[:, i], color="0.6", alpha=0.6, label="tube", lw=0)
        if trajectory is not None:
            ts = np.arange(len(trajectory)) * scenario.dt
            ax.plot(ts, trajectory[:, i], color="k", lw=0.8, label="STT rollout")
        seen = set()
        for k, (path_, c) in enumerate(walk(spec)):
            if isinstance(c, Either):
                continue
            kind, boxes, (a, b) = _band(c, end)
            bands = [(kind, box) for box in boxes] + (
                [("key", c.key)] if isinstance(c, AvoidUntil) else []
            )
            for what, box in bands:
                label = {"until": "until: door"}.get(what, what) if what not in seen else None
                seen.add(what)
                ax.fill_between(
                    [a, b],
                    box.lo[i],
                    box.hi[i],
                    color=_COLOURS[what],
                    alpha=0.25,
                    lw=0,
                    label=label,
                    hatch="//" if what in ("avoid", "until") else None,
                )
            top = path_.count("[") == 1 and witnesses[int(path_[5 : path_.index("]")])]
            if top and "time" in top:
                ax.axvline(top["time"], color=_COLOURS[kind], lw=0.8, ls="--")
        ax.axvline(scenario.horizon, color="k", lw=0.6, ls=":")
        ax.set_ylabel(f"y{i} (m)")
        ax.set_ylim(scenario.arena.lo[i], scenario.arena.hi[i])
    axes[0, 0].legend(loc="upper left", fontsize=7, ncol=5)
    axes[-1, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(
        f"{scenario.name}: agent {agent}, tube and clause windows (dashed: witness times)"
    )
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def _band(c, end: float):
    if isinstance(c, Reach):
        return "reach", c.boxes, (c.window[0], c.window[1] + c.stay_for)
    if isinstance(c, Stay):
        return "stay", c.boxes, c.window
    if isinstance(c, Avoid):
        return "avoid", (c.box,), c.window
    if isinstance(c, AvoidUntil):
        return "until", (c.box,), (0.0, end)
    raise TypeError(c)
