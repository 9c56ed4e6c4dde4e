"""Path following of a trailer chain's last trailer, forward or reversing: LQR on path-frame
errors about the straight line, with the steady turn of the path's curvature as feedforward.

The errors of the chain relative to the reference curve at the point nearest to the last
trailer's axle ``P_N`` (arc length ``s``, heading ``θ_p``, curvature ``κ``)::

    ξ = (e, ψ_N, ψ_{N−1}, …, ψ_0),   e = cross-track of P_N (left +),   ψ_i = wrap(θ_i − θ_p)

On a straight path driven at speed ``v`` these are the chain's own states ``(y_N, θ_N, …,
θ_0)`` about ``y = θ = 0``, so the LQR gain ``K`` (1, N + 2) is designed from the model's
linearisation there (``jax.jacfwd``; :mod:`.lqr`) with the tractor's turn rate as the input.
On a curve the chain's steady turn (all segments rotating about one centre at ``ω = v_N κ``,
``ρ_i = 1/R_i``; Altafini, "Some properties of the general n-trailer", *Int. J. Control*
74(4), 2001)::

    ρ_N = |κ|,   ρ_{i−1} = ρ_i / √(1 + (L_i² − Lh_i²) ρ_i²)
    β_i* = sgn κ · (atan(Lh_i ρ_{i−1}) + atan(L_i ρ_i)),   ψ_N* = 0,  ψ_{i−1}* = ψ_i* + β_i*
    ω_0* = v_N κ,   v_0* = v_N Π_i √(1 + (L_i² − Lh_i²) ρ_i²)

gives the feedforward, and the command is ``ω_0 = ω_0* − K (ξ − ξ*)``, ``v_0 = v_0*`` with
``v_N = v_r(t)`` the reference's speed (negative: reversing). Path following: the timing
along the path is not corrected. Options: ``v`` the design speed [m/s] (required; its sign
chooses forward or reversing gains), ``Q`` (N + 2 weights), ``R`` (one weight). Needs
``L_i > |Lh_i|`` and a skid tractor's ``x_icr`` is taken as part of ``Lh_1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ...errors import InputError, shown, suggest
from ..base import Controller

__all__ = ["TrailerPath", "TrailerPathGains", "steady_chain"]


class TrailerPathGains(eqx.Module):
    """``K`` (1, N + 2): the LQR gain on ``(e, ψ_N, …, ψ_0)``."""

    K: ArrayLike


def steady_chain(kappa, L, Lh):
    """``(β*, speed ratio)`` of the steady turn of curvature ``κ`` of the last trailer (module
    docstring): β* (N,) for joints 1…N, and ``v_0 / v_N`` (jnp)."""
    import jax.numpy as jnp

    n = L.shape[0]
    rho = jnp.abs(kappa)
    betas = []
    ratio = 1.0
    for i in range(n - 1, -1, -1):          # trailer i+1 (0-based i), from the last
        q = jnp.sqrt(1.0 + (L[i] ** 2 - Lh[i] ** 2) * rho**2)
        prev = rho / q
        betas.append(jnp.sign(kappa) * (jnp.arctan(Lh[i] * prev) + jnp.arctan(L[i] * rho)))
        ratio = ratio * q
        rho = prev
    return jnp.stack(betas[::-1]), ratio


@dataclass(frozen=True)
class TrailerPath(Controller):
    """Last-trailer path following (module docstring)."""

    name: ClassVar[str] = "trailer_path"
    description: ClassVar[str] = ("last-trailer path following, forward or reversing: LQR on "
                                  "path-frame errors + steady-turn feedforward (trailers)")
    models: ClassVar[tuple[str, ...]] = ("trailers",)
    path_following: ClassVar[bool] = True

    def default_params(self, plant):
        return TrailerPathGains(np.zeros((1, plant.n + 2)))

    def _lh(self, pp):
        import jax.numpy as jnp

        return jnp.asarray(pp.Lh).at[0].add(pp.x_icr)

    def command(self, plant, t, x, z, ref, p, pp):
        import jax.numpy as jnp

        curve = ref.path.curve
        rx, ry, rth, k = curve.at(curve.project(x[0], x[1]))
        e = -jnp.sin(rth) * (x[0] - rx) + jnp.cos(rth) * (x[1] - ry)
        psi = jnp.pi - jnp.mod(jnp.pi - (x[2:] - rth), 2 * jnp.pi)     # ψ_N … ψ_0
        L = jnp.asarray(pp.L)
        beta, ratio = steady_chain(k, L, self._lh(pp))
        # ψ*_N = 0, ψ*_{i−1} = ψ*_i + β*_i: cumulative sums from the last joint
        psi_star = jnp.concatenate([jnp.zeros(1), jnp.cumsum(beta[::-1])])
        xi = jnp.concatenate([e[None], psi])
        xi_star = jnp.concatenate([jnp.zeros(1), psi_star])
        w = ref.v * k - (p.K @ (xi - xi_star))[0]
        return jnp.stack([w, ref.v * ratio])

    @classmethod
    def build(cls, plant, plant_params, options, gains, where):
        allowed = ("v", "Q", "R")
        for k_ in options:
            if k_ not in allowed:
                raise InputError(f"unknown option {shown(k_)}{suggest(str(k_), allowed)} of "
                                 f"the 'trailer_path' controller; its options are: "
                                 f"{', '.join(allowed)}", f"{where}.{k_}")
        if plant.n < 1:
            raise InputError("the 'trailer_path' controller needs at least one trailer",
                             f"{where}.type")
        if "v" not in options:
            raise InputError("the 'trailer_path' controller needs v = the design speed "
                             "(m/s; negative: reversing)", f"{where}.v")
        if gains:
            raise InputError("the gain is designed from Q and R; give those, not gains",
                             f"{where}.gains")
        from ...expr import parse_quantity

        v = parse_quantity(options["v"], f"{where}.v").value
        if v == 0:
            raise InputError("v = 0: the chain cannot be steered standing still", f"{where}.v")
        L, Lh = np.asarray(plant_params.L, float), np.asarray(plant_params.Lh, float)
        if np.any(L <= np.abs(Lh)):
            raise InputError("needs params L_i > |Lh_i| for every trailer", f"{where}.type")
        from .lqr import _matrix, care_for, linearise

        k = plant.n + 2                                  # y_N, θ_N, …, θ_0
        idx = tuple(range(1, k + 1))
        x_op = np.zeros(len(plant.state_names))
        A, B, _fx = linearise(plant, plant_params, x_op, np.array([0.0, v]), idx)
        B = B[:, :1]                                     # ω_0 only: v_0 is the feedforward
        Qm = _matrix(options.get("Q", 1.0), k, f"{where}.Q")
        Rm = _matrix(options.get("R", 1.0), 1, f"{where}.R")
        if not Rm[0, 0] > 0:
            raise InputError("R must be > 0", f"{where}.R")
        K = np.linalg.solve(Rm, B.T @ care_for(plant, A, B, Qm, Rm, f"{where}.Q"))
        return cls(), TrailerPathGains(K)
