"""Kanayama tracking of a trailer chain's tractor: the tractor follows the reference, the
trailers follow the tractor.

The tractor of the N-trailer model (:mod:`wmrsim.models.trailers`) is a unicycle at the
point ``Q = P_0 + x_ICR t(θ_0)`` (its axle midpoint for a wheeled tractor), with the chain
formula giving ``P_0`` from the state::

    P_0 = P_N + Σ_{i=1…N} (L_i t(θ_i) + Lh_i t(θ_{i−1}))

so Kanayama et al. (1990)'s law (:func:`.kanayama.kanayama_law`, ``|v_r|`` on the heading
term) on ``(Q, θ_0)`` commands ``(ω_0, v_0)``. Driving forward the trailers' joint dynamics
are stable and the chain settles on the offtracking radii of the steady turn. The reported
errors are the tractor's. Gains ``kx``, ``ky``, ``ktheta`` as Kanayama's.

Domain: forward driving only (``v_r ≥ 0``; ``v_r = 0`` past a finite reference's end, where
the tractor stops). Reversing, the trailers' joint angles are unstable whatever the tractor
does — a trailer pushed from its hitch jackknifes (the linearised joint ``β̇ = −(v/L) β`` for
``v < 0``) — so a reference that reverses at any time is refused before the run
(:meth:`TrailerTractor.check_reference`) with the controllers that can: ``trailer_path``
(the last trailer on the path) and ``lqr`` (a stabiliser about straight reversing). Plant:
``trailers``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ...errors import InputError
from ..base import Controller
from ._path import body_signs
from .kanayama import KanayamaGains, kanayama_law, robot_errors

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

    def tracked_pose(self, plant, x, plant_params):
        return tractor_pose(plant, x, plant_params)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        q = jnp.stack(tractor_pose(plant, x, plant_params))
        v, w = kanayama_law(*robot_errors(q, ref), ref, gains)
        return jnp.stack([w, v])        # the chain's input order: (omega_0, v_0)

    def check_reference(self, plant, gains, reference, where="controller.reference"):
        """Refuse a reference that reverses (module docstring)."""
        if plant.n and -1.0 in body_signs(reference):
            raise InputError("the 'trailer_tractor' controller drives forward only: its "
                             "reference reverses (negative speed, or gear = \"reverse\"), and "
                             "reversing trailers jackknife behind a tracked tractor; use "
                             "type = \"trailer_path\" (the last trailer follows the path, "
                             "options.v < 0 for reversing) or \"lqr\" (a stabiliser about "
                             "straight reversing)", where)
