"""Drawing the environment with matplotlib (imported here only, and only when called).

:class:`EnvRenderer` draws an :class:`~stt_env.environment.STTParallelEnv`: the arena, the unsafe
boxes where they are now (filled while active, dashed while inactive), the target boxes,
each agent's current tube box, its trail and the agents themselves (discs with a heading
tick for omni robots, balls in a 3-D view for drones). ``"rgb_array"`` renders off-screen
with the Agg canvas into an H x W x 3 uint8 array; ``"human"`` draws into a pyplot window
(a no-op display under a non-interactive backend such as Agg, so headless runs are safe).
:func:`save_episode_gif` writes frames to a GIF (matplotlib's PillowWriter) or, where
ffmpeg exists, to an MP4.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["EnvRenderer", "save_episode_gif", "AGENT_COLORS"]

#: Colours cycled over agents.
AGENT_COLORS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
)
_UNSAFE = "#d62728"
_DPI = 100


class EnvRenderer:
    """Renders one environment; created lazily by ``env.render()``.

    Parameters
    ----------
    env : STTParallelEnv
        The environment (its ``render_mode`` and ``render_size`` choose the output).
    """

    def __init__(self, env: Any) -> None:
        import matplotlib

        self.env = env
        self.mode = env.render_mode
        width, height = env.render_size
        figsize = (width / _DPI, height / _DPI)
        if self.mode == "human":
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig = plt.figure(figsize=figsize, dpi=_DPI)
            self.canvas = self.fig.canvas
            self._interactive = matplotlib.get_backend().lower() not in (
                "agg",
                "pdf",
                "ps",
                "svg",
                "cairo",
                "template",
            )
            if self._interactive:
                plt.ion()
                plt.show(block=False)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._plt = None
            self.fig = Figure(figsize=figsize, dpi=_DPI)
            self.canvas = FigureCanvasAgg(self.fig)
            self._interactive = False
        self.three_d = env.scenario.dim == 3
        self.ax = self.fig.add_subplot(111, projection="3d" if self.three_d else None)

    # -- public -----------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """Draw the current state; the frame (H, W, 3) uint8 for ``"rgb_array"``, else None."""
        if self.three_d:
            self._update_3d()
        else:
            self._update_2d()
        self.canvas.draw()
        if self.mode == "rgb_array":
            return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
        if self._interactive:
            self.canvas.flush_events()
            self._plt.pause(1e-3)
        return None

    def close(self) -> None:
        """Release the figure (and close the window in ``"human"`` mode)."""
        if self._plt is not None:
            self._plt.close(self.fig)
        self.fig = None

    # -- 2-D: artists are built once, then moved -----------------------------------------
    def _build_2d(self) -> None:
        from matplotlib.patches import Circle, Rectangle

        env, ax = self.env, self.ax
        sc = env.scenario
        lo, hi = sc.arena.lo, sc.arena.hi
        ax.add_patch(Rectangle(lo, hi[0] - lo[0], hi[1] - lo[1], fill=False, lw=2, ec="black"))
        self._obstacles = []
        for ob in sc.obstacles:
            patch = Rectangle(ob.box.lo, *ob.box.size, fc=_UNSAFE, ec=_UNSAFE, lw=1.5)
            ax.add_patch(patch)
            self._obstacles.append((ob, patch))
        r = max(sc.agent_radius, 0.02 * float(np.max(sc.arena.size)) / 5)
        self._r = r
        self._tubes, self._discs, self._ticks, self._trails, self._labels = [], [], [], [], []
        for j, a in enumerate(sc.agents):
            color = AGENT_COLORS[j % len(AGENT_COLORS)]
            ax.add_patch(
                Rectangle(a.target.lo, *a.target.size, fc=color, alpha=0.2, ec=color, lw=1)
            )
            tube = Rectangle((0, 0), 1, 1, fill=False, ec=color, ls="--", lw=1)
            ax.add_patch(tube)
            self._tubes.append(tube)
            (trail,) = ax.plot([], [], color=color, lw=1, alpha=0.8)
            self._trails.append(trail)
            disc = Circle((0, 0), r, fc=color, ec="black", lw=0.8, zorder=5)
            ax.add_patch(disc)
            self._discs.append(disc)
            (tick,) = ax.plot([], [], color="black", lw=1, zorder=6)
            self._ticks.append(tick)
            self._labels.append(
                ax.annotate(
                    a.name, (0, 0), xytext=(4, 4), textcoords="offset points", fontsize=7, zorder=7
                )
            )
        pad = 0.03 * float(np.max(sc.arena.size))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self._title = ax.set_title("", fontsize=9)

    def _update_2d(self) -> None:
        if not hasattr(self, "_discs"):
            self._build_2d()
        env = self.env
        t = env.t
        for ob, patch in self._obstacles:
            box = ob.box_at(t)
            active = ob.is_active(t)
            patch.set_xy(box.lo)
            patch.set_facecolor(_UNSAFE if active else "none")
            patch.set_alpha(0.45 if active else 0.8)
            patch.set_linestyle("-" if active else "--")
        tlo, thi = env._tube_bounds(t)
        trail = np.array(env.trail) if env.trail else None
        pos = env.positions
        headings = env.headings
        for j in range(len(pos)):
            self._tubes[j].set_xy(tlo[j])
            self._tubes[j].set_width(thi[j, 0] - tlo[j, 0])
            self._tubes[j].set_height(thi[j, 1] - tlo[j, 1])
            if trail is not None:
                self._trails[j].set_data(trail[:, j, 0], trail[:, j, 1])
            self._discs[j].set_center(pos[j])
            if headings is not None:
                tip = pos[j] + 1.6 * self._r * np.array([np.cos(headings[j]), np.sin(headings[j])])
                self._ticks[j].set_data([pos[j, 0], tip[0]], [pos[j, 1], tip[1]])
            self._labels[j].xy = tuple(pos[j])
        self._title.set_text(f"{env.scenario.name}  t = {t:.2f} s")

    # -- 3-D: wireframes built once, then moved ------------------------------------------
    def _build_3d(self) -> None:
        env, ax = self.env, self.ax
        sc = env.scenario
        _wire_box(ax, sc.arena.lo_array, sc.arena.hi_array, color="black", lw=0.8, alpha=0.5)
        self._obstacles = [
            (ob, _wire_box(ax, ob.box.lo_array, ob.box.hi_array, color=_UNSAFE, lw=1.5))
            for ob in sc.obstacles
        ]
        self._tubes, self._trails, self._balls = [], [], []
        for j, a in enumerate(sc.agents):
            color = AGENT_COLORS[j % len(AGENT_COLORS)]
            _wire_box(ax, a.target.lo_array, a.target.hi_array, color=color, lw=1)
            self._tubes.append(
                _wire_box(ax, a.target.lo_array, a.target.hi_array, color=color, lw=0.8, ls="--")
            )
            (trail,) = ax.plot([], [], [], color=color, lw=1)
            self._trails.append(trail)
            (ball,) = ax.plot([], [], [], "o", color=color, markersize=6, markeredgecolor="black")
            self._balls.append(ball)
        lo, hi = sc.arena.lo, sc.arena.hi
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        sx, sy, sz = (float(v) for v in sc.arena.size)
        ax.set_box_aspect((sx, sy, min(sz, 1.5 * max(sx, sy))))  # tall arenas stay readable
        from matplotlib.ticker import MaxNLocator

        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        self._title = ax.set_title("", fontsize=9)

    def _update_3d(self) -> None:
        if not hasattr(self, "_balls"):
            self._build_3d()
        env = self.env
        t = env.t
        for ob, lines in self._obstacles:
            box = ob.box_at(t)
            _move_wire_box(lines, box.lo_array, box.hi_array, "-" if ob.is_active(t) else "--")
        tlo, thi = env._tube_bounds(t)
        trail = np.array(env.trail) if env.trail else None
        pos = env.positions
        for j in range(len(pos)):
            _move_wire_box(self._tubes[j], tlo[j], thi[j])
            if trail is not None:
                self._trails[j].set_data_3d(trail[:, j, 0], trail[:, j, 1], trail[:, j, 2])
            self._balls[j].set_data_3d([pos[j, 0]], [pos[j, 1]], [pos[j, 2]])
        self._title.set_text(f"{env.scenario.name}  t = {t:.2f} s")


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The 12 edges of the box [lo, hi] (3-D), each a (2, 3) array."""
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    return [
        np.stack([corners[i], corners[j]])
        for i in range(8)
        for j in range(i + 1, 8)
        if np.count_nonzero(corners[i] != corners[j]) == 1
    ]


