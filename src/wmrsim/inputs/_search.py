"""Table look-ups inside compiled programs: the row of ``t`` and linear interpolation.

:func:`rows_at_or_before` is ``jnp.searchsorted(ts, t, side="right")`` and :func:`interp` is
``jnp.interp(t, ts, vs)`` — the same integers and the same floating-point operations, so the
same bits — with one difference in how the row is found: a table of at most
:data:`COMPARE_ALL_ROWS` rows is searched by comparing ``t`` with every row (one fused
reduction), a longer one by ``jnp.searchsorted``'s default binary search, which XLA compiles
as a ``while`` loop of ⌈log₂(k + 1)⌉ iterations.

Why: an input table is evaluated in every copy of a model's right-hand side in a compiled
solve (each stage, the start derivative, the samples). Each binary search is a loop of its
own there, with its own condition and body kernels: Guide 1's tricycle (two tables of 4 and 8
rows) had 8 of the 13 loops of its single-robot program from its tables; with the comparisons
the program has 5, compiles ≈ 0.1–0.3 s faster and runs ≈ 30 % faster (docs/performance.md,
"Time to the first result"). Past a few dozen rows the comparisons cost more per evaluation
than the search (measured: 7 against 21 ns at 16 rows, 51 against 33 ns at 64).
"""

from __future__ import annotations

import numpy as np

__all__ = ["COMPARE_ALL_ROWS", "rows_at_or_before", "interp", "interp_many"]

#: Tables of at most this many rows are searched by comparison with every row (module doc).
COMPARE_ALL_ROWS = 32


def rows_at_or_before(ts, t):
    """The number of rows ``k`` of ``ts`` (k,) sorted increasing with ``ts[k] ≤ t``: an int32
    of ``t``'s shape, ``jnp.searchsorted(ts, t, side="right")`` (NaN counts as the largest
    value, as there)."""
    import jax.numpy as jnp

    method = "compare_all" if ts.shape[-1] <= COMPARE_ALL_ROWS else "scan"
    return jnp.searchsorted(ts, t, side="right", method=method)


def interp(t, ts, vs):
    """Piecewise-linear ``v(t)`` through the rows ``(ts[k], vs[k])`` (both (k,), ``ts``
    increasing, k ≥ 2), the end values held outside ``[ts[0], ts[-1]]``: bit for bit
    ``jnp.interp(t, ts, vs)`` (its arithmetic, with the row found by
    :func:`rows_at_or_before`). ``t`` a scalar or an array; the result has its shape."""
    return interp_many(t, ts, (vs,))[0]


def interp_many(t, ts, columns):
    """``tuple(interp(t, ts, vs) for vs in columns)`` with one search for the row of ``t``
    (a path's x, y, heading and curvature at one arc length: one search, not four)."""
    import jax.numpy as jnp

    t, ts = jnp.asarray(t), jnp.asarray(ts)
    i = jnp.clip(rows_at_or_before(ts, t), 1, ts.shape[-1] - 1)
    dx = ts[i] - ts[i - 1]
    delta = t - ts[i - 1]
    dx0 = jnp.abs(dx) <= np.spacing(np.finfo(dx.dtype).eps)
    out = []
    for vs in columns:
        vs = jnp.asarray(vs)
        df = vs[i] - vs[i - 1]
        f = jnp.where(dx0, vs[i - 1], vs[i - 1] + (delta / jnp.where(dx0, 1, dx)) * df)
        f = jnp.where(t < ts[0], vs[0], f)
        out.append(jnp.where(t > ts[-1], vs[-1], f))
    return tuple(out)
