"""How to draw a robot: body outline, wheels and heading arrow in the robot frame.

A :class:`RobotDrawing` is pure geometry in the robot frame (x forward, y left, metres,
radians; docs/physics.md §1.1). It knows nothing of matplotlib: :func:`frame_polygons` turns a
drawing plus poses ``(x, y, θ)`` and steering values into world-frame polygons, which
:mod:`wmrsim.viz.plots` and :mod:`wmrsim.viz.animate` hand to matplotlib.

A wheel centred at ``c`` with plane heading ``ψ`` (the angle of its rolling direction
``u = (cos ψ, sin ψ)`` in the robot frame) is drawn as a rectangle ``2r`` long along ``u`` and
``width`` wide (a spherical wheel as a disc of radius ``r``). For a wheel of the table,
``u = (sin(α+β), −cos(α+β))``, i.e. ``ψ = α + β − π/2``; steered wheels get β from
:func:`wmrsim.kinematics.wheel_betas` for the steering values of each frame, so Ackermann
groups turn their wheels by different angles. A castor wheel's centre sits ``d`` from its
pivot along ``u`` (the pivot is the table position; the castor row's ``+ d`` term).

Example::

    >>> import numpy as np
    >>> d = unicycle_drawing(radius=0.2, wheel_radius=0.05)
    >>> [w.kind for w in d.wheels], round(d.arrow, 3)
    (['fixed', 'fixed'], 0.16)
    >>> polys = frame_polygons(d, np.array([[1.0, 2.0, np.pi / 2]]))
    >>> np.round(polys.verts[0, polys.arrow][3], 3).tolist()   # arrow tip points along +y
    [1.0, 2.16]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, suggest

if TYPE_CHECKING:
    from ..kinematics.robot import Robot
    from ..sim.trajectory import Trajectory

__all__ = [
    "WheelDrawing",
    "RobotDrawing",
    "FramePolygons",
    "drawing_from_robot",
    "drawing_as_dict",
    "drawing_from_dict",
    "unicycle_drawing",
    "wheel_steering_from_trajectory",
    "sample_poses",
    "frame_polygons",
    "COLORS",
]

WHEEL_KINDS = ("fixed", "steered", "castor", "swedish", "spherical")

#: Colours used by plots and animations (matplotlib colour strings, all opaque).
COLORS = {
    "body_face": "#aecde8",
    "body_edge": "#1f4e79",
    "arrow": "#d35400",
    "path": "#c8c8c8",
    "trail": "#1f77b4",
    "start": "#2ca02c",
    "end": "#d62728",
    "wheel_edge": "#111111",
    "fixed": "#404040",
    "steered": "#b03a2e",
    "castor": "#7f8c8d",
    "swedish": "#34495e",
    "spherical": "#8e44ad",
}

_SPHERE_SIDES = 12


@dataclass(frozen=True)
class WheelDrawing:
    """One wheel in the robot frame.

    Attributes
    ----------
    x, y: pivot position [m] (the table position ``(l cos α, l sin α)``).
    psi0: plane heading ψ at zero steering [rad]; the rolling direction is ``(cos ψ, sin ψ)``.
    length: drawn length along the plane [m] (``2r``).
    width: drawn width across the plane [m].
    kind: ``fixed``, ``steered``, ``castor``, ``swedish`` or ``spherical`` (sets the colour;
        ``spherical`` is drawn as a disc of diameter ``length``).
    group: index of the steering group that turns this wheel, or ``None``.
    offset: castor offset d [m]: the wheel centre is ``(x, y) + offset·(cos ψ, sin ψ)``.
    name: the wheel's name (for legends and messages).
    """

    x: float
    y: float
    psi0: float
    length: float
    width: float
    kind: str = "fixed"
    group: int | None = None
    offset: float = 0.0
    name: str = ""

    def __post_init__(self):
        for f in ("x", "y", "psi0", "length", "width", "offset"):
            v = float(getattr(self, f))
            if not math.isfinite(v):
                raise InputError(f"{f} = {v}; expected a finite number", f"wheel {self.name!r}")
            object.__setattr__(self, f, v)
        if not (self.length > 0 and self.width > 0):
            raise InputError(f"length = {self.length:g} m, width = {self.width:g} m; both must "
                             "be > 0", f"wheel {self.name!r}")
        if self.kind not in WHEEL_KINDS:
            raise InputError(f"kind = {self.kind!r}{suggest(self.kind, WHEEL_KINDS)}; expected "
                             f"one of {', '.join(WHEEL_KINDS)}", f"wheel {self.name!r}")
        if self.group is not None and (not isinstance(self.group, int) or self.group < 0):
            raise InputError(f"group = {self.group!r}; expected None or an index >= 0",
                             f"wheel {self.name!r}")

    def outline(self) -> np.ndarray:
        """(m, 2) outline in the wheel's own frame (x along the plane, centred) [m]."""
        if self.kind == "spherical":
            a = np.linspace(0.0, 2 * np.pi, _SPHERE_SIDES, endpoint=False)
            return 0.5 * self.length * np.column_stack([np.cos(a), np.sin(a)])
        hl, hw = 0.5 * self.length, 0.5 * self.width
        return np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])


