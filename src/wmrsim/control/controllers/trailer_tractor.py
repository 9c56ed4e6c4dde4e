"""Kanayama tracking of a trailer chain's tractor: the tractor follows the reference, the
trailers follow the tractor.

The tractor of the N-trailer model (:mod:`wmrsim.models.trailers`) is a unicycle at the
point ``Q = P_0 + x_ICR t(θ_0)`` (its axle midpoint for a wheeled tractor), with the chain
formula giving ``P_0`` from the state::

    P_0 = P_N + Σ_{i=1…N} (L_i t(θ_i) + Lh_i t(θ_{i−1}))

so Kanayama et al. (1990)'s law (:mod:`.kanayama`) on ``(Q, θ_0)`` commands ``(ω_0, v_0)``.
Driving forward the trailers' joint dynamics are stable and the chain settles on the
offtracking radii of the steady turn; reversing they are not (use the ``lqr`` stabiliser).
The reported errors are the tractor's. Gains ``kx``, ``ky``, ``ktheta`` as Kanayama's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..base import Controller
from .kanayama import KanayamaGains, robot_errors

__all__ = ["TrailerTractor", "tractor_pose"]


def tractor_pose(plant, x, pp):
    """``(x_Q, y_Q, θ_0)`` of the tractor's unicycle point from a chain state (jnp)."""
    import jax.numpy as jnp

    n = plant.n
    th = x[2:][::-1]                       # θ_0 … θ_N
    if n:
        c, s = jnp.cos(th), jnp.sin(th)
        px = x[0] + jnp.sum(pp.L * c[1:] + pp.Lh * c[:-1])
        py = x[1] + jnp.sum(pp.L * s[1:] + pp.Lh * s[:-1])
    else:
        px, py = x[0], x[1]
    return (px + pp.x_icr * jnp.cos(th[0]), py + pp.x_icr * jnp.sin(th[0]), th[0])


@dataclass(frozen=True)
class TrailerTractor(Controller):
    """Kanayama on a trailer chain's tractor (module docstring)."""

    name: ClassVar[str] = "trailer_tractor"
    description: ClassVar[str] = ("Kanayama tracking of a trailer chain's tractor (the "
                                  "trailers follow)")
    models: ClassVar[tuple[str, ...]] = ("trailers",)

    def default_params(self, plant):
        return KanayamaGains()

    def tracked_pose(self, plant, x, pp):
        return tractor_pose(plant, x, pp)

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        q = jnp.stack(tractor_pose(plant, x, pp))
        ex, ey, eth = robot_errors(q, ref)
        v = ref.v * jnp.cos(eth) + p.kx * ex
        w = ref.omega + ref.v * (p.ky * ey + p.ktheta * jnp.sin(eth))
        return jnp.stack([w, v])        # the chain's input order: (omega_0, v_0)
