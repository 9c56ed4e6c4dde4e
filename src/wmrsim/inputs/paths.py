"""Pose paths, the wheel speeds that follow them, and an exact reconstruction check.

A path is a sequence of poses ``P_k = (X_k, Y_k, θ_k)`` [m, m, rad] at times ``t_k`` [s]
(:class:`PosePath`). Generators build the usual ones (:func:`line`, :func:`circle`,
:func:`polyline`), each with a :class:`Heading` rule; :func:`load_path_csv` reads one from a file.

Wheel speeds (physics.md §1.3; seed eq. 13)::

    difference:       φ̇_k = J_I(θ_k)# (P_{k+1} − P_k) / h_k,     h_k = t_{k+1} − t_k
    difference-mid:   same with J_I(θ_k + Δθ_k/2)
    difference-arc:   φ̇_k = J_I(θ_k + Δθ_k/2)# [Δx_k/S_k, Δy_k/S_k, Δθ_k] / h_k,
                      S_k = sin(Δθ_k/2)/(Δθ_k/2)
    spline:           φ̇(t) = J_I(θ(t))# ξ̇_I(t),  ξ̇_I from a C2 cubic spline of the unwrapped pose

with ``J_I(θ) = R(θ)ᵀ J`` (:func:`wmrsim.kinematics.world_jacobian`), ``#`` the pseudoinverse and
``Δθ_k`` wrapped to (−π, π]. ``difference`` is the seed's eq. 13 exactly (default).

Why three difference rules: with piecewise-constant wheel speeds the robot-frame twist is
constant over an interval, so the robot moves on a circular arc and turns while it translates.
Eq. 13 rotates the chord into the robot frame with the heading at the *start* of the interval:
each step's displacement comes out turned by Δθ_k/2, and a path that spins while it translates
drifts sideways. The midpoint heading removes the sideways drift (each chord is only shortened
by the factor S_k), and ``difference-arc`` — the midpoint heading plus the chord/arc factor
1/S_k — makes the exact integration of the piecewise-constant speeds pass through every path
point (for robots whose driven wheels can produce the twist, e.g. omnidirectional ones, or a
differential robot on a circle with tangent heading).

Measured on the seed's path (2 m line in 20 points, θ: 0 → 2π, t_s = 0.5 s, the seed's
5-wheel omni robot), position error of the exact reconstruction at the path points
(:func:`reconstruct`, :func:`path_error`); the heading is exact (≤ 2e-15 rad) in every case:

====================  ========  ==============================================
method                hold      max position error at the path points
====================  ========  ==============================================
difference (eq. 13)   previous  0.330 m (at the end, sideways)
difference-mid        previous  9.1 mm = 2 m · (1 − S), S = sin(π/19)/(π/19)
difference-arc        previous  1.3e-15 m
spline                linear    18 mm (refine=8: 0.28 mm)
spline                previous  0.330 m (same values as eq. 13 on this path)
====================  ========  ==============================================

Path following here is for robots whose driven wheels set the twist (omnidirectional and
differential layouts). For a robot with steered wheels the steering values ``steer`` (one per
steering group, rad, constant) are only passed through to the Jacobian; the pseudoinverse then
gives the least-squares wheel speeds and :attr:`WheelSpeeds.residual` shows the part of the path
twist the robot cannot produce.

Example (the seed's path: a 2 m line in 20 points while θ goes 0 → 2π, t_s = 0.5 s)::

    >>> path = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
    >>> path.pose[-1].round(6).tolist()
    [2.0, 0.0, 6.283185]
"""

from __future__ import annotations

import csv
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, suggest
from ..expr import parse_quantity
from ..kinematics.constraints import forward_jacobian
from ..sim.trajectory import write_csv

__all__ = [
    "PosePath",
    "Heading",
    "WheelSpeeds",
    "line",
    "circle",
    "polyline",
    "path_from_dict",
    "load_path_csv",
    "wrap_angle",
    "wheel_speeds",
    "wheel_speed_table",
    "write_wheel_speeds_csv",
    "reconstruct",
    "path_error",
    "METHODS",
    "HOLDS",
]

#: Wheel-speed methods of :func:`wheel_speeds`.
METHODS = ("difference", "difference-mid", "difference-arc", "spline")
#: Interpolation rules of wheel-speed tables (as in :mod:`wmrsim.inputs`).
HOLDS = ("previous", "linear")
HEADING_KINDS = ("fixed", "tangent", "spin")


# -- small helpers ---------------------------------------------------------------------------
def wrap_angle(a):
    """Wrap angles to (−π, π]: ``π − ((π − a) mod 2π)``; shape preserved [rad].

    >>> float(wrap_angle(-math.pi)), round(float(wrap_angle(3 * math.pi / 2)), 6)
    (3.141592653589793, -1.570796)
    """
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)


def _sinc(u):
    """``sin(u)/u`` with the limit 1 at u = 0 (numpy's sinc is normalised by π)."""
    return np.sinc(np.asarray(u, dtype=float) / np.pi)


def _num(value, where: str) -> float:
    """A finite float from a number or an expression string such as ``"2*pi"``."""
    if isinstance(value, str):
        return parse_quantity(value, where).value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"got {value!r} ({type(value).__name__}); expected a number", where)
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"got {value!r}; expected a finite number", where)
    return v


