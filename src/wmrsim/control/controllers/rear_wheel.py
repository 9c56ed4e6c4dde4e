"""Rear-wheel position feedback for car-like robots (the bicycle model, or a car-like wheel table
driven by body inputs), forward and reversing.

B. Paden, M. Čáp, S. Z. Yong, D. Yershov, E. Frazzoli, "A survey of motion planning and
control techniques for self-driving urban vehicles", *IEEE Trans. Intelligent Vehicles*
1(1), 2016, §V.B.2 (after Samson 1995). With the rear axle's nearest path point (the in-order,
windowed one of :mod:`._path`; heading ``θ_p`` the heading the vehicle should have there,
``gear`` applied, and ``κ`` the body curvature ``dθ_p/dσ`` along ``σ = gear s``), its
cross-track error ``e`` (positive: left of ``θ_p``) and ``θ_e = wrap(θ − θ_p)``::

    σ̇ = v cos θ_e / (1 − κ e),   ė = v sin θ_e,   θ̇_e = ω − κ σ̇

and the turn rate ``ω = v κ_c`` with the commanded curvature::

    κ_c = κ cos θ_e / (1 − κ e) − k_θ sgn(v) θ_e − k_e (sin θ_e / θ_e) e

gives ``V = e² + θ_e² / k_e`` the derivative ``V̇ = 2 e v sin θ_e + 2 θ_e (ω − κ σ̇)/k_e =
−2 k_θ |v| θ_e² / k_e ≤ 0`` for EITHER sign of ``v`` (the ``e`` terms cancel whatever the sign;
only the heading term needs ``|v| = v sgn v``, which Paden et al. write as ``k_θ |v|``). The
bicycle steers ``β_s = atan(d κ_c)`` at ``v`` — written in the curvature, so finite at
``v = 0`` — with ``v`` the reference's ``v_r(t)`` limited by the distance to the goal
(:func:`._path.stop_speed`).

Domain: either direction of travel, ``κ e < 1`` (the robot on the inner side within the
radius of curvature; outside it ``1 − κ e`` is held at 0.1); at ``v = 0`` the wheels take
``atan(d κ_c)`` with ``sgn v`` the reference's direction. Plants ``bicycle``, car-like
``wheeled``. Gains ``k_e`` [1/m²], ``k_theta`` [1/m] (> 0), and the path followers'
``window``, ``k_progress``, ``a_stop``, ``k_stop``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CarController, wheelbase
from ._path import PATH_GAIN_RULES, stop_speed, travel_sign

__all__ = ["RearWheel", "RearWheelGains", "rear_wheel_curvature"]


class RearWheelGains(eqx.Module):
    """``k_e`` [1/m²], ``k_theta`` [1/m] (> 0); ``wheelbase`` [m] of a wheel-table plant (read
    from its table; the bicycle uses its parameter ``d``); the path followers' ``window``
    [m], ``k_progress`` [1/s], ``a_stop`` [m/s²], ``k_stop`` [1/s]."""

    k_e: float = 2.0
    k_theta: float = 2.0
    wheelbase: float = 0.0
    window: float = 2.0
    k_progress: float = 5.0
    a_stop: float = 0.5
    k_stop: float = 1.0


def rear_wheel_curvature(e, te, kappa, sgn, p):
    """``κ_c`` [1/m] of the module docstring from the cross-track ``e`` [m], heading error
    ``θ_e`` [rad], body curvature ``κ`` [1/m] and the sign of the speed (jnp)."""
    import jax.numpy as jnp

    sinc = jnp.where(jnp.abs(te) > 1e-8, jnp.sin(te) / jnp.where(te == 0, 1.0, te), 1.0)
    return (kappa * jnp.cos(te) / jnp.maximum(1.0 - kappa * e, 0.1)
            - p.k_theta * sgn * te - p.k_e * sinc * e)


@dataclass(frozen=True)
class RearWheel(CarController):
    """Rear-wheel position feedback (module docstring)."""

    name: ClassVar[str] = "rear_wheel"
    description: ClassVar[str] = ("rear-wheel position feedback (Paden et al. 2016; car-like; "
                                  "forward and reversing)")
    gains_class: ClassVar[type] = RearWheelGains
    gain_rules: ClassVar[tuple] = (("k_e", lambda v: v > 0, "k_e > 0 1/m²"),
                                   ("k_theta", lambda v: v > 0, "k_theta > 0 1/m"),
                                   *PATH_GAIN_RULES)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        s_near = self.nearest(plant, x, z, ref, gains, plant_params)
        r = ref.path.at_s(s_near)
        e = -jnp.sin(r.theta) * (x[0] - r.x) + jnp.cos(r.theta) * (x[1] - r.y)
        te = jnp.pi - jnp.mod(jnp.pi - (x[2] - r.theta), 2 * jnp.pi)
        kc = rear_wheel_curvature(e, te, r.kappa, travel_sign(ref), gains)
        v = stop_speed(ref, s_near, gains)
        return jnp.stack([v, jnp.arctan(wheelbase(plant, gains, plant_params) * kc)])