@dataclass(frozen=True, eq=False)
class RobotDrawing:
    """How to draw a robot in its own frame (x forward, y left; metres, radians).

    Attributes
    ----------
    body: (k, 2) body outline polygon [m], k >= 3 (stored read-only, float64).
    wheels: the wheels, drawn on top of the body in this order.
    arrow: heading arrow length [m], drawn from P along +x (0: no arrow).
    steering_names: one name per steering group (the robot's steering coordinates); also
        the default trajectory columns looked up by :func:`wheel_steering_from_trajectory`.
    coupling: optional ``f(steer) -> psi``: steering values (n, n_groups) [rad] to every
        wheel's plane heading (n, n_wheels) [rad]. ``None``: a steered wheel's heading is
        ``psi0 + steer[:, group]`` (a linked group).
    name: label (the robot's name).
    """

    body: np.ndarray
    wheels: tuple[WheelDrawing, ...] = ()
    arrow: float = 0.0
    steering_names: tuple[str, ...] = ()
    coupling: Callable[[np.ndarray], np.ndarray] | None = None
    name: str = ""

    def __post_init__(self):
        body = np.array(self.body, dtype=float)
        if body.ndim != 2 or body.shape[1] != 2 or body.shape[0] < 3:
            raise InputError(f"body has shape {body.shape}; expected (k, 2) with k >= 3",
                             "argument body")
        if not np.all(np.isfinite(body)):
            raise InputError("body has non-finite vertices", "argument body")
        body.setflags(write=False)
        object.__setattr__(self, "body", body)
        object.__setattr__(self, "wheels", tuple(self.wheels))
        object.__setattr__(self, "steering_names", tuple(str(s) for s in self.steering_names))
        arrow = float(self.arrow)
        if not (math.isfinite(arrow) and arrow >= 0):
            raise InputError(f"arrow = {arrow}; expected a length >= 0 m", "argument arrow")
        object.__setattr__(self, "arrow", arrow)
        for w in self.wheels:
            if w.group is not None and w.group >= self.n_groups:
                raise InputError(f"group = {w.group}, but the drawing has {self.n_groups} "
                                 f"steering groups {list(self.steering_names)}",
                                 f"wheel {w.name!r}")

    @property
    def n_groups(self) -> int:
        """Number of steering coordinates."""
        return len(self.steering_names)

    @property
    def extent(self) -> float:
        """Radius [m] about P of a disc that holds the drawing at any steering."""
        r = float(np.max(np.hypot(self.body[:, 0], self.body[:, 1])))
        r = max(r, self.arrow)
        for w in self.wheels:
            r = max(r, math.hypot(w.x, w.y) + abs(w.offset) + math.hypot(w.length, w.width) / 2)
        return r

    def wheel_headings(self, steer=None) -> np.ndarray:
        """Plane heading ψ of every wheel [rad], shape (n, n_wheels).

        ``steer``: (n, n_groups) or (n_groups,) steering values [rad]; ``None`` means zero
        steering (n = 1).
        """
        g = self.n_groups
        if steer is None:
            steer = np.zeros((1, g))
        s = np.asarray(steer, dtype=float)
        if s.ndim == 1:
            s = s[None, :]
        if s.ndim != 2 or s.shape[1] != g:
            raise InputError(f"steer has shape {np.shape(steer)}; expected (n, {g}) for the "
                             f"steering groups {list(self.steering_names)}", "argument steer")
        if self.coupling is not None:
            psi = np.asarray(self.coupling(s), dtype=float)
            if psi.shape != (s.shape[0], len(self.wheels)):
                raise InputError(f"coupling returned shape {psi.shape}; expected "
                                 f"{(s.shape[0], len(self.wheels))}", "RobotDrawing.coupling")
            return psi
        psi = np.tile(np.array([w.psi0 for w in self.wheels], dtype=float), (s.shape[0], 1))
        for j, w in enumerate(self.wheels):
            if w.group is not None:
                psi[:, j] += s[:, w.group]
        return psi