def _positive(value, where: str) -> float:
    v = _num(value, where)
    if not v > 0:
        raise InputError(f"got {v:g}; expected a value > 0", where)
    return v


def _count(n, where: str) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(f"got {n!r}; expected an integer number of points ≥ 2", where)
    if n < 2:
        raise InputError(f"got {n}; a path needs at least 2 points", where)
    return int(n)


def _point(p, where: str) -> np.ndarray:
    if isinstance(p, str) or not isinstance(p, (Sequence, np.ndarray)) or len(p) != 2:
        raise InputError(f"got {p!r}; expected a point [x, y] in m", where)
    return np.array([_num(v, f"{where}[{i}]") for i, v in enumerate(p)])


# -- the path --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PosePath:
    """A sampled path of poses (named ``PosePath`` so as not to clash with :mod:`pathlib`).

    Attributes
    ----------
    t: (n,) sample times [s], finite, strictly increasing, n ≥ 2.
    pose: (n, 3) poses ``[X, Y, θ]`` [m, m, rad], finite. θ may be wrapped or unwrapped;
        every consumer takes heading differences wrapped to (−π, π].

    Both arrays are stored as read-only float copies. Invalid input raises :class:`InputError`
    naming ``t`` or ``pose``.

    >>> p = PosePath([0.0, 0.5], [[0, 0, 0], [1, 0, 0.1]])
    >>> p.n, p.x.tolist(), p.duration
    (2, [0.0, 1.0], 0.5)
    """

    t: np.ndarray
    pose: np.ndarray

    def __post_init__(self):
        try:
            t = np.array(self.t, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"expected an array of times, got {self.t!r}", "t") from None
        try:
            pose = np.array(self.pose, dtype=float)
        except (TypeError, ValueError):
            raise InputError("expected an (n, 3) array of [X, Y, theta]", "pose") from None
        if t.ndim != 1:
            raise InputError(f"expected shape (n,), got {t.shape}", "t")
        if t.shape[0] < 2:
            raise InputError(f"a path needs at least 2 samples, got {t.shape[0]}", "t")
        if pose.shape != (t.shape[0], 3):
            raise InputError(f"expected shape ({t.shape[0]}, 3) = (len(t), [X, Y, theta]), got "
                             f"{pose.shape}", "pose")
        if not np.isfinite(t).all():
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise InputError(f"t[{i}] = {t[i]}; times must be finite", "t")
        bad = np.flatnonzero(~np.isfinite(pose).all(axis=1))
        if bad.size:
            i = int(bad[0])
            raise InputError(f"pose[{i}] = {pose[i].tolist()}; poses must be finite", "pose")
        dt = np.diff(t)
        if (dt <= 0).any():
            i = int(np.flatnonzero(dt <= 0)[0])
            raise InputError(f"t[{i + 1}] = {t[i + 1]!r} ≤ t[{i}] = {t[i]!r}; times must be "
                             "strictly increasing", "t")
        t.flags.writeable = False
        pose.flags.writeable = False
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "pose", pose)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def x(self) -> np.ndarray:
        return self.pose[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.pose[:, 1]

    @property
    def theta(self) -> np.ndarray:
        return self.pose[:, 2]

    @property
    def duration(self) -> float:
        """``t[-1] − t[0]`` [s]."""
        return float(self.t[-1] - self.t[0])

    def unwrapped(self) -> PosePath:
        """Copy with θ unwrapped (``np.unwrap``: steps of more than π taken the short way)."""
        return PosePath(self.t, np.column_stack([self.pose[:, :2], np.unwrap(self.theta)]))

    def to_csv(self, file: str | Path) -> None:
        """Write the path atomically as CSV with header ``t,x,y,theta`` [s, m, m, rad].

        >>> import tempfile, os
        >>> f = os.path.join(tempfile.mkdtemp(), "p.csv")
        >>> line((0, 0), (1, 0), 3, 1.0).to_csv(f)
        >>> open(f).read().splitlines()[:2]
        ['t,x,y,theta', '0.0,0.0,0.0,0.0']
        """
        write_csv(file, ("t", "x", "y", "theta"), np.column_stack([self.t, self.pose]))


# -- headings --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Heading:
    """How a generator sets θ along a path.

    * ``fixed``: θ = ``theta0`` everywhere;
    * ``tangent``: θ = direction of motion + ``theta0`` (an offset, e.g. π/2 to move sideways),
      unwrapped so it is continuous;
    * ``spin``: θ goes linearly in arc length from ``theta0`` to ``theta1`` (the generators
      space their points evenly by arc length, so this is also linear in the sample index).

    Build one with :meth:`parse` from a number, ``"tangent"``, ``{"fixed": 0.3}``,
    ``{"tangent": "pi/2"}``, ``{"spin": [0, "2*pi"]}``, ``("spin", 0, 2*pi)`` or a Heading.
    Angle strings are expressions (``"2*pi"``) read by :func:`wmrsim.expr.parse_quantity`.

    >>> Heading.parse({"spin": [0, "pi"]}).values(np.linspace(0, 1, 3)).round(4).tolist()
    [0.0, 1.5708, 3.1416]
    """

    kind: str
    theta0: float = 0.0
    theta1: float = 0.0

    def __post_init__(self):
        if self.kind not in HEADING_KINDS:
            raise InputError(f"kind = {self.kind!r}{suggest(str(self.kind), HEADING_KINDS)}; "
                             f"expected one of {', '.join(HEADING_KINDS)}", "heading")

    @classmethod
    def parse(cls, spec, where: str = "heading") -> Heading:
        """A Heading from a number, a string, a one-key mapping or a tuple (see class doc).

        Raises :class:`InputError` naming ``where`` for anything else.
        """
        expected = ('a number, "tangent", {"fixed": theta}, {"tangent": offset} or '
                    '{"spin": [theta0, theta1]}')
        if isinstance(spec, Heading):
            return spec
        if isinstance(spec, str):
            if spec.strip() == "tangent":
                return cls("tangent")
            try:
                return cls("fixed", parse_quantity(spec, where).value)
            except InputError:
                raise InputError(f"unknown heading {spec!r}{suggest(spec, HEADING_KINDS)}; "
                                 f"expected {expected}", where) from None
        if isinstance(spec, numbers.Real) and not isinstance(spec, bool):
            return cls("fixed", _num(spec, where))
        if isinstance(spec, Mapping):
            if len(spec) != 1:
                raise InputError(f"expected one key of {', '.join(HEADING_KINDS)}, got "
                                 f"{list(spec)}", where)
            (key, val), = spec.items()
            args = [val] if key != "spin" else val
            kw = f"{where}.{key}"
        elif isinstance(spec, (tuple, list)) and spec and isinstance(spec[0], str):
            key, args, kw = spec[0], list(spec[1:]), where
        else:
            raise InputError(f"got {spec!r}; expected {expected}", where)
        if key not in HEADING_KINDS:
            raise InputError(f"unknown heading {key!r}{suggest(str(key), HEADING_KINDS)}; "
                             f"expected {expected}", where)
        if key == "spin":
            if isinstance(args, str) or not isinstance(args, Sequence) or len(args) != 2:
                raise InputError(f"got {args!r}; expected [theta0, theta1] in rad", kw)
            return cls("spin", _num(args[0], f"{kw}[0]"), _num(args[1], f"{kw}[1]"))
        if key == "tangent" and len(args) == 0:
            return cls("tangent")
        if len(args) != 1:
            raise InputError(f"got {args!r}; expected one angle in rad", kw)
        return cls(key, _num(args[0], kw))

    def values(self, s: np.ndarray, tangent: np.ndarray | None = None) -> np.ndarray:
        """θ (n,) [rad] at normalised arc lengths ``s`` ∈ [0, 1] given tangent angles (n,)."""
        s = np.asarray(s, dtype=float)
        if self.kind == "fixed":
            return np.full(s.shape, self.theta0)
        if self.kind == "spin":
            return self.theta0 + (self.theta1 - self.theta0) * s
        if tangent is None:
            raise InputError("this path has no direction of motion", "heading")
        return np.unwrap(np.asarray(tangent, dtype=float)) + self.theta0


def _times(n: int, ts, t0) -> np.ndarray:
    h = _positive(ts, "ts")
    return _num(t0, "t0") + h * np.arange(n)


def _resolve_n(length: float, n, spacing, where: str) -> int:
    if (n is None) == (spacing is None):
        raise InputError("give exactly one of n (number of points) or spacing (m)", where)
    if n is not None:
        return _count(n, "n")
    sp = _positive(spacing, "spacing")
    return max(2, int(math.ceil(length / sp - 1e-9)) + 1)


# -- generators ------------------------------------------------------------------------------
def line(start, end, n: int | None = None, ts: float = 1.0, heading="tangent", *,
         spacing: float | None = None, t0: float = 0.0) -> PosePath:
    """Straight line from ``start`` to ``end`` (points [m]) in ``n`` evenly spaced points.

    ``P_i = start + (end − start) i/(n−1)``, ``t_i = t0 + i·ts``. With ``spacing`` [m] instead
    of ``n``, ``n = ceil(L/spacing) + 1`` (actual spacing L/(n−1) ≤ ``spacing``). ``heading``:
    see :class:`Heading` (tangent = atan2 of end − start). Returns a :class:`PosePath`.

    The seed's path (problem 2)::

        >>> p = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
        >>> p.n, float(p.t[-1]), round(float(p.theta[1]), 6)
        (20, 9.5, 0.330694)
    """
    a, b = _point(start, "start"), _point(end, "end")
    hd = Heading.parse(heading)
    length = float(np.hypot(*(b - a)))
    n = _resolve_n(length, n, spacing, "line")
    s = np.linspace(0.0, 1.0, n)
    xy = a + np.outer(s, b - a)
    tangent = None
    if hd.kind == "tangent":
        if length == 0.0:
            raise InputError("start and end coincide: a tangent heading is undefined", "heading")
        tangent = np.full(n, math.atan2(b[1] - a[1], b[0] - a[0]))
    return PosePath(_times(n, ts, t0), np.column_stack([xy, hd.values(s, tangent)]))


def circle(center, radius: float, n: int | None = None, ts: float = 1.0,
           start_angle: float = 0.0, sweep: float = 2 * math.pi, heading="tangent", *,
           spacing: float | None = None, t0: float = 0.0) -> PosePath:
    """Circular arc about ``center`` [m] of ``radius`` [m] in ``n`` evenly spaced points.

    ``P_i = center + radius (cos φ_i, sin φ_i)``, ``φ_i = start_angle + sweep·i/(n−1)`` [rad];
    ``sweep > 0`` is counter-clockwise, ``< 0`` clockwise; ``sweep = 2π`` closes the circle (the
    last point repeats the first). Tangent heading: ``φ_i + sgn(sweep)·π/2`` (continuous, so it
    grows past π instead of jumping). With ``spacing`` [m]: n from the arc length |sweep|·radius.

    >>> c = circle((0, 0), 1.0, n=5, ts=1.0)
    >>> c.pose.round(6).tolist()[1], round(float(c.theta[-1]), 6)
    ([0.0, 1.0, 3.141593], 7.853982)
    """
    c = _point(center, "center")
    rad = _positive(radius, "radius")
    a0 = _num(start_angle, "start_angle")
    sw = _num(sweep, "sweep")
    if sw == 0.0:
        raise InputError("got 0; expected a non-zero sweep angle in rad", "sweep")
    hd = Heading.parse(heading)
    n = _resolve_n(abs(sw) * rad, n, spacing, "circle")
    s = np.linspace(0.0, 1.0, n)
    phi = a0 + sw * s
    xy = c + rad * np.column_stack([np.cos(phi), np.sin(phi)])
    tangent = phi + math.copysign(math.pi / 2, sw)
    return PosePath(_times(n, ts, t0), np.column_stack([xy, hd.values(s, tangent)]))


def polyline(points, n: int | None = None, ts: float = 1.0, heading="tangent", *,
             spacing: float | None = None, t0: float = 0.0) -> PosePath:
    """Points evenly spaced by arc length along the polyline through ``points`` (k, 2) [m].

    The vertices themselves are kept only where they fall on the even spacing (first and last
    always). Tangent heading: direction of the segment each point lies on (a point exactly on a
    vertex takes the outgoing segment, the last point the last segment), unwrapped — so θ jumps
    at corners. Consecutive repeated points are dropped. With ``spacing`` [m]: n from the total
    length.

    >>> p = polyline([(0, 0), (1, 0), (1, 1)], n=5, ts=0.5)
    >>> p.pose.round(6).tolist()[2], p.pose.round(6).tolist()[3]
    ([1.0, 0.0, 1.570796], [1.0, 0.5, 1.570796])
    """
    if isinstance(points, str) or not isinstance(points, (Sequence, np.ndarray)):
        raise InputError(f"got {points!r}; expected a list of points [[x, y], ...]", "points")
    pts = np.array([_point(p, f"points[{i}]") for i, p in enumerate(points)]).reshape(-1, 2)
    if pts.shape[0] < 2:
        raise InputError(f"got {pts.shape[0]} point(s); a polyline needs at least 2", "points")
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 0])
    pts = pts[keep]
    if pts.shape[0] < 2:
        raise InputError("all points coincide: the polyline has zero length", "points")
    seg = np.diff(pts, axis=0)
    seglen = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seglen)])
    total = float(cum[-1])
    hd = Heading.parse(heading)
    n = _resolve_n(total, n, spacing, "polyline")
    s = np.linspace(0.0, 1.0, n)
    sq = s * total
    xy = np.column_stack([np.interp(sq, cum, pts[:, 0]), np.interp(sq, cum, pts[:, 1])])
    xy[-1] = pts[-1]
    k = np.clip(np.searchsorted(cum, sq, side="right") - 1, 0, seg.shape[0] - 1)
    tangent = np.arctan2(seg[k, 1], seg[k, 0])
    return PosePath(_times(n, ts, t0), np.column_stack([xy, hd.values(s, tangent)]))


