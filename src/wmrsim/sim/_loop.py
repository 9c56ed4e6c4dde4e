"""The integration loop: Dormand–Prince 5(4) for one robot or a stacked block of robots.

Every ``dopri5`` solve of wmrsim runs :func:`dopri5_loop`: :func:`~wmrsim.sim.simulate` (one
robot), a batch's ``method = "vmap"`` (the same under ``jax.vmap``) and ``method = "stacked"``
(a block of robots as one system, state ``(n_x, B)``). One ``lax.while_loop`` takes steps; what
a block needs that one robot does not is a handful of static :class:`Rules`, read once at
trace time:

================ ================================== =========================================
rule             one robot (:data:`ROBOT`)          block (:func:`block_rules`)
================ ================================== =========================================
``norm``         RMS over the states                max over robots of each one's RMS (every
                                                    robot keeps its own tolerance)
``pcoeff``,      I control (0, 1): diffrax's        PI control (0.4, 0.3): fewer steps for a
``icoeff``       ``PIDController`` defaults         block paced by its stiffest robot
``first_step``   Hairer's estimate (None)           0.01, as diffrax's loop takes it there
``end_ulps``     0: the last step is clipped to     100: a step that ends within 100 ulp of
                 ``t1``                             ``t1`` ends on it (diffrax's rule)
``freeze``       False: a non-finite step is        True: a robot's components that are not
                 rejected; a state beyond           finite or beyond ``BLOW_UP`` become NaN,
                 ``BLOW_UP`` stops the run          the other robots go on
``output``       ``"split"``: steps in an inner     ``"one"``: a step and its samples per
                 loop, samples in an outer one      iteration; ``"ends"``: y(t0), y(t1) only
``sums``         ``"traced"``: a stage's state      ``"diffrax"``: each row's terms written
                 from its row of weights, traced    out in diffrax's order (the same bits)
================ ================================== =========================================

The block's rules are diffrax's loop on the same block: without break points, the same steps
and states bit for bit (``tests/sim/test_loop_block.py``). One robot's are what diffrax does
for a bare ODE term, with the same results to the tolerance (``tests/sim/test_loop_one_robot.py``).
Events (one robot only: a block checks them at its samples and re-runs who fired alone) and
the output grid are the loop's arguments.

A step, in order (:func:`dopri5_loop`'s ``body``):

1. **Break points**: the step ends exactly on the next kink of the inputs, or one rounding
   unit before the next jump (a sampled controller's instant is a jump); the step after a jump
   starts on it with the derivative evaluated again (the new input). The step size proposed
   before the clipping is kept for the step after it.
2. **Stages**: a rolled loop over the seven stages (the right-hand side is traced and compiled
   once), each stage's state summed from the stages before it by ``sums``; the first stage
   is the last one of the step before (first same as last) except on the first step and
   after a jump.
3. **Error and control**: error ``err / (atol + rtol · max(|y0|, |y1|))`` under ``norm``,
   infinite where not finite; accept when < 1; the next step ``h · clip(0.9 e^(−(p+i)/5)
   e_prev^(p/5), 1, 10)`` after an accepted step and ``clip(…, 0.2, 0.9)`` after a rejected one.
   A rejected step shorter than ``1e-14 · max(|t|, 1)`` ends the run ("dt_min_reached").
4. **Events** (``n_events > 0``; a value crossing from > 0 to ≤ 0): checked at the end of
   each accepted step, which then ends the loop; the crossing is located once, after the loop,
   on that step's dense output (Illinois regula falsi, :data:`_ROOT_ITERS` iterations).
5. **Output**: the samples inside the accepted step, from the method's 4th-order dense output
   (diffrax's ``Dopri5`` interpolation, in increments so that a component that does not move
   stays constant to the bit; a sample at the step's end is its end state itself), written
   :data:`_WINDOW` at a time (one at a time in a block, where a sample is a whole
   ``(n_x, B)`` slice). ``"split"`` runs the steps in an inner
   loop that ends at each step holding a sample: a loop body that touches no output buffer runs
   on XLA's CPU runtime as a plain sequence of kernels, ≈ 30 % faster per step
   (bench/NOTES.md) — not under ``jax.vmap``, where the robots would wait for each other at
   every sample.
6. **Resets**: a sampled controller's state is reset at the start and at each of its
   instants (``reset``, ``next_reset``).

The loop body has no ``cond`` on traced values: under ``jax.vmap`` every robot does one step's
work per iteration. Not reverse-mode differentiable (a ``while_loop``; the solve differentiates
it by forward sensitivities, :mod:`wmrsim.sim._sensitivity`); forward mode differentiates the
method along the steps it took: the step-size control carries no derivative.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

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

__all__ = ["Rules", "ROBOT", "ROBOT_VMAP", "block_rules", "dopri5_loop", "rms", "ulps_below"]

_MAX_STEPS = RESULTS.index("max_steps_reached")
_DT_MIN = RESULTS.index("dt_min_reached")
#: The error order of Dormand–Prince 5(4) in the step-size controller.
_ORDER = 5
#: Illinois iterations of an event's root search (each halves the bracket or better).
_ROOT_ITERS = 60
#: Samples written per pass of the output loop for one robot (most steps hold 0, 1 or 2).
_WINDOW = 8


def rms(r):
    """The RMS of ``r`` over all its entries: one robot's error norm."""
    return jnp.sqrt(jnp.mean(r * r))


