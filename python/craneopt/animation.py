"""Animation of a closed-loop crane run: trolley on its rail, string, mass, reference, path.

The planar crane is drawn in its plane; the spatial crane in two views side by side, the
top view (x, y: the robot seen from above, the string's shadow) and the side view (x, z: the
robot on its rail height, the string).

:func:`animate_crane` builds a matplotlib ``FuncAnimation`` from a run (anything shaped like
:class:`craneopt.plotting.RunResult`); :func:`save_animation` writes it as GIF (Pillow, which
comes with matplotlib) or MP4 (when ffmpeg is installed; otherwise it falls back to GIF).
:class:`CraneDrawing` holds the artists and is shared with the interactive window.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._optional import require
from .plotting import XM, XR, YM, _axis_name, infer_robot_height
from .systems import run_layout

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.animation import FuncAnimation
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["CraneDrawing", "animate_crane", "animate_frames", "save_animation", "ffmpeg_available",
           "auto_stride"]


def ffmpeg_available() -> bool:
    """True when an ``ffmpeg`` executable is on PATH (needed for MP4)."""
    return shutil.which("ffmpeg") is not None


def auto_stride(n_frames: int, max_frames: int = 120) -> int:
    """The smallest stride that keeps an animation of ``n_frames`` states under ``max_frames``."""
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
    return max(1, -(-int(n_frames) // int(max_frames)))


class CraneDrawing:
    """The crane's artists on one axes: rail, trolley, string, mass, reference point, trail.

    Parameters
    ----------
    ax:
        The axes to draw on (its limits are set by :meth:`set_limits`).
    robot_height:
        Height of the rail.
    trolley_width:
        Width of the trolley rectangle in metres.
    mass_columns, robot_columns:
        The view: the state columns drawn along the axes' x and y for the mass and for the
        robot; a robot column ``None`` is the rail height (a side view, with the rail drawn).
        Default: the planar crane, ``(xm, ym)`` and ``(xr, rail)``.
    labels:
        The axis labels.
    """

    def __init__(self, ax: Axes, robot_height: float, *, trolley_width: float = 0.12,
                 mass_columns: tuple[int, int] = (XM, YM),
                 robot_columns: tuple[int, int | None] = (XR, None),
                 labels: tuple[str, str] = ("x [m]", "y [m]")) -> None:
        require("matplotlib", "plot", "the crane drawing")
        from matplotlib.patches import Rectangle

        self.ax = ax
        self.robot_height = float(robot_height)
        self.trolley_width = float(trolley_width)
        self.trolley_height = 0.5 * self.trolley_width
        self.mass_columns = mass_columns
        self.robot_columns = robot_columns
        self.side_view = robot_columns[1] is None
        if not self.side_view:  # seen from above: the robot is a small square, no rail
            self.trolley_width *= 0.5
            self.trolley_height = self.trolley_width
        self.rail = (ax.axhline(self.robot_height, color="0.25", linewidth=2.0, zorder=1)
                     if self.side_view else None)
        self.trolley = Rectangle(
            (-0.5 * self.trolley_width, self.robot_height - 0.5 * self.trolley_height),
            self.trolley_width, self.trolley_height, facecolor="tab:gray", edgecolor="k", zorder=4,
        )
        ax.add_patch(self.trolley)
        (self.ref_line,) = ax.plot([], [], ":", color="k", linewidth=1.0, zorder=2,
                                   label="reference")
        (self.trail,) = ax.plot([], [], "-", color="tab:blue", linewidth=1.2, zorder=2,
                                label="mass path")
        (self.string,) = ax.plot([], [], "-", color="k", linewidth=1.0, zorder=3)
        (self.mass,) = ax.plot([], [], "o", color="tab:red", markersize=10, zorder=5,
                               label="mass")
        (self.target,) = ax.plot([], [], "x", color="tab:green", markersize=9, mew=2, zorder=6,
                                 label="reference point")
        self.text = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.grid(True, alpha=0.3)

    def set_limits(self, xs: ArrayLike, ys: ArrayLike, margin: float = 0.15) -> None:
        """Fit the view to the points ``xs, ys`` plus the rail, with ``margin`` metres."""
        xa = np.asarray(xs, dtype=float)
        ya = np.asarray(ys, dtype=float)
        x0 = float(np.nanmin(xa)) - margin - self.trolley_width
        x1 = float(np.nanmax(xa)) + margin + self.trolley_width
        y0 = float(np.nanmin(ya)) - margin
        y1 = float(np.nanmax(ya)) + margin
        if self.side_view:
            y1 = max(y1, self.robot_height + self.trolley_height + margin)
        self.ax.set_xlim(x0, x1)
        self.ax.set_ylim(y0, y1)

    def set_reference_curve(self, xs: ArrayLike, ys: ArrayLike) -> None:
        """Draw the whole reference curve (dotted)."""
        self.ref_line.set_data(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float))

    def moving_artists(self) -> list[Artist]:
        """The artists :meth:`update` changes (for blitting)."""
        return [self.trolley, self.string, self.mass, self.target, self.trail, self.text]

    def update(
        self,
        state: ArrayLike,
        *,
        target: ArrayLike | None = None,
        trail_xy: tuple[ArrayLike, ArrayLike] | None = None,
        label: str = "",
    ) -> list[Artist]:
        """Move the artists to ``state`` (a state vector, e.g. [xm, ym, xr, r, ...]); return
        the changed artists. ``target`` and ``trail_xy`` are in the view's coordinates."""
        s = np.asarray(state, dtype=float)
        xm, ym = float(s[self.mass_columns[0]]), float(s[self.mass_columns[1]])
        a, b = self.robot_columns
        xr = float(s[a])
        yr = self.robot_height if b is None else float(s[b])
        self.trolley.set_x(xr - 0.5 * self.trolley_width)
        self.trolley.set_y(yr - 0.5 * self.trolley_height)
        self.string.set_data([xr, xm], [yr, ym])
        self.mass.set_data([xm], [ym])
        if target is not None:
            tg = np.asarray(target, dtype=float)
            self.target.set_data([float(tg[0])], [float(tg[1])])
        if trail_xy is not None:
            self.trail.set_data(np.asarray(trail_xy[0]), np.asarray(trail_xy[1]))
        self.text.set_text(label)
        return self.moving_artists()


