"""More input signal kinds for scenario files and :func:`wmrsim.simulate`: ramps and sines.

:mod:`wmrsim.inputs` holds constants and tables; this module adds

* **ramp** — ``{ ramp = { t0 = 1, t1 = 3, from = 0, to = 10 } }``: ``u = from`` before ``t0``,
  linear to ``to`` at ``t1``, then ``to``. It *is* a two-row ``"linear"``
  :class:`~wmrsim.inputs.Table`, so the solver steps exactly onto its two kinks.
* **sine** — ``{ sine = { amplitude = 5, frequency = 0.5, phase = 0, offset = 10 } }``:
  ``u(t) = offset + amplitude · sin(2π · frequency · t + phase)`` (frequency [Hz], phase
  [rad]; smooth for all t, so no break points). A :class:`Sine` is an equinox pytree: new
  values reuse the compiled program.

Both work per input (e.g. ``tau_left``/``tau_right`` of the skid-steer models) and may be
mixed with constants and tables. Scenario keys are strict: an unknown key is an
:class:`~wmrsim.errors.InputError` naming it.

>>> import jax.numpy as jnp
>>> s = Sine(offset=1.0, amplitude=2.0, frequency=0.25, phase=0.0)
>>> round(float(s(jnp.asarray(1.0))), 12)
3.0
>>> r = ramp(1.0, 3.0, 0.0, 10.0)
>>> [float(r(jnp.asarray(t))) for t in (0.0, 2.0, 5.0)]
[0.0, 5.0, 10.0]
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import equinox as eqx
import numpy as np

from ..errors import InputError, suggest
from ..expr import parse_quantity

__all__ = ["Sine", "ramp", "parse_signal_kind", "KINDS", "is_signal"]

#: Signal kinds this module reads from a scenario mapping, with their keys.
KINDS = {"ramp": ("t0", "t1", "from", "to"),
         "sine": ("amplitude", "frequency", "phase", "offset")}


class Sine(eqx.Module):
    """``u(t) = offset + amplitude · sin(2π · frequency · t + phase)``.

    ``offset``, ``amplitude`` in the input's unit, ``frequency`` [Hz], ``phase`` [rad]; scalars
    (or arrays for a batch). ``interp = "sine"`` tells :func:`wmrsim.inputs.jump_times` and
    :func:`~wmrsim.inputs.kink_times` that it has no break points.
    """

    offset: object = 0.0
    amplitude: object = 1.0
    frequency: object = 1.0
    phase: object = 0.0
    interp: str = eqx.field(static=True, default="sine")

    def __call__(self, t):
        """Value at time ``t`` [s] (a jax scalar)."""
        import jax.numpy as jnp

        return self.offset + self.amplitude * jnp.sin(2.0 * jnp.pi * self.frequency * t
                                                      + self.phase)

    @property
    def ts(self):
        """No break points (an empty array), for code that reads a signal's row times."""
        return np.zeros(0)


def is_signal(obj) -> bool:
    """True for a signal object of this module (passed through by ``parse_signal``)."""
    return isinstance(obj, Sine)


def ramp(t0: float, t1: float, start: float, end: float):
    """A ramp from ``start`` at ``t0`` to ``end`` at ``t1`` [s], held constant outside:
    a two-row ``"linear"`` :class:`~wmrsim.inputs.Table` (``t1 > t0``)."""
    from .signals import Table

    t0, t1 = float(t0), float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"t0 = {t0:g}, t1 = {t1:g}; a ramp needs finite t0 < t1", "ramp")
    return Table(np.array([t0, t1]), np.array([float(start), float(end)]), "linear")


def parse_signal_kind(spec: Mapping, where: str):
    """A ramp or sine from a scenario value ``{ramp = {...}}`` / ``{sine = {...}}``.

    Raises :class:`InputError` naming ``where.<kind>.<key>`` for unknown or missing keys and
    values that are not finite numbers (frequency must be ≥ 0).
    """
    kinds = [k for k in KINDS if k in spec]
    if len(kinds) != 1 or len(spec) != 1:
        extra = sorted(set(spec) - set(KINDS))
        raise InputError(f"unknown key {extra[0]!r}{suggest(extra[0], KINDS)}" if extra else
                         "give exactly one signal kind", where)
    kind = kinds[0]
    body = spec[kind]
    w = f"{where}.{kind}"
    if not isinstance(body, Mapping):
        raise InputError(f"expected a table with keys {', '.join(KINDS[kind])}", w)
    for k in body:
        if k not in KINDS[kind]:
            raise InputError(f"unknown key {k!r}{suggest(k, KINDS[kind])}; a {kind} has "
                             f"{', '.join(KINDS[kind])}", w)
    vals = {}
    for k in KINDS[kind]:
        if k in body:
            v = parse_quantity(body[k], f"{w}.{k}").value
            if not math.isfinite(v):
                raise InputError(f"got {v}; expected a finite number", f"{w}.{k}")
            vals[k] = v
    if kind == "ramp":
        missing = [k for k in KINDS["ramp"] if k not in vals]
        if missing:
            raise InputError(f"missing key(s) {', '.join(missing)} (a ramp has t0, t1 [s], "
                             "from, to)", w)
        try:
            return ramp(vals["t0"], vals["t1"], vals["from"], vals["to"])
        except InputError as e:
            raise InputError(e.detail, w) from None
    for k in ("amplitude", "frequency"):
        if k not in vals:
            raise InputError(f"missing key {k!r} (a sine has amplitude, frequency [Hz] and "
                             "optional phase [rad], offset)", w)
    if vals["frequency"] < 0:
        raise InputError(f"frequency = {vals['frequency']:g}; expected ≥ 0 Hz",
                         f"{w}.frequency")
    return Sine(offset=vals.get("offset", 0.0), amplitude=vals["amplitude"],
                frequency=vals["frequency"], phase=vals.get("phase", 0.0))