_PATH_KEYS = {
    "line": {"type", "start", "end", "n", "spacing", "ts", "t0", "heading"},
    "circle": {"type", "center", "radius", "n", "spacing", "ts", "t0", "start_angle", "sweep",
               "heading"},
    "polyline": {"type", "points", "n", "spacing", "ts", "t0", "heading"},
}


def path_from_dict(data: Mapping, where: str = "path") -> PosePath:
    """A generated path from a scenario-file table; every error names ``where`` and the key.

    Keys: ``type`` (line | circle | polyline), the generator's arguments (``start``, ``end``,
    ``center``, ``radius``, ``start_angle``, ``sweep``, ``points``), one of ``n``/``spacing``,
    ``ts`` [s] (required), optional ``t0`` and ``heading`` (see :class:`Heading`).
    Numbers may be expressions (``"2*pi"``).

    >>> p = path_from_dict({"type": "line", "start": [0, 0], "end": [2, 0], "n": 20,
    ...                     "ts": 0.5, "heading": {"spin": [0, "2*pi"]}})
    >>> round(float(p.theta[-1]), 6)
    6.283185
    """
    if not isinstance(data, Mapping):
        raise InputError(f"expected a table, got {type(data).__name__}", where)
    kind = data.get("type")
    if kind not in _PATH_KEYS:
        raise InputError(f"type = {kind!r}{suggest(str(kind), _PATH_KEYS)}; expected one of "
                         f"{', '.join(_PATH_KEYS)}", f"{where}.type")
    allowed = _PATH_KEYS[kind]
    for k in data:
        if k not in allowed:
            raise InputError(f"unknown key {k!r}{suggest(k, allowed)}; allowed for a {kind}: "
                             f"{', '.join(sorted(allowed))}", where)
    if "ts" not in data:
        raise InputError("missing key 'ts' (sample interval, s)", where)
    kw = {k: v for k, v in data.items() if k != "type"}
    if isinstance(kw.get("n"), float) and float(kw["n"]).is_integer():
        kw["n"] = int(kw["n"])
    fn = {"line": line, "circle": circle, "polyline": polyline}[kind]
    need = {"line": ("start", "end"), "circle": ("center", "radius"), "polyline": ("points",)}
    for k in need[kind]:
        if k not in kw:
            raise InputError(f"missing key {k!r}", where)
    try:
        return fn(**kw)
    except InputError as e:
        raise InputError(e.detail, f"{where}.{e.where}" if e.where else where) from None


