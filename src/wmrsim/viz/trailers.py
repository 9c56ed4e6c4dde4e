"""Plots and animation of a tractor with N trailers (model ``trailers``; Guide 1's figs. 6 and 7).

Everything reads the trajectory's columns ``x_i, y_i, theta_i`` (i = 0 tractor … N),
``beta_i``, hitch points ``xh_i, yh_i`` (i ≥ 1) and inputs ``omega_0, v_0``; nothing here runs
physics. Each segment is drawn as a rectangle centred on its axle midpoint (sizes from
:class:`TrailerSizes`: tractor 0.508 × 0.430 m, trailers
0.66 × 0.60 m by default, as Guide 1's code), with its wheels (four on the tractor, two on
each trailer axle), a heading mark on the tractor and the drawbars P_{i−1} → H_i → P_i.

* :func:`plot_segment_paths` — the path of every axle midpoint, the chain at start and end;
* :func:`plot_joint_angles` — β_i(t) with the jackknife limit and the steady angles;
* :func:`plot_offtracking` — each trailer's signed distance from the tractor's path;
* :func:`animate_chain` — GIF/MP4 with the fast technique of :mod:`wmrsim.viz.animate`
  (static background drawn once, the chain and the new trail pieces blitted, one palette;
  its GIF/MP4 writers are reused as they are).

The ``figure_*`` functions and :func:`animation` are the trailers model's entries in
:mod:`wmrsim.registry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from .animate import (
    _MARGINS,
    Animation,
    _encode,
    _frame_times,
    _map_axes,
    _pixel_map,
    _Renderer,
    _resolve_fmt,
    _static_background,
)
from .plots import Skipped, _axes, finish_figure, legend_outside, plot_lines

if TYPE_CHECKING:
    from ..sim.trajectory import Trajectory

__all__ = ["ChainArrays", "chain_arrays", "chain_polygons", "segment_color",
           "plot_segment_paths", "plot_joint_angles", "plot_offtracking", "animate_chain",
           "figure_segment_paths", "figure_joint_angles", "figure_offtracking", "animation",
           "offtracking_arrays", "offtracking_undefined",
           "TrailerSizes", "TRACTOR_SIZE", "TRAILER_SIZE"]

#: Drawn sizes (length, width) [m], as in Guide 1's code: a Clearpath Jackal tractor, half a
#: Gorilla cart per trailer.
TRACTOR_SIZE, TRAILER_SIZE = (0.508, 0.430), (0.66, 0.60)


@dataclass(frozen=True)
class TrailerSizes:
    """Drawn sizes (not physics): ``tractor`` (length, width) [m] and one (length, width) per
    trailer. Rectangles are centred on the axle midpoints."""

    tractor: tuple[float, float] = TRACTOR_SIZE
    trailers: tuple[tuple[float, float], ...] = ()

    def trailer(self, i: int) -> tuple[float, float]:
        """Size of trailer ``i`` (1-based); 0.66 × 0.60 m when not given."""
        return self.trailers[i - 1] if i - 1 < len(self.trailers) else TRAILER_SIZE

#: Segment colours (edge/path); faces are these mixed with white.
SEGMENT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
_DARK = "#222222"


def segment_color(i: int, face: bool = False) -> str:
    """Colour of segment ``i`` (0 tractor); ``face``: the lighter body fill."""
    c = SEGMENT_COLORS[i % len(SEGMENT_COLORS)]
    if not face:
        return c
    rgb = np.array([int(c[k:k + 2], 16) for k in (1, 3, 5)], dtype=float)
    m = np.round(255 - 0.45 * (255 - rgb)).astype(int)
    return "#" + "".join(f"{v:02x}" for v in m)


@dataclass(frozen=True)
class ChainArrays:
    """Columns of a trailers trajectory as arrays: ``t`` (n,), ``X, Y, TH`` (n, N+1) [m, m,
    rad] (TH unwrapped per segment), ``XH, YH, BETA`` (n, N) [m, m, rad]."""

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    TH: np.ndarray
    XH: np.ndarray
    YH: np.ndarray
    BETA: np.ndarray

    @property
    def n_trailers(self) -> int:
        return self.X.shape[1] - 1

    def at(self, times) -> ChainArrays:
        """Linear interpolation at ``times`` (m,) [s] (headings unwrapped first)."""
        tq = np.atleast_1d(np.asarray(times, dtype=float))

        def f(A):
            if A.shape[1] == 0:
                return np.zeros((tq.size, 0))
            return np.column_stack([np.interp(tq, self.t, A[:, k]) for k in range(A.shape[1])])

        return ChainArrays(tq, f(self.X), f(self.Y), f(self.TH), f(self.XH), f(self.YH),
                           f(self.BETA))


def chain_arrays(traj: Trajectory) -> ChainArrays:
    """The segment columns of a trailers trajectory, finite samples only."""
    names = set(traj.names)
    n = 0
    while f"theta_{n + 1}" in names:
        n += 1
    if "theta_0" not in names or f"x_{n}" not in names:
        raise InputError("not a trailers trajectory (no columns theta_0 … theta_N, x_i, y_i)",
                         "trajectory")

    def cols(fmt, idx):
        if not idx:
            return np.zeros((traj.t.size, 0))
        return np.column_stack([np.asarray(traj[fmt.format(i)], dtype=float) for i in idx])

    seg, tr = list(range(n + 1)), list(range(1, n + 1))
    X, Y, TH = cols("x_{}", seg), cols("y_{}", seg), cols("theta_{}", seg)
    XH, YH, B = cols("xh_{}", tr), cols("yh_{}", tr), cols("beta_{}", tr)
    t = np.asarray(traj.t, dtype=float)
    ok = np.isfinite(t) & np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(Y), axis=1) \
        & np.all(np.isfinite(TH), axis=1)
    if not ok.any():
        raise InputError("no finite samples of the segment poses", "trajectory")
    return ChainArrays(t[ok], X[ok], Y[ok], np.unwrap(TH[ok], axis=0), XH[ok], YH[ok], B[ok])


def _sizes(sizes, n: int):
    s = sizes if sizes is not None else TrailerSizes()
    return [s.tractor] + [s.trailer(i) for i in range(1, n + 1)]


def chain_polygons(ca: ChainArrays, sizes=None) -> tuple[np.ndarray, list[str], list[str],
                                                           np.ndarray]:
    """World-frame quads of the whole chain at every sample of ``ca``.

    Returns ``(verts, faces, edges, bars)``: ``verts`` (n, Q, 4, 2) [m] — per segment its body,
    then its wheels, the tractor's heading mark and one small square per hitch; ``faces`` and
    ``edges`` (Q,) colours; ``bars`` (n, 2N, 2, 2) [m] the drawbar segments P_{i−1} → H_i and
    H_i → P_i. Vectorised over samples.
    """
    n_tr = ca.n_trailers
    dims = _sizes(sizes, n_tr)
    local, faces, edges, owner = [], [], [], []

    def rect(cx, cy, length, width):
        hl, hw = length / 2, width / 2
        return np.array([[cx - hl, cy - hw], [cx + hl, cy - hw], [cx + hl, cy + hw],
                         [cx - hl, cy + hw]])

    for i, (length, width) in enumerate(dims):
        local.append(rect(0, 0, length, width))
        faces.append(segment_color(i, face=True))
        edges.append(segment_color(i))
        owner.append(i)
        wl, ww = 0.34 * length, 0.16 * width
        xs = (-0.3 * length, 0.3 * length) if i == 0 else (0.0,)
        for wx in xs:
            for side in (1, -1):
                local.append(rect(wx, side * width / 2, wl, ww))
                faces.append("#404040")
                edges.append("#111111")
                owner.append(i)
        if i == 0:  # heading mark: a triangle (quad with a repeated tip)
            a, b, h = 0.12 * length, 0.42 * length, 0.22 * width
            local.append(np.array([[a, -h], [b, 0.0], [b, 0.0], [a, h]]))
            faces.append("#d35400")
            edges.append("#d35400")
            owner.append(i)
    local_arr = np.stack(local)                                     # (Q0, 4, 2)
    owner_arr = np.array(owner)
    c, s = np.cos(ca.TH[:, owner_arr]), np.sin(ca.TH[:, owner_arr])  # (n, Q0)
    lx, ly = local_arr[None, :, :, 0], local_arr[None, :, :, 1]
    vx = ca.X[:, owner_arr, None] + c[..., None] * lx - s[..., None] * ly
    vy = ca.Y[:, owner_arr, None] + s[..., None] * lx + c[..., None] * ly
    verts = np.stack([vx, vy], axis=-1)                              # (n, Q0, 4, 2)
    if n_tr:
        hs = 0.06 * min(min(d) for d in dims)
        sq = np.array([[-hs, -hs], [hs, -hs], [hs, hs], [-hs, hs]])
        hv = np.stack([ca.XH[..., None] + sq[None, None, :, 0],
                       ca.YH[..., None] + sq[None, None, :, 1]], axis=-1)  # (n, N, 4, 2)
        verts = np.concatenate([verts, hv], axis=1)
        faces += [_DARK] * n_tr
        edges += [_DARK] * n_tr
        P0 = np.stack([ca.X[:, :-1], ca.Y[:, :-1]], -1)             # P_{i−1}
        P1 = np.stack([ca.X[:, 1:], ca.Y[:, 1:]], -1)               # P_i
        H = np.stack([ca.XH, ca.YH], -1)
        bars = np.concatenate([np.stack([P0, H], axis=2), np.stack([H, P1], axis=2)], axis=1)
    else:
        bars = np.zeros((ca.t.size, 0, 2, 2))
    return verts, faces, edges, bars


def _extent(dims) -> float:
    return max(math.hypot(length, width) / 2 for length, width in dims)


def _steady(traj: Trajectory, params):
    from ..models.trailer_turns import steady_turn

    try:
        w, v = np.asarray(traj["omega_0"]), np.asarray(traj["v_0"])
    except KeyError:
        return None
    if w.size == 0 or np.ptp(w) != 0 or np.ptp(v) != 0 or params is None:
        return None
    st = steady_turn(params.L, params.Lh, float(w[0]), float(v[0]), float(params.x_icr))
    return st if st.exists and st.kind in ("turn", "straight") else None


# -- static plots ---------------------------------------------------------------------------

def plot_segment_paths(traj: Trajectory, ax=None, *, sizes=None, outlines: int = 2,
                       title: str | None = None):
    """Paths of every axle midpoint (tractor and trailers) in the plane, equal scale (Guide 1's
    figs. 6 and 7). ``outlines``: the chain is drawn at this many evenly spaced times from the
    start (≥ 2: start and end). ``sizes``: :class:`TrailerSizes`. ``title``: the axes title
    (``None``: says how many trailers; ``""``: none). The legend sits right of the axes. A
    closed loop's reference (columns ``ref_x``, ``ref_y``) is drawn dashed. Returns the
    figure."""
    from matplotlib.collections import LineCollection, PolyCollection

    ca = chain_arrays(traj)
    n = ca.n_trailers
    own = ax is None
    fig, ax = _axes(ax, figsize=(6.4, 5.2))
    for i in range(n + 1):
        lbl = ("tractor (0)" if i == 0 else f"trailer {i}") if n <= 10 else None
        ax.plot(ca.X[:, i], ca.Y[:, i], color=segment_color(i), lw=1.4 if i == 0 else 1.1,
                label=lbl, zorder=2)
    k = max(0, int(outlines))
    if k:
        times = np.linspace(ca.t[0], ca.t[-1], k) if k > 1 else ca.t[:1]
        sub = ca.at(times)
        verts, faces, edges, bars = chain_polygons(sub, sizes)
        for j in range(len(times)):
            ax.add_collection(PolyCollection(list(verts[j]), facecolors=faces,
                                             edgecolors=edges, linewidths=0.6, alpha=0.55,
                                             zorder=3))
            if bars.shape[1]:
                ax.add_collection(LineCollection(list(bars[j]), colors=_DARK, linewidths=1.0,
                                                 zorder=4))
        r = _extent(_sizes(sizes, n))
        pts = np.column_stack([ca.X.ravel(), ca.Y.ravel()])
        ax.update_datalim(pts + r)
        ax.update_datalim(pts - r)
        ax.autoscale_view()
    if {"ref_x", "ref_y"} <= set(traj.names):   # a closed loop's reference
        rx, ry = np.asarray(traj["ref_x"], float), np.asarray(traj["ref_y"], float)
        ax.plot(rx, ry, "--", color="0.35", lw=1, label="reference", zorder=1)
        ok = np.isfinite(rx) & np.isfinite(ry)
        if ok.any():
            ax.update_datalim(np.column_stack([rx[ok], ry[ok]]))
            ax.autoscale_view()
    ax.plot(ca.X[0, 0], ca.Y[0, 0], "o", color="#2ca02c", ms=6, zorder=5,
            label="tractor start")
    ax.plot(ca.X[-1, 0], ca.Y[-1, 0], "s", color="#d62728", ms=6, zorder=5, label="tractor end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.4)
    legend_outside(ax)
    head = (f"tractor + {n} trailer{'s' if n != 1 else ''}: axle-midpoint paths"
            if title is None else title)
    if head:
        ax.set_title(head, fontsize=10)
    return finish_figure(fig) if own else fig


def plot_joint_angles(traj: Trajectory, ax=None, *, limit: float | None = None, steady=None):
    """Joint angles β_i(t) [rad], the jackknife limit ±``limit`` (dashed), the steady
    angles of ``steady`` (a :class:`SteadyTurn`, dotted) and, when the run ended in a
    jackknife, a cross on the joint that reached the limit. Joints with identical angles are
    drawn in distinct line styles (:func:`~wmrsim.viz.plots.plot_lines`); the legend sits
    right of the axes. Returns the figure."""
    ca = chain_arrays(traj)
    n = ca.n_trailers
    own = ax is None
    fig, ax = _axes(ax, figsize=(6.4, 3.6))
    if n <= 10:
        plot_lines(ax, ca.t, [(f"beta_{i + 1}", ca.BETA[:, i]) for i in range(n)],
                   colors=[segment_color(i + 1) for i in range(n)])
    for i in range(n):
        if n > 10:
            ax.plot(ca.t, ca.BETA[:, i], color=segment_color(i + 1), lw=1.3)
        if steady is not None and i < len(steady.beta) and math.isfinite(steady.beta[i]):
            ax.axhline(steady.beta[i], color=segment_color(i + 1), lw=0.9, ls=":")
    if limit is not None:
        for sgn in (1, -1):
            ax.axhline(sgn * limit, color="#d62728", lw=1.0, ls="--",
                       label="jackknife limit" if sgn == 1 else None)
    if steady is not None and n:
        beyond = limit is not None and any(abs(b) >= limit for b in steady.beta)
        ax.plot([], [], color="#555555", ls=":", lw=0.9,
                label="steady state" + (" (not reachable: beyond the jackknife limit)" if beyond
                                        else "" if steady.stable else " (unstable)"))
    if traj.status == "event" and n:
        k = int(np.argmax(np.abs(ca.BETA[-1])))
        ax.plot(ca.t[-1], ca.BETA[-1, k], "x", color="#d62728", ms=9, mew=2,
                label=f"jackknife (joint {k + 1})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint angle β [rad]")
    ax.grid(True, alpha=0.4)
    if n:
        legend_outside(ax, ncol=1)
    return finish_figure(fig) if own else fig


def plot_offtracking(traj: Trajectory, ax=None, *, steady=None, x_icr: float = 0.0):
    """Off-tracking: signed distance [m] of each trailer's axle midpoint from the path the
    tractor has driven so far (positive: to the left of it), against time; with ``steady`` the
    steady values
    ``sgn(R_0)·sqrt(R_0² + x_icr²) − R_i`` dotted. Undefined (not drawn) while a trailer has
    not reached the tractor's path; the axes title then says so
    (:func:`offtracking_undefined`). Returns the figure."""

    ca = chain_arrays(traj)
    n = ca.n_trailers
    own = ax is None
    fig, ax = _axes(ax, figsize=(6.4, 3.6))
    D = offtracking_arrays(ca)
    if n <= 10:
        plot_lines(ax, ca.t, [(f"trailer {i}", D[:, i - 1]) for i in range(1, n + 1)],
                   colors=[segment_color(i) for i in range(1, n + 1)])
    for i in range(1, n + 1):
        if n > 10:
            ax.plot(ca.t, D[:, i - 1], color=segment_color(i), lw=1.3)
        if steady is not None and steady.kind == "turn":
            r0 = math.copysign(math.hypot(steady.R[0], x_icr), steady.R[0])
            ax.axhline(r0 - steady.R[i], color=segment_color(i), lw=0.9, ls=":")
        elif steady is not None:
            ax.axhline(0.0, color=segment_color(i), lw=0.9, ls=":")
    if steady is not None and n:
        ax.plot([], [], color="#555555", ls=":", lw=0.9, label="steady state")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("off-tracking [m]")
    ax.grid(True, alpha=0.4)
    why = offtracking_undefined(traj, D)
    if why:
        ax.set_title(why, fontsize="small", loc="left", color="#555555")
    if n:
        legend_outside(ax, ncol=1)
    return finish_figure(fig) if own else fig


def offtracking_arrays(ca: ChainArrays) -> np.ndarray:
    """Off-tracking (n, N) [m] of every trailer at every sample of ``ca``
    (:func:`~wmrsim.models.trailer_turns.offtracking` against the path the tractor has driven
    so far; ``nan`` where undefined)."""
    from ..models.trailer_turns import offtracking

    if ca.n_trailers == 0:
        return np.zeros((ca.t.size, 0))
    return np.column_stack([offtracking(ca.X[:, 0], ca.Y[:, 0], ca.X[:, i], ca.Y[:, i],
                                        upto=np.arange(1, ca.t.size + 1))
                            for i in range(1, ca.n_trailers + 1)])


def offtracking_undefined(traj: Trajectory, D: np.ndarray) -> str | None:
    """Where the off-tracking ``D`` (n, N) [m] is undefined, in words; None when defined
    everywhere. Undefined samples are those of a trailer that has not reached the path the
    tractor drove yet — throughout when the chain reverses (``v_0 < 0``: the trailers lead)."""
    if D.size == 0:
        return "undefined: no trailers"
    bad = ~np.isfinite(D)
    if not bad.any():
        return None
    try:
        v = np.asarray(traj["v_0"], dtype=float)
    except KeyError:
        v = np.zeros(0)
    v = v[np.isfinite(v)]
    rev = v.size and bool(np.all(v <= 0)) and bool(np.any(v < 0))
    if bad.all():
        if rev:
            return ("undefined while reversing (v_0 < 0): the trailers lead and never reach "
                    "the path the tractor drove")
        if v.size and not v.any():
            return ("undefined: the tractor turns on the spot (v_0 = 0) and drives no path "
                    "for the trailers to follow")
        return "undefined: no trailer reached the path the tractor drove"
    share = 100.0 * bad.mean()
    return (f"not drawn where undefined ({share:.0f} % of samples): a trailer that has not "
            "reached the tractor's path yet" + (" (reversing)" if rev else ""))


# -- animation ------------------------------------------------------------------------------

class _ChainRenderer(_Renderer):
    """:class:`~wmrsim.viz.animate._Renderer` for a chain of bodies: the moving artists are
    one PolyCollection (bodies, wheels, hitches) and one LineCollection (drawbars); the trail
    is one LineCollection with a piece per segment, added to the background frame by frame."""

    def sample(self) -> np.ndarray:
        self.canvas.restore_region(self.background)
        if self.show_trail:
            self.trail.set_segments([np.column_stack([self.tr_X[:, i], self.tr_Y[:, i]])
                                     for i in range(self.tr_X.shape[1])])
            self.ax.draw_artist(self.trail)
        self._draw_chain(0)
        self.label.paste(self.times[0])
        out = np.asarray(self.canvas.buffer_rgba()).copy()
        self.reset()
        return out

    def _draw_chain(self, i: int) -> None:
        self.robot.set_verts(self.verts[i])
        self.ax.draw_artist(self.robot)
        if self.bars is not None:
            self.bars.set_segments(self.bar_segs[i])
            self.ax.draw_artist(self.bars)

    def frame(self, i: int, on_background=None):
        self.canvas.restore_region(self.bg)
        trail_rect = None
        if self.show_trail:
            k = int(self.cut[i])
            cur = self.now[i]                                        # (N+1, 2)
            pieces, pts = [], []
            for s in range(cur.shape[0]):
                px = np.concatenate([[self.last[s, 0]] if self.last is not None else [],
                                     self.tr_X[self.k:k, s], [cur[s, 0]]])
                py = np.concatenate([[self.last[s, 1]] if self.last is not None else [],
                                     self.tr_Y[self.k:k, s], [cur[s, 1]]])
                if px.size >= 2:
                    pieces.append(np.column_stack([px, py]))
                    pts.append(pieces[-1])
            self.k, self.last = k, cur.copy()
            if pieces:
                self.trail.set_segments(pieces)
                self.ax.draw_artist(self.trail)
                self.bg = self.canvas.copy_from_bbox(self.canvas.figure.bbox)
                allp = np.concatenate(pts)
                c, r = self.to_px(allp[:, 0], allp[:, 1])
                pad = self.trail_pad
                trail_rect = self._rect(r.min() - pad, r.max() + pad, c.min() - pad,
                                        c.max() + pad)
                if on_background is not None:
                    on_background(trail_rect)
        self._draw_chain(i)
        self.label.paste(self.times[i])
        return self.canvas.buffer_rgba(), self._rect(*self.robot_rects[i]), trail_rect


def animate_chain(traj: Trajectory, path, *, sizes=None, fps: float = 20,
                  max_frames: int | None = 200, size: tuple[int, int] = (640, 480),
                  fmt: str | None = None, trail: bool = True, progress=None, dpi: float = 100,
                  optimize: bool = True, title: str | None = None) -> Animation:
    """Animate a trailers trajectory to a GIF or MP4 file.

    Every segment is a rectangle of ``sizes`` (:class:`TrailerSizes`; Guide 1's defaults)
    with its wheels, the drawbars run P_{i−1} → H_i → P_i, and each axle midpoint leaves a
    trail in its segment's colour over the faint full paths. Frame timing, ``fps``,
    ``max_frames``, ``size``, ``fmt``, ``optimize``, ``progress`` and the returned
    :class:`~wmrsim.viz.animate.Animation` are as in :func:`wmrsim.viz.animate.animate`; the
    GIF/MP4 encoding is that module's. A 25 s run of Guide 1's two-trailer chain (200
    frames, 640 × 480) takes well under a second.
    """
    from matplotlib.collections import LineCollection, PolyCollection

    p = Path(path)
    fmt = _resolve_fmt(p, fmt)
    ffmpeg = None
    if fmt == "mp4":
        import shutil

        ffmpeg = shutil.which("ffmpeg")
        if ffmpeg is None:
            raise InputError("fmt='mp4' needs the ffmpeg program on PATH, and none was found; "
                             "write a GIF (fmt='gif')", "argument fmt")
    if not (math.isfinite(float(fps)) and float(fps) > 0):
        raise InputError(f"fps = {fps!r}; expected a number > 0", "argument fps")
    max_frames = 10**9 if max_frames is None else int(max_frames)
    if max_frames < 1:
        raise InputError(f"max_frames = {max_frames!r}; expected an integer >= 1 or None",
                         "argument max_frames")
    width, height = (int(v) for v in size)
    if fmt == "mp4" and (width % 2 or height % 2):
        raise InputError(f"size = {size!r}; H.264 needs even width and height", "argument size")

    ca = chain_arrays(traj)
    n_tr = ca.n_trailers
    dims = _sizes(sizes, n_tr)
    times, time_scale = _frame_times(ca.t, float(fps), max_frames)
    n = len(times)
    fr = ca.at(times)
    verts, faces, edges, bars = chain_polygons(fr, sizes)
    step = max(1, math.ceil(ca.t.size / 2000))
    tr_t, tr_X, tr_Y = ca.t[::step], ca.X[::step], ca.Y[::step]
    cut = np.searchsorted(tr_t, times, side="right")

    sc = dpi / 100.0
    ml, mb, mr, mt = (m * sc for m in _MARGINS)
    allx = np.concatenate([ca.X.ravel(), ca.XH.ravel()])
    ally = np.concatenate([ca.Y.ravel(), ca.YH.ravel()])
    pad = _extent(dims) * 1.08 + 0.02 * max(np.ptp(allx), np.ptp(ally), 1e-9)
    fig, canvas, ax, (xmin, xmax, ymin, ymax) = _map_axes(width, height, dpi, (ml, mb, mr, mt),
                                                          allx, ally, pad)
    for i in range(n_tr + 1):
        ax.plot(ca.X[:, i], ca.Y[:, i], color="#d0d0d0", lw=1.0, zorder=1)
    ax.plot(ca.X[0, 0], ca.Y[0, 0], "o", color="#2ca02c", ms=5, zorder=1)
    title = title if title is not None else f"tractor + {n_tr} trailers"
    if abs(time_scale - 1) > 0.02:
        title = f"{title}   (playback ×{time_scale:.3g})".strip()
    if title:
        ax.set_title(title, fontsize=10, loc="left")
    robot_art = PolyCollection(list(verts[0]), facecolors=faces, edgecolors=edges,
                               linewidths=0.8, animated=True, zorder=3)
    ax.add_collection(robot_art, autolim=False)
    bar_art = None
    if bars.shape[1]:
        bar_art = LineCollection(list(bars[0]), colors=_DARK, linewidths=1.4, animated=True,
                                 zorder=4)
        ax.add_collection(bar_art, autolim=False)
    trail_art = LineCollection([], colors=[segment_color(i) for i in range(n_tr + 1)],
                               linewidths=1.5, animated=True, zorder=2)
    ax.add_collection(trail_art, autolim=False)
    label, background = _static_background(fig, canvas, ax, times, sc)
    vx = np.concatenate([verts[..., 0].reshape(n, -1), bars[..., 0].reshape(n, -1)], axis=1)
    vy = np.concatenate([verts[..., 1].reshape(n, -1), bars[..., 1].reshape(n, -1)], axis=1)
    axes_box, robot_rects, to_px = _pixel_map(ax.bbox, height, (xmin, xmax, ymin, ymax), vx,
                                              vy, 2 + 1.4 * dpi / 72)
    renderer = _ChainRenderer(
        canvas=canvas, ax=ax, background=background, robot=robot_art, bars=bar_art,
        trail=trail_art, label=label, verts=verts, bar_segs=bars, times=times, cut=cut,
        tr_X=tr_X, tr_Y=tr_Y,
        now=np.stack([fr.X, fr.Y], axis=-1), show_trail=trail, robot_rects=robot_rects,
        axes_box=axes_box, to_px=to_px, trail_pad=2 + 1.5 * dpi / 72, size=(width, height),
    )
    return _encode(p, fmt, renderer, n, times, fps, time_scale, (width, height),
                   (xmin, xmax, ymin, ymax), axes_box, optimize, progress, ffmpeg)


# -- the registry's figures of the trailers model (wmrsim.registry) -----------------------------

def figure_segment_paths(traj: Trajectory, model, params, *, title: str, look=None):
    """``segment_paths``: :func:`plot_segment_paths` with the drawn sizes ``look``
    (:class:`TrailerSizes`)."""
    fig = plot_segment_paths(traj, sizes=look, title="")
    return finish_figure(fig, f"{title} — axle-midpoint paths")


def figure_joint_angles(traj: Trajectory, model, params, *, title: str, look=None):
    """``joint_angles``: :func:`plot_joint_angles` with the model's jackknife limit and the
    steady angles for constant inputs."""
    lim = model.jackknife_limit if model.event_names else None
    fig = plot_joint_angles(traj, limit=lim, steady=_steady(traj, params))
    return finish_figure(fig, f"{title} — joint angles")


def figure_offtracking(traj: Trajectory, model, params, *, title: str, look=None):
    """``offtracking``: :func:`plot_offtracking` (steady values for constant inputs); a
    :class:`~wmrsim.viz.plots.Skipped` with the reason when it is undefined throughout (e.g.
    the chain reverses), instead of an empty figure."""
    D = offtracking_arrays(chain_arrays(traj))
    if D.size == 0 or not np.isfinite(D).any():
        return Skipped(offtracking_undefined(traj, D))
    fig = plot_offtracking(traj, steady=_steady(traj, params), x_icr=float(params.x_icr))
    return finish_figure(fig, f"{title} — off-tracking")


def animation(traj: Trajectory, model, params, path, *, title: str, look=None, fps: float = 20,
              max_frames: int = 200, fmt=None, progress=None):
    """The trailers model's animation: :func:`animate_chain` with the drawn sizes ``look``."""
    return animate_chain(traj, path, sizes=look, fps=fps, max_frames=max_frames, fmt=fmt,
                         progress=progress, title=title)
