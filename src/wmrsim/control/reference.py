"""References for closed-loop control: a curve in the plane, a time law along it and a gear.

A reference is a geometric curve parametrised by arc length ``s`` [m] — its point
``(x(s), y(s))``, tangent direction ``τ(s)`` and curvature ``κ_τ(s) = dτ/ds`` [1/m] — a time
law ``s(t)`` with rate ``ṡ(t)`` [m/s] and ``s̈(t)``, and a gear ``g = ±1``. At time ``t`` the
controller sees a :class:`RefSample`::

    x_r, y_r = curve(s(t)),  θ_r = τ + (1 − g) π/2,  v_r = g ṡ,  κ_r = g κ_τ,
    ω_r = v_r κ_r,  a_r = g s̈

so ``ẋ_r = v_r cos θ_r``, ``ẏ_r = v_r sin θ_r`` and ``θ̇_r = ω_r`` hold to round-off for
every curve and law here (tests/control/test_reference.py). ``g = −1`` is a vehicle reversing
along the curve in the direction of increasing ``s`` (facing backwards); a negative ``ṡ``
runs the curve backwards along ``s``. A finite curve (length ``L``) stops the reference at
its ends: ``s`` clamped to ``[0, L]``, ``v_r = ω_r = a_r = 0`` there. Curves:

* :class:`Line` from ``start`` with heading ``heading``: ``(x0 + s cos φ, y0 + s sin φ, φ)``,
  ``κ = 0`` (defined for every ``s``);
* :class:`Circle` of centre ``c``, radius ``R``, start angle ``α0`` and direction ``d = ±1``
  (counter-clockwise ``+1``): ``α = α0 + d s / R``, ``(c + R (cos α, sin α), α + d π/2)``,
  ``κ = d / R`` (every ``s``);
* :class:`SampledCurve`: the smooth curve through typed points or a log's points — the
  natural C² cubic spline in chord length, parametrised by arc length (its docstring).

Time laws: :class:`ConstantSpeed` ``s = s0 + v t``, :class:`Trapezoid` (accelerate at ``a``
to ``v``, cruise, decelerate to stop at ``length``), :class:`ProfileLaw` (segments of
constant acceleration: a curvature-limited profile) and :class:`TableLaw` (a logged
trajectory, :func:`reference_from_log`). Every class is a frozen equinox module (a pytree):
reference numbers are parameters (a sweep or ``jax.grad`` can vary them) and the closed loop
compiles once per curve kind.

Closest-point projection (:meth:`Curve.project`), used by path-following controllers: closed
form for lines and circles, nearest dense sample plus Newton steps on the smooth curve; with
``near`` and ``window`` a local search within ``|s − near| ≤ window``.
:func:`curvature_report` checks a reference against a plant's limits before a run.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from .._float64 import with_float64
from ..errors import InputError
from ..inputs._search import rows_at_or_before

__all__ = ["RefSample", "Curve", "Line", "Circle", "SampledCurve", "TimeLaw", "ConstantSpeed",
           "Trapezoid", "TableLaw", "ProfileLaw", "Reference", "ReferenceWarning",
           "track_errors", "reference_from_log", "curvature_report"]


class RefSample(NamedTuple):
    """The reference at one time: pose ``x``, ``y`` [m], ``theta`` [rad], speed ``v`` [m/s],
    turn rate ``omega`` [rad/s], curvature ``kappa`` [1/m], acceleration ``a`` [m/s²], arc
    length ``s`` [m] (jax scalars), ``path``: the :class:`Reference` itself (its curve,
    for path followers' nearest-point projections), and ``tangent``: the direction of travel
    along the curve [rad] (equal to ``theta`` unless the reference spins, as an
    omnidirectional robot may). ``ds``: ṡ, the arc-length rate [m/s] (its sign the direction
    of travel along the curve); ``gear``: +1, or −1 for a vehicle reversing along the curve
    (``theta = tangent + π``, ``v = gear ṡ``, ``kappa = gear κ_τ``, ``omega = v kappa``,
    ``a = gear s̈``)."""

    x: ArrayLike
    y: ArrayLike
    theta: ArrayLike
    v: ArrayLike
    omega: ArrayLike
    kappa: ArrayLike
    a: ArrayLike
    s: ArrayLike
    path: object = None
    tangent: ArrayLike = None
    ds: ArrayLike = None
    gear: ArrayLike = 1.0


def _in_window(s, near, window):
    """``s`` clamped to ``[near − window, near + window]`` when both are given."""
    if window is None or near is None:
        return s
    import jax.numpy as jnp

    return jnp.clip(s, near - window, near + window)


class Curve(eqx.Module):
    """A plane curve by arc length (module docstring)."""

    @abc.abstractmethod
    def at(self, s):
        """``(x, y, theta, kappa)`` at arc length ``s`` [m] (jax scalars)."""

    #: True for a closed curve (its end point is its start point); host bool
    closed = False

    @abc.abstractmethod
    def project(self, x, y, near=None, window=None):
        """Arc length of the point of the curve nearest to ``(x, y)`` [m]; ``near``: an arc
        length to resolve periodic curves by (a circle's answer is the one within half a
        turn of it; default: within half a turn of the start). With ``window`` [m] (and
        ``near``) only the part ``|s − near| ≤ window`` is searched: a local, in-order
        projection."""

    def length(self) -> float:
        """Arc length of the curve [m] (``inf`` for unbounded curves)."""
        return math.inf

    def max_curvature(self) -> float:
        """Host-side ``max |κ|`` over the curve [1/m]."""
        return 0.0

    def kappa_grid(self, lo: float, hi: float):
        """Host-side ``(s, κ_τ)`` (m,) on a fine arc-length grid from ``lo`` to ``hi`` [m]
        (ends included, at least :data:`GRID_MIN` segments)."""
        s = np.linspace(lo, hi, GRID_MIN + 1)
        return s, self.kappa_host(s)

    def kappa_host(self, s):
        """Host-side ``κ_τ(s)`` [1/m] at arc lengths ``s`` (numpy)."""
        return np.zeros_like(np.asarray(s, float))

    def clamp(self, s):
        """``(s clamped to the curve, True where s was inside)``: a finite curve's ``[0, L]``;
        unbounded curves return ``s`` unchanged."""
        return s, True


class Line(Curve):
    """A straight line: ``(x0 + s cos φ, y0 + s sin φ, φ)``, ``κ = 0``."""

    x0: ArrayLike = 0.0
    y0: ArrayLike = 0.0
    heading: ArrayLike = 0.0

    def at(self, s):
        import jax.numpy as jnp

        c, sn = jnp.cos(self.heading), jnp.sin(self.heading)
        return (self.x0 + s * c, self.y0 + s * sn, self.heading + 0.0 * s, 0.0 * s)

    def project(self, x, y, near=None, window=None):
        import jax.numpy as jnp

        s = (x - self.x0) * jnp.cos(self.heading) + (y - self.y0) * jnp.sin(self.heading)
        return _in_window(s, near, window)


class Circle(Curve):
    """A circle: ``α = α0 + d s / R``, pose ``(cx + R cos α, cy + R sin α, α + d π/2)``,
    ``κ = d / R``; ``direction`` d = +1 counter-clockwise, −1 clockwise."""

    cx: ArrayLike = 0.0
    cy: ArrayLike = 0.0
    radius: ArrayLike = 1.0
    start_angle: ArrayLike = -math.pi / 2
    direction: ArrayLike = 1.0

    def at(self, s):
        import jax.numpy as jnp

        a = self.start_angle + self.direction * s / self.radius
        return (self.cx + self.radius * jnp.cos(a), self.cy + self.radius * jnp.sin(a),
                a + self.direction * jnp.pi / 2, self.direction / self.radius + 0.0 * s)

    def max_curvature(self) -> float:
        return 1.0 / abs(float(self.radius))

    def kappa_host(self, s):
        return np.full_like(np.asarray(s, float), float(self.direction) / float(self.radius))

    def project(self, x, y, near=None, window=None):
        import jax.numpy as jnp

        s0 = 0.0 if near is None else near
        a0 = self.start_angle + self.direction * s0 / self.radius
        a = jnp.arctan2(y - self.cy, x - self.cx)
        da = jnp.pi - jnp.mod(jnp.pi - self.direction * (a - a0), 2 * jnp.pi)
        # the distance grows with the angle from the nearest point: within the window the
        # nearest is the clamp of the one within half a turn of ``near``
        return _in_window(s0 + da * self.radius, near, window)


class SampledCurve(Curve):
    """A smooth curve through typed points: the interpolating C² cubic spline ``r(u)`` in the
    chord-length parameter ``u`` (``u_0 = 0``, ``u_{i+1} = u_i + |p_{i+1} − p_i|``), natural
    ends (``r'' = 0``: curvature 0 at the ends; periodic when the first point is the last),
    parametrised by arc length ``s``:

        s(u) = S_i + ∫_{u_i}^{u} |r'(w)| dw          (Gauss–Legendre, :data:`GL_NODES` nodes)
        τ(s) = atan2(y', x') (unwrapped),   κ_τ(s) = (x' y'' − y' x'') / |r'|³

    ``s → u`` by Newton steps on ``s(u) = s`` within the segment, the last one written
    ``u = u* + (s − s(u*)) / |r'(u*)|`` with ``u*`` the converged iterate held constant, so
    ``du/ds = 1/|r'(u)|`` exactly and ``|dr/ds| = 1``, ``dτ/ds = κ_τ`` to round-off. ``s`` is
    clamped to ``[0, L]``.

    Fields: ``u`` (n,) knots, ``c`` (n − 1, 4, 2) the per-segment coefficients (highest power
    first, in ``w = u − u_i``), ``S`` (n,) the arc length at the knots [m], ``tau_ref`` (n − 1,)
    each segment's heading at its middle [rad] (τ is measured from it, so it is continuous
    where the tangent crosses ±π), ``sd``, ``ud`` (m,) and ``xyd`` (m, 2) a dense sampling for
    nearest points, ``kmax`` the largest |κ| on a fine sampling [1/m], ``closed``."""

    u: ArrayLike
    c: ArrayLike
    S: ArrayLike
    tau_ref: ArrayLike
    sd: ArrayLike
    ud: ArrayLike
    xyd: ArrayLike
    kmax: ArrayLike
    closed: bool = eqx.field(static=True, default=False)

    @classmethod
    def from_points(cls, xy, where: str = "reference") -> SampledCurve:
        """The spline through (n, 2) points [m] (3 ≤ n ≤ :data:`MAX_POINTS`, consecutive
        points distinct; first = last point: a closed, periodic curve)."""
        from scipy.interpolate import CubicSpline

        p = np.asarray(xy, float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3 or not np.isfinite(p).all():
            raise InputError(f"expected at least 3 finite (x, y) points, got shape {p.shape}",
                             where)
        if p.shape[0] > MAX_POINTS:
            raise InputError(f"{p.shape[0]} points; at most {MAX_POINTS}", where)
        d = np.hypot(*np.diff(p, axis=0).T)
        if np.any(d <= 0):
            i = int(np.flatnonzero(d <= 0)[0])
            raise InputError(f"points {i} and {i + 1} coincide; a reference needs distinct "
                             "consecutive points", where)
        ext = float(np.abs(p).max())
        if ext > MAX_EXTENT:
            i = int(np.argmax(np.abs(p).max(axis=1)))
            raise InputError(f"point {i} = {p[i].tolist()} m; coordinates within "
                             f"±{MAX_EXTENT:g} m expected", where)
        u = np.concatenate([[0.0], np.cumsum(d)])
        if not np.all(np.diff(u) > 0):      # a chord lost in the sum's round-off
            i = int(np.flatnonzero(~(np.diff(u) > 0))[0])
            raise InputError(f"points {i} and {i + 1} are {d[i]:.3g} m apart, too close for "
                             f"a path {u[-1]:.3g} m long to tell apart", where)
        closed = bool(np.hypot(*(p[-1] - p[0])) <= 1e-9 * u[-1]) and p.shape[0] > 3
        if closed:
            p = p.copy()
            p[-1] = p[0]
        cs = CubicSpline(u, p, bc_type="periodic" if closed else "natural")
        c = np.ascontiguousarray(np.moveaxis(cs.c, 1, 0))            # (n-1, 4, 2)
        h = np.diff(u)
        S = np.concatenate([[0.0], np.cumsum(_h_arc(c, h))])
        # a fine sampling per segment: headings (for the unwrapping reference and its check),
        # |r'| (no cusp) and curvature (its maximum)
        k_fine = 64 if p.shape[0] <= 2_000 else 8
        w = np.linspace(0.0, 1.0, k_fine + 1)[None, :] * h[:, None]      # (n-1, k+1)
        d1, d2 = _h_der(c, w)
        sp = np.hypot(d1[..., 0], d1[..., 1])
        if not np.all(sp > 1e-6 * h[:, None]):
            i = int(np.flatnonzero(~np.all(sp > 1e-6 * h[:, None], axis=1))[0])
            raise InputError(f"the smooth curve through the points has a cusp between points "
                             f"{i} and {i + 1}; space the points more evenly", where)
        ang = np.unwrap(np.arctan2(d1[..., 1], d1[..., 0]).ravel()).reshape(sp.shape)
        mid = ang[:, k_fine // 2]
        if np.any(np.abs(ang - mid[:, None]) > 0.9 * np.pi):
            i = int(np.flatnonzero(np.any(np.abs(ang - mid[:, None]) > 0.9 * np.pi,
                                          axis=1))[0])
            raise InputError(f"the smooth curve through the points turns by more than 160° "
                             f"between points {i} and {i + 1}; add points there", where)
        kap = _h_kappa(d1, d2)
        # the dense sampling for nearest points: 2 … 64 per segment, ≈ 1000 over the curve
        m = np.clip(np.ceil(1000 * h / u[-1]), 2, 64).astype(int)
        if p.shape[0] > 20_000:
            m[:] = 2
        rep = np.repeat(np.arange(h.size), m)
        start = np.concatenate([[0], np.cumsum(m)[:-1]])
        ud = np.concatenate([u[rep] + h[rep] * (np.arange(rep.size) - start[rep]) / m[rep],
                             u[-1:]])
        seg = np.clip(np.searchsorted(u, ud, side="right") - 1, 0, len(h) - 1)
        wd = ud - u[seg]
        xyd = _h_pos(c[seg], wd)
        sd = S[seg].copy()
        off = wd > 0                                    # (the knots' arc lengths are S)
        sd[off] += _h_arc(c[seg[off]], wd[off])
        return cls(u, c, S, mid, sd, ud, xyd, float(np.max(np.abs(kap))), closed)

    def length(self) -> float:
        return float(np.asarray(self.S)[-1])

    def max_curvature(self) -> float:
        return float(np.asarray(self.kmax))

    def kappa_grid(self, lo: float, hi: float):
        """Host-side ``(s, κ_τ)``: the curve's own fine sampling in ``u`` (≈ 4 :data:`GRID_MIN`
        points over the curve, at least 8 per segment; 4 per segment past 10,000 points, the
        knots alone past 25,000)
        restricted to ``(lo, hi)``, with ``lo`` and ``hi``."""
        knots, c, S = (np.asarray(q, float) for q in (self.u, self.c, self.S))
        h = np.diff(knots)
        m = (np.full(h.shape, 1 if h.size > 25_000 else 4) if h.size > 10_000
             else np.clip(np.ceil(4 * GRID_MIN * h / knots[-1]), 8, 4 * GRID_MIN).astype(int))
        seg = np.repeat(np.arange(h.size), m)
        frac = (np.arange(seg.size) - np.concatenate([[0], np.cumsum(m)[:-1]])[seg]) / m[seg]
        w = frac * h[seg]
        s = S[seg] + _h_arc(c[seg], w)
        d1, d2 = _h_der(c[seg], w[:, None])
        k = _h_kappa(d1[:, 0], d2[:, 0])
        keep = (s > lo) & (s < hi)
        ends = np.array([lo, hi], float)
        s = np.concatenate([ends[:1], s[keep], ends[1:]])
        return s, np.concatenate([self.kappa_host(ends[:1]), k[keep], self.kappa_host(ends[1:])])

    def kappa_host(self, s):
        i, w = self._h_u_of_s(s)
        d1, d2 = _h_der(np.asarray(self.c, float)[i], w[:, None])
        return _h_kappa(d1[:, 0], d2[:, 0]).reshape(np.shape(s))

    def _h_u_of_s(self, s):
        """Host: segment ``i`` and ``w`` of arc lengths ``s`` (flattened; Newton)."""
        knots, c, S = (np.asarray(q, float) for q in (self.u, self.c, self.S))
        s = np.clip(np.ravel(np.asarray(s, float)), 0.0, S[-1])
        i = np.clip(np.searchsorted(S, s, side="right") - 1, 0, S.size - 2)
        h = knots[i + 1] - knots[i]
        w = (s - S[i]) / (S[i + 1] - S[i]) * h
        for _ in range(NEWTON_STEPS + 2):
            d1, _ = _h_der(c[i], w[:, None])
            w = np.clip(w - (S[i] + _h_arc(c[i], w) - s) / np.hypot(d1[:, 0, 0], d1[:, 0, 1]),
                        0.0, h)
        return i, w

    def pose_host(self, s: float):
        """Host-side ``(x, y, τ)`` at arc length ``s`` [m] (τ in (−π, π]; the same Newton
        steps as :meth:`at`, in numpy: no compile for a single host-side point)."""
        i, w = self._h_u_of_s(np.asarray([s], float))
        c = np.asarray(self.c, float)[i]
        r = _h_pos(c, w)[0]
        d1, _ = _h_der(c, w[:, None])
        return float(r[0]), float(r[1]), float(np.arctan2(d1[0, 0, 1], d1[0, 0, 0]))

    def points(self):
        """The (n, 2) points the curve passes through (host, at the knots)."""
        c = np.asarray(self.c)
        return np.vstack([c[:, 3, :], _h_pos(c[-1:], np.diff(np.asarray(self.u))[-1:])])

    def clamp(self, s):
        import jax.numpy as jnp

        end = jnp.asarray(self.S)[-1]
        return jnp.clip(s, 0.0, end), (s >= 0.0) & (s <= end)

    # -- jax evaluation -------------------------------------------------------------------
    def _seg_u(self, u):
        """Segment index of parameter ``u`` (clamped to the curve)."""
        import jax.numpy as jnp

        knots = jnp.asarray(self.u)
        return jnp.clip(rows_at_or_before(knots, u) - 1, 0, knots.shape[0] - 2)

    def _eval(self, i, w):
        """``r, r', r''`` (each (2,)) at ``w = u − u_i`` on segment ``i``."""
        import jax.numpy as jnp

        c = jnp.asarray(self.c)[i]
        r = ((c[0] * w + c[1]) * w + c[2]) * w + c[3]
        d1 = (3.0 * c[0] * w + 2.0 * c[1]) * w + c[2]
        d2 = 6.0 * c[0] * w + 2.0 * c[1]
        return r, d1, d2

    def _speed(self, i, w):
        """``|r'(u_i + w)|``."""
        import jax.numpy as jnp

        c = jnp.asarray(self.c)[i]
        d1 = (3.0 * c[0] * w + 2.0 * c[1]) * w + c[2]
        return jnp.sqrt(d1[0] ** 2 + d1[1] ** 2)

    def _arc(self, i, w):
        """``s(u_i + w)`` [m] by Gauss–Legendre on ``[0, w]``."""
        import jax.numpy as jnp

        x, g = _gl()
        c = jnp.asarray(self.c)[i]
        wn = 0.5 * w * (1.0 + jnp.asarray(x))                       # (GL_NODES,)
        dx = (3.0 * c[0, 0] * wn + 2.0 * c[1, 0]) * wn + c[2, 0]
        dy = (3.0 * c[0, 1] * wn + 2.0 * c[1, 1]) * wn + c[2, 1]
        return jnp.asarray(self.S)[i] + 0.5 * w * jnp.sum(jnp.asarray(g)
                                                           * jnp.sqrt(dx**2 + dy**2))

    def _u_of_s(self, s):
        """``(i, w)`` with ``s(u_i + w) = s`` (class docstring: Newton, exact ``dw/ds``)."""
        import jax
        import jax.numpy as jnp

        S, knots = jnp.asarray(self.S), jnp.asarray(self.u)
        i = jnp.clip(rows_at_or_before(S, s) - 1, 0, S.shape[0] - 2)
        h = knots[i + 1] - knots[i]
        s_c = jax.lax.stop_gradient(s)
        w = (s_c - S[i]) / (S[i + 1] - S[i]) * h
        w = jax.lax.fori_loop(0, NEWTON_STEPS, lambda _, w: jnp.clip(
            w - (self._arc(i, w) - s_c) / self._speed(i, w), 0.0, h), w)
        w = jax.lax.stop_gradient(w)
        return i, w + (s - self._arc(i, w)) / self._speed(i, w)

    def _pose(self, i, w):
        import jax.numpy as jnp

        r, d1, d2 = self._eval(i, w)
        tr = jnp.asarray(self.tau_ref)[i]
        ct, st = jnp.cos(tr), jnp.sin(tr)
        tau = tr + jnp.arctan2(ct * d1[1] - st * d1[0], ct * d1[0] + st * d1[1])
        sp2 = d1[0] ** 2 + d1[1] ** 2
        kap = (d1[0] * d2[1] - d1[1] * d2[0]) / (sp2 * jnp.sqrt(sp2))
        return r[0], r[1], tau, kap

    def at(self, s):
        """``(x, y, τ, κ_τ)`` at arc length ``s`` clamped to ``[0, L]`` (class docstring)."""
        import jax.numpy as jnp

        i, w = self._u_of_s(jnp.clip(s, 0.0, jnp.asarray(self.S)[-1]))
        return self._pose(i, w)

    def project(self, x, y, near=None, window=None):
        """Nearest point: the nearest dense sample (within the window when given; samples
        outside it ranked after every one inside, by their distance in ``s`` to ``near``),
        then :data:`NEWTON_STEPS` Newton steps on the foot condition ``(r(u) − p)·r'(u) = 0``
        in ``u`` (each step at most a knot interval, ``u`` kept on the curve and in the
        window), and ``s = s(u)`` clamped to the window."""
        import jax
        import jax.numpy as jnp

        sd, ud, xyd = jnp.asarray(self.sd), jnp.asarray(self.ud), jnp.asarray(self.xyd)
        knots = jnp.asarray(self.u)
        d2 = (xyd[:, 0] - x) ** 2 + (xyd[:, 1] - y) ** 2
        u_lo, u_hi = knots[0], knots[-1]
        win = window is not None and near is not None
        if win:
            out = jnp.abs(sd - near) > window
            d2 = jnp.where(out, 1e30 * (1.0 + jnp.abs(sd - near)), d2)
            u_lo = jnp.interp(near - window, sd, ud)
            u_hi = jnp.interp(near + window, sd, ud)
        u = ud[jnp.argmin(d2)]

        def newton(_, u):
            i = self._seg_u(u)
            r, d1, dd = self._eval(i, u - knots[i])
            ex, ey = r[0] - x, r[1] - y
            g = ex * d1[0] + ey * d1[1]
            sp2 = d1[0] ** 2 + d1[1] ** 2
            gp = jnp.maximum(sp2 + ex * dd[0] + ey * dd[1], 0.1 * sp2)
            h = knots[i + 1] - knots[i]
            return jnp.clip(u - jnp.clip(g / gp, -h, h), u_lo, u_hi)

        u = jax.lax.fori_loop(0, NEWTON_STEPS, newton, u)
        i = self._seg_u(u)
        s = self._arc(i, u - knots[i])
        return _in_window(s, near, window) if win else s


