"""Static plots of trajectories: path, poses, labelled columns, wheel speeds.

Every function takes an optional matplotlib ``Axes`` (``ax=``) and returns the
:class:`matplotlib.figure.Figure` it drew on. Without ``ax`` a new figure is made with
``matplotlib.figure.Figure`` and an Agg canvas — no pyplot, no display, no global backend
change — so plots work headless. Nothing here runs physics or calls ``plt.show()``;
:func:`save_figure` writes a file whole or not at all.

Example::

    >>> import numpy as np
    >>> fig = plot_poses(np.linspace(0, 1, 5), np.zeros(5), np.zeros(5))
    >>> fig.axes[0].get_xlabel()
    'x [m]'
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import atomic_write_bytes
from ..errors import InputError, suggest
from ..sim.trajectory import Trajectory
from .draw import (
    COLORS,
    RobotDrawing,
    frame_polygons,
    sample_poses,
    wheel_steering_from_trajectory,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["preload", "new_figure", "plot_path", "plot_poses", "plot_columns", "plot_wheel_speeds",
           "save_figure", "render_generic", "generic_figure", "generic_skip_reason",
           "finish_figure", "legend_outside", "plot_lines", "quantity_label", "Skipped",
           "LINESTYLES"]

#: Line styles given in turn to series that lie on top of an earlier one (the first series
#: of a group is solid), so that identical curves stay visible.
LINESTYLES = ("--", ":", "-.", (0, (3, 1, 1, 1, 1, 1)))

#: Generic names of the quantities of a unit, for axes with more than three columns.
UNIT_QUANTITIES = {"m": "position", "rad": "angle", "m/s": "speed", "rad/s": "angular rate",
                   "rad/s^2": "angular acceleration", "m/s^2": "acceleration", "N": "force",
                   "N m": "torque", "W": "power", "J": "energy", "s": "time", "": "value"}


@dataclass(frozen=True)
class Skipped:
    """A figure that was not drawn because it would be empty or meaningless; ``reason``
    (a short sentence) is reported in the run's ``meta.json`` (``plots_skipped``) and
    summary line instead of writing an empty figure."""

    reason: str


def preload() -> None:
    """Import and warm up what drawing and saving a figure needs, so that the next figures
    are drawn at their steady cost: matplotlib's ``Figure`` and Agg canvas (≈ 0.4 s of CPU
    here), then one small throw-away figure with a line, labels, a legend and a title saved
    as PNG into memory (loads the fonts, the text layout and the PNG writer: the first
    figures of a run cost ≈ 0.3 s more than the next ones). No file is written and no
    setting is changed. Run in a thread it overlaps with work that releases the interpreter,
    such as XLA compiling a simulation. An error is left to the first real use to report."""
    try:
        fig, ax = new_figure(figsize=(2.0, 1.5), dpi=50)
        ax.plot([0.0, 1.0], [0.0, 1.0], label="x")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("x [m]")
        legend_outside(ax)
        fig.suptitle("warm-up")
        fig.savefig(io.BytesIO(), format="png", dpi=50)
    except Exception:  # noqa: BLE001 - reported where a real figure is drawn
        pass


def new_figure(figsize=(6.4, 4.8), dpi: float = 100, nrows: int = 1, sharex: bool = True):
    """A headless figure (``Figure`` + Agg canvas) with ``nrows`` stacked axes.

    Margins are fixed (no layout engine): constrained or tight layout re-measure every text
    artist and doubled the cost of saving a figure. Returns ``(fig, axes)``: a single ``Axes``
    when ``nrows == 1``, else a list.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0].tolist()
    w, h = figsize
    fig.subplots_adjust(left=0.8 / w, right=1 - 0.2 / w, bottom=0.6 / h, top=1 - 0.45 / h,
                        hspace=0.08 + 0.1 * (nrows > 1))
    return fig, (axes[0] if nrows == 1 else axes)


def _axes(ax, **kw):
    if ax is None:
        return new_figure(**kw)
    return ax.figure, ax


