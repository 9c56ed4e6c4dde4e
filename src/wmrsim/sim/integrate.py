"""The compiled simulation core: :func:`simulate` on diffrax.

``simulate(model, x0, inputs, t_span, params)`` integrates ``ẋ = model.rhs(t, x, u(t), params)``
and returns a :class:`~wmrsim.trajectory.Trajectory`. The work is done by :func:`solve`, a pure
jax function of ``(x0, inputs, params)`` that can be used inside ``jax.vmap`` (batches) and
``jax.grad`` (identification); it is compiled once per model structure, solver and output grid
shape — new parameter values, initial states or input values reuse the executable, and JAX's
persistent cache (see :mod:`wmrsim._jax`) reuses it across processes.

A run ends early, with ``status = "failed"`` and what was computed up to then, when the state
becomes non-finite or the solver fails (step-size underflow, too many steps). Diffrax is called
with ``throw=False`` and its result code is checked here (``throw=True`` would add a host
callback that stops the executable from being cached).
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections.abc import Mapping
from functools import cache, lru_cache, partial
from pathlib import Path

import numpy as np

from ..errors import InputError, suggest
from ..inputs.signals import evaluate, jump_times, kink_times, parse_signal
from ..models.base import Model
from . import _jax
from .solvers import get_solver, make_solver
from .trajectory import Trajectory, atomic_write_bytes

__all__ = ["simulate", "solve", "prepare"]

#: diffrax's ``RESULTS.successful`` code (checked by the tests; avoids importing diffrax to
#: read a result that was loaded from the cache).
SUCCESS_CODE = 0

#: Ceiling on |state| past which a run is declared diverged (treated like a non-finite state).
BLOW_UP = 1e12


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
    """Validate and order ``x0`` and ``inputs`` by the model's names.

    ``x0``: mapping state name → value (missing states are 0) or a sequence of length n_x.
    ``inputs``: mapping input name → number, :class:`~wmrsim.inputs.Table` or file spec
    (``{table = ..., interp = ...}``); every model input must be given.
    Returns ``(x0 (n_x,) float array, tuple of Tables, params)``.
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
    sig = tuple(parse_signal(inputs[n], f"inputs.{n}") for n in model.input_names)
    p = model.default_params() if params is None else params
    model.validate_params(p)
    return x, sig, p


def _rms_norm(y):
    import jax.numpy as jnp

    return jnp.sqrt(jnp.mean(y**2))


@cache
def _compiled(model: Model, solver: str, n_out: int, has_jumps: bool, max_steps: int,
              has_kinks: bool = False):
    """One jit-compiled solve per (model structure, solver, grid size, jumps?, kinks?,
    max_steps)."""
    jax = _jax.setup()
    fn = partial(solve, model, solver=solver, max_steps=max_steps)

    def run(x0, signals, params, t0, t1, ts, dt, rtol, atol, jumps, kinks):
        return fn(x0, signals, params, t0, t1, ts, dt=dt, rtol=rtol, atol=atol,
                  jump_ts=jumps if has_jumps else None, step_ts=kinks if has_kinks else None)

    return jax.jit(run)


_EXPORTED: dict[str, object] = {}
_OUT_KEYS = ("derived", "event", "num_accepted_steps", "num_rejected_steps", "num_steps",
             "result", "stopped_by_event", "t_end", "u", "x", "x_end")