#: Most points of a typed or logged reference.
MAX_POINTS = 100_000
#: Largest coordinate of a typed or logged point [m] (a path, not a typo of 1e19).
MAX_EXTENT = 1e7
#: Gauss–Legendre nodes of the arc-length quadrature per segment.
GL_NODES = 16
#: Newton steps of ``s → u`` and of the nearest-point foot.
NEWTON_STEPS = 4
#: Fewest segments of a host arc-length grid (:meth:`Curve.kappa_grid`).
GRID_MIN = 2000


def _gl():
    x, g = np.polynomial.legendre.leggauss(GL_NODES)
    return x, g


def _h_pos(c, w):
    """Host: ``r`` at ``w`` on segments with coefficients ``c`` (…, 4, 2); ``w`` (…)."""
    w = np.asarray(w)[..., None]
    return ((c[..., 0, :] * w + c[..., 1, :]) * w + c[..., 2, :]) * w + c[..., 3, :]


def _h_der(c, w):
    """Host: ``r'``, ``r''`` at ``w`` (k segments, (k, m)) for coefficients ``c`` (k, 4, 2):
    (k, m, 2) each."""
    # per coordinate, on contiguous (k, 1) columns (strided broadcasts are many times slower)
    d1, d2 = [], []
    for j in (0, 1):
        a, b, cc = (np.ascontiguousarray(c[:, q, j])[:, None] for q in (0, 1, 2))
        d1.append((3.0 * a * w + 2.0 * b) * w + cc)
        d2.append(6.0 * a * w + 2.0 * b)
    return np.stack(d1, axis=-1), np.stack(d2, axis=-1)


