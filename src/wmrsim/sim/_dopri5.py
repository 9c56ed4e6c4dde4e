"""Dormand–Prince 5(4): the method wmrsim's integration loop steps with.

The loop itself (one robot or a stacked block) is :func:`wmrsim.sim._loop.dopri5_loop`; what
it computes with is here, written once:

* the **tableau** (diffrax's ``Dopri5.tableau``, Shampine's variant) and its dense output
  coefficients (``Dopri5.interpolation_cls.c_mid``), as float64 literals so that a run need
  not import diffrax (≈ 0.5 s); ``tests/sim/test_loop_one_robot.py`` checks them bit for bit;
* the **dense output**, a quartic in θ ∈ [0, 1] per step (:func:`dense_terms`,
  :func:`dense_at`);
* the **break points**: the next jump, kink and reset instant after ``t``
  (:func:`next_breaks`); a step ends exactly on a kink, or one rounding unit before a jump
  (or a reset instant), and the step after a jump starts on it with the derivative evaluated
  again;
* the **reset** of a sampled controller's hold at its instants (:func:`after_step`).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["A_LOWER", "C", "B_ERROR", "C_MID", "dense_terms", "dense_at", "stack_breaks",
           "next_breaks", "after_step"]

#: Stage coefficients: row i gives stage i + 1's increment from stages 0 … i (the last row is
#: the 5th-order solution: first same as last).
A_LOWER = (
    (0.2,),
    (0.075, 0.225),
    (0.9777777777777777, -3.7333333333333334, 3.5555555555555554),
    (2.9525986892242035, -11.595793324188385, 9.822892851699436, -0.2908093278463649),
    (2.8462752525252526, -10.757575757575758, 8.906422717743473, 0.2784090909090909,
     -0.2735313036020583),
    (0.09114583333333333, 0.0, 0.44923629829290207, 0.6510416666666666, -0.322376179245283,
     0.13095238095238096),
)
#: Stage times (fractions of the step) of stages 1 … 6.
C = (0.2, 0.3, 0.8, 0.8888888888888888, 1.0, 1.0)
#: Error estimate: the 5th- minus the 4th-order weights.
B_ERROR = (0.0008217592592592582, 0.0, -0.002835180193670739, 0.024652777777777746,
           -0.03390919811320753, 0.02793650793650794, -0.016666666666666666)
#: Weights of the dense output's middle point ``y(½)``.
C_MID = (0.10013431883002395, 0.0, 0.3918321794184259, -0.02982460176594817,
         0.05893268337240795, -0.04497888809104361, 0.023904308236133973)


def dense_terms(d1, dm, f0, f1):
    """``(a, b, c)`` of the step's dense output y(θ) = (((a θ + b) θ + c) θ + f0) θ + y0,
    θ ∈ [0, 1] (diffrax's ``Dopri5`` interpolation): ``d1 = y1 − y0`` the step's increment,
    ``dm = Σ C_MID_j k_j`` the middle point's (``y(½) = y0 + dm``), ``f0``, ``f1`` the first
    and last stage increments ``h·f`` (any shape). Written in increments, so that a component
    that does not change in the step (a sampled controller's hold) has ``a = b = c = 0``
    exactly and stays constant to the bit between its samples."""
    a = 2 * (f1 - f0) - 8 * d1 + 16 * dm
    b = 5 * f0 - 3 * f1 + 14 * d1 - 32 * dm
    c = f1 - 4 * f0 - 5 * d1 + 16 * dm
    return a, b, c


def dense_at(coef, th):
    """y(θ) from ``coef = (a, b, c, f0, y0, …)`` (a tuple or a stacked (5 or more, …)
    array; rows after the fifth are ignored)."""
    a, b, c, d, e = coef[:5]
    return (((a * th + b) * th + c) * th + d) * th + e


def stack_breaks(jumps, kinks, dtype):
    """The break times, one row of each kind ``(2, size)`` (jumps, kinks; padded with inf), so
    that the next of each is one reduction (:func:`next_breaks`)."""
    size = max(jumps.shape[0], kinks.shape[0])
    return jnp.stack([jnp.pad(b.astype(dtype), (0, size - b.shape[0]),
                              constant_values=jnp.inf) for b in (jumps, kinks)])


def next_breaks(t, breaks, t1, next_reset=None):
    """``(jn, kn, rn)``: the first jump, kink and reset instant after ``t`` (inf: none before
    ``t1`` for a reset, none at all for the others); ``jn`` includes ``rn`` (a reset is a
    jump). ``breaks`` from :func:`stack_breaks`; ``next_reset(t)`` or None (``rn`` None)."""
    jn, kn = jnp.min(jnp.where(breaks > t, breaks, jnp.inf), axis=1)
    rn = None
    if next_reset is not None:
        rn = next_reset(t)
        rn = jnp.where(rn < t1, rn, jnp.inf)
        jn = jnp.minimum(jn, rn)
    return jn, kn, rn


def after_step(y_next, adv, to_jump, jn, rn, reset, y1):
    """The state a loop carries on with: ``y_next``, or ``reset(jn, y1)`` when the step that
    ``adv``\\ anced ended on the reset instant ``jn == rn`` (``reset`` None: no resets)."""
    if reset is None:
        return y_next
    return jnp.where(adv & to_jump & (jn == rn), reset(jn, y1), y_next)
