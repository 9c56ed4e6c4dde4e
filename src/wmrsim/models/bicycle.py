"""Bicycle / rear-drive tricycle reduced to the bicycle model (docs/physics.md §1.4; Guide 1's
problem 1).

Reference point P at the rear-axle midpoint, front (steered) wheel at distance ``d`` ahead::

    ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω = v tan β_s / d

Inputs: rear speed ``v`` [m/s] and steering angle ``beta_s`` [rad] (positive = left).
Derived: ``omega`` and the wheel spin rates of the tricycle with half rear track ``b`` and wheel
radius ``r``: ``r φ̇_L = v − b ω``, ``r φ̇_R = v + b ω``, ``r φ̇_F = v / cos β_s``, exactly as the
inverse kinematics of the consistent wheel table gives them (tested). ``d``, ``b`` and ``r`` come
from a robot file with :func:`Bicycle.from_robot`: a tricycle table, or a car with an
Ackermann front group (``d`` its wheelbase, ``phi_dot_F`` the virtual centre wheel); it checks
the layout is car-like and behaves as the bicycle (see there for what is assumed).

Note the labels: with α = π/2, l = +b the wheel sits on the +y (left) side; the model's
``phi_dot_L``/``phi_dot_R`` follow the rows of that table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np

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
    #: car-like controllers read the wheelbase from ``params.d``
    wheelbase_param: ClassVar[str] = "d"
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
        """The bicycle of a car-like wheel table: a tricycle, or a car with an Ackermann group.

        What is read, and what is assumed (each assumption is checked; otherwise a
        :class:`LayoutError` says what the table is):

        - the table is class (1, 1) (car-like) with exactly one steering group, and its fixed
          wheels lie on the axle through P (x = 0), symmetric about the body x axis
          (y = ±b, or one wheel at y = 0), all of radius ``r``: P is the rear-axle midpoint,
          ``b`` the half rear track, and ``phi_dot_L``/``phi_dot_R`` the wheels at y = +b/−b;
        - tricycle: the group is one steered wheel at ``(d, 0)``, ``d > 0``, of radius ``r``;
          ``beta_s`` is its steering angle and ``phi_dot_F`` its spin rate;
        - Ackermann: ``d`` is the group's wheelbase, the x of the virtual centre wheel whose
          angle is the group coordinate; ``beta_s`` is that angle and ``phi_dot_F`` the spin rate
          of the virtual wheel (radius ``r``), not of a real front wheel;
        - in both cases the table's admissible motion at zero and at a generic steering angle
          is the bicycle's, ``ξ̇_R ∝ (1, 0, tan β_s / d)`` (to 1e-9).
        """
        from ..kinematics import constraints as kinematics

        where = f"robot {robot.name!r}"
        m = kinematics.check_layout(robot)
        if m.class_ != (1, 1):
            raise LayoutError(f"class {m.class_} ({m.name}); the bicycle model needs a car-like "
                              "(1, 1) layout", where)
        if len(robot.groups) != 1:
            raise LayoutError(f"{len(robot.groups)} steering groups "
                              f"({', '.join(robot.steering_names)}); the bicycle model needs "
                              "one (a steered front wheel or an Ackermann group)", where)
        group = robot.groups[0]
        index = {w.name: i for i, w in enumerate(robot.wheels)}
        fixed = [i for i, w in enumerate(robot.wheels) if w.kind == "fixed"]
        if not fixed:
            raise LayoutError("the bicycle model needs fixed rear wheels", where)
        pos = robot.positions()
        tab = robot.table()
        if group.kind == "ackermann":
            d = robot.value(group.wheelbase, f"{where}: steering {group.name!r} wheelbase")
        else:
            if len(group.wheels) != 1:
                raise LayoutError(f"steering group {group.name!r} turns {len(group.wheels)} "
                                  "wheels by the same angle; the bicycle model needs one "
                                  "steered wheel or an Ackermann group", where)
            i = index[group.wheels[0]]
            fx, fy = pos[i]
            if abs(fy) > 1e-9 * max(1.0, abs(fx)) or fx <= 0:
                raise LayoutError(f"the steered wheel is at ({fx:.4g}, {fy:.4g}) m; the "
                                  "bicycle model needs it ahead of P on the body x axis", where)
            d = fx
            fixed_and_front = fixed + [i]
        scale = max(1.0, abs(d))
        for i in fixed:
            if abs(pos[i][0]) > 1e-9 * scale:
                raise LayoutError("the fixed wheels must be on the axle through P (x = 0)",
                                  where)
        b = max(abs(pos[i][1]) for i in fixed)
        if any(abs(abs(pos[i][1]) - b) > 1e-9 * scale for i in fixed):
            ys = ", ".join(f"{pos[i][1]:.4g}" for i in fixed)
            raise LayoutError(f"the fixed wheels are at y = {ys} m; the bicycle model needs "
                              "them symmetric about the body x axis (y = ±b)", where)
        radii = [tab["r"][i] for i in (fixed if group.kind == "ackermann" else fixed_and_front)]
        r = radii[0]
        if any(abs(ri - r) > 1e-12 * r for ri in radii):
            raise LayoutError(f"wheel radii {', '.join(f'{x:.4g}' for x in radii)} m; the "
                              "bicycle model has one radius r for its rear and front wheels",
                              where)
        for steer in (0.0, 0.3719):
            n = kinematics.mobility(robot, steer=[steer]).null_space[:, 0]
            want = np.array([1.0, 0.0, math.tan(steer) / d])
            if abs(n[0]) < 1e-9 or np.abs(n / n[0] - want).max() > 1e-9 * max(1.0, 1 / d):
                raise LayoutError(
                    f"at steering {steer:g} rad the table's admissible motion is a "
                    f"{kinematics.describe_motion(n)}, not the bicycle's (1, 0, tan(beta_s)/d) "
                    f"with d = {d:.4g} m (is the steered wheel's zero angle straight ahead?)",
                    where)
        return cls(BicycleParams(d=float(d), b=float(b), r=float(r)))
