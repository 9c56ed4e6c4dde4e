"""Wheel speeds that follow a pose path, and an exact reconstruction check.

Each method first gives a world twist ξ̇_I per interval (or per point) at a heading θ, then the
wheel speeds by an inverse kinematics ``IK(θ, ξ̇_I)`` (docs/physics.md §1.3; Guide 1's eq. 13)::

    difference:       IK(θ_k, (P_{k+1} − P_k) / h_k),     h_k = t_{k+1} − t_k
    difference-mid:   same at the midpoint heading θ_k + Δθ_k/2
    difference-arc:   IK(θ_k + Δθ_k/2, [Δx_k/S_k, Δy_k/S_k, Δθ_k] / h_k),
                      S_k = sin(Δθ_k/2)/(Δθ_k/2)
    spline:           IK(θ(t), ξ̇_I(t)),  ξ̇_I from a C2 cubic spline of the unwrapped pose

with ``Δθ_k`` wrapped to (−π, π]. Two inverse kinematics (``ik``):

    rolling (default): φ̇_i = row_i · R(θ) ξ̇_I / (r_i cos γ_i)   for each driven wheel i
    pinv (Guide 1):    φ̇ = J_I(θ)# ξ̇_I,   J_I(θ) = R(θ)ᵀ J

``row_i`` is wheel i's rolling row (:func:`wmrsim.kinematics.constraint_matrices`), ``J`` the
forward Jacobian, ``#`` the pseudoinverse. ``method="difference", ik="pinv"`` is Guide 1's
eq. 13 exactly. ``rolling`` satisfies every driven wheel's rolling constraint by construction;
the pseudoinverse does not when the driven wheels have different effective radii ``r cos γ``
(it minimises ‖φ̇‖, not the slip at the rims): Guide 1's 5-wheel robot with radii
0.04/0.04/0.05/0.04/0.06 m on Guide 1's path violates rolling by up to 0.098 m/s with eq. 13.
Both are computed; :attr:`WheelSpeeds.rolling_violation` and :attr:`WheelSpeeds.ik_difference`
report the slip of the speeds used and the difference between the two. They agree to round-off
for an omnidirectional robot whose driven wheels share one effective radius (Guide 1's).

Why three difference rules: with piecewise-constant wheel speeds the robot-frame twist is
constant over an interval, so the robot moves on a circular arc and turns while it translates.
Eq. 13 rotates the chord into the robot frame with the heading at the *start* of the interval:
each step's displacement comes out turned by Δθ_k/2, and a path that spins while it translates
drifts sideways. The midpoint heading removes the sideways drift (each chord is only shortened
by the factor S_k), and ``difference-arc`` — the midpoint heading plus the chord/arc factor
1/S_k — makes the exact integration of the piecewise-constant speeds pass through every path
point (for robots whose driven wheels can produce the twist, e.g. omnidirectional ones, or a
differential robot on a circle with tangent heading).

Measured on Guide 1's path (2 m line in 20 points, θ: 0 → 2π, t_s = 0.5 s, Guide 1's
5-wheel omni robot), position error of the exact reconstruction at the path points
(:func:`reconstruct`, :func:`path_error`); the heading is exact (≤ 2e-15 rad) in every case:

====================  ========  ==============================================
method                hold      max position error at the path points
====================  ========  ==============================================
difference (eq. 13)   previous  0.330 m (at the end, sideways)
difference-mid        previous  9.1 mm = 2 m · (1 − S), S = sin(π/19)/(π/19)
difference-arc        previous  1.3e-15 m
spline                linear    18 mm (refine=8: 0.28 mm)
spline                previous  0.330 m (same values as eq. 13 on this path)
====================  ========  ==============================================

Path following here is for robots whose driven wheels set the twist (omnidirectional and
differential layouts). For a robot with steered wheels the steering values ``steer`` (one per
steering group, rad, constant) are only passed through to the Jacobian; the pseudoinverse then
gives the least-squares wheel speeds and :attr:`WheelSpeeds.residual` shows the part of the path
twist the robot cannot produce.

Example::

    >>> from wmrsim.kinematics import robot_from_dict
    >>> from wmrsim.inputs.paths import line
    >>> omni = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R",
    ...      "r": "r", "gamma": 0} for i in range(5)]})
    >>> path = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
    >>> ws = wheel_speeds(omni, path, "difference-arc")
    >>> path_error(path, reconstruct(omni, ws.t, ws.phi_dot, path.pose[0]))["max_position"] < 1e-12
    True
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import write_csv
from .._float64 import with_float64
from ..angles import wrap_angle
from ..errors import InputError, LayoutError, suggest
from ..kinematics.constraints import constraint_matrices, forward_jacobian, singular_wheels
from .paths import PosePath

__all__ = ["WheelSpeeds", "wheel_speeds", "wheel_speed_table", "write_wheel_speeds_csv",
           "reconstruct", "path_error", "METHODS", "IKS", "HOLDS"]

#: Wheel-speed methods of :func:`wheel_speeds`.
METHODS = ("difference", "difference-mid", "difference-arc", "spline")
#: Inverse kinematics of :func:`wheel_speeds`: each wheel's rolling row, or Guide 1's
#: pseudoinverse of the world Jacobian (eq. 13).
IKS = ("rolling", "pinv")
#: Interpolation rules of wheel-speed tables (as in :mod:`wmrsim.inputs.signals`).
HOLDS = ("previous", "linear")


def _sinc(u):
    """``sin(u)/u`` with the limit 1 at u = 0 (numpy's sinc is normalised by π)."""
    return np.sinc(np.asarray(u, dtype=float) / np.pi)



# -- wheel speeds ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class WheelSpeeds:
    """Driven-wheel spin rates that follow a path (result of :func:`wheel_speeds`).

    Attributes
    ----------
    t: (m,) times [s]. For the difference methods these are the path times and the speeds
        are one per interval; for ``spline`` the evaluation grid.
    phi_dot: (m−1, n_driven) interval values applied on ``[t_k, t_{k+1})`` (``hold =
        "previous"``), or (m, n_driven) values at ``t`` (``hold = "linear"``) [rad/s].
    names: column names ``phi_dot_<wheel name>``, one per driven wheel.
    method: the method used; ``hold``: the natural interpolation of the values.
    residual: (rows, 3) world twist the wheels cannot produce, ``ξ̇_I − J_I φ̇``
        [m/s, m/s, rad/s]: zero for omnidirectional robots, non-zero where a differential
        robot would have to slide sideways.
    steer: the steering values passed through (one per group, rad) or None.
    ik: the inverse kinematics used, ``"rolling"`` or ``"pinv"`` (Guide 1's eq. 13).
    rolling_violation: (rows, n_driven) slip at each driven wheel's rim, ``row_i · R(θ) ξ̇_I −
        r_i cos γ_i φ̇_i`` [m/s]: zero (round-off) for ``ik="rolling"``; or None.
    ik_difference: max |φ̇_rolling − φ̇_pinv| over rows and wheels [rad/s] (0 when they agree).
    """

    t: np.ndarray
    phi_dot: np.ndarray
    names: tuple[str, ...]
    method: str
    hold: str
    residual: np.ndarray
    steer: tuple[float, ...] | None = None
    ik: str = "rolling"
    rolling_violation: np.ndarray | None = None
    ik_difference: float = 0.0

    @property
    def max_rolling_violation(self) -> float:
        """max |:attr:`rolling_violation`| [m/s] (0.0 when not computed)."""
        v = self.rolling_violation
        return float(np.abs(v).max()) if v is not None and v.size else 0.0

    def ik_note(self) -> str | None:
        """A sentence when the speeds break a rolling constraint, or were computed by
        ``ik="pinv"`` and differ from ``"rolling"`` (beyond 1e-9 · max(1, max |φ̇|), in rad/s
        and m/s), else None — for summary lines and ``meta.json``."""
        scale = max(1.0, float(np.abs(self.phi_dot).max(initial=0.0)))
        slip = self.max_rolling_violation > 1e-9 * scale
        if not slip and (self.ik != "pinv" or self.ik_difference <= 1e-9 * scale):
            return None
        return (f"wheel speeds by ik = {self.ik!r} differ from ik = "
                f"{'rolling' if self.ik == 'pinv' else 'pinv'} by up to "
                f"{self.ik_difference:.3g} rad/s and violate the driven wheels' rolling "
                f"constraints by up to {self.max_rolling_violation:.3g} m/s")

    @property
    def units(self) -> tuple[str, ...]:
        return ("rad/s",) * len(self.names)

    def table(self, hold: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(t_rows (r,), values (r, n_driven))`` for an input table; see
        :func:`wheel_speed_table`."""
        return wheel_speed_table(self, hold)

    def to_csv(self, file: str | Path, hold: str | None = None) -> None:
        """Write :meth:`table` with :func:`write_wheel_speeds_csv`."""
        t, v = self.table(hold)
        write_wheel_speeds_csv(file, t, v, self.names)


def _jacobians(robot, steer):
    J = np.asarray(forward_jacobian(robot, steer), dtype=float)
    if J.shape[1] == 0:
        raise InputError("the robot has no driven wheel", "robot")
    return J


def _rolling_rows(robot, steer):
    """Rolling rows (n_driven, 3) and effective radii (n_driven,) [m] of the driven wheels."""
    c = constraint_matrices(robot, steer)
    d = np.flatnonzero(np.array(c.driven, dtype=bool))
    bad = singular_wheels(robot, c, d)
    if bad:
        raise LayoutError(f"driven wheel(s) {', '.join(bad)}: r cos gamma = 0, the rolling row "
                          "does not contain the spin, so no wheel speed follows from the path",
                          f"robot {robot.name!r}")
    return np.asarray(c.J1, dtype=float)[d], np.asarray(c.J2, dtype=float)[d]


def _inverse(robot, steer, J, theta, xi, ik):
    """Wheel speeds (m, n_driven) for world twists ``xi`` (m, 3) at headings ``theta`` (m,):
    returns ``(φ̇, residual (m, 3), rolling violation (m, n_driven), max |φ̇_rolling − φ̇_pinv|)``.
    """
    A, reff = _rolling_rows(robot, steer)
    JI = _world_jac(J, theta)
    c, s = np.cos(theta), np.sin(theta)
    xr = np.column_stack([c * xi[:, 0] + s * xi[:, 1], -s * xi[:, 0] + c * xi[:, 1], xi[:, 2]])
    phi_roll = (xr @ A.T) / reff
    phi_pinv = np.einsum("kij,kj->ki", np.linalg.pinv(JI), xi)
    phi = phi_roll if ik == "rolling" else phi_pinv
    res = xi - np.einsum("kij,kj->ki", JI, phi)
    viol = xr @ A.T - reff * phi
    diff = float(np.abs(phi_roll - phi_pinv).max(initial=0.0))
    return phi, res, viol, diff


def _world_jac(J: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Stacked ``J_I(θ) = R(θ)ᵀ J`` (m, 3, n_driven) — :func:`kinematics.world_jacobian`."""
    c, s = np.cos(theta), np.sin(theta)
    RT = np.zeros(theta.shape + (3, 3))
    RT[:, 0, 0], RT[:, 0, 1], RT[:, 1, 0], RT[:, 1, 1], RT[:, 2, 2] = c, -s, s, c, 1.0
    return RT @ J


def wheel_speeds(robot, path: PosePath, method: str = "difference", steer=None,
                 refine: int = 1, ik: str = "rolling") -> WheelSpeeds:
    """Driven-wheel spin rates [rad/s] that make ``robot`` follow ``path``.

    Inverse kinematics ``IK(θ, ξ̇_I)`` (``ik``): ``"rolling"`` (default) ``φ̇_i = row_i · R(θ)
    ξ̇_I / (r_i cos γ_i)`` for each driven wheel i — every rolling constraint holds; ``"pinv"``
    (Guide 1's eq. 13) ``φ̇ = J_I(θ)# ξ̇_I``. Below, ``J_I(θ)#`` stands for the chosen IK.

    Methods (``J_I(θ) = R(θ)ᵀ J`` is the world Jacobian, ``#`` the pseudoinverse, ``h_k =
    t_{k+1} − t_k``, ``Δθ_k`` wrapped to (−π, π]):

    * ``"difference"`` (default; with ``ik="pinv"`` Guide 1's eq. 13 exactly):
      ``φ̇_k = J_I(θ_k)# (P_{k+1} − P_k)/h_k``, k = 0..n−2, applied on ``[t_k, t_{k+1})``;
    * ``"difference-mid"``: same with the midpoint heading ``θ_k + Δθ_k/2``;
    * ``"difference-arc"``: midpoint heading and chord/arc factor, ``φ̇_k = J_I(θ_k +
      Δθ_k/2)# [Δx_k/S_k, Δy_k/S_k, Δθ_k]/h_k`` with ``S_k = sin(Δθ_k/2)/(Δθ_k/2)``: the exact
      motion under these constant speeds is the arc through P_k and P_{k+1};
    * ``"spline"``: ``φ̇(t) = J_I(θ(t))# ξ̇_I(t)`` with ``ξ(t)`` the C2 (natural) cubic spline
      of the pose, heading unwrapped first (``interpax``, ``"cubic2"``), at the sample times —
      or ``refine`` points per interval. Values at points (``hold = "linear"``).

    Parameters
    ----------
    robot: :class:`wmrsim.robot.Robot`. ``path``: :class:`PosePath` (n samples).
    steer: steering values, one per steering group [rad], constant (see module doc).
    refine: spline only: evaluation points per interval (grid of ``(n−1)·refine + 1`` times).
    ik: ``"rolling"`` or ``"pinv"`` (above). A driven wheel with ``r cos γ = 0`` is a
    :class:`~wmrsim.errors.LayoutError`.

    Returns a :class:`WheelSpeeds` (``t`` (m,), ``phi_dot`` (m−1 or m, n_driven)), with the
    rolling violation of the speeds and their difference to the other IK.

    >>> from wmrsim.kinematics import robot_from_dict
    >>> omni = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R",
    ...      "r": "r", "gamma": 0} for i in range(5)]})
    >>> from wmrsim.inputs.paths import line
    >>> ws = wheel_speeds(omni, line((0, 0), (0.08, 0), n=3, ts=1.0, heading=0.0))
    >>> ws.phi_dot.shape, ws.names[0], (ws.phi_dot[0].round(4) + 0.0).tolist()
    ((2, 5), 'phi_dot_1', [0.0, 0.9511, 0.5878, -0.5878, -0.9511])
    """
    if not isinstance(path, PosePath):
        raise InputError(f"expected a PosePath, got {type(path).__name__}", "path")
    if method not in METHODS:
        raise InputError(f"method = {method!r}{suggest(str(method), METHODS)}; expected one of "
                         f"{', '.join(METHODS)}", "method")
    if isinstance(refine, bool) or not isinstance(refine, numbers.Integral) or refine < 1:
        raise InputError(f"got {refine!r}; expected an integer ≥ 1", "refine")
    if refine != 1 and method != "spline":
        raise InputError("refine applies to method 'spline' only", "refine")
    if ik not in IKS:
        raise InputError(f"ik = {ik!r}{suggest(str(ik), IKS)}; expected one of "
                         f"{', '.join(IKS)}", "ik")
    J = _jacobians(robot, steer)
    names = tuple(f"phi_dot_{n}" for n in robot.driven_names)
    steer_t = None if steer is None else tuple(float(s) for s in steer)
    if method == "spline":
        t, theta, xi = _spline_rates(path, int(refine))
        phi, res, viol, diff = _inverse(robot, steer, J, theta, xi, ik)
        return WheelSpeeds(t, phi, names, method, "linear", res, steer_t, ik, viol, diff)
    P = path.pose
    h = np.diff(path.t)
    d = np.diff(P, axis=0)
    d[:, 2] = wrap_angle(d[:, 2])
    theta = P[:-1, 2] if method == "difference" else P[:-1, 2] + d[:, 2] / 2
    if method == "difference-arc":
        d[:, :2] /= _sinc(d[:, 2] / 2)[:, None]
    xi = d / h[:, None]
    phi, res, viol, diff = _inverse(robot, steer, J, theta, xi, ik)
    return WheelSpeeds(path.t.copy(), phi, names, method, "previous", res, steer_t, ik, viol,
                       diff)


@with_float64
def _spline_rates(path: PosePath, refine: int):
    """(t (m,), θ (m,), ξ̇_I (m, 3)) from a natural cubic spline of the unwrapped pose."""
    import interpax
    import jax.numpy as jnp

    up = path.unwrapped()
    t = path.t
    if refine > 1:
        frac = np.arange(refine) / refine
        tq = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    else:
        tq = t.copy()
    x, f = jnp.asarray(t), jnp.asarray(up.pose)
    rate = np.asarray(interpax.interp1d(jnp.asarray(tq), x, f, method="cubic2", derivative=1))
    if refine > 1:
        theta = np.asarray(interpax.interp1d(jnp.asarray(tq), x, f[:, 2], method="cubic2"))
    else:
        theta = up.theta.copy()
    return tq, theta, rate


def wheel_speed_table(speeds: WheelSpeeds, hold: str | None = None):
    """Rows ``(t (r,), values (r, n_driven))`` [s, rad/s] for a simulation input table.

    ``hold`` (default ``speeds.hold``) is the table's interpolation (:mod:`wmrsim.inputs`):

    * ``"previous"`` with interval values (difference methods): ``(t_k, φ̇_k)`` for
      k = 0..n−2 plus a last row ``(t_{n−1}, φ̇_{n−2})``, so the table covers the whole path;
    * point values (spline): ``(t_k, φ̇(t_k))`` as they are, for ``"previous"`` or ``"linear"``.

    Interval values with ``"linear"`` raise :class:`InputError`: they are piecewise constant by
    construction (eq. 13), and a linear ramp between them would follow a different path.

    >>> ws = WheelSpeeds(np.array([0.0, 1.0, 2.0]), np.array([[1.0], [2.0]]), ("phi_dot_a",),
    ...                  "difference", "previous", np.zeros((2, 3)))
    >>> [a.tolist() for a in wheel_speed_table(ws)]
    [[0.0, 1.0, 2.0], [[1.0], [2.0], [2.0]]]
    """
    hold = speeds.hold if hold is None else hold
    if hold not in HOLDS:
        raise InputError(f"hold = {hold!r}{suggest(str(hold), HOLDS)}; expected one of "
                         f"{', '.join(HOLDS)}", "hold")
    t, v = speeds.t, speeds.phi_dot
    if v.shape[0] == t.shape[0] - 1:
        if hold != "previous":
            raise InputError(f"{speeds.method!r} speeds are piecewise constant (one value per "
                             "interval); use hold = 'previous'", "hold")
        return t.copy(), np.vstack([v, v[-1:]])
    return t.copy(), v.copy()


def write_wheel_speeds_csv(file: str | Path, t, speeds, names) -> None:
    """Write wheel speeds atomically as CSV: header ``t,phi_dot_<name>,...`` [s, rad/s].

    ``t`` (r,), ``speeds`` (r, n_driven), ``names`` one per column: wheel names or column
    names (a name not starting with ``phi_dot_`` gets that prefix).

    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "w.csv")
    >>> write_wheel_speeds_csv(f, [0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]], ["1", "2"])
    >>> open(f).read().splitlines()[0]
    't,phi_dot_1,phi_dot_2'
    """
    t = np.asarray(t, dtype=float)
    v = np.asarray(speeds, dtype=float)
    names = [str(n) for n in names]
    if t.ndim != 1:
        raise InputError(f"expected shape (r,), got {t.shape}", "t")
    if v.ndim != 2 or v.shape != (t.shape[0], len(names)):
        raise InputError(f"expected shape ({t.shape[0]}, {len(names)}) = (len(t), len(names)), "
                         f"got {v.shape}", "speeds")
    cols = [n if n.startswith("phi_dot_") else f"phi_dot_{n}" for n in names]
    write_csv(file, ["t", *cols], np.column_stack([t, v]))


# -- reconstruction --------------------------------------------------------------------------
_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)


def reconstruct(robot, t, speeds, pose0, steer=None, hold: str = "previous") -> PosePath:
    """Integrate the forward kinematics exactly for tabulated wheel speeds → :class:`PosePath`.

    ``hold = "previous"``: on ``[t_k, t_{k+1})`` the spin rates are ``speeds[k]``, so the
    robot-frame twist ``(v_x, v_y, ω) = J φ̇_k`` is constant and the motion is an exact arc::

        θ_{k+1} = θ_k + ω h,     (h = t_{k+1} − t_k, φ = ω h, S(u) = sin(u)/u)
        Δp = R(θ_k)ᵀ [v_x sin φ/ω − v_y (1 − cos φ)/ω,  v_x (1 − cos φ)/ω + v_y sin φ/ω]
           = h S(φ/2) Rot(θ_k + φ/2) (v_x, v_y)         (the numerically safe form used)

    which tends to ``h Rot(θ_k)(v_x, v_y)`` as ω → 0. ``speeds`` has m−1 rows (one per
    interval) or m rows (the last is then not used).

    ``hold = "linear"``: the speeds (m rows) are interpolated linearly in time, so the twist is
    linear, θ is integrated exactly (a quadratic) and the position by 10-point Gauss–Legendre
    quadrature on sub-intervals of at most 0.25 rad of turning (error at round-off level).

    Parameters: ``t`` (m,) [s]; ``speeds`` [rad/s] as above (n_driven columns); ``pose0`` (3,)
    initial ``[X, Y, θ]``; ``steer`` steering values (one per group, rad, constant).

    >>> from wmrsim.kinematics import robot_from_dict
    >>> omni = robot_from_dict({"parameters": {"R": 0.2, "r": 0.04}, "wheels": [
    ...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "l": "R",
    ...      "r": "r", "gamma": 0} for i in range(5)]})
    >>> from wmrsim.inputs.paths import line
    >>> path = line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})
    >>> ws = wheel_speeds(omni, path, "difference-arc")
    >>> back = reconstruct(omni, ws.t, ws.phi_dot, path.pose[0])
    >>> path_error(path, back)["max_position"] < 1e-12
    True
    """
    if hold not in HOLDS:
        raise InputError(f"hold = {hold!r}{suggest(str(hold), HOLDS)}; expected one of "
                         f"{', '.join(HOLDS)}", "hold")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2 or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise InputError("expected (m,) finite, strictly increasing times, m ≥ 2", "t")
    J = _jacobians(robot, steer)
    v = np.asarray(speeds, dtype=float)
    m = t.shape[0]
    rows = (m - 1, m) if hold == "previous" else (m,)
    if v.ndim != 2 or v.shape[1] != J.shape[1] or v.shape[0] not in rows:
        exp = " or ".join(f"({r}, {J.shape[1]})" for r in rows)
        raise InputError(f"expected shape {exp} for {m} times, {J.shape[1]} driven wheels and "
                         f"hold {hold!r}; got {v.shape}", "speeds")
    if not np.isfinite(v).all():
        raise InputError("speeds must be finite", "speeds")
    p0 = np.asarray(pose0, dtype=float)
    if p0.shape != (3,) or not np.isfinite(p0).all():
        raise InputError(f"expected a finite [X, Y, theta], got {pose0!r}", "pose0")
    h = np.diff(t)
    nu = v @ J.T  # robot-frame twists (rows, 3)
    if hold == "previous":
        nu = nu[: m - 1]
        phi = nu[:, 2] * h
        theta = p0[2] + np.concatenate([[0.0], np.cumsum(phi)])
        ang = theta[:-1] + phi / 2
        scale = h * _sinc(phi / 2)
        c, s = np.cos(ang), np.sin(ang)
        dx = scale * (c * nu[:, 0] - s * nu[:, 1])
        dy = scale * (s * nu[:, 0] + c * nu[:, 1])
    else:
        w0, w1 = nu[:-1, 2], nu[1:, 2]
        dtheta = (w0 + w1) / 2 * h
        theta = p0[2] + np.concatenate([[0.0], np.cumsum(dtheta)])
        turn = np.abs(w0) * h + np.abs(w1) * h
        nsub = max(1, int(np.ceil(turn.max(initial=0.0) / 0.25)))
        # quadrature nodes u ∈ (0, 1) on nsub equal sub-intervals
        u = ((np.arange(nsub)[:, None] + (_GL_X[None, :] + 1) / 2) / nsub).ravel()
        wq = np.tile(_GL_W / 2, nsub) / nsub
        U = u[None, :]
        th = theta[:-1, None] + h[:, None] * (w0[:, None] * U + (w1 - w0)[:, None] * U**2 / 2)
        vx = nu[:-1, 0, None] + (nu[1:, 0] - nu[:-1, 0])[:, None] * U
        vy = nu[:-1, 1, None] + (nu[1:, 1] - nu[:-1, 1])[:, None] * U
        c, s = np.cos(th), np.sin(th)
        dx = h * ((c * vx - s * vy) @ wq)
        dy = h * ((s * vx + c * vy) @ wq)
    x = p0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = p0[1] + np.concatenate([[0.0], np.cumsum(dy)])
    return PosePath(t, np.column_stack([x, y, theta]))


def path_error(path: PosePath, reconstructed) -> dict[str, float]:
    """Errors of reconstructed poses against ``path``.

    ``reconstructed``: an (n, 3) array at the path's times, or a :class:`PosePath` (at other
    times within the path's span, the reference is the linear interpolant of the path, θ
    unwrapped). Returns a dict: ``max_position``, ``rms_position``, ``final_position`` [m]
    (Euclidean distance), ``max_heading``, ``final_heading`` [rad] (|difference| wrapped to
    (−π, π]).

    >>> from wmrsim.inputs.paths import line
    >>> p = line((0, 0), (1, 0), 2, 1.0, heading=0.0)
    >>> path_error(p, p.pose + [0.0, 0.1, 0.0])["max_position"]
    0.1
    """
    if not isinstance(path, PosePath):
        raise InputError(f"expected a PosePath, got {type(path).__name__}", "path")
    if isinstance(reconstructed, PosePath):
        tq, got = reconstructed.t, reconstructed.pose
        if tq.shape == path.t.shape and np.array_equal(tq, path.t):
            ref = path.pose
        else:
            if tq[0] < path.t[0] - 1e-12 or tq[-1] > path.t[-1] + 1e-12:
                raise InputError("reconstructed times lie outside the path's time span",
                                 "reconstructed")
            up = path.unwrapped()
            ref = np.column_stack([np.interp(tq, path.t, up.pose[:, j]) for j in range(3)])
    else:
        got = np.asarray(reconstructed, dtype=float)
        if got.shape != path.pose.shape:
            raise InputError(f"expected shape {path.pose.shape}, got {got.shape}",
                             "reconstructed")
        ref = path.pose
    dpos = np.hypot(got[:, 0] - ref[:, 0], got[:, 1] - ref[:, 1])
    dth = np.abs(wrap_angle(got[:, 2] - ref[:, 2]))
    return {
        "max_position": float(dpos.max()),
        "rms_position": float(np.sqrt(np.mean(dpos**2))),
        "final_position": float(dpos[-1]),
        "max_heading": float(dth.max()),
        "final_heading": float(dth[-1]),
    }
