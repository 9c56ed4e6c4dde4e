"""Bicycle / rear-drive tricycle reduced to the bicycle model (physics.md §1.4; Guide 1's
problem 1).

Reference point P at the rear-axle midpoint, front (steered) wheel at distance ``d`` ahead::

    ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω = v tan β_s / d

Inputs: rear speed ``v`` [m/s] and steering angle ``beta_s`` [rad] (positive = left).
Derived: ``omega`` and the wheel spin rates of the tricycle with half rear track ``b`` and wheel
radius ``r``: ``r φ̇_L = v − b ω``, ``r φ̇_R = v + b ω``, ``r φ̇_F = v / cos β_s``, exactly as the
inverse kinematics of the consistent wheel table gives them (tested). ``d``, ``b`` and ``r`` come
from a robot file with :func:`Bicycle.from_robot`, which checks the layout is car-like.

Note the labels: with α = π/2, l = +b the wheel sits on the +y (left) side; the model's
``phi_dot_L``/``phi_dot_R`` follow the rows of that table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ..errors import InputError, LayoutError
from .base import Model

__all__ = ["Bicycle", "BicycleParams"]


class BicycleParams(eqx.Module):
    """``d`` wheelbase [m] (> 0), ``b`` half rear track [m] (≥ 0), ``r`` wheel radius [m] (> 0)."""

    d: float = 1.0
    b: float = 0.0
    r: float = 0.1


@dataclass(frozen=True)
class Bicycle(Model):
    """Bicycle model (see module docstring)."""

    name: ClassVar[str] = "bicycle"
    description: ClassVar[str] = ("bicycle / rear-drive tricycle kinematics; inputs v [m/s], "
                                  "beta_s [rad]")
    default: BicycleParams = BicycleParams()

    state_names = ("x", "y", "theta")
    state_units = ("m", "m", "rad")
    input_names = ("v", "beta_s")
    input_units = ("m/s", "rad")
    derived_names = ("omega", "phi_dot_L", "phi_dot_R", "phi_dot_F")
    derived_units = ("rad/s", "rad/s", "rad/s", "rad/s")

    steer_columns: ClassVar[tuple[str, ...]] = ("beta_s",)

    def structure_key(self):
        return ("bicycle",)

    def __hash__(self):
        return hash(type(self))

    def __eq__(self, other):
        return type(other) is type(self)

    def default_params(self):
        return self.default

    def validate_params(self, p):
        if not float(p.d) > 0:
            raise InputError(f"d = {float(p.d)}; the wheelbase must be > 0 m", "params.d")
        if not float(p.b) >= 0:
            raise InputError(f"b = {float(p.b)}; the half track must be ≥ 0 m", "params.b")
        if not float(p.r) > 0:
            raise InputError(f"r = {float(p.r)}; the wheel radius must be > 0 m", "params.r")

    def rhs(self, t, x, u, p):
        import jax.numpy as jnp

        v, bs = u[0], u[1]
        return jnp.stack([v * jnp.cos(x[2]), v * jnp.sin(x[2]), v * jnp.tan(bs) / p.d])

    def derived(self, t, x, u, p):
        import jax.numpy as jnp

        v, bs = u[0], u[1]
        w = v * jnp.tan(bs) / p.d
        return jnp.stack([w, (v - p.b * w) / p.r, (v + p.b * w) / p.r, v / jnp.cos(bs) / p.r])

    @classmethod
    def from_robot(cls, robot) -> Bicycle:
        """Bicycle for a tricycle wheel table: checks class (1,1) and reads d, b, r.

        The table must have exactly one steered standard wheel (the front, at ``l = d`` on the
        body x axis) and fixed wheels on one axle through P (perpendicular to x). Otherwise a
        :class:`LayoutError` explains what the table is.
        """
        from ..kinematics import constraints as kinematics

        m = kinematics.check_layout(robot)
        if m.class_ != (1, 1):
            raise LayoutError(f"class {m.class_} ({m.name}); the bicycle model needs a car-like "
                              "(1, 1) layout", f"robot {robot.name!r}")
        steered = [i for i, w in enumerate(robot.wheels) if w.kind == "steered"]
        fixed = [i for i, w in enumerate(robot.wheels) if w.kind == "fixed"]
        if len(steered) != 1 or not fixed:
            raise LayoutError("the bicycle model needs one steered wheel and fixed rear wheels",
                              f"robot {robot.name!r}")
        pos = robot.positions()
        tab = robot.table()
        fx, fy = pos[steered[0]]
        if abs(fy) > 1e-9 * max(1.0, abs(fx)) or fx <= 0:
            raise LayoutError(f"the steered wheel is at ({fx:.4g}, {fy:.4g}) m; the bicycle model "
                              "needs it ahead of P on the body x axis", f"robot {robot.name!r}")
        for i in fixed:
            if abs(pos[i][0]) > 1e-9 * max(1.0, abs(fx)):
                raise LayoutError("the fixed wheels must be on the axle through P (x = 0)",
                                  f"robot {robot.name!r}")
        b = max(abs(pos[i][1]) for i in fixed)
        r = tab["r"][fixed[0]]
        _ = math  # keep import for docs
        return cls(BicycleParams(d=float(fx), b=float(b), r=float(r)))
