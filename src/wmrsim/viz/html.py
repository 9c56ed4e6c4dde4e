"""The interactive viewer: one self-contained HTML file per run or sweep (docs/viewer.md).

The page embeds plotly's JavaScript (``include_plotlyjs``: no CDN, no server, works offline),
one JSON block with the data, and a small script (:mod:`wmrsim.viz._viewer_js`) that moves
the robot with ``Plotly.restyle`` / ``Plotly.relayout`` — never one plotly frame per time
step, so a long run stays light.

What a **run** page holds (:func:`run_page_data`):

* the robot drawn to scale at ``n_frames`` display frames (at most ``max_frames``, chosen
  among the stored samples, so a frame shows a stored pose exactly): world-frame polygons,
  :class:`Layer` by layer (body, heading arrow, wheels turning and steering — from
  :func:`wmrsim.viz.draw.frame_polygons` —, trailers from
  :func:`wmrsim.viz.trailers.chain_polygons`, the skid-steer's friction arrows from
  :func:`wmrsim.viz.skid_steer.force_arrows`);
* every column of the trajectory (float64) for the linked time plots, drawn every
  ``stride``-th sample until "full resolution" is pressed; a run over ``max_values`` numbers
  keeps only the decimated columns and links to ``trajectory.csv``;
* the trail, the reference path (columns ``ref_x``, ``ref_y``, ``ref_theta`` when present) and
  the planned ``[path]`` poses when the scenario has one.

A **sweep** page (:func:`sweep_page_data`) holds the kept robots' decimated paths (float32),
percentile bands over the kept robots, the N final positions with the covariance ellipses,
a histogram of any final or sampled value, and per robot its sampled parameters (shown on
hover); a click on a path or a final position shows that robot's run: its path, its time
plots and its drawing (rigid, at zero steering) moving with the slider.

The robot's polygons are float32 in the page: about 1e-7 of the largest coordinate (0.1 mm
at 1 km from the origin).

Nothing here runs physics; plotly is imported only when a page is written
(``pip install 'wmrsim[viewer]'``).

Example (display frames are stored samples, evenly spread in time)::

    >>> import numpy as np
    >>> frame_indices(np.linspace(0.0, 1.0, 11), max_frames=3).tolist()
    [0, 5, 10]
"""

from __future__ import annotations

import base64
import html as _html
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from .draw import COLORS, RobotDrawing, frame_polygons, wheel_steering_from_trajectory

if TYPE_CHECKING:
    from ..sim.batch import BatchTrajectory
    from ..sim.trajectory import Trajectory

__all__ = ["Layer", "Viewer", "frame_indices", "finite_rows", "drawing_layers", "chain_layers",
           "force_layers", "reference_layers", "trailers_view", "skid_steer_view",
           "run_page_data", "sweep_page_data", "batch_sweep_data", "page_html", "write_page",
           "view", "MAX_FRAMES", "MAX_POINTS", "MAX_VALUES", "SWEEP_PATH_POINTS",
           "SWEEP_SERIES_VALUES", "SWEEP_MAX_ROBOTS", "REF_COLUMNS"]

#: Display frames of the robot at most (chosen among the stored samples).
MAX_FRAMES = 600
#: Samples per time-plot curve before "full resolution" is pressed.
MAX_POINTS = 2000
#: Numbers of a run's columns embedded in full at most (beyond: decimated + trajectory.csv).
MAX_VALUES = 1_500_000
#: Points of the kept robots' paths in a sweep page at most (decimated in time to fit).
SWEEP_PATH_POINTS = 50_000
#: Numbers of the kept robots' time series in a sweep page at most (decimated to fit).
SWEEP_SERIES_VALUES = 600_000
#: Robots whose final position, hover label and values a sweep page holds at most.
SWEEP_MAX_ROBOTS = 20_000
#: The reference columns of closed-loop runs, drawn when present.
REF_COLUMNS = ("ref_x", "ref_y", "ref_theta")

_WHEEL_ORDER = ("fixed", "steered", "castor", "swedish", "spherical")


def _need_plotly():
    try:
        import plotly.offline
    except ImportError as e:
        raise ImportError("the HTML viewer needs plotly, which is not installed; install "
                          "wmrsim's 'viewer' extra: pip install 'wmrsim[viewer]'") from e
    return plotly.offline


