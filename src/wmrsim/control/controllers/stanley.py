"""Stanley's front-axle path follower for car-like robots (the bicycle model, or a car-like wheel
table driven by body inputs).

G. M. Hoffmann, C. J. Tomlin, M. Montemerlo, S. Thrun, "Autonomous automobile trajectory
tracking for off-road driving: controller design, experimental validation and racing",
*Proc. American Control Conference* 2007, pp. 2296–2301. With the front axle at
``F = P + d (cos θ, sin θ)``, the path point nearest to it (arc length ``s_F``, heading
``θ_p``) and ``e`` the front axle's cross-track error (positive: left of the path)::

    β_s = wrap(θ_p − θ) − atan2(k e, k_s + |v|)        v = v_r(t)

(the heading error turns the wheels parallel to the path, the second term steers back onto
it; ``k_s`` [m/s] keeps the gain finite at low speed). Gains ``k`` [1/s], ``k_soft`` [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CarController, wheelbase

__all__ = ["Stanley", "StanleyGains"]


class StanleyGains(eqx.Module):
    """``k`` [1/s] (> 0), ``k_soft`` [m/s] (≥ 0); ``wheelbase`` [m] of a wheel-table plant
    (read from its table; the bicycle uses its parameter ``d``)."""

    k: float = 2.0
    k_soft: float = 0.1
    wheelbase: float = 0.0


@dataclass(frozen=True)
class Stanley(CarController):
    """Stanley (module docstring)."""

    name: ClassVar[str] = "stanley"
    description: ClassVar[str] = "Stanley front-axle path following (Hoffmann et al. 2007)"
    gains_class: ClassVar[type] = StanleyGains
    gain_rules: ClassVar[tuple] = (("k", lambda v: v > 0, "k > 0 1/s"),
                                  ("k_soft", lambda v: v >= 0, "k_soft ≥ 0 m/s"))

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        th = x[2]
        d = wheelbase(plant, p, pp)
        fx, fy = x[0] + d * jnp.cos(th), x[1] + d * jnp.sin(th)
        curve = ref.path.curve
        rx, ry, rth, _k = curve.at(curve.project(fx, fy))
        e = -jnp.sin(rth) * (fx - rx) + jnp.cos(rth) * (fy - ry)
        eth = jnp.pi - jnp.mod(jnp.pi - (rth - th), 2 * jnp.pi)
        return jnp.stack([ref.v, eth - jnp.arctan2(p.k * e, p.k_soft + jnp.abs(ref.v))])
