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

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

from .._float64 import with_float64
from ..inputs.signals import evaluate
from ._lowering import lowered
from .integrate import solve, solve_dopri5
from .outcome import BLOW_UP, SUCCESS, result_code
from .solvers import get_solver, make_solver
from .stiffness import power_iteration

__all__ = ["solve_stacked", "solve_vmapped", "max_rms_norm", "run_blocks", "group_order",
           "difficulty", "index_tree", "Axes", "DEFAULT_BLOCK", "VMAP_BLOCK", "PI_COEFFS",
           "PILOT_FRACTION", "PILOT_MAX_STEPS"]

#: Default robots per stacked block (docs/batch.md).
DEFAULT_BLOCK = 1024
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


def _has_batch(axes) -> bool:
    return any(a == 0 for a in jax.tree_util.tree_leaves(axes))


def solve_stacked(model, x0, inputs, input_axes, t_span, params, param_axes, *, ts,
                  solver="dopri5", dt=None, rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None,
                  max_steps=100_000, endpoints=False):
    """Pure JAX solve of a block of robots as ONE system (traceable; module docstring).

    ``x0``: (n_x, B) initial states (robots along the last axis); ``inputs``/``params``:
    pytrees whose leaves with axis 0 in ``input_axes``/``param_axes`` carry a leading robot
    axis (B, ...); ``t_span`` ``(t0, t1)`` [s]; ``ts`` (n_out,) output times [s]. Returns the
    keys of :func:`wmrsim.sim.solve` with a leading robot axis: ``"x": (B, n_out, n_x)``, …,
    ``"event": (B, 1 + n_events)`` (the blow-up guard, then the model's events as seen at the
    output samples); ``"num_steps"`` and the result are the block's.

    ``dopri5`` is integrated by :class:`wmrsim.sim._dopri5.StagedDopri5` (diffrax's Dopri5 with
    the stages written out: same steps, less work per step on a large block).
    ``endpoints=True`` (static) declares ``ts == [t0, t1]``: the ends are saved directly, with
    no dense output computed at every step.
    """
    from .integrate import refuse_reset

    refuse_reset(model, solver, "method")
    info = get_solver(solver)
    t0, t1 = t_span
    shared_u = not _has_batch(input_axes)

    def inputs_at(u, t):
        if shared_u:
            return evaluate(u, t)
        return jax.vmap(lambda s: evaluate(s, t), in_axes=(input_axes,), out_axes=1)(u)

    u_ax = None if shared_u else 1
    staged = solver == "dopri5"
    rhs_b = jax.vmap(lowered(model.batch_rhs), in_axes=(None, 1, u_ax, param_axes), out_axes=1)
    derived = lowered(model.derived)

    def f(t, y, args):
        u, p = args
        fx = rhs_b(t, y, inputs_at(u, t), p)
        if staged:          # the solver freezes the new state once per step (below)
            return fx
        # Freeze what left the finite range (NaN compares False): a NaN component makes its
        # robot's error norm non-finite, which the norm ignores; the robot is then marked
        # failed at the samples and re-run alone.
        return jnp.where(jnp.abs(y) < BLOW_UP, fx, jnp.nan)

    if info.adaptive:
        # PI control (diffrax's suggested pcoeff 0.4, icoeff 0.3): a block's steps are often
        # set by its stiffest robot's stability bound, where the plain integral controller
        # keeps overshooting — fewer rejected and fewer steps in all at the same error norm
        # (docs/batch.md).
        ctrl = dfx.PIDController(rtol=rtol, atol=atol, norm=max_rms_norm,
                                 pcoeff=PI_COEFFS[0], icoeff=PI_COEFFS[1])
        if jump_ts is not None or step_ts is not None:
            ctrl = dfx.ClipStepSizeController(ctrl, jump_ts=jump_ts, step_ts=step_ts)
        dt0 = None
    else:
        ctrl, dt0 = dfx.ConstantStepSize(), dt
    y0 = jnp.asarray(x0)
    if staged:
        from ._dopri5 import StagedDopri5

        # the blow-up guard once per step on the new state, not in every stage: inside the
        # stages it changes how XLA fuses the rhs
        method = StagedDopri5(freeze_above=BLOW_UP)
    else:
        # kvaerno5: its Newton iteration takes the controller's tolerances and norm and solves
        # the block's systems robot by robot (wmrsim.sim._blockdiag), not one dense (n_x B)²
        # system
        method = make_solver(solver, batched=True)
    saveat = dfx.SaveAt(t0=True, t1=True) if endpoints else dfx.SaveAt(ts=ts)
    sol = dfx.diffeqsolve(dfx.ODETerm(f), method, t0, t1, dt0, y0, args=(inputs, params),
                          saveat=saveat, stepsize_controller=ctrl, max_steps=max_steps,
                          throw=False)
    B = y0.shape[1]
    xs = jnp.transpose(sol.ys, (2, 0, 1))                  # (B, n_out, n_x)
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
    per_robot = jax.vmap(derived, in_axes=(None, 0, 0, param_axes))
    ds = jax.vmap(per_robot, in_axes=(0, 1, 1, None), out_axes=1)(ts, xs, us, params)
    d_end = jax.vmap(derived, in_axes=(0, 0, 0, param_axes))(t_end, x_end, u_end, params)
    blew = ~jnp.all(good | ~reached[None, :], axis=1)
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
            "t_end": t_end, "result": per_block(result_code(sol.result)), "event": event,
            "num_steps": per_block(sol.stats["num_steps"]),
            "num_accepted_steps": per_block(sol.stats["num_accepted_steps"]),
            "num_rejected_steps": per_block(sol.stats["num_rejected_steps"])}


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


