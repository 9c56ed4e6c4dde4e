"""Plots and animation of the skid-steer models (``skid_steer``, ``skid_steer_slip``).

Everything reads trajectory columns (``x, y, theta, vx, omega``, ``v_L, v_R``, ``F_x_i``,
``F_y_i``, the friction states ``z_i``/``z_lat_i``, ``slip_i``, the power and energy columns)
and the model's geometry parameters; nothing here runs physics.

* :func:`skid_steer_drawing` — chassis rectangle and four wheels at ``(±a, ±c)``;
* :func:`plot_path_with_chassis` — the x–y path with chassis outlines (Guide 1's figs. 8, 10,
  12, 14);
* :func:`plot_speeds` — ``v_x`` (and the side speeds) and ``ω`` against time (Guide 1's figs. 9,
  11, 13, 15);
* :func:`plot_friction_forces` — per-wheel friction forces on the robot, bristle states, slip;
* :func:`plot_power_energy` — power in / dissipated, kinetic and friction energy, residual;
* :func:`animate_skid_steer` — GIF/MP4 of the chassis, its wheels and the friction force at
  each contact (an arrow along the force on the robot, length ∝ |F|), with the fast technique
  of :mod:`wmrsim.viz.animate` (background drawn once, moving polygons blitted, one palette;
  its renderer and GIF/MP4 writers are reused).

The ``figure_*`` functions and :func:`animation` are the skid-steer models' entries in
:mod:`wmrsim.registry`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from .animate import (
    _MARGINS,
    Animation,
    _encode,
    _finite_times,
    _frame_times,
    _map_axes,
    _pixel_map,
    _Renderer,
    _resolve_fmt,
    _static_background,
)
from .draw import COLORS, FramePolygons, RobotDrawing, WheelDrawing, frame_polygons, sample_poses
from .plots import finish_figure, legend_outside, new_figure, plot_lines, plot_path

if TYPE_CHECKING:
    from ..sim.trajectory import Trajectory

__all__ = ["skid_steer_drawing", "plot_path_with_chassis", "plot_speeds",
           "plot_friction_forces", "plot_power_energy", "animate_skid_steer",
           "force_arrows", "figure_trajectory", "figure_velocities", "figure_friction",
           "figure_energy", "animation", "FORCE_COLOR"]

#: Colour of the friction-force arrows.
FORCE_COLOR = "#c0392b"
_WHEEL_NAMES = ("1 FL", "2 RL", "3 RR", "4 FR")


def _geometry(params) -> tuple[float, float, float, float]:
    return tuple(float(np.asarray(getattr(params, k))) for k in ("a", "b", "c", "r"))


def skid_steer_drawing(params, name: str = "skid-steer") -> RobotDrawing:
    """Chassis and wheels of a skid-steer robot in its own frame (metres).

    ``params``: anything with ``a, b, c, r`` [m] (a :class:`~wmrsim.models.skid_steer.
    SkidSteerParams`). Wheels are ``2r`` long and ``0.7 r`` wide, centred at ``(a, ±c)`` and
    ``(−b, ±c)``; the chassis spans ``x ∈ [−b − 1.1 r, a + 1.1 r]``, ``|y| ≤ c − 0.45 r``.
    """
    a, b, c, r = _geometry(params)
    w = 0.7 * r
    xf, xr, hy = a + 1.1 * r, -(b + 1.1 * r), max(c - 0.45 * r, 0.2 * c)
    body = np.array([[xr, -hy], [xf, -hy], [xf, hy], [xr, hy]])
    wheels = tuple(WheelDrawing(x, y, 0.0, 2 * r, w, "fixed", name=n)
                   for (x, y), n in zip(((a, c), (-b, c), (-b, -c), (a, -c)), _WHEEL_NAMES))
    return RobotDrawing(body=body, wheels=wheels, arrow=0.8 * xf, name=name)


# -- static plots ----------------------------------------------------------------------------
def plot_path_with_chassis(traj: Trajectory, params, ax=None, every: float | None = None):
    """x–y path with chassis outlines (:func:`~wmrsim.viz.plots.plot_path`); returns the
    figure."""
    return plot_path(traj, ax=ax, drawing=skid_steer_drawing(params), every=every,
                     label="centre of mass")


def _cols(traj: Trajectory, names) -> list[str]:
    return [n for n in names if n in traj.names]


def plot_speeds(traj: Trajectory):
    """``v_x``, ``v_L``, ``v_R`` [m/s] and ``ω`` [rad/s] against time (speeds that coincide
    drawn in distinct line styles, :func:`~wmrsim.viz.plots.plot_lines`; legends right of the
    axes); returns the figure."""
    fig, (a1, a2) = new_figure(figsize=(6.4, 5.0), nrows=2)
    t = traj.t
    plot_lines(a1, t, [("v_x", traj["vx"]), ("v_L", traj["v_L"]), ("v_R", traj["v_R"])])
    a1.set_ylabel("v_x, v_L, v_R [m/s]")
    plot_lines(a2, t, [("ω", traj["omega"])], colors=["C3"])
    a2.set_ylabel("yaw rate ω [rad/s]")
    a2.set_xlabel("t [s]")
    for a in (a1, a2):
        a.grid(True, alpha=0.4)
        legend_outside(a)
    return finish_figure(fig)


def plot_friction_forces(traj: Trajectory):
    """Friction forces on the robot per wheel [N] (longitudinal, lateral), the friction
    states (e.g. bristle deflections z [m]) and wheel slip [m/s]. Wheels with identical
    values (a straight run: left pair = right pair) are drawn in distinct line styles and
    say so in the legend (:func:`~wmrsim.viz.plots.plot_lines`); legends right of the axes.
    Returns the figure."""
    groups = [("longitudinal F_x [N]", _cols(traj, [f"F_x_{i}" for i in range(1, 5)])),
              ("lateral F_y [N]", _cols(traj, [f"F_y_{i}" for i in range(1, 5)]))]
    base = set(("x", "y", "theta", "vx", "omega", "work")) | {f"phi_dot_{i}"
                                                                 for i in range(1, 5)}
    states = [n for n in traj.state_names if n not in base]
    for unit in dict.fromkeys(traj.unit(n) for n in states):
        groups.append((f"friction state [{unit}]", [n for n in states
                                                    if traj.unit(n) == unit]))
    groups.append(("slip v_ix − r φ̇_i [m/s]", _cols(traj, [f"slip_{i}" for i in range(1, 5)])))
    groups = [(label, cols) for label, cols in groups if cols]
    fig, axes = new_figure(figsize=(6.4, 1.3 + 1.9 * len(groups)), nrows=len(groups))
    axes = axes if isinstance(axes, list) else [axes]
    for ax, (label, cols) in zip(axes, groups):
        plot_lines(ax, traj.t, [(n, traj[n]) for n in cols], lw=1.2)
        ax.set_ylabel(label, fontsize="small")
        ax.grid(True, alpha=0.4)
        legend_outside(ax, fontsize="x-small")
    axes[-1].set_xlabel("t [s]")
    return finish_figure(fig)


def plot_power_energy(traj: Trajectory):
    """Power in and dissipated [W], kinetic and friction-stored energy [J], and the energy
    balance: the drift ``E − E0 − ∫(P_in − P_diss)`` [J] (with the ``work`` state when the
    model has it, else the trapezoidal rule on the samples); returns the figure."""
    fig, (a1, a2, a3) = new_figure(figsize=(6.4, 6.4), nrows=3)
    t = traj.t
    plot_lines(a1, t, [("power_in", traj["power_in"]),
                       ("power_dissipated", traj["power_dissipated"])], lw=1.4)
    a1.set_ylabel("power [W]")
    plot_lines(a2, t, [("kinetic_energy", traj["kinetic_energy"]),
                       ("friction_energy", traj["friction_energy"])], lw=1.4)
    a2.set_ylabel("energy [J]")
    e = traj["kinetic_energy"] + traj["friction_energy"]
    if "work" in traj.state_names:
        w, how = traj["work"], "work state"
    else:
        net = traj["power_in"] - traj["power_dissipated"]
        w = np.concatenate([[0.0], np.cumsum(np.diff(t) * (net[1:] + net[:-1]) / 2)])
        how = "trapezoid on samples"
    a3.plot(t, (e - w) - (e[0] - w[0]), lw=1.2, color="C3", label=f"energy drift\n({how})")
    a3.set_ylabel("energy drift [J]")
    a3.set_xlabel("t [s]")
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.4)
        legend_outside(a)
    return finish_figure(fig)


# -- the registry's figures of the skid-steer models (wmrsim.registry) --------------------------
def figure_trajectory(traj: Trajectory, model, params, *, title: str, look=None):
    """``trajectory``: :func:`plot_path_with_chassis`."""
    return finish_figure(plot_path_with_chassis(traj, params), f"{title} — trajectory")


def figure_velocities(traj: Trajectory, model, params, *, title: str, look=None):
    """``velocities``: :func:`plot_speeds`."""
    return finish_figure(plot_speeds(traj), f"{title} — velocities")


def figure_friction(traj: Trajectory, model, params, *, title: str, look=None):
    """``friction``: :func:`plot_friction_forces`, titled with the model's laws."""
    laws = model.friction.name + (f", lateral {model.lateral.name}" if model.lateral else "")
    return finish_figure(plot_friction_forces(traj), f"{title} — friction forces ({laws})")


