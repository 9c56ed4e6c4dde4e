"""What a trajectory means in the robotics tools' terms: time stamps, frames, body twist, joints.

Every exporter (MCAP, rosbag2) takes a :class:`~wmrsim.sim.Trajectory` and a :class:`Layout`,
the description built here from the trajectory's model name and column names
(:func:`layout_for`), so that the files agree with each other:

* **time**: sample ``t_k`` [s] (simulation time from 0) → ``start_ns + ns(t_k)`` nanoseconds of
  ROS time, where ``ns(t)`` is ``t`` in nanoseconds rounded to the nearest integer (ties to
  even) computed exactly from the float's decimal value, never through a float product
  (:func:`stamps_ns`);
* **frames**: ``world`` → ``base_link`` (the model's reference point and heading), ``world`` →
  ``trailer_<i>`` (each trailer's axle midpoint and heading), ``base_link`` → ``wheel_<name>``
  (wheel centre, steering about z, spin about the axle y) where the model's parameters give the
  wheel positions — all in the plane ``z = 0``, rotations about ``z`` as the unit quaternion
  ``(0, 0, sin θ/2, cos θ/2)``;
* **twist** ``(v_x, v_y, ω)`` in ``base_link`` [m/s, m/s, rad/s]: the model's own speeds where
  it has them (:data:`TWISTS`), else finite differences of the pose (:func:`body_twist`);
* **joints**: wheel spin angles and rates, steering angles, trailer hitch angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from decimal import ROUND_HALF_EVEN, Decimal

import numpy as np

from ..errors import InputError

__all__ = ["Layout", "Joint", "Wheel", "TWISTS", "layout_for", "with_drawing", "stamps_ns",
           "check_times", "parse_start", "is_closed_loop", "as_applied", "command_twist",
           "reference_poses", "yaw_quaternion", "body_twist", "joint_values", "split_ns"]

#: The body twist ``(v_x, v_y, ω)`` of each model, by column name (``None``: zero by the
#: model's constraint). A model not listed here gets finite differences of its pose.
TWISTS: dict[str, tuple[str | None, str | None, str]] = {
    "unicycle": ("v", None, "omega"),
    "bicycle": ("v", None, "omega"),
    "wheeled": ("vx_R", "vy_R", "omega"),
    "skid_steer": ("vx", "vy", "omega"),
    "skid_steer_slip": ("vx", "vy", "omega"),
    "trailers": ("v_0", None, "omega_0"),
}


@dataclass(frozen=True)
class Joint:
    """A joint of ``sensor_msgs/JointState``: its name, the column of its position [rad]
    (``None``: integrated from the velocity, see :func:`joint_values`) and of its velocity
    [rad/s] (``None``: not known), and ``scale`` applied to the velocity column (e.g. ``1/r``
    for a wheel speed given as a surface speed in m/s)."""

    name: str
    position: str | None = None
    velocity: str | None = None
    scale: float = 1.0


@dataclass(frozen=True, eq=False)
class Wheel:
    """A wheel frame ``base_link → wheel_<name>``: pivot ``(x, y)`` [m] in the body frame, the
    joint of its spin and its plane heading ψ [rad] (the wheel frame's x axis, its rolling
    direction): ``psi0`` plus, if steered, the column ``steer`` — or, where given,
    ``headings`` (n,) per sample (from a :class:`~wmrsim.viz.draw.RobotDrawing`, which knows
    Ackermann couplings). A castor's centre sits ``offset`` [m] from the pivot along ψ."""

    name: str
    x: float
    y: float
    spin: str | None = None
    steer: str | None = None
    psi0: float = 0.0
    headings: np.ndarray | None = None
    offset: float = 0.0

    def heading(self, traj) -> np.ndarray:
        """ψ at every sample, (n,) [rad]."""
        if self.headings is not None:
            return np.asarray(self.headings, dtype=float)
        n = int(np.asarray(traj.t).shape[0])
        st = np.asarray(traj[self.steer], dtype=float) if self.steer else np.zeros(n)
        return self.psi0 + st


