"""References for closed-loop control: a curve in the plane and a time law along it.

A reference is a geometric curve parametrised by arc length ``s`` [m] — its pose
``(x_r(s), y_r(s), θ_r(s))`` and curvature ``κ(s)`` [1/m] — and a time law ``s(t)`` with speed
``ṡ(t)`` [m/s] and acceleration ``s̈(t)``. At time ``t`` the controller sees a
:class:`RefSample`::

    x_r, y_r, θ_r = curve(s(t)),   v_r = ṡ(t),   ω_r = v_r κ(s(t)),   a_r = s̈(t)

A negative speed runs the curve backwards with the heading still the curve's tangent: a
vehicle reversing along it (the trailer chain's case). Curves:

* :class:`Line` from ``start`` with heading ``heading``: ``(x0 + s cos φ, y0 + s sin φ, φ)``,
  ``κ = 0`` (defined for every ``s``);
* :class:`Circle` of centre ``c``, radius ``R``, start angle ``α0`` and direction ``d = ±1``
  (counter-clockwise ``+1``): ``α = α0 + d s / R``, ``(c + R (cos α, sin α), α + d π/2)``,
  ``κ = d / R`` (every ``s``);
* :class:`SampledCurve`: any pose path (:mod:`wmrsim.inputs.paths`) resampled by arc length,
  interpolated linearly between samples, its heading the tangent and its curvature the
  central difference of the heading; ``s`` is clamped to the path's length.

Time laws: :class:`ConstantSpeed` ``s = s0 + v t``, :class:`Trapezoid` (accelerate at ``a``
to ``v``, cruise, decelerate to stop at ``length``) and :class:`TableLaw` (a logged
trajectory, :func:`reference_from_log`). Every class is a frozen equinox module
(a pytree): reference numbers are parameters (a sweep or ``jax.grad`` can vary them) and the
closed loop compiles once per curve kind.

Closest-point projection (:meth:`Curve.project`), used by path-following controllers (pure
pursuit, Stanley): closed form for lines and circles, nearest sample plus the foot on its
segment for sampled curves.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..errors import InputError
from ..inputs._search import interp_many

__all__ = ["RefSample", "Curve", "Line", "Circle", "SampledCurve", "TimeLaw", "ConstantSpeed",
           "Trapezoid", "TableLaw", "Reference", "track_errors", "reference_from_log"]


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
    """A sampled curve: ``s`` (n,) arc lengths from 0, ``xy`` (n, 2) points [m], ``theta`` (n,)
    unwrapped tangent headings [rad], ``kappa`` (n,) curvatures [1/m]; linear interpolation,
    ``s`` clamped to ``[0, s[-1]]``."""

    s: ArrayLike
    xy: ArrayLike
    theta: ArrayLike
    kappa: ArrayLike

    @classmethod
    def from_points(cls, xy, where: str = "reference") -> SampledCurve:
        """From (n, 2) points [m] (n ≥ 3, consecutive points distinct): arc length by chords,
        heading the central-difference tangent, curvature ``dθ/ds``."""
        p = np.asarray(xy, float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3 or not np.isfinite(p).all():
            raise InputError(f"expected at least 3 finite (x, y) points, got shape {p.shape}",
                             where)
        d = np.hypot(*np.diff(p, axis=0).T)
        if np.any(d <= 0):
            i = int(np.flatnonzero(d <= 0)[0])
            raise InputError(f"points {i} and {i + 1} coincide; a reference needs distinct "
                             "consecutive points", where)
        s = np.concatenate([[0.0], np.cumsum(d)])
        g = np.gradient(p, s, axis=0)
        th = np.unwrap(np.arctan2(g[:, 1], g[:, 0]))
        k = np.gradient(th, s)
        return cls(s, p, th, k)

    def length(self) -> float:
        return float(np.asarray(self.s)[-1])

    def max_curvature(self) -> float:
        return float(np.max(np.abs(np.asarray(self.kappa))))

    def at(self, s):
        import jax.numpy as jnp

        sc = jnp.clip(s, self.s[0], self.s[-1])
        # jnp.interp of each column bit for bit, with one search for the row of sc
        return interp_many(sc, self.s, (self.xy[:, 0], self.xy[:, 1], self.theta, self.kappa))

    def clamp(self, s):
        import jax.numpy as jnp

        return jnp.clip(s, 0.0, self.s[-1]), (s >= 0.0) & (s <= self.s[-1])

    def project(self, x, y, near=None, window=None):
        import jax.numpy as jnp

        d2 = (self.xy[:, 0] - x) ** 2 + (self.xy[:, 1] - y) ** 2
        if window is not None and near is not None:
            d2 = jnp.where(jnp.abs(self.s - near) <= window, d2, jnp.inf)
        i = jnp.clip(jnp.argmin(d2), 0, self.s.shape[0] - 2)
        p0, p1 = self.xy[i], self.xy[i + 1]
        seg = p1 - p0
        lam = jnp.clip(((x - p0[0]) * seg[0] + (y - p0[1]) * seg[1]) / jnp.sum(seg * seg),
                       -1.0, 1.0)
        j = jnp.maximum(i - 1, 0)  # the foot may lie on the segment before
        q0 = self.xy[j]
        seg0 = p0 - q0
        lam0 = jnp.clip(((x - q0[0]) * seg0[0] + (y - q0[1]) * seg0[1])
                        / jnp.maximum(jnp.sum(seg0 * seg0), 1e-300), 0.0, 1.0)
        s_a = self.s[i] + jnp.clip(lam, 0.0, 1.0) * (self.s[i + 1] - self.s[i])
        s_b = self.s[j] + lam0 * (self.s[i] - self.s[j])
        fa = jnp.hypot(p0[0] + jnp.clip(lam, 0, 1) * seg[0] - x,
                       p0[1] + jnp.clip(lam, 0, 1) * seg[1] - y)
        fb = jnp.hypot(q0[0] + lam0 * seg0[0] - x, q0[1] + lam0 * seg0[1] - y)
        return _in_window(jnp.where(fa <= fb, s_a, s_b), near, window)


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
    ``length < v²/a``); ``s = length`` afterwards. ``sign`` −1 runs it backwards."""

    v: ArrayLike = 0.5
    a: ArrayLike = 0.5
    length: ArrayLike = 1.0
    t0: ArrayLike = 0.0
    sign: ArrayLike = 1.0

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
        return self.sign * s, self.sign * v, self.sign * a

    def direction(self) -> float:
        return float(np.sign(float(self.sign)))


