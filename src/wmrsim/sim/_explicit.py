"""A compact Dormand–Prince 5(4) loop for one robot: the compiled core of :func:`simulate`.

Why it exists: a single robot's solve is small (a few states, a few hundred steps), so what
a user waits for is the machinery around the arithmetic — tracing and compiling diffrax's
general solve loop (its step-size controller with jump clipping, saving, the event root
finder, equinox's checks) took 2.5–4 s of CPU per model structure; this loop traces in about
a third of the time and compiles in about half (figures in docs/performance.md, measured by
``bench/cold.py``). It does what :func:`~wmrsim.sim.solve` asks of diffrax, for ``dopri5``
only, in while loops (``lax.while_loop``) with no ``cond`` in their bodies (so ``jax.vmap`` of
it costs one step per robot and iteration):

* **Method**: diffrax's Dormand–Prince tableau and its dense output coefficients (the public
  class attributes ``diffrax.Dopri5.tableau`` and ``diffrax.Dopri5.interpolation_cls.c_mid``,
  written out in :mod:`wmrsim.sim._dopri5`, with the dense output, the break points and the
  resets this loop shares with the stacked block's), the stages in a rolled ``fori_loop``
  (the right-hand side is traced and compiled once).
* **Step size**: diffrax's ``PIDController`` defaults as an I controller — error ``e`` the RMS
  over states of ``err / (atol + rtol · max(|y0|, |y1|))``; accept when ``e < 1``; the next step
  ``h · clip(0.9 e^(−1/5), 1, 10)`` after an accepted step and ``h · clip(0.9 e^(−1/5), 0.2,
  0.9)`` after a rejected one; the first step by Hairer's rule (Hairer, Nørsett & Wanner,
  *Solving ODEs I*, §II.4), as diffrax selects it.
* **Break points**: steps end exactly on the kinks of the inputs (first same as last stays
  valid) and one rounding unit before each jump; the step after a jump starts on it with the
  derivative evaluated again (the new input).
* **Output**: every sample time inside an accepted step is interpolated with the method's
  4th-order dense output (as diffrax's ``SaveAt(ts=...)``). For one robot the steps run in
  an inner loop that ends at each step holding a sample, and an outer loop writes the
  samples: the inner loop touches no output buffer, which XLA's CPU runtime then executes
  as a plain sequence of kernels (≈ 30 % less time per step than one loop doing both,
  docs/performance.md). Under ``jax.vmap`` (``batched``) it is one loop, so that the robots
  of a batch do not wait for each other at every sample.
* **Kernels**: a step runs ≈ 60 small XLA kernels (the bookkeeping on scalars, the rolled
  stage loop); the right-hand side's six evaluations are most of the rest of its time.
* **Events** (real-valued ``model.events``, firing when a value crosses from > 0 to ≤ 0): checked
  at the end of each accepted step, which then ends the loop; the crossing time is found once,
  after the loop, on that step's dense output by the Illinois variant of regula falsi
  (:data:`_ROOT_ITERS` iterations, to rounding in practice; every event's search in one loop,
  so that the event function is compiled once), and the run stops there.
* **Blow-up**: a step whose candidate state is not finite is rejected and retried shorter (a
  run whose step shrinks to rounding fails with "step size underflow"); an accepted state at
  or beyond :data:`~wmrsim.sim.outcome.BLOW_UP` stops the run (the guard's event).

The results agree with diffrax's solve to the integration tolerance (same method, same
controller; ``tests/sim/test_explicit.py`` compares step counts, samples and event times), but
not to the last bit: diffrax's loop differs in details of rounding. Not reverse-mode
differentiable (a ``while_loop``); :func:`~wmrsim.sim.solve` stays on diffrax for that.
Forward mode (``jax.jvp``, ``jax.jacfwd``) differentiates the method along the steps it took:
the step-size control carries no derivative.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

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
from .outcome import BLOW_UP, EVENT, RESULTS, SUCCESS

__all__ = ["dopri5_solve", "A_LOWER", "C", "B_ERROR", "C_MID"]

#: (7, 7) stage coefficients: row i gives stage i's increment from stages 0 … i−1
_A = np.zeros((7, 7))
for _i, _row in enumerate(A_LOWER):
    _A[_i + 1, : _i + 1] = _row
_C = np.concatenate([[0.0], C])
_E = np.asarray(B_ERROR)
_CMID = np.asarray(C_MID)
_MAX_STEPS = RESULTS.index("max_steps_reached")
_DT_MIN = RESULTS.index("dt_min_reached")
#: Illinois iterations of an event's root search (each halves the bracket or better)
_ROOT_ITERS = 60


def _comb(w, k):
    """``Σ_j w_j k_j`` over the rows of ``k`` (7, n): a multiply-add XLA fuses (a ``dot`` of a
    (7,) by a (7, n) array is a separate library call on the CPU). ``w`` numpy (its zero
    entries skipped) or a traced (7,) row."""
    if isinstance(w, np.ndarray):
        return sum(float(w[j]) * k[j] for j in range(w.shape[0]) if w[j] != 0.0)
    return jnp.sum(w[:, None] * k, axis=0)


def _rms(v):
    return jnp.sqrt(jnp.mean(v * v))


def _dense(y0, y1, k):
    """Coefficients (5, n) of y(θ) = (((a θ + b) θ + c) θ + k₀) θ + y0, θ ∈ [0, 1]; ``k`` the
    stage increments h·f (7, n)."""
    ymid = y0 + _comb(_CMID, k)
    f0 = k[0]
    a, b, c = dense_terms(y0, y1, ymid, f0, k[-1])
    return jnp.stack([a, b, c, f0, y0])


_at = dense_at


def dopri5_solve(f, g, x0, t0, t1, ts, rtol, atol, jumps, kinks, max_steps: int,
                 n_events: int, reset=None, next_reset=None, batched: bool = False):
    """Integrate ``ẋ = f(t, x)`` from ``(t0, x0)`` to ``t1`` (module docstring).

    ``f(t, x) -> (n,)``; ``g(t, x) -> (n_events,)`` the event values (``n_events`` static, 0:
    none); ``ts`` (m,) sample times in ``[t0, t1]``, increasing; ``jumps``/``kinks`` sorted
    break times padded beyond ``t1`` (at least one entry each). ``reset(t, x) -> x`` and
    ``next_reset(t) -> t_k`` (optional, together): the state is replaced by ``reset(t0, x0)``
    at the start and by ``reset(t_k, x(t_k))`` at each reset time ``t_k < t1``, which is a
    jump (a sampled controller's hold; the step after it re-evaluates the derivative).
    ``batched`` (static): the call is under ``jax.vmap`` (one loop instead of two, the same
    results).
    Returns ``(xs (m, n), t_end, x_end, code, fired (1 + n_events,), steps, accepted,
    rejected)``: samples not reached are ``inf``; ``code`` a
    :data:`~wmrsim.sim.outcome.RESULTS` index; ``fired[0]`` the blow-up guard. The loop body
    has no ``cond``: under ``jax.vmap`` every robot does the work of one step per iteration,
    nothing more (an event's root is searched once, after the loop).
    """
    dtype = x0.dtype
    A, C = (jnp.asarray(v, dtype) for v in (_A, _C))
    n = x0.shape[0]
    m = ts.shape[0]
    none = jnp.zeros((0,), dtype)

    if reset is not None:
        x0 = reset(t0, x0)
    f0 = f(t0, x0)
    scale = atol + jnp.abs(x0) * rtol
    d0, d1 = _rms(x0 / scale), _rms(f0 / scale)
    small = (d0 < 1e-5) | (d1 < 1e-5)
    h0 = jnp.where(small, 1e-6, 0.01 * d0 / jnp.where(small, 1.0, d1))
    f1 = f(t0 + h0, x0 + h0 * f0)
    d2 = _rms((f1 - f0) / scale) / h0
    dmax = jnp.maximum(d1, d2)
    h1 = jnp.where(dmax <= 1e-15, jnp.maximum(1e-6, h0 * 1e-3), (0.01 / dmax) ** 0.2)
    # the step sizes carry no derivative (forward mode differentiates the method at the steps
    # it took; the error norm's √ at a zero error would give 0/0 tangents)
    h_init = jax.lax.stop_gradient(jnp.minimum(100 * h0, h1))

    coef0 = jnp.zeros((5, n), dtype).at[4].set(x0)
    # the samples at t0: the first one at most (the sample times increase from t0 on)
    at_t0 = ts[0] <= t0
    xs0 = jnp.full((m, n), jnp.inf, dtype).at[0].set(jnp.where(at_t0, x0, jnp.inf))
    i0 = at_t0.astype(jnp.int32)

    # the break points, one row of each kind (jumps, kinks), so that the next of each is
    # found by one reduction
    breaks = stack_breaks(jumps, kinks, dtype)

    def body(s):
        t, y, h = s["t"], s["y"], s["h"]
        h = jnp.minimum(h, t1 - t)
        # the next break points after t: step onto a kink, to just before a jump
        jn, kn, rn = next_breaks(t, breaks, t1, next_reset)
        to_jump = t + h >= jn
        h = jnp.where(to_jump, jnp.nextafter(jn, -jnp.inf) - t, h)
        to_kink = ~to_jump & (t + h >= kn)
        h = jnp.where(to_kink, kn - t, h)
        end = jnp.where(h >= t1 - t, t1, t + h)

        def stage(i, k):
            ti = jnp.where(i == 0, t, jnp.where(i == 6, end, t + C[i] * h))
            # (a dynamic_update_slice, not ``k.at[i].set``: no index check kernels)
            return jax.lax.dynamic_update_slice(k, f(ti, y + h * _comb(A[i], k))[None, :],
                                                (i, jnp.zeros((), i.dtype)))

        # stage 0 is the last stage of the previous step (first same as last), except at the
        # start of a step after a jump (the input changed)
        k0 = jnp.zeros((7, n), dtype).at[0].set(s["f"])
        k = jax.lax.fori_loop(jnp.where(s["stale"], 0, 1), 7, stage, k0)
        y1 = y + h * _comb(_A[6], k)
        err = h * _comb(_E, k)
        # a non-finite candidate is a rejected step (as in diffrax: its error is infinite),
        # so the step shrinks; an accepted state at or beyond BLOW_UP ends the run
        # (one reduction for both checks: the max propagates NaN, and a non-finite error
        # makes its RMS non-finite)
        big = jnp.max(jnp.abs(y1))
        e = _rms(err / (atol + rtol * jnp.maximum(jnp.abs(y), jnp.abs(y1))))
        finite = jnp.isfinite(big) & jnp.isfinite(e)
        e = jax.lax.stop_gradient(jnp.where(finite, e, jnp.inf))
        accept = e < 1
        fac = 0.9 * jnp.where(e > 0, e, 1e-300) ** -0.2
        fac = jnp.where(accept, jnp.clip(fac, 1.0, 10.0), jnp.clip(fac, 0.2, 0.9))
        h_next = (h * fac).astype(dtype)
        blow = accept & (big >= BLOW_UP)
        keep = accept & ~blow
        coef = _dense(y, y1, h * k)
        # events: a value > 0 at the start of the step and ≤ 0 at its end
        g1 = g(end, y1) if n_events else none
        cross = keep & (s["g"] > 0) & (g1 <= 0)
        any_ev = jnp.any(cross)
        tb = jnp.where(keep & ~any_ev, end, -jnp.inf)   # samples up to tb are in this step
        steps = s["steps"] + 1
        done_t = keep & ~any_ev & (end >= t1)
        tiny = ~accept & (h_next <= 1e-14 * jnp.maximum(jnp.abs(t), 1.0))
        out_of_steps = (steps >= max_steps) & ~done_t & ~any_ev & ~blow
        stop = done_t | any_ev | blow | tiny | out_of_steps
        code = jnp.where(any_ev | blow, EVENT, jnp.where(
            tiny, _DT_MIN, jnp.where(out_of_steps, _MAX_STEPS, SUCCESS))).astype(jnp.int32)
        adv = keep & ~any_ev
        y_next = jnp.where(adv, y1, y)
        y_next = after_step(y_next, adv, to_jump, jn, rn, reset, y1)  # a sample instant
        return {"t": jnp.where(adv, jnp.where(to_jump, jn, end), t).astype(dtype),
                "y": y_next, "f": jnp.where(adv, k[6], s["f"]),
                "stale": jnp.where(adv, to_jump, s["stale"]),
                "h": jnp.where(adv & (to_jump | to_kink), jnp.maximum(h_next, s["h"]), h_next),
                "g": jnp.where(adv, g1, s["g"]), "ts_next": s["ts_next"], "ta": t, "tb": tb,
                "covers": tb >= s["ts_next"],
                "steps": steps, "acc": s["acc"] + accept.astype(jnp.int32), "go": ~stop,
                "code": code, "blow": blow,
                # the step of an event, for the root search after the loop
                "coef": coef, "h_ev": h, "g1": g1, "cross": cross}

    s0 = {"t": jnp.asarray(t0, dtype), "y": x0, "f": f0, "stale": jnp.asarray(False),
          "h": jnp.asarray(h_init, dtype), "g": g(t0, x0) if n_events else none,
          "ts_next": _next_sample(ts, i0), "ta": jnp.asarray(t0, dtype),
          "tb": jnp.asarray(-jnp.inf, dtype), "covers": jnp.asarray(False),
          "steps": jnp.int32(0), "acc": jnp.int32(0), "go": jnp.asarray(True),
          "code": jnp.int32(SUCCESS), "blow": jnp.asarray(False), "coef": coef0,
          "h_ev": jnp.asarray(1.0, dtype), "cross": jnp.zeros((n_events,), bool)}
    s0["g1"] = s0["g"]                 # the event values at the end of the event's step

    def write(s, xs, i):
        xs, i = _fill(xs, i, ts, s["ta"], s["tb"], s["coef"], s["h_ev"])
        return {"s": {**s, "ts_next": _next_sample(ts, i)}, "xs": xs, "i": i}

    if batched:  # one loop: a step and its samples per iteration
        def segment(o):
            return write(body(o["s"]), o["xs"], o["i"])
    else:
        # Two loops: the inner one takes steps until one holds the next sample (or the run
        # ends), the outer one writes that step's samples. The inner loop, where the time
        # goes, touches only small arrays (no output buffer): XLA's CPU runtime runs such a
        # loop body as a plain sequence of kernels, where one that touches a larger buffer
        # (> 512 bytes) is scheduled as a dependency graph, at a higher cost per kernel.
        # Not under vmap: there the robots of a batch would wait for each other at every
        # sample.
        def segment(o):
            s = jax.lax.while_loop(lambda s: s["go"] & ~s["covers"], body,
                                   {**o["s"], "covers": jnp.asarray(False)})
            return write(s, o["xs"], o["i"])

    o = jax.lax.while_loop(lambda o: o["s"]["go"], segment, {"s": s0, "xs": xs0, "i": i0})
    s = {**o["s"], "xs": o["xs"], "i": o["i"]}
    t_end, x_end, xs = s["t"], s["y"], s["xs"]
    fired = s["blow"][None]
    if n_events:
        # the earliest crossing in the event's step, on its dense output; samples up to it
        cross = s["cross"]
        roots = _crossings(g, s["coef"], s["t"], s["h_ev"], cross, s["g"], s["g1"])
        th = jnp.min(roots)
        any_ev = jnp.any(cross)
        t_ev = s["t"] + th * s["h_ev"]
        xs_ev, _ = _fill(xs, s["i"], ts, s["t"], t_ev, s["coef"], s["h_ev"])
        xs = jnp.where(any_ev, xs_ev, xs)
        t_end = jnp.where(any_ev, t_ev, t_end)
        x_end = jnp.where(any_ev, _at(s["coef"], th), x_end)
        fired = jnp.concatenate([fired, cross & (jnp.arange(n_events) == jnp.argmin(roots))])
    return xs, t_end, x_end, s["code"], fired, s["steps"], s["acc"], s["steps"] - s["acc"]


def _next_sample(ts, i):
    """``ts[i]``, or ``inf`` once every sample is written (``i = len(ts)``)."""
    m = ts.shape[0]
    return jnp.where(i < m, ts[jnp.minimum(i, m - 1)], jnp.inf)


#: Samples written per pass of :func:`_fill`'s loop (most steps hold 0, 1 or 2 samples).
_WINDOW = 8


def _fill(xs, i, ts, ta, tb, coef, h):
    """``(xs, i)`` with the samples ``ts[i:]`` up to ``tb`` written from the dense output
    ``coef`` of the step that starts at ``ta`` with length ``h``; ``i``: the first sample not
    yet written. Windows of :data:`_WINDOW` samples, so a step costs O(window), not O(m)."""
    m, n = xs.shape
    w = min(_WINDOW, m)
    idx = jnp.arange(w)

    def more(st):
        j, _ = st
        return (j < m) & (ts[jnp.minimum(j, m - 1)] <= tb)

    def write(st):
        j, x = st
        j0 = jnp.minimum(j, jnp.int32(m - w))            # the window [j0, j0 + w)
        tw = jax.lax.dynamic_slice(ts, (j0,), (w,))
        new = (j0 + idx >= j) & (tw <= tb)
        th = jnp.clip((tw - ta) / h, 0.0, 1.0)
        vals = _at(coef[:, None, :], th[:, None])
        old = jax.lax.dynamic_slice(x, (j0, jnp.int32(0)), (w, n))
        x = jax.lax.dynamic_update_slice(x, jnp.where(new[:, None], vals, old),
                                         (j0, jnp.int32(0)))
        return j + jnp.sum(new, dtype=jnp.int32), x

    j, xs = jax.lax.while_loop(more, write, (jnp.asarray(i, jnp.int32), xs))
    return xs, j


def _crossings(g, coef, t, h, cross, g0, g1):
    """(n_events,) θ ∈ [0, 1] of each crossing event's root in the step ``[t, t + h]`` on its
    dense output ``coef`` (Illinois regula falsi, :data:`_ROOT_ITERS` iterations); 1 for the
    events that did not cross (never below a crossing's θ). The events' searches run side by
    side in one loop: each iteration evaluates ``g`` at every event's point (``jax.vmap``)
    and keeps each event's own value, so that ``g`` is compiled once, not once per event."""
    def it(_, st):
        a, fa, b, fb, side = st
        c = (a * fb - b * fa) / (fb - fa)
        c = jnp.where(jnp.isfinite(c) & (c > a) & (c < b), c, 0.5 * (a + b))
        fc = jnp.diagonal(jax.vmap(lambda ci: g(t + ci * h, _at(coef, ci)))(c))
        left = fc <= 0        # the crossing is in [a, c]
        na, nfa = jnp.where(left, a, c), jnp.where(left, fa, fc)
        nb, nfb = jnp.where(left, c, b), jnp.where(left, fc, fb)
        # Illinois: halve the value kept twice on the same side
        nfa = jnp.where(left & (side == 1), 0.5 * nfa, nfa)
        nfb = jnp.where(~left & (side == -1), 0.5 * nfb, nfb)
        return na, nfa, nb, nfb, jnp.where(left, jnp.int32(1), jnp.int32(-1))

    zero, one = jnp.zeros_like(g0, coef.dtype), jnp.ones_like(g0, coef.dtype)
    *_, b, _fb, _side = jax.lax.fori_loop(
        0, _ROOT_ITERS, it, (zero, g0, one, g1, jnp.zeros(g0.shape, jnp.int32)))
    return jnp.where(cross, b, 1.0)