def _robot_headings(robot: Robot, steer: np.ndarray) -> np.ndarray:
    """Coupling of :func:`drawing_from_robot`: ψ = α + β(steer) − π/2, shape (n, n_wheels)."""
    from ..kinematics.constraints import wheel_betas

    tab = robot.table()
    betas = wheel_betas(robot, [steer[:, k] for k in range(steer.shape[1])], xp=np, table=tab)
    n = steer.shape[0]
    cols = [np.broadcast_to(np.asarray(a + b - np.pi / 2, dtype=float), (n,))
            for a, b in zip(tab["alpha"], betas)]
    return np.column_stack(cols) if cols else np.zeros((n, 0))


#: The keys of a wheel in :func:`drawing_as_dict`.
_WHEEL_KEYS = ("x", "y", "psi0", "length", "width", "kind", "group", "offset", "name")


def drawing_as_dict(d: RobotDrawing, robot_table: dict | None = None) -> dict:
    """A :class:`RobotDrawing` as plain JSON data (what a run folder's ``meta.json`` keeps
    under ``drawing.geometry``): ``body`` (k, 2) [m], ``wheels`` (one object per wheel with
    the :class:`WheelDrawing` fields, lengths [m], angles [rad]), ``arrow`` [m],
    ``steering_names``, ``name``, and ``robot``: the robot's wheel table (the robot file's
    table, data) when the drawing steers its wheels through a coupling — the coupling is
    rebuilt from it by :func:`drawing_from_dict` — else None. A drawing with a coupling and
    no ``robot_table`` is an :class:`InputError` (the coupling is code, not data)."""
    if d.coupling is not None and robot_table is None:
        raise InputError("the drawing steers its wheels through a coupling function; give "
                         "the robot's table to rebuild it", "argument robot_table")
    return {"body": np.asarray(d.body, dtype=float).tolist(),
            "wheels": [{k: getattr(w, k) for k in _WHEEL_KEYS} for w in d.wheels],
            "arrow": float(d.arrow), "steering_names": list(d.steering_names),
            "name": d.name, "robot": robot_table if d.coupling is not None else None}