def _h_kappa(d1, d2):
    """Host: curvature from ``r'``, ``r''`` (…, 2)."""
    return ((d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])
            / np.hypot(d1[..., 0], d1[..., 1]) ** 3)


def _h_arc(c, w):
    """Host: ``∫_0^w |r'|`` per segment (the same Gauss–Legendre rule as the jax one)."""
    x, g = _gl()
    w = np.asarray(w, float)
    wn = 0.5 * w[:, None] * (1.0 + x[None, :])
    d1, _ = _h_der(c, wn)
    return 0.5 * w * np.sum(g[None, :] * np.hypot(d1[..., 0], d1[..., 1]), axis=1)


class TimeLaw(eqx.Module):
    """A time law ``s(t)`` (module docstring)."""

    @abc.abstractmethod
    def __call__(self, t):
        """``(s, v, a)`` at time ``t`` [s]: arc length [m], speed [m/s], acceleration."""

    def start(self) -> float:
        """Host-side start time [s]."""
        return float(self.t0)

    @abc.abstractmethod
    def direction(self) -> float:
        """Host-side sign of the travel along ``s`` (+1, −1, 0 standing)."""


class ConstantSpeed(TimeLaw):
    """``s = s0 + v (t − t0)``, ``ṡ = v``, ``s̈ = 0``."""

    v: ArrayLike = 0.5
    s0: ArrayLike = 0.0
    t0: ArrayLike = 0.0

    def __call__(self, t):
        return self.s0 + self.v * (t - self.t0), self.v + 0.0 * t, 0.0 * t

    def direction(self) -> float:
        return float(np.sign(float(self.v)))