def animate_crane(
    result: Any,
    path: str | Path | None = None,
    *,
    stride: int | None = None,
    max_frames: int = 120,
    fps: float | None = None,
    robot_height: float | None = None,
    figsize: tuple[float, float] = (6.0, 4.8),
    dpi: int = 72,
    title: str | None = None,
) -> FuncAnimation:
    """Animate a closed-loop run and optionally save it.

    Parameters
    ----------
    result:
        A run with ``t`` (L+1,), ``X`` (L+1, nx) and ``X_ref`` (L+1, nx) of a crane
        (:func:`craneopt.systems.run_layout`): the planar crane in its plane, the spatial one
        in a top and a side view.
    path:
        Save to this file (``.gif`` or ``.mp4``; see :func:`save_animation`).
    stride:
        Draw every ``stride``-th state (default: :func:`auto_stride` with ``max_frames``).
    fps:
        Frames per second of the saved file; default real time, ``1 / (stride · dt)``.
    robot_height:
        Rail height; by default inferred from the states.

    Returns
    -------
    The ``FuncAnimation`` (its figure is ``anim._fig``; it is not registered with pyplot;
    ``anim.drawings`` the :class:`CraneDrawing` of each view).
    The saved path, if any, is in ``anim.saved_path`` (it may end in ``.gif`` when MP4 was
    asked for and ffmpeg is missing).
    """
    require("matplotlib", "plot", "the crane animation")
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    t = np.asarray(result.t, dtype=float)
    X = np.asarray(result.X, dtype=float)
    Xr = np.asarray(result.X_ref, dtype=float)
    if X.ndim != 2 or len(X) != len(t):
        raise ValueError(f"result.X must have shape (len(t), nx), got {X.shape} with len(t)={len(t)}")
    lay = run_layout(result)
    nd = lay.nd
    if stride is None:
        stride = auto_stride(len(t), max_frames)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride!r}")
    frames = list(range(0, len(t), stride))
    if frames[-1] != len(t) - 1:
        frames.append(len(t) - 1)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.1
    if fps is None:
        fps = 1.0 / (stride * dt) if dt > 0 else 10.0
    h0 = robot_height if robot_height is not None else infer_robot_height(X, lay)

    # views: (mass columns, robot columns): the side view (x, vertical), and the top view
    # (x, y) when the mass moves in two horizontal directions (the spatial crane)
    views: list[tuple[tuple[int, int], tuple[int, int | None]]] = [((0, nd - 1), (nd, None))]
    if nd - 1 > 1:
        views.insert(0, ((0, 1), (nd, nd + 1)))
        figsize = (figsize[0] * 1.8, figsize[1])
    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    drawings: list[CraneDrawing] = []
    for i, (mc, rc) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1)
        names = (_axis_name(lay.state_names[mc[0]]), _axis_name(lay.state_names[mc[1]]))
        d = CraneDrawing(ax, h0, mass_columns=mc, robot_columns=rc,
                         labels=(f"{names[0]} [m]", f"{names[1]} [m]"))
        d.set_reference_curve(Xr[:, mc[0]], Xr[:, mc[1]])
        robot_x = X[:, rc[0]]
        robot_y = X[:, rc[1]] if rc[1] is not None else np.empty(0)
        d.set_limits(np.concatenate([X[:, mc[0]], robot_x, Xr[:, mc[0]]]),
                     np.concatenate([X[:, mc[1]], robot_y, Xr[:, mc[1]]]))
        if len(views) > 1:
            ax.set_title("Top view" if rc[1] is not None else "Side view", fontsize="small")
        drawings.append(d)
    drawing = drawings[0]
    fig.legend(*drawing.ax.get_legend_handles_labels(), loc="outside lower center", ncols=4,
               fontsize="x-small")
    freq = getattr(result, "freq", None)
    name = "Planar crane" if len(views) == 1 else "Spatial crane"
    what = title or (name + (f", {float(freq):g} Hz RHC" if freq else ""))
    if len(drawings) == 1:
        drawing.ax.set_title(what)
    else:
        fig.suptitle(what)

    def draw(k: int) -> list[Artist]:
        out: list[Artist] = []
        for d in drawings:
            a, b = d.mass_columns
            out += d.update(X[k], target=(Xr[k, a], Xr[k, b]),
                            trail_xy=(X[: k + 1, a], X[: k + 1, b]),
                            label=f"t = {t[k]:5.2f} s" if d is drawing else "")
        return out

    def init() -> list[Artist]:
        return draw(0)

    anim = FuncAnimation(fig, draw, frames=frames, init_func=init, interval=1000.0 / fps,
                         blit=False, repeat=False)
    anim.fps = fps  # type: ignore[attr-defined]
    anim.drawings = drawings  # type: ignore[attr-defined]
    anim.saved_path = None  # type: ignore[attr-defined]

    def render_gif(p: Path, gif_fps: float) -> Path:
        # fast path: draw the static background once and blit the moving artists
        moving = [a for d in drawings for a in d.moving_artists()]
        return _render_gif_blit(fig, moving, draw, frames, p, gif_fps)

    anim._craneopt_render_gif = render_gif  # type: ignore[attr-defined]
    if path is not None:
        anim.saved_path = save_animation(anim, path, fps=fps, dpi=dpi)  # type: ignore[attr-defined]
    return anim