def _run_cached(model: Model, solver: str, max_steps: int, args: tuple) -> dict:
    """Run the compiled solve, reusing a traced program saved on disk when possible.

    Tracing diffrax costs about a second per process; the traced program (StableHLO, via
    :mod:`jax.export`) is saved in the cache folder keyed by the model structure, solver,
    argument shapes and library versions, and the persistent compilation cache then skips the
    XLA compile too. Without a cache folder this is a plain ``jax.jit`` call.
    """
    jax = _jax.setup()
    has_jumps, has_kinks = args[-2] is not None, args[-1] is not None
    fn = _compiled(model, solver, int(args[5].shape[0]), has_jumps, max_steps, has_kinks)
    folder = _jax.cache_dir()
    if folder is None:
        return fn(*args)
    leaves, tdef = jax.tree_util.tree_flatten(args)
    sig = [(tuple(np.shape(v)), str(np.asarray(v).dtype) if not hasattr(v, "dtype") else
            str(v.dtype)) for v in leaves]
    code = _code_fingerprint(type(model))
    if code is None:  # model code with no source file: a stale program could not be detected
        return fn(*args)
    key_src = repr((type(model).__qualname__, _model_key(model), solver,
                    max_steps, str(tdef), sig, _versions(), code, jax.default_backend(),
                    os.environ.get("EQX_ON_ERROR", "")))
    key = hashlib.sha256(key_src.encode()).hexdigest()[:32]
    if key not in _EXPORTED:
        from jax import export

        path = folder / "exported" / f"{type(model).name}-{solver}-{key}.bin"
        exp = None
        if path.exists():
            try:
                exp = export.deserialize(bytearray(path.read_bytes()))
            except Exception:  # a stale or corrupt entry is rebuilt
                exp = None
        if exp is None:
            def flat(*lv):
                out = fn(*jax.tree_util.tree_unflatten(tdef, lv))
                return tuple(out[k] for k in _OUT_KEYS)

            try:
                exp = export.export(jax.jit(flat))(*leaves)
                atomic_write_bytes(path, bytes(exp.serialize()))
            except Exception:  # export unsupported for this program: plain jit
                _EXPORTED[key] = None
                return fn(*args)
        # jit once around the imported program: calling ``exp.call`` directly re-dispatches
        # (milliseconds) on every call.
        _EXPORTED[key] = jax.jit(exp.call)
    call = _EXPORTED[key]
    if call is None:
        return fn(*args)
    return dict(zip(_OUT_KEYS, call(*leaves)))


def _model_key(model: Model):
    k = getattr(model, "_key", None)
    return k() if callable(k) else repr(model)


