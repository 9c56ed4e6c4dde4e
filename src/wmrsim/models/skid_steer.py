"""Skid-steer dynamics with wheel–ground friction (Kozłowski & Pazderski 2004; physics.md §3).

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
steady state), so friction opposes motion — the seed's MATLAB code fed LuGre the negated
velocity and its robot was pushed by friction (physics.md §3; a test guards against it).

**skid_steer_slip** (wheel-slip variant, for the normalised tire LuGre law): four wheel-spin
states ``φ̇_i`` [rad/s] with inertia ``J_w`` and bearing/rolling damping ``b_w``; each side's
torque is split equally between its two wheels; the longitudinal law acts on the slip
velocity ``s_i = v_ix − r φ̇_i`` (contact point relative to the ground)::

    J_w φ̈_i = τ_i + r F_si(s_i) − b_w φ̇_i
    m v̇_x + m x_ICR ω² + F_rx = 0,   (I + m x_ICR²) ω̇ − m x_ICR ω v_x − x_ICR F_ry + M_r = 0

(a forward traction is ``F_si < 0``). Without slip, at steady state ``b_w φ̇ = τ_i``: the
default ``b_w = σ2 r² = 0.2 N m s`` gives the same top speed as the seed's set.

Normal loads are static: ``N_front = m g b / (2(a+b))``, ``N_rear = m g a / (2(a+b))`` per
wheel; normalised laws are multiplied by them.

State: ``x, y, theta, vx, omega`` (the seed's eq. 15), then ``phi_dot_1..4`` (slip variant),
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

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import ClassVar

import equinox as eqx
import numpy as np

from ..errors import InputError, suggest
from ..friction.base import FrictionLaw, FrictionParams, FrictionWarning
from ..friction.lugre import LuGre, LuGreParams
from ..friction.tire_lugre import TireLuGre, TireLuGreParams
from ..sim._sincos import sincos
from .base import Model

__all__ = ["SkidSteer", "SkidSteerSlip", "SkidSteerParams", "SkidSteerSlipParams",
           "steady_side_speeds", "normal_loads", "WHEEL_LABELS"]

#: Wheel i = 1..4 (counter-clockwise from the front left).
WHEEL_LABELS = ("front left", "rear left", "rear right", "front right")

_BODY = ("m", "I", "r", "c", "a", "b", "x_icr", "g")
#: model → the last parameter pytree that passed ``validate_params`` (see there)
_VALIDATED: dict = {}
_UNITS = {"m": "kg", "I": "kg m^2", "r": "m", "c": "m", "a": "m", "b": "m", "x_icr": "m",
          "g": "m/s^2", "J_w": "kg m^2", "b_w": "N m s"}


class SkidSteerParams(eqx.Module):
    """Parameters of :class:`SkidSteer` (defaults: the seed's Table IV and Table V).

    ``m`` mass [kg] > 0 (50), ``I`` yaw inertia about the centre of mass [kg m²] > 0 (2),
    ``r`` wheel radius [m] > 0 (0.1), ``c`` half track [m] > 0 (0.215), ``a``/``b`` front/rear
    axle distance from the centre of mass [m] ≥ 0, a + b > 0 (0.131 each: not in the seed; half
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


class _Four(tuple):
    """Four per-wheel values as separate scalars with elementwise arithmetic (``+ − * /``,
    ``**``, unary ``−``, with numbers or another :class:`_Four`) and :meth:`sum` — the
    stand-in for a (4,) array in :meth:`SkidSteer._parts` (see there why)."""

    def _zip(self, other, f):
        if isinstance(other, _Four):
            return _Four(f(a, b) for a, b in zip(self, other))
        return _Four(f(a, other) for a in self)

    def __add__(self, o):
        return self._zip(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._zip(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._zip(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._zip(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._zip(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._zip(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._zip(o, lambda a, b: a / b)

    def __pow__(self, o):
        return self._zip(o, lambda a, b: a**b)

    def __neg__(self):
        return _Four(-a for a in self)

    def sum(self):
        return self[0] + self[1] + self[2] + self[3]


def normal_loads(p):
    """Static normal load per wheel [N], (4,): ``N_front = m g b/(2(a+b))`` for wheels 1 and 4,
    ``N_rear = m g a/(2(a+b))`` for wheels 2 and 3 (jnp)."""
    import jax.numpy as jnp

    nf = p.m * p.g * p.b / (2 * (p.a + p.b))
    nr = p.m * p.g * p.a / (2 * (p.a + p.b))
    return jnp.stack([nf, nr, nr, nf])


@dataclass(frozen=True)
class SkidSteer(Model):
    """Four-wheel skid-steer dynamics without wheel slip (see module docstring).

    ``friction``: the longitudinal law (default LuGre), ``lateral``: the lateral law or
    ``None``, ``work``: append the ``work`` state for the energy check. These are structure:
    models with other laws compile separately; parameter values never recompile.
    """

    friction: FrictionLaw = LuGre()
    lateral: FrictionLaw | None = None
    work: bool = False

    name: ClassVar[str] = "skid_steer"
    description: ClassVar[str] = ("4-wheel skid-steer dynamics (Kozłowski & Pazderski) with "
                                  "friction laws per wheel; inputs tau_left, tau_right [N m]")
    slip: ClassVar[bool] = False
    params_class: ClassVar[type] = SkidSteerParams
    default_friction: ClassVar[str] = "lugre"
    default_plots: ClassVar[tuple[str, ...]] = ("inputs",)

    def __post_init__(self):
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
    def _key(self):
        lat = None if self.lateral is None else (self.lateral.name,
                                                 tuple(self.lateral.flags().items()))
        return (self.name, self.friction.name, tuple(self.friction.flags().items()), lat,
                self.work)

    def __hash__(self):
        return hash(self._key())

    def __eq__(self, other):
        return type(other) is type(self) and other._key() == self._key()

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
        (:class:`_Four`) — the same arithmetic either way. The stacked batch uses the scalars
        (:meth:`batch_rhs`): under ``vmap`` a (4,) intermediate becomes a (robots, 4) array
        whose short minor axis defeats vectorisation (XLA keeps that layout), while four scalars
        become four contiguous (robots,) vectors (rhs 81 → 29 ns per robot, docs/batch.md). A
        single robot keeps the arrays: fewer, larger operations (≈ 25 % faster solve).
        """
        import jax.numpy as jnp

        four = _Four if scalar_wheels else (lambda v: jnp.stack(list(v)))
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
            return _Four(F), zdot, _Four(S), _Four(Sd), k + 4 * n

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
        s, co = sincos(th)          # fused polynomial sin/cos (≈ 2× the stacked batch)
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
    def validate_params(self, p) -> None:
        """Host-side checks (InputError naming ``params.<key>``) and friction warnings.

        Parameter pytrees are immutable: the last one that passed is remembered per model
        (by identity), so repeated simulations with the same object skip the checks.
        """
        if _VALIDATED.get(self) is p:
            return
        if not isinstance(p, self.params_class):
            raise InputError(f"expected {self.params_class.__name__}, got "
                             f"{type(p).__name__}", "params")
        vals = {k: np.asarray(getattr(p, k), dtype=float) for k in _BODY + self._extra()}
        for k, v in vals.items():
            if not np.all(np.isfinite(v)):
                raise InputError(f"{k} = {v}; expected a finite number", f"params.{k}")
        what = {"m": "the mass", "I": "the yaw inertia", "r": "the wheel radius",
                "c": "the half track", "g": "gravity", "J_w": "the wheel inertia"}
        for k, label in what.items():
            if k in vals and np.any(vals[k] <= 0):
                raise InputError(f"{k} = {_num(vals[k])} {_UNITS[k]}; {label} must be > 0",
                                 f"params.{k}")
        for k in ("a", "b") + (("b_w",) if self.slip else ()):
            if np.any(vals[k] < 0):
                raise InputError(f"{k} = {_num(vals[k])} {_UNITS[k]}; expected ≥ 0",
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
                warnings.warn(f"params.{key}: {msg}", FrictionWarning, stacklevel=3)
        _VALIDATED[self] = p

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

    @classmethod
    def from_scenario(cls, robot, params, options, robot_where: str = "robot"):
        """Build ``(model, params)`` from a scenario.

        ``[options]``: ``friction`` (law name, default ``"lugre"``; ``"tire_lugre"`` for the
        slip model), ``lateral`` (law name or ``"none"``, default), ``work`` (bool).
        ``[params]``: ``m, I, r, c, a, b, x_icr, g`` (+ ``J_w, b_w`` for the slip model);
        ``b`` defaults to ``a`` when only ``a`` is given; ``[params.friction]`` and
        ``[params.lateral]``: the laws' parameters (defaults: each law's). No robot table.
        """
        from ..expr import parse_quantity
        from ..registry import get_friction_law

        if robot is not None:
            raise InputError(f"the {cls.name} model takes its geometry from [params] (m, I, "
                             "r, c, a, b), not a robot table", robot_where)
        allowed_opts = ("friction", "lateral", "work")
        for k in options:
            if k not in allowed_opts:
                raise InputError(f"unknown option {k!r}{suggest(k, allowed_opts)}; the "
                                 f"{cls.name} model's options: {', '.join(allowed_opts)}",
                                 f"options.{k}")
        fname = options.get("friction", cls.default_friction)
        law_cls = get_friction_law(fname, "options.friction").load()
        lname = options.get("lateral", "none")
        lat_cls = None if lname == "none" else get_friction_law(lname, "options.lateral").load()
        work = options.get("work", False)
        if not isinstance(work, bool):
            raise InputError(f"work = {work!r}; expected true or false", "options.work")
        if law_cls.needs_wheel_spin and not cls.slip:
            raise InputError(f"the {fname} law works on wheel slip and needs wheel-spin "
                             "states: use model = \"skid_steer_slip\"", "options.friction")
        if lat_cls is not None and lat_cls.needs_wheel_spin:
            raise InputError(f"the {lname} law needs wheel spin; it cannot be the lateral law",
                             "options.lateral")
        if not isinstance(params, Mapping):
            raise InputError("expected a table of parameter = value", "params")
        scalars = _BODY + (("J_w", "b_w") if cls.slip else ())
        keys = scalars + ("friction", "lateral")
        vals: dict[str, float] = {}
        for k, v in params.items():
            if k not in keys:
                raise InputError(f"unknown key {k!r}{suggest(k, keys)}; the {cls.name} "
                                 f"model's parameters are {', '.join(scalars)} and the tables "
                                 "friction, lateral", f"params.{k}")
            if k in ("friction", "lateral"):
                continue
            if isinstance(v, Mapping):
                raise InputError(f"expected a number [{_UNITS[k]}]", f"params.{k}")
            vals[k] = parse_quantity(v, f"params.{k}").value
        if "a" in vals and "b" not in vals:
            vals["b"] = vals["a"]
        law, pf = law_cls.from_mapping(params.get("friction", {}), "params.friction")
        lat = pl = None
        if lat_cls is not None:
            lat, pl = lat_cls.from_mapping(params.get("lateral", {}), "params.lateral")
        elif "lateral" in params:
            raise InputError("lateral friction parameters given, but options.lateral is "
                             "\"none\"; name a lateral law in [options]", "params.lateral")
        model = cls(friction=law, lateral=lat, work=work)
        p = cls.params_class(**vals, friction=pf, lateral=pl)
        model.validate_params(p)
        return model, p

    # -- reports and solver hints -----------------------------------------------------------
    def report(self, traj, params) -> dict:
        """``meta.json`` report: energy balance, friction checks, steady-state prediction."""
        return {"wheels": {str(i + 1): WHEEL_LABELS[i] for i in range(4)},
                "energy_balance": energy_balance(traj),
                "friction": self._friction_report(traj, params),
                "steady_state": self._steady_report(traj, params)}

    def _friction_report(self, traj, params) -> dict:
        from ..friction.lugre import passivity_bound

        out = {}
        for key, law, tag in (("friction", self.friction, ""), ("lateral", self.lateral,
                                                                "_lat")):
            if law is None:
                continue
            pl = getattr(params, key)
            rep: dict = {"law": law.name, **law.flags()}
            if isinstance(law, LuGre):
                lo, hi = pl.low, pl.high
                bound = passivity_bound(pl)
                s1 = float(np.max(pl.sigma1))
                rep["passivity"] = {
                    "condition": f"sigma1 < sigma2*{lo}/({hi} - {lo})",
                    "sigma1": s1, "bound": bound if math.isfinite(bound) else None,
                    "velocity_damping": law.velocity_damping,
                    "passive": bool(law.velocity_damping or s1 < bound)}
                names = [f"z{tag}_{i}" for i in range(1, 5)]
                z = np.column_stack([traj[n] for n in names])
                zmax = float(np.nanmax(np.abs(z))) if z.size else 0.0
                zb = float(np.min(np.asarray(getattr(pl, hi)) / np.asarray(pl.sigma0)))
                starts_inside = bool(np.all(np.abs(z[0]) <= zb * (1 + 1e-12)))
                rep["bristle_bound"] = {
                    "bound_m": zb, "max_abs_z_m": zmax, "starts_inside": starts_inside,
                    "holds": bool(zmax <= zb * (1 + 1e-6) + 1e-15) if starts_inside else None,
                    "statement": f"|z(0)| ≤ {hi}/sigma0 implies |z(t)| ≤ {hi}/sigma0"}
            out[key] = rep
        return out

    def _steady_report(self, traj, params) -> dict:
        u = np.asarray(traj.u, dtype=float)
        if u.shape[0] < 2 or not np.all(np.ptp(u, axis=0) == 0):
            return {"predicted": None, "why": "the torques vary in time"}
        tl, tr = float(u[0, 0]), float(u[0, 1])
        try:
            pred = steady_side_speeds(self, params, tl, tr)
        except InputError as e:
            return {"predicted": None, "why": e.detail}
        c = float(params.c)
        vl, vr = pred
        predicted = {"v_L": vl, "v_R": vr, "vx": (vl + vr) / 2, "omega": (vr - vl) / (2 * c)}
        final = {k: float(traj[n][-1]) for k, n in (("v_L", "v_L"), ("v_R", "v_R"),
                                                    ("vx", "vx"), ("omega", "omega"))}
        scale = max(abs(vl), abs(vr), 1e-9)
        dev = max(abs(final["v_L"] - vl), abs(final["v_R"] - vr)) / scale
        return {"predicted": predicted, "final": final, "relative_deviation": dev,
                "equation": ("b_w phi_dot = tau_side/2, v_side = r phi_dot" if self.slip else
                             "2 F_ss(v_side) = tau_side / r"),
                "reached": bool(dev < 1e-3)}

    def stiffness_probes(self, x0, signals, t_span, params) -> list:
        """Representative ``(t, x)`` for a stiffness estimate (:mod:`wmrsim.solver_choice`):
        the initial state, and the settled states at the largest torques over ``t_span``
        (friction states at their steady values, side speeds from
        :func:`steady_side_speeds`)."""
        import jax
        import jax.numpy as jnp

        from ..inputs.signals import evaluate

        t0, t1 = t_span
        ts = np.linspace(t0, t1, 33)
        us = np.asarray(jax.vmap(lambda t: evaluate(signals, t))(jnp.asarray(ts)))
        probes = [(float(t0), np.asarray(x0, dtype=float))]
        k = int(np.argmax(np.abs(us).sum(axis=1)))
        try:
            vl, vr = steady_side_speeds(self, params, float(us[k, 0]), float(us[k, 1]),
                                        any_geometry=True)
        except InputError:
            return probes
        for f in (1.0, 0.5):
            probes.append((float(ts[k]), self.settled_state(params, f * vl, f * vr)))
        return probes

    def settled_state(self, params, v_left: float, v_right: float) -> np.ndarray:
        """A state at side speeds ``(v_L, v_R)`` [m/s] with the friction states settled
        (pose 0, no slip, ``work`` 0): (n_x,)."""
        import jax.numpy as jnp

        c = float(params.c)
        vx, w = (v_left + v_right) / 2, (v_right - v_left) / (2 * c)
        X = np.array([1, -1, -1, 1.0]) * np.array([params.a, params.b, params.b, params.a])
        Y = np.array([c, c, -c, -c])
        vlon = vx - Y * w
        vlat = -float(params.x_icr) * w + X * w
        parts = [np.array([0.0, 0.0, 0.0, vx, w])]
        if self.slip:
            parts.append(vlon / float(params.r))
        zs = np.asarray(_law_fn(self.friction, "steady_states")(
            jnp.asarray(vlon * 0.0 if self.slip else vlon), params.friction))
        parts.append(zs.T.reshape(-1))
        if self.lateral is not None:
            zl = np.asarray(_law_fn(self.lateral, "steady_states")(jnp.asarray(vlat),
                                                                   params.lateral))
            parts.append(zl.T.reshape(-1))
        if self.work:
            parts.append(np.zeros(1))
        return np.concatenate(parts)


@dataclass(frozen=True)
class SkidSteerSlip(SkidSteer):
    """Skid-steer dynamics with wheel slip and wheel-spin states (see module docstring);
    default longitudinal law: the normalised tire LuGre."""

    friction: FrictionLaw = TireLuGre()

    name: ClassVar[str] = "skid_steer_slip"
    description: ClassVar[str] = ("skid-steer dynamics with wheel slip: wheel-spin states, "
                                  "friction on the slip velocity (tire LuGre by default)")
    slip: ClassVar[bool] = True
    params_class: ClassVar[type] = SkidSteerSlipParams
    default_friction: ClassVar[str] = "tire_lugre"

    def _extra(self) -> tuple[str, ...]:
        return ("J_w", "b_w")


@cache
def _law_fn(law: FrictionLaw, method: str):
    """``law.<method>(v, params)`` jit-compiled once per law structure (host-side helpers)."""
    import jax

    return jax.jit(getattr(law, method))


def _num(v) -> str:
    a = np.asarray(v)
    return f"{float(a):g}" if a.ndim == 0 else np.array2string(a, precision=4)


def steady_side_speeds(model: SkidSteer, params, tau_left: float, tau_right: float, *,
                       any_geometry: bool = False) -> tuple[float, float]:
    """Steady side speeds ``(v_L, v_R)`` [m/s] under constant torques [N m].

    Without slip and with ``x_ICR = 0`` and no lateral law the two sides decouple at steady
    state (physics.md §3): ``2 F_ss(v_side) = τ_side / r``, solved by bisection on the law's
    steady-state map ``F_ss`` (× the normal load for a normalised law, per wheel). With slip
    the traction vanishes at steady state and ``b_w φ̇ = τ_side / 2``, ``v_side = r φ̇``.
    Other cases raise :class:`InputError` unless ``any_geometry`` (then the decoupled formula
    is used as an estimate). Raises too when friction saturates below the drive force (no
    steady state: the robot accelerates for ever).
    """
    import jax.numpy as jnp

    if not any_geometry and (float(params.x_icr) != 0.0 or model.lateral is not None):
        raise InputError("the sides decouple at steady state only for x_icr = 0 and no "
                         "lateral friction; no closed-form prediction", "steady state")
    r = float(params.r)
    taus = np.array([tau_left, tau_right], dtype=float)
    if model.slip:
        bw = float(params.b_w)
        if bw <= 0:
            raise InputError("b_w = 0: without wheel damping there is no steady state",
                             "steady state")
        return tuple(float(v) for v in r * (taus / 2) / bw)
    law, pl = model.friction, params.friction
    n = np.asarray(normal_loads(params)) if law.normalised else np.ones(4)
    n_side = np.array([n[0] + n[1], n[2] + n[3]]) / 2    # mean load of a side's wheels

    fss = _law_fn(law, "steady_force")

    def f_side(v):                                        # 2 F_ss(v) per side
        return 2 * np.asarray(fss(jnp.asarray(v, dtype=float), pl)) * n_side

    target = taus / r
    sgn = np.sign(target)
    hi = np.ones(2)
    for _ in range(80):
        short = f_side(sgn * hi) * sgn < np.abs(target)
        if not short.any():
            break
        hi = np.where(short, hi * 2, hi)
    else:
        raise InputError(f"friction saturates below the drive force τ/r = "
                         f"{np.abs(target).max():g} N: no steady state", "steady state")
    lo = np.zeros(2)
    for _ in range(200):
        mid = (lo + hi) / 2
        below = f_side(sgn * mid) * sgn < np.abs(target)
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        if np.all(hi - lo <= 1e-15 * np.maximum(1.0, hi)):
            break
    v = sgn * (lo + hi) / 2
    return float(v[0]), float(v[1])


def energy_balance(traj) -> dict:
    """Energy-balance self-check of a skid-steer trajectory.

    ``E = kinetic_energy + friction_energy``; with the ``work`` state the drift is
    ``max |(E − W)(t) − (E − W)(0)|`` (solver accuracy only), otherwise ``W`` is the
    trapezoidal integral of ``power_in − power_dissipated`` over the output samples (adds a
    quadrature error of order dt_out²). ``relative`` divides by the energy exchanged
    ``∫ (|P_in| + |P_diss|) dt`` (or the largest E). Also ``max_power_residual_W``: the largest
    ``|energy_residual|`` (round-off).
    """
    t = np.asarray(traj.t, dtype=float)
    e = np.asarray(traj["kinetic_energy"]) + np.asarray(traj["friction_energy"])
    pin, pd = np.asarray(traj["power_in"]), np.asarray(traj["power_dissipated"])
    net = pin - pd
    trap = np.concatenate([[0.0], np.cumsum(np.diff(t) * (net[1:] + net[:-1]) / 2)])
    absw = np.concatenate([[0.0], np.cumsum(np.diff(t) * (np.abs(pin[1:]) + np.abs(pd[1:])
                                                          + np.abs(pin[:-1]) + np.abs(pd[:-1]))
                                            / 2)])
    if "work" in traj.state_names:
        w = np.asarray(traj["work"])
        method = "work state integrated with the trajectory (solver accuracy)"
    else:
        w = trap
        method = "trapezoidal rule on the output samples (includes quadrature error)"
    drift = (e - w) - (e[0] - w[0])
    scale = max(float(absw[-1]) if absw.size else 0.0, float(np.max(np.abs(e))), 1e-300)
    return {"method": method, "max_abs_drift_J": float(np.max(np.abs(drift))),
            "energy_exchanged_J": scale, "relative": float(np.max(np.abs(drift)) / scale),
            "max_power_residual_W": float(np.max(np.abs(np.asarray(
                traj["energy_residual"])))),
            "final_kinetic_energy_J": float(traj["kinetic_energy"][-1])}
