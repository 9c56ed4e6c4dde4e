"""Skid-steer cascade: a kinematic tracker outside, PI loops on the side speeds inside.

Outer loop: Kanayama et al. (1990) on the robot's pose (:func:`.kanayama.kanayama_law`,
with ``|v_r|`` on the heading term, so forward and reversing; exact for ``x_ICR = 0``) gives
the body speeds ``(v_d, ω_d)``. Inner loop, per side s ∈ {L, R}, on the
side speeds of the skid-steer model (Kozłowski & Pazderski 2004, ``v_L = v_x − c ω``,
``v_R = v_x + c ω``)::

    v_Ld = v_d − c ω_d,   v_Rd = v_d + c ω_d,   e_s = v_sd − v_s
    τ_s* = k_p e_s + k_i ζ_s,     τ_s = clip(τ_s*, −τ_max, τ_max)
    ζ̇_s = e_s + (τ_s − τ_s*) / k_p                            (back-calculation anti-windup)

(K. J. Åström, T. Hägglund, *Advanced PID Control*, ISA 2006, §3.5, tracking time constant
``T_t = k_p / k_i``). The integrators ``int_L``, ``int_R`` [m] are the controller's states.
Gains: ``kx``, ``ky``, ``ktheta`` (outer), ``kp`` [N m s/m], ``ki`` [N m/m], ``tau_max``
[N m] (the loop's own limit, used by the anti-windup; a ``[controller] limits`` table clips
again after it).

Domain: any sign of ``v_r`` (the outer law's); at ``v_r = 0`` (a finite reference past its
end) the robot stops where the errors had brought it. Plants ``skid_steer``,
``skid_steer_slip``. The integrators make it a continuous-time controller (no ``rate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ..base import Controller
from .kanayama import kanayama_law, robot_errors

__all__ = ["SkidSteerPI", "SkidSteerPIGains"]


class SkidSteerPIGains(eqx.Module):
    """Outer ``kx`` [1/s], ``ky`` [1/m²], ``ktheta`` [1/m]; inner ``kp`` [N m s/m], ``ki``
    [N m/m]; ``tau_max`` [N m]."""

    kx: float = 1.0
    ky: float = 4.0
    ktheta: float = 3.0
    kp: float = 20.0
    ki: float = 40.0
    tau_max: float = 20.0


@dataclass(frozen=True)
class SkidSteerPI(Controller):
    """Skid-steer cascade (module docstring)."""

    name: ClassVar[str] = "skid_steer_pi"
    description: ClassVar[str] = ("skid-steer cascade: Kanayama outside, side-speed PI with "
                                  "anti-windup inside (torques)")
    models: ClassVar[tuple[str, ...]] = ("skid_steer", "skid_steer_slip")

    def state_names(self, plant):
        return ("int_L", "int_R")

    def state_units(self, plant):
        return ("m", "m")

    gain_rules: ClassVar[tuple] = (
        ("kp", lambda v: v > 0, "kp > 0 (the anti-windup divides by it)"),
        ("tau_max", lambda v: v > 0, "a torque limit > 0 N m"))

    def default_params(self, plant):
        return SkidSteerPIGains()

    def _parts(self, x, ref, p, pp):
        import jax.numpy as jnp

        vd, wd = kanayama_law(*robot_errors(x, ref), ref, p)
        vx, w = x[3], x[4]
        e = jnp.stack([(vd - pp.c * wd) - (vx - pp.c * w), (vd + pp.c * wd) - (vx + pp.c * w)])
        return e

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        e = self._parts(x, ref, gains, plant_params)
        return jnp.clip(gains.kp * e + gains.ki * z, -gains.tau_max, gains.tau_max)

    def state_rate(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        e = self._parts(x, ref, gains, plant_params)
        raw = gains.kp * e + gains.ki * z
        return e + (jnp.clip(raw, -gains.tau_max, gains.tau_max) - raw) / gains.kp