# -- encoding --------------------------------------------------------------------------------
def _b64(a, dtype: str = "f8") -> dict:
    """An array as ``{"b64", "dtype", "shape"}``: little-endian ``f8``/``f4``/``i4`` bytes in
    base64 (NaN and ±inf kept; a value beyond float32's range, ~3.4e38, is ±inf in ``f4``),
    decoded in the page into a typed array."""
    np_t = {"f8": "<f8", "f4": "<f4", "i4": "<i4"}[dtype]
    with np.errstate(over="ignore"):            # beyond float32: ±inf, as documented
        arr = np.ascontiguousarray(np.asarray(a), dtype=np_t)
    return {"b64": base64.b64encode(arr.tobytes()).decode("ascii"), "dtype": dtype,
            "shape": list(arr.shape)}


def _finite_list(a, digits: int = 9) -> list:
    """A small float array as a JSON list, non-finite values as ``null``."""
    a = np.asarray(a, float).ravel()
    return [round(float(v), digits) if math.isfinite(v) else None for v in a]


def _json_script(obj) -> str:
    """JSON for a ``<script type="application/json">`` block (``</`` escaped)."""
    s = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return s.replace("</", "<\\/").replace("<!--", "<\\!--")


# -- robot layers ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Layer:
    """One drawn part of the robot over the display frames.

    ``x``, ``y`` (n_frames, m) world coordinates [m]: one or more closed polygons (or
    polylines when ``fill`` is None) side by side, separated by NaN. ``fill``: fill colour;
    ``line``: outline colour; ``width``: outline width [px]; ``name``: legend label.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    fill: str | None
    line: str
    width: float = 1.0

    def __post_init__(self):
        x, y = np.asarray(self.x, float), np.asarray(self.y, float)
        if x.ndim != 2 or x.shape != y.shape:
            raise InputError(f"x has shape {x.shape}, y {y.shape}; expected equal (n_frames, "
                             "m) shapes", f"layer {self.name!r}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)

    def as_json(self) -> dict:
        """The layer for the page: coordinates as float32 (≈ 1e-7 relative)."""
        return {"name": self.name, "fill": self.fill, "line": self.line, "width": self.width,
                "m": int(self.x.shape[1]), "x": _b64(self.x, "f4"), "y": _b64(self.y, "f4")}


def _join(polys: Sequence[np.ndarray], close: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(n, m_k, 2) polygons → x, y (n, Σ(m_k + close + 1)): each closed (first vertex
    repeated) and followed by a NaN separator."""
    xs, ys = [], []
    for p in polys:
        p = np.asarray(p, float)
        if close:
            p = np.concatenate([p, p[:, :1]], axis=1)
        n = p.shape[0]
        xs += [p[..., 0], np.full((n, 1), np.nan)]
        ys += [p[..., 1], np.full((n, 1), np.nan)]
    return np.concatenate(xs, axis=1), np.concatenate(ys, axis=1)


def finite_rows(traj: Trajectory, names: Sequence[str]) -> np.ndarray:
    """(n,) bool: samples where ``t`` and every column of ``names`` present are finite (a
    failed run's last samples may not be)."""
    ok = np.isfinite(np.asarray(traj.t, float))
    for nm in names:
        if nm in traj.names:
            ok &= np.isfinite(np.asarray(traj[nm], float))
    return ok


def frame_indices(t, max_frames: int = MAX_FRAMES, valid=None) -> np.ndarray:
    """Indices (k,) of the samples shown as display frames: all finite samples when there are
    at most ``max_frames``, else the finite sample nearest to each of ``max_frames`` evenly
    spaced times (first and last included, duplicates dropped). ``valid`` (n,) bool: samples
    allowed (default: finite ``t``)."""
    t = np.asarray(t, float)
    ok = np.isfinite(t) if valid is None else (np.asarray(valid, bool) & np.isfinite(t))
    idx = np.flatnonzero(ok)
    if max_frames < 2:
        raise InputError(f"max_frames = {max_frames}; expected >= 2", "argument max_frames")
    if idx.size <= max_frames:
        return idx
    tv = t[idx]
    want = np.linspace(tv[0], tv[-1], max_frames)
    j = np.clip(np.searchsorted(tv, want), 1, tv.size - 1)
    j = np.where(np.abs(tv[j - 1] - want) <= np.abs(tv[j] - want), j - 1, j)
    return idx[np.unique(j)]


def _poses_at(traj: Trajectory, idx, names=("x", "y", "theta")) -> np.ndarray:
    return np.column_stack([np.asarray(traj[n], float)[idx] for n in names])