@dataclass(frozen=True)
class Layout:
    """How a trajectory maps onto frames, twist and joints (see module docstring).

    ``pose``: the columns ``(x, y, θ)`` of ``base_link`` in ``world``; ``twist``: the columns of
    ``(v_x, v_y, ω)`` (``None`` entries are zero) or ``None`` for finite differences;
    ``links``: ``(frame, (x, y, θ) columns)`` of further frames in ``world`` (trailers);
    ``joints``: the :class:`Joint` list; ``wheels``: the :class:`Wheel` frames.
    """

    pose: tuple[str, str, str]
    twist: tuple[str | None, str | None, str] | None = None
    links: tuple[tuple[str, tuple[str, str, str]], ...] = ()
    joints: tuple[Joint, ...] = ()
    wheels: tuple[Wheel, ...] = ()
    notes: tuple[str, ...] = field(default=())
    #: A closed loop's: the columns of the commanded body twist ``(v_x, v_y, ω)`` (the inputs
    #: as applied, or columns derived from them; ``None`` entries zero) for ``/cmd_vel``, the
    #: reference pose's columns ``(ref_x, ref_y, ref_theta)``, and the twist's source.
    command: tuple[str | None, str | None, str] | None = None
    reference: tuple[str, str, str] | None = None
    twist_from: str = ""

    @property
    def twist_source(self) -> str:
        """Where the twist comes from: ``"model"`` (the model's own speeds), ``"finite
        differences"``, or for a closed loop ``"applied command (closed loop: <columns>)"``
        (the inputs as applied, :func:`~wmrsim.control.closed_loop.output_trajectory`) or
        ``"model states (closed loop: <columns>)"``."""
        if self.twist_from:
            return self.twist_from
        return "model" if self.twist is not None else "finite differences"


def is_closed_loop(traj) -> bool:
    """Whether ``traj`` is a closed loop's (its parameters name a ``controller_type``, or it
    has the reference and error columns ``ref_x``, ``ref_y``, ``ref_theta``, ``e_cross``)."""
    params = traj.params if isinstance(traj.params, dict) else {}
    return "controller_type" in params or {"ref_x", "ref_y", "ref_theta", "e_cross"} <= set(
        traj.names)


def as_applied(traj):
    """A closed loop's raw trajectory (inputs ``<n>`` its feedforward, ``<n>_applied`` what
    the plant got) as a run writes it: the inputs as applied
    (:func:`wmrsim.control.closed_loop.output_trajectory`); any other trajectory as it is.
    Every exporter calls this first, so a trajectory straight from ``simulate`` exports the
    same as its run folder."""
    if any(f"{n}_applied" in traj.derived_names for n in traj.input_names):
        from ..control.closed_loop import output_trajectory

        return output_trajectory(traj)
    return traj


