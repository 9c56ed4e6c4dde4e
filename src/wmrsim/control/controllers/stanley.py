"""Stanley's path follower for car-like robots (the bicycle model, or a car-like wheel table
driven by body inputs): on the front axle driving forward, on the rear axle reversing.

G. M. Hoffmann, C. J. Tomlin, M. Montemerlo, S. Thrun, "Autonomous automobile trajectory
tracking for off-road driving: controller design, experimental validation and racing",
*Proc. American Control Conference* 2007, pp. 2296–2301; J. M. Snider, "Automatic steering
methods for autonomous automobile path tracking", CMU-RI-TR-09-08, 2009.

**Forward** (``v ≥ 0``). With the front axle at ``F = P + d (cos θ, sin θ)``, the path point
nearest to it (heading ``θ_p``: the heading the vehicle should have there, ``gear`` applied)
and ``e_F`` its cross-track error (positive: left of the path)::

    β_s = wrap(θ_p − θ) − atan2(k e_F, k_s + |v|)

the heading error turns the wheels parallel to the path, the second term steers the front
axle back onto it (``ė_F = −(|v|/cos β_s) sin atan(k e_F/(k_s + |v|))``; ``k_s`` [m/s] keeps
the gain finite at low speed).

**Reversing** (``v < 0``). The steered wheels now trail; the leading axle is the rear one.
Seen from a vehicle turned round — heading ``θ' = θ + π``, speed ``v' = |v|`` forward, path
heading ``θ_p' = θ_p + π``, so ``ψ' = wrap(θ_p' − θ') = ψ`` and the rear axle's cross-track
``e' = −e_P`` — the rear axle P obeys ``ė' = −v' sin ψ'`` and the heading
``θ̇' = v tan β_s / d = v' tan(−β_s) / d``. Stanley's law applied to the rear axle of the
turned-round vehicle, ``δ' = ψ' − atan2(k e', k_s + v')``, with ``β_s = −δ'``, plus the
steering that holds the rear axle on the path's curvature::

    β_s = −wrap(θ_p − θ) − atan2(k e_P, k_s + |v|) + atan(d κ_P)   (e_P, θ_p, κ_P at the rear axle)

(``κ_P`` the body curvature there; on the path with ``ψ = 0`` the heading then turns at
``v tan β_s / d = v κ_P``, the path's rate, so ``e_P = 0`` is the steady state on a circle
too — the forward form needs no such term, its front-axle geometry carries the curvature.)

Linearised on a straight path (``k_s = 0``): ``ė' = −v' ψ'``, ``ψ̇' = −(v'/d) ψ' + (k/d) e'``,
characteristic polynomial ``λ² + (v'/d) λ + k v'/d``: stable for every ``k, v' > 0``
(natural frequency ``√(k v'/d)``, damping ``½ √(v'/(k d))``). The law is derived here; it is
the "reversed heading, rear axle" form used for reversing Stanley controllers, not a copy of
one. ``|β_s|`` is held within ``max_steer`` [rad] (the law can ask for up to 3π/2).

The speed ``v`` is the reference's ``v_r(t)`` limited by the distance to the goal
(:func:`._path.stop_speed`); the nearest points are the in-order, windowed ones of
:mod:`._path` (the rear axle's carries the progress state; the front axle's is searched
around ``s_P + d cos(θ − τ)``).

Domain: either direction of travel (sign of ``v_r``, ``gear``), any curve; at ``v = 0`` the
forward form's wheel angle. Plants ``bicycle``, car-like ``wheeled`` (``drive = "body"``).
Gains ``k`` [1/s] (> 0), ``k_soft`` [m/s] (≥ 0), ``max_steer`` [rad] (0 … π/2), and the path
followers' ``window``, ``k_progress``, ``a_stop``, ``k_stop``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ._car import CarController, wheelbase
from ._path import PATH_GAIN_RULES, stop_speed, travel_sign

__all__ = ["Stanley", "StanleyGains"]


class StanleyGains(eqx.Module):
    """``k`` [1/s] (> 0), ``k_soft`` [m/s] (≥ 0); ``wheelbase`` [m] of a wheel-table plant
    (read from its table; the bicycle uses its parameter ``d``); ``max_steer`` [rad]; the path
    followers' ``window`` [m], ``k_progress`` [1/s], ``a_stop`` [m/s²], ``k_stop`` [1/s]."""

    k: float = 2.0
    k_soft: float = 0.1
    wheelbase: float = 0.0
    max_steer: float = 1.2
    window: float = 2.0
    k_progress: float = 5.0
    a_stop: float = 0.5
    k_stop: float = 1.0


def _cross_and_heading(px, py, th, r):
    """Cross-track (left +) of ``(px, py)`` and ``wrap(θ_r − θ)`` at the path sample ``r``."""
    import jax.numpy as jnp

    e = -jnp.sin(r.theta) * (px - r.x) + jnp.cos(r.theta) * (py - r.y)
    return e, jnp.pi - jnp.mod(jnp.pi - (r.theta - th), 2 * jnp.pi)


@dataclass(frozen=True)
class Stanley(CarController):
    """Stanley (module docstring)."""

    name: ClassVar[str] = "stanley"
    description: ClassVar[str] = ("Stanley path following (Hoffmann et al. 2007): front axle "
                                  "forward, rear axle reversing")
    gains_class: ClassVar[type] = StanleyGains
    gain_rules: ClassVar[tuple] = (("k", lambda v: v > 0, "k > 0 1/s"),
                                   ("k_soft", lambda v: v >= 0, "k_soft ≥ 0 m/s"),
                                   ("max_steer", lambda v: (v > 0) & (v <= 1.5707963267948966),
                                    "0 < max_steer ≤ π/2 rad"),
                                   *PATH_GAIN_RULES)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        th = x[2]
        d = wheelbase(plant, gains, plant_params)
        path = ref.path
        s_p = self.nearest(plant, x, z, ref, gains, plant_params)   # the rear axle's, in order
        v = stop_speed(ref, s_p, gains)
        rp = path.at_s(s_p)
        # forward: the front axle's nearest point, searched around where it should be
        fx, fy = x[0] + d * jnp.cos(th), x[1] + d * jnp.sin(th)
        s_f = path.curve.project(fx, fy, near=s_p + d * jnp.cos(th - rp.tangent),
                                 window=gains.window)
        e_f, psi_f = _cross_and_heading(fx, fy, th, path.at_s(s_f))
        fwd = psi_f - jnp.arctan2(gains.k * e_f, gains.k_soft + jnp.abs(v))
        # reversing: the rear axle, the vehicle turned round
        e_p, psi_p = _cross_and_heading(x[0], x[1], th, rp)
        rev = (-psi_p - jnp.arctan2(gains.k * e_p, gains.k_soft + jnp.abs(v))
               + jnp.arctan(d * rp.kappa))
        beta = jnp.where(travel_sign(ref) < 0, rev, fwd)
        return jnp.stack([v, jnp.clip(beta, -gains.max_steer, gains.max_steer)])
