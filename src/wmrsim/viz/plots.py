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
from collections.abc import Sequence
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

__all__ = ["new_figure", "plot_path", "plot_poses", "plot_columns", "plot_wheel_speeds",
           "save_figure", "render_generic"]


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
    Non-finite samples (a failed run's tail) are skipped. Returns the figure.
    """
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
    ax.legend(loc="upper right", fontsize="small")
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
    return fig


def _unit_groups(traj: Trajectory, names: Sequence[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for n in names:
        if n == "t" or n not in traj.names:
            raise InputError(f"no column {n!r}{suggest(n, traj.names)}; columns: "
                             f"{', '.join(traj.names)}", "argument names")
        groups.setdefault(traj.unit(n), []).append(n)
    return groups


def plot_columns(traj: Trajectory, names: Sequence[str], ax=None) -> Figure:
    """Plot trajectory columns against time, one subplot per unit.

    Columns sharing a unit (e.g. ``x`` and ``y`` in m) go on one axes, labelled
    ``[unit]``, with a legend of column names; axes are stacked with a shared time axis
    ``t [s]``. ``ax``: one ``Axes`` when all columns share a unit, or a sequence of axes, one
    per unit in order of first appearance. Returns the figure.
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
        for c in cols:
            a.plot(t, traj[c], label=c, lw=1.3)
        a.ticklabel_format(axis="y", useOffset=False)
        vals = np.concatenate([np.asarray(traj[c], float) for c in cols])
        vals = vals[np.isfinite(vals)]
        if vals.size:
            lo, hi = float(vals.min()), float(vals.max())
            mid = 0.5 * (lo + hi)
            if hi - lo <= 1e-9 * max(1.0, abs(mid)):  # constant: a readable, centred range
                half = max(1e-3 * abs(mid), 1e-3)
                a.set_ylim(mid - half, mid + half)
        a.set_ylabel(f"[{unit}]" if unit else "[–]")
        a.grid(True, alpha=0.4)
        a.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    return fig


def plot_wheel_speeds(t, speeds, names: Sequence[str] | None = None, ax: Axes | None = None,
                      *, unit: str = "rad/s") -> Figure:
    """Wheel angular speeds against time as a step plot (Guide 1's fig. 4).

    ``t`` (n,) [s]; ``speeds`` (n, m) or (n − 1, m) [``unit``, default rad/s], one column per
    wheel, named by ``names`` (m,) (default ``1..m``). Speeds are piecewise constant: row k
    holds on ``[t_k, t_{k+1})`` (``where="post"``); with n − 1 rows the last value is held to
    ``t[-1]``. Returns the figure.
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
    fig, ax = _axes(ax)
    for k, n in enumerate(names):
        ax.step(t, s[:, k], where="post", label=n, lw=1.4)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"wheel speed φ̇ [{unit}]")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize="small",
              ncol=min(len(names), 5), frameon=False)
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


def render_generic(kind: str, path, traj: Trajectory, drawing=None, steer_columns=None,
                   pose=None, speeds=None) -> None:
    """Draw the generic plot ``kind`` (``path``, ``states``, ``inputs``, ``derived``,
    ``poses``, ``wheel_speeds``) of a run and save it to ``path`` (a PNG, atomically).

    ``drawing``/``steer_columns``: the robot in the path plot; ``pose`` (n, 3): the requested
    poses of a path scenario; ``speeds``: ``(t_rows, values, names)`` of its wheel-speed
    table. Plain data only, so the command line's plot workers — forked before JAX is
    imported — render these while the run goes on (this module imports neither JAX nor the
    models).
    """
    if kind == "path":
        fig = plot_path(traj, drawing=drawing, steer_columns=steer_columns)
        if pose is not None:
            ax = fig.axes[0]
            ax.plot(pose[:, 0], pose[:, 1], "k.", ms=4, label="requested poses")
            ax.legend(loc="upper right", fontsize="small")
    elif kind in ("states", "inputs", "derived"):
        names = {"states": traj.state_names, "inputs": traj.input_names,
                 "derived": traj.derived_names}[kind]
        fig = plot_columns(traj, list(names))
    elif kind == "poses":
        fig = plot_poses(pose[:, 0], pose[:, 1], pose[:, 2])
    elif kind == "wheel_speeds":
        t_rows, values, names = speeds
        fig = plot_wheel_speeds(t_rows, values, names)
    else:
        raise InputError(f"unknown plot {kind!r}; expected one of path, states, inputs, "
                         "derived, poses, wheel_speeds", "output.plots")
    save_figure(fig, path)