class Trapezoid(TimeLaw):
    """Trapezoidal speed profile over ``length`` [m]: from rest at ``t0`` accelerate at ``a``
    to ``v`` (> 0), cruise, decelerate at ``a`` to rest at ``s = length`` (a triangle when
    ``length < v²/a``); ``s = length`` afterwards. ``sign`` −1 runs it backwards; ``s0``: the
    arc length it starts from [m] (``s = s0 + sign · distance``)."""

    v: ArrayLike = 0.5
    a: ArrayLike = 0.5
    length: ArrayLike = 1.0
    t0: ArrayLike = 0.0
    sign: ArrayLike = 1.0
    s0: ArrayLike = 0.0

    def __call__(self, t):
        import jax.numpy as jnp

        vp = jnp.minimum(self.v, jnp.sqrt(self.a * self.length))  # peak speed
        ta = vp / self.a
        tc = (self.length - vp * ta) / vp  # cruise time
        tau = jnp.clip(t - self.t0, 0.0, 2 * ta + tc)
        t3 = jnp.maximum(tau - ta - tc, 0.0)
        acc = tau <= ta
        dec = tau >= ta + tc
        s = jnp.where(acc, 0.5 * self.a * tau**2,
                      jnp.where(dec, 0.5 * self.a * ta**2 + vp * tc + vp * t3
                                - 0.5 * self.a * t3**2,
                                0.5 * self.a * ta**2 + vp * (tau - ta)))
        v = jnp.where(acc, self.a * tau, jnp.where(dec, vp - self.a * t3, vp))
        done = (t - self.t0) >= 2 * ta + tc
        a = jnp.where(acc, self.a, jnp.where(dec, -self.a, 0.0))
        a = jnp.where(done | (t < self.t0), 0.0, a)
        return self.s0 + self.sign * s, self.sign * v, self.sign * a

    def direction(self) -> float:
        return float(np.sign(float(self.sign)))


