"""Batches of robots: :func:`simulate_batch` → :class:`BatchTrajectory`.

``simulate_batch(model, x0s, inputs, t_span, params)`` simulates ``n`` robots of one model
structure with their own initial states, inputs and parameter values, and returns batched
arrays ``(n_robots, n_t, ...)`` with the model's names and units and a status per robot.

Two ways of integrating a batch (``method``):

``"stacked"`` (default for n > 1)
    The robots of a *block* are one diffrax system with state laid out ``(n_x, n_block)``; the
    right-hand side is ``vmap`` of ``model.batch_rhs`` over the robot axis inside one
    ``ODETerm``, so every stage is one vectorised array operation. The step-size controller's
    error norm is the **maximum over robots of each robot's RMS** error, so every robot keeps
    the accuracy ``rtol``/``atol`` it would have alone (a plain RMS over the block would let
    one robot's error hide among the others). All robots of a block take the same steps.
    An implicit solver (``kvaerno5``) works the same way: its Newton (chord) iteration solves
    the block's ``n_x × n_x`` systems robot by robot (:class:`wmrsim._blockdiag.BlockDiagonalLU`:
    the blocks read by ``n_x`` coloured Jacobian-vector products, all factorised at once)
    instead of one dense system of size ``(n_x B)²``, and converges when every robot has.
``"vmap"``
    ``jax.vmap`` of the per-robot :func:`wmrsim.sim.solve`: each robot has its own steps,
    its own event location, its own result (bit for bit with explicit solvers; with
    ``kvaerno5`` to the rounding of the Newton solves, which use the vectorised elimination
    here and LAPACK in ``simulate``) — but a vmapped while loop runs until the slowest robot of
    the block is done. Used for n = 1 and to re-run the robots the stacked pass
    marked (below).

Per-robot failure in the stacked system: a robot whose state leaves the finite range
(non-finite, or ``|x| ≥ 1e12`` as in :func:`~wmrsim.sim.simulate`) is **frozen**: the
derivative of every such component becomes NaN, so its column holds NaN from then on, and the
error norm ignores non-finite columns — it neither stops nor slows the others. Terminating
events (e.g. a jackknife) cannot stop one column of a shared system: the stacked pass checks
the event functions at the output samples and marks robots whose event function reached
≤ 0. Every robot that failed or fired an event in the stacked pass is then re-run alone with
``"vmap"``, so its status, message, event time and samples are those of
:func:`~wmrsim.sim.simulate` (see ``"vmap"`` above). (An event that fires and clears again
between two output samples is not seen by the stacked pass; use ``method="vmap"`` when that
matters.)

Blocks and devices: robots are integrated in blocks of ``block`` robots fixed by robot index,
so a robot's result never depends on how a caller chunks a large batch (a multiple of
``block``). Blocks are dispatched round-robin to ``jax.devices()`` — with
``XLA_FLAGS=--xla_force_host_platform_device_count=2`` on a 2-core host both cores work; on a
GPU the same code runs unchanged. The last block is padded with copies of the last robot, which
changes nothing (a duplicate robot has the same error, so the max norm is unchanged).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..errors import InputError
from ..inputs.signals import Table, evaluate, jump_times, kink_times, parse_signal
from ..models.base import Model
from . import _jax
from .integrate import BLOW_UP, SUCCESS_CODE, _grid, _pad_times, _to_trajectory, solve
from .solvers import get_solver, make_solver
from .trajectory import Trajectory

__all__ = ["BatchTrajectory", "simulate_batch", "solve_stacked", "stack_params", "METHODS"]

METHODS = ("auto", "stacked", "vmap")
#: Default robots per stacked block (see the module docstring and docs/batch.md).
DEFAULT_BLOCK = 1024
#: (pcoeff, icoeff) of the stacked solve's step-size controller (see solve_stacked).
PI_COEFFS = (0.4, 0.3)
#: Default number of blocks within which robots are grouped by difficulty (stacked method).
DEFAULT_SORT_BLOCKS = 8


@dataclass(frozen=True)
class BatchTrajectory:
    """Result of :func:`simulate_batch` for ``n`` robots sampled at shared times ``t``.

    Attributes
    ----------
    t: (n_t,) sample times [s].
    x: (n, n_t, n_x) states; u: (n, n_t, n_u) inputs; derived: (n, n_t, n_d). Samples after a
        robot stopped (event or failure) are ``inf`` or NaN (see :attr:`valid`).
    x_end, u_end, d_end: (n, n_x), (n, n_u), (n, n_d) at each robot's end time ``t_end`` (n,)
        [s]: ``t1``, the event time, or where it failed.
    status: (n,) ``"success"`` | ``"event"`` | ``"failed"``; ``event``: (n,) name of the event
        that stopped the robot, ``""`` if none.
    num_steps: (n,) solver steps taken for that robot (its block's steps for ``"stacked"``).
    stats: batch statistics (``method``, ``solver``, ``rtol``, ``atol``, ``block``,
        ``wall_s``, ``n_rerun``: robots re-run alone after the stacked pass).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    derived: np.ndarray
    x_end: np.ndarray
    u_end: np.ndarray
    d_end: np.ndarray
    t_end: np.ndarray
    status: np.ndarray
    event: np.ndarray
    num_steps: np.ndarray
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    derived_names: tuple[str, ...] = ()
    derived_units: tuple[str, ...] = ()
    model: str = ""
    stats: dict = field(default_factory=dict)
    _raw: dict = field(default_factory=dict, repr=False)  # per-robot solve outputs + context

    def __len__(self) -> int:
        return int(self.x.shape[0])

    @property
    def names(self) -> tuple[str, ...]:
        """Column names: states, inputs, derived."""
        return self.state_names + self.input_names + self.derived_names

    @property
    def units(self) -> tuple[str, ...]:
        return self.state_units + self.input_units + self.derived_units

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: robots that did not fail (success or a terminating event)."""
        return self.status != "failed"

    @property
    def valid(self) -> np.ndarray:
        """(n, n_t) bool: samples a robot actually reached with a finite state."""
        return (self.t[None, :] <= self.t_end[:, None]) & np.all(np.isfinite(self.x), axis=2)

    def _col(self, name: str):
        for names, arr, end in ((self.state_names, self.x, self.x_end),
                                (self.input_names, self.u, self.u_end),
                                (self.derived_names, self.derived, self.d_end)):
            if name in names:
                k = names.index(name)
                return arr[..., k], end[:, k]
        raise KeyError(f"no column {name!r}; columns: t, {', '.join(self.names)}")

    def __getitem__(self, name: str) -> np.ndarray:
        """Column by name: (n, n_t) (``"t"``: (n_t,))."""
        if name == "t":
            return self.t
        return self._col(name)[0]

    def final(self, name: str) -> np.ndarray:
        """(n,) value of a column at each robot's end time (the event, for stopped robots)."""
        if name == "t":
            return self.t_end
        return self._col(name)[1]

    def counts(self) -> dict:
        """``{"success": k, "event": k, "failed": k, "events": {name: k}}``."""
        ev = {str(e): int(np.sum(self.event == e)) for e in np.unique(self.event) if e}
        return {s: int(np.sum(self.status == s)) for s in ("success", "event", "failed")} | {
            "events": ev}

    def message(self, i: int) -> str:
        """Words for robot ``i``'s outcome (as :attr:`Trajectory.message`)."""
        return self.robot(i).message

    def robot(self, i: int) -> Trajectory:
        """Robot ``i`` as a :class:`~wmrsim.trajectory.Trajectory` (equal to what
        :func:`~wmrsim.sim.simulate` returns for it with the ``"vmap"`` method)."""
        r = self._raw
        out = {k: np.asarray(v[i]) for k, v in r["out"].items()}
        model = r["model"]
        p = _take_tree(r["params"], r["p_axes"], i)
        sig = _take_tree(r["signals"], r["sig_axes"], i)
        tr = _to_trajectory(model, p, self.t.copy(), out, r["info"], r["rtol"], r["atol"],
                            r["dt"], self.stats.get("wall_s", 0.0) / max(len(self), 1),
                            r["max_steps"], sig)
        return tr


# ------------------------------------------------------------------------------------------
# Batch specification → host arrays with a robot axis


def stack_params(params_list: Sequence):
    """Stack per-robot parameter pytrees into one pytree with a leading robot axis (n, ...)."""
    import jax

    if not params_list:
        raise InputError("expected at least one parameter set", "params")
    return jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(v, float) for v in a]),
                                  *params_list)


