"""Skid-steer analysis on the host: steady states, the energy balance, the ``meta.json``
reports (:mod:`wmrsim.models.skid_steer`; docs/physics.md §3).

* :func:`steady_side_speeds` — the side speeds under constant torques, in closed form;
* :func:`settled_state` — a state at given side speeds with the friction states settled
  (the stiffness probes of ``solver = "auto"``);
* :func:`energy_balance` — the energy self-check of a trajectory;
* :func:`friction_report`, :func:`steady_report` — the model's ``meta.json`` sections.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .._float64 import with_float64
from ..errors import InputError
from ..friction.lugre import AbstractLuGre, passivity_bound

__all__ = ["steady_side_speeds", "settled_state", "energy_balance", "friction_report",
           "steady_report", "normal_loads", "WHEEL_LABELS"]

#: Wheel i = 1..4 (counter-clockwise from the front left).
WHEEL_LABELS = ("front left", "rear left", "rear right", "front right")


def normal_loads(p):
    """Static normal load per wheel [N], (4,): ``N_front = m g b/(2(a+b))`` for wheels 1 and 4,
    ``N_rear = m g a/(2(a+b))`` for wheels 2 and 3 (jnp)."""
    nf = p.m * p.g * p.b / (2 * (p.a + p.b))
    nr = p.m * p.g * p.a / (2 * (p.a + p.b))
    return jnp.stack([nf, nr, nr, nf])


@partial(jax.jit, static_argnums=0)
def _steady_force(law, v, p):
    """``law.steady_force(v, p)``, compiled once per law structure."""
    return law.steady_force(v, p)


@partial(jax.jit, static_argnums=0)
def _steady_states(law, v, p):
    """``law.steady_states(v, p)``, compiled once per law structure."""
    return law.steady_states(v, p)


@with_float64
def steady_side_speeds(model, params, tau_left: float, tau_right: float, *,
                       any_geometry: bool = False) -> tuple[float, float]:
    """Steady side speeds ``(v_L, v_R)`` [m/s] under constant torques [N m].

    Without slip and with ``x_ICR = 0`` and no lateral law the two sides decouple at steady
    state (docs/physics.md §3): ``2 F_ss(v_side) = τ_side / r``, solved by bisection on the law's
    steady-state map ``F_ss`` (× the normal load for a normalised law, per wheel). With slip
    the traction vanishes at steady state and ``b_w φ̇ = τ_side / 2``, ``v_side = r φ̇``.
    Other cases raise :class:`InputError` unless ``any_geometry`` (then the decoupled formula
    is used as an estimate). Raises too when friction saturates below the drive force (no
    steady state: the robot accelerates for ever).
    """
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

    def f_side(v):                                        # 2 F_ss(v) per side
        return 2 * np.asarray(_steady_force(law, jnp.asarray(v, dtype=float), pl)) * n_side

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


def friction_report(model, traj, params) -> dict:
    """``meta.json``: per law its flags, the LuGre passivity condition and the bristle bound
    ``|z| ≤ high/σ0`` checked along the trajectory."""
    out = {}
    for key, law, tag in (("friction", model.friction, ""), ("lateral", model.lateral,
                                                            "_lat")):
        if law is None:
            continue
        pl = getattr(params, key)
        rep: dict = {"law": law.name, **law.flags()}
        if isinstance(law, AbstractLuGre):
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


def steady_report(model, traj, params) -> dict:
    """``meta.json``: the predicted steady side speeds under constant torques
    (:func:`steady_side_speeds`) against the end of the trajectory."""
    u = np.asarray(traj.u, dtype=float)
    if u.shape[0] < 2 or not np.all(np.ptp(u, axis=0) == 0):
        return {"predicted": None, "why": "the torques vary in time"}
    tl, tr = float(u[0, 0]), float(u[0, 1])
    try:
        pred = steady_side_speeds(model, params, tl, tr)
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
            "equation": ("b_w phi_dot = tau_side/2, v_side = r phi_dot" if model.slip else
                         "2 F_ss(v_side) = tau_side / r"),
            "reached": bool(dev < 1e-3)}


@with_float64
def settled_state(model, params, v_left: float, v_right: float) -> np.ndarray:
    """A state of ``model`` at side speeds ``(v_L, v_R)`` [m/s] with the friction states settled
    (pose 0, no slip, ``work`` 0): (n_x,)."""
    c = float(params.c)
    vx, w = (v_left + v_right) / 2, (v_right - v_left) / (2 * c)
    X = np.array([1, -1, -1, 1.0]) * np.array([params.a, params.b, params.b, params.a])
    Y = np.array([c, c, -c, -c])
    vlon = vx - Y * w
    vlat = -float(params.x_icr) * w + X * w
    parts = [np.array([0.0, 0.0, 0.0, vx, w])]
    if model.slip:
        parts.append(vlon / float(params.r))
    zs = np.asarray(_steady_states(model.friction,
        jnp.asarray(vlon * 0.0 if model.slip else vlon), params.friction))
    parts.append(zs.T.reshape(-1))
    if model.lateral is not None:
        zl = np.asarray(_steady_states(model.lateral, jnp.asarray(vlat),
                                                               params.lateral))
        parts.append(zl.T.reshape(-1))
    if model.work:
        parts.append(np.zeros(1))
    return np.concatenate(parts)
