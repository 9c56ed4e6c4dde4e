"""Input signals, evaluated inside compiled right-hand sides: constants, tables, ramps, sines.

Every signal is a :class:`Signal`, a JAX pytree (an equinox module) with three methods:
``s(t)`` its value at time ``t`` (traceable), and ``s.jump_times()`` / ``s.kink_times()``, the
times at which its value or its slope jumps. Adaptive solvers are told those times, so they
step exactly onto them instead of stumbling over them. Because signals are pytrees, a batch of
robots can have a batch of inputs (``vmap``), new values reuse the compiled program, and
gradients flow to the values.

* :class:`Table` ``(ts, values)`` with an interpolation rule — ``"previous"`` (zero-order
  hold: ``u(t) = values[k]`` for ``ts[k] ≤ t < ts[k+1]``; jumps at ``ts[1:]``) or
  ``"linear"`` (piecewise linear; kinks at every row). Before the first row the first value
  holds, after the last the last. A constant is a one-row table (:func:`constant`).
* a **ramp** from ``start`` at ``t0`` to ``end`` at ``t1`` (:func:`ramp`): a two-row
  ``"linear"`` table.
* :class:`Sine` ``offset + amplitude · sin(2π · frequency · t + phase)``: smooth, no break
  points.

:func:`parse_signal` builds a signal from plain data — a number or arithmetic string
(:mod:`wmrsim.expr`), ``{table = [[t, value], ...], interp = ...}``, ``{ramp = {t0, t1,
from, to}}`` or ``{sine = {amplitude, frequency, phase, offset}}`` — the vocabulary of scenario
files and of the ``inputs`` mapping of :func:`wmrsim.simulate`. Keys are strict: an unknown
key is an :class:`~wmrsim.errors.InputError` naming it.

>>> import jax.numpy as jnp
>>> s = Sine(offset=1.0, amplitude=2.0, frequency=0.25, phase=0.0)
>>> round(float(s(jnp.asarray(1.0))), 12)
3.0
>>> r = ramp(1.0, 3.0, 0.0, 10.0)
>>> [float(r(jnp.asarray(t))) for t in (0.0, 2.0, 5.0)], r.kink_times().tolist()
([0.0, 5.0, 10.0], [1.0, 3.0])
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..errors import InputError, shown, suggest
from ..expr import parse_quantity
from ._search import interp, rows_at_or_before

__all__ = ["Signal", "Table", "Sine", "constant", "table", "ramp", "parse_signal", "evaluate",
           "jump_times", "kink_times", "INTERPS", "KINDS", "TABLE_KEYS",
           "MAX_TABLE_ROWS"]

INTERPS = ("previous", "linear")
#: Signal kinds written as one-key tables in files, with their keys.
KINDS = {"ramp": ("t0", "t1", "from", "to"),
         "sine": ("amplitude", "frequency", "phase", "offset")}
#: The keys of a table input ``{ table = [[t, value], ...], interp = ... }``.
TABLE_KEYS = ("table", "interp")
_NONE = np.zeros(0)
#: Most rows of an input table (each row is a break point the solver steps onto).
MAX_TABLE_ROWS = 100_000


class Signal(eqx.Module):
    """The signal contract (module docstring): ``s(t)``, ``jump_times()``, ``kink_times()``."""

    @abc.abstractmethod
    def __call__(self, t):
        """Value at time ``t`` [s] (a jax scalar; traceable)."""

    def jump_times(self) -> np.ndarray:
        """Times [s] at which the value jumps, (k,) numpy (default: none)."""
        return _NONE

    def kink_times(self) -> np.ndarray:
        """Times [s] at which the slope jumps, (k,) numpy (default: none)."""
        return _NONE


class Table(Signal):
    """One scalar input signal from rows: ``ts`` (k,) [s] strictly increasing, ``values``
    (k,) (or (n, k) for a batch of n robots sharing the times), ``interp`` ``"previous"`` |
    ``"linear"`` (module docstring)."""

    ts: ArrayLike
    values: ArrayLike
    interp: str = eqx.field(static=True, default="previous")

    def __call__(self, t):
        import jax.numpy as jnp

        ts, vs = jnp.asarray(self.ts), jnp.asarray(self.values)
        if ts.shape[-1] == 1:
            return vs[..., 0]
        # jnp.interp / jnp.searchsorted bit for bit, without a search loop for short tables
        if self.interp == "linear":
            return interp(t, ts, vs)
        k = jnp.clip(rows_at_or_before(ts, t) - 1, 0, ts.shape[-1] - 1)
        return vs[k]

    def jump_times(self) -> np.ndarray:
        """``ts[1:]`` for a zero-order hold, none for a linear table."""
        if self.interp != "previous":
            return _NONE
        return np.atleast_1d(np.asarray(self.ts, dtype=float))[1:]

    def kink_times(self) -> np.ndarray:
        """Every row of a linear table, none for a zero-order hold."""
        if self.interp != "linear":
            return _NONE
        return np.atleast_1d(np.asarray(self.ts, dtype=float))


class Sine(Signal):
    """``u(t) = offset + amplitude · sin(2π · frequency · t + phase)``.

    ``offset``, ``amplitude`` in the input's unit, ``frequency`` [Hz], ``phase`` [rad]; scalars
    (or arrays for a batch). Smooth: no jump or kink times.
    """

    offset: ArrayLike = 0.0
    amplitude: ArrayLike = 1.0
    frequency: ArrayLike = 1.0
    phase: ArrayLike = 0.0

    def __call__(self, t):
        import jax.numpy as jnp

        return self.offset + self.amplitude * jnp.sin(2.0 * jnp.pi * self.frequency * t
                                                      + self.phase)


def constant(value: float) -> Table:
    """A constant input ``u(t) = value``."""
    return Table(np.array([0.0]), np.array([float(value)]), "previous")


def table(rows, interp: str = "previous", where: str = "table") -> Table:
    """A table input from rows ``[[t, value], ...]`` (``interp``: previous | linear).

    Raises :class:`InputError` naming ``where`` when rows are not pairs of finite numbers with
    strictly increasing times.
    """
    if not isinstance(interp, str) or interp not in INTERPS:
        raise InputError(f"interp = {shown(interp)}; expected one of {', '.join(INTERPS)}", where)
    if not isinstance(rows, Sequence) or isinstance(rows, str) or len(rows) == 0:
        raise InputError("expected a non-empty list of [t, value] rows", where)
    if len(rows) > MAX_TABLE_ROWS:
        raise InputError(f"{len(rows)} rows; a table has at most {MAX_TABLE_ROWS}", where)
    ts, vs = [], []
    for i, row in enumerate(rows):
        if not isinstance(row, Sequence) or isinstance(row, str) or len(row) != 2:
            raise InputError(f"row {i} is {shown(row)}; expected [t, value]", where)
        ts.append(parse_quantity(row[0], f"{where}[{i}][0]").value)
        vs.append(parse_quantity(row[1], f"{where}[{i}][1]").value)
    bad = next((i for i, (a, b) in enumerate(zip(ts, ts[1:])) if b <= a), None)
    if bad is not None:
        raise InputError(f"row {bad + 1}: t = {ts[bad + 1]:g} is not after t = {ts[bad]:g} "
                         f"(row {bad}); times must be strictly increasing", where)
    return Table(np.array(ts), np.array(vs), interp)


def ramp(t0: float, t1: float, start: float, end: float) -> Table:
    """A ramp from ``start`` at ``t0`` to ``end`` at ``t1`` [s], held constant outside:
    a two-row ``"linear"`` :class:`Table` (``t1 > t0``)."""
    t0, t1 = float(t0), float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"t0 = {t0:g}, t1 = {t1:g}; a ramp needs finite t0 < t1", "ramp")
    return Table(np.array([t0, t1]), np.array([float(start), float(end)]), "linear")


def parse_signal(spec, where: str) -> Signal:
    """A signal from plain data (module docstring); a :class:`Signal` is passed through.

    Raises :class:`InputError` naming ``where`` (and the key inside it) for unknown or
    missing keys and values that are not finite numbers.
    """
    if isinstance(spec, Signal):
        return spec
    if isinstance(spec, Mapping) and any(k in spec for k in KINDS):
        return _parse_kind(spec, where)
    if isinstance(spec, Mapping):
        extra = set(spec) - set(TABLE_KEYS)
        if extra:
            bad = sorted(extra)[0]
            hint = suggest(bad, (*TABLE_KEYS, *KINDS))
            raise InputError(f"unknown key {shown(bad)}{hint}; "
                             "an input is a number, { table = [[t, value], ...], interp = "
                             "\"previous\" | \"linear\" }, { ramp = {...} } or { sine = {...} }",
                             where)
        if "table" not in spec:
            raise InputError("missing key 'table'", where)
        return table(spec["table"], spec.get("interp", "previous"), f"{where}.table")
    v = parse_quantity(spec, where).value
    if not math.isfinite(v):
        raise InputError(f"got {v}; expected a finite number", where)
    return constant(v)


def _parse_kind(spec: Mapping, where: str) -> Signal:
    """A ramp or sine from ``{ramp = {...}}`` / ``{sine = {...}}`` (see :data:`KINDS`)."""
    kinds = [k for k in KINDS if k in spec]
    if len(kinds) != 1 or len(spec) != 1:
        extra = sorted(set(spec) - set(KINDS))
        raise InputError(f"unknown key {shown(extra[0])}{suggest(extra[0], KINDS)}" if extra else
                         "give exactly one signal kind", where)
    kind = kinds[0]
    body = spec[kind]
    w = f"{where}.{kind}"
    if not isinstance(body, Mapping):
        raise InputError(f"expected a table with keys {', '.join(KINDS[kind])}", w)
    for k in body:
        if k not in KINDS[kind]:
            raise InputError(f"unknown key {shown(k)}{suggest(k, KINDS[kind])}; a {kind} has "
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


def evaluate(inputs: tuple[Signal, ...], t):
    """The inputs at time ``t`` stacked: (n_u,) jax array (``zeros(0)`` if there are none)."""
    import jax.numpy as jnp

    if not inputs:
        return jnp.zeros((0,))
    return jnp.stack([s(t) for s in inputs])


# The methods are called through the class: an equinox module builds a bound-method module on
# every attribute access of a method (≈ 35 µs against 2 µs here, paid on every simulate call).
def jump_times(inputs: tuple[Signal, ...], t0: float, t1: float) -> np.ndarray | None:
    """Sorted times strictly inside (t0, t1) at which some input jumps, or None."""
    return _inside((type(s).jump_times(s) for s in inputs), t0, t1)


def kink_times(inputs: tuple[Signal, ...], t0: float, t1: float) -> np.ndarray | None:
    """Sorted times strictly inside (t0, t1) at which some input's slope jumps, or None."""
    return _inside((type(s).kink_times(s) for s in inputs), t0, t1)


def _inside(groups, t0: float, t1: float) -> np.ndarray | None:
    pts = sorted({float(x) for g in groups for x in g if t0 < float(x) < t1})
    return np.array(pts) if pts else None