class ProfileLaw(TimeLaw):
    """A speed profile as segments of constant acceleration: node times ``ts`` (k + 1,) from
    0, distances ``d`` (k + 1,) [m] and speeds ``w`` (k + 1,) [m/s] (≥ 0), accelerations
    ``acc`` (k,) [m/s²]; on segment ``j`` (``τ = t − t0 − ts_j``)::

        σ = d_j + w_j τ + acc_j τ²/2,   σ̇ = w_j + acc_j τ,   σ̈ = acc_j

    and ``s = s0 + sign σ`` (``ṡ``, ``s̈`` likewise), holding the ends with ``ṡ = 0`` outside.
    ``ṡ`` is the exact derivative of ``s``; the speed lies between the two nodes' speeds on
    every segment. :meth:`curvature_limited` builds one."""

    ts: ArrayLike
    d: ArrayLike
    w: ArrayLike
    acc: ArrayLike
    t0: ArrayLike = 0.0
    sign: ArrayLike = 1.0
    s0: ArrayLike = 0.0

    @classmethod
    def curvature_limited(cls, curve: Curve, v: float, a: float, length: float, a_lat: float,
                          t0: float = 0.0, sign: float = 1.0, s0: float = 0.0) -> ProfileLaw:
        """From rest at ``s0`` to rest ``length`` [m] further (``sign`` −1: backwards along
        ``s``), the speed at most ``v`` [m/s] and ``√(a_lat / |κ(s)|)`` (lateral acceleration
        ``a_lat`` [m/s²]), speeding up and slowing down at most at ``a`` [m/s²]: on the
        curve's fine arc-length grid (:meth:`Curve.kappa_grid`) each node's speed cap is the
        smaller of its two segments' caps (each from the larger |κ| at its ends), then a
        forward pass ``w_{j+1} ≤ √(w_j² + 2 a Δ_j)`` from rest and a backward pass
        ``w_j ≤ √(w_{j+1}² + 2 a Δ_j)`` to rest; each segment's acceleration is
        ``(w_{j+1}² − w_j²) / (2 Δ_j)`` and its duration ``2 Δ_j / (w_j + w_{j+1})``."""
        lo, hi = (s0, s0 + length) if sign > 0 else (s0 - length, s0)
        s, k = curve.kappa_grid(lo, hi)
        if sign < 0:
            s, k = s[::-1], k[::-1]
        d = np.abs(s - s[0])
        kk = np.maximum(np.abs(k[:-1]), np.abs(k[1:]))
        with np.errstate(divide="ignore"):
            cap_seg = np.minimum(v, np.sqrt(a_lat / kk))
        cap = np.minimum(np.concatenate([[v], cap_seg]), np.concatenate([cap_seg, [v]]))
        dd = np.diff(d)
        # the passes on E = w²: E_{j+1} = min(C_{j+1}, E_j + 2 a Δ_j) from E_0 = 0 is
        # E_j = D_j + min_{k ≤ j} (C_k − D_k) with D_j = Σ 2 a Δ (and backwards alike)
        c2 = np.minimum(cap, v) ** 2
        c2[0] = c2[-1] = 0.0
        D = np.concatenate([[0.0], np.cumsum(2 * a * dd)])
        e = D + np.minimum.accumulate(c2 - D)
        B = D[-1] - D                                   # Σ 2 a Δ from node j to the end
        e = np.minimum(e, (B + np.minimum.accumulate((e - B)[::-1])[::-1]))
        w = np.sqrt(np.maximum(e, 0.0))
        acc = (w[1:] ** 2 - w[:-1] ** 2) / (2 * dd)
        dt = 2 * dd / (w[:-1] + w[1:])
        return cls(np.concatenate([[0.0], np.cumsum(dt)]), d, w, acc, t0, sign, s0)

    def __call__(self, t):
        import jax.numpy as jnp

        ts, d, w, acc = (jnp.asarray(q) for q in (self.ts, self.d, self.w, self.acc))
        tau_all = t - self.t0
        j = jnp.clip(rows_at_or_before(ts, tau_all) - 1, 0, acc.shape[0] - 1)
        tau = jnp.clip(tau_all, 0.0, ts[-1]) - ts[j]
        sig = d[j] + w[j] * tau + 0.5 * acc[j] * tau**2
        inside = (tau_all >= 0.0) & (tau_all <= ts[-1])
        sd = jnp.where(inside, w[j] + acc[j] * tau, 0.0 * tau)
        sdd = jnp.where(inside, acc[j] + 0.0 * tau, 0.0 * tau)
        return self.s0 + self.sign * sig, self.sign * sd, self.sign * sdd

    def direction(self) -> float:
        return float(np.sign(float(self.sign)))