def drawing_layers(drawing: RobotDrawing, traj: Trajectory, idx,
                   steer_columns: Sequence[str] | None = None,
                   pose_names: Sequence[str] = ("x", "y", "theta")) -> list[Layer]:
    """The robot of ``drawing`` at the samples ``idx`` of ``traj``: body, heading arrow and
    one layer per wheel kind (wheels steered by the steering columns,
    :func:`~wmrsim.viz.draw.wheel_steering_from_trajectory`)."""
    idx = np.asarray(idx, int)
    poses = _poses_at(traj, idx, pose_names)
    steer = wheel_steering_from_trajectory(drawing, traj, steer_columns)[idx] \
        if drawing.n_groups else None
    fp = frame_polygons(drawing, poses, steer)
    v = fp.verts
    out = [Layer("body", *_join([v[:, fp.body]]), COLORS["body_face"], COLORS["body_edge"],
                 1.5)]
    if fp.arrow is not None:
        out.append(Layer("heading", *_join([v[:, fp.arrow]]), COLORS["arrow"], COLORS["arrow"]))
    for kind in _WHEEL_ORDER:
        parts = [v[:, s] for w, s in zip(drawing.wheels, fp.wheels) if w.kind == kind]
        if parts:
            out.append(Layer(f"{kind} wheels", *_join(parts), COLORS[kind],
                             COLORS["wheel_edge"]))
    return out


def reference_layers(drawing: RobotDrawing, traj: Trajectory, idx) -> list[Layer]:
    """The body outline of ``drawing`` at the reference pose ``(ref_x, ref_y, ref_theta)`` of
    the samples ``idx`` (closed-loop runs), unfilled; empty without those columns."""
    if not all(c in traj.names for c in REF_COLUMNS):
        return []
    poses = _poses_at(traj, np.asarray(idx, int), REF_COLUMNS)
    fp = frame_polygons(drawing, poses)
    return [Layer("reference pose", *_join([fp.verts[:, fp.body]]), None, "#2ca02c", 1.5)]


def chain_layers(traj: Trajectory, idx, sizes=None) -> list[Layer]:
    """A tractor with N trailers at the samples ``idx`` (:func:`wmrsim.viz.trailers.
    chain_polygons`): one layer per segment body, the wheels, the heading mark, the hitches
    and the drawbars."""
    from .trailers import chain_arrays, chain_polygons

    ca = chain_arrays(traj)
    t_sel = np.asarray(traj.t, float)[np.asarray(idx, int)]
    verts, faces, edges, bars = chain_polygons(ca.at(t_sel), sizes)
    groups: dict[tuple[str, str], list[int]] = {}
    for q, (f, e) in enumerate(zip(faces, edges)):
        groups.setdefault((f, e), []).append(q)
    out, seg = [], 0
    for (f, e), qs in groups.items():
        if f in ("#404040", "#222222", "#d35400"):
            name = {"#404040": "wheels", "#222222": "hitches", "#d35400": "heading"}[f]
        else:
            name = "tractor body" if seg == 0 else f"trailer {seg} body"
            seg += 1
        out.append(Layer(name, *_join([verts[:, q] for q in qs]), f, e))
    if bars.shape[1]:
        out.append(Layer("drawbars", *_join([bars[:, b] for b in range(bars.shape[1])],
                                            close=False), None, "#222222", 2.0))
    return out


def force_layers(traj: Trajectory, params, idx, length: float | None = None) -> list[Layer]:
    """The skid-steer's friction force on the robot at each wheel contact, as arrows
    (:func:`wmrsim.viz.skid_steer.force_arrows`, ``length`` [m] for the largest force of the
    run, default the wheelbase ``a + b``); empty without the columns ``F_x_1..4`` (a missing
    ``F_y_i`` counts as zero, as in the animation)."""
    from .skid_steer import FORCE_COLOR, force_arrows

    if not all(f"F_x_{i}" in traj.names for i in range(1, 5)):
        return []
    idx = np.asarray(idx, int)
    poses = _poses_at(traj, idx)
    if length is None:
        length = float(np.asarray(params.a)) + float(np.asarray(params.b))
    verts, fmax = force_arrows(traj, params, np.asarray(traj.t, float)[idx], poses, length)
    arrows = [verts[:, 7 * i:7 * i + 7] for i in range(4)]
    return [Layer(f"friction force (longest = {fmax:.3g} N)", *_join(arrows), FORCE_COLOR,
                  FORCE_COLOR)]


def trailers_view(traj: Trajectory, model, params, look, idx):
    """The trailers model in the viewer (its :mod:`wmrsim.registry` entry): the chain from
    its columns (:func:`chain_layers`, sizes from the scenario's look), one trail per
    segment, the tractor's pose read out. Returns ``(layers, trails, pose)``."""
    n = 0
    while f"x_{n + 1}" in traj.names:
        n += 1
    trails = [(f"x_{i}", f"y_{i}", "tractor" if i == 0 else f"trailer {i}")
              for i in range(n + 1)]
    return chain_layers(traj, idx, look), trails, ("x_0", "y_0", "theta_0")