def _leaf_paths(tree):
    import jax

    flat, tdef = jax.tree_util.tree_flatten_with_path(tree)
    names = [".".join(str(getattr(k, "name", getattr(k, "key", getattr(k, "idx", k))))
                      for k in path) for path, _ in flat]
    return names, [v for _, v in flat], tdef


def _batch_params(model: Model, params, n: int | None):
    """(params pytree of numpy leaves, axes pytree 0/None, n). Leaves shaped like the model's
    default parameters are shared; leaves with one extra leading axis are per robot."""
    import jax

    ref = model.default_params()
    if params is None:
        params = ref
    elif isinstance(params, (list, tuple)) and not hasattr(params, "_fields"):
        if n is not None and len(params) != n:
            raise InputError(f"got {len(params)} parameter sets for {n} robots", "params")
        params = stack_params(list(params))
    names, leaves, tdef = _leaf_paths(params)
    rnames, rleaves, rdef = _leaf_paths(ref)
    if tdef != rdef:
        raise InputError(f"the parameters do not have the structure of the {model.name} "
                         f"model's (fields {', '.join(rnames)})", "params")
    axes = []
    new = []
    for nm, a, r in zip(names, leaves, rleaves):
        a, r = np.asarray(a, dtype=float), np.asarray(r)
        if a.shape == r.shape:
            axes.append(None)
        elif a.ndim == r.ndim + 1 and a.shape[1:] == r.shape and (n is None or
                                                                  a.shape[0] == n):
            n = a.shape[0]
            axes.append(0)
        else:
            want = f"{r.shape} (shared) or ({n if n else 'n'},) + {r.shape} (one per robot)"
            raise InputError(f"shape {a.shape}; expected {want}", f"params.{nm}")
        new.append(a)
    return (jax.tree_util.tree_unflatten(tdef, new), jax.tree_util.tree_unflatten(tdef, axes),
            n)


