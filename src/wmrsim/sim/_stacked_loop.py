"""The stacked batch's Dormand–Prince loop: diffrax's rules for a block, in one while loop.

:func:`wmrsim.sim.stacked.solve_stacked` integrates a block of robots, state ``(n_x, B)``, as one
system. For ``dopri5`` it runs this loop instead of diffrax's general ``diffeqsolve``: the same
method and the same step-size rules, so on inputs without break points the same steps and the
same states, in a program without equinox's checks, the event and jump machinery and the
progress meter, and with the right-hand side in it once: the stages are a rolled loop (below),
so the program traces in half the time of the stages written out (a sixth of diffrax's loop's)
and XLA compiles it in half the time (docs/batch.md).
Exactly:

* **Method**: Dormand–Prince 5(4) with diffrax's tableau (:mod:`wmrsim.sim._dopri5`'s
  literals, checked against diffrax bit for bit; the dense output, break points and resets
  are that module's too, shared with the single-robot loop), first same as last. The seven
  stages are one loop over a ``(7, n_x, B)`` buffer of derivatives, each stage's state
  summed over its row's nonzero coefficients in a branch of its own (the same sums, in the
  same order, as
  the tests' unrolled Dopri5 writes out, ``tests/sim/_staged_dopri5.py``: the same bits);
  the first stage, the derivative at the start, is evaluated only on the first step and
  after a jump, otherwise it is the last stage of the step before. A new state component
  that is not finite or has ``|y| ≥ BLOW_UP`` becomes NaN (the robot is frozen).
* **First step**: ``0.01`` (in the units of ``t``), as diffrax's loop takes it (its
  ``PIDController`` applies Hairer's estimate only to a bare ``ODETerm``, and ``diffeqsolve``
  wraps the term).
* **Step size**: diffrax's ``PIDController(pcoeff, icoeff)`` — error scaled by
  ``atol + rtol · max(|y0|, |y1|)`` (``y1`` replaced by ``y0`` everywhere once any component is
  NaN, as diffrax does), its norm ``norm`` (the stacked :func:`~wmrsim.sim.stacked.max_rms_norm`);
  a NaN error counts as infinite; accept when the norm is < 1; factor
  ``0.9 · e^(−(p+i)/5) · e_prev^(p/5)`` clipped to [1, 10] after an accepted step and
  [0.2, 0.9] after a rejected one; the last step ends on ``t1`` when it reaches within 100
  ulp of it (diffrax's rule).
* **Break points** of the inputs (``jumps``, ``kinks``): a step ends exactly on a kink, or one
  rounding unit before a jump, and the step after a jump starts on it with the derivative
  evaluated again (the new input) — the single-robot loop's rule (``_explicit.py``), not
  diffrax's clipping controller: not the same steps as diffrax there, the same accuracy.
* **Resets** (a sampled controller's hold): the sample instants are jumps; at each one every
  robot's state is reset, as in the single-robot loop.
* **Output**: ``ts`` interpolated with diffrax's 4th-order dense output of Dormand–Prince, or
  with ``endpoints`` only ``y(t0)`` and ``y(t1)``; samples never reached are inf.

Without break points the results are diffrax's loop's on the same block, bit for bit at the
end points, and the steps the same; with them the same accuracy against tight solves
(``tests/sim/test_stacked_loop.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._dopri5 import (
    A_LOWER,
    B_ERROR,
    C_MID,
    C,
    after_step,
    dense_at,
    dense_terms,
    next_breaks,
    stack_breaks,
)
from .outcome import BLOW_UP, RESULTS, SUCCESS

__all__ = ["stacked_dopri5", "ulps_below"]

_MAX_STEPS = RESULTS.index("max_steps_reached")
#: the error order of Dormand–Prince 5(4) in diffrax's controller
_ORDER = 5


def _dot(coeffs, fs):
    """``Σ_j a_j f_j`` over the nonzero ``a_j``."""
    acc = None
    for a, f in zip(coeffs, fs):
        if a != 0.0:
            acc = a * f if acc is None else acc + a * f
    return acc


def stacked_dopri5(f, y0, t0, t1, ts, rtol, atol, *, norm, pcoeff: float, icoeff: float,
                   max_steps: int, endpoints: bool, jumps=None, kinks=None, reset=None,
                   next_reset=None):
    """Integrate ``ẏ = f(t, y)`` for a block ``y0`` (n_x, B) from ``t0`` to ``t1`` (module doc).

    ``f(t, y) -> (n_x, B)``; ``ts`` (m,) increasing output times in ``[t0, t1]`` (ignored when
    ``endpoints``: then the outputs are ``y(t0), y(t1)``); ``norm((n_x, B)) -> scalar``.
    Returns ``(ys (m, n_x, B), code, steps, accepted, rejected)``: ``code`` a
    :data:`~wmrsim.sim.outcome.RESULTS` index (success, or ``max_steps`` steps taken).
    ``jumps``/``kinks``: sorted break times of the inputs (padded beyond ``t1``) or None: a
    step ends exactly on the next kink, or one rounding unit before the next jump, after which
    the next step starts on the jump with the derivative evaluated again (the new input); the
    step size proposed before the clipping is kept for the step after it.
    ``reset(t, y) -> y`` and ``next_reset(t) -> t_k`` (optional, together; a sampled
    controller's hold, the same instants for every robot of the block): the block's state is
    replaced by ``reset(t0, y0)`` at the start and by ``reset(t_k, y(t_k))`` at each reset time
    ``t_k < t1``, which is a jump — the rule of the single-robot loop
    (:func:`wmrsim.sim._explicit.dopri5_solve`).
    """
    dtype = y0.dtype
    t0 = jnp.asarray(t0, dtype)
    t1 = jnp.asarray(t1, dtype)
    rtol = jnp.asarray(rtol, dtype)
    atol = jnp.asarray(atol, dtype)
    c1 = (icoeff + pcoeff) / _ORDER
    c2 = -pcoeff / _ORDER

    # the first step: 0.01 (the time unit's hundredth), which is what diffrax's PIDController
    # takes inside diffeqsolve (its Hairer estimate applies to a bare ODETerm only, and
    # diffeqsolve wraps the term)
    tnext = jnp.minimum(t0 + 0.01, t1)

    # diffrax: a step that reaches within 100 ulp of t1 ends on t1
    floor = ulps_below(t1, 100)

    m = ts.shape[0]
    ys0 = jnp.full((0 if endpoints else m,) + y0.shape, jnp.inf, dtype)
    one = jnp.ones((), dtype)

    if reset is not None:
        y0 = reset(t0, y0)
    breaks = jumps is not None or kinks is not None or reset is not None
    far = jnp.full((1,), jnp.inf, dtype)
    bks = stack_breaks(far if jumps is None else jnp.asarray(jumps, dtype),
                       far if kinks is None else jnp.asarray(kinks, dtype), dtype)

    def stages(tprev, tnext, y, f_start, stale):
        """The seven derivatives of one step, ``(7, n_x, B)``, and the last stage's state
        (the new state): a loop over the stages, so that the right-hand side is compiled once,
        each stage's state summed over its row's nonzero coefficients as written out (a
        branch per stage); the first stage, ``f(tprev, y)``, is evaluated only when
        ``stale`` (the first step, or after a jump in the inputs), else it is ``f_start``."""
        h = tnext - tprev
        k0 = jnp.zeros((len(A_LOWER) + 1,) + y.shape, dtype).at[0].set(f_start)
        sums = [lambda k: y] + [
            lambda k, row=row: y + h * _dot(row, [k[j] for j in range(len(row))])
            for row in A_LOWER]
        times = jnp.asarray((0.0,) + C[:-1], dtype)

        def stage(i, c):
            k, _ = c
            yi = jax.lax.switch(i, sums, k)
            ti = jnp.where(i == len(A_LOWER), tnext, tprev + times[i] * h)
            return jax.lax.dynamic_update_index_in_dim(k, f(ti, yi), i, 0), yi

        k, yi = jax.lax.fori_loop(jnp.where(stale, 0, 1), len(A_LOWER) + 1, stage, (k0, y))
        return [k[j] for j in range(len(A_LOWER) + 1)], yi

    def body(s):
        tprev, tnext, y = s["tprev"], s["tnext"], s["y"]
        if breaks:
            hp = tnext - tprev                           # the controller's proposal
            jn, kn, rn = next_breaks(tprev, bks, t1, next_reset)
            to_jump = tnext >= jn
            tnext = jnp.where(to_jump, jnp.nextafter(jn, -jnp.inf), tnext)
            to_kink = ~to_jump & (tnext >= kn)
            tnext = jnp.where(to_kink, kn, tnext)
        h = tnext - tprev
        # the first step and the step after a jump (the stored derivative belongs to the old
        # input) evaluate the derivative at their start
        fs, yi = stages(tprev, tnext, y, s["f"], s["stale"])
        f_start = fs[0]
        y1 = jnp.where(jnp.abs(yi) < BLOW_UP, yi, jnp.nan)       # freeze what blew up
        err = h * _dot(B_ERROR, fs)
        err = jnp.where(jnp.isnan(err), jnp.inf, err)
        y1c = jnp.where(jnp.any(jnp.isnan(y1)), y, y1)
        e = norm(err / (atol + jnp.maximum(jnp.abs(y), jnp.abs(y1c)) * rtol))
        keep = e < 1
        inv = jax.lax.stop_gradient(1 / e)
        factor = jnp.clip(0.9 * inv**c1 * s["inv"] ** c2, jnp.where(keep, 1.0, 0.2),
                          jnp.where(keep, 10.0, 0.9))
        dt = h * factor
        inv = jnp.where((inv == 0) | jnp.isinf(inv), one, inv)
        nt0 = jnp.where(keep, tnext, tprev)
        if breaks:
            dt = jnp.where(keep & (to_jump | to_kink), jnp.maximum(dt, hp), dt)
            nt0 = jnp.where(keep & to_jump, jn, nt0)
        nt1 = nt0 + dt
        tp = jnp.minimum(nt0, t1)
        tn = jnp.where(nt1 > floor, jnp.where(keep, t1, tp + 0.5 * (t1 - tp)), nt1)
        ys, i = s["ys"], s["i"]
        if not endpoints:
            ys, i = _save(ys, i, ts, keep, tprev, tnext, y, y1, h, fs)
        y_next = jnp.where(keep, y1, y)
        if breaks:  # a sample instant: the state after the hold's update
            y_next = after_step(y_next, keep, to_jump, jn, rn, reset, y1)
        out = {"tprev": tp, "tnext": tn, "y": y_next,
               "f": jnp.where(keep, fs[-1], f_start),
               "inv": jnp.where(keep, inv, s["inv"]),
               "steps": s["steps"] + 1, "acc": s["acc"] + keep.astype(jnp.int32),
               "ys": ys, "i": i}
        out["stale"] = jnp.where(keep, to_jump, False) if breaks else jnp.asarray(False)
        return out

    s0 = {"tprev": t0, "tnext": tnext, "y": y0, "f": jnp.zeros_like(y0), "inv": one,
          "steps": jnp.int32(0), "acc": jnp.int32(0), "ys": ys0, "i": jnp.int32(0),
          "stale": jnp.asarray(True)}
    s = jax.lax.while_loop(lambda s: (s["tprev"] < t1) & (s["steps"] < max_steps), body, s0)
    code = jnp.where(s["tprev"] < t1, _MAX_STEPS, SUCCESS).astype(jnp.int32)
    # endpoints: the start and the state the loop ended with (diffrax's SaveAt(t0, t1))
    ys = jnp.stack([y0, s["y"]]) if endpoints else s["ys"]
    return ys, code, s["steps"], s["acc"], s["steps"] - s["acc"]


def ulps_below(t, k: int):
    """``k`` applications of equinox's ``prevbefore`` to the scalar ``t`` (``nextafter(t,
    −inf)``, except that the number before 0 is ``−tiny``, the smallest normal number), in a
    few integer operations on the bits: a normal ``t > 0`` steps down the positive numbers
    (``bits(t) − k``; past +0 to ``−tiny`` and beyond), ``±0`` goes to ``−tiny`` and then
    ``k − 1`` further, a ``t < 0`` goes ``k`` steps towards −inf (``−(bits(|t|) + k)``). The
    same value as the ``k`` steps written out wherever those steps stay among the normal
    numbers (``tests/sim/test_stacked_loop.py``; closer to zero, XLA's programs flush
    subnormals to zero and the two can differ, both within a few ``k`` subnormal units of
    ``−tiny``). Written out, the 100 steps of the end-of-span rule cost 0.1–0.3 s of a small
    block program's compile."""
    dtype = t.dtype
    itype = jnp.int64 if dtype == jnp.float64 else jnp.int32
    tiny = jax.lax.bitcast_convert_type(jnp.asarray(jnp.finfo(dtype).tiny, dtype), itype)

    def neg(bits):
        return -jax.lax.bitcast_convert_type(bits, dtype)

    b = jax.lax.bitcast_convert_type(jnp.abs(t), itype)      # ordered like |t|
    down = jnp.where(b >= k, jax.lax.bitcast_convert_type(b - k, dtype), neg(tiny + k - 1 - b))
    other = jnp.where(t == 0, neg(tiny + k - 1), neg(b + k))
    return jnp.where(t > 0, down, other)


def _save(ys, i, ts, keep, ta, tb, y0, y1, h, fs):
    """The samples ``ts[i:]`` up to ``tb`` of an accepted step ``[ta, tb]``, from diffrax's
    dense output of Dormand–Prince (``Dopri5.interpolation_cls``)."""
    m = ts.shape[0]
    k = [h * fj for fj in fs]
    f0 = k[0]
    a, b, c = dense_terms(y0, y1, y0 + _dot(C_MID, k), f0, k[-1])

    def more(st):
        j, _ = st
        return keep & (j < m) & (ts[jnp.minimum(j, m - 1)] <= tb)

    def write(st):
        j, out = st
        th = (ts[j] - ta) / jnp.where(tb == ta, 1.0, tb - ta)
        val = dense_at((a, b, c, f0, y0), th)
        return j + 1, jax.lax.dynamic_update_index_in_dim(out, val, j, 0)

    i, ys = jax.lax.while_loop(more, write, (i, ys))
    return ys, i

