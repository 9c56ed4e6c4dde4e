"""Unicycle: the kinematic model of a differential-drive robot at its axle midpoint.

``ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω`` (Guide 1's eq. 4), inputs ``v`` [m/s], ``omega`` [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from .base import Model

__all__ = ["Unicycle", "UnicycleParams"]


class UnicycleParams(eqx.Module):
    """The unicycle has no parameters."""


@dataclass(frozen=True)
class Unicycle(Model):
    """Unicycle model (see module docstring). State ``(x, y, theta)``; inputs ``(v, omega)``."""

    name: ClassVar[str] = "unicycle"
    description: ClassVar[str] = ("unicycle / differential drive kinematics; inputs v [m/s], "
                                  "omega [rad/s]")

    state_names = ("x", "y", "theta")
    state_units = ("m", "m", "rad")
    input_names = ("v", "omega")
    input_units = ("m/s", "rad/s")

    def default_params(self):
        return UnicycleParams()

    def rhs(self, t, x, u, params):
        import jax.numpy as jnp

        v, w = u[0], u[1]
        s, c = jnp.sin(x[2]), jnp.cos(x[2])
        return jnp.stack([v * c, v * s, w])
