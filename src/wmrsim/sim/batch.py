"""Batches of robots: :func:`simulate_batch` → :class:`BatchTrajectory`.

``simulate_batch(model, x0s, inputs, t_span, params)`` simulates ``n`` robots of one model
structure with their own initial states, inputs and parameter values, and returns batched
arrays ``(n_robots, n_t, ...)`` with the model's names and units and a status per robot.

Two ways of integrating a batch (``method``):

``"stacked"`` (default for n > 1)
    The robots of a *block* are one diffrax system with state laid out ``(n_x, n_block)``
    (:mod:`wmrsim.sim.stacked`): every stage is one vectorised array operation, and the error
    norm is the **maximum over robots of each robot's RMS** error, so every robot keeps the
    accuracy ``rtol``/``atol`` it would have alone. All robots of a block take the same steps.
    An implicit solver (``kvaerno5``) works the same way, its Newton systems solved robot by
    robot.
``"vmap"``
    ``jax.vmap`` of the per-robot :func:`wmrsim.sim.solve`: each robot has its own steps,
    its own event location, its own result (with explicit solvers to the last bits of the
    scalar ``sin``/``cos``, which a batch evaluates by polynomial and ``simulate`` by XLA,
    :mod:`wmrsim.sim._lowering`; with ``kvaerno5`` also to the rounding of the Newton
    solves, which use the vectorised elimination here and LAPACK in ``simulate``) — but a
    vmapped while loop runs until the slowest robot of the block is done. Used for n = 1
    and to re-run the robots the stacked pass marked.

Per-robot failure in the stacked system: a robot whose state leaves the finite range
(non-finite, or ``|x| ≥ 1e12`` as in :func:`~wmrsim.sim.simulate`) is **frozen**: its column
holds NaN from then on, and the error norm ignores it — it neither stops nor slows the others.
Terminating events (e.g. a jackknife) cannot stop one column of a shared system: the stacked
pass checks the event functions at the output samples and marks robots whose event function
reached ≤ 0. Every robot that failed or fired an event in the stacked pass is then re-run
alone with ``"vmap"``, so its status, message, event time and samples are those of
:func:`~wmrsim.sim.simulate`. (An event that fires and clears again between two output
samples is not seen by the stacked pass; use ``method="vmap"`` when that matters.)

Blocks and devices: robots are integrated in blocks of ``block`` robots fixed by robot index,
so a robot's result never depends on how a caller chunks a large batch (a multiple of
``block``). The block solve is one program compiled once for all ``jax.devices()``, each call
integrating one block per device side by side (:func:`wmrsim.sim.stacked.spmd`) — with
``XLA_FLAGS=--xla_force_host_platform_device_count=2`` (which the ``wmrsim`` command sets for
sweeps) both cores of a 2-core host work; on a GPU the same code runs unchanged.
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import jax
import numpy as np

from .._float64 import with_float64
from ..errors import InputError, suggest
from ..inputs.signals import Table, parse_signal
from ..models.base import Model
from ._block import has_batch as _has_batch
from .integrate import (
    break_times,
    check_input_names,
    check_settings,
    output_grid,
    trajectory_from_output,
)
from .outcome import BLOW_UP, SUCCESS, classify
from .solvers import get_solver
from .stacked import (
    DEFAULT_BLOCK,
    VMAP_BLOCK,
    breaks_before,
    difficulty,
    group_order,
    index_tree,
    run_blocks,
)
from .stiffness import choose_solver
from .trajectory import Trajectory, _html_table, _need

__all__ = ["BatchTrajectory", "simulate_batch", "stack_params", "METHODS",
           "DEFAULT_SORT_BLOCKS"]

METHODS = ("auto", "stacked", "vmap")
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
        ``wall_s``, ``n_rerun``: robots re-run alone after the stacked pass, ``sort_blocks``,
        ``pilot_s``; ``solver_choice`` for ``solver="auto"``; ``warnings``: the parameter
        warnings of the robots, one record ``{kind, message, robots, first_robots}`` per
        kind, see :func:`warning_kind`).
    params: the parameter pytree (numpy leaves; leaves with a robot axis where
        ``param_axes`` says 0).

    A BatchTrajectory is data: :meth:`robot` builds robot ``i``'s
    :class:`~wmrsim.sim.trajectory.Trajectory` from these arrays (the model object kept here
    gives only names, units and the words of its events; nothing is integrated again).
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
    params: object = None
    param_axes: object = None
    _solver_out: dict = field(default_factory=dict, repr=False)  # per-robot codes and counts
    _model: Model | None = field(default=None, repr=False)

    def _lines(self) -> list[tuple[str, str]]:
        c = self.counts()
        nt = int(self.t.shape[0])
        rng = f"[{self.t[0]:.6g}, {self.t[-1]:.6g}] s" if nt else "(no samples)"
        ev = ", ".join(f"{k}: {v}" for k, v in c["events"].items())
        return [("model", self.model or "?"), ("robots", str(len(self))),
                ("status", f"{c['success']} success, {c['event']} event"
                 + (f" ({ev})" if ev else "") + f", {c['failed']} failed"),
                ("samples", f"{nt} samples, t in {rng}"),
                ("states", ", ".join(self.state_names)),
                ("inputs", ", ".join(self.input_names) or "(none)"),
                ("derived", f"{len(self.derived_names)} columns"),
                ("method", f"{self.stats.get('method', '?')} ({self.stats.get('solver', '?')})"),
                ("steps", f"at most {int(np.max(self.num_steps))} steps a robot"
                 if self.num_steps.size else "? steps")]

    def __repr__(self) -> str:
        """A few lines: model, robots, status counts, samples and time range, names, method
        (never the arrays)."""
        d = dict(self._lines())
        return (f"<BatchTrajectory {d['model']}: {d['robots']} robots ({d['status']}), "
                f"{d['samples']}, {d['method']}, {d['steps']}>\n"
                f"  states: {d['states']}\n  inputs: {d['inputs']}")

    def _repr_html_(self) -> str:
        """Jupyter's view: a small summary table."""
        return _html_table("BatchTrajectory", self._lines())

    def to_xarray(self):
        """The batch as an :class:`xarray.Dataset` with dims ``robot`` (n) × ``time`` (n_t)
        and one data variable per state, input and derived quantity (:attr:`names`), each
        (n, n_t) with its unit in ``.attrs["units"]``. Samples a robot never reached are
        NaN or inf as in :attr:`x`; see the ``valid`` (robot, time) variable.

        Coordinates: ``time`` [s], ``robot`` (0 … n-1); along ``robot``: ``status``,
        ``event``, ``t_end`` [s] and every model parameter whose value differs between
        robots: a scalar as ``param.<name>`` (e.g. ``param.d``), each differing element j of a
        1-D array parameter as ``param.<name>[j]`` (e.g. ``param.L[1]``, trailers), with its
        ``units`` attribute where the parameter class declares one (``units`` class
        attribute, e.g. the skid-steer's and the friction laws'); attributes ``model``,
        ``method``, ``solver``, ``rtol``, ``atol``. Needs xarray
        (``pip install wmrsim[tables]``); raises ImportError naming that extra when missing.
        """
        xr = _need("xarray")
        dims = ("robot", "time")
        data = {}
        for names, units, arr in ((self.state_names, self.state_units, self.x),
                                  (self.input_names, self.input_units, self.u),
                                  (self.derived_names, self.derived_units, self.derived)):
            for k, (nm, un) in enumerate(zip(names, units)):
                data[nm] = xr.Variable(dims, np.asarray(arr[..., k]), attrs={"units": un})
        data["valid"] = xr.Variable(dims, self.valid)
        coords = {"time": xr.Variable("time", np.asarray(self.t, float), attrs={"units": "s"}),
                  "robot": np.arange(len(self)),
                  "status": ("robot", np.asarray(self.status, str)),
                  "event": ("robot", np.asarray(self.event, str)),
                  "t_end": xr.Variable("robot", np.asarray(self.t_end, float),
                                       attrs={"units": "s"})}
        if self.params is not None and self.param_axes is not None:
            names, leaves, _ = _leaf_paths(self.params)
            _, axes, _ = _leaf_paths(self.param_axes)
            for nm, a, ax in zip(names, leaves, axes):
                a = np.asarray(a)
                if ax != 0 or a.ndim not in (1, 2) or a.shape[0] != len(self):
                    continue
                un = _param_unit(self.params, nm)
                at = {"units": un} if un else None
                if a.ndim == 1:
                    if np.any(a != a[0]):
                        coords[f"param.{nm}"] = xr.Variable("robot", a, attrs=at)
                    continue
                for j in range(a.shape[1]):      # an array parameter: one coord per element
                    if np.any(a[:, j] != a[0, j]):
                        coords[f"param.{nm}[{j}]"] = xr.Variable("robot", a[:, j], attrs=at)
        attrs = {"model": self.model, "method": str(self.stats.get("method")),
                 "solver": str(self.stats.get("solver"))}
        attrs.update({k: float(self.stats[k]) for k in ("rtol", "atol")
                      if isinstance(self.stats.get(k), (int, float))})
        return xr.Dataset(data, coords=coords, attrs=attrs)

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
        """Robot ``i`` as a :class:`~wmrsim.sim.trajectory.Trajectory` (equal to what
        :func:`~wmrsim.sim.simulate` returns for it with the ``"vmap"`` method)."""
        out = {k: v[i] for k, v in self._solver_out.items()}
        out.update(x=self.x[i], u=self.u[i], derived=self.derived[i], x_end=self.x_end[i],
                   u_end=self.u_end[i], d_end=self.d_end[i])
        s = self.stats
        info = get_solver(s["solver"])
        p = index_tree(self.params, self.param_axes, i)
        return trajectory_from_output(self._model, p, self.t.copy(), out, info, s["rtol"],
                                      s["atol"], s["dt"], s.get("wall_s", 0.0) / max(len(self), 1),
                                      s["max_steps"])


