"""World-frame pose feedback with inverse kinematics to wheel speeds, for omnidirectional
wheel tables.

For a robot of class (3, 0) (every twist admissible: Swedish or castor wheels, no steering
groups), Campion, Bastin & d'Andréa-Novel, "Structural properties and classification of
kinematic and dynamic models of wheeled mobile robots", *IEEE Trans. Robotics and
Automation* 12(1), 1996: the world-frame pose ``ξ = (x, y, θ)`` is fully actuated, so a
proportional law with the reference's velocity as feedforward makes each error decay as
``e^{−k t}``::

    ξ̇_d = ξ̇_r + K (ξ_r − ξ)     (K = diag(k_xy, k_xy, k_θ), heading error wrapped)
    ξ̇_R = R(θ)ᵀ ξ̇_d              (the robot-frame twist)
    φ̇_i = J1_i ξ̇_R / J2_i        (each driven wheel's rolling row: J1 φ̇-independent part,
                                  J2 = r_i; docs/physics.md §1.1)

with ``ξ̇_r = (v_r cos τ_r, v_r sin τ_r, ω_r)``, ``τ_r`` the path tangent and ``ω_r`` the
reference heading's rate (a spinning reference, :class:`~wmrsim.control.Reference`). Gains
``k_xy`` [1/s], ``k_theta`` [1/s]. Plant: the ``wheeled`` model of a class (3, 0) table driven
by wheel speeds, with no steering groups, whose driven wheels determine the twist
(:func:`wmrsim.control.drive.drive_class`). Either sign of ``v_r`` and ``v_r = 0`` (the law
does not divide by the speed).

Wheel-speed limits scale the whole command (:class:`wmrsim.control.drive.WheelSpeedController`):
the wheel speeds stay those of one twist ``s ξ̇_R`` (the wheels do not slip, the direction of
motion is kept) with the fastest wheel at its limit, instead of each wheel clipped (which,
with more driven wheels than the three degrees of freedom, gives speeds that no rigid motion
has).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx

from ...errors import InputError
from ..drive import WheelSpeedController, drive_class, wheel_speeds

__all__ = ["OmniPose", "OmniPoseGains"]


class OmniPoseGains(eqx.Module):
    """``k_xy`` [1/s], ``k_theta`` [1/s] (> 0)."""

    k_xy: float = 2.0
    k_theta: float = 2.0


@dataclass(frozen=True)
class OmniPose(WheelSpeedController):
    """Omnidirectional pose feedback + inverse kinematics (module docstring)."""

    name: ClassVar[str] = "omni_pose"
    description: ClassVar[str] = ("world-frame pose feedback + inverse kinematics to wheel "
                                  "speeds (omnidirectional wheel tables)")
    models: ClassVar[tuple[str, ...]] = ("wheeled",)

    def check(self, plant, where: str = "controller") -> None:
        super().check(plant, where)
        if drive_class(plant, self.name, f"{where}.type") != (3, 0):
            raise InputError(f"the robot {plant.robot.name!r} is not omnidirectional "
                             "(degree of mobility < 3): use a controller for its class (a "
                             "(2, 0) table takes the unicycle controllers: kanayama, "
                             "off_axle, pure_pursuit)", f"{where}.type")

    def default_params(self, plant):
        return OmniPoseGains()

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        eth = jnp.pi - jnp.mod(jnp.pi - (ref.theta - x[2]), 2 * jnp.pi)
        xd = ref.v * jnp.cos(ref.tangent) + gains.k_xy * (ref.x - x[0])
        yd = ref.v * jnp.sin(ref.tangent) + gains.k_xy * (ref.y - x[1])
        wd = ref.omega + gains.k_theta * eth
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        xi = jnp.stack([c * xd + s * yd, -s * xd + c * yd, wd])
        return wheel_speeds(plant, plant_params, xi)
