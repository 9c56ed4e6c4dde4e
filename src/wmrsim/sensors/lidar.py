"""A planar (2D) lidar against a map of polygons, and its ray caster.

The map is a set of line segments ``(x1, y1, x2, y2)`` [m, world frame] (:func:`segments_of`
makes them from polygons). A beam leaves the sensor's origin ``o = (x, y) + R(θ) r`` (the
mount ``r`` on the pose body) in the direction ``d = (cos(θ + a), sin(θ + a))``, ``a`` its
angle from the body's x axis (counter-clockwise). It meets the segment ``A + s e``
(``e = B − A``, 0 ≤ s ≤ 1) at the distance

    t = ((A − o) × e) / (d × e),   s = ((A − o) × d) / (d × e)      (u × v = u_x v_y − u_y v_x)

when ``d × e ≠ 0`` (a beam parallel to a segment never meets it: a wall seen edge-on is
not a return), ``t ≥ 0`` and ``0 ≤ s ≤ 1`` (a vertex belongs to both its segments: ``s`` is
accepted within 1e-12 of its ends, so a beam through a corner is a hit whatever the
rounding). The range is the least such ``t``, or ``max_range`` where no segment is met
within it. :func:`ray_cast` computes it for all beams and segments at once, a dense
``(B, S)`` array (no Python loop), so it can be ``jax.jit``-compiled and ``jax.vmap``-ed over
poses (a particle filter: ``vmap(ray_cast, (0, None, None, None, None))``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._float64 import with_float64
from ..errors import InputError
from .motion import Motion
from .stream import Stream

__all__ = ["Lidar", "ray_cast", "segments_of", "beam_angles"]

#: How far beyond a segment's ends a crossing still counts (in units of its length).
END_TOLERANCE = 1e-12


def ray_cast(pose, mount, angles, segments, max_range):
    """Ranges [m] of the beams ``angles`` (B,) [rad, from the body's x axis] of a sensor at
    ``mount`` (2,) [m, body frame] on a body at ``pose`` (3,) ``(x, y, θ)`` [m, m, rad]
    against ``segments`` (S, 4) ``(x1, y1, x2, y2)`` [m, world frame]: (B,), each the
    distance to the nearest segment the beam meets (module docstring), ``max_range`` [m]
    where it meets none within that. Pure ``jax.numpy``, in the dtype of its arguments
    (float64 under :func:`wmrsim._float64.with_float64`); traceable, ``jit``/``vmap``-able."""
    import jax.numpy as jnp

    pose = jnp.asarray(pose)
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    ox = pose[0] + c * mount[0] - s * mount[1]
    oy = pose[1] + s * mount[0] + c * mount[1]
    a = pose[2] + jnp.asarray(angles)
    dx, dy = jnp.cos(a)[:, None], jnp.sin(a)[:, None]             # (B, 1)
    seg = jnp.asarray(segments)
    ax, ay = seg[None, :, 0] - ox, seg[None, :, 1] - oy            # A − o, (1, S)
    ex, ey = seg[None, :, 2] - seg[None, :, 0], seg[None, :, 3] - seg[None, :, 1]
    den = dx * ey - dy * ex                                        # d × e, (B, S)
    # t = tn / |den|, s = sn / |den| with the signs moved into the numerators: the tests on
    # t and s need no division, and only the hits' t one (15 % less time than two)
    sign = jnp.where(den < 0, -1.0, 1.0)
    mag = den * sign
    tn = (ax * ey - ay * ex) * sign
    sn = (ax * dy - ay * dx) * sign
    tol = END_TOLERANCE * mag
    hit = (mag > 1e-300) & (tn >= 0) & (sn >= -tol) & (sn <= mag + tol)
    dist = jnp.where(hit, tn / jnp.where(hit, mag, 1.0), jnp.inf)
    return jnp.minimum(jnp.min(dist, axis=1), max_range)


def segments_of(polygons) -> np.ndarray:
    """The map's segments (S, 4) ``(x1, y1, x2, y2)`` [m] of ``polygons``: a list of vertex
    lists ``[[x, y], ...]``; one of three or more vertices is closed (its last vertex joins
    its first), one of two is a single wall. :class:`InputError` (key ``polygons``) for
    anything else (fewer than two vertices, a vertex that is not two finite numbers, a
    segment of zero length)."""
    if isinstance(polygons, (str, bytes)) or not hasattr(polygons, "__len__") \
            or len(polygons) == 0:
        raise InputError(f"expected a list of polygons (each a list of [x, y] vertices), got "
                         f"{polygons!r:.80}", "polygons")
    rows = []
    for i, poly in enumerate(polygons):
        try:
            v = np.asarray(poly, dtype=float)
        except (TypeError, ValueError):
            v = np.zeros((0, 0))
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2 or not np.all(np.isfinite(v)):
            raise InputError(f"expected at least two [x, y] vertices (finite numbers), got "
                             f"{poly!r:.80}", f"polygons[{i}]")
        ends = np.roll(v, -1, axis=0) if v.shape[0] >= 3 else v[1:]
        starts = v if v.shape[0] >= 3 else v[:1]
        seg = np.column_stack([starts, ends])
        if np.any(np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) == 0):
            raise InputError("two consecutive vertices are the same point (a segment of zero "
                             "length)", f"polygons[{i}]")
        rows.append(seg)
    return np.concatenate(rows)


def beam_angles(beams: int, fov: float) -> np.ndarray:
    """The beams' angles (beams,) [rad] from the body's x axis: evenly from ``−fov/2`` to
    ``+fov/2`` (both ends; a full turn ``fov = 2π`` leaves out the end that repeats the
    start), as a ``LaserScan``'s ``angle_min + k·angle_increment``."""
    if beams == 1:
        return np.zeros(1)
    full = fov >= 2 * math.pi - 1e-12
    return np.linspace(-fov / 2, fov / 2, beams, endpoint=not full)


@dataclass(frozen=True)
class Lidar:
    """A planar lidar at ``mount`` [m, body frame] scanning ``beams`` beams over ``fov`` [rad]
    (the full opening, centred on the body's x axis: :func:`beam_angles`) at ``rate_hz``
    [Hz] against the map ``polygons`` (:func:`segments_of`): each beam's range
    (:func:`ray_cast`) ``+ 𝒩(0, sigma²)`` [m], clipped to ``[0, max_range]``; a beam that
    meets nothing within ``max_range`` reads ``max_range`` exactly (no noise: "no return").
    Each scan is taken at one instant (no motion during a sweep). Its stream has one column
    per beam, ``r_0 … r_{B−1}`` [m]."""

    rate_hz: float
    beams: int
    fov: float
    max_range: float
    polygons: tuple
    sigma: float = 0.0
    mount: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    name: str = ""

    def __post_init__(self):
        from .devices import _nonneg, _positive

        where = self.name or "lidar"
        _positive(self.rate_hz, f"{where}.rate_hz")
        b = self.beams
        if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= 100_000:
            raise InputError(f"expected a whole number of beams from 1 to 100000, got {b!r}",
                             f"{where}.beams")
        if not (isinstance(self.fov, (int, float)) and 0 < self.fov <= 2 * math.pi):
            raise InputError(f"expected an opening angle in (0, 2π] rad, got {self.fov!r}",
                             f"{where}.fov")
        _positive(self.max_range, f"{where}.max_range", "a positive, finite range [m]")
        _nonneg(self.sigma, f"{where}.sigma")
        m = tuple(self.mount)
        if len(m) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in m):
            raise InputError(f"expected [r_x, r_y] [m], got {self.mount!r}", f"{where}.mount")
        try:
            segs = segments_of(self.polygons)
        except InputError as e:
            raise InputError(e.detail, f"{where}.{e.where}") from None
        object.__setattr__(self, "mount", (float(m[0]), float(m[1])))
        object.__setattr__(self, "polygons", tuple(tuple(map(tuple, p))
                                                   for p in self.polygons))
        object.__setattr__(self, "_segments", segs)

    @property
    def segments(self) -> np.ndarray:
        """The map's segments (S, 4) [m] (:func:`segments_of`)."""
        return self._segments

    @property
    def angles(self) -> np.ndarray:
        """The beams' angles (beams,) [rad] (:func:`beam_angles`)."""
        return beam_angles(self.beams, self.fov)

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The scan instants [s]: ``t0 + k / rate_hz`` up to ``t1``."""
        from .devices import _grid

        return _grid(self.rate_hz, t0, t1)

    @with_float64
    def true_ranges(self, pose) -> np.ndarray:
        """The noiseless ranges (k, beams) [m] of the body poses ``pose`` (k, 3) (one
        compiled, vmapped :func:`ray_cast`)."""
        import jax
        import jax.numpy as jnp

        pose = np.asarray(pose, float).reshape(-1, 3)
        if pose.shape[0] == 0:
            return np.zeros((0, self.beams))
        f = jax.jit(jax.vmap(ray_cast, (0, None, None, None, None)))
        return np.asarray(f(jnp.asarray(pose), jnp.asarray(self.mount),
                            jnp.asarray(self.angles), jnp.asarray(self.segments),
                            float(self.max_range)))

    def measure(self, motion: Motion) -> Stream:
        """The scans at ``motion.t``, given the motion of its mount (as every sensor: the
        body's pose is that point moved back by ``R(θ) mount``, and :func:`ray_cast` moves it
        forward again)."""
        c, s = np.cos(motion.theta), np.sin(motion.theta)
        rx, ry = self.mount
        pose = np.column_stack([motion.x - (c * rx - s * ry), motion.y - (s * rx + c * ry),
                                motion.theta])
        truth = self.true_ranges(pose)
        rng = np.random.default_rng(self.seed)
        noisy = truth + self.sigma * rng.standard_normal(truth.shape)
        none = truth >= self.max_range
        noisy = np.where(none, self.max_range, np.clip(noisy, 0.0, self.max_range))
        cols = tuple(f"r_{i}" for i in range(self.beams))
        a = self.angles
        info = {"beams": self.beams, "angle_min": float(a[0]),
                "angle_increment": float(a[1] - a[0]) if a.size > 1 else 0.0,
                "max_range": self.max_range, "sigma": self.sigma,
                "no_return": int(none.sum())}
        return Stream(self.name or "lidar", "lidar", motion.t, noisy, cols, ("m",) * self.beams,
                      truth, info)