# ------------------------------------------------------------------------------------------
# Batch specification → host arrays with a robot axis


def stack_params(params_list: Sequence):
    """Stack per-robot parameter pytrees into one pytree with a leading robot axis (n, ...)."""
    if not params_list:
        raise InputError("expected at least one parameter set", "params")
    return jax.tree_util.tree_map(lambda *a: np.stack([np.asarray(v, float) for v in a]),
                                  *params_list)


def _param_unit(params, name: str) -> str:
    """The unit of parameter ``name`` (a dotted path such as ``friction.sigma0``) from the
    ``units`` class attribute of the object holding it; ``""`` where none is declared."""
    obj = params
    parts = name.split(".")
    try:
        for k in parts[:-1]:
            obj = obj[k] if isinstance(obj, dict) else getattr(obj, k)
    except (AttributeError, KeyError, TypeError):
        return ""
    units = getattr(obj, "units", None)
    return str(units.get(parts[-1], "")) if isinstance(units, dict) else ""


def _leaf_paths(tree):
    flat, tdef = jax.tree_util.tree_flatten_with_path(tree)
    names = [".".join(str(getattr(k, "name", getattr(k, "key", getattr(k, "idx", k))))
                      for k in path) for path, _ in flat]
    return names, [v for _, v in flat], tdef


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: Robot indices listed per warning kind (``first_robots``).
MAX_LISTED_ROBOTS = 10