def skid_steer_view(traj: Trajectory, model, params, look, idx):
    """The skid-steer models in the viewer: chassis and wheels
    (:func:`wmrsim.viz.skid_steer.skid_steer_drawing`) and the friction force at each
    contact (:func:`force_layers`), the reference pose when the run has one. Returns
    ``(layers, None, None)``."""
    from .skid_steer import skid_steer_drawing

    d = skid_steer_drawing(params)
    layers = reference_layers(d, traj, idx) + drawing_layers(d, traj, idx)
    return layers + force_layers(traj, params, idx), None, None


# -- run page --------------------------------------------------------------------------------
def _groups(names: Sequence[str], units: Sequence[str], kind: str) -> list[dict]:
    out: dict[str, list[str]] = {}
    for n, u in zip(names, units):
        out.setdefault(u, []).append(n)
    return [{"title": f"{kind} [{u}]" if u else kind, "names": ns} for u, ns in out.items()]


def _loop_groups(traj: Trajectory, controller_states: Sequence[str] = ()) -> list[dict]:
    """A closed loop's time plots, in this order: the tracking errors (``e_along``,
    ``e_cross`` [m]; ``e_heading`` [rad]), the inputs as applied (the trajectory's inputs,
    :func:`~wmrsim.control.closed_loop.output_trajectory`), the plant's states, the derived
    columns (reference, commands, feedforward), the controller's own states last."""
    internal = set(controller_states)
    err = [c for c in ("e_along", "e_cross") if c in traj.names]
    out = [{"title": "tracking errors [m]", "names": err},
           {"title": "heading error [rad]", "names": ["e_heading"]}]
    out += _groups(traj.input_names, traj.input_units, "inputs as applied")
    st = [(n, u) for n, u in zip(traj.state_names, traj.state_units) if n not in internal]
    out += _groups([n for n, _ in st], [u for _, u in st], "states")
    dr = [(n, u) for n, u in zip(traj.derived_names, traj.derived_units)
          if n not in ("e_along", "e_cross", "e_heading")]
    out += _groups([n for n, _ in dr], [u for _, u in dr], "derived")
    cs = [(n, u) for n, u in zip(traj.state_names, traj.state_units) if n in internal]
    out += _groups([n for n, _ in cs], [u for _, u in cs], "controller states")
    return [g for g in out if g["names"]]


def _extent(arrays) -> list[float]:
    if not arrays:
        return [-1.0, 1.0, -1.0, 1.0]
    xs = np.concatenate([np.asarray(a[0], float).ravel() for a in arrays])
    ys = np.concatenate([np.asarray(a[1], float).ravel() for a in arrays])
    ok = np.isfinite(xs) & np.isfinite(ys)
    if not ok.any():
        return [-1.0, 1.0, -1.0, 1.0]
    x0, x1, y0, y1 = xs[ok].min(), xs[ok].max(), ys[ok].min(), ys[ok].max()
    pad = 0.05 * max(x1 - x0, y1 - y0, 1e-3)
    return [float(x0 - pad), float(x1 + pad), float(y0 - pad), float(y1 + pad)]


