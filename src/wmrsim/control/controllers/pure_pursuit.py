"""Pure pursuit path following for the unicycle and the bicycle (car-like) model, forward and
reversing.

R. C. Coulter, "Implementation of the pure pursuit path tracking algorithm", CMU-RI-TR-92-01,
1992. The goal point G lies on the reference path a look-ahead distance ``L_d`` [m] from the
point nearest to the robot IN THE DIRECTION OF TRAVEL along the path::

    G = P(s* + σ_s L_d),      σ_s = sgn ṡ (the law's direction while the reference stands)

(``s*``: the windowed, in-order nearest point of :mod:`._path`; past a finite path's end G
continues on the end tangent's straight extension, :func:`._path.extended_at`, so it stays
``L_d`` away and the curvature bounded by ``2/L_d`` near the goal). With G in the robot frame
``(g_x, g_y)`` the arc through G tangent to the heading has curvature::

    κ = 2 g_y / |G|²

(the circle ``x² + (y − 1/κ)² = 1/κ²`` through the origin, tangent to the x axis there, through
G: the same circle whether G is ahead, ``g_x > 0``, or behind, ``g_x < 0``). A vehicle moving
with body speed ``v`` of either sign along its heading and turning at ``ω = v κ`` runs on that
circle, so reversing (``v < 0``, G behind the robot) needs no other change:

* unicycle: ``ω = v κ``;
* bicycle (rear-axle reference point, wheelbase d), or a car-like wheel table driven by body
  inputs (``wheeled``, ``drive = "body"``): ``β_s = atan(d κ)`` (``ω = v tan β_s / d = v κ``).

The speed ``v`` is the reference's ``v_r(t)``, limited by the distance to the goal
(:func:`._path.stop_speed`: the robot stops AT a finite path's goal). Path following, not
tracking: the timing along the path is not corrected.

Domain: either direction of travel (the reference's sign of ``v_r``, including ``gear =
"reverse"``), any curve; at ``v_r = 0`` the robot stands (or, past the time law's end, goes
on to the goal and stops there). Plants ``unicycle``, ``bicycle``, car-like ``wheeled``.
Gains ``lookahead`` [m] (> 0) and the path followers' ``window``, ``k_progress``,
``a_stop``, ``k_stop`` (:mod:`._path`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CAR_MODELS, CarController, wheelbase
from ._path import PATH_GAIN_RULES, arc_sign, extended_at, stop_speed

__all__ = ["PurePursuit", "PurePursuitGains", "goal_curvature"]


class PurePursuitGains(eqx.Module):
    """``lookahead`` L_d [m] (> 0); ``wheelbase`` [m] of a wheel-table plant (read from its
    table; the bicycle uses its parameter ``d``); the path followers' ``window`` [m],
    ``k_progress`` [1/s], ``a_stop`` [m/s²], ``k_stop`` [1/s] (:mod:`._path`)."""

    lookahead: float = 0.5
    wheelbase: float = 0.0
    window: float = 2.0
    k_progress: float = 5.0
    a_stop: float = 0.5
    k_stop: float = 1.0


def goal_curvature(x, y, theta, gx, gy):
    """Curvature [1/m] of the arc from pose ``(x, y, θ)`` through the goal ``(g_x, g_y)``:
    ``2 g_y^R / |G|²`` with G in the robot frame (equals ``2 sin α / |G|``; G ahead or
    behind)."""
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

    gain_rules: ClassVar[tuple] = (("lookahead", lambda v: v > 0, "a look-ahead > 0 m"),
                                   *PATH_GAIN_RULES)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        s_near = self.nearest(plant, x, z, ref, gains, plant_params)
        gx, gy = extended_at(ref.path.curve, s_near + arc_sign(ref) * gains.lookahead)
        kappa = goal_curvature(x[0], x[1], x[2], gx, gy)
        v = stop_speed(ref, s_near, gains)
        if "beta_s" in plant.input_names:   # a car: the steering angle of the curvature
            return jnp.stack([v, jnp.arctan(wheelbase(plant, gains, plant_params) * kappa)])
        return jnp.stack([v, v * kappa])        # a unicycle: the turn rate