def drawing_from_dict(data, where: str = "drawing") -> RobotDrawing:
    """The :class:`RobotDrawing` of :func:`drawing_as_dict`'s data (read from a file: every
    field checked). A ``robot`` table gives the coupling of :func:`drawing_from_robot`
    (:func:`wmrsim.kinematics.robot_from_dict`). :class:`InputError` naming ``where``'s key
    for a missing or malformed field."""
    from ..errors import shown

    if not isinstance(data, dict):
        raise InputError(f"{shown(data)}; expected an object (a robot drawing)", where)

    def num(v, key):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{shown(v)}; expected a finite number", f"{where}: {key}")
        return float(v)

    body = data.get("body")
    if not isinstance(body, list) or not all(isinstance(r, list) and len(r) == 2 for r in body):
        raise InputError(f"{shown(body)}; expected a list of [x, y] vertices [m]",
                         f"{where}: body")
    body = [[num(a, "body"), num(b, "body")] for a, b in body]
    ws = data.get("wheels", [])
    if not isinstance(ws, list):
        raise InputError(f"{shown(ws)}; expected a list of wheels", f"{where}: wheels")
    wheels = []
    for i, w in enumerate(ws):
        at = f"wheels[{i}]"
        if not isinstance(w, dict) or set(w) != set(_WHEEL_KEYS):
            raise InputError(f"{shown(w)}; expected an object with keys "
                             f"{', '.join(_WHEEL_KEYS)}", f"{where}: {at}")
        g = w["group"]
        if g is not None and (isinstance(g, bool) or not isinstance(g, int) or g < 0):
            raise InputError(f"{shown(g)}; expected a steering group index or null",
                             f"{where}: {at}.group")
        if w["kind"] not in WHEEL_KINDS or not isinstance(w["name"], str):
            raise InputError(f"kind = {shown(w['kind'])}, name = {shown(w['name'])}; expected "
                             "a wheel kind and a name", f"{where}: {at}")
        wheels.append(WheelDrawing(
            **{k: num(w[k], f"{at}.{k}") for k in ("x", "y", "psi0", "length", "width",
                                                   "offset")},
            kind=w["kind"], group=g, name=w["name"]))
    names = data.get("steering_names", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise InputError(f"{shown(names)}; expected a list of names", f"{where}: steering_names")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise InputError(f"{shown(name)}; expected a string", f"{where}: name")
    coupling = None
    if data.get("robot") is not None:
        from ..kinematics.robot import robot_from_dict

        if not isinstance(data["robot"], dict):
            raise InputError(f"{shown(data['robot'])}; expected a robot table",
                             f"{where}: robot")
        robot = robot_from_dict(data["robot"], f"{where}: robot")
        if len(robot.wheels) != len(wheels) or tuple(robot.steering_names) != tuple(names):
            raise InputError("the robot table does not match the drawing's wheels and "
                             "steering", f"{where}: robot")
        coupling = partial(_robot_headings, robot)
    return RobotDrawing(body=np.array(body, dtype=float).reshape(-1, 2), wheels=tuple(wheels),
                        arrow=num(data.get("arrow", 0.0), "arrow"), steering_names=names,
                        coupling=coupling, name=name)


def _disc(radius: float, sides: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of (m, 2) points."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _is_round(pos: np.ndarray, psi: np.ndarray) -> bool:
    """N >= 3 wheels at one distance from P, equally spaced in angle, planes tangent."""
    n = len(pos)
    if n < 3:
        return False
    rad = np.hypot(pos[:, 0], pos[:, 1])
    if rad.min() <= 0 or rad.max() - rad.min() > 1e-6 * rad.max():
        return False
    ang = np.sort(np.mod(np.arctan2(pos[:, 1], pos[:, 0]), 2 * np.pi))
    gaps = np.diff(np.append(ang, ang[0] + 2 * np.pi))
    if np.max(np.abs(gaps - 2 * np.pi / n)) > 1e-6:
        return False
    # tangent planes: heading ⟂ radius, i.e. ψ − φ − π/2 ≡ 0 (mod π), folded to [−π/2, π/2)
    dev = np.mod(psi - np.arctan2(pos[:, 1], pos[:, 0]), np.pi) - np.pi / 2
    return bool(np.max(np.abs(dev)) < 1e-6)


def drawing_from_robot(robot: Robot, body=None, *, margin: float | None = None,
                       wheel_width: float | None = None) -> RobotDrawing:
    """A :class:`RobotDrawing` from a robot's wheel table.

    Wheels: pivot at ``(l cos α, l sin α)``, plane heading ``ψ0 = α + β − π/2`` (β from the
    table, i.e. zero steering), length ``2r``, width ``wheel_width`` (default ``0.7 r``),
    castor offset ``d``; steered wheels turn with :func:`wmrsim.kinematics.wheel_betas`, so
    ``linked`` and ``ackermann`` groups are drawn as the model sees them.

    Default body (``body=None``):

    * **round robots** — three or more wheels at one distance ``R`` from P, equally spaced in
      angle, with tangent planes (N omni wheels on a circle): a disc of radius ``R`` centred on
      P, so the wheels sit on its rim;
    * **anything else** — the convex hull of the wheel centres (and P) padded by ``margin``
      [m] (default: the largest wheel radius), i.e. a rounded polygon around the wheels.

    ``body`` may instead be a (k, 2) outline [m] in the robot frame. The heading arrow runs
    from P along +x for 80 % (disc) or 60 % (otherwise) of the body's forward reach.
    """
    tab = robot.table()
    pos = np.array(robot.positions(), dtype=float).reshape(-1, 2)
    psi0 = np.array(tab["alpha"]) + np.array(tab["beta"]) - np.pi / 2
    rmax = max(tab["r"])
    gindex = {wn: k for k, g in enumerate(robot.groups) for wn in g.wheels}
    wheels = []
    for i, w in enumerate(robot.wheels):
        r = tab["r"][i]
        width = wheel_width if wheel_width is not None else 0.7 * r
        wheels.append(WheelDrawing(
            x=pos[i, 0], y=pos[i, 1], psi0=float(psi0[i]), length=2 * r, width=width,
            kind=w.kind, group=gindex.get(w.name), offset=tab["d"][i], name=w.name,
        ))
    if body is None:
        centres = np.array([[w.x + w.offset * math.cos(w.psi0), w.y + w.offset * math.sin(w.psi0)]
                            for w in wheels]).reshape(-1, 2)
        round_body = _is_round(centres, psi0)
        if round_body:
            body = _disc(float(np.hypot(*centres[0])))
        else:
            m = rmax if margin is None else float(margin)
            if not (math.isfinite(m) and m > 0):
                raise InputError(f"margin = {margin!r}; expected a length > 0 m",
                                 "argument margin")
            pts = np.vstack([centres, [[0.0, 0.0]]])
            pad = _disc(m, 16)
            body = _convex_hull((pts[:, None, :] + pad[None, :, :]).reshape(-1, 2))
    else:
        round_body = False
    body = np.asarray(body, dtype=float)
    reach = float(body[:, 0].max()) if body.ndim == 2 and body.shape[-1:] == (2,) else 0.0
    if reach <= 0:
        reach = float(np.max(np.hypot(body[:, 0], body[:, 1])))
    coupling = partial(_robot_headings, robot) if robot.groups else None
    return RobotDrawing(body=body, wheels=tuple(wheels), arrow=(0.8 if round_body else 0.6) * reach,
                        steering_names=robot.steering_names, coupling=coupling,
                        name=robot.name)


def unicycle_drawing(radius: float = 0.2, wheel_radius: float = 0.05) -> RobotDrawing:
    """A differential-drive (unicycle-model) robot: a disc body of ``radius`` [m] with two
    fixed wheels of ``wheel_radius`` [m] on its rim at ``(0, ±radius)``, rolling along +x.

    For models with only a pose ``(x, y, θ)`` and no wheel table.
    """
    radius, wheel_radius = float(radius), float(wheel_radius)
    if not (radius > 0 and wheel_radius > 0):
        raise InputError(f"radius = {radius:g} m, wheel_radius = {wheel_radius:g} m; both "
                         "must be > 0", "unicycle_drawing")
    wheels = tuple(WheelDrawing(0.0, s * radius, 0.0, 2 * wheel_radius, 0.7 * wheel_radius,
                                "fixed", name=n) for s, n in ((1, "L"), (-1, "R")))
    return RobotDrawing(body=_disc(radius), wheels=wheels, arrow=0.8 * radius, name="unicycle")


def bicycle_drawing(params) -> RobotDrawing:
    """The rear-drive tricycle of the bicycle model's parameters (``d`` wheelbase, ``b`` half
    rear track — 0.3 d when 0 — and ``r`` wheel radius [m]): two fixed rear wheels on the
    axle through P and the steered front wheel at ``(d, 0)``."""
    from ..kinematics.robot import robot_from_dict

    d, b, r = float(params.d), float(params.b) or 0.3 * float(params.d), float(params.r)
    tricycle = robot_from_dict({"name": "tricycle", "wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": b, "r": r},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": -b, "r": r},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": d, "r": r,
         "driven": False}]})
    return drawing_from_robot(tricycle)


