"""Generic wheeled robot from a wheel table, driven by wheel spin rates and steering.

Forward kinematics (physics.md §1.3), evaluated from the same constraint rows as
:mod:`wmrsim.kinematics` (with ``jax.numpy``)::

    ξ̇_R = pinv([J1_d(β_s); C1(β_s)]) [J2_d φ̇_d; 0],      ξ̇_I = R(θ)ᵀ ξ̇_R

Inputs: one spin rate ``phi_dot_<wheel>`` [rad/s] per driven wheel, then per steering group
either the angle ``beta_<group>`` [rad] (``steering = "angle"``, default) or its rate
``beta_dot_<group>`` [rad/s] (``steering = "rate"``, the angles become states).
State: ``(x, y, theta)`` (+ ``beta_<group>`` with rate steering).
Derived: the robot-frame twist ``vx_R, vy_R, omega`` and ``residual``, the norm of the
least-squares residual [m/s]: zero when the commanded wheel speeds are consistent; a user who
commands inconsistent speeds sees it grow.

The wheel table numbers live in :class:`WheeledParams`, so robots of the same structure (wheel
types, driven flags, steering groups) share one compiled simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..errors import InputError
from ..kinematics.robot import Robot
from .base import Model

__all__ = ["WheeledRobot", "WheeledParams"]

STEERING_MODES = ("angle", "rate")


def _solve3(M, v):
    """Solve ``M x = v`` for one 3×3 matrix by cofactors (M well conditioned, e.g. AᵀA)."""
    import jax.numpy as jnp

    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    c10 = M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]
    c11 = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    c12 = M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]
    c20 = M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]
    c21 = M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]
    c22 = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
    adj = jnp.stack([jnp.stack([c00, c10, c20]), jnp.stack([c01, c11, c21]),
                     jnp.stack([c02, c12, c22])])
    return adj @ v / det


class WheeledParams(eqx.Module):
    """Wheel table columns, each (n_wheels,): ``alpha, beta, l, r, gamma`` (rad, rad, m, m, rad)."""

    alpha: ArrayLike
    beta: ArrayLike
    l: ArrayLike
    r: ArrayLike
    gamma: ArrayLike


@dataclass(frozen=True, eq=False)
class WheeledRobot(Model):
    """Kinematic model of a :class:`~wmrsim.robot.Robot` (see module docstring)."""

    robot: Robot
    steering: str = "angle"

    name: ClassVar[str] = "wheeled"
    description: ClassVar[str] = ("any wheel table; inputs phi_dot_<wheel> [rad/s] and "
                                  "steering beta_<group>")

    def __post_init__(self):
        if self.steering not in STEERING_MODES:
            raise InputError(f"steering = {self.steering!r}; expected one of "
                             f"{', '.join(STEERING_MODES)}", "steering")

    @property
    def steer_columns(self):
        return tuple(f"beta_{g}" for g in self._groups)

    # Structure only: robots differing in numbers compile once.
    def structure_key(self):
        r = self.robot
        groups = tuple((g.kind, g.wheels, r.value(g.wheelbase) if g.wheelbase else None)
                       for g in r.groups)
        return (tuple((w.kind, w.name, w.driven) for w in r.wheels), groups, self.steering)

    def __hash__(self):
        return hash(self.structure_key())

    def __eq__(self, other):
        return isinstance(other, WheeledRobot) and self.structure_key() == other.structure_key()

    @property
    def _groups(self):
        return self.robot.steering_names

    @property
    def state_names(self):
        extra = tuple(f"beta_{g}" for g in self._groups) if self.steering == "rate" else ()
        return ("x", "y", "theta") + extra

    @property
    def state_units(self):
        return ("m", "m", "rad") + ("rad",) * (len(self.state_names) - 3)

    @property
    def input_names(self):
        steer = tuple(("beta_" if self.steering == "angle" else "beta_dot_") + g
                      for g in self._groups)
        return tuple(f"phi_dot_{n}" for n in self.robot.driven_names) + steer

    @property
    def input_units(self):
        nd = len(self.robot.driven_names)
        return ("rad/s",) * nd + (("rad",) if self.steering == "angle" else ("rad/s",)) * len(
            self._groups)

    derived_names = ("vx_R", "vy_R", "omega", "residual")
    derived_units = ("m/s", "m/s", "rad/s", "m/s")

    def default_params(self):
        t = self.robot.table()
        return WheeledParams(*(np.array(t[k], dtype=float) for k in
                               ("alpha", "beta", "l", "r", "gamma")))

    def _twist(self, x, u, p):
        import jax.numpy as jnp

        from ..kinematics import constraints as kinematics

        nd = len(self.robot.driven_names)
        phi = u[:nd]
        if self.steering == "angle":
            steer = [u[nd + i] for i in range(len(self._groups))]
        else:
            steer = [x[3 + i] for i in range(len(self._groups))]
        tab = {"alpha": p.alpha, "beta": p.beta, "l": p.l, "r": p.r, "gamma": p.gamma}
        c = kinematics.constraint_matrices(self.robot, steer, xp=jnp, table=tab)
        idx = np.array([i for i, d in enumerate(c.driven) if d], dtype=int)
        A = jnp.concatenate([c.J1[idx], c.C1], axis=0)
        b = jnp.concatenate([c.J2[idx] * phi, jnp.zeros(c.C1.shape[0])])
        # Least squares via the normal equations: [J1_d; C1] has full column rank for every
        # layout that passes kinematics.check_layout (and it is cheaper and smoothly
        # differentiable, unlike an SVD-based pinv). The 3×3 solve is written out (Cramer's
        # rule on the symmetric positive definite AᵀA): a LAPACK call per right-hand-side
        # evaluation costs more than the arithmetic, and loading LAPACK adds ~0.3 s to start-up.
        xi = _solve3(A.T @ A, A.T @ b)
        return xi, jnp.linalg.norm(A @ xi - b)

    def rhs(self, t, x, u, p):
        import jax.numpy as jnp

        xi, _ = self._twist(x, u, p)
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        pose = jnp.stack([c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]])
        if self.steering == "rate":
            nd = len(self.robot.driven_names)
            return jnp.concatenate([pose, u[nd:]])
        return pose

    def derived(self, t, x, u, p):
        import jax.numpy as jnp

        xi, res = self._twist(x, u, p)
        return jnp.concatenate([xi, res[None]])

    def params_dict(self, params) -> dict:
        d = super().params_dict(params)
        d["wheels"] = [w.name for w in self.robot.wheels]
        return d