def _take_tree(tree, axes, i):
    """Robot ``i``'s slice of a batched pytree (leaves with axis None are shared)."""
    import jax

    return jax.tree_util.tree_map(lambda ax, a: a if ax is None else np.asarray(a)[i], axes,
                                  tree, is_leaf=lambda x: x is None)


def _index_tree(tree, axes, idx):
    import jax

    return jax.tree_util.tree_map(lambda ax, a: a if ax is None else np.asarray(a)[idx],
                                  axes, tree, is_leaf=lambda x: x is None)


def _batch_x0(model: Model, x0s, n: int | None):
    names = model.state_names
    if isinstance(x0s, Mapping):
        for k in x0s:
            if k not in names:
                from ..errors import suggest

                raise InputError(f"unknown state {k!r}{suggest(k, names)}; states: "
                                 f"{', '.join(names)}", "x0")
        cols = {k: np.asarray(v, dtype=float) for k, v in x0s.items()}
        for k, v in cols.items():
            if v.ndim > 1 or (v.ndim == 1 and n is not None and v.shape[0] != n):
                raise InputError(f"shape {v.shape}; expected a number or ({n or 'n'},)",
                                 f"x0.{k}")
            if v.ndim == 1:
                n = v.shape[0]
        n = 1 if n is None else n
        x = np.stack([np.broadcast_to(cols.get(s, np.zeros(())), (n,)) for s in names], axis=1)
    else:
        x = np.asarray(x0s, dtype=float)
        if x.ndim == 1:
            x = x[None]
        if x.ndim != 2 or x.shape[1] != len(names) or (n is not None and x.shape[0] != n):
            raise InputError(f"shape {x.shape}; expected ({n or 'n'}, {len(names)}) "
                             f"({', '.join(names)})", "x0")
        n = x.shape[0]
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        i, j = bad[0]
        raise InputError(f"robot {i}: {names[j]} = {x[i, j]} is not finite", "x0")
    return np.ascontiguousarray(x), n


def _batch_inputs(model: Model, inputs, n: int | None):
    from .integrate import check_input_names

    check_input_names(model, inputs)
    sigs, axes = [], []
    for k in model.input_names:
        v = inputs[k]
        where = f"inputs.{k}"
        if isinstance(v, np.ndarray) or (isinstance(v, (list, tuple)) and v and
                                          all(isinstance(e, (int, float)) for e in v)):
            a = np.asarray(v, dtype=float)
            if a.ndim != 1 or (n is not None and a.shape[0] != n):
                raise InputError(f"shape {a.shape}; expected ({n or 'n'},) per-robot "
                                 "constants", where)
            if not np.all(np.isfinite(a)):
                raise InputError("per-robot values must be finite", where)
            n = a.shape[0]
            sigs.append(Table(np.array([0.0]), a[:, None], "previous"))
            axes.append(Table(None, 0, "previous"))
        elif isinstance(v, Table) and np.ndim(v.values) == 2:
            ts, vals = np.asarray(v.ts, float), np.asarray(v.values, float)
            if ts.ndim != 1 or vals.shape[1] != ts.shape[0] or (n is not None and
                                                                vals.shape[0] != n):
                raise InputError(f"values shape {vals.shape}; expected ({n or 'n'}, "
                                 f"{ts.shape[0]}) for {ts.shape[0]} shared times", where)
            if not np.all(np.isfinite(vals)):
                raise InputError("table values must be finite", where)
            n = vals.shape[0]
            sigs.append(Table(ts, vals, v.interp))
            axes.append(Table(None, 0, v.interp))
        else:
            sigs.append(parse_signal(v, where))
            axes.append(None)
    return tuple(sigs), tuple(axes), n


def _has_batch(axes) -> bool:
    import jax

    return any(a == 0 for a in jax.tree_util.tree_leaves(axes))


# ------------------------------------------------------------------------------------------
# The stacked solve


def _max_rms_norm(r):
    """Error norm of a stacked block ``r`` (n_x, n_block): max over robots of each robot's RMS.

    ``r`` is the error scaled by ``atol + rtol |y|``. Robots whose RMS is not finite are left
    out: a frozen robot (state NaN, see module docstring) has a NaN column, and a robot about
    to blow up can have an infinite one (diffrax turns a NaN error into inf) — neither may
    hold the others back. One case is different: when no robot is finite and some are
    infinite, the step itself failed (diffrax marks a failed implicit step, whose Newton
    iteration diverged, with an infinite error for every robot), and the norm is inf so that
    the step is rejected and retried smaller. A block of frozen robots only (all NaN) counts 0.
    """
    import jax.numpy as jnp

    rms = jnp.sqrt(jnp.mean(r**2, axis=0))
    finite = jnp.isfinite(rms)
    worst = jnp.max(jnp.where(finite, rms, 0.0))
    failed = ~jnp.any(finite) & jnp.any(jnp.isinf(rms))
    return jnp.where(failed, jnp.inf, worst)