def _finite_rows(traj: Trajectory, cols: Sequence[np.ndarray]) -> np.ndarray:
    ok = np.isfinite(traj.t)
    for c in cols:
        ok &= np.isfinite(c)
    return ok


def _column(traj: Trajectory, name: str, where: str) -> np.ndarray:
    try:
        return np.asarray(traj[name], dtype=float)
    except KeyError:
        raise InputError(f"the trajectory has no column {name!r}"
                         f"{suggest(name, traj.names)}; columns: {', '.join(traj.names)}",
                         where) from None


def wheel_steering_from_trajectory(drawing: RobotDrawing, traj: Trajectory,
                                   steer_columns: Sequence[str] | None = None,
                                   times=None) -> np.ndarray:
    """Steering values [rad] for each sample (or at ``times``), shape (n, n_groups).

    ``steer_columns``: trajectory column names, one per steering group of ``drawing`` (e.g.
    ``("beta_F",)``); columns in ``deg`` are converted to rad. ``None`` (default): the columns
    named like the drawing's ``steering_names`` if the trajectory has them all, else zero
    steering. ``()``: zero steering. ``times`` (m,) [s]: interpolate linearly at these times
    (over the finite samples) instead of returning one row per sample.
    """
    g = drawing.n_groups
    n = len(traj.t) if times is None else len(np.atleast_1d(times))
    if steer_columns is None:
        steer_columns = drawing.steering_names if all(
            s in traj.names for s in drawing.steering_names) else ()
    steer_columns = tuple(steer_columns)
    if not steer_columns:
        return np.zeros((n, g))
    if len(steer_columns) != g:
        raise InputError(f"got {len(steer_columns)} steering columns {list(steer_columns)}; the "
                         f"drawing has {g} steering groups {list(drawing.steering_names)}",
                         "argument steer_columns")
    cols = []
    for name in steer_columns:
        c = _column(traj, name, "argument steer_columns")
        unit = traj.unit(name)
        if unit == "deg":
            c = np.deg2rad(c)
        elif unit not in ("rad", ""):
            raise InputError(f"column {name!r} is in {unit!r}; a steering angle must be in rad "
                             "or deg", "argument steer_columns")
        cols.append(c)
    s = np.column_stack(cols)
    if times is None:
        return s
    t = np.asarray(traj.t, dtype=float)
    ok = _finite_rows(traj, [s[:, k] for k in range(g)])
    if not ok.any():
        raise InputError("the steering columns have no finite samples", "argument steer_columns")
    tq = np.atleast_1d(np.asarray(times, dtype=float))
    return np.column_stack([np.interp(tq, t[ok], s[ok, k]) for k in range(g)])


