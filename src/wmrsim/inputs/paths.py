"""Pose paths: the poses a robot is asked to follow, in time.

A path is a sequence of poses ``P_k = (X_k, Y_k, θ_k)`` [m, m, rad] at times ``t_k`` [s]
(:class:`PosePath`). Generators build the usual ones (:func:`line`, :func:`circle`,
:func:`polyline`), each with a :class:`Heading` rule; :func:`path_from_dict` reads a generator
from a scenario's ``[path]`` table and :func:`load_path_csv` reads a path from a file. The
wheel speeds that follow a path are in :mod:`wmrsim.inputs.wheel_speeds`.

Example (Guide 1's path: a 2 m line in 20 points while θ goes 0 → 2π, t_s = 0.5 s)::

    >>> path = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
    >>> path.pose[-1].round(6).tolist()
    [2.0, 0.0, 6.283185]
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import write_csv
from ..errors import InputError, shown, suggest
from ..expr import parse_quantity
from ._text import csv_rows, finite_number, quoted, read_text_file

__all__ = ["PosePath", "Heading", "line", "circle", "polyline", "path_from_dict",
           "load_path_csv", "HEADING_KINDS", "MAX_PATH_POINTS", "MIN_TS", "MAX_COORD",
           "MAX_ANGLE"]

HEADING_KINDS = ("fixed", "tangent", "spin")
#: Most samples of a path (generated, listed or read from a file): a path of 10⁵ poses takes
#: about half a second to turn into wheel speeds.
MAX_PATH_POINTS = 100_000
#: Largest coordinate or length of a path [m] (points, centres, radii, CSV x and y): past a
#: planet's size, and well inside what the engine lets a state reach (10¹²).
MAX_COORD = 1e9
#: Largest heading angle of a path [rad] (fixed and spin angles, start_angle, sweep, CSV
#: theta): 10⁵ turns.
MAX_ANGLE = 1e6
#: Shortest sample interval ``ts`` of a path [s] (1 µs).
MIN_TS = 1e-6


# -- small helpers ---------------------------------------------------------------------------
def _num(value, where: str) -> float:
    """A finite float from a number or an expression string such as ``"2*pi"``."""
    if isinstance(value, str):
        return parse_quantity(value, where).value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"got {shown(value)} ({type(value).__name__}); expected a number", where)
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise InputError(f"got {shown(value)}; expected a finite number", where)
    return v


def _bounded(value, where: str, limit: float, unit: str) -> float:
    """:func:`_num` with ``|v| ≤ limit`` (:data:`MAX_COORD` [m], :data:`MAX_ANGLE` [rad])."""
    v = _num(value, where)
    if abs(v) > limit:
        raise InputError(f"got {shown(value)}; expected a magnitude of at most {limit:g} {unit}",
                         where)
    return v


def _coord(value, where: str) -> float:
    return _bounded(value, where, MAX_COORD, "m")


def _angle(value, where: str) -> float:
    return _bounded(value, where, MAX_ANGLE, "rad")


def _positive(value, where: str) -> float:
    v = _num(value, where)
    if not v > 0:
        raise InputError(f"got {v:g}; expected a value > 0", where)
    return v


def _count(n, where: str) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(f"got {shown(n)}; expected an integer number of points ≥ 2", where)
    if n < 2:
        raise InputError(f"got {n}; a path needs at least 2 points", where)
    if n > MAX_PATH_POINTS:
        raise InputError(f"got {shown(n)}; a path has at most {MAX_PATH_POINTS} points", where)
    return int(n)


def _point(p, where: str) -> np.ndarray:
    if isinstance(p, str) or not isinstance(p, (Sequence, np.ndarray)) or len(p) != 2:
        raise InputError(f"got {shown(p)}; expected a point [x, y] in m", where)
    return np.array([_coord(v, f"{where}[{i}]") for i, v in enumerate(p)])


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
            raise InputError(f"expected an array of times, got {shown(self.t)}", "t") from None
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
        far = np.flatnonzero((np.abs(pose[:, :2]) > MAX_COORD).any(axis=1)
                             | (np.abs(pose[:, 2]) > MAX_ANGLE))
        if far.size:
            i = int(far[0])
            raise InputError(f"pose[{i}] = {pose[i].tolist()}; expected |X|, |Y| ≤ "
                             f"{MAX_COORD:g} m and |theta| ≤ {MAX_ANGLE:g} rad", "pose")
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
                v = parse_quantity(spec, where).value
            except InputError:
                raise InputError(f"unknown heading {shown(spec)}{suggest(spec, HEADING_KINDS)}; "
                                 f"expected {expected}", where) from None
            return cls("fixed", _angle(v, where))
        if isinstance(spec, numbers.Real) and not isinstance(spec, bool):
            return cls("fixed", _angle(spec, where))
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
            raise InputError(f"got {shown(spec)}; expected {expected}", where)
        if key not in HEADING_KINDS:
            raise InputError(f"unknown heading {key!r}{suggest(str(key), HEADING_KINDS)}; "
                             f"expected {expected}", where)
        if key == "spin":
            if isinstance(args, str) or not isinstance(args, Sequence) or len(args) != 2:
                raise InputError(f"got {shown(args)}; expected [theta0, theta1] in rad", kw)
            return cls("spin", _angle(args[0], f"{kw}[0]"), _angle(args[1], f"{kw}[1]"))
        if key == "tangent" and len(args) == 0:
            return cls("tangent")
        if len(args) != 1:
            raise InputError(f"got {shown(args)}; expected one angle in rad", kw)
        return cls(key, _angle(args[0], kw))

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
    if h < MIN_TS:
        raise InputError(f"got {h:g}; expected a sample interval of at least {MIN_TS:g} s",
                         "ts")
    return _num(t0, "t0") + h * np.arange(n)


def _resolve_n(length: float, n, spacing, where: str) -> int:
    if (n is None) == (spacing is None):
        raise InputError("give exactly one of n (number of points) or spacing (m)", where)
    if n is not None:
        return _count(n, "n")
    sp = _positive(spacing, "spacing")
    n = length / sp
    if not n < MAX_PATH_POINTS:
        raise InputError(f"got {sp:g} m for a length of {length:g} m: {n:.4g} points; a path "
                         f"has at most {MAX_PATH_POINTS} points", "spacing")
    return max(2, int(math.ceil(n - 1e-9)) + 1)


# -- generators ------------------------------------------------------------------------------
def line(start, end, n: int | None = None, ts: float = 1.0, heading="tangent", *,
         spacing: float | None = None, t0: float = 0.0) -> PosePath:
    """Straight line from ``start`` to ``end`` (points [m]) in ``n`` evenly spaced points.

    ``P_i = start + (end − start) i/(n−1)``, ``t_i = t0 + i·ts``. With ``spacing`` [m] instead
    of ``n``, ``n = ceil(L/spacing) + 1`` (actual spacing L/(n−1) ≤ ``spacing``). ``heading``:
    see :class:`Heading` (tangent = atan2 of end − start). Returns a :class:`PosePath`.

    Guide 1's path (problem 2)::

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
    if rad > MAX_COORD:
        raise InputError(f"got {rad:g}; expected a radius of at most {MAX_COORD:g} m", "radius")
    a0 = _angle(start_angle, "start_angle")
    sw = _angle(sweep, "sweep")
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
        raise InputError(f"got {shown(points)}; expected a list of points [[x, y], ...]",
                         "points")
    if len(points) > MAX_PATH_POINTS:
        raise InputError(f"got {len(points)} points; at most {MAX_PATH_POINTS}", "points")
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
    if not isinstance(kind, str) or kind not in _PATH_KEYS:
        raise InputError(f"type = {shown(kind)}{suggest(str(kind), _PATH_KEYS)}; expected one of "
                         f"{', '.join(_PATH_KEYS)}", f"{where}.type")
    allowed = _PATH_KEYS[kind]
    for k in data:
        if k not in allowed:
            raise InputError(f"unknown key {shown(k)}{suggest(k, allowed)}; allowed for a {kind}: "
                             f"{', '.join(sorted(allowed))}", where)
    if "ts" not in data:
        raise InputError("missing key 'ts' (sample interval, s)", where)
    kw = {k: v for k, v in data.items() if k != "type"}
    if isinstance(kw.get("n"), float) and float(kw["n"]).is_integer() \
            and abs(kw["n"]) <= 2 * MAX_PATH_POINTS:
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
#: Largest path file read [bytes] (16 MiB).
MAX_CSV_BYTES = 16 * 2**20


