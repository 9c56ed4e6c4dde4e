"""Coulomb friction, regularised: ``F = Fc tanh(v / v_eps)`` (no internal state).

The discontinuous ``Fc sgn(v)`` is replaced by a smooth ``tanh`` of width ``v_eps`` [m/s]:
``|F − Fc sgn(v)| ≤ 2 Fc e^{−2|v|/v_eps}``, so above a few ``v_eps`` the force is Coulomb's to
round-off, and at ``v = 0`` the slope is ``Fc / v_eps`` (a steep but finite viscous
coefficient: the regularisation cannot hold the robot still on a slope, and a small ``v_eps``
makes the equations stiff — ``solver = "auto"`` then picks the implicit solver).

``Fc`` [N] ≥ 0, ``v_eps`` [m/s] > 0 (default 1e-3).

>>> import jax.numpy as jnp
>>> round(float(Coulomb().force(jnp.array([1.0]), None, CoulombParams(Fc=2.0))[0]), 12)
2.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .base import FrictionLaw, FrictionParams, check_nonneg

__all__ = ["Coulomb", "CoulombParams"]


class CoulombParams(FrictionParams):
    """``Fc`` [N] ≥ 0 Coulomb level (default 0.28, Guide 1's); ``v_eps`` [m/s] > 0 width of
    the tanh regularisation (default 1e-3)."""

    Fc: float = 0.28
    v_eps: float = 1e-3
    units: ClassVar[dict[str, str]] = {"Fc": "N", "v_eps": "m/s"}

    @classmethod
    def problems(cls, values):
        return (super().problems(values) or check_nonneg(values, ("Fc",))
                or check_nonneg(values, ("v_eps",), strict=True))


@dataclass(frozen=True)
class Coulomb(FrictionLaw):
    """``F = Fc tanh(v / v_eps)`` (see module docstring)."""

    name: ClassVar[str] = "coulomb"
    checks_batches: ClassVar[bool] = True    # elementwise checks only
    description: ClassVar[str] = ("Coulomb regularised, F = Fc tanh(v / v_eps) [Fc: N, "
                                  "v_eps: m/s]")
    params_class: ClassVar[type] = CoulombParams

    def force(self, v, z, p):
        """``F = Fc tanh(v / v_eps)``: ``v`` (k,) [m/s] → (k,) [N]."""
        import jax.numpy as jnp

        return p.Fc * jnp.tanh(v / p.v_eps)

    def steady_force(self, v, p):
        """Same as :meth:`force` (static law)."""
        return self.force(v, None, p)