def sample_poses(traj: Trajectory, times=None) -> np.ndarray:
    """Poses ``(x, y, θ)`` [m, m, rad] of a planar trajectory, shape (n, 3).

    ``times=None``: the finite samples as stored. With ``times`` (m,) [s]: linear
    interpolation over the finite samples; θ is unwrapped first, so a heading stored wrapped
    to (−π, π] does not spin through the jump. Raises :class:`InputError` if the trajectory
    lacks the columns ``x``, ``y``, ``theta`` or has no finite sample.
    """
    x, y, th = (_column(traj, c, "trajectory") for c in ("x", "y", "theta"))
    t = np.asarray(traj.t, dtype=float)
    ok = _finite_rows(traj, [x, y, th])
    if not ok.any():
        raise InputError("no finite samples of x, y, theta", "trajectory")
    t, x, y, th = t[ok], x[ok], y[ok], np.unwrap(th[ok])
    if times is None:
        return np.column_stack([x, y, th])
    tq = np.atleast_1d(np.asarray(times, dtype=float))
    return np.column_stack([np.interp(tq, t, x), np.interp(tq, t, y), np.interp(tq, t, th)])


@dataclass(frozen=True)
class FramePolygons:
    """World-frame polygons of a drawing at n poses.

    ``verts`` (n, V, 2) [m] holds every polygon's vertices side by side; ``body``, ``arrow``
    (``None`` when the drawing has no arrow) and ``wheels`` (one per wheel) are slices of
    axis 1. :attr:`parts` lists all slices in drawing order (body, arrow, wheels).
    """

    verts: np.ndarray
    body: slice
    arrow: slice | None
    wheels: tuple[slice, ...]

    @property
    def parts(self) -> tuple[slice, ...]:
        """Slices of axis 1 of :attr:`verts`, in drawing order: body, arrow, wheels."""
        return (self.body,) + ((self.arrow,) if self.arrow is not None else ()) + self.wheels

    def polygons(self, i: int) -> list[np.ndarray]:
        """The polygons of frame ``i`` as a list of (m, 2) arrays, in :attr:`parts` order."""
        v = self.verts[i]
        return [v[s] for s in self.parts]