def figure_energy(traj: Trajectory, model, params, *, title: str, look=None):
    """``energy``: :func:`plot_power_energy`."""
    return finish_figure(plot_power_energy(traj), f"{title} — power and energy")


def animation(traj: Trajectory, model, params, path, *, title: str, look=None, fps: float = 20,
              max_frames: int = 200, fmt=None, progress=None):
    """The skid-steer models' animation: :func:`animate_skid_steer`."""
    return animate_skid_steer(traj, params, path, fps=fps, max_frames=max_frames, fmt=fmt,
                              progress=progress, title=title)


def _interp(traj: Trajectory, names, times) -> np.ndarray:
    t = np.asarray(traj.t, dtype=float)
    out = []
    for n in names:
        c = np.asarray(traj[n], dtype=float) if n in traj.names else np.zeros_like(t)
        ok = np.isfinite(t) & np.isfinite(c)
        out.append(np.interp(times, t[ok], c[ok]) if ok.any() else np.zeros_like(times))
    return np.column_stack(out)


def force_arrows(traj: Trajectory, params, times, poses, length: float):
    """World-frame arrow polygons of the friction force on the robot at each contact.

    ``times`` (n,) [s], ``poses`` (n, 3); each arrow starts at the contact ``(x_i, y_i)`` and
    points along ``(F_x_i, F_y_i)`` (body frame, rotated by θ), ``length`` [m] for the largest
    force of the run. Returns ``(verts (n, 4·7, 2), f_max [N])``.
    """
    a, b, c, _ = _geometry(params)
    fx = _interp(traj, [f"F_x_{i}" for i in range(1, 5)], times)      # (n, 4)
    fy = _interp(traj, [f"F_y_{i}" for i in range(1, 5)], times)
    mag = np.hypot(fx, fy)
    fmax = float(np.nanmax(mag)) if mag.size else 0.0
    scale = length / fmax if fmax > 0 else 0.0
    ell = mag * scale                                                  # (n, 4)
    ux = np.where(mag > 0, fx / np.where(mag > 0, mag, 1), 1.0)
    uy = np.where(mag > 0, fy / np.where(mag > 0, mag, 1), 0.0)
    # arrow outline along +x, in units of its own length (n, 4, 7, 2)
    shape = np.array([[0, -0.06], [0.65, -0.06], [0.65, -0.18], [1, 0], [0.65, 0.18],
                      [0.65, 0.06], [0, 0.06]])
    along = ell[..., None] * shape[None, None, :, 0]
    across = ell[..., None] * shape[None, None, :, 1]
    cx = np.array([a, -b, -b, a])
    cy = np.array([c, c, -c, -c])
    bx = cx[None, :, None] + ux[..., None] * along - uy[..., None] * across
    by = cy[None, :, None] + uy[..., None] * along + ux[..., None] * across
    th = poses[:, 2][:, None, None]
    wx = poses[:, 0][:, None, None] + np.cos(th) * bx - np.sin(th) * by
    wy = poses[:, 1][:, None, None] + np.sin(th) * bx + np.cos(th) * by
    n = len(times)
    return np.stack([wx, wy], axis=-1).reshape(n, 4 * 7, 2), fmax


