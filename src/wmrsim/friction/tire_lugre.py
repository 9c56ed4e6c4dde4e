"""Normalised (tire) LuGre friction on the slip velocity (Canudas de Wit & Tsiotras 1999).

The lumped LuGre tire model: one bristle state ``z`` [m] per wheel, forces scaled by the
normal load ``F_n`` [N] (the model multiplies :meth:`TireLuGre.force`, a friction coefficient,
by ``F_n``)::

    ż = v − σ0 |v| z / g(v)
    F = F_n (σ0 z + σ1 ż + σ2 v)
    g(v) = μc + (μs − μc) exp(−|v / vs|^δ)        (δ = 1/2)

Here ``v`` is the contact's longitudinal slip velocity ``v_ix − r φ̇_i`` (contact point relative
to the ground), i.e. minus the ``v_r = r ω − v`` of the paper, so that, as for every law in
wmrsim, ``F`` is the resistive force and ``−F`` acts on the robot (traction when the wheel spins
faster than it rolls). It needs wheel-spin states and a wheel inertia ``J_w φ̇ = τ + r F``: it
comes with the ``skid_steer_slip`` model.

Units: ``sigma0`` [1/m] > 0, ``sigma1``, ``sigma2`` [s/m] ≥ 0, ``mu_c`` [–] > 0, ``mu_s`` ≥ μc,
``vs`` [m/s] > 0, ``vd`` [m/s] (only with velocity damping); δ = 1/2 is the law's
``delta`` field (structure, as for :class:`~wmrsim.friction.lugre.LuGre`). Defaults: the
published dry-asphalt set σ0 = 40, σ1 = 4.9487, σ2 = 0.0018, μc = 0.5, μs = 0.9, vs = 12.5
(docs/physics.md §4). Note that set does not satisfy the passivity condition
``σ1 < σ2 μc/(μs − μc)`` (4.95 vs 0.00225), and wmrsim says so with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .lugre import AbstractLuGre, LuGreLikeParams

__all__ = ["TireLuGre", "TireLuGreParams"]


class TireLuGreParams(LuGreLikeParams):
    """Normalised LuGre parameters (see the module docstring for units and defaults)."""

    sigma0: float = 40.0
    sigma1: float = 4.9487
    sigma2: float = 0.0018
    mu_c: float = 0.5
    mu_s: float = 0.9
    vs: float = 12.5
    vd: float = 0.1
    units: ClassVar[dict[str, str]] = {"sigma0": "1/m", "sigma1": "s/m", "sigma2": "s/m",
                                       "mu_c": "–", "mu_s": "–", "vs": "m/s", "vd": "m/s"}
    low: ClassVar[str] = "mu_c"
    high: ClassVar[str] = "mu_s"


@dataclass(frozen=True)
class TireLuGre(AbstractLuGre):
    """Normalised LuGre on the slip velocity (see module docstring). Same equations as
    :class:`~wmrsim.friction.lugre.LuGre` with μc, μs in place of Fc, Fs and the result a
    coefficient to multiply by the normal load."""

    name: ClassVar[str] = "tire_lugre"
    description: ClassVar[str] = ("normalised tire LuGre on the slip velocity (x normal "
                                  "load); skid_steer_slip only")
    params_class: ClassVar[type] = TireLuGreParams
    normalised: ClassVar[bool] = True
    needs_wheel_spin: ClassVar[bool] = True

    delta: float = 0.5
