"""Test-only: Dormand–Prince 5(4) with its stages written out, for diffrax's loop on a block.

The stacked batch runs ``dopri5`` on wmrsim's loop (:mod:`wmrsim.sim._loop`, a block's rules:
the same stages and diffrax's rules); the tests give this solver to
:func:`wmrsim.sim.stacked.solve_stacked` (``diffrax_method=StagedDopri5(freeze_above=BLOW_UP)``)
to run the same block on diffrax's loop, the reference that loop is compared with.

Same method as :class:`diffrax.Dopri5` — its Butcher tableau and its dense-output class are
diffrax's own objects (``Dopri5.tableau``, ``Dopri5.interpolation_cls``) — and the same step
loop, step-size controller, saving and statistics (diffrax's, unchanged). Only the evaluation
of one step differs. diffrax evaluates the stages of every explicit Runge–Kutta method in a
loop over a ``(7, *y)`` stage buffer: each stage writes into the buffer and forms its increment
as a dot product with a whole tableau row, zeros included. For a small state that costs
nothing; for a stacked block of a thousand robots (a state ``(n_x, 1024)``) that memory traffic
dominated the step (figures in docs/batch.md). Here each stage increment is the sum over the
nonzero coefficients only, which XLA fuses into one pass per stage.

``tests/sim/test_batch.py`` checks that it takes the same steps as :class:`diffrax.Dopri5` and
agrees with it to rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import jax
import jax.numpy as jnp

from wmrsim.sim._loop import _dot

__all__ = ["StagedDopri5"]

#: diffrax's own Dormand–Prince tableau and dense output (public class attributes)
_TABLEAU = dfx.Dopri5.tableau
_A = tuple(tuple(float(a) for a in row) for row in _TABLEAU.a_lower)
_C = tuple(float(c) for c in _TABLEAU.c)
_E = tuple(float(e) for e in _TABLEAU.b_error)
# the last stage is evaluated at the new point: its row is b_sol (first same as last)
assert _A[-1] == tuple(float(b) for b in _TABLEAU.b_sol[:6]) and _C[-1] == 1.0


class StagedDopri5(dfx.AbstractAdaptiveSolver):
    """:class:`diffrax.Dopri5` for ODE terms with the seven stages unrolled (module doc).

    ``freeze_above``: if set, every component of the new state that is not finite or has
    ``|y| ≥ freeze_above`` becomes NaN (once per step, elementwise) — the stacked batch's way of
    freezing a robot that blew up without touching the others (``stacked.py``).
    """

    freeze_above: float | None = None
    term_structure: ClassVar = dfx.ODETerm
    interpolation_cls: ClassVar[Callable] = dfx.Dopri5.interpolation_cls

    def order(self, terms):
        return 5

    def error_order(self, terms):
        return 5

    def init(self, terms, t0, t1, y0, args):
        """FSAL state: the derivative at the start of the next step."""
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        """One step ``t0 → t1``: ``(y1, y_error, dense_info, f(t1, y1), result)``."""
        # after a jump in the inputs the stored derivative belongs to the old input
        f0 = jax.lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: solver_state)
        h = t1 - t0
        fs = [f0]
        for i, row in enumerate(_A):
            yi = y0 + h * _dot(row, fs)
            fs.append(terms.vf(t1 if i == len(_A) - 1 else t0 + _C[i] * h, yi, args))
        y1 = yi
        if self.freeze_above is not None:
            y1 = jnp.where(jnp.abs(y1) < self.freeze_above, y1, jnp.nan)
        y_error = h * _dot(_E, fs)
        # diffrax's dense output takes the stage increments k_i = h f_i
        dense_info = dict(y0=y0, y1=y1, k=h * jnp.stack(fs))
        return y1, y_error, dense_info, fs[-1], dfx.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
