"""Viscous friction: ``F = μ v`` (linear, no internal state).

``μ`` [N s/m] ≥ 0. Steady state = the law itself. With equal torques τ per side on four
wheels of a skid-steer robot it gives the closed form
``v_x(t) = τ/(2 μ r) (1 − e^{−4 μ t / m})`` (docs/physics.md §3), which the tests check.

>>> import jax.numpy as jnp
>>> float(Viscous().force(jnp.array([2.0]), None, ViscousParams(mu=3.0))[0])
6.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .base import FrictionLaw, FrictionParams, check_nonneg

__all__ = ["Viscous", "ViscousParams"]


class ViscousParams(FrictionParams):
    """``mu`` [N s/m] ≥ 0: viscous coefficient (default 20, Guide 1's σ2)."""

    mu: float = 20.0
    units: ClassVar[dict[str, str]] = {"mu": "N s/m"}

    @classmethod
    def problems(cls, values):
        return super().problems(values) or check_nonneg(values, ("mu",))


@dataclass(frozen=True)
class Viscous(FrictionLaw):
    """``F = μ v`` (see module docstring)."""

    name: ClassVar[str] = "viscous"
    checks_batches: ClassVar[bool] = True    # elementwise checks only
    description: ClassVar[str] = "viscous F = mu v [mu: N s/m]"
    params_class: ClassVar[type] = ViscousParams

    def force(self, v, z, p):
        """``F = μ v``: ``v`` (k,) [m/s] → (k,) [N]."""
        return p.mu * v

    def steady_force(self, v, p):
        """``F_ss(v) = μ v`` [N]."""
        return p.mu * v