@dataclass(frozen=True)
class Rules:
    """What differs between one robot's solve and a block's (the table of the module
    docstring); static, part of the compiled program.

    ``norm(r) -> scalar`` of the scaled error ``r`` (the state's shape); ``pcoeff``,
    ``icoeff`` the PI controller's coefficients; ``first_step`` [s] or None (Hairer's
    estimate); ``end_ulps``: 0 clips the last step to ``t1``, ``k > 0`` ends a step on ``t1``
    once it reaches within ``k`` ulp of it; ``freeze``: blown-up components become NaN
    instead of stopping the run; ``output``: ``"split"``, ``"one"`` or ``"ends"``; ``sums``:
    how a stage's state is summed from the stages before it, ``"traced"`` (its tableau row
    as a traced weight vector: the same few kernels for every stage, ≈ 10 % less time per
    step of one robot, ``bench/step_floor.py``) or ``"diffrax"`` (the row's nonzero terms
    written out in diffrax's order, a branch per row: a block's states bit for bit
    diffrax's)."""

    norm: Callable = rms
    pcoeff: float = 0.0
    icoeff: float = 1.0
    first_step: float | None = None
    end_ulps: int = 0
    freeze: bool = False
    output: str = "split"
    sums: str = "traced"

    def __post_init__(self):
        for key, value, allowed in (("output", self.output, ("split", "one", "ends")),
                                    ("sums", self.sums, ("traced", "diffrax"))):
            if value not in allowed:
                raise ValueError(f"Rules.{key} = {value!r}; expected one of {allowed}")
        if self.end_ulps < 0 or (self.first_step is not None and not self.first_step > 0):
            raise ValueError(f"Rules: end_ulps = {self.end_ulps!r} must be ≥ 0 and "
                             f"first_step = {self.first_step!r} None or > 0")


#: One robot's rules (:func:`~wmrsim.sim.simulate`).
ROBOT = Rules()
#: One robot's rules under ``jax.vmap`` (a batch's ``method = "vmap"``): one loop.
ROBOT_VMAP = Rules(output="one")


def block_rules(norm, pcoeff: float, icoeff: float, endpoints: bool) -> Rules:
    """A stacked block's rules: ``norm`` over the block, diffrax's PI controller
    ``(pcoeff, icoeff)``, its first step (0.01) and end-of-span rule (100 ulp), frozen
    robots; the samples (``endpoints`` False) or the end points only."""
    return Rules(norm=norm, pcoeff=pcoeff, icoeff=icoeff, first_step=0.01, end_ulps=100,
                 freeze=True, output="ends" if endpoints else "one", sums="diffrax")


def _dot(coeffs, fs):
    """``Σ_j a_j f_j`` over the nonzero ``a_j`` (in order: the sums diffrax's Dopri5 forms)."""
    acc = None
    for a, f in zip(coeffs, fs):
        if a != 0.0:
            acc = a * f if acc is None else acc + a * f
    return acc