class TableLaw(TimeLaw):
    """A time law from samples: ``s = interp(t; ts, s_k)``, ``ṡ = interp(t; ts, v_k)`` with
    ``v_k`` the central differences of ``s_k`` (a logged trajectory), ``s̈ = 0``; the first
    and last values hold outside ``ts``."""

    ts: ArrayLike
    s: ArrayLike
    v: ArrayLike

    def __call__(self, t):
        s, v = interp_many(t, self.ts, (self.s, self.v))   # jnp.interp's bits, one search
        return s, v, 0.0 * t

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
        r = self.at_s(sg)
        return float(r.x), float(r.y), float(r.theta), float(sg)

    def max_curvature(self) -> float:
        """Host-side ``max |κ|`` over the curve [1/m] (finite for every curve here)."""
        return self.curve.max_curvature()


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
    ``t`` (n,) [s] strictly increasing, ``x``, ``y`` (n,) [m]. The curve is the polyline of
    the distinct consecutive points (:class:`SampledCurve`, heading its tangent), the time law
    the arc length at each time (:class:`TableLaw`); a robot standing still holds ``s``."""
    t, x, y = (np.asarray(a, float) for a in (t, x, y))
    d = np.hypot(np.diff(x), np.diff(y))
    s = np.concatenate([[0.0], np.cumsum(d)])
    keep = np.concatenate([[True], d > 1e-12])
    curve = SampledCurve.from_points(np.column_stack([x[keep], y[keep]]), where)
    v = np.gradient(s, t) if t.size > 1 else np.zeros_like(s)
    return Reference(curve, TableLaw(t, s, v))