def warning_kind(category: str, message: str) -> tuple[str, str]:
    """The key warnings are counted under: the category's name and the message with its
    numbers replaced by ``#`` (robots whose parameters break the same condition by different
    amounts are one kind)."""
    return category, _NUMBER.sub("#", message)


def merge_warnings(groups: Sequence[dict]) -> list[dict]:
    """Merge warning records ``{kind, message, robots, first_robots}`` of the same
    :func:`warning_kind` (e.g. from the chunks of a sweep, in robot order): counts added,
    the first message and the first :data:`MAX_LISTED_ROBOTS` robot indices kept."""
    out: dict[tuple[str, str], dict] = {}
    for g in groups:
        key = warning_kind(g["kind"], g["message"])
        if key not in out:
            out[key] = {"kind": g["kind"], "message": g["message"], "robots": 0,
                        "first_robots": []}
        o = out[key]
        o["robots"] += int(g["robots"])
        o["first_robots"] = (o["first_robots"] + list(g["first_robots"]))[:MAX_LISTED_ROBOTS]
    return list(out.values())


def _validate_robots(model: Model, p, p_axes, n: int, first: int = 0) -> list[dict]:
    """``model.validate_params`` for every robot (once when no parameter is per robot; once
    on the whole batch when :attr:`~wmrsim.models.base.Model.validates_batches` and that call
    neither raises nor warns).
    Warnings raised there are collected and re-issued once per :func:`warning_kind`, as
    ``"<count> of <n> robots (first: robot <i>): <first robot's message>"``; returned as
    records ``{kind, message, robots, first_robots}``. An :class:`InputError` names the
    robot (``first + i`` for the i-th robot of ``p``: its index in a larger run)."""
    batched = _has_batch(p_axes)
    if batched and model.validates_batches:
        # all robots in one call; one by one (below) only to name the robot of a problem
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model.validate_params(p)
                clean = not caught
            except (InputError, TypeError, ValueError):
                clean = False
        if clean:
            return []
    records: list[dict] = []
    cats: dict[str, type] = {}
    for i in range(n) if batched else range(1):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model.validate_params(index_tree(p, p_axes, i))
            except InputError as e:
                raise InputError(f"robot {first + i}: {e.detail}", e.where) from None
        seen = set()
        for w in caught:
            msg = str(w.message)
            if msg in seen:
                continue
            seen.add(msg)
            cats[w.category.__name__] = w.category
            first = [i] if batched else list(range(min(n, MAX_LISTED_ROBOTS)))
            records.append({"kind": w.category.__name__, "message": msg,
                            "robots": 1 if batched else n, "first_robots": first})
    merged = merge_warnings(records)
    for g in merged:
        first = g["first_robots"][0]
        warnings.warn(f"{g['robots']} of {n} robots (first: robot {first}): {g['message']}",
                      cats[g["kind"]], stacklevel=3)
    return merged


