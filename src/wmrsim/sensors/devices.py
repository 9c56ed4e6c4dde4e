"""The simulated sensors: a gyro, an accelerometer, GNSS (or any external position fix) and
range–bearing to landmarks.

Each is a frozen description (rates, noise, seed, mount) with two methods: ``sample_times(t0,
t1)`` — the instants whose motion it measures, at its own rate from ``t0`` — and
``measure(motion) -> Stream``, given the :class:`~wmrsim.sensors.motion.Motion` of its mount
at those instants. A sensor draws its noise from its own ``seed`` (``numpy``'s
``default_rng``): the same seed, the same stream, whatever the other sensors do.
Conventions: the robot's body frame has x forward, y to the left, z up; angles in rad,
bearings measured from the body's x axis, counter-clockwise, in (−π, π].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .motion import Motion
from .noise import imu_noise
from .stream import Stream

__all__ = ["Gyro", "Accelerometer", "Gnss", "RangeBearing", "STANDARD_GRAVITY"]

#: Standard gravity [m/s²]: what a resting accelerometer's z axis reads.
STANDARD_GRAVITY = 9.80665


def _positive(value, key, what="a positive number"):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InputError(f"expected {what}, got {value!r}", key)


def _nonneg(value, key):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise InputError(f"expected a number ≥ 0, got {value!r}", key)


def _grid(rate_hz: float, t0: float, t1: float) -> np.ndarray:
    """``t0 + k / rate_hz`` for k = 0, 1, … up to ``t1`` (within a rounding of it)."""
    n = int(math.floor((t1 - t0) * rate_hz * (1 + 1e-12))) + 1
    return t0 + np.arange(n) / rate_hz


@dataclass(frozen=True)
class _Inertial:
    rate_hz: float
    noise_density: float = 0.0
    bias_walk: float = 0.0
    seed: int = 0
    name: str = ""

    def _check(self, where: str):
        _positive(self.rate_hz, f"{where}.rate_hz")
        _nonneg(self.noise_density, f"{where}.noise_density")
        _nonneg(self.bias_walk, f"{where}.bias_walk")

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The instants measured [s]: ``t0 + k / rate_hz`` up to ``t1``."""
        return _grid(self.rate_hz, t0, t1)


@dataclass(frozen=True)
class Gyro(_Inertial):
    """A z-axis rate gyro: ``ω + b + n`` [rad/s] (:mod:`wmrsim.sensors.noise`), at
    ``rate_hz`` [Hz] with white noise density ``noise_density`` [rad/s/√Hz], bias random walk
    ``bias_walk`` [rad/s²/√Hz] and initial bias ``bias`` [rad/s]."""

    bias: float = 0.0

    def __post_init__(self):
        self._check(self.name or "gyro")

    def measure(self, motion: Motion) -> Stream:
        """The gyro's stream at ``motion.t`` (module docstring)."""
        rng = np.random.default_rng(self.seed)
        k = motion.t.size
        n, b = imu_noise(rng, k, 1.0 / self.rate_hz, self.noise_density, self.bias_walk,
                         self.bias)
        truth = motion.omega[:, None]
        return Stream(self.name or "gyro", "gyro", motion.t, truth + (b + n)[:, None],
                      ("omega_z",), ("rad/s",), truth,
                      {"bias_end": float(b[-1]) if k else self.bias})


@dataclass(frozen=True)
class Accelerometer(_Inertial):
    """A three-axis accelerometer: the specific force of its mount in the body frame,
    ``(a_fwd, a_lat, g) + b + n`` [m/s²] (planar motion: gravity ``g`` on z only), each axis
    with its own white noise and bias random walk of the given densities [m/s²/√Hz,
    m/s³/√Hz] and the initial biases ``bias`` (3,) [m/s²]."""

    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self):
        self._check(self.name or "accelerometer")
        if len(tuple(self.bias)) != 3:
            raise InputError(f"expected three biases (x, y, z), got {self.bias!r}",
                             f"{self.name or 'accelerometer'}.bias")

    def measure(self, motion: Motion) -> Stream:
        """The accelerometer's stream at ``motion.t`` (class docstring)."""
        rng = np.random.default_rng(self.seed)
        k = motion.t.size
        truth = np.column_stack([motion.a_fwd, motion.a_lat, np.full(k, self.gravity)])
        noisy = truth.copy()
        ends = []
        for j in range(3):
            n, b = imu_noise(rng, k, 1.0 / self.rate_hz, self.noise_density, self.bias_walk,
                             float(self.bias[j]))
            noisy[:, j] += n + b
            ends.append(float(b[-1]) if k else float(self.bias[j]))
        return Stream(self.name or "accelerometer", "accelerometer", motion.t, noisy,
                      ("a_x", "a_y", "a_z"), ("m/s²",) * 3, truth, {"bias_end": ends})


