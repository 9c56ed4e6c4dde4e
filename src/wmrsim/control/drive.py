"""Wheel tables in the loop: body-level controllers driving a wheel table by its wheel speeds.

A ``wheeled`` plant driven by wheel speeds (``phi_dot_<wheel>``, ``drive = "wheels"``) of
class (2, 0) (differential) or (3, 0) (omnidirectional) is driven by any controller written
for the ``unicycle`` (Kanayama, off-axle, pure pursuit, …) through :class:`WheelDrive`, a
controller that wraps the unicycle controller rather than subclassing it:

* the inner controller sees a virtual :class:`~wmrsim.models.Unicycle` plant whose state is
  the pose of the table's *unicycle point* Q (below) and returns ``(v, ω)`` for Q;
* the wrapper turns ``(v, ω)`` into the robot-frame twist of the table's frame origin P,
  ``ξ̇_R``, and that into the driven wheels' speeds with each wheel's own rolling row
  (Siegwart & Nourbakhsh §3.2; docs/physics.md §1.1)::

      φ̇_i = J1_i ξ̇_R / J2_i        (J1_i the rolling row, J2_i = r_i, Swedish r_i cos γ_i)

  which is exact inverse kinematics: the twist is admissible (``C1 ξ̇_R = 0``), so the
  wheeled model's forward kinematics gives back ``ξ̇_R`` and the wheels roll without slipping.

The unicycle point of a (2, 0) table: the fixed wheels share one axle line (rank C1 = 1). With
``d`` the unit rolling direction of the first fixed wheel (``±(sin(α+β), −cos(α+β))``, the sign
giving it a positive body-x component, as :func:`~wmrsim.kinematics.constraints.rear_axle`)
and ``c`` its centre, Q is the foot of P on the axle, ``q = (c · d) d`` in the robot frame, and
the unicycle's heading is ``θ + ψ``, ``ψ = atan2(d_y, d_x)`` (0 for the usual table rolling
along body x). P moves with Q's velocity plus the rotation about Q::

    ξ̇_R = (v d_x + ω q_y,  v d_y − ω q_x,  ω)

so a table whose origin is 0.15 m ahead of the axle gets the origin's lateral speed
``0.15 ω``. For a (3, 0) table Q = P and ``ξ̇_R = (v, 0, ω)``. The wrapper answers every member
of the controller contract for the inner controller, one explicit member each (no attribute
forwarding): its states (``state_names``, ``state_rate``), its tracked pose (Q's, which the
loop reports), ``path_following``, ``nearest``, its gains and their rules.

Limits on the wheel speeds (:class:`WheelSpeedController`): clipping each wheel at its limit
would change the ratio of the wheel speeds, i.e. the curvature of the path (and, for a robot
with more driven wheels than degrees of freedom, make the speeds inconsistent, so the wheels
slip). Instead the whole command is scaled so that the wheel furthest beyond its limit is at
it::

    u = s c,   s = min(1, min_i { u_max,i / c_i  (c_i > u_max,i);  u_min,i / c_i  (c_i < u_min,i) })

so ``φ̇`` stays the image of one twist ``s ξ̇_R``: same curvature ``ω / v``, same direction of
travel, slower. Rate limits of a sampled loop scale the step the same way::

    u_k = u_{k−1} + q Δ,   Δ = sat(c_k) − u_{k−1},   q = min(1, min_i ρ_i T / |Δ_i|)

so the applied speeds move along the straight line from the held ones to the target in
wheel-speed space: they stay the image of a twist (no slip), the twist between the held and
the new one; its curvature during such a step lies between the two (it is not the target's).
The loop's ``<input>_cmd`` columns keep the unscaled speeds, so a scaled sample shows as
``cmd ≠ applied`` on every wheel and counts in the saturation report. Limits on a
uniformly-scaled wheel must be ``min < 0 < max`` (checked at build time).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError, shown
from .base import Controller

__all__ = ["WheelSpeedController", "WheelDrive", "wheel_speeds", "scale_into", "scale_step",
           "build_controller", "wheel_limits", "drive_class", "WHEELS_KEY", "LIMIT_RANGE",
           "in_limit_range"]

#: The ``limits`` / ``rate_limits`` key that sets every driven wheel of a wheel table at once.
WHEELS_KEY = "wheels"


# -- the mapping ---------------------------------------------------------------------------
def wheel_speeds(plant, pp, xi):
    """The driven wheels' spin rates (n_driven,) [rad/s] of ``plant`` (a ``wheeled`` model
    without steering groups) for the robot-frame twist ``xi = (ẋ_R, ẏ_R, ω)`` [m/s, m/s,
    rad/s] of its frame origin: ``φ̇_i = J1_i ξ̇_R / J2_i`` (module docstring), from the
    plant's parameters ``pp`` (traced values allowed: a sweep over the table's radii)."""
    import jax.numpy as jnp

    from ..kinematics.constraints import constraint_matrices

    m = constraint_matrices(plant.robot, [], xp=jnp, table=plant._table(pp))
    idx = np.array([i for i, d in enumerate(m.driven) if d], dtype=int)
    return (m.J1[idx] @ xi) / m.J2[idx]


def scale_into(cmd, lo, hi):
    """``s · cmd`` (n,) with the largest ``s ∈ [0, 1]`` that puts every entry within
    ``[lo, hi]`` (module docstring; ``lo < 0 < hi`` expected, ±inf: no limit). A final clip
    only removes round-off (so no entry exceeds its limit by an ulp)."""
    import jax.numpy as jnp

    big, small = cmd > hi, cmd < lo
    safe = jnp.where(big | small, cmd, 1.0)
    ratio = jnp.where(big, hi / safe, jnp.where(small, lo / safe, 1.0))
    s = jnp.clip(jnp.min(ratio), 0.0, 1.0)
    return jnp.clip(s * cmd, lo, hi)


def scale_step(held, target, step):
    """``held + q (target − held)`` (n,) with the largest ``q ∈ [0, 1]`` that keeps every
    entry's change within ``±step`` [unit] (inf: no limit); exactly ``target`` when no step is
    limited (module docstring)."""
    import jax.numpy as jnp

    d = target - held
    over = jnp.abs(d) > step
    safe = jnp.where(over, jnp.abs(d), 1.0)
    q = jnp.clip(jnp.min(jnp.where(over, step / safe, 1.0)), 0.0, 1.0)
    return jnp.where(q < 1.0, held + jnp.clip(q * d, -step, step), target)


class WheelSpeedController(Controller):
    """Base of the controllers whose command is the driven wheels' speeds of one body twist
    (:class:`WheelDrive`, ``omni_pose``): limits and rate limits scale the whole command
    (:func:`scale_into`, :func:`scale_step`) instead of clipping each wheel."""

    uniform_limits: ClassVar[bool] = True

    def limit(self, plant, cmd, u_min, u_max):
        return scale_into(cmd, u_min, u_max)

    def rate_step(self, plant, held, target, step):
        return scale_step(held, target, step)


# -- which tables ----------------------------------------------------------------------------
def drive_class(plant, controller_name: str, where: str) -> tuple[int, int]:
    """The Campion class ``(2, 0)`` or ``(3, 0)`` of ``plant``'s table, after checking that
    body inputs can be mapped to its wheel speeds; :class:`InputError` (naming
    ``where``) otherwise: body-driven tables, steering groups, other classes, driven wheels
    that do not determine the motion."""
    from ..kinematics.constraints import constraint_matrices, mobility, singular_wheels

    robot = plant.robot
    if plant.body:
        raise InputError(f"the {controller_name!r} controller drives a wheel table by its "
                         "wheel speeds (drive = \"wheels\"), not by body inputs", where)
    if robot.groups:
        raise InputError(
            f"robot {robot.name!r} has steering group(s) "
            f"{', '.join(robot.steering_names)}: the {controller_name!r} controller drives "
            "wheel tables of class (2, 0) (differential) or (3, 0) (omnidirectional) by "
            "their wheel speeds; a car-like (1, 1) table takes [options] drive = \"body\" "
            "and a car controller (pure_pursuit, stanley, rear_wheel)", where)
    m = mobility(robot)
    if m.class_ not in ((2, 0), (3, 0)) or not m.admissible:
        raise InputError(
            f"robot {robot.name!r} is class {m.class_} ({m.name}); the {controller_name!r} "
            "controller drives a wheel table of class (2, 0) (differential) or (3, 0) "
            "(omnidirectional) by its wheel speeds", where)
    bad = [w.name for w in robot.wheels if w.driven and w.kind not in ("fixed", "swedish")]
    c = constraint_matrices(robot)
    idx = np.array([i for i, d in enumerate(c.driven) if d], dtype=int)
    sing = singular_wheels(robot, c, idx)
    if bad or sing:
        raise InputError(f"robot {robot.name!r}: driven wheel(s) "
                         f"{', '.join(map(repr, bad)) or ', '.join(sing)} have no spin rate "
                         "that a body twist determines (only fixed and Swedish wheels with "
                         "r cos γ ≠ 0 can be driven here)", where)
    N = m.null_space
    J = c.J1[idx] @ N if idx.size else np.zeros((0, N.shape[1]))
    if idx.size == 0 or np.linalg.matrix_rank(J, tol=1e-9 * max(1.0, np.abs(J).max())) \
            < N.shape[1]:
        raise InputError(f"robot {robot.name!r}: the driven wheels "
                         f"({', '.join(robot.driven_names) or 'none'}) cannot produce all "
                         f"{N.shape[1]} admissible motions, so no wheel speeds give a "
                         "commanded twist", where)
    return m.class_


# -- the wrapper -----------------------------------------------------------------------------
@dataclass(frozen=True)
class WheelDrive(WheelSpeedController):
    """A unicycle controller ``inner`` driving a (2, 0) or (3, 0) wheel table by its wheel
    speeds (module docstring). ``omni``: the table is (3, 0) (the unicycle point is P);
    ``axle_wheel``: index of the fixed wheel whose axle carries the unicycle point of a (2, 0)
    table; ``axle_sign``: ±1, the sign turning that wheel's rolling direction forward. Build
    it with :meth:`around`. Its parameters are the inner controller's gains."""

    inner: Controller
    omni: bool = False
    axle_wheel: int = -1
    axle_sign: float = 1.0

    models: ClassVar[tuple[str, ...]] = ("wheeled",)

    # what the loop reads of a controller (the contract of wmrsim.control.base), answered
    # for the inner one: every member explicit, nothing forwarded (an option of the inner
    # controller is read from ``inner``)
    @property
    def name(self):
        return self.inner.name

    @property
    def description(self):
        return f"{self.inner.description}, mapped to a wheel table's wheel speeds"

    @property
    def path_following(self):
        return self.inner.path_following

    @property
    def gain_rules(self):
        return self.inner.gain_rules

    @property
    def virtual(self):
        """The plant the inner controller sees: a :class:`~wmrsim.models.Unicycle`."""
        from ..models.unicycle import Unicycle

        return Unicycle()

    @staticmethod
    def _virtual_params():
        from ..models.unicycle import UnicycleParams

        return UnicycleParams()

    def structure_key(self):
        return ("wheel_drive", type(self.inner).__name__, self.inner.structure_key(),
                self.omni, self.axle_wheel, self.axle_sign)

    # -- geometry ---------------------------------------------------------------------------
    def axle(self, pp):
        """``(q_x, q_y, d_x, d_y)``: the unicycle point Q in the robot frame [m] and the unit
        forward direction (module docstring), from the plant's parameters ``pp``."""
        import jax.numpy as jnp

        if self.omni:
            return 0.0, 0.0, 1.0, 0.0
        i = self.axle_wheel
        a, b, li = pp.alpha[i], pp.beta[i], pp.l[i]
        dx, dy = self.axle_sign * jnp.sin(a + b), -self.axle_sign * jnp.cos(a + b)
        along = li * (jnp.cos(a) * dx + jnp.sin(a) * dy)
        return along * dx, along * dy, dx, dy

    def unicycle_state(self, x, pp):
        """The virtual unicycle's state ``(x_Q, y_Q, θ + ψ)`` (3,) from the table's state
        ``x`` (its frame origin's pose)."""
        import jax.numpy as jnp

        qx, qy, dx, dy = self.axle(pp)
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        return jnp.stack([x[0] + c * qx - s * qy, x[1] + s * qx + c * qy,
                          x[2] + jnp.arctan2(dy, dx)])

    def twist(self, u, pp):
        """P's robot-frame twist ``ξ̇_R`` (3,) for the unicycle command ``u = (v, ω)`` of Q
        (module docstring)."""
        import jax.numpy as jnp

        qx, qy, dx, dy = self.axle(pp)
        v, w = u[0], u[1]
        return jnp.stack([v * dx + w * qy, v * dy - w * qx, w])

    # -- the controller contract ------------------------------------------------------------
    def check(self, plant, where: str = "controller") -> None:
        drive_class(plant, self.name, f"{where}.type")

    def state_names(self, plant):
        return self.inner.state_names(self.virtual)

    def state_units(self, plant):
        return self.inner.state_units(self.virtual)

    def default_params(self, plant):
        return self.inner.default_params(self.virtual)

    def validate_params(self, p) -> None:
        self.inner.validate_params(p)

    def command(self, plant, t, x, z, ref, gains, plant_params):
        """The driven wheels' speeds (n_driven,) [rad/s] for the inner controller's ``(v, ω)``
        at the unicycle point (module docstring)."""
        u = self.inner.command(self.virtual, t, self.unicycle_state(x, plant_params), z, ref,
                               gains, self._virtual_params())
        return wheel_speeds(plant, plant_params, self.twist(u, plant_params))

    def state_rate(self, plant, t, x, z, ref, gains, plant_params):
        return self.inner.state_rate(self.virtual, t, self.unicycle_state(x, plant_params), z,
                                     ref, gains, self._virtual_params())

    def estimator_states(self, plant):
        return self.inner.estimator_states(self.virtual)

    def check_reference(self, plant, gains, reference, where: str = "controller.reference"):
        self.inner.check_reference(self.virtual, gains, reference, where)

    def nearest(self, plant, x, z, ref, gains, plant_params):
        """The inner path follower's in-order nearest point [m] of Q (the unicycle point):
        :meth:`~wmrsim.control.controllers._path.PathFollower.nearest`."""
        return self.inner.nearest(self.virtual, self.unicycle_state(x, plant_params), z, ref,
                                  gains, self._virtual_params())

    def tracked_pose(self, plant, x, plant_params):
        """The inner controller's tracked pose of the virtual unicycle: Q's (module
        docstring)."""
        return self.inner.tracked_pose(self.virtual, self.unicycle_state(x, plant_params),
                                       self._virtual_params())

    @classmethod
    def wrap(cls, inner: Controller, plant, where: str = "controller") -> WheelDrive:
        """``inner`` (a unicycle controller instance) wrapped for the wheel table ``plant``
        (a :class:`~wmrsim.models.wheeled.WheeledRobot` driven by wheel speeds), after
        :func:`drive_class` accepted its table: the Python route, e.g.
        ``ClosedLoop(plant, WheelDrive.wrap(Kanayama(), plant))`` (the gains are the inner
        controller's, ``KanayamaGains``)."""
        from ..kinematics.constraints import _fixed_axle_sign

        if "unicycle" not in inner.models:
            raise InputError(f"the {inner.name!r} controller does not drive the unicycle, so "
                             "it cannot drive a wheel table through its unicycle point",
                             f"{where}.type")
        klass = drive_class(plant, inner.name, f"{where}.type")
        if klass == (3, 0):
            return cls(inner, omni=True)
        robot = plant.robot
        i = next(k for k, w in enumerate(robot.wheels) if w.kind == "fixed")
        return cls(inner, omni=False, axle_wheel=i, axle_sign=float(_fixed_axle_sign(robot, i)))

    @classmethod
    def around(cls, inner_cls, plant, plant_params, options: Mapping, gains: Mapping,
               where: str):
        """``(WheelDrive, gains)``: ``inner_cls`` built for the virtual unicycle (its options
        and gains as in :meth:`Controller.build`), wrapped for ``plant`` (:meth:`wrap`)."""
        from ..models.unicycle import Unicycle

        drive_class(plant, inner_cls.name, f"{where}.type")   # the table first
        virtual = Unicycle()
        inner, params = inner_cls.build(virtual, virtual.default_params(), options, gains,
                                        where)
        return cls.wrap(inner, plant, where), params