class TableLaw(TimeLaw):
    """A time law from samples: ``s(t)`` the cubic Hermite interpolant of ``(ts_k, s_k)`` with
    slopes ``v_k`` (:meth:`from_samples`: the monotone PCHIP slopes of a logged trajectory),
    ``ṡ`` and ``s̈`` its exact first and second derivatives (so a reference on it satisfies
    ẋ_r = v_r cos θ_r to round-off); before ``ts[0]`` and after ``ts[-1]`` it holds the first
    and last ``s`` with ``ṡ = s̈ = 0``."""

    ts: ArrayLike
    s: ArrayLike
    v: ArrayLike

    @classmethod
    def from_samples(cls, ts, s) -> TableLaw:
        """From times ``ts`` (k ≥ 2,) strictly increasing [s] and arc lengths ``s`` (k,) [m]:
        PCHIP slopes (monotone where ``s`` is: a trajectory never runs back between samples
        that do not, and stands where the samples stand)."""
        from scipy.interpolate import PchipInterpolator

        ts, s = np.asarray(ts, float), np.asarray(s, float)
        return cls(ts, s, PchipInterpolator(ts, s)(ts, 1))

    def __call__(self, t):
        import jax.numpy as jnp

        ts, sk, vk = (jnp.asarray(q) for q in (self.ts, self.s, self.v))
        n = ts.shape[0]
        i = jnp.clip(rows_at_or_before(ts, t) - 1, 0, n - 2)
        h = ts[i + 1] - ts[i]
        tc = jnp.clip(t, ts[0], ts[-1])
        q = (tc - ts[i]) / h
        s0, s1, m0, m1 = sk[i], sk[i + 1], vk[i] * h, vk[i + 1] * h
        # Hermite basis in q ∈ [0, 1]
        s = (s0 + q * (m0 + q * (3.0 * (s1 - s0) - 2.0 * m0 - m1
                                 + q * (2.0 * (s0 - s1) + m0 + m1))))
        ds = (m0 + q * (2.0 * (3.0 * (s1 - s0) - 2.0 * m0 - m1)
                        + 3.0 * q * (2.0 * (s0 - s1) + m0 + m1))) / h
        dds = (2.0 * (3.0 * (s1 - s0) - 2.0 * m0 - m1)
               + 6.0 * q * (2.0 * (s0 - s1) + m0 + m1)) / h**2
        inside = (t >= ts[0]) & (t <= ts[-1])
        return s, jnp.where(inside, ds, 0.0 * ds), jnp.where(inside, dds, 0.0 * dds)

    def start(self) -> float:
        return float(np.asarray(self.ts)[0])

    def direction(self) -> float:
        s = np.asarray(self.s)
        return float(np.sign(s[-1] - s[0]))


