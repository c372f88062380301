"""Figures like the paper's: tubes over time with trajectories inside, and the spatial view.

Computation is split from drawing: :func:`tube_series` and :func:`check_trajectories` are
plain numpy; :func:`plot_tubes` and :func:`plot_spatial` draw them on a matplotlib
``Figure`` created without pyplot (no global state, headless-safe) and return it;
:func:`save` writes a PNG. matplotlib is imported only inside the drawing functions.

Trajectories are a mapping agent name -> positions, shape (T, dim) (m), sampled at
``times`` (T,) (s).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from .scenarios import Scenario
from .tubes import TubeSet

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "tube_series",
    "check_trajectories",
    "normalised_error",
    "plot_tubes",
    "plot_spatial",
    "save",
]

AXES = ("x", "y", "z")


def tube_series(tubes: TubeSet, times: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per agent the tube's ``(lower, upper)`` at ``times``: each of shape (len(times), dim) (m)."""
    times = np.asarray(times, dtype=float).ravel()
    return {name: tube.bounds(times) for name, tube in tubes.items()}


def check_trajectories(
    tubes: TubeSet, trajectories: Mapping[str, np.ndarray] | None, times: np.ndarray | None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Validated ``(trajectories, times)``.

    ``times`` (s) defaults to ``linspace(0, t_c, T)`` with T the trajectories' common
    length (501 without trajectories).

    Raises ``KeyError`` for an agent without a tube, ``ValueError`` for a trajectory whose
    shape is not (len(times), dim).
    """
    trajectories = {} if trajectories is None else dict(trajectories)
    unknown = [a for a in trajectories if a not in tubes]
    if unknown:
        raise KeyError(
            f"trajectories for agent(s) {unknown} without a tube; tubes exist for {list(tubes)}"
        )
    if times is None:
        lengths = {np.shape(v)[0] for v in trajectories.values()} or {501}
        if len(lengths) != 1:
            raise ValueError(f"trajectories have different lengths {sorted(lengths)}; pass times")
        times = np.linspace(0.0, tubes.horizon, lengths.pop())
    times = np.asarray(times, dtype=float).ravel()
    out = {}
    for a, traj in trajectories.items():
        arr = np.asarray(traj, dtype=float)
        if arr.shape != (len(times), tubes.dim):
            raise ValueError(
                f"trajectory of {a!r} has shape {arr.shape}, expected (len(times), dim) = "
                f"{(len(times), tubes.dim)}"
            )
        out[a] = arr
    return out, times


def _colors(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def plot_tubes(
    tubes: TubeSet,
    trajectories: Mapping[str, np.ndarray] | None = None,
    times: np.ndarray | None = None,
    title: str | None = None,
    normalised: bool = False,
) -> "Figure":
    """Per agent (columns) and dimension (rows): the tube over time, the trajectory inside it.

    Parameters
    ----------
    tubes : TubeSet
        The tubes, horizon t_c.
    trajectories : mapping of str to array, shape (T, dim), optional
        Positions (m) of some or all agents at ``times``.
    times : array, shape (T,), optional
        Sample times (s); default ``linspace(0, t_c, T)``.
    title : str, optional
        Figure title.
    normalised : bool
        Plot the normalised error e = (2x - gamma_s) / gamma_d of eq. (11) instead of
        metres: the tube becomes the band (-1, 1), which shows the margin of narrow tubes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    trajectories, times = check_trajectories(tubes, trajectories, times)
    if normalised:
        return _plot_normalised(tubes, trajectories, times, title)
    grid = np.linspace(0.0, tubes.horizon, 401)
    bands = tube_series(tubes, grid)
    names = list(tubes)
    dim = tubes.dim
    colors = _colors(len(names))
    fig = Figure(figsize=(2.9 * len(names) + 0.6, 2.2 * dim + 0.8), layout="constrained")
    axes = fig.subplots(dim, len(names), squeeze=False, sharex=True)
    for c, name in enumerate(names):
        lo, hi = bands[name]
        for i in range(dim):
            ax = axes[i, c]
            ax.fill_between(
                grid, lo[:, i], hi[:, i], color=colors[c], alpha=0.25, lw=0, label="tube"
            )
            ax.plot(grid, lo[:, i], color=colors[c], lw=0.8)
            ax.plot(grid, hi[:, i], color=colors[c], lw=0.8)
            if name in trajectories:
                ax.plot(times, trajectories[name][:, i], color="k", lw=1.1, label="trajectory")
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(name)
            if c == 0:
                ax.set_ylabel(f"{AXES[i] if i < 3 else f'y{i + 1}'} (m)")
            if i == dim - 1:
                ax.set_xlabel("t (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def normalised_error(
    tubes: TubeSet, trajectories: Mapping[str, np.ndarray], times: np.ndarray
) -> dict[str, np.ndarray]:
    """Per agent e = (2x - gamma_s) / gamma_d at ``times``, shape (T, dim); |e| < 1 inside the
    tube."""
    out = {}
    for a, p in trajectories.items():
        lo, hi = tubes[a].bounds(np.asarray(times, float))
        out[a] = (2.0 * np.asarray(p, float) - (hi + lo)) / (hi - lo)
    return out


def _plot_normalised(tubes, trajectories, times, title):
    from matplotlib.figure import Figure

    err = normalised_error(tubes, trajectories, times)
    names = list(tubes)
    colors = _colors(len(names))
    fig = Figure(figsize=(2.9 * len(names) + 0.6, 2.0 * tubes.dim + 0.8), layout="constrained")
    axes = fig.subplots(tubes.dim, len(names), squeeze=False, sharex=True, sharey=True)
    for c, name in enumerate(names):
        for i in range(tubes.dim):
            ax = axes[i, c]
            ax.axhspan(-1.0, 1.0, color=colors[c], alpha=0.2, lw=0, label="tube")
            ax.axhline(-1.0, color=colors[c], lw=0.8)
            ax.axhline(1.0, color=colors[c], lw=0.8)
            if name in err:
                ax.plot(times, err[name][:, i], color="k", lw=1.0, label="trajectory")
            ax.set_ylim(-1.6, 1.6)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(name)
            if c == 0:
                ax.set_ylabel(f"e_{AXES[i] if i < 3 else i + 1}")
            if i == tubes.dim - 1:
                ax.set_xlabel("t (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)
    fig.suptitle((title + " - " if title else "") + "normalised error e = (2x - gamma_s) / gamma_d")
    return fig


def plot_spatial(
    scenario: Scenario,
    tubes: TubeSet | None = None,
    trajectories: Mapping[str, np.ndarray] | None = None,
    times: np.ndarray | None = None,
    snapshots: int = 6,
    title: str | None = None,
) -> "Figure":
    """The arena, unsafe sets, start and target boxes, paths, and tube boxes at a few times.

    2-D scenarios give one top view; 3-D (drone) scenarios give a 3-D view beside the
    top (x-y) and side (x-z) projections. Moving unsafe boxes are drawn at the snapshot
    times, fading in with time.

    Parameters
    ----------
    scenario : Scenario
        The task.
    tubes : TubeSet, optional
        Tubes whose boxes are drawn at ``snapshots`` evenly spaced times.
    trajectories : mapping of str to array, shape (T, dim), optional
        Paths (m).
    times : array, shape (T,), optional
        Sample times (s) of the trajectories.
    snapshots : int
        How many tube/obstacle snapshots (>= 0).
    title : str, optional
        Figure title (default the scenario name).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if tubes is not None:
        trajectories, times = check_trajectories(tubes, trajectories, times)
    else:
        trajectories = {a: np.asarray(v, float) for a, v in (trajectories or {}).items()}
        unknown = [a for a in trajectories if a not in scenario.agent_names]
        if unknown:
            raise KeyError(
                f"trajectories for unknown agent(s) {unknown}; scenario has {scenario.agent_names}"
            )
    if int(snapshots) < 0:
        raise ValueError(f"snapshots must be >= 0, got {snapshots}")
    snap_t = np.linspace(0.0, scenario.horizon, int(snapshots)) if snapshots else np.zeros(0)
    names = scenario.agent_names
    colors = dict(zip(names, _colors(len(names))))
    title = scenario.name if title is None else title
    if scenario.dim == 2:
        fig = Figure(figsize=(6.6, 7.2), layout="constrained")
        ax = fig.add_subplot()
        _draw_plane(ax, scenario, tubes, trajectories, times, snap_t, colors, (0, 1))
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="outside lower center",
            ncols=4,
            fontsize=8,
            frameon=False,
        )
    else:
        fig = Figure(figsize=(16.0, 5.6), layout="constrained")
        gs = fig.add_gridspec(1, 3, width_ratios=(1.35, 1.0, 0.75), wspace=0.08)
        ax3 = fig.add_subplot(gs[0], projection="3d")
        _draw_3d(ax3, scenario, trajectories, colors)
        for k, axes in enumerate(((0, 1), (0, 2))):
            ax = fig.add_subplot(gs[1 + k])
            _draw_plane(ax, scenario, tubes, trajectories, times, snap_t, colors, axes)
            ax.set_title(
                "top view (x-y)" if axes == (0, 1) else "side view (x-z, z clipped)", fontsize=10
            )
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="outside lower center",
            ncols=8,
            fontsize=8,
            frameon=False,
        )
    fig.suptitle(title)
    return fig


def _rect(ax, lo, hi, axes, **kw):
    from matplotlib.patches import Rectangle

    i, j = axes
    ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], **kw))


def _flown_top(scenario, trajectories) -> float:
    """Upper z limit for drone views: the arena top, or 1.3 x the highest point flown + 0.5 m."""
    top = float(scenario.arena.hi[2])
    z = [p[:, 2][np.isfinite(p[:, 2])] for p in trajectories.values()] if trajectories else []
    z = [v for v in z if v.size]  # positions are NaN once an agent is done
    if z:
        top = min(top, max(float(v.max()) for v in z) * 1.3 + 0.5)
    return top


def _draw_plane(ax, scenario, tubes, trajectories, times, snap_t, colors, axes) -> None:
    i, j = axes
    arena = scenario.arena
    _rect(ax, arena.lo, arena.hi, axes, fill=False, ec="k", lw=1.5)
    unsafe_label = (
        "unsafe"  # on the first box drawn (obstacle 0 may be inactive at the first snapshot)
    )
    for ob in scenario.obstacles:
        ob_times = snap_t if (ob.moving and len(snap_t)) else [max(0.0, ob.active[0])]
        for n, t in enumerate(ob_times):
            if not ob.is_active(t):
                continue
            box = ob.box_at(t)
            alpha = 0.6 if not ob.moving else 0.15 + 0.5 * n / max(len(ob_times) - 1, 1)
            _rect(
                ax,
                box.lo,
                box.hi,
                axes,
                fc="tab:red",
                ec="darkred",
                alpha=alpha,
                lw=0.8,
                label=unsafe_label,
            )
            unsafe_label = None
            if ob.moving:
                ax.annotate(
                    f"t={t:g} s",
                    box.center[[i, j]],
                    fontsize=7,
                    ha="center",
                    va="center",
                    color="darkred",
                )
    for name in scenario.agent_names:
        a = scenario.agent(name)
        col = colors[name]
        first = name == scenario.agent_names[0]
        _rect(
            ax,
            a.start.lo,
            a.start.hi,
            axes,
            fill=False,
            ec=col,
            lw=1.4,
            ls="-",
            label="start box (outline)" if first else None,
        )
        _rect(
            ax,
            a.target.lo,
            a.target.hi,
            axes,
            fc=col,
            ec=col,
            alpha=0.3,
            lw=1.2,
            ls="--",
            label="target box (filled)" if first else None,
        )
        if tubes is not None and len(snap_t):
            lo, hi = tubes[name].bounds(snap_t)
            for n in range(len(snap_t)):
                _rect(
                    ax,
                    lo[n],
                    hi[n],
                    axes,
                    fill=False,
                    ec=col,
                    lw=0.8,
                    alpha=0.8,
                    ls=":",
                    label=f"tube at t = {', '.join(f'{t:g}' for t in snap_t)} s"
                    if first and n == 0
                    else None,
                )
        if name in trajectories:
            p = trajectories[name]
            ax.plot(p[:, i], p[:, j], color=col, lw=1.6, label=name)
            seen = p[np.all(np.isfinite(p[:, [i, j]]), axis=1)]  # NaN once the agent is done
            if len(seen):
                ax.plot(seen[0, i], seen[0, j], "o", color=col, ms=4)
                ax.plot(seen[-1, i], seen[-1, j], "s", color=col, ms=4)
            if times is not None and len(snap_t) and len(times) == len(p):
                at = [np.interp(snap_t, times, p[:, k]) for k in (i, j)]
                ax.plot(
                    at[0],
                    at[1],
                    "o",
                    mfc="white",
                    mec=col,
                    ms=4,
                    lw=0,
                    label="agent at those times" if name == scenario.agent_names[0] else None,
                )
    pad = 0.02 * float(max(arena.size[i], arena.size[j]))
    ax.set_xlim(arena.lo[i] - pad, arena.hi[i] + pad)
    top = _flown_top(scenario, trajectories) if j == 2 else float(arena.hi[j])
    ax.set_ylim(arena.lo[j] - pad, top + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXES[i]} (m)")
    ax.set_ylabel(f"{AXES[j]} (m)")
    ax.grid(alpha=0.25)


def _box_faces(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ]
    )
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [v[f] for f in idx]


def _draw_3d(ax, scenario, trajectories, colors) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    arena = scenario.arena
    top = _flown_top(scenario, trajectories)
    for ob in scenario.obstacles:
        box = ob.box_at(max(0.0, ob.active[0]))
        ax.add_collection3d(
            Poly3DCollection(
                _box_faces(box.lo, box.hi), fc="tab:red", ec="darkred", alpha=0.25, lw=0.5
            )
        )
    for name in scenario.agent_names:
        a = scenario.agent(name)
        col = colors[name]
        ax.add_collection3d(
            Poly3DCollection(_box_faces(a.start.lo, a.start.hi), fc=col, alpha=0.15, ec=col, lw=0.5)
        )
        ax.add_collection3d(
            Poly3DCollection(
                _box_faces(a.target.lo, a.target.hi), fc=col, alpha=0.45, ec=col, lw=0.5
            )
        )
        if name in trajectories:
            p = trajectories[name]
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=col, lw=1.6, label=name)
    ax.set_xlim(arena.lo[0], arena.hi[0])
    ax.set_ylim(arena.lo[1], arena.hi[1])
    ax.set_zlim(arena.lo[2], top)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=22, azim=-60)
    ax.set_title("3-D view (z clipped to the flown height)", fontsize=10)


def save(fig: "Figure", path: str | Path, dpi: int = 130) -> Path:
    """Write ``fig`` to ``path`` as PNG (parent directories created); returns the path."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"save writes PNG files; got {path.name!r} (use a .png suffix)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    return path
