"""A block of robots as one system: the stacked solve, its compiled programs and the blocks.

:func:`solve_stacked` integrates ``B`` robots of one model structure as ONE diffrax system with
state ``(n_x, B)``: the right-hand side is ``vmap`` of the model's ``batch_rhs`` over the robot
axis inside one ``ODETerm``, so every stage is one vectorised array operation. The step-size
controller's error norm is the **maximum over robots of each robot's RMS** error
(:func:`max_rms_norm`), so every robot keeps the accuracy ``rtol``/``atol`` it would have alone.
All robots of a block take the same steps. ``kvaerno5`` works the same way: its Newton (chord)
iteration solves the block's ``n_x × n_x`` systems robot by robot
(:class:`wmrsim.sim._blockdiag.BlockDiagonalLU`).

A robot whose state leaves the finite range is **frozen**: its components become NaN, the
error norm ignores it, and the stacked pass marks it; terminating events are checked at the
output samples. :func:`wmrsim.sim.simulate_batch` re-runs every marked robot alone
(:func:`solve_vmapped`, ``jax.vmap`` of :func:`wmrsim.sim.solve`). :func:`run_blocks` cuts a
batch into blocks of fixed robot indices and dispatches them to the devices;
:func:`difficulty` and :func:`group_order` put robots of similar stiffness into the same
blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

from .._float64 import with_float64
from ._block import block_rhs
from ._block import has_batch as _has_batch
from ._loop import block_rules, dopri5_loop
from ._lowering import lowered
from .integrate import solve, solve_dopri5
from .outcome import BLOW_UP, SUCCESS, result_code
from .solvers import get_solver, make_solver
from .stiffness import power_iteration_fn

__all__ = ["solve_stacked", "solve_vmapped", "max_rms_norm", "run_blocks", "group_order",
           "difficulty", "index_tree", "Axes", "DEFAULT_BLOCK", "VMAP_BLOCK", "PI_COEFFS",
           "PILOT_FRACTION", "PILOT_MAX_STEPS", "program", "block_solve", "spmd", "run_calls",
           "robot_specs", "ROBOT_AXIS", "breaks_before"]

#: Default robots per stacked block (docs/batch.md: 256 ran the 10,000-robot one-wheel batch
#: 15–20 % faster than 1024, its blocks' state and stage values staying in the cores' caches,
#: and its steps, sorted into smaller blocks, 4 % fewer).
DEFAULT_BLOCK = 256
#: Default robots per vmapped block.
VMAP_BLOCK = 4096
#: (pcoeff, icoeff) of the stacked solve's step-size controller (see solve_stacked).
PI_COEFFS = (0.4, 0.3)


def max_rms_norm(r):
    """Error norm of a stacked block ``r`` (n_x, n_block): max over robots of each robot's RMS.

    ``r`` is the error scaled by ``atol + rtol |y|``. Robots whose RMS is not finite are left
    out: a frozen robot (state NaN) has a NaN column, and a robot about to blow up can have an
    infinite one (diffrax turns a NaN error into inf) — neither may hold the others back. One
    case is different: when no robot is finite and some are infinite, the step itself failed
    (diffrax marks a failed implicit step, whose Newton iteration diverged, with an infinite
    error for every robot), and the norm is inf so that the step is rejected and retried
    smaller. A block of frozen robots only (all NaN) counts 0.
    """
    rms = jnp.sqrt(jnp.mean(r**2, axis=0))
    finite = jnp.isfinite(rms)
    worst = jnp.max(jnp.where(finite, rms, 0.0))
    failed = ~jnp.any(finite) & jnp.any(jnp.isinf(rms))
    return jnp.where(failed, jnp.inf, worst)


def solve_stacked(model, x0, inputs, input_axes, t_span, params, param_axes, *, ts,
                  solver="dopri5", dt=None, rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None,
                  max_steps=100_000, endpoints=False, diffrax_method=None):
    """Pure JAX solve of a block of robots as ONE system (traceable; module docstring).

    ``x0``: (n_x, B) initial states (robots along the last axis); ``inputs``/``params``:
    pytrees whose leaves with axis 0 in ``input_axes``/``param_axes`` carry a leading robot
    axis (B, ...); ``t_span`` ``(t0, t1)`` [s]; ``ts`` (n_out,) output times [s]. Returns the
    keys of :func:`wmrsim.sim.solve` with a leading robot axis: ``"x": (B, n_out, n_x)``, …,
    ``"event": (B, 1 + n_events)`` (the blow-up guard, then the model's events as seen at the
    output samples); ``"num_steps"`` and the result are the block's.

    ``dopri5`` runs on :func:`wmrsim.sim._loop.dopri5_loop` with a block's rules (diffrax's in a
    smaller program; with ``jump_ts``/``step_ts`` None, diffrax's steps bit for bit), with a
    sampled controller's resets at its sample instants (the same for every robot: the period
    is part of the model's structure); the other solvers on diffrax's ``diffeqsolve``
    (:mod:`wmrsim.sim.capabilities`: no resets there). ``endpoints=True`` (static) declares
    ``ts == [t0, t1]``: the ends are saved directly, with no dense output computed at every
    step. ``diffrax_method`` (static; for comparisons, e.g. the tests' unrolled Dopri5): a
    diffrax solver that integrates the ``dopri5`` block on diffrax's loop instead of
    wmrsim's (its steps must freeze what blows up: the right-hand side does not).
    """
    from .capabilities import require

    loop = solver == "dopri5" and diffrax_method is None
    if model.has_reset:
        require("stacked" if loop else "diffrax", "resets", solver, "method")
    info = get_solver(solver)
    t0, t1 = t_span
    shared_u = not _has_batch(input_axes)
    inputs_at, rhs_b = block_rhs(model, input_axes, param_axes)
    staged = solver == "dopri5"
    derived = lowered(model.derived)

    def f(t, y, args):
        u, p = args
        fx = rhs_b(t, y, inputs_at(u, t), p)
        if staged:          # the solver freezes the new state once per step
            return fx
        # Freeze what left the finite range (NaN compares False): a NaN component makes its
        # robot's error norm non-finite, which the norm ignores; the robot is then marked
        # failed at the samples and re-run alone.
        return jnp.where(jnp.abs(y) < BLOW_UP, fx, jnp.nan)

    y0 = jnp.asarray(x0)
    if loop:
        reset = next_reset = None
        if model.has_reset:  # a sampled controller's hold (wmrsim.control)
            rst = jax.vmap(lowered(model.reset), in_axes=(None, 1, None if shared_u else 1,
                                                         param_axes), out_axes=1)

            def reset(t, y):
                return rst(t, y, inputs_at(inputs, t), params)

            def next_reset(t):
                return model.next_reset(t, jnp.asarray(t0, y0.dtype))

        r = dopri5_loop(lambda t, y: f(t, y, (inputs, params)), y0, t0, t1, ts, rtol, atol,
                        block_rules(max_rms_norm, *PI_COEFFS, endpoints),
                        max_steps=max_steps, jumps=jump_ts, kinks=step_ts, reset=reset,
                        next_reset=next_reset)
        ys, code, n_steps, n_acc, n_rej = (r[k] for k in ("ys", "code", "steps", "accepted",
                                                          "rejected"))
    else:
        if info.adaptive:
            # PI control (diffrax's suggested pcoeff 0.4, icoeff 0.3): a block's steps are
            # often set by its stiffest robot's stability bound, where the plain integral
            # controller keeps overshooting — fewer rejected and fewer steps in all at the
            # same error norm (docs/batch.md).
            ctrl = dfx.PIDController(rtol=rtol, atol=atol, norm=max_rms_norm,
                                     pcoeff=PI_COEFFS[0], icoeff=PI_COEFFS[1])
            if jump_ts is not None or step_ts is not None:
                ctrl = dfx.ClipStepSizeController(ctrl, jump_ts=jump_ts, step_ts=step_ts)
            dt0 = None
        else:
            ctrl, dt0 = dfx.ConstantStepSize(), dt
        # kvaerno5: its Newton iteration takes the controller's tolerances and norm and
        # solves the block's systems robot by robot (wmrsim.sim._blockdiag), not one dense
        # (n_x B)² system
        method = diffrax_method if diffrax_method is not None else make_solver(
            solver, batched=True)
        saveat = dfx.SaveAt(t0=True, t1=True) if endpoints else dfx.SaveAt(ts=ts)
        sol = dfx.diffeqsolve(dfx.ODETerm(f), method, t0, t1, dt0, y0, args=(inputs, params),
                              saveat=saveat, stepsize_controller=ctrl, max_steps=max_steps,
                              throw=False)
        ys, code = sol.ys, result_code(sol.result)
        n_steps, n_acc = sol.stats["num_steps"], sol.stats["num_accepted_steps"]
        n_rej = sol.stats["num_rejected_steps"]
    B = y0.shape[1]
    xs = jnp.transpose(ys, (2, 0, 1))                      # (B, n_out, n_x)
    us = jax.vmap(lambda t: inputs_at(inputs, t))(ts)      # (n_out, n_u[, B])
    us = (jnp.broadcast_to(us[None], (B,) + us.shape) if shared_u
          else jnp.transpose(us, (2, 0, 1)))
    good = jnp.all(jnp.isfinite(xs) & (jnp.abs(xs) < BLOW_UP), axis=2)     # (B, n_out)
    n_ok = jnp.sum(jnp.cumprod(good, axis=1), axis=1)
    reached = jnp.any(good, axis=0)                      # samples the block reached
    i_end = jnp.clip(n_ok - 1, 0, ts.shape[0] - 1)
    t_end = jnp.where(n_ok > 0, ts[i_end], t0)
    x_end = jnp.take_along_axis(xs, i_end[:, None, None], axis=1)[:, 0]
    u_end = jnp.take_along_axis(us, i_end[:, None, None], axis=1)[:, 0]
    # the derived quantities of the samples and of the end point in one evaluation (one copy
    # of the model's derived functions, often its largest part, in the program)
    per_robot = jax.vmap(derived, in_axes=(0, 0, 0, None))
    ds_all = jax.vmap(per_robot, in_axes=(1, 0, 0, param_axes))(
        jnp.concatenate([jnp.broadcast_to(ts[:, None], (ts.shape[0], B)), t_end[None]]),
        jnp.concatenate([xs, x_end[:, None]], axis=1),
        jnp.concatenate([us, u_end[:, None]], axis=1), params)           # (B, n_out + 1, n_d)
    ds, d_end = ds_all[:, :-1], ds_all[:, -1]
    # a frozen robot holds NaN from where it left the finite range (samples the solve never
    # reached hold diffrax's inf): marked even when every robot of its block froze and no
    # sample after that was reached by any of them
    blew = (jnp.any(jnp.isnan(xs) | (jnp.isfinite(xs) & (jnp.abs(xs) >= BLOW_UP)), axis=(1, 2))
            | ~jnp.all(good | ~reached[None, :], axis=1))
    if model.event_names:
        events = lowered(model.events)
        ev = jax.vmap(jax.vmap(events, in_axes=(None, 0, 0, param_axes)),
                      in_axes=(0, 1, 1, None), out_axes=1)(ts, xs, us, params)  # (B,n_out,e)
        fired = jnp.any((ev <= 0) & good[:, :, None], axis=1)
        event = jnp.concatenate([blew[:, None], fired], axis=1)
    else:
        event = blew[:, None]

    def per_block(v):
        return jnp.broadcast_to(v, (B,))

    return {"x": xs, "u": us, "derived": ds, "x_end": x_end, "u_end": u_end, "d_end": d_end,
            "t_end": t_end, "result": per_block(code), "event": event,
            "num_steps": per_block(n_steps), "num_accepted_steps": per_block(n_acc),
            "num_rejected_steps": per_block(n_rej)}


def solve_vmapped(model, x0, inputs, input_axes, t_span, params, param_axes, *, ts,
                  solver="dopri5", dt=None, rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None,
                  max_steps=100_000):
    """``jax.vmap`` of :func:`wmrsim.sim.solve` over ``B`` robots, ``x0`` (B, n_x): each robot
    its own steps, event location and result (the keys of :func:`solve_stacked`). ``dopri5``
    runs on :func:`wmrsim.sim.integrate.solve_dopri5`, the loop :func:`~wmrsim.sim.simulate`
    runs (a batch of one robot is that robot's ``simulate``); the other solvers on
    :func:`~wmrsim.sim.solve`."""
    if solver == "dopri5":
        def one(a, u, q):
            return solve_dopri5(model, a, u, t_span, q, ts=ts, rtol=rtol, atol=atol,
                                jump_ts=jump_ts, step_ts=step_ts, max_steps=max_steps,
                                batched=True)
    else:
        def one(a, u, q):
            return solve(model, a, u, t_span, q, ts=ts, solver=solver, dt=dt, rtol=rtol,
                         atol=atol, jump_ts=jump_ts, step_ts=step_ts, max_steps=max_steps,
                         batched=True)
    return jax.vmap(one, in_axes=(0, input_axes, param_axes))(x0, inputs, params)


@dataclass(frozen=True)
class Axes:
    """The batch axes of a batch's inputs and parameters (pytrees of 0 / None leaves), hashed
    by which leaves carry a robot axis: part of every compiled program's key."""

    inputs: object = field(compare=False, hash=False)
    params: object = field(compare=False, hash=False)
    key: tuple = ()

    @classmethod
    def of(cls, input_axes, param_axes) -> Axes:
        def is_leaf(x):
            return x is None

        tree = (input_axes, param_axes)
        return cls(input_axes, param_axes,
                   (repr(jax.tree_util.tree_structure(tree, is_leaf=is_leaf)),
                    tuple(jax.tree_util.tree_leaves(tree, is_leaf=is_leaf))))


#: The mesh axis along which a call's robots are split over the devices.
ROBOT_AXIS = "robots"


def robot_specs(axes):
    """``PartitionSpec`` pytree of a batched pytree's leaves: split along :data:`ROBOT_AXIS`
    where ``axes`` says 0 (a leading robot axis), replicated where it says None."""
    from jax.sharding import PartitionSpec as P

    return jax.tree_util.tree_map(lambda a: P() if a is None else P(ROBOT_AXIS), axes,
                                  is_leaf=lambda x: x is None)


def spmd(fn, devices: tuple, in_specs):
    """``jax.jit`` of ``fn`` as ONE program over ``devices``: ``jax.shard_map`` over a 1-D
    :class:`jax.sharding.Mesh` whose axis :data:`ROBOT_AXIS` splits the leading robot axis of
    the arguments ``in_specs`` marks (and of every output): with ``D`` devices a call of
    ``D × B`` robots runs ``fn`` on ``B`` robots on each device, from one compiled executable
    (a per-device ``jax.jit`` compiles once per device). ``fn`` sees exactly the arrays a call
    on one block of ``B`` robots sees, so each block's result is the one-device program's
    (compiled with the same options, :data:`wmrsim.sim.solvers.COMPILER_OPTIONS`)."""
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    from .solvers import COMPILER_OPTIONS

    mesh = Mesh(np.asarray(devices, dtype=object), (ROBOT_AXIS,))
    # XLA's CPU fusion emitters off, as for single-robot programs: the stacked block compiles
    # in half the time and runs as fast at the default block (docs/performance.md)
    return jax.jit(jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=P(ROBOT_AXIS),
                                 check_vma=False), compiler_options=COMPILER_OPTIONS)


def block_solve(kind: str, model, solver: str, max_steps: int, axes: Axes, has_jumps: bool,
                has_kinks: bool, endpoints: bool = False):
    """The block solve ``(x0 (B, n_x), inputs, params, t0, t1, ts, dt, rtol, atol, jumps,
    kinks) -> dict`` of ``kind`` ``"stacked"`` | ``"vmap"`` for one structure (not jitted:
    :func:`program` runs it on every device)."""
    def run(x0, u, p, t0, t1, ts, dt, rtol, atol, jumps, kinks):
        kw = dict(ts=ts, solver=solver, dt=dt, rtol=rtol, atol=atol,
                  jump_ts=jumps if has_jumps else None, step_ts=kinks if has_kinks else None,
                  max_steps=max_steps)
        if kind == "vmap":
            return solve_vmapped(model, x0, u, axes.inputs, (t0, t1), p, axes.params, **kw)
        return solve_stacked(model, x0.T, u, axes.inputs, (t0, t1), p, axes.params,
                             endpoints=endpoints, **kw)

    return run


@lru_cache(maxsize=32)
def program(kind: str, model, solver: str, max_steps: int, axes: Axes, has_jumps: bool,
            has_kinks: bool, endpoints: bool = False, devices: tuple = ()):
    """:func:`block_solve` compiled once as one program over ``devices`` (:func:`spmd`): a
    call takes ``len(devices)`` blocks of robots side by side along the leading axis of
    ``x0`` and of the batched leaves of ``inputs``/``params``, one block per device (the
    last 32 structures are kept)."""
    from jax.sharding import PartitionSpec as P

    run = block_solve(kind, model, solver, max_steps, axes, has_jumps, has_kinks, endpoints)
    rep = P()
    specs = (P(ROBOT_AXIS), robot_specs(axes.inputs), robot_specs(axes.params)) + (rep,) * 8
    return spmd(run, devices, specs)


def index_tree(tree, axes, idx):
    """The robots ``idx`` (an int or an index array) of a batched pytree (leaves with axis
    None are shared)."""
    return jax.tree_util.tree_map(lambda ax, a: a if ax is None else np.asarray(a)[idx],
                                  axes, tree, is_leaf=lambda x: x is None)


def run_calls(fn, n: int, block: int, n_dev: int, args_of, progress=None,
              order=None) -> dict:
    """Run ``fn`` (an :func:`spmd` program) over ``n`` robots, ``n_dev × block`` robots a
    call (``block`` on each device), and return its outputs (dict of arrays with a leading
    robot axis) as numpy arrays with a leading axis n. ``args_of(idx)`` builds a call's
    arguments for the robot indices ``idx`` (``n_dev × block`` of them, the last call padded
    with copies of the last robot, which changes nothing: a duplicate robot has the same
    error, so the max norm is unchanged, and a block of copies takes that robot's steps).
    At most 4 calls are in flight (JAX dispatches asynchronously), fetched in order: memory is
    bounded by that window, not by n. (A program with a host callback — equinox's runtime
    checks of the output times, unless the process sets ``EQX_ON_ERROR`` to ``nan`` or
    ``off`` as the ``wmrsim`` command does — runs to completion when dispatched; its devices
    still work side by side within the call.) ``order`` (n,) a permutation: the robot the
    calls integrate at position ``j`` is row ``order[j]`` of the outputs (results are written
    there directly, not gathered back afterwards)."""
    size = n_dev * block
    n_calls = -(-n // size)
    window = 4
    pending: dict = {}
    acc: dict = {}

    def dispatch(c):
        idx = np.minimum(np.arange(c * size, (c + 1) * size), n - 1)  # pad: repeat the last
        pending[c] = fn(*args_of(idx))

    for c in range(min(window, n_calls)):
        dispatch(c)
    for c in range(n_calls):
        res = {k: np.asarray(v) for k, v in jax.device_get(pending.pop(c)).items()}
        if c + window < n_calls:
            dispatch(c + window)
        if c == 0:
            acc = {k: np.empty((n,) + v.shape[1:], v.dtype) for k, v in res.items()}
        lo, hi = c * size, min((c + 1) * size, n)
        rows = slice(lo, hi) if order is None else order[lo:hi]
        for k, v in res.items():
            acc[k][rows] = v[: hi - lo]
        if progress is not None:
            progress(hi, n)
    return acc


def run_blocks(kind, model, solver, max_steps, x0, inputs, input_axes, params, param_axes,
               t0, t1, grid, dt, rtol, atol, jumps, kinks, block, devices,
               progress=None, order=None) -> dict:
    """Integrate ``n`` robots (``x0`` (n, n_x)) in blocks of ``block`` robots fixed by index;
    returns the keys of :func:`solve_stacked` as numpy arrays with a leading axis n.

    Block ``b`` holds robots ``b·block … (b+1)·block − 1`` whatever the devices: one call of
    the :func:`program` (compiled once for all ``devices``) integrates ``len(devices)``
    consecutive blocks, one per device (:func:`run_calls`). The last call is padded with
    copies of the last robot. ``order``: as :func:`run_calls` (the outputs' row of each robot).
    """
    n = x0.shape[0]
    endpoints = bool(grid.size == 2 and grid[0] == t0 and grid[-1] == t1)
    devices = tuple(devices)
    axes = Axes.of(input_axes, param_axes)
    fn = with_float64(program(kind, model, solver, max_steps, axes, jumps is not None,
                              kinks is not None, endpoints and kind == "stacked", devices))
    shared = (t0, t1, grid, float(dt) if dt is not None else 0.0, float(rtol), float(atol),
              jumps, kinks)

    def args_of(idx):
        return (x0[idx], index_tree(inputs, input_axes, idx),
                index_tree(params, param_axes, idx)) + shared

    return run_calls(fn, n, block, len(devices), args_of, progress, order)


def breaks_before(times, t1):
    """``times`` (padded break points of the inputs, :func:`wmrsim.sim.integrate.break_times`),
    or None when none lies before ``t1`` (only the padding beyond it): a stacked block without
    break points runs on wmrsim's own loop (:func:`solve_stacked`)."""
    return None if times is None or np.all(np.asarray(times) > t1) else times


def group_order(score: np.ndarray, group: int) -> np.ndarray:
    """Permutation that sorts robots by ``score`` within consecutive index groups of
    ``group`` robots (stable: ties keep index order)."""
    order = np.arange(score.size)
    for lo in range(0, score.size, group):
        sl = slice(lo, lo + group)
        order[sl] = lo + np.argsort(score[sl], kind="stable")
    return order


#: Fraction of the time span the difficulty pilot integrates, and its step budget.
PILOT_FRACTION = 0.02
PILOT_MAX_STEPS = 4096


@lru_cache(maxsize=32)
def _pilot_program(model, axes: Axes, devices: tuple):
    """:func:`wmrsim.sim.stiffness.power_iteration_fn` compiled once over ``devices``
    (:func:`spmd`; the robots are the second axis of its states ``(2, B, n_x)``)."""
    from jax.sharding import PartitionSpec as P

    return spmd(power_iteration_fn(model, axes), devices,
                (P(None, ROBOT_AXIS), P(), robot_specs(axes.inputs), robot_specs(axes.params)))


@with_float64
def difficulty(model, x0, inputs, input_axes, params, param_axes, t_span, *,
               solver: str = "dopri5", rtol: float = 1e-6, atol: float = 1e-9, devices=None,
               n_out: int = 2, max_steps: int = PILOT_MAX_STEPS, jumps=None, kinks=None,
               block: int = DEFAULT_BLOCK) -> np.ndarray:
    """Per-robot stiffness estimate for grouping a stacked batch: (n,) ``max(ρ(J(x0)),
    ρ(J(x_w)))``, the spectral radius [1/s] of ``J = ∂f/∂x`` at the initial state and at the
    state reached after the first :data:`PILOT_FRACTION` of ``t_span`` (a stacked pilot solve
    at the run's tolerances), each by 12 power iterations with Jacobian-vector products. A
    robot that fails in the pilot counts as the most difficult. ``x0`` (n, n_x); ``inputs`` /
    ``params`` batched pytrees with their axes (as :func:`wmrsim.sim.simulate_batch` builds
    them).

    Why ρ: an explicit solver's step is bounded by its accuracy needs and, for stiff robots
    (the skid-steer's LuGre bristles: ``ρ ≈ σ0 |v| / g(v)``), by its stability region,
    ``h ≲ 3.3 / ρ`` for dopri5 — the bound that sets the steps of the stiffest robot of a
    block. Costs the pilot (about ``PILOT_FRACTION`` of the stacked run) plus ≈ 25
    right-hand-side evaluations per robot. Grouping by it changes which robots share steps,
    never their accuracy: each robot is held to rtol/atol by the error norm.
    """
    n = x0.shape[0]
    t0, t1 = float(t_span[0]), float(t_span[1])
    w = (t1 - t0) * PILOT_FRACTION
    devs = list(dict.fromkeys(devices)) if devices is not None else jax.devices()
    B = min(n, block)
    # The pilot calls the main run's compiled program (same block, output count, step budget,
    # jump/kink arrays: only values differ), so it costs no second compilation.
    ts = np.linspace(t0, t0 + w, max(n_out, 2))
    out = run_blocks("stacked", model, solver, max_steps, x0, inputs, input_axes, params,
                     param_axes, t0, t0 + w, ts, None, rtol, atol, jumps, kinks, B, devs)
    xw = np.where(np.isfinite(out["x_end"]), out["x_end"], x0)
    rho = with_float64(_pilot_program(model, Axes.of(input_axes, param_axes), tuple(devs)))
    xs = np.stack([x0, xw])
    tw = np.array([t0, t0 + w])

    def args_of(idx):
        return (xs[:, idx], tw, index_tree(inputs, input_axes, idx),
                index_tree(params, param_axes, idx))

    score = run_calls(lambda *a: {"rho": rho(*a)}, n, B, len(devs), args_of)["rho"]
    bad = (out["result"] != SUCCESS) | ~np.isfinite(score)
    score[bad] = np.inf
    return score