def run_page_data(traj: Trajectory, layers: Sequence[Layer], idx, *, title: str = "",
                  trails: Sequence[tuple[str, str, str]] | None = None,
                  planned=None, csv_name: str | None = None,
                  max_points: int = MAX_POINTS, max_values: int = MAX_VALUES,
                  notes: Sequence[str] = (), pose: Sequence[str] | None = None,
                  controller_states: Sequence[str] = ()) -> dict:
    """The JSON block of a run page.

    ``layers``: the robot at the display frames ``idx`` (sample indices, (n_frames,));
    ``trails``: ``(x column, y column, label)`` drawn up to the current time (default: ``x``,
    ``y``); ``planned``: (k, 2+) planned path poses [m] (a scenario's ``[path]``), or None;
    ``csv_name``: the data file next to the page (linked when the full data is not
    embedded); ``notes``: lines shown under the title (e.g. what was left out); ``pose``: the
    columns of the reference point P marked and read out (default ``x, y, theta`` when
    present). A closed loop's page (columns ``e_cross``, ``e_heading``) orders its time plots
    by :func:`_loop_groups`; ``controller_states``: the loop's states that are the
    controller's (held inputs, integrators), plotted last.
    """
    idx = np.asarray(idx, int)
    for ly in layers:
        if ly.x.shape[0] != idx.size:
            raise InputError(f"layer {ly.name!r} has {ly.x.shape[0]} frames; expected "
                             f"{idx.size}", "argument layers")
    t = np.asarray(traj.t, float)
    n = t.size
    names = list(traj.names)
    values = n * (1 + len(names))
    full = values <= max_values
    stride = max(1, math.ceil(n / max_points))
    keep = np.arange(n) if full else np.unique(np.concatenate([np.arange(0, n, stride),
                                                               idx, [n - 1]]))
    cols = {nm: _b64(np.asarray(traj[nm], float)[keep]) for nm in names}
    units = dict(zip(names, traj.units))
    if trails is None:
        trails = [("x", "y", "path")] if {"x", "y"} <= set(names) else []
    trails = [tr for tr in trails if tr[0] in names and tr[1] in names]
    ref = ({"x": "ref_x", "y": "ref_y",
            "theta": "ref_theta" if "ref_theta" in names else None}
           if {"ref_x", "ref_y"} <= set(names) else None)
    ext_src = [(ly.x, ly.y) for ly in layers] + [(traj[a], traj[b]) for a, b, _ in trails]
    if ref is not None:
        ext_src.append((traj["ref_x"], traj["ref_y"]))
    plan = None
    if planned is not None:
        pp = np.asarray(planned, float)
        plan = {"x": _finite_list(pp[:, 0]), "y": _finite_list(pp[:, 1])}
        ext_src.append((pp[:, 0], pp[:, 1]))
    if pose is None:
        pose = [p for p in ("x", "y", "theta") if p in names] if {"x", "y"} <= set(names) \
            else None
    if {"e_cross", "e_heading"} <= set(names):
        groups = _loop_groups(traj, controller_states)
    else:
        groups = (_groups(traj.state_names, traj.state_units, "states")
                  + _groups(traj.input_names, traj.input_units, "inputs")
                  + _groups(traj.derived_names, traj.derived_units, "derived"))
    return {
        "kind": "run", "title": title or traj.model, "model": traj.model,
        "status": traj.status, "message": traj.message, "notes": list(notes),
        "n": int(n), "t": _b64(t[keep]), "rows": _b64(keep, "i4"), "full": bool(full),
        "stride": int(stride if full else 1), "csv": csv_name,
        "cols": cols, "units": units, "groups": groups,
        "frames": _b64(np.searchsorted(keep, idx), "i4"),
        "layers": [ly.as_json() for ly in layers],
        "trails": [{"x": a, "y": b, "name": lbl} for a, b, lbl in trails],
        "pose": list(pose) if pose else None, "ref": ref, "planned": plan,
        "extent": _extent(ext_src),
    }