def quantity_label(names: Sequence[str], unit: str, quantity: str | None = None) -> str:
    """A y-axis label naming the quantity and its unit: ``"x, y [m]"`` for up to three
    columns (of at most 28 characters together), else ``quantity`` or the unit's generic
    name (:data:`UNIT_QUANTITIES`, e.g. ``"angular rate (5) [rad/s]"``; ``"value"`` for an
    unknown unit) with the column count. A dimensionless unit is written ``[–]``."""
    u = f"[{unit}]" if unit else "[–]"
    names = [str(n) for n in names]
    if quantity is None and 0 < len(names) <= 3 and len(", ".join(names)) <= 28:
        return f"{', '.join(names)} {u}"
    q = quantity or UNIT_QUANTITIES.get(unit, "value")
    return f"{q} ({len(names)}) {u}" if quantity is None else f"{q} {u}"


def _same_as(y: np.ndarray, earlier: list[np.ndarray], scale: float) -> tuple[int, bool] | None:
    """Index of the first earlier series that ``y`` lies on where both are finite (exactly,
    or within 1e-9 of the axes' data scale), and whether it is exactly equal there; None when
    it lies on none (or they share no finite sample)."""
    for j, e in enumerate(earlier):
        if e.shape != y.shape:
            continue
        both = np.isfinite(e) & np.isfinite(y)
        if not both.any():
            continue
        d = np.abs(e[both] - y[both])
        if not d.any():
            return j, True
        if float(d.max()) <= 1e-9 * scale:
            return j, False
    return None


def plot_lines(ax: Axes, t, series: Sequence[tuple[str, np.ndarray]], *,
               steps: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
               colors: Sequence[str] | None = None, lw: float = 1.3,
               drawstyle: str = "default") -> list[str]:
    """Draw ``series`` — ``(label, y)`` pairs, each ``y`` (n,) over ``t`` (n,) [s] — on
    ``ax`` so that none hides another.

    A series equal to an earlier one (exactly, or to 1e-9 of the largest magnitude on the
    axes) is drawn dashed/dotted (:data:`LINESTYLES`) over it, slightly wider, and its label
    gets ``(identical to NAME)`` (or ``(within 1e-9 of NAME)``). ``steps``: label →
    ``(ts, values)`` of a zero-order-hold table (``interp = "previous"``): that series is
    drawn as a step function on the table's own breakpoints (value ``values[k]`` on
    ``[ts[k], ts[k+1])``, the first value before ``ts[0]``, the last held to ``t[-1]``)
    instead of joining the samples. ``colors``: one per series (default ``C0, C1, …``).
    Returns the labels as written in the legend.
    """
    t = np.asarray(t, dtype=float)
    ys = [np.asarray(y, dtype=float) for _, y in series]
    fin = [np.abs(y[np.isfinite(y)]) for y in ys]
    scale = max([float(f.max()) for f in fin if f.size] + [1e-300])
    steps = steps or {}
    done: list[np.ndarray] = []
    dup = 0
    labels = []
    tf = t[np.isfinite(t)]
    for k, ((name, _), y) in enumerate(zip(series, ys)):
        same = _same_as(y, done, scale)
        done.append(y)
        kw = dict(color=colors[k] if colors is not None else f"C{k % 10}", lw=lw)
        label = str(name)
        if same is not None:
            j, exact = same
            label += (f" (identical to {series[j][0]})" if exact
                      else f" (within 1e-9 of {series[j][0]})")
            kw.update(ls=LINESTYLES[dup % len(LINESTYLES)], lw=lw + 0.5)
            dup += 1
        if name in steps and tf.size:
            ts, vs = (np.atleast_1d(np.asarray(a, dtype=float)) for a in steps[name])
            t0, t1 = float(tf.min()), float(tf.max())
            k0 = int(np.clip(np.searchsorted(ts, t0, side="right") - 1, 0, ts.size - 1))
            inside = (ts > t0) & (ts <= t1)
            x = np.concatenate([[t0], ts[inside], [t1]])
            v = np.concatenate([[vs[k0]], vs[inside], [vs[inside][-1] if inside.any()
                                                         else vs[k0]]])
            ax.plot(x, v, drawstyle="steps-post", label=label, **kw)
        else:
            ax.plot(t, y, drawstyle=drawstyle, label=label, **kw)
        labels.append(label)
    return labels


