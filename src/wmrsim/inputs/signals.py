"""Input signals: constants and tables, evaluated inside compiled right-hand sides.

Every input is a :class:`Table` ``(ts, values)`` with an interpolation rule:

* ``"previous"`` (zero-order hold): ``u(t) = values[k]`` for ``ts[k] ≤ t < ts[k+1]``;
* ``"linear"``: piecewise linear between the rows.

Before the first row the first value holds, after the last the last value holds. A constant is
a one-row table. Tables are JAX pytrees, so a batch of robots can have a batch of inputs
(``vmap``) and gradients flow to the values. The break points of ``"previous"`` tables are
passed to the step-size controller as jump times, and the rows of ``"linear"`` tables (kinks)
as step times, so adaptive solvers step exactly onto them instead of stumbling over them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import numpy as np

from ..errors import InputError
from ..expr import parse_quantity

__all__ = ["Table", "constant", "table", "parse_signal", "evaluate", "jump_times",
           "kink_times"]

INTERPS = ("previous", "linear")


class Table(eqx.Module):
    """One scalar input signal. ``ts`` (k,) [s] strictly increasing, ``values`` (k,)."""

    ts: object
    values: object
    interp: str = eqx.field(static=True, default="previous")

    def __call__(self, t):
        """Value at time ``t`` (a jax scalar)."""
        import jax.numpy as jnp

        ts, vs = jnp.asarray(self.ts), jnp.asarray(self.values)
        if ts.shape[-1] == 1:
            return vs[..., 0]
        if self.interp == "linear":
            return jnp.interp(t, ts, vs)
        k = jnp.clip(jnp.searchsorted(ts, t, side="right") - 1, 0, ts.shape[-1] - 1)
        return vs[k]


def constant(value: float) -> Table:
    """A constant input ``u(t) = value``."""
    return Table(np.array([0.0]), np.array([float(value)]), "previous")


def table(rows, interp: str = "previous", where: str = "table") -> Table:
    """A table input from rows ``[[t, value], ...]`` (``interp``: previous | linear).

    Raises :class:`InputError` naming ``where`` when rows are not pairs of finite numbers with
    strictly increasing times.
    """
    if interp not in INTERPS:
        raise InputError(f"interp = {interp!r}; expected one of {', '.join(INTERPS)}", where)
    if not isinstance(rows, Sequence) or isinstance(rows, str) or len(rows) == 0:
        raise InputError("expected a non-empty list of [t, value] rows", where)
    ts, vs = [], []
    for i, row in enumerate(rows):
        if not isinstance(row, Sequence) or isinstance(row, str) or len(row) != 2:
            raise InputError(f"row {i} is {row!r}; expected [t, value]", where)
        ts.append(parse_quantity(row[0], f"{where}[{i}][0]").value)
        vs.append(parse_quantity(row[1], f"{where}[{i}][1]").value)
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise InputError(f"times {ts} must be strictly increasing", where)
    return Table(np.array(ts), np.array(vs), interp)


def parse_signal(spec, where: str) -> Table:
    """A signal from a file value: a number/expression, or ``{table = [...], interp = ...}``."""
    if isinstance(spec, Mapping) and ("ramp" in spec or "sine" in spec):
        from .kinds import parse_signal_kind  # ramps and sines (wmrsim.signals)

        return parse_signal_kind(spec, where)
    if isinstance(spec, Mapping):
        extra = set(spec) - {"table", "interp"}
        if extra:
            raise InputError(f"unknown key {sorted(extra)[0]!r}; an input is a number or "
                             "{ table = [[t, value], ...], interp = \"previous\" | \"linear\" }",
                             where)
        if "table" not in spec:
            raise InputError("missing key 'table'", where)
        return table(spec["table"], spec.get("interp", "previous"), f"{where}.table")
    if isinstance(spec, Table) or getattr(spec, "interp", None) == "sine":
        return spec
    v = parse_quantity(spec, where).value
    if not math.isfinite(v):
        raise InputError(f"got {v}; expected a finite number", where)
    return constant(v)


def evaluate(signals: tuple[Table, ...], t):
    """Stack the signals at time ``t``: (n_u,) jax array (zeros(0) if there are none)."""
    import jax.numpy as jnp

    if not signals:
        return jnp.zeros((0,))
    return jnp.stack([s(t) for s in signals])


def jump_times(signals: tuple[Table, ...], t0: float, t1: float) -> np.ndarray | None:
    """Sorted break points of ``"previous"`` tables strictly inside (t0, t1), or None."""
    pts = sorted({float(x) for s in signals if s.interp == "previous"
                  for x in np.atleast_1d(np.asarray(s.ts))[1:] if t0 < float(x) < t1})
    return np.array(pts) if pts else None


def kink_times(signals: tuple[Table, ...], t0: float, t1: float) -> np.ndarray | None:
    """Sorted rows of ``"linear"`` tables strictly inside (t0, t1) (slope changes), or None."""
    pts = sorted({float(x) for s in signals if s.interp == "linear"
                  for x in np.atleast_1d(np.asarray(s.ts)) if t0 < float(x) < t1})
    return np.array(pts) if pts else None
