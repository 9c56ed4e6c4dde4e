"""Rear-wheel position feedback for car-like robots (the bicycle model, or a car-like wheel table
driven by body inputs).

B. Paden, M. Čáp, S. Z. Yong, D. Yershov, E. Frazzoli, "A survey of motion planning and
control techniques for self-driving urban vehicles", *IEEE Trans. Intelligent Vehicles*
1(1), 2016, §V.B.2 (after Samson 1995). With the rear axle's nearest path point (arc length
``s``, heading ``θ_p``, curvature ``κ``), its cross-track error ``e`` (positive: left) and the
heading error ``θ_e = wrap(θ − θ_p)``, the turn rate

    ω = v κ cos θ_e / (1 − κ e) − k_θ |v| θ_e − k_e v (sin θ_e / θ_e) e

makes ``V = e² + θ_e² / k_e`` non-increasing (for ``κ e < 1``); the bicycle steers
``β_s = atan(d ω / v)`` at ``v = v_r(t)``. Gains ``k_e`` [1/m²], ``k_theta`` [1/m].
Forward driving (``v_r > 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CarController, wheelbase

__all__ = ["RearWheel", "RearWheelGains"]


class RearWheelGains(eqx.Module):
    """``k_e`` [1/m²], ``k_theta`` [1/m] (> 0); ``wheelbase`` [m] of a wheel-table plant (read
    from its table; the bicycle uses its parameter ``d``)."""

    k_e: float = 2.0
    k_theta: float = 2.0
    wheelbase: float = 0.0


@dataclass(frozen=True)
class RearWheel(CarController):
    """Rear-wheel position feedback (module docstring)."""

    name: ClassVar[str] = "rear_wheel"
    description: ClassVar[str] = "rear-wheel position feedback (Paden et al. 2016; car-like)"
    gains_class: ClassVar[type] = RearWheelGains
    gain_rules: ClassVar[tuple] = (("k_e", lambda v: v > 0, "k_e > 0 1/m²"),
                                  ("k_theta", lambda v: v > 0, "k_theta > 0 1/m"))

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        curve = ref.path.curve
        rx, ry, rth, k = curve.at(curve.project(x[0], x[1]))
        e = -jnp.sin(rth) * (x[0] - rx) + jnp.cos(rth) * (x[1] - ry)
        te = jnp.pi - jnp.mod(jnp.pi - (x[2] - rth), 2 * jnp.pi)
        sinc = jnp.where(jnp.abs(te) > 1e-8, jnp.sin(te) / jnp.where(te == 0, 1.0, te), 1.0)
        v = ref.v
        w = (v * k * jnp.cos(te) / (1 - k * e) - p.k_theta * jnp.abs(v) * te
             - p.k_e * v * sinc * e)
        vs = jnp.where(jnp.abs(v) > 1e-9, v, 1e-9)
        return jnp.stack([v, jnp.arctan(wheelbase(plant, p, pp) * w / vs)])
