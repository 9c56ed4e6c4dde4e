"""One robot: :func:`simulate`, and :func:`solve` / :func:`solve_dopri5`, its pure JAX cores.

:func:`solve` runs diffrax (every solver; differentiable in reverse mode); :func:`solve_dopri5`
runs ``dopri5`` on wmrsim's compact loop (:mod:`wmrsim.sim._loop`: same method, about half
the compile time; forward mode only). :func:`simulate` uses the latter for ``dopri5``.

``simulate(model, x0, inputs, t_span, params)`` integrates ``ẋ = model.rhs(t, x, u(t), params)``
and returns a :class:`~wmrsim.sim.trajectory.Trajectory`. The work is done by :func:`solve`, a
pure JAX function of ``(x0, inputs, t_span, params)`` that can be used inside ``jax.vmap``
(batches) and ``jax.grad`` (identification). :func:`simulate` compiles it once per model
structure, solver, output grid size and step budget (JAX's ``jit`` cache, keyed on the model's
:meth:`~wmrsim.models.base.Model.structure_key`): new parameter values, initial states or input
values reuse the executable. With :func:`wmrsim.sim.cache.enable_cache` the traced program and
the executable are also kept on disk for the next process.

A run ends early, with ``status = "failed"`` and what was computed up to then, when the state
becomes non-finite or the solver fails (step-size underflow, too many steps); see
:mod:`wmrsim.sim.outcome` for the rules. Diffrax is called with ``throw=False``: a failed run
is a status, never an exception.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .._float64 import with_float64
from ..errors import InputError, shown, suggest
from ..inputs.signals import evaluate, jump_times, kink_times, parse_signal
from ..models.base import Model
from . import cache as _cache
from ._lowering import SCALAR_MIN_SIZE, lowered
from .capabilities import path_of, require
from .outcome import BLOW_UP, EVENT, classify, result_code, solver_message
from .solvers import (
    COMPILER_OPTIONS,
    MAX_OUTPUT_VALUES,
    MAX_STEPS,
    MAX_TIME,
    SolverInfo,
    check_tolerance,
    fixed_steps,
    get_solver,
    make_solver,
)
from .trajectory import Trajectory

__all__ = ["simulate", "solve", "solve_dopri5", "prepare", "check_input_names", "Settings",
           "check_settings"]

#: What the compiled single-robot program returns (the saved programs' outputs, in this
#: order): :func:`solve`'s dict with ``u_end``/``d_end`` as the last rows of ``u``/``derived``
#: (:func:`split_end` makes the dict of :func:`solve` again on the host).
OUT_KEYS = ("derived", "event", "num_accepted_steps", "num_rejected_steps", "num_steps",
            "result", "t_end", "u", "x", "x_end")


def check_input_names(model: Model, inputs) -> None:
    """:class:`InputError` unless ``inputs`` is a mapping with exactly the model's input names
    (an unknown name gets a suggestion; missing names are listed)."""
    if not isinstance(inputs, Mapping):
        raise InputError("expected a mapping of input name → signal", "inputs")
    for k in inputs:
        if k not in model.input_names:
            raise InputError(f"unknown input {k!r}{suggest(k, model.input_names)}; the "
                             f"{model.name} model's inputs are: {', '.join(model.input_names)}",
                             "inputs")
    missing = [n for n in model.input_names if n not in inputs]
    if missing:
        raise InputError(f"missing input(s) {', '.join(missing)}", "inputs")


def prepare(model: Model, x0, inputs, params=None):
    """Validate and order ``x0`` and ``inputs`` by the model's names; check ``params``.

    ``x0``: mapping state name → value (missing states are 0) or a sequence of length n_x.
    ``inputs``: mapping input name → number, :class:`~wmrsim.inputs.signals.Signal` or plain
    data (``{table = ..., interp = ...}``, ``{ramp = ...}``, ``{sine = ...}``); every model input
    must be given. Returns ``(x0 (n_x,) float array, tuple of Signals in the model's input
    order, params)``.
    """
    names = model.state_names
    if isinstance(x0, Mapping):
        for k in x0:
            if k not in names:
                raise InputError(f"unknown state {k!r}{suggest(k, names)}; states: "
                                 f"{', '.join(names)}", "x0")
        x = np.array([float(x0.get(n, 0.0)) for n in names])
    else:
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (len(names),):
            raise InputError(f"expected {len(names)} values ({', '.join(names)}), got "
                             f"{x.shape[0]}", "x0")
    if not np.all(np.isfinite(x)):
        raise InputError(f"initial state {x.tolist()} is not finite", "x0")
    check_input_names(model, inputs)
    u = tuple(parse_signal(inputs[n], f"inputs.{n}") for n in model.input_names)
    p = model.default_params() if params is None else params
    model.validate_params(p)
    return x, u, p


@dataclass(frozen=True)
class Settings:
    """Validated integration settings shared by :func:`simulate` and
    :func:`~wmrsim.sim.simulate_batch` (see :func:`check_settings`)."""

    solver: str
    t0: float
    t1: float
    rtol: float
    atol: float
    dt: float | None
    dt_out: float
    max_steps: int


def check_settings(solver, t_span, rtol, atol, dt, dt_out, max_steps) -> Settings:
    """Check the arguments :func:`simulate` and ``simulate_batch`` share; ``solver`` may be
    ``"auto"`` (resolved later, on the prepared problem). Raises :class:`InputError` naming
    the argument."""
    if solver != "auto":
        get_solver(solver)
    try:
        t0, t1 = (float(t_span[0]), float(t_span[1]))
    except (TypeError, ValueError, IndexError, OverflowError):
        raise InputError(f"expected (t0, t1), got {shown(t_span)}", "t_span") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"expected finite t0 < t1, got ({t0}, {t1})", "t_span")
    if max(abs(t0), abs(t1)) > MAX_TIME:
        raise InputError(f"t_span = ({t0:g}, {t1:g}) s; expected times within ±{MAX_TIME:g} s",
                         "t_span")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or not (
            1 <= max_steps <= MAX_STEPS):
        raise InputError(f"max_steps = {shown(max_steps)}; expected an integer from 1 to "
                         f"{MAX_STEPS}", "max_steps")
    if solver != "auto" and not get_solver(solver).adaptive:
        try:
            ok = dt is not None and math.isfinite(float(dt)) and float(dt) > 0
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise InputError(f"solver {solver!r} has a fixed step: give dt > 0 (got "
                             f"{shown(dt)})", "dt")
        fixed_steps(t0, t1, float(dt), max_steps, "dt")
    rtol, atol = check_tolerance(rtol, "rtol"), check_tolerance(atol, "atol")
    if dt_out is None:
        dt_out = (t1 - t0) / 200 if dt is None else float(dt)
    else:
        try:
            ok = math.isfinite(float(dt_out)) and float(dt_out) > 0
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise InputError(f"dt_out = {shown(dt_out)}; expected a finite number > 0", "dt_out")
    return Settings(solver, t0, t1, rtol, atol, None if dt is None else float(dt),
                    float(dt_out), max_steps)


def _rms_norm(y):
    return jnp.sqrt(jnp.mean(y**2))


def solve(model: Model, x0, inputs, t_span, params, *, ts, solver="dopri5", dt=None,
          rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None, max_steps=100_000,
          batched=False):
    """Pure JAX solve of one robot: a dict of arrays (traceable, vmappable, differentiable).

    ``x0`` (n_x,); ``inputs`` the model's input signals in its input order (a tuple of
    :class:`~wmrsim.inputs.signals.Signal`, e.g. from :func:`prepare`); ``t_span`` ``(t0,
    t1)`` [s]; ``params`` the model's parameter pytree; ``ts`` (n_out,) output times [s]
    within ``t_span``. ``jump_ts``/``step_ts``: times where the inputs jump / kink (the
    step-size controller steps onto them). ``batched`` (static): the call is under
    ``jax.vmap``, see :func:`wmrsim.sim.solvers.make_solver`. Floating point follows the
    caller's JAX setting (``jax.enable_x64`` for float64).

    Returns ``{"x": (n_out, n_x), "u": (n_out, n_u), "derived": (n_out, n_d), "result": int
    (:data:`wmrsim.sim.outcome.RESULTS`), "event": (1 + n_events,) bool (the blow-up guard,
    then the model's events), "t_end", "x_end", "u_end", "d_end" (where the integration
    stopped: ``t1``, an event or a failure), "num_steps", "num_accepted_steps",
    "num_rejected_steps"}``; samples after an early stop are ``inf`` (diffrax's convention).

    Example (``jax.grad`` of a final position with respect to an input)::

        >>> import jax, jax.numpy as jnp
        >>> from wmrsim.inputs import Table
        >>> from wmrsim.models import Unicycle
        >>> m = Unicycle()
        >>> def final_x(v):                       # v: (1,) constant speed [m/s]
        ...     u = (Table(jnp.zeros(1), v), Table(jnp.zeros(1), jnp.zeros(1)))
        ...     out = solve(m, jnp.zeros(3), u, (0.0, 2.0), m.default_params(),
        ...                 ts=jnp.array([2.0]))
        ...     return out["x"][-1, 0]
        >>> with jax.enable_x64(True):
        ...     round(float(jax.grad(final_x)(jnp.array([1.0]))[0]), 9)
        2.0
    """
    import diffrax as dfx

    if model.has_reset:
        require("diffrax", "resets", solver)
    info = get_solver(solver)
    t0, t1 = t_span
    # every sin/cos lowered in a batch, only those of arrays for a single robot (_lowering)
    size = 1 if batched else SCALAR_MIN_SIZE
    rhs, derived, events = (lowered(f, size) for f in (model.rhs, model.derived, model.events))

    def f(t, y, args):
        u, p = args
        return rhs(t, y, evaluate(u, t), p)

    def bad(t, y, args, **kw):
        return jnp.logical_not(jnp.all(jnp.isfinite(y)) & jnp.all(jnp.abs(y) < BLOW_UP))

    conds = [bad]
    for i in range(len(model.event_names)):
        def cond(t, y, args, _i=i, **kw):
            u, p = args
            return events(t, y, evaluate(u, t), p)[_i]

        conds.append(cond)
    if len(conds) > 1:
        import lineax as lx
        import optimistix as optx

        # Newton's linear solve by CG on the normal equations: the default QR lowers to a
        # LAPACK call that jax.export cannot save, which would disable the saved programs for
        # every model with events. Events fire on crossings from > 0 to ≤ 0 only.
        event = dfx.Event(conds, root_finder=optx.Newton(
            rtol=1e-10, atol=1e-10, linear_solver=lx.Normal(lx.CG(rtol=1e-12, atol=1e-30))),
            direction=[False] * len(conds))
    else:
        event = dfx.Event(bad)

    if info.adaptive:
        ctrl = dfx.PIDController(rtol=rtol, atol=atol, norm=_rms_norm)
        if jump_ts is not None or step_ts is not None:
            ctrl = dfx.ClipStepSizeController(ctrl, jump_ts=jump_ts, step_ts=step_ts)
        dt0 = None
    else:
        ctrl = dfx.ConstantStepSize()
        dt0 = dt
    sol = dfx.diffeqsolve(
        dfx.ODETerm(f), make_solver(solver, batched=batched), t0, t1, dt0, jnp.asarray(x0),
        args=(inputs, params), saveat=dfx.SaveAt(ts=ts, t1=True), stepsize_controller=ctrl,
        event=event, max_steps=max_steps, throw=False,
    )
    # With t1=True diffrax stores the final state right after the last sample it reached and
    # pads the rest with inf: after an early stop that entry sits inside the first n_out rows.
    n_out = ts.shape[0]
    on_grid = sol.ts[:n_out] == ts
    xs = jnp.where(on_grid[:, None], sol.ys[:n_out], jnp.inf)
    i_end = jnp.argmax(jnp.where(jnp.isfinite(sol.ts), sol.ts, -jnp.inf))
    t_end, x_end = sol.ts[i_end], sol.ys[i_end]
    if sol.event_mask is None:
        mask = jnp.zeros(len(conds), dtype=bool)
    elif len(conds) > 1:
        mask = jnp.stack([jnp.asarray(m) for m in sol.event_mask])
    else:
        mask = jnp.asarray(sol.event_mask)[None]
    return _outputs(derived, inputs, params, t0, ts, xs, t_end, x_end, {
        "result": result_code(sol.result), "event": mask,
        "num_steps": sol.stats["num_steps"],
        "num_accepted_steps": sol.stats["num_accepted_steps"],
        "num_rejected_steps": sol.stats["num_rejected_steps"]})


def _outputs(derived, inputs, params, t0, ts, xs, t_end, x_end, rest: dict) -> dict:
    """A solve's dict (:func:`solve`) from its samples ``xs`` and end point: the inputs and
    derived quantities at the samples and at the end, with ``rest`` (result, event mask and
    step counts)."""
    # one vmapped evaluation over the samples and the end point (one copy of each function
    # in the program: the derived quantities are often the largest part of a model)
    t_at = jnp.where(jnp.isfinite(t_end), t_end, t0)
    t_all = jnp.concatenate([ts, t_at[None]])
    x_all = jnp.concatenate([xs, x_end[None]])
    # each input over all times, stacked along the last axis: (n_out + 1, n_u) as the program
    # returns it (vmap of the stacked inputs builds (n_u, n_out + 1) and transposes it, and
    # XLA then computes the inputs once for the transpose and once for the derived quantities)
    us = (jnp.stack([jax.vmap(sig)(t_all) for sig in inputs], axis=1) if inputs else
          jnp.zeros((t_all.shape[0], 0), t_all.dtype))
    ds = jax.vmap(lambda t, x, u: derived(t, x, u, params))(t_all, x_all, us)
    return {"x": xs, "u": us[:-1], "derived": ds[:-1], "t_end": t_end, "x_end": x_end,
            "u_end": us[-1], "d_end": ds[-1], **rest}


#: The integer and boolean entries of a solve's dict (no derivative).
_COUNTS = ("result", "event", "num_steps", "num_accepted_steps", "num_rejected_steps")


def solve_dopri5(model: Model, x0, inputs, t_span, params, *, ts, rtol=1e-6, atol=1e-9,
                 jump_ts=None, step_ts=None, max_steps=100_000, batched=False, grad=False):
    """:func:`solve` with ``solver="dopri5"`` on wmrsim's compact Dormand–Prince loop
    (:mod:`wmrsim.sim._loop`, one robot's rules) instead of diffrax's: the same dict, the
    same method and step-size rules, a program several times smaller (compiled in a fraction
    of the time, ≈ 1 µs of overhead per step). Traceable and vmappable; forward-mode differentiable
    (``jax.jvp``/``jax.jacfwd``). ``batched`` (static): the call is under ``jax.vmap``
    (every ``sin``/``cos`` lowered, as in :func:`solve`, and the loop written as one loop
    instead of two: same results).

    ``grad=True`` (static): reverse mode instead (``jax.grad``, ``jax.vjp``), computed from
    forward sensitivities (:func:`wmrsim.sim._sensitivity.forward_vjp`): one tangent per
    scalar of ``x0``, ``inputs`` and ``params`` that the derivative is taken with respect to,
    all in one vectorised pass beside the solve — for a few dozen parameters this compiles
    in a fraction of the time of diffrax's reverse-mode loop (:func:`solve`, better for many
    parameters); forward mode is then not available, and ``t_span``/``ts`` are not
    differentiated (doing so raises).
    Sampled controllers (``model.has_reset``) are differentiated through their holds."""
    if grad:
        from ._sensitivity import forward_vjp

        def core(x, u, p):
            out = solve_dopri5(model, x, u, t_span, p, ts=ts, rtol=rtol, atol=atol,
                               jump_ts=jump_ts, step_ts=step_ts, max_steps=max_steps,
                               batched=batched)
            return ({k: v for k, v in out.items() if k not in _COUNTS},
                    {k: out[k] for k in _COUNTS})

        y, counts = forward_vjp(core, (x0, inputs, params))
        return {**y, **counts}
    from ._loop import ROBOT, ROBOT_VMAP, dopri5_loop

    t0, t1 = t_span
    size = 1 if batched else SCALAR_MIN_SIZE
    rhs, derived, events = (lowered(fn, size) for fn in (model.rhs, model.derived,
                                                          model.events))
    n_ev = len(model.event_names)
    x0 = jnp.asarray(x0)
    dtype = x0.dtype
    far = jnp.full((1,), jnp.inf, dtype)
    jumps = far if jump_ts is None else jnp.concatenate([jnp.asarray(jump_ts, dtype), far])
    kinks = far if step_ts is None else jnp.concatenate([jnp.asarray(step_ts, dtype), far])
    reset = next_reset = None
    if model.has_reset:  # a sampled controller's hold (wmrsim.control): resets at samples
        rst = lowered(model.reset, size)

        def reset(t, y):
            return rst(t, y, evaluate(inputs, t), params)

        def next_reset(t):
            return model.next_reset(t, jnp.asarray(t0, dtype))

    r = dopri5_loop(lambda t, y: rhs(t, y, evaluate(inputs, t), params), x0, t0, t1, ts,
                    rtol, atol, ROBOT_VMAP if batched else ROBOT, max_steps=max_steps,
                    jumps=jumps, kinks=kinks, reset=reset, next_reset=next_reset,
                    g=lambda t, y: events(t, y, evaluate(inputs, t), params), n_events=n_ev)
    xs, t_end, x_end = r["ys"], r["t_end"], r["y_end"]
    code, fired, steps, acc, rej = (r[k] for k in ("code", "fired", "steps", "accepted",
                                                   "rejected"))
    return _outputs(derived, inputs, params, t0, ts, xs, t_end, x_end, {
        "result": code, "event": fired, "num_steps": steps, "num_accepted_steps": acc,
        "num_rejected_steps": rej})


def _run(x0, inputs, params, t0, t1, ts, dt, rtol, atol, jumps, kinks, *, model, solver,
         max_steps, has_jumps, has_kinks):
    if solver == "dopri5":
        out = solve_dopri5(model, x0, inputs, (t0, t1), params, ts=ts, rtol=rtol, atol=atol,
                           jump_ts=jumps if has_jumps else None,
                           step_ts=kinks if has_kinks else None, max_steps=max_steps)
    else:
        out = solve(model, x0, inputs, (t0, t1), params, ts=ts, solver=solver, dt=dt,
                    rtol=rtol, atol=atol, jump_ts=jumps if has_jumps else None,
                    step_ts=kinks if has_kinks else None, max_steps=max_steps)
    # The inputs and derived quantities at the samples and at the end point are one evaluation
    # (_outputs); returned as one array each, its rows as they were computed. Returned as two
    # slices, XLA computes the fused evaluation twice, once per slice (the five-trailer
    # chain's program: 25 % less LLVM code without the copy).
    u_end, d_end = out.pop("u_end"), out.pop("d_end")
    return {**out, "u": jnp.concatenate([out["u"], u_end[None]]),
            "derived": jnp.concatenate([out["derived"], d_end[None]])}


def split_end(out: dict) -> dict:
    """The compiled single-robot program's dict (:data:`OUT_KEYS`, host arrays) as
    :func:`solve` returns it: the last rows of ``u`` (n_out + 1, n_u) and ``derived``
    (n_out + 1, n_d) become ``u_end`` and ``d_end``."""
    u, d = out["u"], out["derived"]
    return {**out, "u": u[:-1], "u_end": u[-1], "derived": d[:-1], "d_end": d[-1]}


#: The compiled single-robot solve: one executable per (model structure, solver, step budget,
#: jump/kink arrays present, argument shapes) in JAX's own ``jit`` cache.
_STATIC = ("model", "solver", "max_steps", "has_jumps", "has_kinks")
_RUN = jax.jit(_run, static_argnames=_STATIC, compiler_options=COMPILER_OPTIONS)
#: The same, to be traced inside another program (the saved programs of
#: :func:`wmrsim.sim.cache.run_saved`, which compile with the same options).
_RUN_NESTED = jax.jit(_run, static_argnames=_STATIC)


def pad_times(times, t1: float) -> np.ndarray:
    """Break points padded with values beyond ``t1`` to a length of 16, 32, 64, … — so that
    inputs with other break points reuse the same compiled program (the padding is never
    reached)."""
    n = 0 if times is None else times.size
    size = 16
    while size < n:
        size *= 2
    pad = t1 + 1.0 + np.arange(size - n, dtype=float)
    return np.concatenate([np.asarray(times if times is not None else [], float), pad])


def output_grid(t0: float, t1: float, dt_out: float, ts=None) -> np.ndarray:
    """The output sample times: ``ts`` checked, or ``t0, t0 + dt_out, …`` plus ``t1``."""
    if ts is not None:
        g = np.asarray(ts, dtype=float)
        if g.size > MAX_OUTPUT_VALUES:
            raise InputError(f"{g.size} sample times; at most {MAX_OUTPUT_VALUES}", "ts")
        if g.ndim != 1 or g.size < 1 or np.any(np.diff(g) <= 0) or g[0] < t0 or g[-1] > t1:
            raise InputError("expected strictly increasing sample times within t_span", "ts")
        return g
    ratio = (t1 - t0) / dt_out
    if not ratio < MAX_OUTPUT_VALUES:
        raise InputError(f"dt_out = {dt_out:g} s over t = {t0:g}…{t1:g} s gives {ratio:.4g} "
                         f"samples; at most {MAX_OUTPUT_VALUES} (samples × columns)", "dt_out")
    n = int(math.floor(ratio + 1e-9)) + 1
    g = t0 + dt_out * np.arange(n)
    if t1 - g[-1] > 1e-9 * max(1.0, abs(t1)):
        g = np.append(g, t1)
    return g


def check_output_size(n_samples: int, model: Model, where: str = "dt_out") -> None:
    """:class:`InputError` naming ``where`` when ``n_samples`` rows of the model's columns
    (states, inputs, derived) exceed :data:`~wmrsim.sim.solvers.MAX_OUTPUT_VALUES`."""
    cols = len(model.state_names) + len(model.input_names) + len(model.derived_names)
    if n_samples * max(cols, 1) > MAX_OUTPUT_VALUES:
        raise InputError(f"{n_samples} output samples × {cols} columns = "
                         f"{n_samples * cols:.4g} numbers; at most {MAX_OUTPUT_VALUES} "
                         f"({MAX_OUTPUT_VALUES * 8 // 10**6} MB per array): sample less often",
                         where)


def break_times(inputs, t0: float, t1: float, info: SolverInfo):
    """``(jumps, kinks)`` padded (:func:`pad_times`) for adaptive solvers, else ``(None,
    None)``."""
    if not info.adaptive:
        return None, None
    return tuple(pad_times(f(inputs, t0, t1), t1) for f in (jump_times, kink_times))


@with_float64
def simulate(model: Model, x0, inputs, t_span, params=None, *, solver: str = "dopri5",
             rtol: float = 1e-6, atol: float = 1e-9, dt: float | None = None,
             dt_out: float | None = None, ts=None, max_steps: int = 100_000) -> Trajectory:
    """Simulate one robot and return its :class:`~wmrsim.sim.trajectory.Trajectory`.

    Parameters
    ----------
    model: a :class:`~wmrsim.models.base.Model` (e.g. ``Unicycle()``).
    x0: initial state, mapping by state name (missing = 0) or (n_x,) sequence.
    inputs: mapping input name → number | :class:`~wmrsim.inputs.signals.Signal` | plain data
        (``{table = [[t, v], ...], interp = ...}``, ``{ramp = ...}``, ``{sine = ...}``).
    t_span: ``(t0, t1)`` in s, t1 > t0.
    params: the model's parameter pytree (default: ``model.default_params()``).
    solver: ``dopri5`` (default), ``tsit5``, ``kvaerno5``, ``euler``, ``rk4``, or ``auto``
        (``kvaerno5`` when a stiffness estimate says an explicit solver would need more than
        10 000 steps, else ``dopri5``; see :mod:`wmrsim.sim.stiffness`; the choice and its
        reasons are in ``stats["solver_choice"]``).
    rtol, atol: tolerances of adaptive solvers (RMS norm over states, as ode45/solve_ivp).
    dt: fixed step of ``euler``/``rk4`` [s] (required for them).
    dt_out: output sample interval [s] (default: t_span/200, at most dt); or ``ts`` explicit.

    Runs in float64 whatever the process's JAX setting (:mod:`wmrsim._float64`). The run never
    raises on a simulation failure: the Trajectory has ``status="failed"``, a message, and the
    samples computed before the failure. Bad arguments raise
    :class:`~wmrsim.errors.InputError`.

    Example
    -------
    >>> from wmrsim import simulate
    >>> from wmrsim.models import Unicycle
    >>> tr = simulate(Unicycle(), {}, {"v": 1.0, "omega": 0.5}, (0.0, 2.0))
    >>> round(float(tr["theta"][-1]), 6)
    1.0
    """
    s = check_settings(solver, t_span, rtol, atol, dt, dt_out, max_steps)
    x, u, p = prepare(model, x0, inputs, params)
    if model.has_reset:
        require(path_of(s.solver), "resets", s.solver)
    choice = None
    if s.solver == "auto":  # explicit unless a stiffness estimate says it would crawl
        from .stiffness import choose_solver

        solver, choice = choose_solver(model, x, u, (s.t0, s.t1), p)
    info = get_solver(solver)
    grid = output_grid(s.t0, s.t1, s.dt_out, ts)
    check_output_size(grid.size, model, "ts" if ts is not None else "dt_out")
    steps = s.max_steps
    if not info.adaptive:  # check_settings refused more steps than max_steps; +2: round-off
        steps = max(steps, fixed_steps(s.t0, s.t1, s.dt, s.max_steps) + 2)
    jumps, kinks = break_times(u, s.t0, s.t1, info)

    tic = time.perf_counter()
    # host arrays, handed to the compiled program as they are (``jnp.asarray`` would compile
    # and run a copy program per shape, ≈ 10 ms each in a fresh process)
    args = (np.asarray(x, dtype=float), u, p, s.t0, s.t1, np.asarray(grid, dtype=float),
            s.dt if s.dt is not None else 0.0, float(s.rtol), float(s.atol),
            np.asarray(jumps, dtype=float) if jumps is not None else None,
            np.asarray(kinks, dtype=float) if kinks is not None else None)
    static = dict(model=model, solver=solver, max_steps=steps, has_jumps=jumps is not None,
                  has_kinks=kinks is not None)
    out = jax.device_get(_cache.run_saved(partial(_RUN, **static), f"{model.name}-{solver}",
                                          (model.structure_key(), solver, steps), args,
                                          OUT_KEYS, type(model),
                                          traced=partial(_RUN_NESTED, **static)))
    out = split_end(out)
    wall = time.perf_counter() - tic
    return trajectory_from_output(model, p, grid, out, info, s.rtol, s.atol, s.dt, wall, steps,
                                  solver_choice=choice)


def trajectory_from_output(model: Model, params, grid, out, info: SolverInfo, rtol, atol, dt,
                           wall: float, max_steps: int | None = None, *,
                           solver_choice: dict | None = None) -> Trajectory:
    """The :class:`Trajectory` of one robot from the arrays of a compiled solve (host side,
    numpy; no engine call): the status rules of :mod:`wmrsim.sim.outcome`, the samples kept up
    to where the run stopped, and — for an event — a last sample exactly at the event."""
    xs, us, ds = (np.asarray(out[k]) for k in ("x", "u", "derived"))
    finite = np.all(np.isfinite(xs), axis=1) & np.all(np.abs(xs) < BLOW_UP, axis=1)
    code = int(out["result"])
    mask = np.atleast_1d(np.asarray(out["event"], dtype=bool))
    status, reason, first = (v.item() for v in classify(code, mask, finite.all()))
    n_ok = int(np.argmin(finite)) if not finite.all() else finite.size
    steps = int(out["num_steps"])
    stats = {
        "solver": info.name,
        "rtol": rtol if info.adaptive else None,
        "atol": atol if info.adaptive else None,
        "dt": dt,
        "num_steps": steps,
        "num_accepted_steps": int(out["num_accepted_steps"]),
        "num_rejected_steps": int(out["num_rejected_steps"]),
        "num_rhs_evals": (steps * info.evals_per_step + (1 if info.first_same_as_last else 0))
        if info.evals_per_step else None,
        "wall_s": wall,
    }
    if solver_choice is not None:
        stats["solver_choice"] = solver_choice
    t_end = float(out["t_end"])
    kept = (f"kept {n_ok} samples up to t = {grid[n_ok - 1]:.6g} s" if n_ok else
            "kept no samples")
    events: list[dict] = []
    if reason == "event":
        x_end = np.asarray(out["x_end"], dtype=float)
        name = model.event_names[first]
        events.append({"name": name, "t": t_end,
                       "state": dict(zip(model.state_names, x_end.tolist()))})
        message = f"event {name!r} at t = {t_end:.6g} s: " + model.event_message(name, t_end,
                                                                               x_end)
        # The trajectory ends exactly at the event.
        if n_ok == 0 or t_end > grid[n_ok - 1]:
            xs = np.vstack([xs[:n_ok], x_end[None]])
            us = np.vstack([us[:n_ok], np.asarray(out["u_end"])[None]])
            ds = np.vstack([ds[:n_ok], np.asarray(out["d_end"])[None]])
            grid = np.concatenate([grid[:n_ok], [t_end]])
            n_ok += 1
    elif reason == "blow_up":
        t_bad = t_end if math.isfinite(t_end) else (grid[n_ok] if n_ok < grid.size else grid[-1])
        message = (f"state became non-finite or exceeded {BLOW_UP:g} at t = {t_bad:.6g} s; "
                   f"{kept}")
    elif reason == "solver":
        at = f" at t = {t_end:.6g} s" if math.isfinite(t_end) else ""
        message = f"solver {info.name} failed{at}: {solver_message(code, max_steps)}"
        if n_ok < grid.size:
            message += f"; {kept}"
    else:
        message = f"integrated to t = {grid[-1]:.6g} s in {steps} steps"
    keep = slice(0, n_ok)
    return Trajectory(
        t=grid[keep], x=xs[keep], u=us[keep], derived=ds[keep],
        state_names=tuple(model.state_names), state_units=tuple(model.state_units),
        input_names=tuple(model.input_names), input_units=tuple(model.input_units),
        derived_names=tuple(model.derived_names), derived_units=tuple(model.derived_units),
        model=model.plant.name, params=model.params_dict(params), stats=stats, status=status,
        message=message, events=tuple(events),
    )


__all__ += ["trajectory_from_output", "output_grid", "pad_times", "break_times", "OUT_KEYS",
            "EVENT", "check_output_size", "split_end"]