def _float(params: dict, key: str) -> float | None:
    try:
        v = float(np.asarray(params[key], dtype=float))
    except (KeyError, TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def layout_for(traj) -> Layout:
    """The :class:`Layout` of ``traj`` from its model name, column names and parameters.

    * ``unicycle``, ``bicycle``, ``wheeled``, ``skid_steer(_slip)``: ``base_link`` at
      ``(x, y, theta)``; ``trailers``: ``base_link`` is the tractor ``(x_0, y_0, theta_0)``
      and ``trailer_<i>`` each trailer ``(x_i, y_i, theta_i)``, with hitch joints
      ``hitch_<i>`` at ``beta_i``; any other model: ``(x, y, theta)`` if it has them.
    * Twist: :data:`TWISTS`, when every named column is present.
    * Joints: each ``phi_dot_<w>`` column is the spin rate of wheel ``<w>`` (its angle
      integrated); the skid-steer without slip spins at ``v_L/r`` (wheels 1, 2) and ``v_R/r``
      (3, 4); steering angles are the model's steering columns (``beta_s``, ``beta_<g>``,
      ``steer_<w>``), as joints ``steer_<name>`` (the bicycle's ``beta_s``: ``steer_F``).
    * Wheel frames: bicycle (``L``, ``R`` at ``(0, ±b)``, ``F`` at ``(d, 0)`` steered by
      ``beta_s``), skid-steer (1 ``(a, c)``, 2 ``(−b, c)``, 3 ``(−b, −c)``, 4 ``(a, −c)``).

    Raises :class:`InputError` when no pose columns are found.
    """
    traj = as_applied(traj)
    names = set(traj.names)
    model, params = traj.model, dict(traj.params or {})
    loop = is_closed_loop(traj)
    if loop and isinstance(params.get("plant"), dict):  # a closed loop's plant's numbers
        params = dict(params["plant"])
    notes: list[str] = []
    links: list = []
    joints: list[Joint] = []
    wheels: list[Wheel] = []
    if model == "trailers":
        pose = ("x_0", "y_0", "theta_0")
        i = 1
        while {f"x_{i}", f"y_{i}", f"theta_{i}"} <= names:
            links.append((f"trailer_{i}", (f"x_{i}", f"y_{i}", f"theta_{i}")))
            if f"beta_{i}" in names:
                joints.append(Joint(f"hitch_{i}", position=f"beta_{i}"))
            i += 1
    else:
        pose = ("x", "y", "theta")
    if not set(pose) <= names:
        raise InputError(f"the trajectory has no pose columns {', '.join(pose)} (columns: "
                         f"{', '.join(traj.names)}); expected a model with a planar pose",
                         f"model {model!r}")
    tw = TWISTS.get(model)
    if tw is not None and not all(c is None or c in names for c in tw):
        tw = None
    if tw is None:
        notes.append("twist from finite differences of the pose (second order, numpy.gradient)")
    if model != "trailers":
        spins = [c for c in traj.names if c.startswith("phi_dot_")]
        for c in spins:
            joints.append(Joint(f"wheel_{c[len('phi_dot_'):]}", velocity=c))
        if model == "skid_steer" and not spins and {"v_L", "v_R"} <= names:
            r = _float(params, "r")
            if r and r > 0:
                for i, side in ((1, "v_L"), (2, "v_L"), (3, "v_R"), (4, "v_R")):
                    joints.append(Joint(f"wheel_{i}", velocity=side, scale=1.0 / r))
        steer = [c for c in traj.names
                 if c == "beta_s" or c.startswith("steer_")
                 or (model == "wheeled" and c.startswith("beta_") and not
                     c.startswith("beta_dot_"))]
        for c in steer:
            nm = "F" if (model == "bicycle" and c == "beta_s") else \
                c.removeprefix("steer_").removeprefix("beta_")
            joints.append(Joint(f"steer_{nm}", position=c))
    jn = {j.name for j in joints}
    if model == "bicycle":
        d, b = _float(params, "d"), _float(params, "b")
        if d is not None and b is not None:
            for w, x, y, st in (("L", 0.0, b, None), ("R", 0.0, -b, None),
                                ("F", d, 0.0, "beta_s")):
                wheels.append(Wheel(w, x, y, f"wheel_{w}" if f"wheel_{w}" in jn else None,
                                    st if st in names else None))
    elif model in ("skid_steer", "skid_steer_slip"):
        a, b, c = (_float(params, k) for k in ("a", "b", "c"))
        if None not in (a, b, c):
            for i, (x, y) in enumerate(((a, c), (-b, c), (-b, -c), (a, -c)), start=1):
                wheels.append(Wheel(str(i), x, y, f"wheel_{i}" if f"wheel_{i}" in jn else None))
    command = reference = None
    twist_from = ""
    if loop:
        if {"ref_x", "ref_y", "ref_theta"} <= names:
            reference = ("ref_x", "ref_y", "ref_theta")
        if tw is not None:
            cols = ", ".join(c for c in tw if c is not None)
            states = set(traj.state_names)
            if any(c in states for c in tw if c is not None):
                twist_from = f"model states (closed loop: {cols})"
            else:
                command = tw
                twist_from = f"applied command (closed loop: {cols})"
    return Layout(pose, tw, tuple(links), tuple(joints), tuple(wheels), tuple(notes),
                  command, reference, twist_from)


def with_drawing(layout: Layout, traj, drawing, steer_columns=None) -> Layout:
    """``layout`` with its wheel frames taken from ``drawing`` (a
    :class:`~wmrsim.viz.draw.RobotDrawing`, e.g. ``wmrsim.scenario.run.drawing(scenario)``):
    one frame per wheel of the drawing, at its pivot, heading ψ per sample from the
    trajectory's steering columns (``steer_columns``, one per steering group, as the model's
    ``steer_columns``; default: the drawing's steering names;
    :func:`~wmrsim.viz.draw.wheel_steering_from_trajectory`), spinning by the joint
    ``wheel_<name>`` where the trajectory has that wheel's rate."""
    import dataclasses

    from ..viz.draw import wheel_steering_from_trajectory

    steer = wheel_steering_from_trajectory(drawing, traj, steer_columns)
    psi = drawing.wheel_headings(steer) if drawing.wheels else np.zeros((len(traj.t), 0))
    jn = {j.name for j in layout.joints}
    wheels = tuple(Wheel(w.name or str(i + 1), w.x, w.y,
                         f"wheel_{w.name}" if f"wheel_{w.name}" in jn else None,
                         headings=psi[:, i], offset=w.offset)
                   for i, w in enumerate(drawing.wheels))
    return dataclasses.replace(layout, wheels=wheels)


# -- time -----------------------------------------------------------------------------------

_NS = Decimal(10) ** 9


def parse_start(value, where: str = "argument start") -> int:
    """A start time as integer nanoseconds: an ``int`` is nanoseconds, a ``float``,
    ``Decimal`` or string is seconds (converted exactly, rounded to the nearest ns). Raises
    :class:`InputError` for a negative, non-finite or unreadable value (ROS time starts at 0)."""
    if isinstance(value, bool):
        raise InputError(f"{value!r}; expected a time in seconds ≥ 0", where)
    if isinstance(value, (int, np.integer)):
        ns = int(value)
    else:
        try:
            d = Decimal(str(value).strip()) if isinstance(value, str) else Decimal(value)
        except (ArithmeticError, ValueError, TypeError):
            raise InputError(f"{value!r}; expected a time in seconds ≥ 0, e.g. 1700000000.5",
                             where) from None
        if not d.is_finite():
            raise InputError(f"{value!r}; expected a finite time in seconds ≥ 0", where)
        ns = int((d * _NS).to_integral_value(ROUND_HALF_EVEN))
    if ns < 0:
        raise InputError(f"{value!r}; ROS time starts at 0, expected a start ≥ 0", where)
    return ns


def stamps_ns(t, start_ns: int = 0, max_sec: int = 2**31 - 1) -> list[int]:
    """ROS time stamps [ns] of the sample times ``t`` (n,) [s]: ``start_ns + round(t_k · 10⁹)``
    with the product taken exactly on the float's decimal value (``Decimal(float)``, no
    rounding before the final one to the nearest integer, ties to even). Python ints: exact
    past 2⁵³ ns (104 days). Raises :class:`InputError` for a non-finite or negative time, or
    a stamp whose seconds pass ``max_sec`` (ROS 2's ``builtin_interfaces/Time.sec`` is an
    int32: 2038-01-19; Foxglove's is a uint32).

    >>> stamps_ns([0.0, 0.05, 1.1], start_ns=parse_start("1700000000.000000001"))
    [1700000000000000001, 1700000000050000001, 1700000001100000001]
    """
    out = []
    for k, tk in enumerate(np.asarray(t, dtype=float).tolist()):
        if not math.isfinite(tk) or tk < 0:
            raise InputError(f"sample {k}: t = {tk!r}; expected finite times ≥ 0 s",
                             "column t")
        if tk > max_sec:
            raise InputError(f"sample {k}: t = {tk!r} s, past the largest time the format "
                             f"holds ({max_sec} s)", "column t")
        out.append(start_ns + int((Decimal(tk) * _NS).to_integral_value(ROUND_HALF_EVEN)))
    if out and out[-1] // 1_000_000_000 > max_sec:
        raise InputError(f"the last sample would be stamped {out[-1] // 1_000_000_000} s, past "
                         f"the largest time the format holds ({max_sec} s); choose an earlier "
                         "start", "argument start")
    return out


def check_times(t, where: str = "column t") -> None:
    """The one rule for sample times in every export: each finite and ≥ 0 s
    (:class:`InputError` naming ``where`` and the first sample that is not). Values of the
    other columns may be anything a float is: each format writes a non-finite value as its
    own missing value (MCAP JSON ``null``, NaN in CDR and NetCDF) and leaves a sample whose
    pose is not finite out of the pose messages (counted in the report's ``skipped``)."""
    a = np.asarray(t, dtype=float).reshape(-1)
    bad = np.flatnonzero(~np.isfinite(a) | (a < 0))
    if bad.size:
        k = int(bad[0])
        raise InputError(f"sample {k}: t = {float(a[k])!r}; expected finite times ≥ 0 s",
                         where)


def split_ns(ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a time in nanoseconds, ``0 ≤ nanosec < 10⁹``."""
    return divmod(int(ns), 1_000_000_000)


# -- geometry -------------------------------------------------------------------------------

def yaw_quaternion(theta) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w) = (0, 0, sin θ/2, cos θ/2)`` of rotations by ``θ`` [rad]
    about ``z``: (n,) → (n, 4).

    >>> yaw_quaternion([0.0, 3.141592653589793]).round(12).tolist()
    [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]]
    """
    h = 0.5 * np.asarray(theta, dtype=float)
    z = np.zeros_like(h)
    with np.errstate(invalid="ignore"):          # a stopped robot's inf: NaN, left out later
        return np.stack([z, z, np.sin(h), np.cos(h)], axis=-1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``(x, y, z, w)``, (..., 4) each."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def wheel_quaternion(steer, spin) -> np.ndarray:
    """Orientation of a wheel frame in ``base_link``: steering ``steer`` [rad] about z, then
    spin ``spin`` [rad] about the wheel's axle (its y axis): ``q_z(steer) ⊗ q_y(spin)``,
    (n,) each → (n, 4)."""
    s = 0.5 * np.asarray(spin, dtype=float)
    z = np.zeros_like(s)
    with np.errstate(invalid="ignore"):
        qy = np.stack([z, np.sin(s), z, np.cos(s)], axis=-1)
    return quat_mul(yaw_quaternion(steer), qy)


def _col(traj, name: str | None, n: int) -> np.ndarray:
    return np.zeros(n) if name is None else np.asarray(traj[name], dtype=float)


def body_twist(traj, layout: Layout) -> np.ndarray:
    """(n, 3) twist ``(v_x, v_y, ω)`` of ``base_link`` in its own frame [m/s, m/s, rad/s].

    From the model's columns (:attr:`Layout.twist`) where it has them; otherwise from the
    pose by finite differences — ``ẋ, ẏ, θ̇`` by ``numpy.gradient`` over ``t`` (second order
    inside, first order at the ends; θ unwrapped first), rotated into the body frame:
    ``v_x = cos θ ẋ + sin θ ẏ``, ``v_y = −sin θ ẋ + cos θ ẏ``, ``ω = θ̇``. With fewer than two
    samples the finite-difference twist is zero.
    """
    traj = as_applied(traj)
    n = int(np.asarray(traj.t).shape[0])
    if layout.twist is not None:
        return np.column_stack([_col(traj, c, n) for c in layout.twist])
    x, y, th = (np.asarray(traj[c], dtype=float) for c in layout.pose)
    if n < 2:
        return np.zeros((n, 3))
    t = np.asarray(traj.t, dtype=float)
    with np.errstate(invalid="ignore"):          # non-finite poses give NaN, left out later
        dx, dy, dth = (np.gradient(v, t) for v in (x, y, np.unwrap(th)))
        c, s = np.cos(th), np.sin(th)
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy, dth])


def command_twist(traj, layout: Layout) -> np.ndarray | None:
    """(n, 3) a closed loop's commanded body twist ``(v_x, v_y, ω)`` (:attr:`Layout.command`:
    the inputs as applied, or columns derived from them) [m/s, m/s, rad/s]; None without
    one."""
    if layout.command is None:
        return None
    traj = as_applied(traj)
    n = int(np.asarray(traj.t).shape[0])
    return np.column_stack([_col(traj, c, n) for c in layout.command])


def reference_poses(traj, layout: Layout) -> tuple[np.ndarray, np.ndarray] | None:
    """A closed loop's reference as ``(t, pose)``: the sample times (m,) [s] and the
    reference pose ``[ref_x, ref_y, ref_theta]`` (m, 3) at them (the samples where it is
    finite); None without reference columns."""
    if layout.reference is None:
        return None
    t = np.asarray(traj.t, dtype=float)
    pose = np.column_stack([np.asarray(traj[c], dtype=float) for c in layout.reference])
    ok = np.all(np.isfinite(pose), axis=1) & np.isfinite(t)
    return t[ok], pose[ok].reshape(-1, 3)


def joint_values(traj, joint: Joint) -> tuple[np.ndarray, np.ndarray]:
    """``(position, velocity)`` (n,) each of a joint [rad, rad/s]. A joint with no position
    column gets the trapezoid-rule integral of its velocity from 0 at the first sample (a
    wheel's spin angle, not the model's own state); a joint with no velocity column gets
    NaN velocities (JointState's "unknown")."""
    n = int(np.asarray(traj.t).shape[0])
    vel = (np.asarray(traj[joint.velocity], dtype=float) * joint.scale
           if joint.velocity is not None else np.full(n, np.nan))
    if joint.position is not None:
        return np.asarray(traj[joint.position], dtype=float), vel
    t = np.asarray(traj.t, dtype=float)
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(t))]) \
        if n else np.zeros(0)
    return pos, vel
