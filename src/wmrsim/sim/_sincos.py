"""``sincos(θ)``: sine and cosine of one angle together, as fused polynomial arithmetic.

Why: in a stacked batch (``batch.py``) the float64 ``sin`` and ``cos`` of XLA's CPU backend cost
≈ 10 ns per element each, and XLA copies them into every fusion that uses them (the
skid-steer's ``ẋ`` and ``ẏ`` each got their own ``sin θ`` and ``cos θ``): they were half of the
stacked skid-steer step. This version is plain multiply-adds that XLA fuses and vectorises,
≈ 2 ns per element for both.

Method (the classic one of fdlibm, Sun Microsystems 1993, whose kernel coefficients are used):
Cody–Waite reduction ``θ = k π/2 + r``, ``|r| ≤ π/4``, with π/2 split in three parts (33, 33
and 53 significant bits, so ``k·P1`` and ``k·P2`` are exact for ``|k| < 2^20``), then the
degree-13 odd minimax polynomial for ``sin r`` and the degree-14 even one for ``cos r``, and
the quadrant ``k mod 4`` picks signs and order. Accuracy (``tests/sim/test_lowering.py``, against
NumPy): within 1 ulp of 1 for ``|θ| ≤ 1e9`` rad (measured 0.5 ulp; ``k·P1`` is exact up to
``|θ| ≈ 1.6e6`` and the third part of π/2 absorbs the rounding beyond). Derivatives follow by
automatic differentiation (``d/dθ`` of the reduction is 1).
"""

from __future__ import annotations

__all__ = ["sincos"]

_TWO_OVER_PI = 6.36619772367581382433e-01
_P1 = 1.57079632673412561417e+00      # first 33 bits of π/2
_P2 = 6.07710050630396597660e-11      # next 33 bits
_P3 = 2.02226624879595063154e-21      # π/2 − P1 − P2
# fdlibm __kernel_sin / __kernel_cos minimax coefficients on [−π/4, π/4]
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def sincos(theta):
    """``(sin θ, cos θ)`` for an array ``θ`` [rad] (any shape, float64; jnp). See module doc
    for the method and the accuracy."""
    import jax.numpy as jnp

    k = jnp.round(theta * _TWO_OVER_PI)
    r = ((theta - k * _P1) - k * _P2) - k * _P3
    z = r * r
    ps = _S[5]
    for c in _S[4::-1]:
        ps = c + z * ps
    s = r + r * z * ps
    pc = _C[5]
    for c in _C[4::-1]:
        pc = c + z * pc
    hz = 0.5 * z
    w = 1.0 - hz
    co = w + (((1.0 - w) - hz) + z * z * pc)
    q = jnp.mod(k, 4.0)
    odd = (q == 1.0) | (q == 3.0)
    sin = jnp.where(odd, co, s)
    cos = jnp.where(odd, s, co)
    sin = jnp.where(q >= 2.0, -sin, sin)
    cos = jnp.where((q == 1.0) | (q == 2.0), -cos, cos)
    return sin, cos
