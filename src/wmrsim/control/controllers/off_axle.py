"""Feedback linearisation of an off-axle point for the unicycle / differential drive.

A. De Luca, G. Oriolo, C. Samson, "Feedback control of a nonholonomic car-like robot", in
J.-P. Laumond (ed.), *Robot Motion Planning and Control*, LNCIS 229, Springer 1998, §4.2
(input–output linearisation). The point ``B = (x + b cos θ, y + b sin θ)`` a distance
``b ≠ 0`` ahead of the axle has ``Ḃ = M(θ) (v, ω)`` with ``M = [[cos θ, −b sin θ], [sin θ,
b cos θ]]`` invertible, so with the reference's point ``B_r`` (the same offset from the
reference pose) and its velocity ``Ḃ_r = v_r (cos θ_r, sin θ_r) + b ω_r (−sin θ_r, cos θ_r)``::

    w = Ḃ_r + k (B_r − B)                 (each error decays as e^{−k t})
    v = cos θ w_x + sin θ w_y,   ω = (−sin θ w_x + cos θ w_y) / b

The heading is not controlled: it follows as the zero dynamics. With the point tracked
exactly, the heading error ``φ = θ − θ_r`` obeys ``φ̇ = −(v_r/b) sin φ + ω_r (cos φ − 1)``:
stable for ``v_r b > 0`` — the point must lie AHEAD in the direction of travel, or the robot
turns round. So the physical offset is ``b_e = σ b`` with ``σ`` the sign of the body speed
(``sgn v_r``, or ``gear`` × the law's direction while the reference stands,
:func:`._path.travel_sign`): ``b`` ahead of the axle driving forward, behind it reversing.

Domain: any sign of ``v_r`` (reversing with the point behind the axle), ``b > 0`` (the
gain is the distance ahead in the direction of travel; a point trailing the axle has unstable
zero dynamics). At ``v_r = 0`` (a finite reference past its end) the point converges to the
reference's and the heading is held. Plant: ``unicycle``. Gains ``b`` [m] (> 0), ``k``
[1/s] (> 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ..base import Controller
from ._path import travel_sign

__all__ = ["OffAxle", "OffAxleGains"]


class OffAxleGains(eqx.Module):
    """``b`` distance of the controlled point ahead of the axle in the direction of travel
    [m] (> 0), ``k`` [1/s] (> 0)."""

    b: float = 0.2
    k: float = 1.0


@dataclass(frozen=True)
class OffAxle(Controller):
    """Off-axle point feedback linearisation (module docstring)."""

    name: ClassVar[str] = "off_axle"
    description: ClassVar[str] = ("feedback linearisation of an off-axle point (De Luca, "
                                  "Oriolo & Samson 1998; unicycle)")
    models: ClassVar[tuple[str, ...]] = ("unicycle",)

    gain_rules: ClassVar[tuple] = (("b", lambda v: v > 0, "an offset > 0 m (ahead in the "
                                   "direction of travel: behind the axle when reversing)"),
                                  ("k", lambda v: v > 0, "k > 0"))

    def default_params(self, plant):
        return OffAxleGains()

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        b = travel_sign(ref) * gains.b                   # ahead in the direction of travel
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        cr, sr = jnp.cos(ref.theta), jnp.sin(ref.theta)
        bx, by = x[0] + b * c, x[1] + b * s
        brx, bry = ref.x + b * cr, ref.y + b * sr
        wx = ref.v * cr - b * ref.omega * sr + gains.k * (brx - bx)
        wy = ref.v * sr + b * ref.omega * cr + gains.k * (bry - by)
        return jnp.stack([c * wx + s * wy, (-s * wx + c * wy) / b])