@lru_cache(maxsize=32)
def program(kind: str, model, solver: str, max_steps: int, axes: Axes, has_jumps: bool,
            has_kinks: bool, endpoints: bool = False):
    """The jitted block solve ``(x0 (B, n_x), inputs, params, t0, t1, ts, dt, rtol, atol,
    jumps, kinks) -> dict`` of ``kind`` ``"stacked"`` | ``"vmap"`` for one structure (the
    last 32 are kept)."""
    def run(x0, u, p, t0, t1, ts, dt, rtol, atol, jumps, kinks):
        kw = dict(ts=ts, solver=solver, dt=dt, rtol=rtol, atol=atol,
                  jump_ts=jumps if has_jumps else None, step_ts=kinks if has_kinks else None,
                  max_steps=max_steps)
        if kind == "vmap":
            return solve_vmapped(model, x0, u, axes.inputs, (t0, t1), p, axes.params, **kw)
        return solve_stacked(model, x0.T, u, axes.inputs, (t0, t1), p, axes.params,
                             endpoints=endpoints, **kw)

    return jax.jit(run)


def index_tree(tree, axes, idx):
    """The robots ``idx`` (an int or an index array) of a batched pytree (leaves with axis
    None are shared)."""
    return jax.tree_util.tree_map(lambda ax, a: a if ax is None else np.asarray(a)[idx],
                                  axes, tree, is_leaf=lambda x: x is None)