class _ForceRenderer(_Renderer):
    """The animate module's renderer; its palette sample shows the frame with the largest
    force arrows (frame 0 has none), so the arrow colour is in the palette exactly."""

    def sample(self) -> np.ndarray:
        self.canvas.restore_region(self.background)
        if self.show_trail:
            self.trail.set_data(self.full[:, 0], self.full[:, 1])
            self.ax.draw_artist(self.trail)
        self.robot.set_verts(self.polys.polygons(self.sample_frame))
        self.ax.draw_artist(self.robot)
        self.label.paste(self.times[0])
        out = np.asarray(self.canvas.buffer_rgba()).copy()
        self.reset()
        return out


def animate_skid_steer(traj: Trajectory, params, path: str | Path, *, fps: float = 20,
                       max_frames: int | None = 200, size: tuple[int, int] = (640, 480),
                       fmt: str | None = None, trail: bool = True,
                       progress: Callable[[int, int], object] | None = None,
                       dpi: float = 100, optimize: bool = True,
                       title: str | None = None) -> Animation:
    """Animate a skid-steer trajectory: chassis, four wheels, friction-force arrows.

    Arguments as :func:`wmrsim.viz.animate` (frame times, playback speed, formats, the
    all-or-nothing write) plus ``params`` (geometry ``a, b, c, r`` [m]). Each contact gets an
    arrow along the friction force on the robot, ``(F_x_i, F_y_i)``, scaled so that the largest
    force of the run is 0.9 c long; the title gives that force in N. Returns an
    :class:`~wmrsim.viz.animate.Animation`.
    """
    from matplotlib.collections import PolyCollection

    p = Path(path)
    fmt = _resolve_fmt(p, fmt)
    ffmpeg = None
    if fmt == "mp4":
        import shutil

        ffmpeg = shutil.which("ffmpeg")
        if ffmpeg is None:
            raise InputError("fmt='mp4' needs the ffmpeg program on PATH; write a GIF instead",
                             "argument fmt")
    fps, dpi = float(fps), float(dpi)
    max_frames = 10**9 if max_frames is None else int(max_frames)
    width, height = (int(v) for v in size)
    sc = dpi / 100.0
    ml, mb, mr, mt = (m * sc for m in _MARGINS)
    drawing = skid_steer_drawing(params)
    _, _, c, _ = _geometry(params)

    full = sample_poses(traj)
    t_fin = _finite_times(traj)
    times, time_scale = _frame_times(t_fin, fps, max_frames)
    n = len(times)
    poses = sample_poses(traj, times)
    base = frame_polygons(drawing, poses)
    arrow_len = 0.9 * c
    arrows, fmax = force_arrows(traj, params, times, poses, arrow_len)
    k0 = base.verts.shape[1]
    verts = np.concatenate([base.verts, arrows], axis=1)
    polys = FramePolygons(verts, base.body, base.arrow,
                          base.wheels + tuple(slice(k0 + 7 * j, k0 + 7 * (j + 1))
                                              for j in range(4)))
    step = max(1, math.ceil(len(t_fin) / 2000))
    tr_t, tr_x, tr_y = t_fin[::step], full[::step, 0], full[::step, 1]
    cut = np.searchsorted(tr_t, times, side="right")

    pad = (drawing.extent + arrow_len) * 1.05 + 0.02 * max(np.ptp(full[:, 0]),
                                                          np.ptp(full[:, 1]), 1e-9)
    fig, canvas, ax, (xmin, xmax, ymin, ymax) = _map_axes(width, height, dpi, (ml, mb, mr, mt),
                                                          full[:, 0], full[:, 1], pad)
    ax.plot(full[:, 0], full[:, 1], color=COLORS["path"], lw=1.2, zorder=1)
    ax.plot(full[0, 0], full[0, 1], "o", color=COLORS["start"], ms=5, zorder=1)
    head = title if title is not None else traj.model
    head = f"{head} · friction on robot (max {fmax:.3g} N)"
    if abs(time_scale - 1) > 0.02:
        head = f"{head}   (×{time_scale:.3g})"
    ax.set_title(head, fontsize=9, loc="left")
    kinds = ["body"] + (["arrow"] if polys.arrow is not None else []) + ["fixed"] * 4 + [
        "force"] * 4
    faces = [COLORS["body_face"] if k == "body" else FORCE_COLOR if k == "force"
             else COLORS[k] for k in kinds]
    edges = [COLORS["body_edge"] if k == "body" else COLORS["arrow"] if k == "arrow"
             else FORCE_COLOR if k == "force" else COLORS["wheel_edge"] for k in kinds]
    robot_art = PolyCollection(polys.polygons(0), facecolors=faces, edgecolors=edges,
                               linewidths=0.8, animated=True, zorder=3)
    ax.add_collection(robot_art, autolim=False)
    (trail_art,) = ax.plot([], [], color=COLORS["trail"], lw=1.6, animated=True, zorder=2)
    label, background = _static_background(fig, canvas, ax, times, sc)
    axes_box, robot_rects, to_px = _pixel_map(ax.bbox, height, (xmin, xmax, ymin, ymax),
                                              polys.verts[..., 0], polys.verts[..., 1],
                                              2 + 0.8 * dpi / 72)
    sizes = np.ptp(arrows, axis=1).sum(axis=1) if n else np.zeros(0)
    renderer = _ForceRenderer(
        canvas=canvas, ax=ax, background=background, robot=robot_art, trail=trail_art,
        label=label, polys=polys, poses=poses, times=times, cut=cut, tr_x=tr_x, tr_y=tr_y,
        full=full, show_trail=trail, robot_rects=robot_rects, axes_box=axes_box,
        to_px=to_px, trail_pad=2 + 1.6 * dpi / 72, size=(width, height),
        sample_frame=int(np.argmax(sizes)) if n else 0,
    )
    return _encode(p, fmt, renderer, n, times, fps, time_scale, (width, height),
                   (xmin, xmax, ymin, ymax), axes_box, optimize, progress, ffmpeg)