def wraps(cls, plant) -> bool:
    """True when ``cls`` (a controller class) drives ``plant`` through :class:`WheelDrive`: a
    unicycle controller on a ``wheeled`` plant driven by wheel speeds."""
    return (plant.name == "wheeled" and not plant.body and "unicycle" in cls.models
            and not issubclass(cls, WheelSpeedController))


def build_controller(cls, plant, plant_params, options: Mapping, gains: Mapping, where: str):
    """``(controller, gains)`` for ``plant`` from a ``[controller]`` table's class, options
    and gains: :meth:`WheelDrive.around` for a unicycle controller on a wheel table driven
    by wheel speeds (:func:`wraps`), else the class's own :meth:`Controller.build`."""
    if wraps(cls, plant):
        return WheelDrive.around(cls, plant, plant_params, options, gains, where)
    if (plant.name == "wheeled" and plant.body and "unicycle" in cls.models
            and "wheeled" not in cls.models):
        raise InputError(f"the {cls.name!r} controller drives the unicycle, or a (2, 0) / "
                         "(3, 0) wheel table by its wheel speeds (drive = \"wheels\"); a "
                         "car-like table driven by body inputs takes a car controller "
                         "(pure_pursuit, stanley, rear_wheel)", f"{where}.type")
    if (plant.name == "wheeled" and not plant.body and "wheeled" in cls.models
            and "unicycle" not in cls.models and not issubclass(cls, WheelSpeedController)
            and not plant.robot.groups):
        from ..kinematics.constraints import mobility

        klass = mobility(plant.robot).class_
        if klass in ((2, 0), (3, 0)):
            raise InputError(f"the {cls.name!r} controller drives car-like tables; robot "
                             f"{plant.robot.name!r} is class {klass}: it takes a unicycle "
                             "controller (kanayama, off_axle, pure_pursuit)"
                             + (" or omni_pose" if klass == (3, 0) else ""), f"{where}.type")
    return cls.build(plant, plant_params, options, gains, where)