def legend_outside(ax: Axes, *, fontsize="small", ncol: int | None = None, **kw):
    """A legend right of ``ax`` (its top-left corner 0.1 in right of the axes' top-right
    corner), so it never covers the data; :func:`finish_figure` widens the figure to fit it.
    Entries run in ``ncol`` columns (default: as many as keep the legend within the axes'
    height, at most 3). Returns the legend, or None when nothing is labelled."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    if ncol is None:
        h_in = ax.get_position().height * ax.figure.get_figheight()
        rows = max(1, int(h_in / 0.19))
        ncol = min(3, -(-len(handles) // rows))
    dx = 0.1 / (ax.get_position().width * ax.figure.get_figwidth())
    return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1 + dx, 1.0),
                     borderaxespad=0.0, fontsize=fontsize, ncol=ncol, **kw)


def _tick_label_width(ax: Axes, renderer) -> float:
    """Width [px] of the widest y tick label ``ax`` will draw (its locator and formatter)."""
    yaxis = ax.yaxis
    lo, hi = sorted(ax.get_ylim())
    locs = [v for v in yaxis.get_majorticklocs() if lo - 1e-12 * abs(hi - lo) <= v
            <= hi + 1e-12 * abs(hi - lo)]
    fmt = yaxis.get_major_formatter()
    fmt.set_locs(locs)
    labels = fmt.format_ticks(locs)
    if not labels:
        return 0.0
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties

    prop = FontProperties(size=rcParams["ytick.labelsize"])
    return max(renderer.get_text_width_height_descent(s, prop, ismath="TeX" if "$" in s
                                                      else False)[0] for s in labels)


def finish_figure(fig: Figure, title: str | None = None) -> Figure:
    """Title ``fig`` and give its margins room for everything outside the axes; returns it.

    ``title`` (optional) becomes the figure's suptitle, e.g. ``"p3_line — states"``. The axes
    keep their size in inches; the figure grows instead: to the right by the widest legend
    placed outside (:func:`legend_outside`), to the left by the widest y tick label, and at
    the top by the title; the width is rounded up to a tenth of an inch (whole pixels at
    50, 100, 150 dpi). Measures only those texts (no layout engine: constrained or tight
    layout re-measure every artist and double the cost of saving).
    """
    w, h = fig.get_size_inches()
    sp = fig.subplotpars
    left, right, top, bottom = sp.left * w, (1 - sp.right) * w, (1 - sp.top) * h, sp.bottom * h
    axes = [a for a in fig.axes if a.get_visible()]
    renderer = fig.canvas.get_renderer()
    dpi = fig.dpi
    ax_right = max((a.get_position().x1 for a in axes), default=sp.right) * w
    need_right = right
    for a in axes:
        leg = a.get_legend()
        if leg is None:
            continue
        bb = leg.get_window_extent(renderer)
        need_right = max(need_right, bb.x1 / dpi - ax_right + 0.15)
    tick = max((_tick_label_width(a, renderer) for a in axes), default=0.0) / dpi
    need_left = max(left, tick + 0.55)
    need_top = top
    if title:
        titled = any(a.get_title(loc) for a in axes for loc in ("left", "center", "right"))
        need_top = max(top, 0.55 + 0.22 * titled)
    new_w = w + (need_left - left) + (need_right - right)
    grown = math.ceil(round(new_w * 10, 6)) / 10 - new_w  # whole tenths of an inch: whole pixels
    need_right += grown
    new_w += grown
    new_h = h + (need_top - top)
    fig.set_size_inches(new_w, new_h)
    fig.subplots_adjust(left=need_left / new_w, right=1 - need_right / new_w,
                        top=1 - need_top / new_h, bottom=bottom / new_h)
    if title:
        fig.suptitle(title, x=need_left / new_w, y=1 - 0.1 / new_h, ha="left", va="top",
                     fontsize=11)
    return fig


def _draw_outlines(ax, drawing: RobotDrawing, poses: np.ndarray, steer, alpha: float = 0.45):
    from matplotlib.collections import PolyCollection

    polys = frame_polygons(drawing, poses, steer)
    faces, edges, verts = [], [], []
    kinds = ["body"] + (["arrow"] if polys.arrow is not None else []) + [
        w.kind for w in drawing.wheels]
    for i in range(poses.shape[0]):
        verts += polys.polygons(i)
        for k in kinds:
            faces.append(COLORS["body_face"] if k == "body" else COLORS[k])
            edges.append(COLORS["body_edge"] if k == "body" else
                         COLORS["arrow"] if k == "arrow" else COLORS["wheel_edge"])
    coll = PolyCollection(verts, facecolors=faces, edgecolors=edges, linewidths=0.6,
                          alpha=alpha, zorder=3)
    ax.add_collection(coll)
    return coll


def plot_path(traj: Trajectory, ax: Axes | None = None, drawing: RobotDrawing | None = None,
              every: float | None = None, *, steer_columns: Sequence[str] | None = None,
              label: str | None = None) -> Figure:
    """Plot the x–y path of a planar trajectory (columns ``x``, ``y``, ``theta``).

    Equal aspect, axes in m, a circle at the start and a square at the end. With a
    ``drawing``, robot outlines are drawn at poses ``every`` seconds apart (interpolated, the
    first at the start; ``None``: six poses evenly spaced from start to end), steered wheels
    turned by ``steer_columns`` (see :func:`~wmrsim.viz.draw.wheel_steering_from_trajectory`).
    Non-finite samples (a failed run's tail) are skipped. The legend sits right of the axes
    (a new figure is widened to fit it, :func:`finish_figure`). Returns the figure.
    """
    own = ax is None
    fig, ax = _axes(ax)
    P = sample_poses(traj)
    t = np.asarray(traj.t, dtype=float)
    tt = t[np.isfinite(t)]
    ax.plot(P[:, 0], P[:, 1], color=COLORS["trail"], lw=1.5, label=label or traj.model or "path",
            zorder=2)
    ax.plot(P[0, 0], P[0, 1], "o", color=COLORS["start"], ms=7, label="start", zorder=4)
    ax.plot(P[-1, 0], P[-1, 1], "s", color=COLORS["end"], ms=7, label="end", zorder=4)
    if drawing is not None and tt.size:
        t0, t1 = float(tt.min()), float(tt.max())
        if every is None:
            times = np.linspace(t0, t1, 6) if t1 > t0 else np.array([t0])
        else:
            if not (np.isfinite(every) and every > 0):
                raise InputError(f"every = {every!r}; expected a time step > 0 s",
                                 "argument every")
            times = np.arange(t0, t1 + 1e-12 * max(1.0, abs(t1)), float(every))
        poses = sample_poses(traj, times)
        steer = wheel_steering_from_trajectory(drawing, traj, steer_columns, times)
        _draw_outlines(ax, drawing, poses, steer)
        r = drawing.extent
        ax.update_datalim(np.column_stack([P[:, 0], P[:, 1]]) + [[r, r]])
        ax.update_datalim(np.column_stack([P[:, 0], P[:, 1]]) - [[r, r]])
        ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.4)
    legend_outside(ax)
    if own:
        finish_figure(fig)
    return fig


def plot_poses(x, y, theta, ax: Axes | None = None, *, length: float | None = None,
               label: str = "path") -> Figure:
    """Arrows for poses along a path (Guide 1's fig. 3).

    ``x``, ``y`` (n,) [m], ``theta`` (n,) [rad]. A thin line joins the positions, a dot marks
    each one and an arrow of ``length`` [m] points along each heading (default: 6 % of the
    path's larger extent, at most 70 % of the median spacing of the poses; 0.1 m for a
    point). Equal aspect. Returns the figure.
    """
    x, y, th = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, theta))
    if not (x.shape == y.shape == th.shape and x.ndim == 1):
        raise InputError(f"x, y, theta have shapes {x.shape}, {y.shape}, {th.shape}; expected "
                         "three (n,) arrays", "plot_poses")
    own = ax is None
    fig, ax = _axes(ax)
    if length is None:
        span = max(np.ptp(x) if x.size else 0.0, np.ptp(y) if y.size else 0.0)
        length = 0.06 * span if span > 0 else 0.1
        steps = np.hypot(np.diff(x), np.diff(y))
        steps = steps[steps > 0]
        if steps.size:
            length = min(length, 0.7 * float(np.median(steps)))
    ax.plot(x, y, color=COLORS["path"], lw=1.0, label=label, zorder=1)
    ax.plot(x, y, "o", color=COLORS["trail"], ms=3, zorder=3)
    ax.quiver(x, y, length * np.cos(th), length * np.sin(th), angles="xy", scale_units="xy",
              scale=1.0, color=COLORS["arrow"], width=0.004, zorder=2, label="heading")
    ax.update_datalim(np.column_stack([x + length * np.cos(th), y + length * np.sin(th)]))
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.4)
    if own:
        finish_figure(fig)
    return fig


def _unit_groups(traj: Trajectory, names: Sequence[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for n in names:
        if n == "t" or n not in traj.names:
            raise InputError(f"no column {n!r}{suggest(n, traj.names)}; columns: "
                             f"{', '.join(traj.names)}", "argument names")
        groups.setdefault(traj.unit(n), []).append(n)
    return groups


def plot_columns(traj: Trajectory, names: Sequence[str], ax=None, *,
                 steps: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
                 title: str | None = None) -> Figure:
    """Plot trajectory columns against time, one subplot per unit.

    Columns sharing a unit (e.g. ``x`` and ``y`` in m) go on one axes, labelled with the
    quantity and unit (:func:`quantity_label`: ``"x, y [m]"``, or ``"angular rate (5)
    [rad/s]"`` for more than three columns), with a legend of column names right of the axes;
    axes are stacked with a shared time axis ``t [s]``. Series that lie on top of one another
    are drawn in distinct line styles and say so in the legend (:func:`plot_lines`).
    ``steps``: column → ``(ts, values)`` of its zero-order-hold table, drawn as a step
    function on those breakpoints. ``ax``: one ``Axes`` when all columns share a unit, or a
    sequence of axes, one per unit in order of first appearance. ``title``: the figure's
    title (a new figure only). Returns the figure.
    """
    if isinstance(names, str):
        names = (names,)
    if not names:
        raise InputError("expected at least one column name", "argument names")
    groups = _unit_groups(traj, names)
    if ax is None:
        fig, axes = new_figure(figsize=(6.4, 1.2 + 1.9 * len(groups)), nrows=len(groups))
        axes = axes if isinstance(axes, list) else [axes]
    else:
        axes = list(ax) if isinstance(ax, Sequence | np.ndarray) else [ax]
        if len(axes) != len(groups):
            raise InputError(f"the columns have {len(groups)} units {list(groups)}; got "
                             f"{len(axes)} axes (give one per unit, or ax=None)", "argument ax")
        fig = axes[0].figure
    t = traj.t
    for a, (unit, cols) in zip(axes, groups.items()):
        plot_lines(a, t, [(c, traj[c]) for c in cols], steps=steps)
        a.ticklabel_format(axis="y", useOffset=False)
        vals = np.concatenate([np.asarray(traj[c], float) for c in cols])
        vals = vals[np.isfinite(vals)]
        if vals.size:
            lo, hi = float(vals.min()), float(vals.max())
            mid = 0.5 * (lo + hi)
            if hi - lo <= 1e-9 * max(1.0, abs(mid)):  # constant: a readable, centred range
                half = max(1e-3 * abs(mid), 1e-3)
                a.set_ylim(mid - half, mid + half)
        a.set_ylabel(quantity_label(cols, unit))
        a.grid(True, alpha=0.4)
        legend_outside(a)
    axes[-1].set_xlabel("t [s]")
    if ax is None:
        finish_figure(fig, title)
    return fig


def plot_wheel_speeds(t, speeds, names: Sequence[str] | None = None, ax: Axes | None = None,
                      *, unit: str = "rad/s", title: str | None = None) -> Figure:
    """Wheel angular speeds against time as a step plot (Guide 1's fig. 4).

    ``t`` (n,) [s]; ``speeds`` (n, m) or (n − 1, m) [``unit``, default rad/s], one column per
    wheel, named by ``names`` (m,) (default ``1..m``). Speeds are piecewise constant: row k
    holds on ``[t_k, t_{k+1})`` (``where="post"``); with n − 1 rows the last value is held to
    ``t[-1]``. Wheels with identical speeds are drawn in distinct line styles and say so in
    the legend (:func:`plot_lines`), which sits right of the axes. ``title``: the figure's
    title (a new figure only). Returns the figure.
    """
    t = np.asarray(t, dtype=float).ravel()
    s = np.asarray(speeds, dtype=float)
    if s.ndim == 1:
        s = s[:, None]
    if s.ndim != 2 or s.shape[0] not in (t.size, t.size - 1) or s.shape[0] == 0:
        raise InputError(f"speeds has shape {np.shape(speeds)}; expected ({t.size}, m) or "
                         f"({t.size - 1}, m) for {t.size} times", "argument speeds")
    if s.shape[0] == t.size - 1:
        s = np.vstack([s, s[-1:]])
    names = [str(i + 1) for i in range(s.shape[1])] if names is None else [str(n) for n in names]
    if len(names) != s.shape[1]:
        raise InputError(f"got {len(names)} names for {s.shape[1]} wheels", "argument names")
    own = ax is None
    fig, ax = _axes(ax)
    plot_lines(ax, t, [(n, s[:, k]) for k, n in enumerate(names)], lw=1.4,
               drawstyle="steps-post")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"wheel speed φ̇ [{unit}]")
    ax.grid(True, alpha=0.4)
    legend_outside(ax)
    if own:
        finish_figure(fig, title)
    return fig


_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf", ".jpg": "jpg", ".jpeg": "jpg"}


def save_figure(fig: Figure, path: str | Path, dpi: float = 150, *,
                format: str | None = None) -> Path:
    """Render ``fig`` to ``path`` whole or not at all; returns the path.

    The image is rendered to memory first, then written with
    :func:`wmrsim.trajectory.atomic_write_bytes`, so an error leaves no partial file. The
    format comes from ``format`` or the suffix (``.png`` — the default for other suffixes —
    ``.svg``, ``.pdf``, ``.jpg``); a PNG is ``figsize × dpi`` pixels.
    """
    p = Path(path)
    fmt = format or _FORMATS.get(p.suffix.lower(), "png")
    if fmt not in _FORMATS.values():
        raise InputError(f"format = {fmt!r}; expected one of png, svg, pdf, jpg",
                         "argument format")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    atomic_write_bytes(p, buf.getvalue())
    return p


_GENERIC_QUANTITY = {"path": "path", "states": "states", "inputs": "inputs",
                     "derived": "derived quantities", "poses": "requested poses",
                     "wheel_speeds": "wheel speeds"}


def generic_skip_reason(kind: str, traj: Trajectory | None, pose=None,
                        speeds=None) -> str | None:
    """Why the generic plot ``kind`` cannot be drawn for this run (a sentence), or None.

    A ``states``/``inputs``/``derived`` plot of a model without such columns, ``poses``
    without requested poses and ``wheel_speeds`` without a wheel-speed table would be empty.
    """
    if kind in ("states", "inputs", "derived") and traj is not None:
        names = {"states": traj.state_names, "inputs": traj.input_names,
                 "derived": traj.derived_names}[kind]
        if not names:
            return f"the model ({traj.model}) has no {_GENERIC_QUANTITY[kind]} columns"
    if kind == "poses" and (pose is None or np.asarray(pose).size == 0):
        return "no requested poses (the scenario has no [path])"
    if kind == "wheel_speeds" and speeds is None:
        return "no wheel-speed table (the scenario has no [path])"
    return None


def generic_figure(kind: str, traj: Trajectory, drawing=None, steer_columns=None, pose=None,
                   speeds=None, *, title: str | None = None, steps=None) -> Figure:
    """The generic plot ``kind`` (``path``, ``states``, ``inputs``, ``derived``, ``poses``,
    ``wheel_speeds``) of a run, as a figure; arguments as :func:`render_generic`.

    ``title`` (the scenario name) makes the figure's title ``"<title> — <quantity>"``;
    ``steps``: input name → ``(ts, values)`` of its zero-order-hold table, drawn as steps
    (:func:`plot_lines`). An empty plot (:func:`generic_skip_reason`) is an
    :class:`InputError`.
    """
    why = generic_skip_reason(kind, traj, pose, speeds)
    if why is not None:
        raise InputError(f"plot {kind!r} not drawn: {why}", "output.plots")
    head = None if title is None else f"{title} — {_GENERIC_QUANTITY.get(kind, kind)}"
    if kind == "path":
        fig = plot_path(traj, drawing=drawing, steer_columns=steer_columns)
        ax = fig.axes[0]
        if "ref_x" in traj.derived_names:  # a closed loop's reference
            ax.plot(traj["ref_x"], traj["ref_y"], "--", color="0.35", lw=1, label="reference",
                    zorder=1)
            legend_outside(ax)
        if pose is not None:
            ax.plot(pose[:, 0], pose[:, 1], "k.", ms=4, label="requested poses")
            legend_outside(ax)
        finish_figure(fig, head)
    elif kind in ("states", "inputs", "derived"):
        names = {"states": traj.state_names, "inputs": traj.input_names,
                 "derived": traj.derived_names}[kind]
        fig = plot_columns(traj, list(names), steps=steps if kind == "inputs" else None,
                           title=head)
    elif kind == "poses":
        fig = plot_poses(pose[:, 0], pose[:, 1], pose[:, 2])
        legend_outside(fig.axes[0])
        finish_figure(fig, head)
    elif kind == "wheel_speeds":
        t_rows, values, names = speeds
        fig = plot_wheel_speeds(t_rows, values, names, title=head)
    else:
        raise InputError(f"unknown plot {kind!r}; expected one of path, states, inputs, "
                         "derived, poses, wheel_speeds", "output.plots")
    return fig


def render_generic(kind: str, path, traj: Trajectory, drawing=None, steer_columns=None,
                   pose=None, speeds=None, title: str | None = None, steps=None) -> None:
    """Draw the generic plot ``kind`` (``path``, ``states``, ``inputs``, ``derived``,
    ``poses``, ``wheel_speeds``) of a run and save it to ``path`` (a PNG, atomically).

    ``drawing``/``steer_columns``: the robot in the path plot; ``pose`` (n, 3): the requested
    poses of a path scenario; ``speeds``: ``(t_rows, values, names)`` of its wheel-speed
    table; ``title``: the scenario name (:func:`generic_figure`); ``steps``: the inputs that
    are zero-order-hold tables, name → ``(ts, values)``. Plain data only, so the command
    line's plot workers — forked before JAX is imported — render these while the run goes
    on (this module imports neither JAX nor the models).
    """
    save_figure(generic_figure(kind, traj, drawing, steer_columns, pose, speeds, title=title,
                               steps=steps), path)