def solve_stacked(model: Model, x0, signals, sig_axes, params, p_axes, t0, t1, ts, *,
                  solver="dopri5", dt=None, rtol=1e-6, atol=1e-9, jump_ts=None, step_ts=None,
                  max_steps=100_000, endpoints=False):
    """Pure jax solve of a block of robots as ONE system (traceable; see module docstring).

    ``x0``: (n_x, B) initial states (robots along the last axis); ``signals``/``params``:
    pytrees whose leaves with axis 0 in ``sig_axes``/``p_axes`` carry a leading robot axis
    (B, ...); ``ts`` (n_out,) output times [s]. Returns ``{"x": (B, n_out, n_x), "u": (B,
    n_out, n_u), "derived": (B, n_out, n_d), "x_end", "u_end", "d_end", "t_end": (B,),
    "result": (B,), "event": (B, 1 + n_events) bool (blow-up guard, then the model's events,
    as seen at the output samples), "stopped_by_event": (B,), "num_steps", ...: (B,)}``.

    ``dopri5`` is integrated by :class:`wmrsim._dopri5.StagedDopri5` (diffrax's Dopri5 with
    the stages written out: same steps, ≈ 1.7× less work per step on a large block).
    ``endpoints=True`` (static) declares ``ts == [t0, t1]``: the ends are saved directly, with
    no dense output computed at every step.
    """
    _jax.setup()
    import diffrax as dfx
    import jax
    import jax.numpy as jnp

    info = get_solver(solver)
    shared_u = not _has_batch(sig_axes)

    def inputs_at(sig, t):
        if shared_u:
            return evaluate(sig, t)
        return jax.vmap(lambda s: evaluate(s, t), in_axes=(sig_axes,), out_axes=1)(sig)

    u_ax = None if shared_u else 1
    staged = solver == "dopri5"
    rhs_b = jax.vmap(model.batch_rhs, in_axes=(None, 1, u_ax, p_axes), out_axes=1)

    def f(t, y, args):
        sig, p = args
        fx = rhs_b(t, y, inputs_at(sig, t), p)
        if staged:          # the solver freezes the new state once per step (below)
            return fx
        # Freeze what left the finite range (NaN compares False): a NaN component makes its
        # robot's error norm non-finite, which the norm ignores; the robot is then marked
        # failed at the samples and re-run alone.
        return jnp.where(jnp.abs(y) < BLOW_UP, fx, jnp.nan)

    if info.adaptive:
        # PI control (diffrax's suggested pcoeff 0.4, icoeff 0.3): a block's steps are often
        # set by its stiffest robot's stability bound, where the plain integral controller
        # keeps overshooting — measured on the skid-steer batch, rejected steps 268 → 63 per
        # block and 15 % fewer steps in all, at the same error norm.
        ctrl = dfx.PIDController(rtol=rtol, atol=atol, norm=_max_rms_norm,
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
        # stages it changes how XLA fuses the rhs (measured: +10–300 % per step)
        method = StagedDopri5(freeze_above=BLOW_UP)
    else:
        # kvaerno5: its Newton iteration takes the controller's tolerances and norm (a robot
        # with a non-finite iterate is left out, as in the error norm) and solves the block's
        # systems robot by robot (wmrsim._blockdiag), not one dense (n_x B)² system
        method = make_solver(solver, batched=True)
    saveat = dfx.SaveAt(t0=True, t1=True) if endpoints else dfx.SaveAt(ts=ts)
    sol = dfx.diffeqsolve(dfx.ODETerm(f), method, t0, t1, dt0, y0,
                          args=(signals, params), saveat=saveat,
                          stepsize_controller=ctrl, max_steps=max_steps, throw=False)
    B = y0.shape[1]
    xs = jnp.transpose(sol.ys, (2, 0, 1))                  # (B, n_out, n_x)
    us = jax.vmap(lambda t: inputs_at(signals, t))(ts)     # (n_out, n_u[, B])
    us = (jnp.broadcast_to(us[None], (B,) + us.shape) if shared_u
          else jnp.transpose(us, (2, 0, 1)))
    good = jnp.all(jnp.isfinite(xs) & (jnp.abs(xs) < BLOW_UP), axis=2)     # (B, n_out)
    n_ok = jnp.sum(jnp.cumprod(good, axis=1), axis=1)
    reached = jnp.any(good, axis=0)                      # samples the block reached
    i_end = jnp.clip(n_ok - 1, 0, ts.shape[0] - 1)
    t_end = jnp.where(n_ok > 0, ts[i_end], t0)
    x_end = jnp.take_along_axis(xs, i_end[:, None, None], axis=1)[:, 0]
    u_end = jnp.take_along_axis(us, i_end[:, None, None], axis=1)[:, 0]
    per_robot = jax.vmap(model.derived, in_axes=(None, 0, 0, p_axes))
    ds = jax.vmap(per_robot, in_axes=(0, 1, 1, None), out_axes=1)(ts, xs, us, params)
    d_end = jax.vmap(model.derived, in_axes=(0, 0, 0, p_axes))(t_end, x_end, u_end, params)
    n_ev = len(model.event_names)
    blew = ~jnp.all(good | ~reached[None, :], axis=1)
    if n_ev:
        ev = jax.vmap(jax.vmap(model.events, in_axes=(None, 0, 0, p_axes)),
                      in_axes=(0, 1, 1, None), out_axes=1)(ts, xs, us, params)  # (B,n_out,e)
        fired = jnp.any((ev <= 0) & good[:, :, None], axis=1)
        event = jnp.concatenate([blew[:, None], fired], axis=1)
    else:
        event = blew[:, None]
    steps = jnp.broadcast_to(sol.stats["num_steps"], (B,))
    return {"x": xs, "u": us, "derived": ds, "x_end": x_end, "u_end": u_end, "d_end": d_end,
            "t_end": t_end, "result": jnp.broadcast_to(sol.result._value, (B,)),
            "event": event, "stopped_by_event": jnp.zeros((B,), bool), "num_steps": steps,
            "num_accepted_steps": jnp.broadcast_to(sol.stats["num_accepted_steps"], (B,)),
            "num_rejected_steps": jnp.broadcast_to(sol.stats["num_rejected_steps"], (B,))}


def _solve_one(model, x0, signals, params, t0, t1, ts, dt, rtol, atol, jumps, kinks, *,
               solver, max_steps):
    """:func:`wmrsim.sim.solve` plus inputs and derived quantities at the end time."""
    out = solve(model, x0, signals, params, t0, t1, ts, solver=solver, dt=dt, rtol=rtol,
                atol=atol, jump_ts=jumps, step_ts=kinks, max_steps=max_steps, batched=True)
    import jax.numpy as jnp

    t_end = jnp.where(jnp.isfinite(out["t_end"]), out["t_end"], t0)
    u_end = evaluate(signals, t_end)
    out["u_end"] = u_end
    out["d_end"] = model.derived(t_end, out["x_end"], u_end, params)
    return out


_COMPILED: dict = {}


def _axes_key(sig_axes, p_axes):
    """Hashable form of the batch-axes pytrees (which leaves carry a robot axis): part of
    every compiled-program key of this module."""
    import jax

    is_leaf = lambda x: x is None  # noqa: E731
    tree = (sig_axes, p_axes)
    return (repr(jax.tree_util.tree_structure(tree, is_leaf=is_leaf)),
            tuple(jax.tree_util.tree_leaves(tree, is_leaf=is_leaf)))


def _compiled(kind, model, solver, max_steps, sig_axes, p_axes, has_jumps, has_kinks,
              endpoints=False):
    import jax

    key = (kind, model, solver, max_steps, _axes_key(sig_axes, p_axes), has_jumps, has_kinks,
           endpoints)
    fn = _COMPILED.get(key)
    if fn is not None:
        return fn
    if kind == "vmap":
        one = partial(_solve_one, model, solver=solver, max_steps=max_steps)

        def run(x0, sig, p, t0, t1, ts, dt, rtol, atol, jumps, kinks):
            return jax.vmap(
                lambda a, s, q: one(a, s, q, t0, t1, ts, dt, rtol, atol,
                                    jumps if has_jumps else None,
                                    kinks if has_kinks else None),
                in_axes=(0, sig_axes, p_axes))(x0, sig, p)
    else:
        def run(x0, sig, p, t0, t1, ts, dt, rtol, atol, jumps, kinks):
            return solve_stacked(model, x0.T, sig, sig_axes, p, p_axes, t0, t1, ts,
                                 solver=solver, dt=dt, rtol=rtol, atol=atol,
                                 jump_ts=jumps if has_jumps else None,
                                 step_ts=kinks if has_kinks else None, max_steps=max_steps,
                                 endpoints=endpoints)
    fn = jax.jit(run)
    _COMPILED[key] = fn
    return fn


# ------------------------------------------------------------------------------------------


def simulate_batch(model: Model, x0s, inputs, t_span, params=None, *, method: str = "auto",
                   solver: str = "dopri5", rtol: float = 1e-6, atol: float = 1e-9,
                   dt: float | None = None, dt_out: float | None = None, ts=None,
                   max_steps: int = 100_000, block: int | None = None,
                   sort_blocks: int = DEFAULT_SORT_BLOCKS, devices=None,
                   validate: bool = True, progress=None) -> BatchTrajectory:
    """Simulate a batch of ``n`` robots of one model; return a :class:`BatchTrajectory`.

    Parameters
    ----------
    model: a :class:`~wmrsim.models.base.Model` (one structure for the whole batch).
    x0s: (n, n_x) array, or a mapping state name → number (shared) or (n,) array; missing
        states are 0.
    inputs: mapping input name → a shared signal (number, Table, file spec), an (n,) array of
        per-robot constants, or a :class:`~wmrsim.inputs.Table` with shared ``ts`` (k,) and
        per-robot ``values`` (n, k).
    t_span: ``(t0, t1)`` [s], shared.
    params: None (defaults), a list of n parameter pytrees, or one pytree whose leaves are
        either shaped like the model's default parameters (shared) or carry a leading robot
        axis (n, ...).
    method: ``"auto"`` | ``"stacked"`` | ``"vmap"`` (module docstring). ``auto``: ``vmap`` for
        n = 1, else ``stacked`` (explicit and implicit solvers alike; with robots whose
        right-hand sides have kinks at different times, e.g. stuck wheels under stiff
        friction, a stacked block steps through all of them and ``vmap`` can be as fast).
    solver, rtol, atol, dt, dt_out, ts, max_steps: as :func:`~wmrsim.sim.simulate` (every robot
        is held to rtol/atol in its own RMS norm).
    block: robots per compiled solve (default 1024 stacked, 4096 vmap).
    sort_blocks: ``"stacked"`` only: robots are regrouped by difficulty within consecutive
        groups of ``sort_blocks × block`` robots (by index): a short per-robot pilot solve
        (:func:`difficulty`) counts each robot's steps, and each group's robots are put into
        blocks in that order, so a block's robots need similar steps. 1 or 0: blocks by index.
        A robot's result depends only on the robots of its group, fixed by index.
    devices: jax devices to spread blocks over (default ``jax.devices()``).
    validate: run ``model.validate_params`` for every robot (host side; ≈ µs per robot).
    progress: optional callable ``progress(done_robots, n)`` after each block.

    Bad arguments raise :class:`~wmrsim.errors.InputError` naming the key; robot failures are
    statuses, never exceptions.

    Example
    -------
    >>> import numpy as np
    >>> from wmrsim.batch import simulate_batch
    >>> from wmrsim.models import Unicycle
    >>> b = simulate_batch(Unicycle(), np.zeros((3, 3)), {"v": np.array([1.0, 2.0, 3.0]),
    ...                    "omega": 0.0}, (0.0, 1.0))
    >>> np.round(b.final("x"), 6).tolist()
    [1.0, 2.0, 3.0]
    """
    info = get_solver(solver)
    if method not in METHODS:
        raise InputError(f"method = {method!r}; expected one of {', '.join(METHODS)}",
                         "method")
    try:
        t0, t1 = float(t_span[0]), float(t_span[1])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"expected (t0, t1), got {t_span!r}", "t_span") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"expected finite t0 < t1, got ({t0}, {t1})", "t_span")
    if not info.adaptive and (dt is None or not float(dt) > 0):
        raise InputError(f"solver {solver!r} has a fixed step: give dt > 0 (got {dt!r})", "dt")
    for nm, v in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{nm} = {v!r}; expected a number > 0", nm)
    if block is not None and (isinstance(block, bool) or not isinstance(block, int)
                              or block < 1):
        raise InputError(f"block = {block!r}; expected a positive integer", "block")
    if dt_out is None:
        dt_out = (t1 - t0) / 200 if dt is None else float(dt)
    elif not float(dt_out) > 0:
        raise InputError(f"dt_out = {dt_out!r}; expected > 0", "dt_out")

    n = None
    x_arr = x0s if not isinstance(x0s, Mapping) else None
    if x_arr is not None and np.ndim(x_arr) == 2:
        n = int(np.shape(x_arr)[0])
    sigs, sig_axes, n = _batch_inputs(model, inputs, n)
    p, p_axes, n = _batch_params(model, params, n)
    x0, n = _batch_x0(model, x0s, n)
    # a shared x0 given as (n_x,) with batched inputs/params: broadcast
    if x0.shape[0] == 1 and n is not None and n > 1:
        x0 = np.repeat(x0, n, axis=0)
    n = x0.shape[0]
    # every batched piece must agree on n (x0 fixed it last)
    _batch_inputs(model, inputs, n)
    _batch_params(model, params, n)
    if validate:
        for i in range(n) if _has_batch(p_axes) else range(1):
            try:
                model.validate_params(_take_tree(p, p_axes, i))
            except InputError as e:
                raise InputError(f"robot {i}: {e.detail}", e.where) from None

    if method == "auto":
        method = "vmap" if n == 1 else "stacked"
    grid = _grid(t0, t1, float(dt_out), ts)
    if not info.adaptive:
        max_steps = max(max_steps, int(math.ceil((t1 - t0) / float(dt))) + 2)
    if info.adaptive:
        jumps, kinks = (_pad_times(fn(sigs, t0, t1), t1) for fn in (jump_times, kink_times))
    else:
        jumps = kinks = None
    B = min(n, block or (DEFAULT_BLOCK if method == "stacked" else 4096))

    if isinstance(sort_blocks, bool) or not isinstance(sort_blocks, int) or sort_blocks < 0:
        raise InputError(f"sort_blocks = {sort_blocks!r}; expected an integer ≥ 0",
                         "sort_blocks")

    jax = _jax.setup()
    devs = list(devices) if devices is not None else jax.devices()
    tic = time.perf_counter()
    order = None
    if (method == "stacked" and info.adaptive and not info.implicit and sort_blocks > 1
            and n > B):
        steps = difficulty(model, x0, sigs, sig_axes, p, p_axes, t0, t1, solver=solver,
                           rtol=rtol, atol=atol, devices=devs, n_out=grid.size,
                           max_steps=max_steps, jumps=jumps, kinks=kinks, block=B)
        order = _group_order(steps, B * sort_blocks)
        x0, sigs, p = (x0[order], _index_tree(sigs, sig_axes, order),
                       _index_tree(p, p_axes, order))
    t_pilot = time.perf_counter() - tic
    out = _run_blocks(method, model, solver, max_steps, x0, sigs, sig_axes, p, p_axes, t0, t1,
                      grid, dt, rtol, atol, jumps, kinks, B, devs, progress)
    n_rerun = 0
    if method == "stacked":
        redo = np.flatnonzero(np.any(out["event"], axis=1) | (out["result"] != SUCCESS_CODE))
        n_rerun = int(redo.size)
        if redo.size:
            sub = _run_blocks("vmap", model, solver, max_steps, x0[redo], _index_tree(
                sigs, sig_axes, redo), sig_axes, _index_tree(p, p_axes, redo), p_axes, t0, t1,
                grid, dt, rtol, atol, jumps, kinks, min(redo.size, 4096), devs, None)
            n_ev = out["event"].shape[1]
            for k in out:
                v = sub[k]
                if k == "event" and v.shape[1] != n_ev:
                    v = np.broadcast_to(v, (v.shape[0], n_ev))
                out[k][redo] = v
    if order is not None:                       # back to the caller's robot order
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        out = {k: v[inv] for k, v in out.items()}
        sigs, p = _index_tree(sigs, sig_axes, inv), _index_tree(p, p_axes, inv)
    wall = time.perf_counter() - tic
    b = _assemble(model, info, grid, out, p, p_axes, sigs, sig_axes, method, B, rtol, atol,
                  dt, max_steps, wall, n_rerun, len(devs))
    b.stats["sort_blocks"] = sort_blocks if order is not None else 1
    b.stats["pilot_s"] = t_pilot
    return b


