"""Feedback linearisation of an off-axle point for the unicycle / differential drive.

A. De Luca, G. Oriolo, C. Samson, "Feedback control of a nonholonomic car-like robot", in
J.-P. Laumond (ed.), *Robot Motion Planning and Control*, LNCIS 229, Springer 1998, §4.2
(input–output linearisation). The point ``B = (x + b cos θ, y + b sin θ)`` a distance
``b ≠ 0`` ahead of the axle has ``Ḃ = M(θ) (v, ω)`` with ``M = [[cos θ, −b sin θ], [sin θ,
b cos θ]]`` invertible, so with the reference's point ``B_r`` (the same offset from the
reference pose) and its velocity ``Ḃ_r = v_r (cos θ_r, sin θ_r) + b ω_r (−sin θ_r, cos θ_r)``::

    w = Ḃ_r + k (B_r − B)                 (each error decays as e^{−k t})
    v = cos θ w_x + sin θ w_y,   ω = (−sin θ w_x + cos θ w_y) / b

The heading is not controlled (it follows as the zero dynamics). Gains ``b`` [m] (≠ 0), ``k``
[1/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ..base import Controller

__all__ = ["OffAxle", "OffAxleGains"]


class OffAxleGains(eqx.Module):
    """``b`` offset of the controlled point [m] (≠ 0), ``k`` [1/s] (> 0)."""

    b: float = 0.2
    k: float = 1.0


@dataclass(frozen=True)
class OffAxle(Controller):
    """Off-axle point feedback linearisation (module docstring)."""

    name: ClassVar[str] = "off_axle"
    description: ClassVar[str] = ("feedback linearisation of an off-axle point (De Luca, "
                                  "Oriolo & Samson 1998; unicycle)")
    models: ClassVar[tuple[str, ...]] = ("unicycle",)

    gain_rules: ClassVar[tuple] = (("b", lambda v: v != 0, "an offset ≠ 0 m"),
                                  ("k", lambda v: v > 0, "k > 0"))

    def default_params(self, plant):
        return OffAxleGains()

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        cr, sr = jnp.cos(ref.theta), jnp.sin(ref.theta)
        bx, by = x[0] + p.b * c, x[1] + p.b * s
        brx, bry = ref.x + p.b * cr, ref.y + p.b * sr
        wx = ref.v * cr - p.b * ref.omega * sr + p.k * (brx - bx)
        wy = ref.v * sr + p.b * ref.omega * cr + p.k * (bry - by)
        return jnp.stack([c * wx + s * wy, (-s * wx + c * wy) / p.b])