def run_blocks(kind, model, solver, max_steps, x0, inputs, input_axes, params, param_axes,
               t0, t1, grid, dt, rtol, atol, jumps, kinks, block, devices,
               progress=None) -> dict:
    """Integrate ``n`` robots (``x0`` (n, n_x)) in blocks of ``block`` robots fixed by index;
    returns the keys of :func:`solve_stacked` as numpy arrays with a leading axis n.

    Blocks go round-robin to the devices, each device's blocks in order from its own
    dispatching thread, and are fetched in order, at most 4 per device in flight: a device
    does not wait for a slower block on another one, and memory stays bounded by the window,
    not by n. (One thread per device because a program with a host callback — equinox's
    runtime checks of the output times, unless the process sets ``EQX_ON_ERROR`` to ``nan``
    or ``off`` as the ``wmrsim`` command does — runs to completion when it is dispatched:
    from a single thread the devices would take turns.) The last block is padded with copies
    of the last robot, which changes nothing (a duplicate robot has the same error, so the
    max norm is unchanged).
    """
    n = x0.shape[0]
    endpoints = bool(grid.size == 2 and grid[0] == t0 and grid[-1] == t1)
    fn = program(kind, model, solver, max_steps, Axes.of(input_axes, param_axes),
                 jumps is not None, kinks is not None, endpoints and kind == "stacked")
    n_blocks = -(-n // block)
    window = 4 * len(devices)
    pending: dict = {}
    acc: dict = {}
    # float64 is a thread-local JAX setting: each dispatching thread enters it itself
    call = with_float64(fn)
    threads = [ThreadPoolExecutor(1, thread_name_prefix=f"wmrsim-device{i}")
               for i in range(len(devices))]

    def dispatch(b):
        idx = np.minimum(np.arange(b * block, (b + 1) * block), n - 1)  # pad: repeat the last
        args = (x0[idx], index_tree(inputs, input_axes, idx), index_tree(params, param_axes, idx),
                t0, t1, grid, float(dt) if dt is not None else 0.0, float(rtol), float(atol),
                jumps, kinks)
        d = b % len(devices)
        pending[b] = threads[d].submit(call, *jax.device_put(args, devices[d]))

    try:
        for b in range(min(window, n_blocks)):
            dispatch(b)
        for b in range(n_blocks):
            res = {k: np.asarray(v) for k, v in jax.device_get(pending.pop(b).result()).items()}
            if b + window < n_blocks:
                dispatch(b + window)
            if b == 0:
                acc = {k: np.empty((n,) + v.shape[1:], v.dtype) for k, v in res.items()}
            lo, hi = b * block, min((b + 1) * block, n)
            for k, v in res.items():
                acc[k][lo:hi] = v[: hi - lo]
            if progress is not None:
                progress(hi, n)
    finally:                # an interrupted batch leaves no block queued behind it
        for t in threads:
            t.shutdown(wait=True, cancel_futures=True)
    return acc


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


@with_float64
def difficulty(model, x0, inputs, input_axes, params, param_axes, t_span, *,
               solver: str = "dopri5", rtol: float = 1e-6, atol: float = 1e-9, devices=None,
               n_out: int = 2, max_steps: int = PILOT_MAX_STEPS, jumps=None, kinks=None,
               block: int = 1024) -> np.ndarray:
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
    devs = list(devices) if devices is not None else jax.devices()
    B = min(n, block)
    # The pilot calls the main run's compiled program (same block, output count, step budget,
    # jump/kink arrays: only values differ), so it costs no second compilation.
    ts = np.linspace(t0, t0 + w, max(n_out, 2))
    out = run_blocks("stacked", model, solver, max_steps, x0, inputs, input_axes, params,
                     param_axes, t0, t0 + w, ts, None, rtol, atol, jumps, kinks, B, devs)
    xw = np.where(np.isfinite(out["x_end"]), out["x_end"], x0)
    rho = power_iteration(model, Axes.of(input_axes, param_axes))
    score = np.empty(n)
    pending = []
    for lo in range(0, n, B):
        idx = np.minimum(np.arange(lo, lo + B), n - 1)
        u_b, p_b = index_tree(inputs, input_axes, idx), index_tree(params, param_axes, idx)
        dev = devs[(lo // B) % len(devs)]
        args = jax.device_put((np.stack([x0[idx], xw[idx]]), np.array([t0, t0 + w]), u_b,
                               p_b), dev)
        pending.append((lo, rho(*args)))
    for lo, r in pending:
        hi = min(lo + B, n)
        score[lo:hi] = np.asarray(r)[: hi - lo]
    bad = (out["result"] != SUCCESS) | ~np.isfinite(score)
    score[bad] = np.inf
    return score