def _render_gif_blit(fig: Figure, moving: list[Artist], draw: Any, frames: list[int],
                     path: Path, fps: float) -> Path:
    """Write a GIF by blitting: the static part is rendered once, the moving artists per frame.

    Much faster than ``FuncAnimation.save`` (which redraws, and re-lays-out, the whole figure
    for every frame); the frames are identical to a full redraw up to anti-aliasing.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas: Any = FigureCanvasAgg(fig)
    draw(frames[0])
    canvas.draw()  # lay out once (constrained layout), with the artists at frame 0
    fig.set_layout_engine("none")
    for a in moving:
        a.set_animated(True)
    try:
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        images = []
        palette: Any = None
        for k in frames:
            canvas.restore_region(background)
            for a in draw(k):
                a.axes.draw_artist(a) if a.axes is not None else fig.draw_artist(a)
            rgba = np.asarray(canvas.buffer_rgba())
            rgb = Image.fromarray(rgba[..., :3].copy())
            if palette is None:  # one shared palette: small frame-to-frame deltas in the GIF
                palette = rgb.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
            images.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    finally:
        for a in moving:
            a.set_animated(False)
    path.parent.mkdir(parents=True, exist_ok=True)
    duration_ms = max(20, int(round(1000.0 / fps)))
    images[0].save(path, save_all=True, append_images=images[1:], duration=duration_ms, loop=0,
                   optimize=False)
    return path


def save_animation(anim: FuncAnimation, path: str | Path, *, fps: float | None = None,
                   dpi: int = 72) -> Path:
    """Save ``anim`` as GIF (Pillow) or MP4 (ffmpeg); returns the path actually written.

    A ``.mp4`` path without ffmpeg on PATH is written as GIF next to it (same stem, with a
    warning). Any other suffix than ``.gif``/``.mp4`` raises ``ValueError``. GIFs of
    :func:`animate_crane` animations are rendered by blitting (the static part once), others
    with matplotlib's ``PillowWriter``.
    """
    require("matplotlib", "plot", "saving an animation")
    from matplotlib.animation import FFMpegWriter, PillowWriter

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation path must end in .gif or .mp4, got {str(path)!r}")
    if fps is None:
        fps = float(getattr(anim, "fps", 10.0))
    p.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4" and not ffmpeg_available():
        warnings.warn(f"ffmpeg not found; writing {p.with_suffix('.gif')} instead of {p}",
                      RuntimeWarning, stacklevel=2)
        p, suffix = p.with_suffix(".gif"), ".gif"
    fast = getattr(anim, "_craneopt_render_gif", None)
    if suffix == ".gif" and fast is not None:
        out: Path = fast(p, fps)
        return out
    writer: Any
    if suffix == ".mp4":
        writer = FFMpegWriter(fps=max(1, round(fps)))
    else:
        writer = PillowWriter(fps=max(1, round(fps)))
    anim.save(str(p), writer=writer, dpi=dpi)
    return p


def figure_of(anim: FuncAnimation) -> Figure:
    """The figure an animation draws on."""
    fig: Figure = anim._fig  # type: ignore[attr-defined]
    return fig


def animate_frames(
    system: Any,
    result: Any,
    path: str | Path | None = None,
    *,
    view: Any = "auto",
    stride: int | None = None,
    max_frames: int = 120,
    fps: float | None = None,
    figsize: tuple[float, float] = (6.0, 4.8),
    dpi: int = 72,
    title: str | None = None,
) -> FuncAnimation:
    """Animate a closed-loop run of a :class:`craneopt.frames.System`: its frame tree (each
    frame joined to its parent, masses as dots, Distance constraints dashed), the masses'
    trails and their reference positions.

    ``result`` has ``t (L+1,)``, ``X (L+1, nx)`` and optionally ``X_ref``; ``view`` as in
    :func:`craneopt.plotting.frame_tree_views` (one panel per pair of world axes); the other
    arguments as for :func:`animate_crane` (the saved path is in ``anim.saved_path``).
    """
    require("matplotlib", "plot", "the frame-tree animation")
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    from .plotting import _tree_positions, _tree_segments, frame_tree_views

    P, P_ref, t_opt = _tree_positions(system, result)
    t = t_opt if t_opt is not None else np.arange(P.shape[0], dtype=float)
    if len(t) != P.shape[0]:
        raise ValueError(f"result.X must have len(t) = {len(t)} rows, got {P.shape[0]}")
    views = frame_tree_views(P, view)
    parents, heavy, pairs, masses = _tree_segments(system)
    if stride is None:
        stride = auto_stride(len(t), max_frames)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride!r}")
    frames = list(range(0, len(t), stride))
    if frames[-1] != len(t) - 1:
        frames.append(len(t) - 1)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.1
    if fps is None:
        fps = 1.0 / (stride * dt) if dt > 0 else 10.0
    fig = Figure(figsize=(figsize[0] * (1 + 0.8 * (len(views) - 1)), figsize[1]), dpi=dpi,
                 layout="constrained")
    n = P.shape[1]
    allP = P if P_ref is None else np.concatenate([P, P_ref], axis=0)
    panels: list[dict[str, Any]] = []
    for j, (a, b) in enumerate(views):
        ax = fig.add_subplot(1, len(views), j + 1)
        xs = np.concatenate([allP[:, :, a].ravel(), [0.0]])
        ys = np.concatenate([allP[:, :, b].ravel(), [0.0]])
        span = max(float(np.ptp(xs)), float(np.ptp(ys)), 1e-3)
        m = 0.1 * span
        ax.set_xlim(float(xs.min()) - m, float(xs.max()) + m)
        ax.set_ylim(float(ys.min()) - m, float(ys.max()) + m)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"{'xyz'[a]} [m]")
        ax.set_ylabel(f"{'xyz'[b]} [m]")
        ax.grid(True, alpha=0.3)
        ax.plot([0.0], [0.0], "k+", ms=8)
        if P_ref is not None:
            for i in heavy:
                ax.plot(P_ref[:, i, a], P_ref[:, i, b], "--", color="tab:red", lw=0.8, alpha=0.6,
                        label="reference" if i == heavy[0] else None)
        links = [ax.plot([], [], "-", color="0.3", lw=1.6)[0] for _ in range(n)]
        dists = [ax.plot([], [], "--", color="tab:green", lw=1.0)[0] for _ in pairs]
        trails = [ax.plot([], [], "-", color="tab:blue", lw=0.8, alpha=0.6)[0] for _ in heavy]
        dots = ax.scatter(np.zeros(len(heavy)), np.zeros(len(heavy)), color="tab:blue", zorder=3,
                          s=(30.0 + 120.0 * masses[heavy] / max(float(masses.max()), 1e-300))
                          if heavy else None, edgecolors="k", linewidths=0.5, label="masses")
        target = ax.plot([], [], "x", color="tab:red", ms=7)[0]
        label = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize="small")
        if len(views) > 1:
            ax.set_title(f"{'xyz'[a]}{'xyz'[b]} view", fontsize="small")
        panels.append({"ab": (a, b), "links": links, "dists": dists, "trails": trails,
                       "dots": dots, "target": target, "label": label})
    freq = getattr(result, "freq", None)
    what = title or ("Frames system" + (f", {float(freq):g} Hz RHC" if freq else ""))
    fig.suptitle(what)

    def draw(k: int) -> list[Artist]:
        out: list[Artist] = []
        for pn in panels:
            a, b = pn["ab"]
            for i, ln in enumerate(pn["links"]):
                p0 = np.zeros(3) if parents[i] < 0 else P[k, parents[i]]
                ln.set_data([p0[a], P[k, i, a]], [p0[b], P[k, i, b]])
            for (f1, f2), ln in zip(pairs, pn["dists"]):
                ln.set_data([P[k, f1, a], P[k, f2, a]], [P[k, f1, b], P[k, f2, b]])
            for i, ln in zip(heavy, pn["trails"]):
                ln.set_data(P[: k + 1, i, a], P[: k + 1, i, b])
            if heavy:
                pn["dots"].set_offsets(np.column_stack([P[k, heavy, a], P[k, heavy, b]]))
            if P_ref is not None and heavy:
                pn["target"].set_data(P_ref[k, heavy, a], P_ref[k, heavy, b])
            pn["label"].set_text(f"t = {t[k]:5.2f} s" if pn is panels[0] else "")
            out += [*pn["links"], *pn["dists"], *pn["trails"], pn["dots"], pn["target"],
                    pn["label"]]
        return out

    anim = FuncAnimation(fig, draw, frames=frames, init_func=lambda: draw(0),
                         interval=1000.0 / fps, blit=False, repeat=False)
    anim.fps = fps  # type: ignore[attr-defined]
    anim.saved_path = None  # type: ignore[attr-defined]
    moving = draw(0)

    def render_gif(p: Path, gif_fps: float) -> Path:
        return _render_gif_blit(fig, moving, draw, frames, p, gif_fps)

    anim._craneopt_render_gif = render_gif  # type: ignore[attr-defined]
    if path is not None:
        anim.saved_path = save_animation(anim, path, fps=fps, dpi=dpi)  # type: ignore[attr-defined]
    return anim