def _wire_box(ax: Any, lo: np.ndarray, hi: np.ndarray, **style: Any) -> list:
    """Draw the 12 edges of the box [lo, hi] on a 3-D axes; returns the line artists."""
    lines = []
    for seg in _box_edges(lo, hi):
        (line,) = ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], **style)
        lines.append(line)
    return lines


def _move_wire_box(lines: list, lo: np.ndarray, hi: np.ndarray, ls: str | None = None) -> None:
    """Move the edges drawn by :func:`_wire_box` to the box [lo, hi]."""
    for line, seg in zip(lines, _box_edges(lo, hi)):
        line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        if ls is not None:
            line.set_linestyle(ls)


def save_episode_gif(frames: Sequence[np.ndarray], path: str | Path, fps: float = 25.0) -> Path:
    """Write rendered frames to ``path``: ``.gif`` (PillowWriter) or ``.mp4`` (ffmpeg, where
    installed).

    Parameters
    ----------
    frames : sequence of ndarray, each (H, W, 3) uint8
        Frames from ``env.render()`` in ``"rgb_array"`` mode, all the same shape.
    path : str or Path
        Output file; the suffix chooses the format.
    fps : float
        Frames per second (> 0).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ValueError
        No frames, frames of different shapes or not (H, W, 3) uint8, bad fps or suffix.
    RuntimeError
        ``.mp4`` requested but matplotlib finds no ffmpeg writer.
    """
    path = Path(path)
    frames = list(frames)
    if not frames:
        raise ValueError("save_episode_gif needs at least one frame")
    shape = np.shape(frames[0])
    for i, f in enumerate(frames):
        arr = np.asarray(f)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or arr.shape != shape:
            raise ValueError(
                f"frame {i} has shape {arr.shape} and dtype {arr.dtype}; expected {shape} uint8 "
                "(H, W, 3) like frame 0"
            )
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be > 0, got {fps}")
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"unsupported video suffix {path.suffix!r} in {path}; use .gif or .mp4")

    from matplotlib import animation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError(
                f"cannot write {path}: no ffmpeg writer is available; save a .gif instead"
            )
        writer = animation.FFMpegWriter(fps=fps)
    else:
        writer = animation.PillowWriter(fps=fps)
    h, w = shape[:2]
    fig = Figure(figsize=(w / _DPI, h / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    image = ax.imshow(frames[0], interpolation="nearest")
    path.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(path), dpi=_DPI):
        for f in frames:
            image.set_data(f)
            writer.grab_frame()
    return path