#: Fraction of the time span the difficulty pilot integrates, and its step budget.
PILOT_FRACTION = 0.02
PILOT_MAX_STEPS = 4096
_POWER_ITERATIONS = 12


def difficulty(model: Model, x0, sigs, sig_axes, p, p_axes, t0: float, t1: float, *,
               solver: str = "dopri5", rtol: float = 1e-6, atol: float = 1e-9,
               devices=None, n_out: int = 2, max_steps: int = PILOT_MAX_STEPS, jumps=None,
               kinks=None, block: int | None = None) -> np.ndarray:
    """Per-robot stiffness estimate for grouping a stacked batch: (n,) ``max(ρ(J(x0)),
    ρ(J(x_w)))``, the spectral radius [1/s] of ``J = ∂f/∂x`` at the initial state and at the
    state reached after the first :data:`PILOT_FRACTION` of ``[t0, t1]`` (a stacked pilot
    solve at the run's tolerances), each by :data:`_POWER_ITERATIONS` power iterations with
    Jacobian-vector products. A robot that fails in the pilot counts as the most difficult.

    Why ρ: an explicit solver's step is bounded by its accuracy needs and, for stiff robots
    (the skid-steer's LuGre bristles: ``ρ ≈ σ0 |v| / g(v)``), by its stability region,
    ``h ≲ 3.3 / ρ`` for dopri5 — the bound that sets the steps of the stiffest robot of a
    block. Costs the pilot (about ``PILOT_FRACTION`` of the stacked run) plus ≈ 25
    right-hand-side evaluations per robot. Grouping by it changes which robots share steps,
    never their accuracy: each robot is held to rtol/atol by the error norm.
    """
    import jax

    n = x0.shape[0]
    w = (t1 - t0) * PILOT_FRACTION
    devs = list(devices) if devices is not None else jax.devices()
    B = min(n, block or DEFAULT_BLOCK)
    # The pilot calls the main run's compiled program (same block, output count, step budget,
    # jump/kink arrays: only values differ), so it costs no second compilation.
    ts = np.linspace(t0, t0 + w, max(n_out, 2))
    out = _run_blocks("stacked", model, solver, max_steps, x0, sigs, sig_axes, p,
                      p_axes, t0, t0 + w, ts, None, rtol, atol, jumps, kinks, B, devs, None)
    xw = np.where(np.isfinite(out["x_end"]), out["x_end"], x0)
    rho = _spectral_radius_fn(model, sig_axes, p_axes)
    score = np.empty(n)
    pending = []
    for lo in range(0, n, B):
        idx = np.minimum(np.arange(lo, lo + B), n - 1)
        sig_b, p_b = _index_tree(sigs, sig_axes, idx), _index_tree(p, p_axes, idx)
        dev = devs[(lo // B) % len(devs)]
        args = jax.device_put((np.stack([x0[idx], xw[idx]]), np.array([t0, t0 + w]), sig_b,
                               p_b), dev)
        pending.append((lo, rho(*args)))
    for lo, r in pending:
        hi = min(lo + B, n)
        score[lo:hi] = np.asarray(r)[: hi - lo]
    bad = (out["result"] != SUCCESS_CODE) | ~np.isfinite(score)
    score[bad] = np.inf
    return score


def _spectral_radius_fn(model, sig_axes, p_axes):
    key = ("rho", model, _axes_key(sig_axes, p_axes))
    fn = _COMPILED.get(key)
    if fn is not None:
        return fn
    import jax
    import jax.numpy as jnp

    def one(x, t, sig, q):
        f = lambda y: model.batch_rhs(t, y, evaluate(sig, t), q)  # noqa: E731
        v = jnp.linspace(1.0, 2.0, x.shape[0])              # fixed start: deterministic
        v = v / jnp.linalg.norm(v)
        lam = 0.0
        for _ in range(_POWER_ITERATIONS):
            jv = jax.jvp(f, (x,), (v,))[1]
            lam = jnp.linalg.norm(jv)
            v = jv / jnp.where(lam > 0, lam, 1.0)
        return lam

    per_robot = jax.vmap(one, in_axes=(0, None, sig_axes, p_axes))

    def run(xs, ts, sig, q):                     # xs (2, B, n_x): initial and pilot states
        return jnp.maximum(per_robot(xs[0], ts[0], sig, q), per_robot(xs[1], ts[1], sig, q))

    fn = jax.jit(run)
    _COMPILED[key] = fn
    return fn


def _group_order(score: np.ndarray, group: int) -> np.ndarray:
    """Permutation that sorts robots by ``score`` within consecutive index groups of
    ``group`` robots (stable: ties keep index order)."""
    order = np.arange(score.size)
    for lo in range(0, score.size, group):
        sl = slice(lo, lo + group)
        order[sl] = lo + np.argsort(score[sl], kind="stable")
    return order


def _run_blocks(method, model, solver, max_steps, x0, sigs, sig_axes, p, p_axes, t0, t1, grid,
                dt, rtol, atol, jumps, kinks, B, devs, progress) -> dict:
    import jax

    n = x0.shape[0]
    endpoints = bool(grid.size == 2 and grid[0] == t0 and grid[-1] == t1)
    fn = _compiled(method, model, solver, max_steps, sig_axes, p_axes, jumps is not None,
                   kinks is not None, endpoints and method == "stacked")
    # Blocks are dispatched ahead (jax runs them asynchronously, each device its own queue in
    # order) and fetched in order, at most 4 per device in flight: a device does not wait for
    # a slower block on another one (blocks grouped by stiffness differ in steps), and memory
    # stays bounded by the window, not by n.
    n_blocks = -(-n // B)
    window = 4 * len(devs)
    pending: dict = {}
    acc: dict = {}

    def dispatch(b):
        idx = np.minimum(np.arange(b * B, (b + 1) * B), n - 1)     # pad: repeat the last
        args = (x0[idx], _index_tree(sigs, sig_axes, idx), _index_tree(p, p_axes, idx), t0, t1,
                grid, float(dt) if dt is not None else 0.0, float(rtol), float(atol),
                jumps, kinks)
        pending[b] = fn(*jax.device_put(args, devs[b % len(devs)]))

    for b in range(min(window, n_blocks)):
        dispatch(b)
    for b in range(n_blocks):
        res = {k: np.asarray(v) for k, v in jax.device_get(pending.pop(b)).items()}
        if b + window < n_blocks:
            dispatch(b + window)
        if b == 0:
            acc = {k: np.empty((n,) + v.shape[1:], v.dtype) for k, v in res.items()}
        lo, hi = b * B, min((b + 1) * B, n)
        for k, v in res.items():
            acc[k][lo:hi] = v[: hi - lo]
        if progress is not None:
            progress(hi, n)
    return acc


def _assemble(model, info, grid, out, p, p_axes, sigs, sig_axes, method, B, rtol, atol, dt,
              max_steps, wall, n_rerun, n_dev) -> BatchTrajectory:
    x = out["x"]
    finite = np.all(np.isfinite(x) & (np.abs(x) < BLOW_UP), axis=(1, 2))
    code = out["result"]
    ok_code = (code == SUCCESS_CODE) | out["stopped_by_event"]
    ev = np.asarray(out["event"], bool)
    fired = ev[:, 1:]
    any_fired = fired.any(axis=1) if fired.shape[1] else np.zeros(len(x), bool)
    status = np.where(any_fired & ok_code, "event",
                      np.where(ev[:, 0] | ~ok_code | ~finite, "failed", "success"))
    names = np.asarray(("",) + tuple(model.event_names), dtype=object)
    first = np.where(any_fired, np.argmax(np.pad(fired, ((0, 0), (1, 0))), axis=1), 0)
    event = np.where(status == "event", names[first], "").astype(str)
    t_end = np.asarray(out["t_end"], float)
    t_end = np.where(np.isfinite(t_end), t_end, grid[0])
    stats = {"method": method, "solver": info.name, "rtol": rtol if info.adaptive else None,
             "atol": atol if info.adaptive else None, "dt": dt, "block": B, "devices": n_dev,
             "wall_s": wall, "n_rerun": n_rerun, "n_robots": int(len(x)),
             "mean_steps": float(np.mean(out["num_steps"]))}
    raw = {"out": out, "model": model, "params": p, "p_axes": p_axes, "signals": sigs,
           "sig_axes": sig_axes, "info": info, "rtol": rtol, "atol": atol, "dt": dt,
           "max_steps": max_steps}
    return BatchTrajectory(
        t=grid, x=x, u=out["u"], derived=out["derived"], x_end=out["x_end"],
        u_end=out["u_end"], d_end=out["d_end"], t_end=t_end, status=status, event=event,
        num_steps=np.asarray(out["num_steps"]), state_names=tuple(model.state_names),
        state_units=tuple(model.state_units), input_names=tuple(model.input_names),
        input_units=tuple(model.input_units), derived_names=tuple(model.derived_names),
        derived_units=tuple(model.derived_units), model=model.name, stats=stats, _raw=raw)