def _batch_params(model: Model, params, n: int | None):
    """(params pytree of numpy leaves, axes pytree 0/None, n). Leaves shaped like the model's
    default parameters are shared; leaves with one extra leading axis are per robot."""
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


def _batch_x0(model: Model, x0s, n: int | None):
    names = model.state_names
    if isinstance(x0s, Mapping):
        for k in x0s:
            if k not in names:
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
    check_input_names(model, inputs)
    signals, axes = [], []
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
            signals.append(Table(np.array([0.0]), a[:, None], "previous"))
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
            signals.append(Table(ts, vals, v.interp))
            axes.append(Table(None, 0, v.interp))
        else:
            signals.append(parse_signal(v, where))
            axes.append(None)
    return tuple(signals), tuple(axes), n


# ------------------------------------------------------------------------------------------


@with_float64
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
    inputs: mapping input name → a shared signal (number, Signal, plain data), an (n,) array
        of per-robot constants, or a :class:`~wmrsim.inputs.signals.Table` with shared ``ts``
        (k,) and per-robot ``values`` (n, k).
    t_span: ``(t0, t1)`` [s], shared.
    params: None (defaults), a list of n parameter pytrees, or one pytree whose leaves are
        either shaped like the model's default parameters (shared) or carry a leading robot
        axis (n, ...).
    method: ``"auto"`` | ``"stacked"`` | ``"vmap"`` (module docstring). ``auto``: ``vmap`` for
        n = 1, else ``stacked`` (explicit and implicit solvers alike; with robots whose
        right-hand sides have kinks at different times, e.g. stuck wheels under stiff
        friction, a stacked block steps through all of them and ``vmap`` can be as fast).
        A sampled controller's resets run on both with ``dopri5`` (refused otherwise:
        :mod:`wmrsim.sim.capabilities`).
    solver, rtol, atol, dt, dt_out, ts, max_steps: as :func:`~wmrsim.sim.simulate` (every robot
        is held to rtol/atol in its own RMS norm). ``solver="auto"`` is decided once for the
        batch, on robot 0 (:func:`~wmrsim.sim.stiffness.choose_solver`).
    block: robots per compiled solve (default 256 stacked, 4096 vmap).
    sort_blocks: ``"stacked"`` only: robots are regrouped by difficulty within consecutive
        groups of ``sort_blocks × block`` robots (by index): a short per-robot pilot solve
        (:func:`~wmrsim.sim.stacked.difficulty`) estimates each robot's stiffness, and each
        group's robots are put into blocks in that order, so a block's robots need similar
        steps. 1 or 0: blocks by index. A robot's result depends only on the robots of its
        group, fixed by index.
    devices: jax devices to spread blocks over (default ``jax.devices()``).
    validate: run ``model.validate_params`` for every robot (host side): in one call on the
        batch's parameters when the model's checks are elementwise
        (:attr:`~wmrsim.models.base.Model.validates_batches`: the skid-steer models with the
        built-in laws, ≈ 0.2 ms for 2,048 robots), robot by robot otherwise (≈ 0.2 ms per
        robot) and whenever that call raises or warns, to name the robot.
        Its warnings (e.g. a LuGre passivity :class:`~wmrsim.friction.FrictionWarning`) are
        issued once per kind for the whole call, with the number of robots, and recorded in
        ``stats["warnings"]``.
    progress: optional callable ``progress(done_robots, n)`` after each block.

    Runs in float64 whatever the process's JAX setting. Bad arguments raise
    :class:`~wmrsim.errors.InputError` naming the key; robot failures are statuses, never
    exceptions.

    Example
    -------
    >>> import numpy as np
    >>> from wmrsim.models import Unicycle
    >>> b = simulate_batch(Unicycle(), np.zeros((3, 3)), {"v": np.array([1.0, 2.0, 3.0]),
    ...                    "omega": 0.0}, (0.0, 1.0))
    >>> np.round(b.final("x"), 6).tolist()
    [1.0, 2.0, 3.0]
    """
    s = check_settings(solver, t_span, rtol, atol, dt, dt_out, max_steps)
    if method not in METHODS:
        raise InputError(f"method = {method!r}; expected one of {', '.join(METHODS)}",
                         "method")
    if block is not None and (isinstance(block, bool) or not isinstance(block, int)
                              or block < 1):
        raise InputError(f"block = {block!r}; expected a positive integer", "block")
    if isinstance(sort_blocks, bool) or not isinstance(sort_blocks, int) or sort_blocks < 0:
        raise InputError(f"sort_blocks = {sort_blocks!r}; expected an integer ≥ 0",
                         "sort_blocks")
    t0, t1 = s.t0, s.t1

    n = None
    x_arr = x0s if not isinstance(x0s, Mapping) else None
    if x_arr is not None and np.ndim(x_arr) == 2:
        n = int(np.shape(x_arr)[0])
    u, u_axes, n = _batch_inputs(model, inputs, n)
    p, p_axes, n = _batch_params(model, params, n)
    x0, n = _batch_x0(model, x0s, n)
    # a shared x0 given as (n_x,) with batched inputs/params: broadcast
    if x0.shape[0] == 1 and n is not None and n > 1:
        x0 = np.repeat(x0, n, axis=0)
    n = x0.shape[0]
    # every batched piece must agree on n (x0 fixed it last)
    _batch_inputs(model, inputs, n)
    _batch_params(model, params, n)
    warned: list[dict] = []
    if validate:
        warned = _validate_robots(model, p, p_axes, n)

    choice = None
    if s.solver == "auto":
        solver, choice = choose_solver(model, x0[0], index_tree(u, u_axes, 0), (t0, t1),
                                       index_tree(p, p_axes, 0))
    info = get_solver(solver)
    if method == "auto":
        method = "vmap" if n == 1 else "stacked"
    if model.has_reset:
        from .capabilities import path_of, require

        require(path_of(solver, method), "resets", solver, "method")
    grid = output_grid(t0, t1, s.dt_out, ts)
    steps = s.max_steps
    if not info.adaptive:
        steps = max(steps, int(np.ceil((t1 - t0) / s.dt)) + 2)
    jumps, kinks = break_times(u, t0, t1, info)
    # a stacked block whose inputs have no break point before t1 (only the padding beyond it)
    # runs without any: the stacked dopri5 then takes wmrsim's own loop (stacked.solve_stacked)
    s_jumps, s_kinks = breaks_before(jumps, t1), breaks_before(kinks, t1)
    B = min(n, block or (DEFAULT_BLOCK if method == "stacked" else VMAP_BLOCK))

    # each device once: the blocks are one program over a mesh of distinct devices
    devs = list(dict.fromkeys(devices)) if devices is not None else jax.devices()
    if not devs:
        raise InputError("devices = []; expected at least one jax device", "devices")
    tic = time.perf_counter()
    order = None
    xs, us, ps = x0, u, p                   # the robots in the order they are integrated
    if (method == "stacked" and info.adaptive and not info.implicit and sort_blocks > 1
            and n > B):
        score = difficulty(model, x0, u, u_axes, p, p_axes, (t0, t1), solver=solver,
                           rtol=s.rtol, atol=s.atol, devices=devs, n_out=grid.size,
                           max_steps=steps, jumps=s_jumps, kinks=s_kinks, block=B)
        order = group_order(score, B * sort_blocks)
        xs, us, ps = x0[order], index_tree(u, u_axes, order), index_tree(p, p_axes, order)
    t_pilot = time.perf_counter() - tic
    stacked = method == "stacked"
    # results land in the caller's robot order (row order[j] for the j-th robot integrated)
    out = run_blocks(method, model, solver, steps, xs, us, u_axes, ps, p_axes, t0, t1, grid,
                     s.dt, s.rtol, s.atol, s_jumps if stacked else jumps,
                     s_kinks if stacked else kinks, B, devs, progress, order)
    n_rerun = 0
    if method == "stacked":
        redo = np.flatnonzero(np.any(out["event"], axis=1) | (out["result"] != SUCCESS))
        n_rerun = int(redo.size)
        if redo.size:
            sub = run_blocks("vmap", model, solver, steps, x0[redo], index_tree(u, u_axes, redo),
                             u_axes, index_tree(p, p_axes, redo), p_axes, t0, t1, grid, s.dt,
                             s.rtol, s.atol, jumps, kinks, min(redo.size, VMAP_BLOCK), devs)
            n_ev = out["event"].shape[1]
            for k in out:
                v = sub[k]
                if k == "event" and v.shape[1] != n_ev:
                    v = np.broadcast_to(v, (v.shape[0], n_ev))
                out[k][redo] = v
    wall = time.perf_counter() - tic
    stats = {"method": method, "solver": info.name,
             "rtol": s.rtol if info.adaptive else None,
             "atol": s.atol if info.adaptive else None, "dt": s.dt, "block": B,
             "devices": len(devs), "wall_s": wall, "n_rerun": n_rerun, "n_robots": int(n),
             "mean_steps": float(np.mean(out["num_steps"])), "max_steps": steps,
             "sort_blocks": sort_blocks if order is not None else 1, "pilot_s": t_pilot}
    if choice is not None:
        stats["solver_choice"] = choice
    stats["warnings"] = warned
    return _assemble(model, grid, out, p, p_axes, stats)


def _assemble(model: Model, grid, out: dict, p, p_axes, stats: dict) -> BatchTrajectory:
    """The :class:`BatchTrajectory` of a batch's block outputs (the rules of
    :mod:`wmrsim.sim.outcome`, per robot)."""
    x = out["x"]
    finite = np.all(np.isfinite(x) & (np.abs(x) < BLOW_UP), axis=(1, 2))
    status, reason, first = classify(out["result"], out["event"], finite)
    names = np.asarray(tuple(model.event_names) or ("",), dtype=object)
    event = np.where(reason == "event", names[np.maximum(first, 0)], "").astype(str)
    t_end = np.asarray(out["t_end"], float)
    t_end = np.where(np.isfinite(t_end), t_end, grid[0])
    solver_out = {k: out[k] for k in ("result", "event", "t_end", "num_steps",
                                      "num_accepted_steps", "num_rejected_steps")}
    return BatchTrajectory(
        t=grid, x=x, u=out["u"], derived=out["derived"], x_end=out["x_end"],
        u_end=out["u_end"], d_end=out["d_end"], t_end=t_end, status=status, event=event,
        num_steps=np.asarray(out["num_steps"]), state_names=tuple(model.state_names),
        state_units=tuple(model.state_units), input_names=tuple(model.input_names),
        input_units=tuple(model.input_units), derived_names=tuple(model.derived_names),
        derived_units=tuple(model.derived_units), model=model.plant.name, stats=stats, params=p,
        param_axes=p_axes, _solver_out=solver_out, _model=model)