def _read_csv_text(p: Path) -> str:
    """The text of the file ``p`` (:func:`._text.read_text_file`, at most :data:`MAX_CSV_BYTES`)."""
    return read_text_file(p, MAX_CSV_BYTES, "a path .csv file")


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
    text = _read_csv_text(p)
    lines = text.splitlines()
    if len(lines) > MAX_PATH_POINTS + 1000:
        raise InputError(f"{len(lines)} lines; a path has at most {MAX_PATH_POINTS} points",
                         str(p))
    rows = [(line, r) for line, r in csv_rows(lines, str(p))
            if not r[0].lstrip().startswith("#")]
    if not rows:
        raise InputError("empty file; expected a header t,x,y,theta or x,y,theta", str(p))
    hline, header = rows[0]
    names = [h.strip().lower() for h in header]
    allowed = ("t", "x", "y", "theta")
    for j, nm in enumerate(names):
        if nm not in allowed or names.index(nm) != j:
            what = "repeated column" if nm in allowed else f"unknown column{suggest(nm, allowed)}"
            raise InputError(f"{what} {quoted(header[j].strip())}; expected a header "
                             "t,x,y,theta or x,y,theta", f"{p}: line {hline}, column {j + 1}")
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
            v = finite_number(cell)
            if v is None:
                raise InputError(f"{quoted(cell)} is not a finite number",
                                 f"{p}: line {ln}, column {j + 1} ({nm})")
            lim, unit = (MAX_ANGLE, "rad") if nm == "theta" else (MAX_COORD, "m") \
                if nm in ("x", "y") else (math.inf, "s")
            if abs(v) > lim:
                raise InputError(f"{v:g}; expected a magnitude of at most {lim:g} {unit}",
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