# -- limits ----------------------------------------------------------------------------------
#: Magnitudes a limit or rate limit may have (besides 0 as one end of ``[min, max]``), in the
#: input's units: a bound of 1e-300 rad/s is no bound a robot has, and the reports that
#: divide by one (a steady turn's radius v/ω) would overflow; 1e9 is past any drive.
LIMIT_RANGE = (1e-9, 1e9)


def in_limit_range(b: float, v, where: str, zero: bool = False) -> float:
    """``b`` (the value of the TOML ``v`` at ``where``) if its magnitude is within
    :data:`LIMIT_RANGE` (or it is 0 and ``zero``); else an :class:`InputError` naming
    ``where``, the value and the range."""
    lo, hi = LIMIT_RANGE
    if not ((zero and b == 0) or lo <= abs(b) <= hi):
        raise InputError(f"{shown(v)}; expected a bound of magnitude {lo:g} to {hi:g}"
                         + (" (or 0)" if zero else ""), where)
    return b


def _bounds(v, where, rate=False):
    """``(min, max)`` of one limit value as :mod:`wmrsim.control.table` reads it: a bound
    ``b`` > 0 for ±b (a rate limit: ``b`` only), or ``[min, max]`` with min < max."""
    from ..expr import parse_quantity

    if not rate and isinstance(v, list | tuple):
        if len(v) != 2:
            raise InputError(f"{shown(v)}; expected [min, max] or a bound b (for ±b)", where)
        lo = in_limit_range(parse_quantity(v[0], f"{where}[0]").value, v[0], f"{where}[0]", True)
        hi = in_limit_range(parse_quantity(v[1], f"{where}[1]").value, v[1], f"{where}[1]", True)
        if not lo < hi:
            raise InputError(f"{shown(v)}; expected min < max", where)
        return lo, hi
    b = in_limit_range(parse_quantity(v, where, positive=True).value, v, where)
    return -b, b


