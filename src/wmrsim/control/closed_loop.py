"""A plant model, a controller and a reference composed into one model: the closed loop.

:class:`ClosedLoop` is a :class:`~wmrsim.models.base.Model` like any other — ``simulate``,
``simulate_batch``, sweeps and ``jax.grad`` run it with no special path. Its parameter pytree
(:class:`ClosedLoopParams`) holds the plant's, the controller's and the reference's numbers
and the input limits, so a sweep over gains or a gradient with respect to them needs nothing
new. With ``x`` the plant state, ``z`` the controller's states and ``r(t)`` the reference::

    continuous:  c(t) = controller(t, x(t) + n(t), z, r(t)) + u_ext(t)
                 u(t) = clip(c(t), u_min, u_max)
    sampled:     at t_k = t0 + k T:  c_k = controller(t_k, x(t_k) + n(t_k), z, r(t_k)) + u_ext(t_k)
                                     u_k = u_{k-1} + clip(clip(c_k, u_min, u_max) − u_{k-1},
                                                          −ρ T, ρ T)
                 u(t) = u_k for t_k ≤ t < t_{k+1}           (zero-order hold)
    ẋ = plant.rhs(t, x, u, p_plant),   ż = controller.state_rate(t, x + n, z, r(t))

(``clip`` and the rate step are the controller's :meth:`~wmrsim.control.base.Controller.limit`
and :meth:`~wmrsim.control.base.Controller.rate_step`: a wheel-speed controller scales the whole
command instead, :mod:`wmrsim.control.drive`.)

``u_ext`` are the closed loop's inputs, named like the plant's (feedforward or disturbance
added to the command before the limits; 0 when not given in a scenario), ``n`` optional
measurement noise: one more input ``noise_<state>`` per noisy state (a held table of seeded
draws in scenario files). ``ρ`` the rate limits [unit/s] (sampled loops only).

Controller states are integrated in continuous time; a sampled loop accepts only those the
controller flags as estimators (:meth:`~wmrsim.control.base.Controller.estimator_states`: a
path follower's progress point), an integrator makes the controller continuous-only.
Sampled loops hold ``u_k`` in states ``held_<input>``, the raw command in ``cmd_<input>``, and
count samples in ``samples``; the engine steps onto every sample instant
(:meth:`ClosedLoop.next_reset`) and applies :meth:`ClosedLoop.reset` there, so no sample is
skipped. The compact ``dopri5`` loops (``simulate``, and batches on the stacked or vmapped
method) apply the resets; diffrax's solve refuses a sampled loop (so ``jax.grad`` needs a
continuous controller; :mod:`wmrsim.sim.capabilities`).

Derived columns: the plant's, then ``ref_x``, ``ref_y``, ``ref_theta``, ``ref_v`` (the
reference pose and speed), ``e_along``, ``e_cross``, ``e_heading`` (the errors of the
controller's tracked pose, :meth:`~wmrsim.control.base.Controller.tracked_pose`, in the
reference frame, :func:`~wmrsim.control.reference.track_errors`; for a path follower at the
path's nearest point — the controller's own in-order, windowed one,
:meth:`~wmrsim.control.controllers._path.PathFollower.nearest` — ``e_along`` then the
arc-length lag behind the time law),
``<input>_cmd`` (the command before limits) and ``<input>_applied`` (what the plant gets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from .._float64 import with_float64
from ..errors import InputError
from ..models.base import Model
from .base import Controller
from .reference import Reference, track_errors

__all__ = ["ClosedLoop", "ClosedLoopParams", "control_metrics", "summary_words",
           "output_trajectory", "applied_columns", "report_options"]

#: The reference and error columns every closed loop adds to the plant's derived columns.
REF_COLUMNS = ("ref_x", "ref_y", "ref_theta", "ref_v", "e_along", "e_cross", "e_heading",
               "ref_s", "ref_ds", "ref_tangent")
REF_UNITS = ("m", "m", "rad", "m/s", "m", "m", "rad", "m", "m/s", "rad")
#: Arrays of the reference or gains longer than this are summarised in meta.json.
PARAMS_ARRAY_MAX = 64


def _floats(a):
    """Plain numbers and lists as float64 numpy arrays; JAX arrays (traced ones) as they are."""
    import jax

    return a if isinstance(a, jax.Array) else np.asarray(a, dtype=float)


class ClosedLoopParams(eqx.Module):
    """Numbers of a closed loop: ``plant`` (the plant's pytree), ``controller`` (gains),
    ``reference`` (:class:`~wmrsim.control.reference.Reference`), ``u_min``/``u_max`` (n_u,)
    input limits (±inf: none), ``rate_max`` (n_u,) rate limits [unit/s] (inf: none)."""

    plant: object
    controller: object
    reference: Reference
    u_min: ArrayLike = eqx.field(converter=_floats)
    u_max: ArrayLike = eqx.field(converter=_floats)
    rate_max: ArrayLike = eqx.field(converter=_floats)


@dataclass(frozen=True, eq=False)
class ClosedLoop(Model):
    """``plant`` driven by ``controller`` (module docstring). ``period``: sample period T [s]
    (None: continuous); ``noise_states``: plant states with a measurement-noise input;
    ``defaults``: the parameters :meth:`default_params` returns (a scenario's: its reference,
    gains and limits; default: a line at 0.5 m/s, the controller's default gains, no limits).
    The kind of reference (curve, time law, sample count) is structure: it is in
    :meth:`structure_key`, its numbers are not."""

    #: The robot's own model (a field without default: it overrides
    #: :attr:`~wmrsim.models.base.Model.plant`, the model itself for a plain model).
    plant: Model = field()
    controller: Controller
    period: float | None = None
    noise_states: tuple[str, ...] = ()
    defaults: ClosedLoopParams | None = None

    def __post_init__(self):
        if self.period is not None:
            T = float(self.period)
            if not (math.isfinite(T) and T > 0):
                raise InputError(f"period = {self.period!r}; expected T > 0 s", "rate")
            object.__setattr__(self, "period", T)
            est = set(self.controller.estimator_states(self.plant))
            held = [n for n in self.controller.state_names(self.plant) if n not in est]
            if held:
                raise InputError(f"the {self.controller.name!r} controller has states of its "
                                 f"own ({', '.join(held)}: an integrator); it runs in "
                                 "continuous time only: drop rate", "controller.rate")
        for s in self.noise_states:
            if s not in self.plant.state_names:
                raise InputError(f"unknown state {s!r}; the {self.plant.name} model's states: "
                                 f"{', '.join(self.plant.state_names)}", "controller.noise")
        object.__setattr__(self, "noise_states", tuple(self.noise_states))

    #: A closed loop wraps its plant (:attr:`~wmrsim.models.base.Model.is_closed_loop`): the
    #: robot's own structure (a trailer chain's ``n``, a skid-steer's ``friction``) and its
    #: registry entry are read from :attr:`plant`, never through the loop.
    is_closed_loop = True

    def plant_params(self, params):
        """The plant's parameters ``params.plant`` of the loop's ``params``."""
        return params.plant

    # -- names ----------------------------------------------------------------------------
    @property
    def name(self):
        """The loop's own name, ``<plant>+<controller>`` (``unicycle+kanayama``): what its
        messages and its compiled programs are called. It is no registry key: the robot's
        entry, and a run's ``model`` field (``meta.json``, the exports), is
        ``plant.name`` (:attr:`~wmrsim.models.base.Model.plant`). The loop forwards no
        attribute of its plant."""
        return f"{self.plant.name}+{self.controller.name}"

    @property
    def description(self):
        return f"{self.plant.name} under {self.controller.name} control"

    @property
    def pose_names(self):
        return self.plant.pose_names

    @property
    def steer_columns(self):
        return self.plant.steer_columns

    @property
    def event_names(self):
        return self.plant.event_names

    def event_message(self, name, t, x):
        return self.plant.event_message(name, t, np.asarray(x)[: self._n])

    @property
    def sampled(self) -> bool:
        return self.period is not None

    @property
    def has_reset(self) -> bool:
        return self.sampled

    @property
    def _n(self) -> int:
        return len(self.plant.state_names)

    @property
    def _nz(self) -> int:
        return len(self.controller.state_names(self.plant))

    @property
    def _nu(self) -> int:
        return len(self.plant.input_names)

    @property
    def state_names(self):
        held = ()
        if self.sampled:
            held = (tuple(f"held_{n}" for n in self.plant.input_names)
                    + tuple(f"cmd_{n}" for n in self.plant.input_names) + ("samples",))
        return tuple(self.plant.state_names) + tuple(self.controller.state_names(self.plant)) \
            + held

    @property
    def state_units(self):
        held = ()
        if self.sampled:
            held = tuple(self.plant.input_units) * 2 + ("1",)
        return tuple(self.plant.state_units) + tuple(self.controller.state_units(self.plant)) \
            + held

    @property
    def input_names(self):
        return tuple(self.plant.input_names) + tuple(f"noise_{s}" for s in self.noise_states)

    @property
    def input_units(self):
        u = dict(zip(self.plant.state_names, self.plant.state_units))
        return tuple(self.plant.input_units) + tuple(u[s] for s in self.noise_states)

    @property
    def derived_names(self):
        ins = self.plant.input_names
        return (tuple(self.plant.derived_names) + REF_COLUMNS + tuple(f"{n}_cmd" for n in ins)
                + tuple(f"{n}_applied" for n in ins))

    @property
    def derived_units(self):
        return (tuple(self.plant.derived_units) + REF_UNITS + tuple(self.plant.input_units) * 2)

    def structure_key(self):
        import jax

        p = self.default_params()
        shapes = tuple(np.shape(v) for v in jax.tree_util.tree_leaves(p))
        return ("closed_loop", self.plant.structure_key(), type(self.controller).__name__,
                self.controller.structure_key(), self.period, self.noise_states,
                str(jax.tree_util.tree_structure(p)), shapes)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, ClosedLoop) and self.structure_key() == other.structure_key()

    # -- parameters -----------------------------------------------------------------------
    def default_params(self):
        """:attr:`defaults`, or: plant and controller defaults, a line ``y = 0`` at 0.5 m/s,
        no limits."""
        if self.defaults is not None:
            return self.defaults
        from .reference import ConstantSpeed, Line

        nu = self._nu
        return ClosedLoopParams(self.plant.default_params(),
                                self.controller.default_params(self.plant),
                                Reference(Line(), ConstantSpeed()), np.full(nu, -np.inf),
                                np.full(nu, np.inf), np.full(nu, np.inf))

    def validate_params(self, params) -> None:
        self.plant.validate_params(params.plant)
        self.controller.validate_params(params.controller)
        self.controller.check_reference(self.plant, params.controller, params.reference)
        lo, hi = np.asarray(params.u_min, float), np.asarray(params.u_max, float)
        if lo.shape[-1:] == (self._nu,) and np.any(lo > hi):
            i = int(np.flatnonzero(np.atleast_2d(lo > hi).any(axis=0))[0])
            raise InputError(f"limit of {self.plant.input_names[i]}: min {lo.flat[i]:g} > max "
                             f"{hi.flat[i]:g}", "controller.limits")

    def params_dict(self, params) -> dict:
        """Plain numbers of ``params`` for ``meta.json``: the plant's, the gains, the limits
        and the reference's fields — an array of more than :data:`PARAMS_ARRAY_MAX` numbers
        (a smooth curve's tables, a profile's nodes) as ``{"shape", "min", "max"}`` instead
        of its values, so that a long path does not make meta.json megabytes long."""
        def flat(m):
            out = {}
            for k, v in vars(m).items():
                if isinstance(v, eqx.Module):
                    out[k] = flat(v)
                    continue
                a = np.asarray(v)
                if a.size > PARAMS_ARRAY_MAX and a.dtype.kind in "fiub":
                    af = a.astype(float)
                    out[k] = {"shape": list(a.shape), "min": float(np.nanmin(af)),
                              "max": float(np.nanmax(af))}
                else:
                    out[k] = a.item() if a.ndim == 0 else a.tolist()
            return out

        return {"plant": self.plant.params_dict(params.plant),
                "controller": flat(params.controller), "reference": flat(params.reference),
                "u_min": np.asarray(params.u_min).tolist(),
                "u_max": np.asarray(params.u_max).tolist(),
                "rate_max": np.asarray(params.rate_max).tolist(),
                "controller_type": self.controller.name,
                "rate_hz": None if self.period is None else 1.0 / self.period}

    # -- the loop -------------------------------------------------------------------------
    def _split(self, xa, u):
        import jax.numpy as jnp

        n, nz, nu = self._n, self._nz, self._nu
        x, z = xa[:n], xa[n:n + nz]
        x_meas = x
        if self.noise_states:
            idx = jnp.asarray([self.plant.state_names.index(s) for s in self.noise_states])
            x_meas = x.at[idx].add(u[nu:])
        return x, z, x_meas, u[:nu]

    def _command(self, t, x_meas, z, u_ext, p, ref):
        return self.controller.command(self.plant, t=t, x=x_meas, z=z, ref=ref,
                                       gains=p.controller, plant_params=p.plant) + u_ext

    def _applied(self, t, xa, u, p):
        x, z, x_meas, u_ext = self._split(xa, u)
        ref = p.reference(t)
        if self.sampled:
            off = self._n + self._nz
            held, cmd = xa[off:off + self._nu], xa[off + self._nu:off + 2 * self._nu]
            return x, z, x_meas, ref, cmd, held
        cmd = self._command(t, x_meas, z, u_ext, p, ref)
        return x, z, x_meas, ref, cmd, self.controller.limit(self.plant, cmd, p.u_min, p.u_max)

    def rhs(self, t, xa, u, p):
        """``(ẋ, ż, 0…)`` (n_x,): the plant at the applied inputs, the controller's states,
        and zero for a sampled loop's held states (module docstring)."""
        return self._rates(self.plant.rhs, t, xa, u, p)

    def batch_rhs(self, t, xa, u, p):
        """:meth:`rhs` with the plant's :meth:`~wmrsim.models.base.Model.batch_rhs`."""
        return self._rates(self.plant.batch_rhs, t, xa, u, p)

    def _rates(self, plant_rhs, t, xa, u, p):
        import jax.numpy as jnp

        x, z, x_meas, ref, _cmd, ua = self._applied(t, xa, u, p)
        parts = [plant_rhs(t, x, ua, p.plant)]
        if self._nz:
            parts.append(self.controller.state_rate(self.plant, t=t, x=x_meas, z=z, ref=ref,
                                                    gains=p.controller, plant_params=p.plant))
        if self.sampled:
            parts.append(jnp.zeros((2 * self._nu + 1,), xa.dtype))
        return jnp.concatenate(parts)

    def derived(self, t, xa, u, p):
        """The derived columns (:attr:`derived_names`, module docstring), (n_d,)."""
        import jax.numpy as jnp

        x, z, _xm, ref, cmd, ua = self._applied(t, xa, u, p)
        px, py, pth = self.controller.tracked_pose(self.plant, x, p.plant)
        if self.controller.path_following:   # errors at the nearest point, e_along the lag
            # the controller's own in-order nearest point (its progress window), of the true
            # state: the same point the controller steers onto
            s_near = self.controller.nearest(self.plant, x=x, z=z, ref=ref,
                                             gains=p.controller, plant_params=p.plant)
            _ea, ec, eh = track_errors(px, py, pth, p.reference.at_s(s_near, ref.ds))
            ea = s_near - ref.s
        else:
            ea, ec, eh = track_errors(px, py, pth, ref)
        tan = ref.theta if ref.tangent is None else ref.tangent
        ds = ref.v if ref.ds is None else ref.ds
        row = jnp.stack([ref.x, ref.y, ref.theta, ref.v, ea, ec, eh, ref.s + 0.0 * ds, ds,
                         tan + 0.0 * ds]).astype(xa.dtype)
        return jnp.concatenate([self.plant.derived(t, x, ua, p.plant), row, cmd, ua])

    def events(self, t, xa, u, p):
        """The plant's events at the applied inputs."""
        x, _z, _xm, _ref, _cmd, ua = self._applied(t, xa, u, p)
        return self.plant.events(t, x, ua, p.plant)

    # -- sampling -------------------------------------------------------------------------
    def next_reset(self, t, t0):
        """The next sample instant ``t0 + k T`` after ``t`` (the engine steps onto it and
        applies :meth:`reset`; it applies it to the initial state at ``t0`` too)."""
        import jax.numpy as jnp

        k = jnp.floor((t - t0) / self.period + 1e-7)
        return t0 + (k + 1) * self.period

    def reset(self, t, xa, u, p):
        """The state after a sample at ``t``: held input ← limited command (module
        docstring), ``samples`` + 1."""
        import jax.numpy as jnp

        if not self.sampled:
            return xa
        x, z, x_meas, u_ext = self._split(xa, u)
        off = self._n + self._nz
        held = xa[off:off + self._nu]
        cmd = self._command(t, x_meas, z, u_ext, p, p.reference(t))
        sat = self.controller.limit(self.plant, cmd, p.u_min, p.u_max)
        new = self.controller.rate_step(self.plant, held, sat, p.rate_max * self.period)
        k = off + 2 * self._nu            # the sample counter; a subclass's states follow it
        return jnp.concatenate([xa[:off], new, cmd, xa[k:k + 1] + 1.0, xa[k + 1:]])

    # -- results --------------------------------------------------------------------------
    def output_trajectory(self, traj):
        """The trajectory as a run writes it: the plant's inputs as applied
        (:func:`output_trajectory`)."""
        return output_trajectory(traj)

    def plant_trajectory(self, traj, reference: bool = False):
        """The plant's view of a closed-loop :class:`~wmrsim.sim.trajectory.Trajectory`: its
        own states and derived columns, and as inputs the applied ones, for the plant's
        report and figures (a raw or an :func:`output_trajectory`). ``reference``: keep the
        reference pose columns ``ref_x``, ``ref_y``, ``ref_theta`` too (after the plant's
        derived columns), for figures that draw it."""
        return _plant_trajectory(self, traj, reference)

    @with_float64
    def report(self, traj, params, **checks) -> dict:
        """``{"control": control_metrics(traj, self, params, **checks)}`` plus the plant's
        own report (of :meth:`plant_trajectory`). ``checks``: the tolerances of
        :func:`control_metrics`."""
        out = {}
        rep = self.plant.report(self.plant_trajectory(traj), params.plant) \
            if _plant_can_report(self.plant) else {}
        out.update(rep or {})
        out["control"] = control_metrics(traj, self, params, **checks)
        return out


# -- what a closed loop's run writes and reports -------------------------------------------

#: Distance [m] from the tracked pose to the goal within which a finite reference's goal
#: counts as reached (:func:`control_metrics`; ``[options] goal_tolerance``).
GOAL_TOLERANCE = 0.05
#: |heading error| [rad] at the goal within which it counts as reached
#: (``[options] goal_heading_tolerance``).
GOAL_HEADING_TOLERANCE = 0.1
#: Share of the samples (with the reference moving) above which travelling against the
#: reference, or a heading error beyond 3π/4, flags the run.
WRONG_WAY_SHARE = 0.1
#: Share of the samples above which an input at its limit flags the run.
SATURATED_SHARE = 0.5
#: A sample travels "against" the reference when the tracked point's speed along the
#: reference's direction of travel is below −WRONG_WAY_SPEED · |ṡ|.
WRONG_WAY_SPEED = 0.25
#: The reference counts as moving for the direction check when |ṡ| exceeds MOVING_SPEED
#: [m/s] and MOVING_SHARE of its largest |ṡ| (a logged robot standing still creeps by
#: round-off: at 1e-8 m/s the sign of the robot's own standstill jitter flagged the run).
MOVING_SPEED = 1e-6
MOVING_SHARE = 1e-3
#: ``[options]`` keys a closed-loop scenario takes besides its plant's (:func:`report_options`).
REPORT_OPTIONS = ("strict", "goal_tolerance", "goal_heading_tolerance")


def report_options(options, where: str = "options") -> dict:
    """The closed loop's keys of a scenario's ``[options]`` table, checked: ``strict`` (bool,
    default false: a flagged run (:func:`control_metrics`) becomes ``"failed"``),
    ``goal_tolerance`` [m] (> 0, default :data:`GOAL_TOLERANCE`), ``goal_heading_tolerance``
    [rad] (> 0, default :data:`GOAL_HEADING_TOLERANCE`). Returns ``{"strict",
    "goal_tolerance", "heading_tolerance"}``; other keys are left to the plant's reader.
    Raises :class:`InputError` naming the key for a wrong value."""
    from ..expr import parse_quantity

    options = options or {}
    strict = options.get("strict", False)
    if not isinstance(strict, bool):
        raise InputError(f"strict = {strict!r}; expected true or false", f"{where}.strict")
    out = {"strict": strict}
    for key, name, default in (("goal_tolerance", "goal_tolerance", GOAL_TOLERANCE),
                               ("goal_heading_tolerance", "heading_tolerance",
                                GOAL_HEADING_TOLERANCE)):
        v = options.get(key, default)
        val = parse_quantity(v, f"{where}.{key}", positive=True).value
        if not math.isfinite(val):
            raise InputError(f"{key} = {v!r}; expected a finite number > 0", f"{where}.{key}")
        out[name] = float(val)
    return out


def applied_columns(input_names, input_units, derived_names, derived_units):
    """How a closed loop's columns become the columns a run writes, from the names alone:
    ``None`` when no input ``<n>`` has an ``<n>_applied`` derived column (not a closed
    loop's raw trajectory), else ``((names, units, sources) of the inputs, (names, units,
    sources) of the derived)``, a source being ``("u" | "d", column index)``.

    Inputs: each plant input ``<n>`` (those with ``<n>_applied``) from ``<n>_applied`` — what
    the plant was driven with. Derived: the loop's derived columns but the ``_applied`` ones
    (``<n>_cmd``, the command before the limits, stays), then ``<n>_ff`` (the loop's own input
    ``<n>``: the feedforward added to the command) and the measurement-noise inputs
    ``noise_<state>`` under their names."""
    plant = [n for n in input_names if f"{n}_applied" in derived_names]
    if not plant:
        return None
    iu, du = dict(zip(input_names, input_units)), dict(zip(derived_names, derived_units))
    applied = {f"{n}_applied" for n in plant}
    ins = ([n for n in plant], [iu[n] for n in plant],
           [("d", derived_names.index(f"{n}_applied")) for n in plant])
    keep = [c for c in derived_names if c not in applied]
    rest = [n for n in input_names if n not in plant]
    der = (keep + [f"{n}_ff" for n in plant] + rest,
           [du[c] for c in keep] + [iu[n] for n in plant] + [iu[n] for n in rest],
           [("d", derived_names.index(c)) for c in keep]
           + [("u", input_names.index(n)) for n in plant + rest])
    return ins, der


def take_columns(sources, u, derived) -> np.ndarray:
    """The columns ``sources`` (:func:`applied_columns`) of ``u`` and ``derived`` (…, n_u)
    and (…, n_d), stacked along the last axis: (…, len(sources))."""
    u, d = np.asarray(u), np.asarray(derived)
    lead = d.shape[:-1]
    if not sources:
        return np.zeros(lead + (0,), dtype=d.dtype)
    return np.stack([(u if g == "u" else d)[..., j] for g, j in sources], axis=-1)


def output_trajectory(traj):
    """A closed loop's :class:`~wmrsim.sim.trajectory.Trajectory` as a run writes it
    (``trajectory.csv``, figures, viewer, exports): the plant's inputs hold the inputs AS
    APPLIED (after limits, rate limits and hold), the feedforward and the raw command are the
    derived columns ``<input>_ff`` and ``<input>_cmd``, measurement noise ``noise_<state>``
    (:func:`applied_columns`). States and the other derived columns are unchanged. A
    trajectory that is not a closed loop's raw one (no ``<input>_applied`` columns: an open
    loop's, or one already converted) is returned as it is, so this is idempotent."""
    import dataclasses

    plan = applied_columns(traj.input_names, traj.input_units, traj.derived_names,
                           traj.derived_units)
    if plan is None:
        return traj
    (i_n, i_u, i_s), (d_n, d_u, d_s) = plan
    return dataclasses.replace(
        traj, u=take_columns(i_s, traj.u, traj.derived),
        derived=take_columns(d_s, traj.u, traj.derived), input_names=tuple(i_n),
        input_units=tuple(i_u), derived_names=tuple(d_n), derived_units=tuple(d_u))


def _plant_trajectory(loop: ClosedLoop, traj, reference: bool = False):
    import dataclasses

    traj = output_trajectory(traj)
    n, nu = loop._n, loop._nu
    nd = len(loop.plant.derived_names)
    ins = tuple(loop.plant.input_names)
    extra = [c for c in REF_COLUMNS[:3] if c in traj.derived_names] if reference else []
    applied = np.column_stack([traj[k] for k in ins]) if traj.t.size else np.zeros((0, nu))
    events = tuple({**e, "state": {k: v for k, v in e["state"].items()
                                   if k in loop.plant.state_names}} for e in traj.events)
    cols = list(range(nd)) + [traj.derived_names.index(c) for c in extra]
    du = dict(zip(traj.derived_names, traj.derived_units))
    return dataclasses.replace(
        traj, x=np.asarray(traj.x)[:, :n], u=applied.reshape(-1, nu),
        derived=np.asarray(traj.derived)[:, cols].reshape(len(traj.t), len(cols)),
        state_names=tuple(loop.plant.state_names), state_units=tuple(loop.plant.state_units),
        input_names=ins, input_units=tuple(loop.plant.input_units),
        derived_names=tuple(loop.plant.derived_names) + tuple(extra),
        derived_units=tuple(loop.plant.derived_units) + tuple(du[c] for c in extra),
        events=events)


def _plant_can_report(plant) -> bool:
    return type(plant).report is not Model.report


def _wrap(a):
    return np.pi - np.mod(np.pi - np.asarray(a, float), 2 * np.pi)


def _ref_arrays(ref, t, traj=None) -> dict:
    """The reference at the sample times (host arrays (n,)): ``x, y, theta, s, ds``
    (ṡ: the ``ds`` field where the reference has one, else its speed) and ``tangent`` — read
    from ``traj``'s own reference columns (computed in the simulation's program) where it has
    them, else evaluated (one compiled call)."""
    import jax
    import jax.numpy as jnp

    cols = ("ref_x", "ref_y", "ref_theta", "ref_s", "ref_ds", "ref_tangent")
    if traj is not None and all(c in traj.names for c in cols):
        return dict(zip(("x", "y", "theta", "s", "ds", "tangent"),
                        (np.asarray(traj[c], float) for c in cols)))

    def one(ti):
        r = ref(ti)
        ds = getattr(r, "ds", None)
        tan = r.tangent if r.tangent is not None else r.theta
        return tuple(jnp.asarray(v, float) * jnp.ones(()) for v in
                     (r.x, r.y, r.theta, r.s, r.v if ds is None else ds, tan))

    vals = jax.jit(jax.vmap(one))(jnp.asarray(t, float))   # one compile, not op by op
    return dict(zip(("x", "y", "theta", "s", "ds", "tangent"), (np.asarray(v) for v in vals)))


def _goal(ref, rs: dict):
    """``(x, y, θ, s)`` of the end a finite reference travels to (``ref.goal()`` where the
    reference has it; else the curve's end at ``s = L`` when the time law's ``s`` grows over
    the run, ``s = 0`` when it shrinks), None for an unbounded curve."""
    g = getattr(ref, "goal", None)
    if callable(g):
        out = g()
        return None if out is None else tuple(float(v) for v in out)
    L = float(ref.curve.length())
    if not math.isfinite(L):
        return None
    s, ds = rs["s"], rs["ds"]
    direction = np.sign(s[-1] - s[0]) if s.size else 0.0
    if direction == 0 and ds.size:
        direction = np.sign(ds[0])
    s_goal = 0.0 if direction < 0 else L
    r = ref.at_s(s_goal)
    return float(r.x), float(r.y), float(r.theta), s_goal


def _device(tree):
    """``tree`` with its numpy leaves as JAX arrays (host numbers index traced ones)."""
    import jax
    import jax.numpy as jnp

    return jax.tree_util.tree_map(lambda a: jnp.asarray(a) if isinstance(a, np.ndarray)
                                  else a, tree)


def _tracked(loop: ClosedLoop, x, pp) -> np.ndarray:
    """(n, 3) the tracked pose (:meth:`~wmrsim.control.base.Controller.tracked_pose`) at
    every sample of the plant states ``x`` (n, n_x): the plant's pose columns where the
    controller tracks those (the default), else one compiled evaluation."""
    import jax
    import jax.numpy as jnp

    if type(loop.controller).tracked_pose is Controller.tracked_pose:
        names = loop.plant.state_names
        return np.column_stack([np.asarray(x, float)[:, names.index(n)]
                                for n in loop.plant.pose_names])

    f = jax.jit(jax.vmap(lambda xi: jnp.stack(
        [jnp.asarray(v, float) for v in loop.controller.tracked_pose(loop.plant, xi, pp)])))
    return np.asarray(f(jnp.asarray(x, float))).reshape(-1, 3)


@with_float64
def control_metrics(traj, loop: ClosedLoop, params, *, goal_tolerance: float = GOAL_TOLERANCE,
                    heading_tolerance: float = GOAL_HEADING_TOLERANCE) -> dict:
    """Tracking metrics and checks of a closed-loop trajectory (host side, from its samples;
    a raw trajectory or an :func:`output_trajectory`).

    Metrics: RMS and max |cross-track| [m] and |heading| error [rad], final errors, control
    effort ``∫ |u|² dt`` per input (trapezoid on the samples, applied inputs), and per input
    the share of samples where the limits bind (|command − applied| > 1e-12 (1 + |command|)).

    Goal (``goal``): for a finite reference the end it travels to (``(x, y, θ, s)``,
    :func:`_goal`), ``distance`` [m] and ``heading_error`` [rad] of the tracked pose at the
    last sample from it, ``reached`` (distance ≤ ``goal_tolerance`` and |heading error| ≤
    ``heading_tolerance``), ``reference_at_goal`` (the time law's own ``s`` at the goal by
    the last sample) and the tolerances; None for an unbounded reference. ``final_lag``:
    the tracked position minus the reference point at the last sample, in the reference's
    frame (``along``, ``cross``, ``distance`` [m]) — the along-track lag.

    Direction of travel: ``against_share``, the share of the samples with the reference
    moving (|ṡ| above :data:`MOVING_SPEED` and :data:`MOVING_SHARE` of its largest) where the
    tracked point's velocity (finite differences of its position) along ``sign(ṡ) τ`` is
    below −:data:`WRONG_WAY_SPEED` |ṡ| (``τ``: the curve's
    tangent at the reference point for a trajectory tracker, at the nearest point for a path
    follower); ``reversed_heading_share``, the share of those samples with |e_heading| >
    3π/4.

    ``flags`` (list of ``{"check", "message"}``) and ``verdict`` (``"ok"`` / ``"flagged"``):
    flagged when ``against_share`` or ``reversed_heading_share`` > :data:`WRONG_WAY_SHARE`,
    when the reference is at its goal by the end and the goal is not reached, or when an
    input is at its limit in more than :data:`SATURATED_SHARE` of the samples."""
    traj = output_trajectory(traj)
    t = np.asarray(traj.t, float)
    if t.size == 0:
        return {}
    ec, eh = np.asarray(traj["e_cross"]), np.asarray(traj["e_heading"])

    def rms(a):
        return float(np.sqrt(np.mean(a * a)))

    out = {"controller": loop.controller.name,
           "rate_hz": None if loop.period is None else 1.0 / loop.period,
           "rms_cross_track": rms(ec), "max_cross_track": float(np.abs(ec).max()),
           "final_cross_track": float(ec[-1]),
           "rms_heading": rms(eh), "max_heading": float(np.abs(eh).max()),
           "final_heading": float(eh[-1]),
           "final_along_track": float(np.asarray(traj["e_along"])[-1]),
           "effort": {}, "saturated_share": {}}
    for n in loop.plant.input_names:
        a, c = np.asarray(traj[n]), np.asarray(traj[f"{n}_cmd"])
        out["effort"][n] = float(np.trapezoid(a * a, t)) if t.size > 1 else 0.0
        sat = np.abs(c - a) > 1e-12 * (1.0 + np.abs(c))
        out["saturated_share"][n] = float(np.mean(sat))
    worst = max(out["saturated_share"].items(), key=lambda kv: kv[1])
    if worst[1] > 0:
        out["note"] = (f"{worst[0]} at its limit in {100 * worst[1]:.0f} % of the samples")

    ref, pp = _device(params.reference), _device(params.plant)
    pose = _tracked(loop, np.asarray(traj.x)[:, :loop._n], pp)
    rs = _ref_arrays(ref, t, traj)
    flags = []
    # the goal, or the lag behind the reference point at the end
    dx, dy = pose[-1, 0] - rs["x"][-1], pose[-1, 1] - rs["y"][-1]
    c, s = math.cos(rs["theta"][-1]), math.sin(rs["theta"][-1])
    out["final_lag"] = {"along": float(c * dx + s * dy), "cross": float(-s * dx + c * dy),
                        "distance": float(math.hypot(dx, dy))}
    goal = _goal(ref, rs)
    if goal is None:
        out["goal"] = None
    else:
        gx, gy, gth, sg = goal
        L = float(ref.curve.length())
        dist = float(math.hypot(pose[-1, 0] - gx, pose[-1, 1] - gy))
        herr = float(_wrap(pose[-1, 2] - gth))
        at_goal = bool(abs(rs["s"][-1] - sg) <= 1e-6 * (1.0 + L)
                       or (sg > 0 and rs["s"][-1] >= sg) or (sg == 0 and rs["s"][-1] <= 0))
        reached = bool(dist <= goal_tolerance and abs(herr) <= heading_tolerance)
        out["goal"] = {"x": gx, "y": gy, "theta": gth, "s": sg, "distance": dist,
                       "heading_error": herr, "reached": reached,
                       "reference_at_goal": at_goal,
                       "reference_to_go": float(abs(sg - rs["s"][-1])),
                       "tolerance": goal_tolerance, "heading_tolerance": heading_tolerance}
        if at_goal and not reached:
            what = (f"ends {dist:.3g} m from the goal (tolerance {goal_tolerance:g} m)"
                    if dist > goal_tolerance else
                    f"ends at the goal {abs(herr):.3g} rad off its heading (tolerance "
                    f"{heading_tolerance:g} rad)")
            flags.append({"check": "goal", "message": what})
    # the direction of travel along the reference
    ads = np.abs(rs["ds"])
    moving = ads > max(MOVING_SPEED, MOVING_SHARE * float(ads.max(initial=0.0)))
    if t.size > 1 and np.any(moving):
        vel = np.gradient(pose[:, :2], t, axis=0)
        tau = rs["tangent"]
        if loop.controller.path_following:
            # the tangent at the loop's own in-order nearest point, from the heading error
            # there: e_heading = wrap(θ − θ_p), θ_p = τ + (1 − gear) π/2
            tau = pose[:, 2] - eh - (1.0 - float(np.mean(ref.gear))) * np.pi / 2
        sg_ = np.sign(rs["ds"])
        along = sg_ * (vel[:, 0] * np.cos(tau) + vel[:, 1] * np.sin(tau))
        against = along < -WRONG_WAY_SPEED * np.abs(rs["ds"])
        share = float(np.mean(against[moving]))
        rev = float(np.mean(np.abs(eh[moving]) > 0.75 * np.pi))
    else:
        share = rev = 0.0
    out["against_share"], out["reversed_heading_share"] = share, rev
    if share > WRONG_WAY_SHARE:
        flags.append({"check": "direction", "message": (
            f"travels against its reference's direction in {100 * share:.0f} % of the "
            "samples")})
    if rev > WRONG_WAY_SHARE:
        flags.append({"check": "heading", "message": (
            f"heading error beyond 3π/4 in {100 * rev:.0f} % of the samples")})
    for n, sh in out["saturated_share"].items():
        if sh > SATURATED_SHARE:
            flags.append({"check": "saturation", "message": (
                f"{n} at its limit in {100 * sh:.0f} % of the samples")})
    out["flags"] = flags
    out["verdict"] = "flagged" if flags else "ok"
    return out


def summary_words(m: dict) -> str:
    """The summary line's words for :func:`control_metrics` ``m``: the cross-track and
    heading figures, a limit note, the goal (distance, reached or not, or how far the
    reference itself still is from it) or the final lag behind the reference point, and
    ``FLAGGED: …`` with every flag."""
    words = (f"{m['controller']}: cross-track RMS {m['rms_cross_track']:.3g} m, max "
             f"{m['max_cross_track']:.3g} m, final {abs(m['final_cross_track']):.3g} m; heading "
             f"RMS {m['rms_heading']:.3g} rad")
    if m.get("note"):
        words += f"; {m['note']}"
    g = m.get("goal")
    if g:
        if g["reached"]:
            words += f"; goal reached ({g['distance']:.3g} m from it)"
        elif g["reference_at_goal"]:
            words += (f"; goal NOT reached: {g['distance']:.3g} m from it, heading "
                      f"{abs(g['heading_error']):.3g} rad off")
        else:
            words += (f"; goal not reached within the run: {g['distance']:.3g} m from it, "
                      f"the reference itself {g['reference_to_go']:.3g} m short of it")
    lag = m.get("final_lag")
    if lag and (not g or not g["reference_at_goal"]):
        words += f"; final along-track lag {lag['along']:.3g} m"
    if m.get("flags"):
        words += "; FLAGGED: " + "; ".join(f["message"] for f in m["flags"])
    return words