# -- sweep page ------------------------------------------------------------------------------
def _percentiles(v: np.ndarray, qs) -> np.ndarray:
    """Percentiles over axis 0 of (k, n_t) ignoring NaN; NaN where fewer than 10 (or all)
    robots run."""
    import warnings

    alive = np.sum(np.isfinite(v), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = np.nanpercentile(v, qs, axis=0) if v.shape[0] else np.full((len(qs), v.shape[1]),
                                                                       np.nan)
    return np.where(alive >= min(10, max(v.shape[0], 1)), p, np.nan)


def _label(names, units, values) -> str:
    return "<br>".join(f"{n} = {v:.6g}{(' ' + u) if u else ''}"
                       for n, u, v in zip(names, units, values))


def _sweep_reference(names, kept, tp) -> dict | None:
    """A closed-loop sweep's reference in the paths plane: the kept robots' ``ref_x``,
    ``ref_y`` at the path samples ``tp`` — one line when they are the same for every kept
    robot ("reference"), else robot 0's ("reference of robot 0"); None without them."""
    names = list(names)
    if not ({"ref_x", "ref_y"} <= set(names)) or kept.shape[0] == 0:
        return None
    r = kept[:, :, [names.index("ref_x"), names.index("ref_y")]]
    same = bool(np.all((r == r[:1]) | ~np.isfinite(r)))
    return {"x": _finite_list(r[0, tp, 0]), "y": _finite_list(r[0, tp, 1]),
            "name": "reference" if same else "reference of robot 0"}


def sweep_page_data(*, title: str, t, names: Sequence[str], units: Sequence[str], kept,
                    kept_status, pose: Sequence[str], final_columns: Sequence[str],
                    final_units: Sequence[str], finals, status, event, t_end,
                    sample_names: Sequence[str], sample_units: Sequence[str], samples,
                    body: RobotDrawing | None = None, notes: Sequence[str] = (),
                    path_points: int = SWEEP_PATH_POINTS,
                    series_values: int = SWEEP_SERIES_VALUES,
                    max_robots: int = SWEEP_MAX_ROBOTS) -> dict:
    """The JSON block of a sweep page.

    ``t`` (n_t,) [s]; ``kept`` (k, n_t, c): the kept robots' columns ``names`` (units
    ``units``), NaN/inf after a robot stopped, ``kept_status`` (k,); ``pose``: the names of
    x, y (and θ) among ``names``; ``finals`` (N, f) final values of ``final_columns`` of all
    N robots, ``status``/``event``/``t_end`` (N,); ``samples`` (N, m) each robot's sampled
    values of ``sample_names``; ``body``: the nominal drawing, drawn rigidly (zero steering)
    at the selected robot's pose. The paths are decimated in time to at most ``path_points``
    points in all, the time series to ``series_values`` numbers (both float32); the final
    positions, hover labels and histograms hold the first ``max_robots`` robots (the
    covariance ellipses are of all N).
    """
    from .batch import covariance_ellipse

    t = np.asarray(t, float)
    kept = np.asarray(kept, float)
    kept = np.where(np.isfinite(kept), kept, np.nan)
    k, n_t = kept.shape[0], t.size
    pi = [list(names).index(p) for p in pose[:2]]
    th = list(names).index(pose[2]) if len(pose) > 2 and pose[2] in names else None
    sp = max(1, math.ceil(k * n_t / max(path_points, 1)))
    ss = max(1, math.ceil(k * n_t * len(names) / max(series_values, 1)))
    tp, ts = np.arange(0, n_t, sp), np.arange(0, n_t, ss)
    if tp[-1] != n_t - 1:
        tp = np.append(tp, n_t - 1)
    if ts[-1] != n_t - 1:
        ts = np.append(ts, n_t - 1)
    status = np.asarray(status).astype(str)
    finals = np.asarray(finals, float)
    ok = status != "failed"
    xy = finals[ok][:, :2]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    ellipses = []
    if xy.shape[0] > 2:
        m, c = xy.mean(axis=0), np.cov(xy.T)
        for s in (1, 2, 3):
            e = covariance_ellipse(m, c, s)
            ellipses.append({"k": s, "x": _finite_list(e[:, 0]), "y": _finite_list(e[:, 1])})
        mean = _finite_list(m)
        cov = np.asarray(c).tolist()
    else:
        mean, cov = None, None
    qs = (5, 25, 50, 75, 95)
    bands = {p: _percentiles(kept[:, tp, j], qs) for p, j in zip(pose[:2], pi)}
    samples = np.asarray(samples, float).reshape(len(status), -1)
    n_all = len(status)
    notes = list(notes)
    if n_all > max_robots:      # per-robot points, hovers and histograms: the first ones
        notes.append(f"final positions, hovers and histograms: the first {max_robots} of "
                     f"{n_all} robots (the ellipses and summary.json: all of them)")
        status, finals, samples = status[:max_robots], finals[:max_robots], \
            samples[:max_robots]
        event, t_end = list(event)[:max_robots], np.asarray(t_end, float)[:max_robots]
    labels = [f"robot {i} ({status[i]}{', ' + str(event[i]) if event[i] else ''})"
              + ("<br>" + _label(sample_names, sample_units, samples[i]) if samples.shape[1]
                 else "") for i in range(len(status))]
    out = {
        "kind": "sweep", "title": title, "notes": notes, "n_robots": int(len(status)),
        "n_all": int(n_all),
        "kept": int(k), "pose": list(pose),
        "tp": _b64(t[tp], "f4"), "px": _b64(kept[:, tp, pi[0]], "f4"),
        "py": _b64(kept[:, tp, pi[1]], "f4"),
        "bands": {p: {"q": list(qs), "v": _b64(bands[p], "f4")} for p in pose[:2]},
        "ts": _b64(t[ts], "f4"), "series": _b64(kept[:, ts, :], "f4"),
        "names": list(names), "units": list(units),
        "theta": th, "pidx": pi, "kept_status": [str(s) for s in kept_status],
        "final_columns": list(final_columns), "final_units": list(final_units),
        "finals": _b64(finals, "f4"), "status": status.tolist(),
        "event": [str(e) for e in event], "t_end": _b64(np.asarray(t_end, float), "f4"),
        "sample_names": list(sample_names), "sample_units": list(sample_units),
        "samples": _b64(samples, "f4"), "labels": labels,
        "ellipses": ellipses, "mean": mean, "cov": cov,
        "body": None, "strides": {"path": int(sp), "series": int(ss)},
        "ref": _sweep_reference(names, kept, tp),
    }
    if body is not None:
        fp = frame_polygons(body, np.zeros((1, 3)))
        parts = [("body", fp.body, COLORS["body_face"], COLORS["body_edge"])]
        if fp.arrow is not None:
            parts.append(("heading", fp.arrow, COLORS["arrow"], COLORS["arrow"]))
        parts += [(w.name, s, COLORS[w.kind], COLORS["wheel_edge"])
                  for w, s in zip(body.wheels, fp.wheels)]
        polys = []
        for nm, s, f, e in parts:
            v = fp.verts[0, s]
            v = np.vstack([v, v[:1]])
            polys.append({"name": nm, "fill": f, "line": e, "x": _finite_list(v[:, 0], 6),
                          "y": _finite_list(v[:, 1], 6)})
        out["body"] = polys
    return out


def batch_sweep_data(batch: BatchTrajectory, *, title: str = "", keep: int = 500,
                     body: RobotDrawing | None = None) -> dict:
    """:func:`sweep_page_data` of an in-memory :class:`~wmrsim.sim.batch.BatchTrajectory`:
    the first ``keep`` robots' columns, the final pose of all, and as "sampled" values the
    parameters that differ between robots (as in ``to_xarray``: ``param.<name>``) and the
    initial states that do (``initial.<name>``)."""
    from ..sim.batch import _leaf_paths

    names = list(batch.names)
    units = list(batch.state_units + batch.input_units + batch.derived_units)
    pose = [p for p in ("x", "y", "theta") if p in names]
    if len(pose) < 2:
        pose = list(batch.state_names[:2])
    kept = np.concatenate([batch.x[:keep], batch.u[:keep], batch.derived[:keep]], axis=2)
    kept = np.where(batch.valid[:keep, :, None], kept, np.nan)
    finals = np.column_stack([batch.final(c) for c in pose])
    snames, svals = [], []
    if batch.params is not None and batch.param_axes is not None:
        pn, leaves, _ = _leaf_paths(batch.params)
        _, axes, _ = _leaf_paths(batch.param_axes)
        for nm, a, ax in zip(pn, leaves, axes):
            a = np.asarray(a)
            if ax != 0 or a.ndim not in (1, 2) or a.shape[0] != len(batch):
                continue
            cols = [(f"param.{nm}", a)] if a.ndim == 1 else [
                (f"param.{nm}[{j}]", a[:, j]) for j in range(a.shape[1])]
            for cn, v in cols:
                if np.any(v != v[0]):
                    snames.append(cn)
                    svals.append(np.asarray(v, float))
    sunits = [""] * len(snames)
    for j, (nm, un) in enumerate(zip(batch.state_names, batch.state_units)):
        v = np.asarray(batch.x[:, 0, j], float)
        if v.size and np.any(v != v[0]):
            snames.append(f"initial.{nm}")
            svals.append(v)
            sunits.append(un)
    samples = np.column_stack(svals) if svals else np.zeros((len(batch), 0))
    unit = dict(zip(names, units))
    return sweep_page_data(
        title=title or f"{batch.model}: {len(batch)} robots", t=batch.t, names=names,
        units=units, kept=kept, kept_status=batch.status[:keep], pose=pose,
        final_columns=pose, final_units=[unit[p] for p in pose], finals=finals,
        status=batch.status, event=batch.event, t_end=batch.t_end, sample_names=snames,
        sample_units=sunits, samples=samples, body=body,
        notes=[f"the first {min(keep, len(batch))} of {len(batch)} robots are kept for the "
               "paths and time plots"] if len(batch) > keep else [])


# -- the page --------------------------------------------------------------------------------
def page_html(data: Mapping, plotly_src: str | None = None) -> str:
    """The viewer page for a run or sweep JSON block: the data, the preview script (the
    paths drawn on a canvas at once, before plotly's JavaScript is compiled) and the viewer's
    script inline; plotly's JavaScript inline too (a self-contained page: the default) or,
    with ``plotly_src`` (a URL relative to the page, e.g. ``"../plotly-2.35.2.min.js"`` from
    :func:`shared_plotly`), loaded from that file: a folder of pages then shares one copy
    (≈ 4.8 MB) instead of one per page."""
    from ._viewer_js import CSS, PREVIEW, SCRIPT

    po = _need_plotly()
    title = _html.escape(str(data.get("title", "wmrsim")))
    if plotly_src is None:
        lib = f"<script type='text/plain' id='wmrsim-plotly'>{po.get_plotlyjs()}</script>"
    else:
        lib = (f"<script type='text/plain' id='wmrsim-plotly' "
               f"data-src='{_html.escape(str(plotly_src), quote=True)}'></script>")
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{title} — wmrsim viewer</title>"
            f"<meta name='generator' content='wmrsim'><style>{CSS}</style></head><body>"
            f"<script type='application/json' id='wmrsim-data'>{_json_script(data)}</script>"
            f"<div id='preview'></div><div id='app'></div><script>{SCRIPT}</script>"
            f"<script>{PREVIEW}</script>{lib}</body></html>\n")