def _expand(table, plant, where, rate=False):
    """``table`` with its ``wheels`` key replaced by one entry per driven wheel's input (its
    value checked first, so that an error names ``wheels``)."""
    if not isinstance(table, Mapping) or WHEELS_KEY not in table:
        return table
    if plant.name != "wheeled" or plant.body:
        raise InputError(f"{WHEELS_KEY} = {shown(table[WHEELS_KEY])}: this key sets the limit "
                         "of every driven wheel of a wheel table driven by wheel speeds "
                         "(model = \"wheeled\", drive = \"wheels\"); give each input instead",
                         f"{where}.{WHEELS_KEY}")
    ins = [f"phi_dot_{n}" for n in plant.robot.driven_names]
    both = [k for k in table if k in ins]
    if both:
        raise InputError(f"{WHEELS_KEY} sets every driven wheel ({', '.join(ins)}) and "
                         f"{', '.join(both)} is given too: give one or the other",
                         f"{where}.{both[0]}")
    _bounds(table[WHEELS_KEY], f"{where}.{WHEELS_KEY}", rate)
    out = {k: v for k, v in table.items() if k != WHEELS_KEY}
    out.update({k: table[WHEELS_KEY] for k in ins})
    return out


def wheel_limits(plant, controller, d: Mapping, where: str = "controller"):
    """``(limits, rate_limits)``: the ``[controller]`` table's ``limits`` and ``rate_limits``
    with a ``wheels = b`` key (or ``[min, max]``) expanded to every driven wheel's
    ``phi_dot_<wheel>`` (a wheel table driven by wheel speeds only; not together with a
    wheel's own key). For a controller whose limits scale the whole command
    (:class:`WheelSpeedController`) every limit must contain 0 strictly (``min < 0 < max``):
    :class:`InputError` otherwise."""
    lim = _expand(d.get("limits", {}), plant, f"{where}.limits")
    rate = _expand(d.get("rate_limits", {}), plant, f"{where}.rate_limits", rate=True)
    if getattr(controller, "uniform_limits", False) and isinstance(lim, Mapping):
        for n in plant.input_names:
            if n not in lim:
                continue
            key = WHEELS_KEY if WHEELS_KEY in d.get("limits", {}) else n
            lo, hi = _bounds(lim[n], f"{where}.limits.{key}")
            if not (lo < 0 < hi):
                raise InputError(
                    f"limits of {n}: [{lo:g}, {hi:g}]; the {controller.name!r} controller "
                    "scales the whole wheel-speed command into the limits (keeping the "
                    "curvature), which needs min < 0 < max", f"{where}.limits.{key}")
    return lim, rate
