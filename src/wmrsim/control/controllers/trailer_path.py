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

gives the feedforward. The chain's kinematics are linear in its speed (``ξ̇ = v A₁ ξ + B ω_0``
about the line: ``A = v A₁``, ``B`` the hitch's direct effect), so the feedback is scheduled on
the speed, ``ω_0 = ω_0* − (v_N / v_d) K (ξ − ξ*)``: at the design speed ``v_d`` it is the
design, at any speed of its sign the same path (the loop is the design's in arc length), and
at rest (``v_N = 0``) the tractor does not turn. ``v_0 = v_0*``, with ``v_N = v_r(t)`` the
reference's speed limited by the distance to the goal (:func:`._path.stop_speed`).

The path frame: the in-order, windowed nearest point of :mod:`._path` (the last trailer's
axle carries the progress state), ``θ_p`` the heading the chain should have there (``gear``
applied: ``τ + π`` for a chain reversing along points given in driving order) and ``κ`` the
body curvature. Path following: the timing along the path is not corrected.

Domain: the direction of travel of the design speed ``v`` only — its sign chooses forward or
reversing gains, and a reference whose body speed takes the other sign at any time is
refused before the run (:meth:`TrailerPath.check_reference`); ``v_r = 0`` stops the chain.
Options: ``v`` the design speed [m/s] (required, ≠ 0), ``Q`` (N + 2 weights), ``R`` (one
weight). Needs ``L_i > |Lh_i|`` and a skid tractor's ``x_icr`` is taken as part of ``Lh_1``.
Plant: ``trailers`` with at least one trailer. Gains (designed, not given): ``K``, ``v``;
the path followers' ``window``, ``k_progress``, ``a_stop``, ``k_stop`` keep their defaults.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ...errors import InputError, shown, suggest
from ._path import PATH_GAIN_RULES, PathFollower, body_signs, stop_speed

__all__ = ["TrailerPath", "TrailerPathGains", "steady_chain"]


class TrailerPathGains(eqx.Module):
    """``K`` (1, N + 2): the LQR gain on ``(e, ψ_N, …, ψ_0)``; ``v`` the design speed [m/s];
    the path followers' ``window`` [m], ``k_progress`` [1/s], ``a_stop`` [m/s²], ``k_stop``
    [1/s] (:mod:`._path`)."""

    K: ArrayLike
    v: float = 1.0
    window: float = 2.0
    k_progress: float = 5.0
    a_stop: float = 0.5
    k_stop: float = 1.0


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
class TrailerPath(PathFollower):
    """Last-trailer path following (module docstring)."""

    name: ClassVar[str] = "trailer_path"
    description: ClassVar[str] = ("last-trailer path following, forward or reversing: LQR on "
                                  "path-frame errors + steady-turn feedforward (trailers)")
    models: ClassVar[tuple[str, ...]] = ("trailers",)
    gain_rules: ClassVar[tuple] = (("v", lambda v: v != 0, "a design speed ≠ 0 m/s"),
                                   *PATH_GAIN_RULES)

    def check_reference(self, plant, gains, reference, where="controller.reference"):
        """Refuse a reference whose body speed takes the other sign than the design speed
        (module docstring)."""
        vd = np.asarray(gains.v, float)
        want = {float(v) for v in np.unique(np.sign(vd)) if v != 0}
        other = body_signs(reference) - want
        if other:
            way = "forward" if 1.0 in want else "reversing"
            raise InputError(f"the 'trailer_path' gains are designed for {way} driving "
                             f"(options.v = {vd.ravel()[0]:g} m/s) but the reference "
                             f"{'reverses' if -1.0 in other else 'drives forward'} (its speed "
                             "sign, or gear): give options.v the sign of the reference's "
                             "speed (negative for reversing), or a reference that keeps one "
                             "direction", where)

    def default_params(self, plant):
        return TrailerPathGains(np.zeros((1, plant.n + 2)))

    def _lh(self, pp):
        import jax.numpy as jnp

        return jnp.asarray(pp.Lh).at[0].add(pp.x_icr)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        s_near = self.nearest(plant, x, z, ref, gains, plant_params)
        r = ref.path.at_s(s_near)
        rth, k = r.theta, r.kappa
        e = -jnp.sin(rth) * (x[0] - r.x) + jnp.cos(rth) * (x[1] - r.y)
        psi = jnp.pi - jnp.mod(jnp.pi - (x[2:] - rth), 2 * jnp.pi)     # ψ_N … ψ_0
        L = jnp.asarray(plant_params.L)
        beta, ratio = steady_chain(k, L, self._lh(plant_params))
        # ψ*_N = 0, ψ*_{i−1} = ψ*_i + β*_i: cumulative sums from the last joint
        psi_star = jnp.concatenate([jnp.zeros(1), jnp.cumsum(beta[::-1])])
        xi = jnp.concatenate([e[None], psi])
        xi_star = jnp.concatenate([jnp.zeros(1), psi_star])
        vn = stop_speed(ref, s_near, gains)
        w = vn * k - (vn / gains.v) * (gains.K @ (xi - xi_star))[0]
        return jnp.stack([w, vn * ratio])

    @classmethod
    def build(cls, plant, plant_params, options, gains, where):
        allowed = ("v", "Q", "R")
        for k_ in options:
            if k_ not in allowed:
                raise InputError(f"unknown option {shown(k_)}{suggest(str(k_), allowed)} of "
                                 f"the 'trailer_path' controller; its options are: "
                                 f"{', '.join(allowed)}", f"{where}.{k_}")
        cls().check(plant, where)          # a chain, before anything reads its structure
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
        return cls(), TrailerPathGains(K, v)