def shared_plotly(folder: str | Path) -> str:
    """Write plotly's JavaScript once into ``folder`` as ``plotly-<version>.min.js`` (kept
    when already there whole: same size) and return that file's name, for the
    ``plotly_src`` of the pages of the folders inside ``folder`` (``"../" + name``)."""
    from .._files import atomic_write_text

    po = _need_plotly()
    import plotly

    name = f"plotly-{plotly.__version__}.min.js"
    text = po.get_plotlyjs()
    target = Path(folder) / name
    size = len(text.encode("utf-8"))
    try:
        whole = target.is_file() and not target.is_symlink() and target.stat().st_size == size
    except OSError:
        whole = False
    if not whole:
        atomic_write_text(target, text)
    return name


def write_page(path: str | Path, data: Mapping, plotly_src: str | None = None) -> Path:
    """Write :func:`page_html` of ``data`` to ``path`` atomically; returns the path."""
    from .._files import atomic_write_text

    p = Path(path)
    atomic_write_text(p, page_html(data, plotly_src))
    return p


class Viewer:
    """A viewer page held in memory: shows inline in Jupyter (``_repr_html_``: the page in an
    ``<iframe srcdoc>``, isolated from the notebook's own scripts), ``save(path)`` writes it.
    ``data``: its JSON block; ``html``: the page."""

    def __init__(self, data: Mapping, height: int = 900):
        self.data = dict(data)
        self.height = int(height)
        self._html: str | None = None

    @property
    def html(self) -> str:
        if self._html is None:
            self._html = page_html(self.data)
        return self._html

    def save(self, path: str | Path) -> Path:
        """Write the page to ``path`` (atomically)."""
        from .._files import atomic_write_text

        p = Path(path)
        atomic_write_text(p, self.html)
        return p

    def __repr__(self) -> str:
        """``<Viewer run 'title'>`` (the page is built on first use of :attr:`html`)."""
        return f"<Viewer {self.data.get('kind', '?')} {self.data.get('title', '')!r}>"

    def _repr_html_(self) -> str:
        """The page in a sandboxed ``<iframe srcdoc>`` (scripts allowed, nothing else)."""
        doc = _html.escape(self.html, quote=True)
        return (f"<iframe srcdoc=\"{doc}\" style='width:100%;height:{self.height}px;"
                "border:0' sandbox='allow-scripts allow-downloads'></iframe>")


