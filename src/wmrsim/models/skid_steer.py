"""Skid-steer dynamics with wheel–ground friction (Kozłowski & Pazderski 2004; docs/physics.md §3).

Four wheels at body positions ``(x_i, y_i)``, numbered counter-clockwise from the front left:
1 = front left ``(a, c)``, 2 = rear left ``(−b, c)``, 3 = rear right ``(−b, −c)``,
4 = front right ``(a, −c)``. Body velocities ``η = (v_x, ω)``; the lateral velocity is fixed
by the instantaneous-centre-of-rotation constraint ``v_y = −x_ICR ω``. Contact velocities:
longitudinal ``v_ix = v_x − y_i ω`` (side speeds ``v_L = v_x − c ω``, ``v_R = v_x + c ω``),
lateral ``v_iy = v_y + x_i ω``.

**skid_steer** (wheels roll without slip; torque per side acts through ``B̄ = (1/r)[[1, 1],
[−c, c]]``; friction laws act on the contact velocities)::

    ẋ = cos θ v_x + x_ICR sin θ ω,   ẏ = sin θ v_x − x_ICR cos θ ω,   θ̇ = ω
    m v̇_x + m x_ICR ω² + F_rx = (τ_L + τ_R) / r
    (I + m x_ICR²) ω̇ − m x_ICR ω v_x − x_ICR F_ry + M_r = c (τ_R − τ_L) / r
    F_rx = Σ F_si(v_ix),  F_ry = Σ F_li(v_iy),  M_r = Σ (x_i F_li − y_i F_si)

``F_si`` is the longitudinal law (``options.friction``), ``F_li`` the optional lateral one
(``options.lateral``); both are *resistive* (they have the sign of the contact velocity at
steady state), so friction opposes motion — Guide 1's MATLAB code fed LuGre the negated
velocity and its robot was pushed by friction (docs/physics.md §3; a test guards against it).

**skid_steer_slip** (wheel-slip variant, for the normalised tire LuGre law): four wheel-spin
states ``φ̇_i`` [rad/s] with inertia ``J_w`` and bearing/rolling damping ``b_w``; each side's
torque is split equally between its two wheels; the longitudinal law acts on the slip
velocity ``s_i = v_ix − r φ̇_i`` (contact point relative to the ground)::

    J_w φ̈_i = τ_i + r F_si(s_i) − b_w φ̇_i
    m v̇_x + m x_ICR ω² + F_rx = 0,   (I + m x_ICR²) ω̇ − m x_ICR ω v_x − x_ICR F_ry + M_r = 0

(a forward traction is ``F_si < 0``). Without slip, at steady state ``b_w φ̇ = τ_i``: the
default ``b_w = σ2 r² = 0.2 N m s`` gives the same top speed as Guide 1's set.

Normal loads are static: ``N_front = m g b / (2(a+b))``, ``N_rear = m g a / (2(a+b))`` per
wheel; normalised laws are multiplied by them.

State: ``x, y, theta, vx, omega`` (Guide 1's eq. 15), then ``phi_dot_1..4`` (slip variant),
the longitudinal law's states per wheel (``z_1 … z_4`` for LuGre), the lateral law's
(``z_lat_1 …``), and ``work`` [J] with ``options.work = true`` (``ẇ = P_in − P_diss``, for an
energy check to solver tolerance). Inputs: ``tau_left``, ``tau_right`` [N m], total torque
per side. Derived: ``vy``, ``v_L``, ``v_R``, (``slip_1..4``), ``F_x_1..4`` (longitudinal
friction force *on the robot*, ``−F_si``), (``F_y_1..4``), ``power_in``, ``power_dissipated``,
``kinetic_energy``, ``friction_energy`` (stored in the friction states, e.g. ``½ σ0 z²``) and
``energy_residual`` [W] = ``d/dt(kinetic + friction energy) − (power_in − power_dissipated)``
evaluated from the right-hand side (zero to round-off — reported as 0 below 1e-11 of the powers
involved — so a non-zero value means an inconsistent implementation)::

    d/dt[½ m v_x² + ½ (I + m x_ICR²) ω² (+ ½ J_w Σ φ̇_i²) + S(z)] = P_in − P_diss
    P_in = (τ_L v_L + τ_R v_R) / r   (slip: Σ τ_i φ̇_i)
    P_diss = Σ F_si v_ix + Σ F_li v_iy − Ṡ   (slip: Σ F_si s_i + … + b_w Σ φ̇_i²)

Exact results (tests): viscous friction with equal torques gives
``v_x(t) = τ/(2 μ r)(1 − e^{−4 μ t/m})``; at ``x_ICR = 0`` the steady side speeds solve
``2 F_ss(v_side) = τ_side / r`` (:func:`steady_side_speeds`); opposite torques at
``x_ICR = 0`` spin the robot in place.

Example::

    >>> from wmrsim import simulate
    >>> tr = simulate(SkidSteer(), {}, {"tau_left": 10.0, "tau_right": 10.0}, (0.0, 5.0))
    >>> round(float(tr["vx"][-1]), 3)          # 2 F_ss(v) = τ/r: g(v) + 20 v = 50 N
    2.482
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np

from ..errors import InputError
from ..friction.base import FrictionLaw, FrictionParams, FrictionWarning
from ..friction.lugre import LuGre, LuGreParams
from ..friction.tire_lugre import TireLuGre, TireLuGreParams
from ._four import Four
from .base import Model
from .skid_steer_analysis import (
    WHEEL_LABELS,
    energy_balance,
    friction_report,
    settled_state,
    steady_report,
    steady_side_speeds,
)

__all__ = ["SkidSteer", "SkidSteerSlip", "AbstractSkidSteer", "SkidSteerParams",
           "SkidSteerSlipParams"]

_BODY = ("m", "I", "r", "c", "a", "b", "x_icr", "g")
_BODY_UNITS = {"m": "kg", "I": "kg m^2", "r": "m", "c": "m", "a": "m", "b": "m", "x_icr": "m",
               "g": "m/s^2"}


class SkidSteerParams(eqx.Module):
    """Parameters of :class:`SkidSteer` (defaults: Guide 1's Table IV and Table V).

    ``m`` mass [kg] > 0 (50), ``I`` yaw inertia about the centre of mass [kg m²] > 0 (2),
    ``r`` wheel radius [m] > 0 (0.1), ``c`` half track [m] > 0 (0.215), ``a``/``b`` front/rear
    axle distance from the centre of mass [m] ≥ 0, a + b > 0 (0.131 each: not in Guide 1; half
    the Jackal's wheelbase — with longitudinal friction only they enter nowhere but the normal
    loads), ``x_icr`` ICR offset [m] (0), ``g`` [m/s²] (9.81), ``friction``: the longitudinal
    law's parameters (LuGre, Table V in force units), ``lateral``: the lateral law's (or None).
    """

    m: float = 50.0
    I: float = 2.0  # noqa: E741 - the report's symbol
    r: float = 0.1
    c: float = 0.215
    a: float = 0.131
    b: float = 0.131
    x_icr: float = 0.0
    g: float = 9.81
    friction: FrictionParams = eqx.field(default_factory=LuGreParams)
    lateral: FrictionParams | None = None
    #: units of the scalar parameters (as the friction laws' parameter classes declare theirs)
    units: ClassVar[dict[str, str]] = _BODY_UNITS


class SkidSteerSlipParams(eqx.Module):
    """Parameters of :class:`SkidSteerSlip`: those of :class:`SkidSteerParams` plus ``J_w``
    wheel spin inertia [kg m²] > 0 (0.01) and ``b_w`` bearing/rolling damping per wheel
    [N m s] ≥ 0 (0.2 = σ2 r²); ``friction`` defaults to the tire LuGre set."""

    m: float = 50.0
    I: float = 2.0  # noqa: E741
    r: float = 0.1
    c: float = 0.215
    a: float = 0.131
    b: float = 0.131
    x_icr: float = 0.0
    g: float = 9.81
    J_w: float = 0.01
    b_w: float = 0.2
    friction: FrictionParams = eqx.field(default_factory=TireLuGreParams)
    lateral: FrictionParams | None = None
    units: ClassVar[dict[str, str]] = {**_BODY_UNITS, "J_w": "kg m^2", "b_w": "N m s"}


@dataclass(frozen=True)
class AbstractSkidSteer(Model):
    """The skid-steer equations (module docstring), shared by :class:`SkidSteer` (no slip) and
    :class:`SkidSteerSlip` (wheel slip, wheel-spin states), which set :attr:`slip` and their
    parameter class.

    ``friction``: the longitudinal law, ``lateral``: the lateral law or ``None``, ``work``:
    append the ``work`` state for the energy check. These are structure: models with other
    laws compile separately; parameter values never recompile.
    """

    friction: FrictionLaw = LuGre()
    lateral: FrictionLaw | None = None
    work: bool = False

    slip: ClassVar[bool] = False
    params_class: ClassVar[type] = SkidSteerParams
    #: the registry name of the default longitudinal law
    default_friction: ClassVar[str] = "lugre"

    def __post_init__(self):
        if type(self) is AbstractSkidSteer:
            raise TypeError("AbstractSkidSteer is abstract: use SkidSteer or SkidSteerSlip")
        if not isinstance(self.friction, FrictionLaw):
            raise InputError(f"friction = {self.friction!r}; expected a FrictionLaw",
                             "argument friction")
        if self.lateral is not None and not isinstance(self.lateral, FrictionLaw):
            raise InputError(f"lateral = {self.lateral!r}; expected a FrictionLaw or None",
                             "argument lateral")
        if self.friction.needs_wheel_spin and not self.slip:
            raise InputError(f"the {self.friction.name} law works on wheel slip and needs "
                             "wheel-spin states: use the skid_steer_slip model",
                             "options.friction")
        if self.lateral is not None and self.lateral.needs_wheel_spin:
            raise InputError(f"the {self.lateral.name} law needs wheel spin; it cannot be the "
                             "lateral law", "options.lateral")

    # -- structure --------------------------------------------------------------------------
    def structure_key(self):
        lat = None if self.lateral is None else (self.lateral.name,
                                                 tuple(self.lateral.flags().items()))
        return (self.name, self.friction.name, tuple(self.friction.flags().items()), lat,
                self.work)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return type(other) is type(self) and other.structure_key() == self.structure_key()

    @property
    def _n_spin(self) -> int:
        return 4 if self.slip else 0

    def _friction_state_names(self):
        lon = tuple(f"{s}_{i}" for s in self.friction.state_names for i in range(1, 5))
        lat = () if self.lateral is None else tuple(
            f"{s}_lat_{i}" for s in self.lateral.state_names for i in range(1, 5))
        return lon, lat

    @property
    def state_names(self):
        lon, lat = self._friction_state_names()
        spin = tuple(f"phi_dot_{i}" for i in range(1, 5)) if self.slip else ()
        return ("x", "y", "theta", "vx", "omega") + spin + lon + lat + (
            ("work",) if self.work else ())

    @property
    def state_units(self):
        lon = tuple(u for u in self.friction.state_units for _ in range(4))
        lat = () if self.lateral is None else tuple(u for u in self.lateral.state_units
                                                     for _ in range(4))
        return ("m", "m", "rad", "m/s", "rad/s") + ("rad/s",) * self._n_spin + lon + lat + (
            ("J",) if self.work else ())

    input_names = ("tau_left", "tau_right")
    input_units = ("N m", "N m")

    @property
    def derived_names(self):
        slip = tuple(f"slip_{i}" for i in range(1, 5)) if self.slip else ()
        fy = tuple(f"F_y_{i}" for i in range(1, 5)) if self.lateral is not None else ()
        return (("vy", "v_L", "v_R") + slip + tuple(f"F_x_{i}" for i in range(1, 5)) + fy
                + ("power_in", "power_dissipated", "kinetic_energy", "friction_energy",
                   "energy_residual"))

    @property
    def derived_units(self):
        n = len(self.derived_names)
        return ("m/s",) * (3 + self._n_spin) + ("N",) * (n - 8 - self._n_spin) + (
            "W", "W", "J", "J", "W")

    def default_params(self):
        kw = {"friction": self.friction.default_params()}
        if self.lateral is not None:
            kw["lateral"] = self.lateral.default_params()
        return self.params_class(**kw)

    # -- physics ----------------------------------------------------------------------------
    def _parts(self, x, u, p, scalar_wheels: bool = False):
        """Everything the right-hand side and the derived columns share (jnp).

        Per-wheel quantities are (4,) arrays, or with ``scalar_wheels`` four separate scalars
        (:class:`~wmrsim.models._four.Four`) — the same arithmetic either way. The stacked
        batch uses the scalars
        (:meth:`batch_rhs`): under ``vmap`` a (4,) intermediate becomes a (robots, 4) array
        whose short minor axis defeats vectorisation (XLA keeps that layout), while four scalars
        become four contiguous (robots,) vectors (rhs 81 → 29 ns per robot, docs/batch.md). A
        single robot keeps the arrays: fewer, larger operations (≈ 25 % faster solve).
        """
        import jax.numpy as jnp

        four = Four if scalar_wheels else (lambda v: jnp.stack(list(v)))
        X = four((p.a, -p.b, -p.b, p.a))
        Y = four((p.c, p.c, -p.c, -p.c))
        th, vx, w = x[2], x[3], x[4]
        vy = -p.x_icr * w
        vlon = vx - Y * w
        vlat = vy + X * w
        k = 5
        if self.slip:
            spin = four(x[5 + i] for i in range(4))
            k = 9
            vcon = vlon - p.r * spin
        else:
            spin = None
            vcon = vlon
        if self.friction.normalised or (self.lateral is not None and self.lateral.normalised):
            nf = p.m * p.g * p.b / (2 * (p.a + p.b))
            nr = p.m * p.g * p.a / (2 * (p.a + p.b))
            normal = four((nf, nr, nr, nf))
        else:
            normal = None

        def law_terms(law, pl, v, k):
            n = law.n_states
            scale = normal if law.normalised else 1.0
            if not scalar_wheels:
                z = x[k:k + 4 * n].reshape(n, 4).T                 # (4, n): state-major
                F = law.force(v, z, pl) * scale
                zdot = list(law.state_rate(v, z, pl).T.reshape(-1))
                S = law.storage(z, pl) * scale
                Sd = law.storage_rate(v, z, pl) * scale
                return F, zdot, S, Sd, k + 4 * n
            F, zd, S, Sd = [], [], [], []
            for i in range(4):
                zi = x[k + i:k + 4 * n:4][None]                    # (1, n)
                vi = v[i][None]
                si = scale[i] if law.normalised else 1.0
                F.append(law.force(vi, zi, pl)[0] * si)
                zd.append(law.state_rate(vi, zi, pl)[0])           # (n,)
                S.append(law.storage(zi, pl)[0] * si)
                Sd.append(law.storage_rate(vi, zi, pl)[0] * si)
            zdot = [zd[i][j] for j in range(n) for i in range(4)]
            return Four(F), zdot, Four(S), Four(Sd), k + 4 * n

        Fs, zsd, S1, Sd1, k = law_terms(self.friction, p.friction, vcon, k)
        if self.lateral is not None:
            Fl, zld, S2, Sd2, k = law_terms(self.lateral, p.lateral, vlat, k)
        else:
            Fl, zld, S2, Sd2 = None, [], None, None
        Frx = Fs.sum()
        Fry = Fl.sum() if Fl is not None else 0.0
        Mr = -(Y * Fs).sum() + ((X * Fl).sum() if Fl is not None else 0.0)
        tl, tr = u[0], u[1]
        Jz = p.I + p.m * p.x_icr**2
        p_fric = (Fs * vcon).sum() + ((Fl * vlat).sum() if Fl is not None else 0.0)
        if self.slip:
            tau_w = four((tl / 2, tl / 2, tr / 2, tr / 2))
            spin_dot = (tau_w + p.r * Fs - p.b_w * spin) / p.J_w
            drive_f = drive_m = 0.0
            p_in = (tau_w * spin).sum()
            p_fric = p_fric + p.b_w * (spin * spin).sum()
            ke_spin = 0.5 * p.J_w * (spin * spin).sum()
            spin_rows = list(spin_dot)
        else:
            spin_dot = None
            spin_rows = []
            drive_f = (tl + tr) / p.r
            drive_m = p.c * (tr - tl) / p.r
            p_in = (tl * (vx - p.c * w) + tr * (vx + p.c * w)) / p.r
            ke_spin = 0.0
        vx_dot = (drive_f - p.m * p.x_icr * w**2 - Frx) / p.m
        w_dot = (drive_m + p.m * p.x_icr * w * vx + p.x_icr * Fry - Mr) / Jz
        s, co = jnp.sin(th), jnp.cos(th)
        sdot = Sd1.sum() + (Sd2.sum() if Sd2 is not None else 0.0)
        p_diss = p_fric - sdot
        rows = [co * vx + p.x_icr * s * w, s * vx - p.x_icr * co * w, w, vx_dot, w_dot]
        rows += spin_rows + zsd + zld
        if self.work:
            rows.append(p_in - p_diss)
        xdot = jnp.stack([jnp.asarray(r_, dtype=x.dtype) for r_ in rows])
        ke = 0.5 * p.m * vx**2 + 0.5 * Jz * w**2 + ke_spin
        ke_dot = p.m * vx * vx_dot + Jz * w * w_dot + (
            p.J_w * (spin * spin_dot).sum() if self.slip else 0.0)
        # d/dt(E) − (P_in − P_diss) is zero to round-off; values below 1e-11 of the powers
        # involved are reported as 0 so the column does not show noise (or differ between a
        # compiled and an eager evaluation)
        res = ke_dot + sdot - (p_in - p_diss)
        size = jnp.abs(ke_dot) + jnp.abs(sdot) + jnp.abs(p_in) + jnp.abs(p_fric)
        res = jnp.where(jnp.abs(res) <= 1e-11 * size, 0.0, res)
        zeros = jnp.zeros(4, dtype=x.dtype)
        return {"xdot": xdot, "vy": vy, "vcon": jnp.stack(list(vcon)),
                "Fs": jnp.stack(list(Fs)),
                "Fl": jnp.stack(list(Fl)) if Fl is not None else zeros, "p_in": p_in,
                "p_diss": p_diss, "ke": ke,
                "S": S1.sum() + (S2.sum() if S2 is not None else 0.0),
                "residual": res, "vL": vx - p.c * w,
                "vR": vx + p.c * w}

    def rhs(self, t, x, u, p):
        """``ẋ`` (n_x,) of the module docstring's equations; ``x`` (n_x,), ``u`` = (τ_L, τ_R)
        [N m], ``p`` a :class:`SkidSteerParams` (or :class:`SkidSteerSlipParams`)."""
        return self._parts(x, u, p)["xdot"]

    def batch_rhs(self, t, x, u, p):
        """:meth:`rhs` with the wheels as four scalars, for ``vmap`` over a stacked batch
        (:meth:`_parts`); the same values."""
        return self._parts(x, u, p, scalar_wheels=True)["xdot"]

    def derived(self, t, x, u, p):
        """Derived columns (see :attr:`derived_names`), (n_d,)."""
        import jax.numpy as jnp

        d = self._parts(x, u, p)
        cols = [jnp.stack([d["vy"], d["vL"], d["vR"]])]
        if self.slip:
            cols.append(d["vcon"])
        cols.append(-d["Fs"])
        if self.lateral is not None:
            cols.append(-d["Fl"])
        cols.append(jnp.stack([d["p_in"], d["p_diss"], d["ke"], d["S"], d["residual"]]))
        return jnp.concatenate(cols)

    # -- parameters -------------------------------------------------------------------------
    @property
    def validates_batches(self) -> bool:
        """The checks below are elementwise; so are the friction laws' when they say so
        (:attr:`~wmrsim.friction.base.FrictionLaw.checks_batches`)."""
        return all(law.checks_batches for law in (self.friction, self.lateral)
                   if law is not None)

    def parameter_order(self) -> list[tuple[tuple[str, ...], tuple[str, ...]]]:
        """The ordering rules among the parameters, ``(lower, upper)`` paths: a LuGre-like
        law's Coulomb level below its static level (``friction.Fc ≤ friction.Fs``; the tyre
        law's ``mu_c ≤ mu_s``), as :meth:`validate_params` checks them. A fit with both free
        keeps the order by fitting the upper one as the lower one plus a positive amount
        (:mod:`wmrsim.fit.bounds`)."""
        out = []
        for key, law in (("friction", self.friction), ("lateral", self.lateral)):
            pc = getattr(law, "params_class", None)
            lo, hi = getattr(pc, "low", None), getattr(pc, "high", None)
            if isinstance(lo, str) and isinstance(hi, str):
                out.append(((key, lo), (key, hi)))
        return out

    def validate_params(self, p) -> None:
        """Host-side checks (InputError naming ``params.<key>``) and friction warnings."""
        if not isinstance(p, self.params_class):
            raise InputError(f"expected {self.params_class.__name__}, got "
                             f"{type(p).__name__}", "params")
        vals = {k: np.asarray(getattr(p, k), dtype=float) for k in _BODY + self._extra()}
        for k, v in vals.items():
            if not np.all(np.isfinite(v)):
                raise InputError(f"{k} = {v}; expected a finite number", f"params.{k}")
        what = {"m": "the mass", "I": "the yaw inertia", "r": "the wheel radius",
                "c": "the half track", "g": "gravity", "J_w": "the wheel inertia"}
        units = self.params_class.units
        for k, label in what.items():
            if k in vals and np.any(vals[k] <= 0):
                raise InputError(f"{k} = {_num(vals[k])} {units[k]}; {label} must be > 0",
                                 f"params.{k}")
        for k in ("a", "b") + (("b_w",) if self.slip else ()):
            if np.any(vals[k] < 0):
                raise InputError(f"{k} = {_num(vals[k])} {units[k]}; expected ≥ 0",
                                 f"params.{k}")
        if np.any(vals["a"] + vals["b"] <= 0):
            raise InputError("a = b = 0; the axles must be apart (a + b > 0)", "params.a")
        for key, law in (("friction", self.friction), ("lateral", self.lateral)):
            pl = getattr(p, key)
            if law is None:
                if pl is not None:
                    raise InputError("lateral parameters given but the model has no lateral "
                                     "law", "params.lateral")
                continue
            if not isinstance(pl, law.params_class):
                raise InputError(f"expected {law.params_class.__name__} for the {law.name} "
                                 f"law, got {type(pl).__name__}", f"params.{key}")
            bad = law.params_class.problems(pl.values())
            if bad:
                raise InputError(bad[0][1], f"params.{key}.{bad[0][0]}")
            for msg in law.caveats(pl):
                # stacklevel 1: one warning location, so Python shows each message once
                # however often the same parameters are validated (loading, simulating)
                warnings.warn(f"params.{key}: {msg}", FrictionWarning, stacklevel=1)

    def _extra(self) -> tuple[str, ...]:
        return ()

    def params_dict(self, params) -> dict:
        out = {k: float(np.asarray(getattr(params, k))) if np.ndim(getattr(params, k)) == 0
               else np.asarray(getattr(params, k)).tolist() for k in _BODY + self._extra()}
        for key, law in (("friction", self.friction), ("lateral", self.lateral)):
            if law is not None:
                vals = getattr(params, key).values()
                out[key] = {"law": law.name, **law.flags(),
                            **{k: (v.item() if v.ndim == 0 else v.tolist())
                               for k, v in vals.items()}}
        return out

    # -- reports and solver hints -----------------------------------------------------------
    def report(self, traj, params) -> dict:
        """``meta.json`` report: energy balance, friction checks, steady-state prediction
        (:mod:`wmrsim.models.skid_steer_analysis`)."""
        return {"wheels": {str(i + 1): WHEEL_LABELS[i] for i in range(4)},
                "energy_balance": energy_balance(traj),
                "friction": friction_report(self, traj, params),
                "steady_state": steady_report(self, traj, params)}

    def stiffness_probes(self, x0, inputs, t_span, params) -> list:
        """Representative ``(t, x)`` for a stiffness estimate (:mod:`wmrsim.sim.stiffness`):
        the initial state, and the settled states at the largest torques over ``t_span``
        (friction states at their steady values, side speeds from
        :func:`~wmrsim.models.skid_steer_analysis.steady_side_speeds`)."""
        import jax
        import jax.numpy as jnp

        t0, t1 = t_span
        ts = np.linspace(t0, t1, 33)
        us = np.asarray(jax.vmap(lambda t: jnp.stack([s(t) for s in inputs]))(jnp.asarray(ts)))
        probes = [(float(t0), np.asarray(x0, dtype=float))]
        k = int(np.argmax(np.abs(us).sum(axis=1)))
        try:
            vl, vr = steady_side_speeds(self, params, float(us[k, 0]), float(us[k, 1]),
                                        any_geometry=True)
        except InputError:
            return probes
        for f in (1.0, 0.5):
            probes.append((float(ts[k]), settled_state(self, params, f * vl, f * vr)))
        return probes


@dataclass(frozen=True)
class SkidSteer(AbstractSkidSteer):
    """Four-wheel skid-steer dynamics without wheel slip (see module docstring); default
    longitudinal law: LuGre in force units."""

    name: ClassVar[str] = "skid_steer"
    description: ClassVar[str] = ("4-wheel skid-steer dynamics with friction laws per wheel; "
                                  "inputs tau_left, tau_right [N m]")


@dataclass(frozen=True)
class SkidSteerSlip(AbstractSkidSteer):
    """Skid-steer dynamics with wheel slip and wheel-spin states (see module docstring);
    default longitudinal law: the normalised tire LuGre."""

    friction: FrictionLaw = TireLuGre()

    name: ClassVar[str] = "skid_steer_slip"
    description: ClassVar[str] = ("skid-steer dynamics with wheel slip and wheel-spin states "
                                  "(tire LuGre); inputs tau_left, tau_right [N m]")
    slip: ClassVar[bool] = True
    params_class: ClassVar[type] = SkidSteerSlipParams
    default_friction: ClassVar[str] = "tire_lugre"

    def _extra(self) -> tuple[str, ...]:
        return ("J_w", "b_w")


def _num(v) -> str:
    a = np.asarray(v)
    return f"{float(a):g}" if a.ndim == 0 else np.array2string(a, precision=4)
