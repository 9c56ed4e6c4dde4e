"""Wheel encoders: the cumulative tick count of each wheel from its exact wheel angle.

A wheel's spin rate ``φ̇_w`` [rad/s] is what the model calls ``phi_dot_<w>``: a state (the
skid-steer's slip variant), a derived column (the wheel-table model driven by body inputs; a
closed loop's ``phi_dot_<w>_applied``) or an input (the wheel-table model driven by its
wheels). Its angle ``φ_w(t) = ∫_{t0}^{t} φ̇_w dt`` is integrated *with* the robot: the model
is augmented (:class:`WithWheelAngles`) by one state ``angle_<w>`` per wheel whose derivative
is that spin rate, so the solver's error control and its steps onto the inputs' kinks cover
the angles too. Their error is the solver's: exact to rounding for piecewise-linear spin
rates (the steps end on the kinks, and Dormand–Prince is exact on a quadratic), else of the
order of ``rtol·|φ|`` (a sine-modulated rate: 2.6e-4 rad after 100 rad at ``rtol = 1e-6``,
2.5e-6 rad at 1e-8; ``tests/sensors/test_encoders.py`` checks both against closed forms).

An encoder of ``ticks_per_rev`` N counts ``floor(φ̃_w N / 2π)`` ticks (a count that starts at
0 at ``t0`` and goes negative when the wheel turns backwards), where ``φ̃_w`` is the angle it
turned through: the true angle, or with ``slip`` σ_s > 0 the sum of the true increments
between its samples each scaled by ``1 + σ_s w_k``, ``w_k ~ 𝒩(0, 1)`` (a wheel that slips
on the ground by a random fraction of what it turns: the encoder counts the wheel, the robot
moves by its rolling part; here the noise is on the count, the robot's motion is the
model's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..models.base import Model
from .stream import Stream

__all__ = ["Encoders", "WithWheelAngles", "spin_sources"]


def spin_sources(model: Model, wheels=(), where: str = "encoders.wheels"
                 ) -> tuple[tuple[str, tuple[str, int], ...], ...]:
    """Where ``model`` holds each wheel's spin rate ``phi_dot_<w>``: a tuple of
    ``(wheel, (kind, index))`` with kind ``"state"``, ``"derived"`` or ``"input"`` and the
    index in that vector (looked up in that order; a closed loop's applied
    ``phi_dot_<w>_applied`` before its feedforward input). ``wheels``: the wheel names
    (default ``()``: every ``phi_dot_<w>`` the model has). :class:`InputError` at ``where``
    for a model with no wheel spin rates, or an unknown wheel."""
    found: dict[str, tuple[str, int]] = {}
    groups = (("state", tuple(model.state_names), ""),
              ("derived", tuple(model.derived_names), "_applied"),
              ("derived", tuple(model.derived_names), ""),
              ("input", tuple(model.input_names), ""))
    for kind, names, tail in groups:
        for i, n in enumerate(names):
            if n.startswith("phi_dot_") and n.endswith(tail):
                w = n[len("phi_dot_"):len(n) - len(tail)] if tail else n[len("phi_dot_"):]
                if w and w not in found and not (tail == "" and w.endswith(("_applied",
                                                                             "_cmd"))):
                    found[w] = (kind, i)
    if not found:
        raise InputError(f"the {model.name} model has no wheel spin rates (no state, input or "
                         "derived column phi_dot_<wheel>): wheel encoders need a model with "
                         "wheels, e.g. 'wheeled' or 'skid_steer_slip'", where)
    wheels = tuple(wheels) or tuple(found)
    for w in wheels:
        if w not in found:
            from ..errors import suggest

            raise InputError(f"unknown wheel {w!r}{suggest(str(w), found)}; the {model.name} "
                             f"model's wheels with a spin rate: {', '.join(found)}", where)
    return tuple((w, found[w]) for w in wheels)


@dataclass(frozen=True, eq=False)
class WithWheelAngles(Model):
    """``inner`` with one more state per wheel of ``sources`` (:func:`spin_sources`):
    ``angle_<w>`` [rad], ``d/dt angle_<w> = φ̇_w(t, x, u)``, from 0 (module docstring). The
    inner model's states come first, unchanged; its inputs, derived columns, events and
    resets are its own (a reset leaves the angles as they are)."""

    inner: Model = field()
    sources: tuple = ()

    @property
    def name(self):
        return f"{self.inner.name}+wheel_angles"

    @property
    def description(self):
        return f"{self.inner.name} with its wheel angles integrated"

    @property
    def _n(self) -> int:
        return len(self.inner.state_names)

    @property
    def angle_names(self) -> tuple[str, ...]:
        """``angle_<w>`` for each wheel, in the order of ``sources``."""
        return tuple(f"angle_{w}" for w, _ in self.sources)

    @property
    def state_names(self):
        return tuple(self.inner.state_names) + self.angle_names

    @property
    def state_units(self):
        return tuple(self.inner.state_units) + ("rad",) * len(self.sources)

    @property
    def input_names(self):
        return self.inner.input_names

    @property
    def input_units(self):
        return self.inner.input_units

    @property
    def derived_names(self):
        return self.inner.derived_names

    @property
    def derived_units(self):
        return self.inner.derived_units

    @property
    def pose_names(self):
        return self.inner.pose_names

    @property
    def event_names(self):
        return self.inner.event_names

    @property
    def has_reset(self):
        return self.inner.has_reset

    def default_params(self):
        return self.inner.default_params()

    def validate_params(self, params) -> None:
        self.inner.validate_params(params)

    def params_dict(self, params) -> dict:
        return self.inner.params_dict(params)

    def structure_key(self):
        return ("wheel_angles", self.inner.structure_key(), self.sources)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, WithWheelAngles) and \
            self.structure_key() == other.structure_key()

    def rhs(self, t, x, u, params):
        """``(ẋ_inner, φ̇_w …)``: the inner model's derivative and the wheels' spin rates."""
        import jax.numpy as jnp

        xi = x[: self._n]
        f = self.inner.rhs(t, xi, u, params)
        d = self.inner.derived(t, xi, u, params) if any(k == "derived" for _, (k, _i) in
                                                        self.sources) else None
        pick = {"state": xi, "input": u, "derived": d}
        rates = [pick[k][i] for _, (k, i) in self.sources]
        return jnp.concatenate([f, jnp.stack(rates).astype(f.dtype)])

    def derived(self, t, x, u, params):
        return self.inner.derived(t, x[: self._n], u, params)

    def events(self, t, x, u, params):
        return self.inner.events(t, x[: self._n], u, params)

    def event_message(self, name, t, x):
        return self.inner.event_message(name, t, np.asarray(x)[: self._n])

    def next_reset(self, t, t0):
        return self.inner.next_reset(t, t0)

    def reset(self, t, x, u, params):
        import jax.numpy as jnp

        return jnp.concatenate([self.inner.reset(t, x[: self._n], u, params), x[self._n:]])

    def stiffness_probes(self, x0, inputs, t_span, params) -> list:
        x0 = np.asarray(x0, float)
        probes = self.inner.stiffness_probes(x0[: self._n], inputs, t_span, params)
        pad = np.zeros(len(self.sources))
        return [(t, np.concatenate([np.asarray(x, float)[: self._n], pad])) for t, x in probes]


@dataclass(frozen=True)
class Encoders:
    """Incremental wheel encoders on ``wheels`` (default ``()``: every wheel with a spin rate;
    :func:`spin_sources`) with ``ticks_per_rev`` N ticks per revolution, read at ``rate_hz``
    [Hz]; ``slip`` σ_s ≥ 0 the relative slip noise of each sample's increment (module
    docstring); ``seed`` its noise's.

    Its stream has two columns per wheel w: ``ticks_<w>`` (the cumulative count, an integer,
    ``floor(φ̃_w N / 2π)``) and ``phi_<w>`` [rad], the angle those ticks read
    (``ticks · 2π / N``: what a driver publishes as the joint position); their truth is the
    unquantised ``φ_w N / 2π`` and the true angle ``φ_w``."""

    rate_hz: float
    ticks_per_rev: int
    wheels: tuple = ()
    slip: float = 0.0
    seed: int = 0
    name: str = ""

    def __post_init__(self):
        from .devices import _nonneg, _positive

        where = self.name or "encoders"
        _positive(self.rate_hz, f"{where}.rate_hz")
        n = self.ticks_per_rev
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputError(f"expected a whole number of ticks ≥ 1, got {n!r}",
                             f"{where}.ticks_per_rev")
        _nonneg(self.slip, f"{where}.slip")
        if isinstance(self.wheels, str) or not all(isinstance(w, str) and w
                                                   for w in self.wheels):
            raise InputError(f"expected a list of wheel names, got {self.wheels!r}",
                             f"{where}.wheels")
        object.__setattr__(self, "wheels", tuple(self.wheels))

    def sample_times(self, t0: float, t1: float) -> np.ndarray:
        """The instants read [s]: ``t0 + k / rate_hz`` up to ``t1``."""
        from .devices import _grid

        return _grid(self.rate_hz, t0, t1)

    def sources(self, model: Model) -> tuple:
        """This encoder's wheels in ``model`` (:func:`spin_sources`)."""
        return spin_sources(model, self.wheels, f"{self.name or 'encoders'}.wheels")

    def measure_angles(self, t, angles, wheels) -> Stream:
        """The stream of the true wheel angles ``angles`` (k, n_w) [rad] (zero at the run's
        start) of ``wheels`` (n_w,) at the instants ``t`` (k,) [s] (class docstring)."""
        t = np.asarray(t, float)
        phi = np.asarray(angles, float).reshape(t.size, len(wheels))
        seen = phi
        if self.slip > 0 and t.size:
            rng = np.random.default_rng(self.seed)
            inc = np.diff(phi, axis=0, prepend=0.0)
            seen = np.cumsum(inc * (1.0 + self.slip * rng.standard_normal(inc.shape)), axis=0)
        scale = self.ticks_per_rev / (2 * math.pi)
        ticks = np.floor(seen * scale)
        values = np.column_stack([ticks, ticks / scale]) if t.size else np.zeros((0, 2 * len(
            wheels)))
        truth = np.column_stack([phi * scale, phi]) if t.size else values.copy()
        cols = tuple(f"ticks_{w}" for w in wheels) + tuple(f"phi_{w}" for w in wheels)
        units = ("1",) * len(wheels) + ("rad",) * len(wheels)
        info = {"ticks_per_rev": self.ticks_per_rev, "wheels": list(wheels),
                "slip": self.slip}
        return Stream(self.name or "encoders", "encoders", t, values, cols, units, truth, info)