def dopri5_loop(f, y0, t0, t1, ts, rtol, atol, rules: Rules, *, max_steps: int, jumps=None,
                kinks=None, reset=None, next_reset=None, g=None, n_events: int = 0):
    """Integrate ``ẏ = f(t, y)`` from ``(t0, y0)`` to ``t1`` under ``rules`` (module docstring).

    ``f(t, y) -> y.shape``: ``y`` is ``(n,)`` for one robot, ``(n_x, B)`` for a block;
    ``ts`` (m,) increasing sample times in ``[t0, t1]`` [s] (with ``output = "ends"`` the
    samples are ``y(t0), y(t1)``); ``rtol``, ``atol`` the tolerances; ``max_steps`` (static)
    the step budget. ``jumps``/``kinks``: sorted break times of the inputs padded beyond
    ``t1``, or None. ``reset(t, y) -> y`` and ``next_reset(t) -> t_k`` (optional, together): the
    state becomes ``reset(t0, y0)`` at the start and ``reset(t_k, y(t_k))`` at each reset time
    ``t_k < t1``, which is a jump (a sampled controller's hold). ``g(t, y) -> (n_events,)``:
    terminating events (``n_events`` static, 0: none; one robot only).

    Returns a dict: ``"ys"`` (m, *y.shape) the samples (``inf`` where not reached),
    ``"t_end"``, ``"y_end"`` where the run ended (an event's root, or where it stopped),
    ``"code"`` a :data:`~wmrsim.sim.outcome.RESULTS` index, ``"fired"`` (1 + n_events,) bools
    (the blow-up guard, then the events), ``"steps"``, ``"accepted"``, ``"rejected"``.
    """
    dtype = y0.dtype
    t0, t1 = jnp.asarray(t0, dtype), jnp.asarray(t1, dtype)
    rtol, atol = jnp.asarray(rtol, dtype), jnp.asarray(atol, dtype)
    ts = jnp.asarray(ts, dtype)
    norm = rules.norm
    c1 = (rules.icoeff + rules.pcoeff) / _ORDER
    c2 = -rules.pcoeff / _ORDER
    one = jnp.ones((), dtype)
    none = jnp.zeros((0,), dtype)
    split = rules.output == "split"
    ends = rules.output == "ends"
    dense = not ends or n_events > 0
    floor = ulps_below(t1, rules.end_ulps) if rules.end_ulps else None

    if reset is not None:
        y0 = reset(t0, y0)
    if rules.first_step is None:
        # Hairer's estimate (Hairer, Nørsett & Wanner, Solving ODEs I, §II.4), as diffrax
        # selects it for a bare ODE term; the derivative at t0 is the first step's stage 0
        f_start = f(t0, y0)
        scale = atol + jnp.abs(y0) * rtol
        d0, d1 = norm(y0 / scale), norm(f_start / scale)
        small = (d0 < 1e-5) | (d1 < 1e-5)
        h0 = jnp.where(small, 1e-6, 0.01 * d0 / jnp.where(small, 1.0, d1))
        d2 = norm((f(t0 + h0, y0 + h0 * f_start) - f_start) / scale) / h0
        dmax = jnp.maximum(d1, d2)
        h1 = jnp.where(dmax <= 1e-15, jnp.maximum(1e-6, h0 * 1e-3), (0.01 / dmax) ** 0.2)
        # the step sizes carry no derivative (forward mode differentiates the method at the
        # steps it took; the error norm's √ at a zero error would give 0/0 tangents)
        h_init = jax.lax.stop_gradient(jnp.minimum(100 * h0, h1))
        stale = jnp.asarray(False)
    else:
        f_start, h_init, stale = jnp.zeros_like(y0), rules.first_step, jnp.asarray(True)

    breaks = jumps is not None or kinks is not None or reset is not None
    far = jnp.full((1,), jnp.inf, dtype)
    bks = stack_breaks(far if jumps is None else jnp.asarray(jumps, dtype),
                       far if kinks is None else jnp.asarray(kinks, dtype), dtype)
    m = ts.shape[0]
    window = 1 if rules.freeze else min(_WINDOW, m)
    rows = len(A_LOWER) + 1                                   # the seven stages
    A = np.zeros((rows, rows))
    for i, row in enumerate(A_LOWER):
        A[i + 1, : i + 1] = row
    A = jnp.asarray(A, dtype)

    def stages(tprev, tnext, y, f0, stale):
        """The seven derivatives ``(7, *y.shape)`` of one step and the new state (the last
        stage's): a loop over the stages, each one's state a branch of its own."""
        h = tnext - tprev
        k0 = jnp.zeros((rows,) + y.shape, dtype).at[0].set(f0)
        written = [lambda k: y] + [
            lambda k, row=row: y + h * _dot(row, [k[j] for j in range(len(row))])
            for row in A_LOWER]
        times = jnp.asarray((0.0,) + C[:-1], dtype)

        def stage(i, c):
            k, _ = c
            if rules.sums == "diffrax":
                yi = jax.lax.switch(i, written, k)
            else:   # the row's weights, traced: one sum for every stage
                yi = y + h * jnp.sum(A[i].reshape((rows,) + (1,) * y.ndim) * k, axis=0)
            ti = jnp.where(i == rows - 1, tnext, tprev + times[i] * h)
            return jax.lax.dynamic_update_index_in_dim(k, f(ti, yi), i, 0), yi

        return jax.lax.fori_loop(jnp.where(stale, 0, 1), rows, stage, (k0, y))

    def body(s):
        tprev, tnext, y = s["tprev"], s["tnext"], s["y"]
        jn = rn = None
        if breaks:
            hp = tnext - tprev                                   # the controller's proposal
            jn, kn, rn = next_breaks(tprev, bks, t1, next_reset)
            to_jump = tnext >= jn
            tnext = jnp.where(to_jump, jnp.nextafter(jn, -jnp.inf), tnext)
            to_kink = ~to_jump & (tnext >= kn)
            tnext = jnp.where(to_kink, kn, tnext)
        h = tnext - tprev
        k, y1 = stages(tprev, tnext, y, s["f"], s["stale"])
        fs = [k[j] for j in range(rows)]
        err = h * _dot(B_ERROR, fs)
        if rules.freeze:
            # a robot's components that blew up become NaN (the robot is frozen); its error
            # is then NaN, which the block's norm leaves out
            y1 = jnp.where(jnp.abs(y1) < BLOW_UP, y1, jnp.nan)
            err = jnp.where(jnp.isnan(err), jnp.inf, err)
            y1c = jnp.where(jnp.any(jnp.isnan(y1)), y, y1)
            e = norm(err / (atol + jnp.maximum(jnp.abs(y), jnp.abs(y1c)) * rtol))
            blow = jnp.asarray(False)
        else:
            # a non-finite candidate is a rejected step (its error is infinite), so the step
            # shrinks; an accepted state at or beyond BLOW_UP ends the run (one reduction for
            # both checks: the max propagates NaN)
            big = jnp.max(jnp.abs(y1))
            e = norm(err / (atol + jnp.maximum(jnp.abs(y), jnp.abs(y1)) * rtol))
            e = jnp.where(jnp.isfinite(big) & jnp.isfinite(e), e, jnp.inf)
        e = jax.lax.stop_gradient(e)
        accept = e < 1
        inv = 1 / e
        factor = 0.9 * inv**c1
        if c2:
            factor = factor * s["inv"] ** c2
        factor = jnp.clip(factor, jnp.where(accept, 1.0, 0.2), jnp.where(accept, 10.0, 0.9))
        dt = (h * factor).astype(dtype)
        inv = jnp.where((inv == 0) | jnp.isinf(inv), one, inv)
        if not rules.freeze:
            blow = accept & (big >= BLOW_UP)
        keep = accept & ~blow

        # events: a value > 0 at the start of the step and ≤ 0 at its end
        g1 = g(tnext, y1) if n_events else none
        cross = keep & (s["g"] > 0) & (g1 <= 0)
        any_ev = jnp.any(cross)
        adv = keep & ~any_ev                                     # the run goes on from y1

        nt0 = jnp.where(adv, tnext, tprev)
        if breaks:
            dt = jnp.where(adv & (to_jump | to_kink), jnp.maximum(dt, hp), dt)
            nt0 = jnp.where(adv & to_jump, jn, nt0)
        tp = jnp.minimum(nt0, t1)
        nt1 = tp + dt
        if floor is None:
            tn = jnp.minimum(nt1, t1)
        else:   # diffrax's end-of-span rule
            tn = jnp.where(nt1 > floor, jnp.where(adv, t1, tp + 0.5 * (t1 - tp)), nt1)

        steps = s["steps"] + 1
        done_t = adv & (tp >= t1)
        tiny = ~accept & (dt <= 1e-14 * jnp.maximum(jnp.abs(tprev), 1.0))
        out_of_steps = (steps >= max_steps) & ~done_t & ~any_ev & ~blow
        stop = done_t | any_ev | blow | tiny | out_of_steps
        code = jnp.where(any_ev | blow, EVENT, jnp.where(
            tiny, _DT_MIN, jnp.where(out_of_steps, _MAX_STEPS, SUCCESS))).astype(jnp.int32)
        y_next = jnp.where(adv, y1, y)
        if breaks:  # a sample instant: the state after the hold's update
            y_next = after_step(y_next, adv, to_jump, jn, rn, reset, y1)
        out = {**s, "tprev": tp, "tnext": tn, "y": y_next,
               "f": jnp.where(adv, fs[-1], fs[0]),
               "stale": jnp.where(adv, to_jump, False) if breaks else jnp.asarray(False),
               "inv": jnp.where(adv, inv, s["inv"]), "steps": steps,
               "acc": s["acc"] + accept.astype(jnp.int32), "go": ~stop, "code": code,
               "blow": blow | s["blow"], "g": jnp.where(adv, g1, s["g"]), "g1": g1,
               "cross": cross}
        if dense:
            # samples up to tb are in this step; the step's dense output (and an event's)
            tb = jnp.where(adv, tnext, -jnp.inf)
            out.update(ta=tprev, tb=tb, h=h, covers=tb >= s["ts_next"],
                       coef=_dense(y, y1, [h * fj for fj in fs]))
        return out

    s0 = {"tprev": t0, "tnext": jnp.minimum(t0 + h_init, t1).astype(dtype), "y": y0,
          "f": f_start, "stale": stale, "inv": one, "steps": jnp.int32(0),
          "acc": jnp.int32(0), "go": jnp.asarray(True), "code": jnp.int32(SUCCESS),
          "blow": jnp.asarray(False), "g": g(t0, y0) if n_events else none,
          "cross": jnp.zeros((n_events,), bool)}
    s0["g1"] = s0["g"]                   # the event values at the end of the event's step
    at_t0 = ts[0] <= t0                  # the first sample at most is at t0
    i0 = at_t0.astype(jnp.int32)
    if dense:
        s0.update(ta=t0, tb=jnp.asarray(-jnp.inf, dtype), h=one, covers=jnp.asarray(False),
                  coef=jnp.zeros((6,) + y0.shape, dtype).at[4:].set(y0),
                  ts_next=_next_sample(ts, i0))
    # the samples, inf until written (none with "ends": the output is y(t0), y(t1))
    ys0 = jnp.full(((0 if ends else m),) + y0.shape, jnp.inf, dtype)
    if not ends:
        ys0 = ys0.at[0].set(jnp.where(at_t0, y0, jnp.inf))

    def write(s, ys, i):
        ys, i = _fill(ys, i, ts, s["ta"], s["tb"], s["coef"], s["h"], window)
        return {"s": {**s, "ts_next": _next_sample(ts, i)}, "ys": ys, "i": i}

    if ends:
        s = jax.lax.while_loop(lambda s: s["go"], body, s0)
        ys, i = jnp.stack([y0, s["y"]]), None
    else:
        if split:
            def segment(o):
                s = jax.lax.while_loop(lambda s: s["go"] & ~s["covers"], body,
                                       {**o["s"], "covers": jnp.asarray(False)})
                return write(s, o["ys"], o["i"])
        else:
            def segment(o):
                return write(body(o["s"]), o["ys"], o["i"])
        o = jax.lax.while_loop(lambda o: o["s"]["go"], segment, {"s": s0, "ys": ys0, "i": i0})
        s, ys, i = o["s"], o["ys"], o["i"]

    t_end, y_end = s["tprev"], s["y"]
    fired = s["blow"][None]
    if n_events:
        # the earliest crossing in the event's step, on its dense output; samples up to it
        cross = s["cross"]
        roots = _crossings(g, s["coef"], s["tprev"], s["h"], cross, s["g"], s["g1"])
        th = jnp.min(roots)
        any_ev = jnp.any(cross)
        t_ev = s["tprev"] + th * s["h"]
        if not ends:
            ys_ev, _ = _fill(ys, i, ts, s["tprev"], t_ev, s["coef"], s["h"], window,
                             at_end=False)
            ys = jnp.where(any_ev, ys_ev, ys)
        t_end = jnp.where(any_ev, t_ev, t_end)
        y_end = jnp.where(any_ev, dense_at(s["coef"], th), y_end)
        fired = jnp.concatenate([fired, cross & (jnp.arange(n_events) == jnp.argmin(roots))])
    return {"ys": ys, "t_end": t_end, "y_end": y_end, "code": s["code"], "fired": fired,
            "steps": s["steps"], "accepted": s["acc"], "rejected": s["steps"] - s["acc"]}