def view(result, drawing: RobotDrawing | None = None, *, title: str = "",
         steer_columns: Sequence[str] | None = None, planned=None,
         max_frames: int = MAX_FRAMES) -> Viewer:
    """The viewer of a :class:`~wmrsim.sim.trajectory.Trajectory` or
    :class:`~wmrsim.sim.batch.BatchTrajectory`, for Jupyter (``wmrsim.view(traj)`` as the last
    line of a cell) or to save.

    ``drawing``: the robot (default: trailers are drawn from their columns, a trajectory with
    ``x, y, theta`` as :func:`~wmrsim.viz.draw.unicycle_drawing`); ``planned``: (k, 2+)
    planned path poses. Needs plotly (``pip install 'wmrsim[viewer]'``).
    """
    from ..sim.batch import BatchTrajectory
    from ..sim.trajectory import Trajectory
    from .draw import unicycle_drawing

    _need_plotly()
    if isinstance(result, BatchTrajectory):
        return Viewer(batch_sweep_data(result, title=title, body=drawing))
    if not isinstance(result, Trajectory):
        raise InputError(f"got {type(result).__name__}; expected a Trajectory or a "
                         "BatchTrajectory", "argument result")
    chain = drawing is None and "theta_0" in result.names
    pose = ("x_0", "y_0", "theta_0") if chain else ("x", "y", "theta")
    idx = frame_indices(result.t, max_frames, finite_rows(result, pose))
    if chain:
        layers = chain_layers(result, idx)
        trails = [(f"x_{i}", f"y_{i}", f"segment {i}") for i in range(10)
                  if f"x_{i}" in result.names]
    elif set(pose) <= set(result.names):
        d = drawing or unicycle_drawing()
        layers = reference_layers(d, result, idx) + drawing_layers(d, result, idx,
                                                                    steer_columns)
        trails = None
    else:                                   # no pose to draw: the time plots only
        layers, trails = [], None
    return Viewer(run_page_data(result, layers, idx, title=title, trails=trails,
                                planned=planned, pose=pose if chain else None))