# -- CSV -------------------------------------------------------------------------------------
def load_path_csv(file: str | Path, ts: float | None = None, t0: float = 0.0) -> PosePath:
    """Read a path from CSV with header ``t,x,y,theta`` or ``x,y,theta`` [s, m, m, rad].

    Without a ``t`` column the times are ``t0 + k·ts`` and ``ts`` [s] is required; with one,
    ``ts`` must not be given. Blank lines and lines starting with ``#`` are skipped. Errors are
    :class:`InputError` naming the file, the line (1-based) and the column.

    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "p.csv")
    >>> _ = open(f, "w").write("x,y,theta\\n0,0,0\\n1,0,0.5\\n")
    >>> load_path_csv(f, ts=0.5).t.tolist()
    [0.0, 0.5]
    """
    p = Path(file)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read: {e}", str(p)) from None
    rows = [(i + 1, r) for i, r in enumerate(csv.reader(text.splitlines()))
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise InputError("empty file; expected a header t,x,y,theta or x,y,theta", str(p))
    hline, header = rows[0]
    names = [h.strip().lower() for h in header]
    allowed = ("t", "x", "y", "theta")
    for j, nm in enumerate(names):
        if nm not in allowed or names.index(nm) != j:
            what = "repeated column" if nm in allowed else f"unknown column{suggest(nm, allowed)}"
            raise InputError(f"{what} {header[j].strip()!r}; expected a header t,x,y,theta or "
                             "x,y,theta", f"{p}: line {hline}, column {j + 1}")
    missing = [c for c in ("x", "y", "theta") if c not in names]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}; expected a header "
                         "t,x,y,theta or x,y,theta", f"{p}: line {hline}")
    has_t = "t" in names
    if has_t and ts is not None:
        raise InputError("the file has a t column; do not also give ts", f"{p}: ts")
    if not has_t and ts is None:
        raise InputError("the file has no t column; give the sample interval ts (s)", str(p))
    data = np.empty((len(rows) - 1, 4))
    col = {nm: j for j, nm in enumerate(names)}
    for r, (ln, row) in enumerate(rows[1:]):
        if len(row) != len(names):
            raise InputError(f"{len(row)} values; expected {len(names)} ({','.join(names)})",
                             f"{p}: line {ln}")
        for k, nm in enumerate(allowed):
            if nm not in col:
                continue
            j = col[nm]
            cell = row[j].strip()
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise InputError(f"{cell!r} is not a finite number",
                                 f"{p}: line {ln}, column {j + 1} ({nm})")
            data[r, k] = v
    if data.shape[0] < 2:
        raise InputError(f"{data.shape[0]} data row(s); a path needs at least 2", str(p))
    if has_t:
        t = data[:, 0]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            r = int(bad[0]) + 1
            raise InputError(f"t = {t[r]!r} is not after the previous time {t[r - 1]!r}; times "
                             "must be strictly increasing",
                             f"{p}: line {rows[r + 1][0]}, column {col['t'] + 1} (t)")
    else:
        t = _times(data.shape[0], ts, t0)
    return PosePath(t, data[:, 1:])