class Reference(eqx.Module):
    """A curve, a time law and a gear: :meth:`__call__` gives the :class:`RefSample` at ``t``::

        s = clamp(s_law(t), 0, L),   ṡ = ṡ_law(t) (0 once clamped),   (x, y, τ, κ_τ) = curve(s)
        θ_r = τ + (1 − gear) π/2,   v_r = gear ṡ,   κ_r = gear κ_τ,   ω_r = v_r κ_r,
        a_r = gear s̈

    ``gear`` +1 (forward) or −1: the vehicle faces backwards along the curve's tangent (it
    reverses along the points in the order given). A finite curve (length ``L``) stops the
    reference at its ends. ``spin``: optional ``(θ_a, θ_b, length)`` — the reference heading
    is then ``θ_a + (θ_b − θ_a) clip(s / length, 0, 1)`` instead of the tangent (an
    omnidirectional robot turning while it moves along a line), with
    ``ω_r = ṡ (θ_b − θ_a) / length`` while ``0 < s < length``."""

    curve: Curve
    law: TimeLaw
    spin: tuple | None = None
    gear: ArrayLike = 1.0

    def _sample(self, s, ds, sdd):
        import jax.numpy as jnp

        s, inside = self.curve.clamp(s)
        ds = jnp.where(inside, ds, 0.0 * ds)
        sdd = jnp.where(inside, sdd, 0.0 * sdd)
        x, y, tau, k = self.curve.at(s)
        g = self.gear
        v, kap = g * ds, g * k
        if self.spin is None:
            head, w = tau + (1.0 - g) * (jnp.pi / 2), v * kap
        else:
            a, b, length = self.spin
            on = (s > 0) & (s < length)
            head = a + (b - a) * jnp.clip(s / length, 0.0, 1.0)
            w = jnp.where(on, ds * (b - a) / length, 0.0 * ds)
        return RefSample(x, y, head, v, w, kap, g * sdd, s, self, tau, ds, g + 0.0 * s)

    def __call__(self, t) -> RefSample:
        s, ds, sdd = self.law(t)
        return self._sample(s, ds, sdd)

    def at_s(self, s, ds=0.0) -> RefSample:
        """The reference at arc length ``s`` [m] with arc-length rate ``ds`` [m/s] (gear
        applied, ``a = 0``), for path following."""
        return self._sample(s, ds + 0.0 * s, 0.0 * s)

    @with_float64
    def goal(self):
        """Host-side ``(x, y, θ, s_goal)`` of the end a finite reference travels to: ``s = L``
        when it travels forward along ``s``, ``0`` backwards (where it stands when its speed
        is 0); ``None`` for an unbounded curve (line, circle)."""
        length = self.curve.length()
        if not math.isfinite(length):
            return None
        d = self.law.direction()
        if d > 0:
            sg = length
        elif d < 0:
            sg = 0.0
        else:
            sg = float(np.clip(float(self.law(self.law.start())[0]), 0.0, length))
        host = getattr(self.curve, "pose_host", None)
        if host is not None:          # numpy: an op-by-op jax evaluation of the Newton steps
            x, y, tau = host(sg)      # took ~2 s, a compiled one ~0.4 s
            if self.spin is None:
                th = tau + (1.0 - float(self.gear)) * math.pi / 2
            else:
                a, b, ln = (float(q) for q in self.spin)
                th = a + (b - a) * float(np.clip(sg / ln, 0.0, 1.0))
            return x, y, th, float(sg)
        import jax

        r = jax.jit(lambda ref, s: ref.at_s(s))(self, sg)
        return float(r.x), float(r.y), float(r.theta), float(sg)

    def max_curvature(self) -> float:
        """Host-side ``max |κ|`` over the curve [1/m] (finite for every curve here)."""
        return self.curve.max_curvature()