def _arrow_outline(length: float) -> np.ndarray:
    w, hw, hl = 0.05 * length, 0.16 * length, 0.32 * length
    a = length
    return np.array([[0, -w], [a - hl, -w], [a - hl, -hw], [a, 0], [a - hl, hw], [a - hl, w],
                     [0, w]], dtype=float)


def frame_polygons(drawing: RobotDrawing, poses, steer=None) -> FramePolygons:
    """World-frame polygons of ``drawing`` at ``poses`` (n, 3) ``(x, y, θ)`` [m, m, rad].

    ``steer``: (n, n_groups) steering values [rad] or ``None`` (zero steering). A robot-frame
    point ``p`` goes to ``(x, y) + R(θ)ᵀ p`` (``R`` the world→robot rotation of §1.1); a wheel
    vertex ``q`` (wheel frame) to ``c + R(ψ)ᵀ q`` in the robot frame first. Vectorised over
    frames: one call for the whole animation.
    """
    P = np.atleast_2d(np.asarray(poses, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"poses has shape {np.shape(poses)}; expected (n, 3)", "argument poses")
    n = P.shape[0]
    s = np.zeros((n, drawing.n_groups)) if steer is None else np.asarray(steer, dtype=float)
    psi = drawing.wheel_headings(s)
    if psi.shape[0] == 1 and n > 1:
        psi = np.repeat(psi, n, axis=0)
    # robot-frame vertices (n, V, 2)
    parts = [np.broadcast_to(drawing.body, (n,) + drawing.body.shape)]
    slices = [slice(0, len(drawing.body))]
    k = len(drawing.body)
    arrow = None
    if drawing.arrow > 0:
        a = _arrow_outline(drawing.arrow)
        parts.append(np.broadcast_to(a, (n,) + a.shape))
        arrow = slice(k, k + len(a))
        k += len(a)
    wsl = []
    for j, w in enumerate(drawing.wheels):
        q = w.outline()                                          # (m, 2)
        c, sn = np.cos(psi[:, j])[:, None], np.sin(psi[:, j])[:, None]   # (n, 1)
        cx = w.x + w.offset * c
        cy = w.y + w.offset * sn
        vx = cx + c * q[None, :, 0] - sn * q[None, :, 1]
        vy = cy + sn * q[None, :, 0] + c * q[None, :, 1]
        parts.append(np.stack([vx, vy], axis=-1))
        wsl.append(slice(k, k + len(q)))
        k += len(q)
    local = np.concatenate(parts, axis=1)
    c, sn = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
    X = P[:, 0:1] + c * local[..., 0] - sn * local[..., 1]
    Y = P[:, 1:2] + sn * local[..., 0] + c * local[..., 1]
    return FramePolygons(np.stack([X, Y], axis=-1), slices[0], arrow, tuple(wsl))