@dataclass(frozen=True)
class Gnss:
    """A position fix (GNSS, motion capture, any external positioning) of its antenna
    ``mount`` [m, body frame]: ``(x, y) + 𝒩(0, sigma² I)`` [m] at ``rate_hz`` [Hz], stamped
    ``latency`` [s] after the instant measured; each fix is lost with probability
    ``dropout`` (independently), and lost fixes are not in the stream (``info["dropped"]``
    counts them)."""

    rate_hz: float
    sigma: float
    latency: float = 0.0
    dropout: float = 0.0
    mount: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    name: str = ""

    def __post_init__(self):
        where = self.name or "gnss"
        _positive(self.rate_hz, f"{where}.rate_hz")
        _nonneg(self.sigma, f"{where}.sigma")
        _nonneg(self.latency, f"{where}.latency")
        if not (isinstance(self.dropout, (int, float)) and 0 <= self.dropout < 1):
            raise InputError(f"expected a probability in [0, 1), got {self.dropout!r}",
                             f"{where}.dropout")

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The instants measured: ``t0 + k / rate_hz``, whose stamp (``+ latency``) is at or
        before ``t1``."""
        return _grid(self.rate_hz, t0, t1 - self.latency) if t1 - self.latency >= t0 \
            else np.zeros(0)

    def measure(self, motion: Motion) -> Stream:
        """The fixes of ``motion`` (its mount's motion at :meth:`sample_times`)."""
        rng = np.random.default_rng(self.seed)
        k = motion.t.size
        truth = np.column_stack([motion.x, motion.y])
        noisy = truth + rng.standard_normal((k, 2)) * self.sigma
        kept = rng.random(k) >= self.dropout
        return Stream(self.name or "gnss", "gnss", motion.t[kept] + self.latency,
                      noisy[kept], ("x", "y"), ("m", "m"), truth[kept],
                      {"dropped": int(k - kept.sum()), "latency": self.latency,
                       "sigma": self.sigma})


@dataclass(frozen=True)
class RangeBearing:
    """Range and bearing from the sensor at ``mount`` [m, body frame] to the point landmarks
    ``landmarks`` (L, 2) [m, world frame] at ``rate_hz`` [Hz]: every landmark within
    ``max_range`` [m] and within ``fov`` [rad] (the full opening angle, centred on the body's
    x axis; ``2π`` sees all round) gives one row ``(landmark, range + 𝒩(0, sigma_range²),
    bearing + 𝒩(0, sigma_bearing²))``, the bearing wrapped to (−π, π]. A stream row per
    landmark seen: rows of the same instant share its stamp."""

    rate_hz: float
    landmarks: tuple
    sigma_range: float = 0.0
    sigma_bearing: float = 0.0
    max_range: float = math.inf
    fov: float = 2 * math.pi
    mount: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    name: str = ""

    def __post_init__(self):
        where = self.name or "range_bearing"
        _positive(self.rate_hz, f"{where}.rate_hz")
        _nonneg(self.sigma_range, f"{where}.sigma_range")
        _nonneg(self.sigma_bearing, f"{where}.sigma_bearing")
        if not (isinstance(self.max_range, (int, float)) and self.max_range > 0):
            raise InputError(f"expected a positive range [m] (or inf), got {self.max_range!r}",
                             f"{where}.max_range")
        if not (isinstance(self.fov, (int, float)) and 0 < self.fov <= 2 * math.pi):
            raise InputError(f"expected an opening angle in (0, 2π] rad, got {self.fov!r}",
                             f"{where}.fov")
        lm = np.asarray(self.landmarks, float)
        if lm.ndim != 2 or lm.shape[1] != 2 or lm.shape[0] < 1 or not np.all(np.isfinite(lm)):
            raise InputError("expected a list of [x, y] points (finite numbers, at least one)",
                             f"{where}.landmarks")

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The instants measured [s]: ``t0 + k / rate_hz`` up to ``t1``."""
        return _grid(self.rate_hz, t0, t1)

    def measure(self, motion: Motion) -> Stream:
        """The rows seen from ``motion`` (its mount's motion at :meth:`sample_times`)."""
        rng = np.random.default_rng(self.seed)
        lm = np.asarray(self.landmarks, float)
        dx = lm[None, :, 0] - motion.x[:, None]
        dy = lm[None, :, 1] - motion.y[:, None]
        rng_true = np.hypot(dx, dy)
        bearing = _wrap(np.arctan2(dy, dx) - motion.theta[:, None])
        seen = (rng_true <= self.max_range) & (np.abs(bearing) <= self.fov / 2 + 1e-15)
        ti, li = np.nonzero(seen)                    # instant-major: stamps stay sorted
        r, b = rng_true[ti, li], bearing[ti, li]
        noise = rng.standard_normal((ti.size, 2))
        truth = np.column_stack([li.astype(float), r, b])
        noisy = np.column_stack([li.astype(float), r + self.sigma_range * noise[:, 0],
                                 _wrap(b + self.sigma_bearing * noise[:, 1])])
        return Stream(self.name or "range_bearing", "range_bearing", motion.t[ti], noisy,
                      ("landmark", "range", "bearing"), ("1", "m", "rad"), truth,
                      {"instants": int(motion.t.size), "rows": int(ti.size)})


def _wrap(a):
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)