def _dense(y0, y1, k):
    """``(6, *y.shape)``: the coefficients ``a, b, c, f0, y0`` of the step's dense output
    (:func:`~wmrsim.sim._dopri5.dense_terms`) and its end state ``y1`` (a sample at the
    step's end is ``y1`` itself); ``k`` the seven stage increments ``h·f``."""
    a, b, c = dense_terms(y1 - y0, _dot(C_MID, k), k[0], k[-1])
    return jnp.stack([a, b, c, k[0], y0, y1])


def _next_sample(ts, i):
    """``ts[i]``, or ``inf`` once every sample is written (``i = len(ts)``)."""
    m = ts.shape[0]
    return jnp.where(i < m, ts[jnp.minimum(i, m - 1)], jnp.inf)


def _fill(ys, i, ts, ta, tb, coef, h, window: int, at_end: bool = True):
    """``(ys, i)`` with the samples ``ts[i:]`` up to ``tb`` written from the dense output
    ``coef`` of the step that starts at ``ta`` with length ``h``; ``i``: the first sample not
    yet written; ``at_end``: ``tb`` is the step's end, where a sample is its end state
    ``coef[5]`` (not when ``tb`` is an event's root). ``window`` samples per pass, so a step
    costs O(window), not O(m)."""
    m = ys.shape[0]
    w = window
    idx = jnp.arange(w)
    zeros = (jnp.int32(0),) * (ys.ndim - 1)
    bcast = (w,) + (1,) * (ys.ndim - 1)
    h = jnp.where(h == 0, 1.0, h)

    def more(st):
        j, _ = st
        return (j < m) & (ts[jnp.minimum(j, m - 1)] <= tb)

    def write(st):
        j, x = st
        j0 = jnp.minimum(j, jnp.int32(m - w))            # the window [j0, j0 + w)
        tw = jax.lax.dynamic_slice(ts, (j0,), (w,))
        new = (j0 + idx >= j) & (tw <= tb)
        th = jnp.clip((tw - ta) / h, 0.0, 1.0)
        vals = dense_at(coef[:, None], th.reshape(bcast))
        if at_end:   # a sample at the step's end is the step's state itself
            vals = jnp.where((tw == tb).reshape(bcast), coef[5][None], vals)
        old = jax.lax.dynamic_slice(x, (j0,) + zeros, (w,) + x.shape[1:])
        x = jax.lax.dynamic_update_slice(x, jnp.where(new.reshape(bcast), vals, old),
                                         (j0,) + zeros)
        return j + jnp.sum(new, dtype=jnp.int32), x

    j, ys = jax.lax.while_loop(more, write, (jnp.asarray(i, jnp.int32), ys))
    return ys, j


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
        fc = jnp.diagonal(jax.vmap(lambda ci: g(t + ci * h, dense_at(coef, ci)))(c))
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


def ulps_below(t, k: int):
    """``k`` applications of equinox's ``prevbefore`` to the scalar ``t`` (``nextafter(t,
    −inf)``, except that the number before 0 is ``−tiny``, the smallest normal number), in a
    few integer operations on the bits: a normal ``t > 0`` steps down the positive numbers
    (``bits(t) − k``; past +0 to ``−tiny`` and beyond), ``±0`` goes to ``−tiny`` and then
    ``k − 1`` further, a ``t < 0`` goes ``k`` steps towards −inf (``−(bits(|t|) + k)``). The
    same value as the ``k`` steps written out wherever those steps stay among the normal
    numbers (``tests/sim/test_loop_block.py``; closer to zero, XLA's programs flush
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
