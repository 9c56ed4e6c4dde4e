"""Pure pursuit path following for the unicycle and the bicycle (car-like) model.

R. C. Coulter, "Implementation of the pure pursuit path tracking algorithm", CMU-RI-TR-92-01,
1992. The goal point G lies on the reference path a look-ahead distance ``L_d`` [m] beyond the
point nearest to the robot (arc length ``s* + L_d``). With G in the robot frame
``(g_x, g_y)`` and ``α = atan2(g_y, g_x)`` the arc through G tangent to the heading has
curvature ``κ = 2 sin α / |G|``; the speed is the reference's ``v_r(t)``:

* unicycle: ``v = v_r``, ``ω = v_r κ``;
* bicycle (rear-axle reference point, wheelbase d), or a car-like wheel table driven by body
  inputs (``wheeled``, ``drive = "body"``): ``v = v_r``, ``β_s = atan(d κ)``.

Path following, not tracking: the timing along the path is not corrected. Gain ``lookahead``
[m] (> 0). Forward driving (``v_r > 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CAR_MODELS, CarController, wheelbase

__all__ = ["PurePursuit", "PurePursuitGains", "goal_curvature"]


class PurePursuitGains(eqx.Module):
    """``lookahead`` L_d [m] (> 0); ``wheelbase`` [m] of a wheel-table plant (read from its
    table; the bicycle uses its parameter ``d``)."""

    lookahead: float = 0.5
    wheelbase: float = 0.0


def goal_curvature(x, y, theta, gx, gy):
    """Curvature [1/m] of the arc from pose ``(x, y, θ)`` through the goal ``(g_x, g_y)``:
    ``2 g_y^R / |G|²`` with G in the robot frame (equals ``2 sin α / |G|``)."""
    import jax.numpy as jnp

    dx, dy = gx - x, gy - y
    c, s = jnp.cos(theta), jnp.sin(theta)
    ly = -s * dx + c * dy
    return 2.0 * ly / jnp.maximum(dx * dx + dy * dy, 1e-12)


@dataclass(frozen=True)
class PurePursuit(CarController):
    """Pure pursuit (module docstring)."""

    name: ClassVar[str] = "pure_pursuit"
    description: ClassVar[str] = "pure pursuit path following (Coulter 1992; unicycle, car-like)"
    models: ClassVar[tuple[str, ...]] = ("unicycle",) + CAR_MODELS
    gains_class: ClassVar[type] = PurePursuitGains

    gain_rules: ClassVar[tuple] = (("lookahead", lambda v: v > 0, "a look-ahead > 0 m"),)

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        curve = ref.path.curve
        s_near = curve.project(x[0], x[1])
        gx, gy, _th, _k = curve.at(s_near + p.lookahead)
        kappa = goal_curvature(x[0], x[1], x[2], gx, gy)
        if plant.name != "unicycle":
            return jnp.stack([ref.v, jnp.arctan(wheelbase(plant, p, pp) * kappa)])
        return jnp.stack([ref.v, ref.v * kappa])
