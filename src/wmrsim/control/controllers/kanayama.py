"""Kanayama's trajectory tracker for the unicycle / differential drive, both directions of travel.

Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi, "A stable tracking control method for an
autonomous mobile robot", *Proc. IEEE ICRA* 1990, pp. 384–389. With the error of the reference
pose in the robot frame::

    e_x =  cos θ (x_r − x) + sin θ (y_r − y)
    e_y = −sin θ (x_r − x) + cos θ (y_r − y)
    e_θ = wrap(θ_r − θ)

the command is (:func:`kanayama_law`)::

    v = v_r cos e_θ + k_x e_x,     ω = ω_r + v_r k_y e_y + |v_r| k_θ sin e_θ

The paper writes ``v_r k_θ sin e_θ`` for forward driving; with ``|v_r|`` the Lyapunov function
``V = (e_x² + e_y²)/2 + (1 − cos e_θ)/k_y`` has, for constant ``v_r``, ``ω_r`` of EITHER sign
(ė_x = ω e_y − v + v_r cos e_θ, ė_y = −ω e_x + v_r sin e_θ, ė_θ = ω_r − ω)::

    V̇ = −k_x e_x² − |v_r| k_θ sin² e_θ / k_y ≤ 0

(the ``v_r e_y sin e_θ`` terms cancel whatever the sign of ``v_r``; with ``v_r k_θ`` the
heading term would be destabilising when reversing). Tested along simulated closed loops,
forward and reversing. Gains ``kx`` [1/s], ``ky`` [1/m²], ``ktheta`` [1/m], all > 0.

Domain: any sign of ``v_r``, and references that reverse. At ``v_r = 0`` (a reference standing,
or a finite reference past its end, where it stops) only ``e_x`` is corrected (``V̇ =
−k_x e_x²``): the robot stops where the tracking errors had brought it. Plant: ``unicycle``.
``skid_steer_pi`` and ``trailer_tractor`` use the same law.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ..base import Controller

__all__ = ["Kanayama", "KanayamaGains", "kanayama_law", "lyapunov"]


class KanayamaGains(eqx.Module):
    """``kx`` [1/s], ``ky`` [1/m²], ``ktheta`` [1/m], all > 0."""

    kx: float = 1.0
    ky: float = 4.0
    ktheta: float = 3.0


def robot_errors(x, ref):
    """``(e_x, e_y, e_θ)`` of the reference in the robot frame (module docstring)."""
    import jax.numpy as jnp

    th = x[2]
    dx, dy = ref.x - x[0], ref.y - x[1]
    c, s = jnp.cos(th), jnp.sin(th)
    eth = jnp.pi - jnp.mod(jnp.pi - (ref.theta - th), 2 * jnp.pi)
    return c * dx + s * dy, -s * dx + c * dy, eth


def kanayama_law(ex, ey, eth, ref, p):
    """``(v, ω)`` of Kanayama's law with ``|v_r|`` on the heading term (module docstring) from
    the robot-frame errors :func:`robot_errors`, the reference sample and gains ``p``
    (``kx``, ``ky``, ``ktheta``) (jnp scalars, m/s and rad/s)."""
    import jax.numpy as jnp

    v = ref.v * jnp.cos(eth) + p.kx * ex
    w = ref.omega + ref.v * p.ky * ey + jnp.abs(ref.v) * p.ktheta * jnp.sin(eth)
    return v, w


def lyapunov(x, ref, gains):
    """Kanayama's ``V = (e_x² + e_y²)/2 + (1 − cos e_θ)/k_y`` (module docstring)."""
    import jax.numpy as jnp

    ex, ey, eth = robot_errors(x, ref)
    return 0.5 * (ex**2 + ey**2) + (1 - jnp.cos(eth)) / gains.ky


@dataclass(frozen=True)
class Kanayama(Controller):
    """Kanayama et al. (1990) tracking (module docstring)."""

    name: ClassVar[str] = "kanayama"
    description: ClassVar[str] = "Kanayama et al. (1990) trajectory tracking (unicycle)"
    models: ClassVar[tuple[str, ...]] = ("unicycle",)

    gain_rules: ClassVar[tuple] = (("ky", lambda v: v > 0,
                                  "ky > 0 (the Lyapunov function divides by it)"),)

    def default_params(self, plant):
        return KanayamaGains()

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        v, w = kanayama_law(*robot_errors(x, ref), ref, gains)
        return jnp.stack([v, w])
