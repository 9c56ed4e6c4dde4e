"""Fast GIF/MP4 animations of a planar trajectory.

:func:`animate` uses matplotlib's blitting: the static
background (axes, grid, the whole path drawn faintly, the start marker, the title) is rendered
once with ``canvas.draw()`` and saved with ``copy_from_bbox``. Each frame restores it, moves the
few animated artists (one polygon collection holding body, heading arrow and wheels, and the
newest piece of the trail), draws only those with ``ax.draw_artist`` and takes the canvas's
RGBA buffer. Two further steps keep the per-frame cost at the robot's size rather than the
image's:

* the trail is drawn incrementally into the saved background (each frame adds the segment
  since the previous one), and the time label is pasted from characters rendered once —
  text is the most expensive artist;
* GIF frames are quantised with **one** palette computed once (exact copies of the most
  common colours of a sample frame plus a median cut of the rest) through a lookup table on
  the full 24-bit colour, so palette colours such as the white background stay exact; only
  the rectangles that can have changed (robot, new trail segment, label) are looked up, and
  pixels equal to the previous frame's are stored transparent, which Pillow's LZW packs well.

MP4 frames are piped raw to ``ffmpeg``. Every pose is computed up front from the trajectory
(interpolated, vectorised): nothing here runs physics.

Timing: frames are sampled at evenly spaced times from the first to the last finite sample,
``n = min(max_frames, round(T·fps) + 1)`` of them, shown at ``fps``. When ``max_frames``
does not bind, the animation plays in real time; otherwise it is sped up by
``time_scale = T·fps / (n − 1)`` (reported in the result, and in the title when it
differs from 1 by more than 2 %). GIF frame delays are whole centiseconds, so prefer an
``fps`` that divides 100 (10, 20, 25, 50).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ._writers import write_gif, write_mp4
from .draw import COLORS, RobotDrawing, frame_polygons, sample_poses, wheel_steering_from_trajectory

if TYPE_CHECKING:
    from ..sim.trajectory import Trajectory

__all__ = ["Animation", "animate"]

# Axes margins in pixels (left, bottom, right, top) at dpi 100; scaled with dpi.
_MARGINS = (70, 44, 14, 26)
_TRAIL_MAX = 2000          # trail points kept (longer paths are thinned for the trail)


@dataclass(frozen=True)
class Animation:
    """What :func:`animate` wrote.

    Attributes
    ----------
    path: the file written.
    fmt: ``"gif"`` or ``"mp4"``.
    n_frames: number of frames; ``times`` (n_frames,) [s]: the trajectory time of each.
    fps: frames per second of playback; ``time_scale``: simulated seconds per played second.
    size: ``(width, height)`` in pixels.
    extent: ``(xmin, xmax, ymin, ymax)`` [m] of the axes (equal scale in x and y).
    axes_box: ``(left, top, right, bottom)`` of the axes in pixels, origin top-left.
    """

    path: Path
    fmt: str
    n_frames: int
    times: np.ndarray
    fps: float
    time_scale: float
    size: tuple[int, int]
    extent: tuple[float, float, float, float]
    axes_box: tuple[float, float, float, float]

    def to_pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """World point(s) ``(x, y)`` [m] → ``(column, row)`` pixel coordinates (floats, origin
        at the top-left corner of the image; the pixel is ``int(column), int(row)``)."""
        xmin, xmax, ymin, ymax = self.extent
        left, top, right, bottom = self.axes_box
        col = left + (np.asarray(x, dtype=float) - xmin) / (xmax - xmin) * (right - left)
        row = top + (ymax - np.asarray(y, dtype=float)) / (ymax - ymin) * (bottom - top)
        return col, row


def _frame_times(t: np.ndarray, fps: float, max_frames: int) -> tuple[np.ndarray, float]:
    t0, t1 = float(t.min()), float(t.max())
    T = t1 - t0
    if T <= 0:
        return np.array([t0]), 1.0
    n = max(2, min(int(max_frames), int(round(T * fps)) + 1))
    if max_frames < 2:
        n = 1
    times = np.linspace(t0, t1, n)
    scale = T * fps / (n - 1) if n > 1 else 1.0
    return times, scale


def _limits(xs, ys, pad, box_w, box_h):
    """Equal-scale limits holding the points padded by ``pad``, fitted to a box of pixels."""
    xmin, xmax = float(np.min(xs)) - pad, float(np.max(xs)) + pad
    ymin, ymax = float(np.min(ys)) - pad, float(np.max(ys)) + pad
    w, h = xmax - xmin, ymax - ymin
    if w / box_w > h / box_h:            # x is the tight direction: widen y
        extra = w * box_h / box_w - h
        ymin, ymax = ymin - extra / 2, ymax + extra / 2
    else:
        extra = h * box_w / box_h - w
        xmin, xmax = xmin - extra / 2, xmax + extra / 2
    return xmin, xmax, ymin, ymax


def _map_axes(width: int, height: int, dpi: float, margins, xs, ys, pad: float):
    """The static frame of a world-view animation: figure, Agg canvas and equal-scale axes.

    ``margins`` = ``(left, bottom, right, top)`` [px]; the axes hold the points ``xs, ys``
    [m] padded by ``pad`` [m], labelled and gridded. Returns ``(fig, canvas, ax, (xmin,
    xmax, ymin, ymax))``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ml, mb, mr, mt = margins
    fig = Figure(figsize=((width + 0.01) / dpi, (height + 0.01) / dpi), dpi=dpi,
                 facecolor="white")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((ml / width, mb / height, (width - ml - mr) / width,
                       (height - mb - mt) / height))
    lim = _limits(xs, ys, pad, width - ml - mr, height - mb - mt)
    ax.set_xlim(lim[0], lim[1])
    ax.set_ylim(lim[2], lim[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="#e3e3e3", lw=0.8)
    ax.set_axisbelow(True)
    return fig, canvas, ax, lim


def _resolve_fmt(path: Path, fmt: str | None) -> str:
    if fmt is None:
        fmt = path.suffix.lower().lstrip(".")
        if fmt not in ("gif", "mp4"):
            raise InputError(f"cannot tell the format from {path.name!r}; use a .gif or .mp4 "
                             "suffix or pass fmt='gif' or fmt='mp4'", "argument path")
    if fmt not in ("gif", "mp4"):
        raise InputError(f"fmt = {fmt!r}; expected 'gif' or 'mp4'", "argument fmt")
    return fmt


class _TimeLabel:
    """The per-frame ``t = …  s`` label, pasted from pre-rendered character cells.

    Text is the costliest artist to draw (≈ 1.4 ms a frame, measured), so the
    label is drawn by matplotlib only while building: ``t =`` and ``s`` are static text in
    the background; each character of ``" 0123456789.-"`` is rendered once, centred in a
    cell of whole pixels, and copied. Per frame the number's characters are pasted into the
    canvas buffer (a few small array copies). The label sits in the top margin, right of
    the title, where nothing moves, so the cells' background is always the figure's.
    """

    CHARS = " 0123456789.-"

    def __init__(self, fig, canvas, times: np.ndarray, right: float, baseline: float,
                 floor: float, fontsize: float):
        from matplotlib.font_manager import FontProperties

        self.dec = _decimals(times)
        self.width = max(len(f"{v:.{self.dec}f}") for v in (times.min(), times.max()))
        self.fig, self.canvas = fig, canvas
        prop = FontProperties(family="monospace", size=fontsize)
        renderer = canvas.get_renderer()
        w1 = renderer.get_text_width_height_descent("0", prop, ismath=False)[0]
        w9 = renderer.get_text_width_height_descent("0" * 9, prop, ismath=False)[0]
        self.cell = cell = max(2, int(round((w9 - w1) / 8)))
        h = int(math.ceil(fontsize * fig.dpi / 72))
        H = int(round(fig.bbox.height))
        suffix_w = 2 * cell
        self.x0 = int(round(right)) - suffix_w - self.width * cell   # left of the first cell
        # rows of the band, kept above ``floor`` (the axes' top edge) so no moving artist
        # is ever covered by a pasted cell
        top = max(0, H - int(baseline) - h - 2)
        self.rows = slice(top, max(top + 1, min(H - int(math.ceil(floor)),
                                                H - int(baseline) + h // 2 + 2)))
        kw = dict(fontproperties=prop, transform=None, va="baseline")
        fig.text(self.x0 - 0.8 * cell, baseline, "t =", ha="right", **kw)
        fig.text(self.x0 + self.width * cell + 0.6 * cell, baseline, "s", ha="left", **kw)
        self._probe = fig.text(self.x0 + cell / 2, baseline, "", ha="center", animated=True,
                               **kw)
        self.tiles: dict[str, np.ndarray] = {}
        self.shown = ""

    def build(self, background) -> None:
        """Render every character once over ``background`` (call after ``canvas.draw()``)."""
        buf = np.asarray(self.canvas.buffer_rgba())
        for ch in self.CHARS:
            self.canvas.restore_region(background)
            self._probe.set_text(ch)
            self.fig.draw_artist(self._probe)
            self.tiles[ch] = buf[self.rows, self.x0:self.x0 + self.cell].copy()
        self.canvas.restore_region(background)

    def paste(self, t: float) -> None:
        """Write ``t`` [s] into the canvas buffer (after ``restore_region``)."""
        buf = np.asarray(self.canvas.buffer_rgba())
        text = f"{t:>{self.width}.{self.dec}f}"
        for j, ch in enumerate(text):
            x = self.x0 + j * self.cell
            buf[self.rows, x:x + self.cell] = self.tiles[ch]


def animate(traj: Trajectory, drawing: RobotDrawing, path: str | Path, *, fps: float = 20,
            max_frames: int | None = 200, steer_columns: Sequence[str] | None = None,
            size: tuple[int, int] = (640, 480), fmt: str | None = None, trail: bool = True,
            progress: Callable[[int, int], object] | None = None, dpi: float = 100,
            optimize: bool = True, title: str | None = None) -> Animation:
    """Animate a planar trajectory (columns ``x``, ``y``, ``theta``) to a GIF or MP4 file.

    Parameters
    ----------
    traj: the trajectory; non-finite samples (a failed run's tail) are left out.
    drawing: how to draw the robot (:func:`~wmrsim.viz.draw.drawing_from_robot`, ...).
    path: output file, written whole or not at all (temporary file + rename).
    fps: playback frames per second.
    max_frames: cap on the number of frames (``None``: no cap); when it binds the animation
        is sped up, see the module docstring. Default 200.
    steer_columns: trajectory columns [rad or deg] with one steering value per group (see
        :func:`~wmrsim.viz.draw.wheel_steering_from_trajectory`; ``None``: the drawing's
        steering names if present, else zero steering).
    size: ``(width, height)`` in pixels. ``dpi`` sets the scale of fonts and lines.
    fmt: ``"gif"`` or ``"mp4"``; ``None``: from the suffix of ``path``. MP4 (H.264) needs
        ``ffmpeg`` on ``PATH`` (:class:`InputError` otherwise, before any work).
    trail: draw the path travelled so far in colour (the full path is always drawn faintly).
    progress: called as ``progress(frame_index, n_frames)`` after each frame.
    optimize: store each GIF frame as its change from the previous one (unchanged pixels
        transparent): files about half the size at almost no cost.
    title: text above the axes (default: the drawing's name and the model).

    Returns an :class:`Animation` (frame times, time scale, axes extent and a pixel mapping).
    The axes show the whole path's bounding box plus the robot's size, at equal scale.
    A 100-frame 640 × 480 GIF of a five-wheel omni robot takes ≈ 0.5 s (≈ 1 s including the
    first import of matplotlib) on a 2-core machine.

    Example (2 s along x at 10 fps: 21 frames in real time)::

        >>> import pathlib, tempfile
        >>> import numpy as np
        >>> from wmrsim import Trajectory
        >>> from wmrsim.viz.draw import unicycle_drawing
        >>> t = np.linspace(0.0, 2.0, 21)
        >>> traj = Trajectory(t, np.column_stack([t, 0 * t, 0 * t]), np.zeros((21, 0)),
        ...                   np.zeros((21, 0)), ("x", "y", "theta"), ("m", "m", "rad"), (), ())
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "line.gif"
        >>> a = animate(traj, unicycle_drawing(), out, fps=10, size=(320, 240))
        >>> a.n_frames, a.time_scale, out.exists()
        (21, 1.0, True)
    """
    p = Path(path)
    fmt = _resolve_fmt(p, fmt)
    ffmpeg = None
    if fmt == "mp4":
        ffmpeg = shutil.which("ffmpeg")
        if ffmpeg is None:
            raise InputError("fmt='mp4' needs the ffmpeg program on PATH, and none was found; "
                             "install ffmpeg (e.g. apt-get install ffmpeg) or write a GIF "
                             "(fmt='gif')", "argument fmt")
    for name, v in (("fps", fps), ("dpi", dpi)):
        try:
            ok = math.isfinite(float(v)) and float(v) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"{name} = {v!r}; expected a number > 0", f"argument {name}")
    fps, dpi = float(fps), float(dpi)
    if max_frames is None:
        max_frames = 10**9
    if not (isinstance(max_frames, int | np.integer) and max_frames >= 1):
        raise InputError(f"max_frames = {max_frames!r}; expected an integer >= 1 or None",
                         "argument max_frames")
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"size = {size!r}; expected (width, height) in pixels",
                         "argument size") from None
    sc = dpi / 100.0
    ml, mb, mr, mt = (m * sc for m in _MARGINS)
    if width - ml - mr < 40 or height - mb - mt < 40:
        raise InputError(f"size = {size!r}; at dpi {dpi:g} the axes need at least "
                         f"{int(ml + mr + 40)} × {int(mb + mt + 40)} pixels", "argument size")
    if fmt == "mp4" and (width % 2 or height % 2):
        raise InputError(f"size = {size!r}; H.264 needs even width and height", "argument size")

    # ---- everything that moves, computed up front ------------------------------------------
    full = sample_poses(traj)                             # (m, 3) finite samples
    t_fin = _finite_times(traj)
    times, time_scale = _frame_times(t_fin, float(fps), int(max_frames))
    n = len(times)
    poses = sample_poses(traj, times)
    steer = wheel_steering_from_trajectory(drawing, traj, steer_columns, times)
    polys = frame_polygons(drawing, poses, steer)
    ghost = _reference_ghost(traj, drawing, times)  # a closed loop's reference, outlined
    if ghost is not None:
        k = polys.verts.shape[1]
        polys = dataclasses.replace(polys, verts=np.concatenate([polys.verts, ghost], axis=1),
                                    wheels=polys.wheels + (slice(k, k + ghost.shape[1]),))
    step = max(1, math.ceil(len(t_fin) / _TRAIL_MAX))
    tr_t, tr_x, tr_y = t_fin[::step], full[::step, 0], full[::step, 1]
    cut = np.searchsorted(tr_t, times, side="right")

    # ---- figure and static background ------------------------------------------------------
    from matplotlib.collections import PolyCollection

    pad = drawing.extent * 1.08 + 0.02 * max(np.ptp(full[:, 0]), np.ptp(full[:, 1]), 1e-9)
    fig, canvas, ax, (xmin, xmax, ymin, ymax) = _map_axes(width, height, dpi, (ml, mb, mr, mt),
                                                          full[:, 0], full[:, 1], pad)
    ax.plot(full[:, 0], full[:, 1], color=COLORS["path"], lw=1.2, zorder=1)
    ax.plot(full[0, 0], full[0, 1], "o", color=COLORS["start"], ms=5, zorder=1)
    if title is None:
        title = " · ".join(v for v in (drawing.name, traj.model) if v)
    if abs(time_scale - 1) > 0.02:
        title = f"{title}   (playback ×{time_scale:.3g})".strip()
    if title:
        ax.set_title(title, fontsize=10, loc="left")

    kinds = ["body"] + (["arrow"] if polys.arrow is not None else []) + [
        w.kind for w in drawing.wheels]
    faces = [COLORS["body_face"] if k == "body" else COLORS[k] for k in kinds]
    edges = [COLORS["body_edge"] if k == "body" else COLORS["arrow"] if k == "arrow"
             else COLORS["wheel_edge"] for k in kinds]
    if ghost is not None:
        faces.append((0.0, 0.0, 0.0, 0.0))
        edges.append((0.35, 0.35, 0.35, 0.9))
        ax.plot(traj["ref_x"], traj["ref_y"], "--", color="0.55", lw=0.9, zorder=1)
    robot_art = PolyCollection(polys.polygons(0), facecolors=faces, edgecolors=edges,
                               linewidths=0.8, animated=True, zorder=3)
    ax.add_collection(robot_art, autolim=False)
    (trail_art,) = ax.plot([], [], color=COLORS["trail"], lw=1.6, animated=True, zorder=2)
    bb = ax.bbox
    label, background = _static_background(fig, canvas, ax, times, sc)
    axes_box, robot_rects, to_px = _pixel_map(bb, height, (xmin, xmax, ymin, ymax),
                                              polys.verts[..., 0], polys.verts[..., 1],
                                              2 + 0.8 * dpi / 72)
    renderer = _Renderer(
        canvas=canvas, ax=ax, background=background, robot=robot_art, trail=trail_art,
        label=label, polys=polys, poses=poses, times=times, cut=cut, tr_x=tr_x, tr_y=tr_y,
        full=full, show_trail=trail, robot_rects=robot_rects, axes_box=axes_box,
        to_px=to_px, trail_pad=2 + 1.6 * dpi / 72, size=(width, height),
    )
    return _encode(p, fmt, renderer, n, times, fps, time_scale, (width, height),
                   (xmin, xmax, ymin, ymax), axes_box, optimize, progress, ffmpeg)



def _reference_ghost(traj: Trajectory, drawing: RobotDrawing, times):
    """(n_frames, V, 2) outline of the robot's body at a closed loop's reference pose
    (columns ``ref_x``, ``ref_y``, ``ref_theta``) at each frame time, or None."""
    if not all(c in traj.derived_names for c in ("ref_x", "ref_y", "ref_theta")):
        return None
    t = np.asarray(traj.t, float)
    cols = [np.asarray(traj[c], float) for c in ("ref_x", "ref_y", "ref_theta")]
    ok = np.isfinite(t) & np.all([np.isfinite(c) for c in cols], axis=0)
    if ok.sum() < 1:
        return None
    x, y = (np.interp(times, t[ok], c[ok]) for c in cols[:2])
    th = np.interp(times, t[ok], np.unwrap(cols[2][ok]))
    g = frame_polygons(drawing, np.column_stack([x, y, th]))
    return g.verts[:, g.body]


def _static_background(fig, canvas, ax, times, sc):
    """Draw the static frame once: ``(time label, background)`` for blitting (world views)."""
    bb = ax.bbox                                          # fixed by add_axes: no draw needed
    label = _TimeLabel(fig, canvas, times, right=bb.x1, baseline=bb.y1 + 7 * sc, floor=bb.y1,
                       fontsize=9)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    label.build(background)
    return label, background


def _pixel_map(bb, height, limits, vx, vy, edge):
    """World → pixel geometry of a fixed axes box ``bb`` in a ``height``-pixel image:
    ``(axes_box, robot_rects, to_px)``. ``vx``, ``vy``: (n_frames, k) vertex coordinates [m]
    of the moving artists per frame; ``edge`` [px] of margin (antialiasing + line width).
    ``robot_rects`` (n_frames, 4): each frame's dirty rectangle (top, bottom, left, right)."""
    xmin, xmax, ymin, ymax = limits
    sx, sy = (bb.x1 - bb.x0) / (xmax - xmin), (bb.y1 - bb.y0) / (ymax - ymin)
    axes_box = (bb.x0, height - bb.y1, bb.x1, height - bb.y0)
    robot_rects = np.column_stack([
        axes_box[1] + (ymax - vy.max(axis=1)) * sy - edge,
        axes_box[1] + (ymax - vy.min(axis=1)) * sy + edge,
        axes_box[0] + (vx.min(axis=1) - xmin) * sx - edge,
        axes_box[0] + (vx.max(axis=1) - xmin) * sx + edge,
    ])

    def to_px(x, y):
        return axes_box[0] + (x - xmin) * sx, axes_box[1] + (ymax - y) * sy

    return axes_box, robot_rects, to_px


def _encode(p, fmt, renderer, n, times, fps, time_scale, size, limits, axes_box, optimize,
            progress, ffmpeg) -> Animation:
    """Write the frames of ``renderer`` as GIF or MP4 and describe the result."""
    result = Animation(p, fmt, n, times, float(fps), float(time_scale), size, limits, axes_box)
    if fmt == "gif":
        write_gif(p, renderer, fps, optimize, progress)
    else:
        write_mp4(p, renderer, fps, progress, ffmpeg)
    return result


class _Renderer:
    """Draws frame after frame over the saved background; tracks what changed where.

    The trail is drawn incrementally: each frame adds the segment since the previous frame
    to a saved copy of the background (so per frame only the new segment is drawn, and the
    pixels that change are the robot's, the segment's and the label's). :meth:`frame` must
    be called for i = 0, 1, 2, ... in order (after :meth:`reset`). Rectangles are
    ``(row0, row1, col0, col1)`` integer pixel bounds, clipped to the axes.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)
        self.n = len(self.times)
        self.reset()

    def reset(self) -> None:
        self.canvas.restore_region(self.background)
        self.bg = self.background
        self.k = 0
        self.last = None

    def _rect(self, r0, r1, c0, c1) -> tuple[int, int, int, int]:
        left, top, right, bottom = self.axes_box
        return (max(int(top), int(math.floor(r0))), min(int(math.ceil(bottom)) + 1,
                                                        int(math.ceil(r1)) + 1),
                max(int(left), int(math.floor(c0))), min(int(math.ceil(right)) + 1,
                                                         int(math.ceil(c1)) + 1))

    @property
    def label_rect(self) -> tuple[int, int, int, int]:
        lb = self.label
        return (lb.rows.start, lb.rows.stop, lb.x0, lb.x0 + lb.width * lb.cell)

    def sample(self) -> np.ndarray:
        """Frame 0 with the whole trail drawn (every colour an animation uses), a copy."""
        self.canvas.restore_region(self.background)
        if self.show_trail:
            self.trail.set_data(self.full[:, 0], self.full[:, 1])
            self.ax.draw_artist(self.trail)
        self.robot.set_verts(self.polys.polygons(0))
        self.ax.draw_artist(self.robot)
        self.label.paste(self.times[0])
        out = np.asarray(self.canvas.buffer_rgba()).copy()
        self.reset()
        return out

    def frame(self, i: int, on_background=None):
        """Render frame ``i``; returns ``(rgba_buffer, robot_rect, trail_rect)``.

        ``on_background(rect)``, if given, is called once the new trail segment is in the
        background and before the robot is drawn (the buffer then shows the background).
        """
        self.canvas.restore_region(self.bg)
        trail_rect = None
        px, py = self.poses[i, 0], self.poses[i, 1]
        if self.show_trail:
            k = int(self.cut[i])
            sx = np.concatenate([[self.last[0]] if self.last else [], self.tr_x[self.k:k], [px]])
            sy = np.concatenate([[self.last[1]] if self.last else [], self.tr_y[self.k:k], [py]])
            self.k, self.last = k, (px, py)
            if len(sx) >= 2:
                self.trail.set_data(sx, sy)
                self.ax.draw_artist(self.trail)
                self.bg = self.canvas.copy_from_bbox(self.canvas.figure.bbox)
                c, r = self.to_px(sx, sy)
                pad = self.trail_pad
                trail_rect = self._rect(r.min() - pad, r.max() + pad, c.min() - pad,
                                        c.max() + pad)
                if on_background is not None:
                    on_background(trail_rect)
        self.robot.set_verts(self.polys.polygons(i))
        self.ax.draw_artist(self.robot)
        self.label.paste(self.times[i])
        return self.canvas.buffer_rgba(), self._rect(*self.robot_rects[i]), trail_rect


def _finite_times(traj: Trajectory) -> np.ndarray:
    t = np.asarray(traj.t, dtype=float)
    ok = np.isfinite(t)
    for c in ("x", "y", "theta"):
        ok &= np.isfinite(np.asarray(traj[c], dtype=float))
    return t[ok]


def _decimals(times: np.ndarray) -> int:
    if len(times) < 2:
        return 2
    dt = float(np.min(np.diff(times)))
    return int(min(3, max(1, math.ceil(-math.log10(dt)) if dt > 0 else 3)))