@lru_cache(maxsize=1)
def _package_fingerprint() -> str:
    """Hash of wmrsim's own source files: an edited checkout never reuses a stale program."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


@cache
def _code_fingerprint(cls: type) -> str | None:
    """Hash of the code a traced program of model class ``cls`` depends on, or None.

    The package's files plus the source files of every :class:`Model` class in ``cls``'s MRO
    defined outside the package (a user's or a test's model). None when such a class has no
    readable source file (defined in an interactive session): its programs are not saved.
    """
    import inspect

    h = hashlib.sha256(_package_fingerprint().encode())
    root = Path(__file__).resolve().parents[1]
    for c in cls.__mro__:
        if not (isinstance(c, type) and issubclass(c, Model)):
            continue
        try:
            f = Path(inspect.getsourcefile(c) or "").resolve()
            if root in f.parents:
                continue
            h.update(f.read_bytes())
        except (TypeError, OSError):
            return None
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def _versions() -> tuple:
    from importlib.metadata import version

    return tuple(version(p) for p in ("jax", "jaxlib", "diffrax", "equinox", "wmrsim"))


def solve(model: Model, x0, signals, params, t0, t1, ts, *, solver="dopri5", dt=None,
          rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None, max_steps=100_000,
          batched=False):
    """Pure jax solve: returns a dict of arrays (traceable, vmappable, differentiable).

    Returns ``{"x": (n_out, n_x), "u": (n_out, n_u), "derived": (n_out, n_d), "result": int,
    "event": bool, "num_steps", "num_accepted_steps", "num_rejected_steps", "t_end"}``;
    ``t_end`` is the time the integration reached (``t1``, or where it stopped early); samples
    after an early stop are ``inf`` (diffrax's convention). ``batched`` (static): the call is
    under ``jax.vmap``, see :func:`wmrsim.solvers.make_solver`.
    """
    _jax.setup()
    import diffrax as dfx
    import jax
    import jax.numpy as jnp

    info = get_solver(solver)

    def f(t, y, args):
        sig, p = args
        return model.rhs(t, y, evaluate(sig, t), p)

    def bad(t, y, args, **kw):
        return jnp.logical_not(jnp.all(jnp.isfinite(y)) & jnp.all(jnp.abs(y) < BLOW_UP))

    conds = [bad]
    for i in range(len(model.event_names)):
        def cond(t, y, args, _i=i, **kw):
            sig, p = args
            return model.events(t, y, evaluate(sig, t), p)[_i]

        conds.append(cond)
    if len(conds) > 1:
        import lineax as lx
        import optimistix as optx

        # Newton's linear solve by CG on the normal equations: the default QR lowers to a
        # LAPACK call that jax.export cannot save, which would disable the program cache for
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
        args=(signals, params), saveat=dfx.SaveAt(ts=ts, t1=True), stepsize_controller=ctrl,
        event=event, max_steps=max_steps, throw=False,
    )
    # With t1=True diffrax stores the final state right after the last sample it reached and
    # pads the rest with inf: after an early stop that entry sits inside the first n_out rows.
    n_out = ts.shape[0]
    on_grid = sol.ts[:n_out] == ts
    xs = jnp.where(on_grid[:, None], sol.ys[:n_out], jnp.inf)
    i_end = jnp.argmax(jnp.where(jnp.isfinite(sol.ts), sol.ts, -jnp.inf))
    t_end, x_end = sol.ts[i_end], sol.ys[i_end]
    us = jax.vmap(lambda t: evaluate(signals, t))(ts)
    ds = jax.vmap(lambda t, x, u: model.derived(t, x, u, params))(ts, xs, us)
    return {
        "x": xs, "u": us, "derived": ds, "result": sol.result._value,
        "event": (jnp.stack([jnp.asarray(m) for m in sol.event_mask]) if len(conds) > 1
                  else jnp.asarray(sol.event_mask)[None]) if sol.event_mask is not None
        else jnp.zeros(len(conds), dtype=bool),
        "x_end": x_end,
        "stopped_by_event": sol.result == dfx.RESULTS.event_occurred,
        "num_steps": sol.stats["num_steps"],
        "num_accepted_steps": sol.stats["num_accepted_steps"],
        "num_rejected_steps": sol.stats["num_rejected_steps"],
        "t_end": t_end,
    }


def _pad_times(times, t1: float) -> np.ndarray:
    """Break points padded with values beyond ``t1`` to a length of 16, 32, 64, …"""
    n = 0 if times is None else times.size
    size = 16
    while size < n:
        size *= 2
    pad = t1 + 1.0 + np.arange(size - n, dtype=float)
    return np.concatenate([np.asarray(times if times is not None else [], float), pad])


def _grid(t0, t1, dt_out, ts):
    if ts is not None:
        g = np.asarray(ts, dtype=float)
        if g.ndim != 1 or g.size < 1 or np.any(np.diff(g) <= 0) or g[0] < t0 or g[-1] > t1:
            raise InputError("expected strictly increasing sample times within t_span", "ts")
        return g
    n = int(math.floor((t1 - t0) / dt_out + 1e-9)) + 1
    g = t0 + dt_out * np.arange(n)
    if t1 - g[-1] > 1e-9 * max(1.0, abs(t1)):
        g = np.append(g, t1)
    return g


def simulate(model: Model, x0, inputs, t_span, params=None, *, solver: str = "dopri5",
             rtol: float = 1e-6, atol: float = 1e-9, dt: float | None = None,
             dt_out: float | None = None, ts=None, max_steps: int = 100_000) -> Trajectory:
    """Simulate one robot and return its :class:`~wmrsim.trajectory.Trajectory`.

    Parameters
    ----------
    model: a :class:`~wmrsim.models.base.Model` (e.g. ``Unicycle()``).
    x0: initial state, mapping by state name (missing = 0) or (n_x,) sequence.
    inputs: mapping input name → number | ``Table`` | ``{table=[[t, v], ...], interp=...}``.
    t_span: ``(t0, t1)`` in s, t1 > t0.
    params: the model's parameter pytree (default: ``model.default_params()``).
    solver: ``dopri5`` (default), ``tsit5``, ``kvaerno5``, ``euler``, ``rk4``, or ``auto``
        (``kvaerno5`` when a stiffness estimate says an explicit solver would need more than
        10 000 steps, else ``dopri5``; see :mod:`wmrsim.solver_choice`; the choice and its
        reasons are in ``stats["solver_choice"]``).
    rtol, atol: tolerances of adaptive solvers (RMS norm over states, as ode45/solve_ivp).
    dt: fixed step of ``euler``/``rk4`` [s] (required for them).
    dt_out: output sample interval [s] (default: t_span/200, at most dt); or ``ts`` explicit.

    The run never raises on a simulation failure: the Trajectory has ``status="failed"``, a
    message, and the samples computed before the failure. Bad arguments raise
    :class:`~wmrsim.errors.InputError`.

    Example
    -------
    >>> from wmrsim import simulate
    >>> from wmrsim.models import Unicycle
    >>> tr = simulate(Unicycle(), {}, {"v": 1.0, "omega": 0.5}, (0.0, 2.0))
    >>> round(float(tr["theta"][-1]), 6)
    1.0
    """
    choice = None
    if solver == "auto":  # explicit unless a stiffness estimate says it would crawl
        from .stiffness import choose_solver

        solver, choice = choose_solver(model, x0, inputs, t_span, params)
    info = get_solver(solver)
    try:
        t0, t1 = (float(t_span[0]), float(t_span[1]))
    except (TypeError, ValueError, IndexError):
        raise InputError(f"expected (t0, t1), got {t_span!r}", "t_span") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"expected finite t0 < t1, got ({t0}, {t1})", "t_span")
    if not info.adaptive:
        if dt is None or not (float(dt) > 0) or not math.isfinite(float(dt)):
            raise InputError(f"solver {solver!r} has a fixed step: give dt > 0 (got {dt!r})",
                             "dt")
    for nm, v in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{nm} = {v!r}; expected a number > 0", nm)
    if dt_out is None:
        dt_out = (t1 - t0) / 200 if dt is None else float(dt)
    elif not (float(dt_out) > 0):
        raise InputError(f"dt_out = {dt_out!r}; expected > 0", "dt_out")
    if not isinstance(max_steps, int) or max_steps < 1:
        raise InputError(f"max_steps = {max_steps!r}; expected a positive integer", "max_steps")
    x, sig, p = prepare(model, x0, inputs, params)
    grid = _grid(t0, t1, float(dt_out), ts)
    if not info.adaptive:
        nsteps = (t1 - t0) / float(dt)
        max_steps = max(max_steps, int(math.ceil(nsteps)) + 2)
    if info.adaptive:
        # Padded to a power-of-two length past t1, so tables with other break points reuse the
        # same compiled program (the padding is never reached).
        jumps, kinks = (_pad_times(f(sig, t0, t1), t1) for f in (jump_times, kink_times))
    else:
        jumps = kinks = None

    jax = _jax.setup()
    import jax.numpy as jnp

    tic = time.perf_counter()
    args = (jnp.asarray(x), sig, p, t0, t1, jnp.asarray(grid),
            float(dt) if dt is not None else 0.0, float(rtol), float(atol),
            jnp.asarray(jumps) if jumps is not None else None,
            jnp.asarray(kinks) if kinks is not None else None)
    out = jax.device_get(_run_cached(model, solver, max_steps, args))
    wall = time.perf_counter() - tic
    traj = _to_trajectory(model, p, grid, out, info, rtol, atol, dt, wall, max_steps, sig)
    if choice is not None:
        traj.stats["solver_choice"] = choice
    return traj


def _at(model, p, signals, t, x):
    """Inputs and derived quantities at one (t, x), eagerly (for an event's final sample)."""
    import jax.numpy as jnp

    u = evaluate(signals, jnp.asarray(t))
    return u, model.derived(jnp.asarray(t), jnp.asarray(x), u, p)


def _to_trajectory(model, p, grid, out, info, rtol, atol, dt, wall,
                   max_steps=None, signals=()) -> Trajectory:
    xs, us, ds = (np.asarray(out[k]) for k in ("x", "u", "derived"))
    finite = np.all(np.isfinite(xs), axis=1) & np.all(np.abs(xs) < BLOW_UP, axis=1)
    code = int(out["result"])
    stopped_by_event = bool(out["stopped_by_event"])
    ok_code = code == SUCCESS_CODE or stopped_by_event
    mask = np.atleast_1d(np.asarray(out["event"], dtype=bool))
    event = bool(mask[0])  # the blow-up guard
    fired = [n for n, m in zip(model.event_names, mask[1:]) if m]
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
    t_end = float(out["t_end"])
    kept = (f"kept {n_ok} samples up to t = {grid[n_ok - 1]:.6g} s" if n_ok else
            "kept no samples")
    # Order matters: after a solver failure (e.g. max_steps) the unreached samples are inf
    # too, which must not be reported as a blow-up.
    events: list[dict] = []
    if fired and ok_code:
        x_end = np.asarray(out["x_end"], dtype=float)
        name = fired[0]
        events.append({"name": name, "t": t_end,
                       "state": dict(zip(model.state_names, x_end.tolist()))})
        status = "event"
        message = f"event {name!r} at t = {t_end:.6g} s: " + model.event_message(name, t_end,
                                                                               x_end)
        # The trajectory ends exactly at the event.
        if n_ok == 0 or t_end > grid[n_ok - 1]:
            t_ev = np.asarray([t_end])
            xs = np.vstack([xs[:n_ok], x_end[None]])
            u_end, d_end = (np.asarray(a) for a in _at(model, p, signals, t_end, x_end))
            us = np.vstack([us[:n_ok], u_end[None]])
            ds = np.vstack([ds[:n_ok], d_end[None]])
            grid = np.concatenate([grid[:n_ok], t_ev])
            n_ok += 1
    elif event or (ok_code and not finite.all()):
        status = "failed"
        t_bad = t_end if math.isfinite(t_end) else (grid[n_ok] if n_ok < grid.size else grid[-1])
        message = (f"state became non-finite or exceeded {BLOW_UP:g} at t = {t_bad:.6g} s; "
                   f"{kept}")
    elif not ok_code:
        status = "failed"
        at = f" at t = {t_end:.6g} s" if math.isfinite(t_end) else ""
        message = f"solver {info.name} failed{at}: {_result_message(code, max_steps)}"
        if n_ok < grid.size:
            message += f"; {kept}"
    else:
        status, message = "success", f"integrated to t = {grid[-1]:.6g} s in {steps} steps"
    keep = slice(0, n_ok)
    return Trajectory(
        t=grid[keep], x=xs[keep], u=us[keep], derived=ds[keep],
        state_names=tuple(model.state_names), state_units=tuple(model.state_units),
        input_names=tuple(model.input_names), input_units=tuple(model.input_units),
        derived_names=tuple(model.derived_names), derived_units=tuple(model.derived_units),
        model=model.name, params=model.params_dict(p), stats=stats, status=status,
        message=message, events=tuple(events),
    )


def _result_message(code: int, max_steps: int | None = None) -> str:
    import diffrax as dfx

    limit = f"max_steps = {max_steps}" if max_steps is not None else "max_steps"
    for name in ("max_steps_reached", "singular", "breakdown", "dt_min_reached",
                 "event_occurred", "nonlinear_max_steps_reached", "nonlinear_divergence"):
        r = getattr(dfx.RESULTS, name, None)
        if r is not None and r._value == code:
            return {
                "max_steps_reached": f"too many steps ({limit}); raise max_steps, or the "
                                     "problem may be stiff — try solver = \"kvaerno5\"",
                "dt_min_reached": "step size underflow",
            }.get(name, name.replace("_", " "))
    return f"result code {code}"