# -- wheel speeds ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class WheelSpeeds:
    """Driven-wheel spin rates that follow a path (result of :func:`wheel_speeds`).

    Attributes
    ----------
    t: (m,) times [s]. For the difference methods these are the path times and the speeds
        are one per interval; for ``spline`` the evaluation grid.
    phi_dot: (m−1, n_driven) interval values applied on ``[t_k, t_{k+1})`` (``hold =
        "previous"``), or (m, n_driven) values at ``t`` (``hold = "linear"``) [rad/s].
    names: column names ``phi_dot_<wheel name>``, one per driven wheel.
    method: the method used; ``hold``: the natural interpolation of the values.
    residual: (rows, 3) world twist the wheels cannot produce, ``ξ̇_I − J_I φ̇``
        [m/s, m/s, rad/s]: zero for omnidirectional robots, non-zero where a differential
        robot would have to slide sideways.
    steer: the steering values passed through (one per group, rad) or None.
    """

    t: np.ndarray
    phi_dot: np.ndarray
    names: tuple[str, ...]
    method: str
    hold: str
    residual: np.ndarray
    steer: tuple[float, ...] | None = None

    @property
    def units(self) -> tuple[str, ...]:
        return ("rad/s",) * len(self.names)

    def table(self, hold: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(t_rows (r,), values (r, n_driven))`` for an input table; see
        :func:`wheel_speed_table`."""
        return wheel_speed_table(self, hold)

    def to_csv(self, file: str | Path, hold: str | None = None) -> None:
        """Write :meth:`table` with :func:`write_wheel_speeds_csv`."""
        t, v = self.table(hold)
        write_wheel_speeds_csv(file, t, v, self.names)


def _jacobians(robot, steer):
    J = np.asarray(forward_jacobian(robot, steer), dtype=float)
    if J.shape[1] == 0:
        raise InputError("the robot has no driven wheel", "robot")
    return J


def _world_jac(J: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Stacked ``J_I(θ) = R(θ)ᵀ J`` (m, 3, n_driven) — :func:`kinematics.world_jacobian`."""
    c, s = np.cos(theta), np.sin(theta)
    RT = np.zeros(theta.shape + (3, 3))
    RT[:, 0, 0], RT[:, 0, 1], RT[:, 1, 0], RT[:, 1, 1], RT[:, 2, 2] = c, -s, s, c, 1.0
    return RT @ J


def wheel_speeds(robot, path: PosePath, method: str = "difference", steer=None,
                 refine: int = 1) -> WheelSpeeds:
    """Driven-wheel spin rates [rad/s] that make ``robot`` follow ``path``.

    Methods (``J_I(θ) = R(θ)ᵀ J`` is the world Jacobian, ``#`` the pseudoinverse, ``h_k =
    t_{k+1} − t_k``, ``Δθ_k`` wrapped to (−π, π]):

    * ``"difference"`` (default, the seed's eq. 13 exactly):
      ``φ̇_k = J_I(θ_k)# (P_{k+1} − P_k)/h_k``, k = 0..n−2, applied on ``[t_k, t_{k+1})``;
    * ``"difference-mid"``: same with the midpoint heading ``θ_k + Δθ_k/2``;
    * ``"difference-arc"``: midpoint heading and chord/arc factor, ``φ̇_k = J_I(θ_k +
      Δθ_k/2)# [Δx_k/S_k, Δy_k/S_k, Δθ_k]/h_k`` with ``S_k = sin(Δθ_k/2)/(Δθ_k/2)``: the exact
      motion under these constant speeds is the arc through P_k and P_{k+1};
    * ``"spline"``: ``φ̇(t) = J_I(θ(t))# ξ̇_I(t)`` with ``ξ(t)`` the C2 (natural) cubic spline
      of the pose, heading unwrapped first (``interpax``, ``"cubic2"``), at the sample times —
      or ``refine`` points per interval. Values at points (``hold = "linear"``).

    Parameters
    ----------
    robot: :class:`wmrsim.robot.Robot`. ``path``: :class:`PosePath` (n samples).
    steer: steering values, one per steering group [rad], constant (see module doc).
    refine: spline only: evaluation points per interval (grid of ``(n−1)·refine + 1`` times).

    Returns a :class:`WheelSpeeds` (``t`` (m,), ``phi_dot`` (m−1 or m, n_driven)).

    >>> from wmrsim.robot import robot_from_dict
    >>> omni = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R",
    ...      "r": "r", "gamma": 0} for i in range(5)]})
    >>> ws = wheel_speeds(omni, line((0, 0), (0.08, 0), n=3, ts=1.0, heading=0.0))
    >>> ws.phi_dot.shape, ws.names[0], (ws.phi_dot[0].round(4) + 0.0).tolist()
    ((2, 5), 'phi_dot_1', [0.0, 0.9511, 0.5878, -0.5878, -0.9511])
    """
    if not isinstance(path, PosePath):
        raise InputError(f"expected a PosePath, got {type(path).__name__}", "path")
    if method not in METHODS:
        raise InputError(f"method = {method!r}{suggest(str(method), METHODS)}; expected one of "
                         f"{', '.join(METHODS)}", "method")
    if isinstance(refine, bool) or not isinstance(refine, numbers.Integral) or refine < 1:
        raise InputError(f"got {refine!r}; expected an integer ≥ 1", "refine")
    if refine != 1 and method != "spline":
        raise InputError("refine applies to method 'spline' only", "refine")
    J = _jacobians(robot, steer)
    names = tuple(f"phi_dot_{n}" for n in robot.driven_names)
    steer_t = None if steer is None else tuple(float(s) for s in steer)
    if method == "spline":
        t, theta, xi = _spline_rates(path, int(refine))
        JI = _world_jac(J, theta)
        phi = np.einsum("kij,kj->ki", np.linalg.pinv(JI), xi)
        res = xi - np.einsum("kij,kj->ki", JI, phi)
        return WheelSpeeds(t, phi, names, method, "linear", res, steer_t)
    P = path.pose
    h = np.diff(path.t)
    d = np.diff(P, axis=0)
    d[:, 2] = wrap_angle(d[:, 2])
    theta = P[:-1, 2] if method == "difference" else P[:-1, 2] + d[:, 2] / 2
    if method == "difference-arc":
        d[:, :2] /= _sinc(d[:, 2] / 2)[:, None]
    xi = d / h[:, None]
    JI = _world_jac(J, theta)
    phi = np.einsum("kij,kj->ki", np.linalg.pinv(JI), xi)
    res = xi - np.einsum("kij,kj->ki", JI, phi)
    return WheelSpeeds(path.t.copy(), phi, names, method, "previous", res, steer_t)


def _spline_rates(path: PosePath, refine: int):
    """(t (m,), θ (m,), ξ̇_I (m, 3)) from a natural cubic spline of the unwrapped pose."""
    from ..sim._jax import setup

    setup()  # float64 on
    import interpax
    import jax.numpy as jnp

    up = path.unwrapped()
    t = path.t
    if refine > 1:
        frac = np.arange(refine) / refine
        tq = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    else:
        tq = t.copy()
    x, f = jnp.asarray(t), jnp.asarray(up.pose)
    rate = np.asarray(interpax.interp1d(jnp.asarray(tq), x, f, method="cubic2", derivative=1))
    if refine > 1:
        theta = np.asarray(interpax.interp1d(jnp.asarray(tq), x, f[:, 2], method="cubic2"))
    else:
        theta = up.theta.copy()
    return tq, theta, rate


def wheel_speed_table(speeds: WheelSpeeds, hold: str | None = None):
    """Rows ``(t (r,), values (r, n_driven))`` [s, rad/s] for a simulation input table.

    ``hold`` (default ``speeds.hold``) is the table's interpolation (:mod:`wmrsim.inputs`):

    * ``"previous"`` with interval values (difference methods): ``(t_k, φ̇_k)`` for
      k = 0..n−2 plus a last row ``(t_{n−1}, φ̇_{n−2})``, so the table covers the whole path;
    * point values (spline): ``(t_k, φ̇(t_k))`` as they are, for ``"previous"`` or ``"linear"``.

    Interval values with ``"linear"`` raise :class:`InputError`: they are piecewise constant by
    construction (eq. 13), and a linear ramp between them would follow a different path.

    >>> ws = WheelSpeeds(np.array([0.0, 1.0, 2.0]), np.array([[1.0], [2.0]]), ("phi_dot_a",),
    ...                  "difference", "previous", np.zeros((2, 3)))
    >>> [a.tolist() for a in wheel_speed_table(ws)]
    [[0.0, 1.0, 2.0], [[1.0], [2.0], [2.0]]]
    """
    hold = speeds.hold if hold is None else hold
    if hold not in HOLDS:
        raise InputError(f"hold = {hold!r}{suggest(str(hold), HOLDS)}; expected one of "
                         f"{', '.join(HOLDS)}", "hold")
    t, v = speeds.t, speeds.phi_dot
    if v.shape[0] == t.shape[0] - 1:
        if hold != "previous":
            raise InputError(f"{speeds.method!r} speeds are piecewise constant (one value per "
                             "interval); use hold = 'previous'", "hold")
        return t.copy(), np.vstack([v, v[-1:]])
    return t.copy(), v.copy()


def write_wheel_speeds_csv(file: str | Path, t, speeds, names) -> None:
    """Write wheel speeds atomically as CSV: header ``t,phi_dot_<name>,...`` [s, rad/s].

    ``t`` (r,), ``speeds`` (r, n_driven), ``names`` one per column: wheel names or column
    names (a name not starting with ``phi_dot_`` gets that prefix).

    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "w.csv")
    >>> write_wheel_speeds_csv(f, [0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]], ["1", "2"])
    >>> open(f).read().splitlines()[0]
    't,phi_dot_1,phi_dot_2'
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(speeds, dtype=float)
    names = [str(n) for n in names]
    if t.ndim != 1:
        raise InputError(f"expected shape (r,), got {t.shape}", "t")
    if v.ndim != 2 or v.shape != (t.shape[0], len(names)):
        raise InputError(f"expected shape ({t.shape[0]}, {len(names)}) = (len(t), len(names)), "
                         f"got {v.shape}", "speeds")
    cols = [n if n.startswith("phi_dot_") else f"phi_dot_{n}" for n in names]
    write_csv(file, ["t", *cols], np.column_stack([t, v]))


# -- reconstruction --------------------------------------------------------------------------
_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)


def reconstruct(robot, t, speeds, pose0, steer=None, hold: str = "previous") -> PosePath:
    """Integrate the forward kinematics exactly for tabulated wheel speeds → :class:`PosePath`.

    ``hold = "previous"``: on ``[t_k, t_{k+1})`` the spin rates are ``speeds[k]``, so the
    robot-frame twist ``(v_x, v_y, ω) = J φ̇_k`` is constant and the motion is an exact arc::

        θ_{k+1} = θ_k + ω h,     (h = t_{k+1} − t_k, φ = ω h, S(u) = sin(u)/u)
        Δp = R(θ_k)ᵀ [v_x sin φ/ω − v_y (1 − cos φ)/ω,  v_x (1 − cos φ)/ω + v_y sin φ/ω]
           = h S(φ/2) Rot(θ_k + φ/2) (v_x, v_y)         (the numerically safe form used)

    which tends to ``h Rot(θ_k)(v_x, v_y)`` as ω → 0. ``speeds`` has m−1 rows (one per
    interval) or m rows (the last is then not used).

    ``hold = "linear"``: the speeds (m rows) are interpolated linearly in time, so the twist is
    linear, θ is integrated exactly (a quadratic) and the position by 10-point Gauss–Legendre
    quadrature on sub-intervals of at most 0.25 rad of turning (error at round-off level).

    Parameters: ``t`` (m,) [s]; ``speeds`` [rad/s] as above (n_driven columns); ``pose0`` (3,)
    initial ``[X, Y, θ]``; ``steer`` steering values (one per group, rad, constant).

    >>> from wmrsim.robot import robot_from_dict
    >>> omni = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R",
    ...      "r": "r", "gamma": 0} for i in range(5)]})
    >>> path = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
    >>> ws = wheel_speeds(omni, path, "difference-arc")
    >>> back = reconstruct(omni, ws.t, ws.phi_dot, path.pose[0])
    >>> path_error(path, back)["max_position"] < 1e-12
    True
    """
    if hold not in HOLDS:
        raise InputError(f"hold = {hold!r}{suggest(str(hold), HOLDS)}; expected one of "
                         f"{', '.join(HOLDS)}", "hold")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise InputError("expected (m,) finite, strictly increasing times, m ≥ 2", "t")
    J = _jacobians(robot, steer)
    v = np.asarray(speeds, dtype=float)
    m = t.shape[0]
    rows = (m - 1, m) if hold == "previous" else (m,)
    if v.ndim != 2 or v.shape[1] != J.shape[1] or v.shape[0] not in rows:
        exp = " or ".join(f"({r}, {J.shape[1]})" for r in rows)
        raise InputError(f"expected shape {exp} for {m} times, {J.shape[1]} driven wheels and "
                         f"hold {hold!r}; got {v.shape}", "speeds")
    if not np.isfinite(v).all():
        raise InputError("speeds must be finite", "speeds")
    p0 = np.asarray(pose0, dtype=float)
    if p0.shape != (3,) or not np.isfinite(p0).all():
        raise InputError(f"expected a finite [X, Y, theta], got {pose0!r}", "pose0")
    h = np.diff(t)
    nu = v @ J.T  # robot-frame twists (rows, 3)
    if hold == "previous":
        nu = nu[: m - 1]
        phi = nu[:, 2] * h
        theta = p0[2] + np.concatenate([[0.0], np.cumsum(phi)])
        ang = theta[:-1] + phi / 2
        scale = h * _sinc(phi / 2)
        c, s = np.cos(ang), np.sin(ang)
        dx = scale * (c * nu[:, 0] - s * nu[:, 1])
        dy = scale * (s * nu[:, 0] + c * nu[:, 1])
    else:
        w0, w1 = nu[:-1, 2], nu[1:, 2]
        dtheta = (w0 + w1) / 2 * h
        theta = p0[2] + np.concatenate([[0.0], np.cumsum(dtheta)])
        turn = np.abs(w0) * h + np.abs(w1) * h
        nsub = max(1, int(np.ceil(turn.max(initial=0.0) / 0.25)))
        # quadrature nodes u ∈ (0, 1) on nsub equal sub-intervals
        u = ((np.arange(nsub)[:, None] + (_GL_X[None, :] + 1) / 2) / nsub).ravel()
        wq = np.tile(_GL_W / 2, nsub) / nsub
        U = u[None, :]
        th = theta[:-1, None] + h[:, None] * (w0[:, None] * U + (w1 - w0)[:, None] * U**2 / 2)
        vx = nu[:-1, 0, None] + (nu[1:, 0] - nu[:-1, 0])[:, None] * U
        vy = nu[:-1, 1, None] + (nu[1:, 1] - nu[:-1, 1])[:, None] * U
        c, s = np.cos(th), np.sin(th)
        dx = h * ((c * vx - s * vy) @ wq)
        dy = h * ((s * vx + c * vy) @ wq)
    x = p0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = p0[1] + np.concatenate([[0.0], np.cumsum(dy)])
    return PosePath(t, np.column_stack([x, y, theta]))


def path_error(path: PosePath, reconstructed) -> dict[str, float]:
    """Errors of reconstructed poses against ``path``.

    ``reconstructed``: an (n, 3) array at the path's times, or a :class:`PosePath` (at other
    times within the path's span, the reference is the linear interpolant of the path, θ
    unwrapped). Returns a dict: ``max_position``, ``rms_position``, ``final_position`` [m]
    (Euclidean distance), ``max_heading``, ``final_heading`` [rad] (|difference| wrapped to
    (−π, π]).

    >>> p = line((0, 0), (1, 0), 2, 1.0, heading=0.0)
    >>> path_error(p, p.pose + [0.0, 0.1, 0.0])["max_position"]
    0.1
    """
    if not isinstance(path, PosePath):
        raise InputError(f"expected a PosePath, got {type(path).__name__}", "path")
    if isinstance(reconstructed, PosePath):
        tq, got = reconstructed.t, reconstructed.pose
        if tq.shape == path.t.shape and np.array_equal(tq, path.t):
            ref = path.pose
        else:
            if tq[0] < path.t[0] - 1e-12 or tq[-1] > path.t[-1] + 1e-12:
                raise InputError("reconstructed times lie outside the path's time span",
                                 "reconstructed")
            up = path.unwrapped()
            ref = np.column_stack([np.interp(tq, path.t, up.pose[:, j]) for j in range(3)])
    else:
        got = np.asarray(reconstructed, dtype=float)
        if got.shape != path.pose.shape:
            raise InputError(f"expected shape {path.pose.shape}, got {got.shape}",
                             "reconstructed")
        ref = path.pose
    dpos = np.hypot(got[:, 0] - ref[:, 0], got[:, 1] - ref[:, 1])
    dth = np.abs(wrap_angle(got[:, 2] - ref[:, 2]))
    return {
        "max_position": float(dpos.max()),
        "rms_position": float(np.sqrt(np.mean(dpos**2))),
        "final_position": float(dpos[-1]),
        "max_heading": float(dth.max()),
        "final_heading": float(dth[-1]),
    }