class ReferenceWarning(UserWarning):
    """A reference the plant cannot follow everywhere (its curvature, turn rate or speed
    beyond the plant's limits): reported before the run (:func:`curvature_report`)."""


@with_float64
def curvature_report(ref: Reference, t_span, kappa=None, omega=None, speed=None,
                     n: int = 4001) -> list[str]:
    """Host-side check of a reference against what a plant can do, before a run: a list of
    one-line messages (empty: nothing found). ``t_span`` (t0, t1) [s] the run; each limit an
    optional ``(lo, hi, words)`` — ``kappa`` the body curvatures ``κ_r = gear κ_τ`` [1/m] the
    plant can turn at (a car's ``tan β / d``), ``omega`` the turn rates [rad/s] and ``speed``
    the body speeds [m/s] it may be driven at, ``words`` saying where the limit comes from.

    The time law is sampled at ``n`` times over ``t_span`` (its arc length clamped to a
    finite curve, its speed 0 there, as the reference does); the curvature is checked on the
    curve's fine grid (:meth:`Curve.kappa_grid`) over the arc length the run travels, the turn
    rate ``ω_r = ṡ κ_τ(s)`` and the speed ``v_r = gear ṡ`` at the samples (a spinning
    reference's turn rate is its spin's and is not checked)."""
    import jax
    import jax.numpy as jnp

    from .._float64 import float64

    ts = np.linspace(float(t_span[0]), float(t_span[1]), n)
    with float64():
        s, ds, _ = (np.asarray(q, float) for q in jax.vmap(ref.law)(jnp.asarray(ts)))
    length = ref.curve.length()
    if math.isfinite(length):
        ds = np.where((s < 0) | (s > length), 0.0, ds)
        s = np.clip(s, 0.0, length)
    gear = float(ref.gear)
    out = []

    def beyond(vals, lim):
        lo, hi = lim[0], lim[1]
        bad = (vals < lo * (1 + 1e-9) - 1e-12) | (vals > hi * (1 + 1e-9) + 1e-12)
        return int(np.argmax(np.abs(np.where(bad, vals, 0.0)))) if bad.any() else None

    if kappa is not None and s.max() >= s.min():
        sg, kg = ref.curve.kappa_grid(float(s.min()), float(s.max())) if s.max() > s.min() \
            else (s[:1], ref.curve.kappa_host(s[:1]))
        kb = gear * np.asarray(kg)
        j = beyond(kb, kappa)
        if j is not None:
            out.append(f"the reference's curvature reaches {kb[j]:.4g} 1/m (turn radius "
                       f"{1 / abs(kb[j]):.4g} m) at s = {sg[j]:.4g} m; {kappa[2]} turns "
                       f"within [{kappa[0]:.4g}, {kappa[1]:.4g}] 1/m: the robot cannot follow "
                       "it there")
    if omega is not None and ref.spin is None:
        w = ds * np.asarray(ref.curve.kappa_host(s))
        j = beyond(w, omega)
        if j is not None:
            out.append(f"the reference turns at {w[j]:.4g} rad/s (v_r κ_r) at t = {ts[j]:.4g} s;"
                       f" {omega[2]} within [{omega[0]:.4g}, {omega[1]:.4g}] rad/s: the robot "
                       "cannot follow it there")
    if speed is not None:
        v = gear * ds
        j = beyond(v, speed)
        if j is not None:
            out.append(f"the reference's speed is {v[j]:.4g} m/s at t = {ts[j]:.4g} s; "
                       f"{speed[2]} within [{speed[0]:.4g}, {speed[1]:.4g}] m/s: the robot "
                       "falls behind it there")
    return out


def track_errors(x, y, theta, ref: RefSample):
    """Tracking errors of a pose in the reference's frame: along-track ``e_along = cos θ_r
    (x − x_r) + sin θ_r (y − y_r)``, cross-track ``e_cross = −sin θ_r (x − x_r) + cos θ_r
    (y − y_r)`` (positive: left of the reference) [m], heading ``e_heading = wrap(θ − θ_r)``
    [rad] in (−π, π]."""
    import jax.numpy as jnp

    dx, dy = x - ref.x, y - ref.y
    c, s = jnp.cos(ref.theta), jnp.sin(ref.theta)
    eh = jnp.pi - jnp.mod(jnp.pi - (theta - ref.theta), 2 * jnp.pi)
    return c * dx + s * dy, -s * dx + c * dy, eh


def reference_from_log(t, x, y, where: str = "reference") -> Reference:
    """A reference trajectory from timed positions (a CSV log, :mod:`wmrsim.inputs.logs`):
    ``t`` (n,) [s] strictly increasing, ``x``, ``y`` (n,) [m]. The curve is the smooth curve
    through the distinct consecutive points (:class:`SampledCurve`), the time law the curve's
    arc length at each logged point in time (:meth:`TableLaw.from_samples`), so the reference
    passes through every logged point at its time; a robot standing still holds ``s``."""
    t, x, y = (np.asarray(a, float) for a in (t, x, y))
    d = np.hypot(np.diff(x), np.diff(y))
    keep = np.concatenate([[True], d > 1e-12])
    curve = SampledCurve.from_points(np.column_stack([x[keep], y[keep]]), where)
    knot = np.cumsum(keep) - 1                       # each row's point on the curve
    s = np.asarray(curve.S)[knot]
    if t.size < 2:
        return Reference(curve, ConstantSpeed(0.0, float(s[0]), float(t[0]) if t.size else 0.0))
    return Reference(curve, TableLaw.from_samples(t, s))
