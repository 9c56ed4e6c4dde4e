"""What a filter reads: a sensor's measurement function, its noise and its gate.

A :class:`Measurement` models one stream as ``B`` independent blocks of ``d`` components,

    y_{k,b} = h(t_k, x_k)[b] + v,   v ~ 𝒩(0, R),   R = diag(sigma²)   (d × d),

one block per GNSS fix (B = 1, d = 2: x, y), one per landmark for a range–bearing sensor
(B = number of landmarks, d = 2: range, bearing, the landmark known from the stream's
``landmark`` column). A filter updates block by block; a block with no sample at an epoch (NaN)
is skipped. Angle components (``angles``) enter the update through their wrapped innovation
``wrap(y − h(x))`` in (−π, π]. With ``gate`` (a confidence level, e.g. 0.99), a block whose
normalised innovation squared ``νᵀ S⁻¹ ν`` exceeds ``χ²_d⁻¹(gate)`` is rejected (not used) and
counted (:class:`~wmrsim.estimation.result.Innovations`).

The builders read a :mod:`wmrsim.sensors` device and the model: the sensor sees the model's
pose body (:attr:`~wmrsim.models.base.Model.pose_names`) at its ``mount`` (r_x, r_y) [m, body
frame], as :mod:`wmrsim.sensors.motion` simulates it:

* :func:`gnss_measurement`: ``h = (x, y) + R(θ) r`` [m], ``sigma = (σ, σ)``;
* :func:`gyro_measurement`: ``h = θ̇ + b₀`` [rad/s] with ``θ̇`` from ``model.rhs`` and the
  gyro's initial bias ``b₀``, ``sigma = N √rate`` (the white noise density ``N`` of one sample
  at the gyro's rate, :mod:`wmrsim.sensors.noise`); the bias random walk is not modelled;
* :func:`range_bearing_measurement`: per landmark ``ℓ``, with ``p_s = (x, y) + R(θ) r`` and
  ``Δ = ℓ − p_s``: ``h = (|Δ|, atan2(Δ_y, Δ_x) − θ)`` [m, rad], ``sigma = (σ_r, σ_b)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Measurement", "gnss_measurement", "gyro_measurement",
           "range_bearing_measurement", "measurement_for", "wrap"]


def wrap(a):
    """Angles wrapped to (−π, π] (JAX or NumPy arrays alike): ``π − mod(π − a, 2π)``."""
    import jax.numpy as jnp

    return jnp.pi - jnp.mod(jnp.pi - a, 2 * jnp.pi)


@dataclass(frozen=True)
class Measurement:
    """One stream as a filter reads it (module docstring).

    ``name``: the stream it reads; ``h``: pure JAX, ``h(t, x (n,)) -> (blocks, d)``;
    ``sigma`` (d,): the standard deviation of each component [its unit] (R = diag σ²);
    ``columns`` (d,): the stream columns the components are; ``angles``: the indices of the
    angle components; ``gate``: the χ² gate's confidence level in (0, 1), or None for no gate;
    ``blocks``: B, the number of blocks; ``block_column``: the stream column that gives a row's
    block index (e.g. ``"landmark"``), None when B = 1."""

    name: str
    h: Callable
    sigma: np.ndarray
    columns: tuple[str, ...]
    angles: tuple[int, ...] = ()
    gate: float | None = None
    blocks: int = 1
    block_column: str | None = None

    def __post_init__(self):
        where = self.name or "measurement"
        sigma = np.asarray(self.sigma, dtype=float).reshape(-1)
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "columns", tuple(self.columns))
        object.__setattr__(self, "angles", tuple(int(i) for i in self.angles))
        if sigma.size < 1 or not np.all(np.isfinite(sigma)) or np.any(sigma <= 0):
            raise InputError(f"expected a positive, finite standard deviation for each "
                             f"component, got {sigma.tolist()}", f"{where}.sigma")
        if len(self.columns) != sigma.size:
            raise InputError(f"expected {sigma.size} column names (one per component), got "
                             f"{list(self.columns)}", f"{where}.columns")
        if any(not 0 <= i < sigma.size for i in self.angles):
            raise InputError(f"expected component indices in 0..{sigma.size - 1}, got "
                             f"{list(self.angles)}", f"{where}.angles")
        if self.gate is not None and not (isinstance(self.gate, (int, float))
                                          and not isinstance(self.gate, bool)
                                          and 0 < self.gate < 1):
            raise InputError(f"expected a confidence level in (0, 1) (e.g. 0.99) or none, "
                             f"got {self.gate!r}", f"{where}.gate")
        if not (isinstance(self.blocks, int) and self.blocks >= 1):
            raise InputError(f"expected a whole number ≥ 1, got {self.blocks!r}",
                             f"{where}.blocks")
        if self.blocks > 1 and self.block_column is None:
            raise InputError("a measurement of several blocks needs the stream column that "
                             "numbers them", f"{where}.block_column")

    @property
    def dof(self) -> int:
        """d, the number of components of a block (the NIS's degrees of freedom)."""
        return int(self.sigma.size)

    @property
    def threshold(self) -> float | None:
        """The gate's χ² threshold ``χ²_d⁻¹(gate)``, None without a gate."""
        if self.gate is None:
            return None
        from scipy.stats import chi2

        return float(chi2.ppf(self.gate, self.dof))


def _pose(model):
    names = tuple(model.state_names)
    try:
        return tuple(names.index(p) for p in model.pose_names)
    except ValueError:
        raise InputError(f"the model's pose {model.pose_names} is not among its states "
                         f"{names}", "model") from None


def _mount_point(x, idx, mount):
    import jax.numpy as jnp

    px, py, th = x[idx[0]], x[idx[1]], x[idx[2]]
    c, s = jnp.cos(th), jnp.sin(th)
    rx, ry = mount
    return px + c * rx - s * ry, py + s * rx + c * ry, th


def _mount(device) -> tuple[float, float]:
    m = tuple(float(v) for v in getattr(device, "mount", (0.0, 0.0)))
    return m[0], m[1]


def gnss_measurement(device, model, *, gate: float | None = None,
                     name: str | None = None) -> Measurement:
    """The :class:`Measurement` of a :class:`wmrsim.sensors.Gnss` on ``model``: one block
    ``(x, y) + R(θ) r`` [m] (module docstring), σ the device's ``sigma`` on each."""
    import jax.numpy as jnp

    idx, mount = _pose(model), _mount(device)

    def h(t, x):
        px, py, _ = _mount_point(x, idx, mount)
        return jnp.stack([px, py])[None, :]

    return Measurement(name or device.name or "gnss", h, np.array([device.sigma] * 2),
                       ("x", "y"), (), gate)


def gyro_measurement(device, model, params, inputs, *, gate: float | None = None,
                     name: str | None = None, rates: Callable | None = None) -> Measurement:
    """The :class:`Measurement` of a :class:`wmrsim.sensors.Gyro` on ``model`` with
    ``params`` driven by ``inputs`` (the model's signals): one block ``θ̇ + b₀`` [rad/s]
    (module docstring), θ̇ the heading's rate from ``model.rhs(t, x, u(t), params)``;
    σ = ``noise_density · √rate_hz``. ``rates``: ``rates(t, x) -> (n_x,)`` in place of
    ``model.rhs`` (an augmented state space passes its own)."""
    import jax.numpy as jnp

    from ..inputs.signals import evaluate

    i_th = _pose(model)[2]
    n_x = len(model.state_names)
    inputs = tuple(inputs)
    f = rates or (lambda t, x: model.rhs(t, x[:n_x], evaluate(inputs, t), params))
    bias = float(device.bias)

    def h(t, x):
        return jnp.reshape(f(t, x)[i_th] + bias, (1, 1))

    sigma = float(device.noise_density) * math.sqrt(float(device.rate_hz))
    return Measurement(name or device.name or "gyro", h, np.array([sigma]), ("omega_z",), (),
                       gate)


def range_bearing_measurement(device, model, *, gate: float | None = None,
                              name: str | None = None) -> Measurement:
    """The :class:`Measurement` of a :class:`wmrsim.sensors.RangeBearing` on ``model``: one
    block per landmark, ``(range, bearing)`` [m, rad] (module docstring)."""
    import jax.numpy as jnp

    idx, mount = _pose(model), _mount(device)
    lm = np.asarray(device.landmarks, dtype=float)

    def h(t, x):
        px, py, th = _mount_point(x, idx, mount)
        L = jnp.asarray(lm)
        dx, dy = L[:, 0] - px, L[:, 1] - py
        return jnp.stack([jnp.hypot(dx, dy), jnp.arctan2(dy, dx) - th], axis=1)

    return Measurement(name or device.name or "range_bearing", h,
                       np.array([device.sigma_range, device.sigma_bearing]),
                       ("range", "bearing"), (1,), gate, blocks=int(lm.shape[0]),
                       block_column="landmark")


def measurement_for(device, model, params, inputs, *, gate: float | None = None,
                    name: str | None = None) -> Measurement:
    """The :class:`Measurement` of any supported :mod:`wmrsim.sensors` device (GNSS, gyro,
    range–bearing), by its class."""
    from ..sensors import Gnss, Gyro, RangeBearing

    if isinstance(device, Gnss):
        return gnss_measurement(device, model, gate=gate, name=name)
    if isinstance(device, Gyro):
        return gyro_measurement(device, model, params, inputs, gate=gate, name=name)
    if isinstance(device, RangeBearing):
        return range_bearing_measurement(device, model, gate=gate, name=name)
    raise InputError(f"no measurement model for a {type(device).__name__} yet; expected a "
                     "Gnss, Gyro or RangeBearing", name or getattr(device, "name", "sensor")
                     or "sensor")
