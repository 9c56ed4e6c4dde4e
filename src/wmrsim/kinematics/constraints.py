"""Stacked wheel constraints, Jacobians, forward/inverse kinematics and mobility class.

Physics (docs/physics.md §1.2–1.3; Siegwart & Nourbakhsh §3.2–3.3; Campion et al. 1996)::

    [J1(β_s); C1(β_s)] R(θ) ξ̇_I = [J2 φ̇; 0],   J2 = diag(r_i)  (Swedish: r_i cos γ_i)
    forward:  ξ̇_R = pinv([J1_d; C1]) [J2_d φ̇_d; 0]      (d: driven wheels; least squares)
    inverse:  φ̇ = J2⁻¹ J1(β_s) ξ̇_R,   admissible iff C1(β_s) ξ̇_R = 0
    δm = 3 − rank C1(β_s),  δs = rank C1s(β_s) over independent steering coordinates

The matrix builders take an array namespace ``xp`` (``numpy``, ``jax.numpy``, or the SymPy
namespace of :mod:`wmrsim.kinematics.symbolic`) so that the exact model and the jax models
evaluate the very same rows; this module never imports SymPy.

Example (differential drive, half axle 0.25 m, r = 0.1 m)::

    >>> from wmrsim.kinematics import robot_from_dict
    >>> dd = robot_from_dict({"wheels": [
    ...     {"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi", "l": 0.25, "r": 0.1},
    ...     {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.1},
    ...     {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.05, "d": 0.05}]})
    >>> mobility(dd).name
    'differential'
    >>> (forward_kinematics(dd, [10.0, 10.0]).twist.round(6) + 0.0).tolist()  # + 0.0: no -0.0
    [1.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LayoutError, suggest
from .robot import Robot
from .wheels import rolling_row, sliding_row

__all__ = [
    "Constraints",
    "Mobility",
    "rotation",
    "wheel_betas",
    "by_name",
    "rear_axle",
    "constraint_matrices",
    "forward_jacobian",
    "world_jacobian",
    "forward_kinematics",
    "inverse_kinematics",
    "singular_wheels",
    "mobility",
    "diagnose",
    "check_layout",
    "describe_motion",
    "CAMPION_CLASSES",
]

#: Campion's five admissible classes (δm, δs) → name.
CAMPION_CLASSES = {
    (3, 0): "omnidirectional",
    (2, 0): "differential",
    (2, 1): "omni-steer",
    (1, 1): "car-like",
    (1, 2): "two-steer",
}

#: Generic steering values (rad) at which the structural class is evaluated; chosen away from
#: the special angles 0, ±π/4, ±π/2 so that rank drops are structural, not accidental.
_GENERIC_STEER = (0.3719, -0.5287, 0.2143, 0.6911, -0.1537, 0.4409)


def _stack(xp, rows):
    """A matrix from rows of scalars in namespace ``xp``: numpy, jax.numpy, or any namespace
    with a ``matrix_from_rows(rows)`` of its own (the SymPy namespace of :mod:`.symbolic`)."""
    if hasattr(xp, "matrix_from_rows"):
        return xp.matrix_from_rows(rows)
    if xp is np:
        return np.array(rows, dtype=float)
    return xp.stack([xp.stack(r) for r in rows])


def _vector(xp, items):
    if hasattr(xp, "vector_from_items"):
        return xp.vector_from_items(items)
    if xp is np:
        return np.array(items, dtype=float)
    return xp.stack(items)


def _empty(xp):
    """A (0, 3) matrix in namespace ``xp``."""
    if hasattr(xp, "matrix_from_rows"):
        return xp.matrix_from_rows([]).reshape(0, 3)
    return xp.zeros((0, 3))


def rotation(theta, xp=np):
    """World→robot rotation ``R(θ) = [[cos, sin, 0], [−sin, cos, 0], [0, 0, 1]]`` (3×3)."""
    c, s = xp.cos(theta), xp.sin(theta)
    z, o = c * 0, c * 0 + 1
    return _stack(xp, [[c, s, z], [-s, c, z], [z, z, o]])


def by_name(values, names, what: str, where: str):
    """``values`` in the order of ``names``: a mapping name → value is put in that order
    (every name given exactly once; an unknown or missing name is an :class:`InputError`
    naming it and the names expected); anything else is returned as it is (positional)."""
    if not isinstance(values, Mapping):
        return values
    names = list(names)
    unknown = [k for k in values if k not in names]
    if unknown:
        k = str(unknown[0])
        raise InputError(f"no {what} named {k!r}{suggest(k, names)}; {what}s: "
                         f"{', '.join(names) or '(none)'}", where)
    missing = [n for n in names if n not in values]
    if missing:
        raise InputError(f"missing {what}(s) {', '.join(map(repr, missing))}: a mapping must "
                         f"give every one of {', '.join(names)}", where)
    return [values[n] for n in names]


def wheel_betas(robot: Robot, steer=None, xp=np, table=None) -> list:
    """β of every wheel for steering coordinates ``steer`` (one per group, rad): a sequence
    in the order of ``robot.steering_names`` or a mapping group name → angle.

    Fixed, castor, Swedish and spherical wheels keep their table β (castor and spherical β are
    free; the table value is their current orientation). A steered wheel in group g gets
    ``β0 + δ_g`` (``single``/``linked``) or ``β0 + atan(x' tan δ_g / (L − y' tan δ_g))``
    (``ackermann``, wheelbase L: ``table["wheelbases"][group]`` if the table has them, else the
    robot's number). ``(x', y')`` are the wheel's coordinates in the rear-axle frame of
    :func:`rear_axle`: x' its distance ahead of the rear-axle line, y' its distance to the left
    of P along that line. Every axle then passes through the ICR on the rear-axle line,
    ``L / tan δ_g`` to the left of the foot of P; with P on the rear axle (x' = x, y' = y) this
    is ``(0, L / tan δ_g)``.
    """
    sin, cos, atan, tan = xp.sin, xp.cos, xp.arctan, xp.tan
    tab = table if table is not None else robot.table()
    ng = len(robot.groups)
    if steer is None:
        steer = [0.0] * ng
    steer = by_name(steer, robot.steering_names, "steering group", "steer")
    if len(steer) != ng:
        raise InputError(f"expected {ng} steering values {list(robot.steering_names)}, got "
                         f"{len(steer)}", "steer")
    index = {w.name: i for i, w in enumerate(robot.wheels)}
    betas = list(tab["beta"])
    axle = None
    for g, delta in zip(robot.groups, steer):
        for wn in g.wheels:
            i = index[wn]
            if g.kind == "ackermann":
                if axle is None:
                    axle = rear_axle(robot, xp, tab)
                (px, py), (nx, ny) = axle
                L = (tab["wheelbases"][g.name] if "wheelbases" in tab
                     else robot.value(g.wheelbase))
                x = tab["l"][i] * cos(tab["alpha"][i])
                y = tab["l"][i] * sin(tab["alpha"][i])
                xa = (x - px) * nx + (y - py) * ny      # ahead of the rear-axle line
                ya = -x * ny + y * nx                   # left of P's foot, along the line
                td = tan(delta)
                betas[i] = tab["beta"][i] + atan(xa * td / (L - ya * td))
            else:
                betas[i] = tab["beta"][i] + delta
    return betas


def _fixed_axle_sign(robot: Robot, i: int) -> int:
    """+1 or −1: the sign that turns wheel i's rolling direction into the forward normal of its
    axle (the one with a positive body-x component; +y if the axle is along x)."""
    w = robot.wheels[i]
    try:
        a = robot.value(w.alpha) + robot.value(w.beta)
    except InputError:  # symbolic angle without a value: the table's own orientation
        return 1
    ux, uy = math.sin(a), -math.cos(a)
    if abs(ux) > 1e-12:
        return 1 if ux > 0 else -1
    return 1 if uy > 0 else -1


def rear_axle(robot: Robot, xp=np, table=None):
    """The rear-axle line of an Ackermann group: ``((p_x, p_y), (n_x, n_y))`` [m, −].

    ``p``: the centre of the robot's first ``fixed`` wheel (a point of the line); ``n``: the
    unit forward normal of the line, ``±(sin(α+β), −cos(α+β))`` of that wheel, with the sign
    that gives it a positive body-x component. A robot without fixed wheels has its rear axle
    on the y axis of P: ``((0, 0), (1, 0))``. Coordinates of a point ``(x, y)`` in this frame:
    ``x' = (x − p_x) n_x + (y − p_y) n_y`` (ahead of the line), ``y' = −x n_y + y n_x`` (left
    of the foot of P on the line). ``xp``/``table`` as for :func:`constraint_matrices`.
    """
    tab = table if table is not None else robot.table()
    fixed = [i for i, w in enumerate(robot.wheels) if w.kind == "fixed"]
    if not fixed:
        return (0, 0), (1, 0)
    i = fixed[0]
    sgn = _fixed_axle_sign(robot, i)
    a, b, li = tab["alpha"][i], tab["beta"][i], tab["l"][i]
    return ((li * xp.cos(a), li * xp.sin(a)),
            (sgn * xp.sin(a + b), -sgn * xp.cos(a + b)))


@dataclass(frozen=True)
class Constraints:
    """Stacked constraint matrices at one steering configuration.

    Attributes
    ----------
    J1: (n, 3) rolling rows of all wheels, in table order.
    J2: (n,) effective radii ``r_i`` (Swedish ``r_i cos γ_i``) [m].
    C1: (k, 3) sliding rows of the fixed then steered standard wheels.
    C1f, C1s: the fixed and the steered parts of C1.
    driven: (n,) bool mask of driven wheels.
    """

    J1: object
    J2: object
    C1: object
    C1f: object
    C1s: object
    driven: tuple[bool, ...]


def constraint_matrices(robot: Robot, steer=None, xp=np, table=None) -> Constraints:
    """Rolling and sliding constraint matrices ``J1(β_s), J2, C1(β_s)`` (docs/physics.md §1.1).

    ``steer``: one steering angle per group (rad), default 0. ``xp``: array namespace
    (``numpy``, ``jax.numpy``, or :data:`wmrsim.kinematics.symbolic.SYMPY` with the exact
    table). ``table``: the numbers of the wheel table, a dict with ``alpha, beta, l, r, gamma``
    (each indexable per wheel, e.g. arrays of shape (n,)); default :meth:`Robot.table`. With
    ``xp=jax.numpy`` the
    table and ``steer`` may be traced values: the function is pure and works under
    ``jax.jit``/``vmap``/``grad`` (only the wheel kinds, the driven mask, the steering groups
    and Ackermann wheelbases are read from ``robot``). Shapes: J1 (n, 3), J2 (n,),
    C1 (k, 3) = [C1f; C1s].
    """
    tab = table if table is not None else robot.table()
    betas = wheel_betas(robot, steer, xp, tab)
    j1, j2, cf, cs = [], [], [], []
    for i, w in enumerate(robot.wheels):
        row, reff = rolling_row(xp, w.kind, tab["alpha"][i], betas[i], tab["l"][i], tab["r"][i],
                                tab["gamma"][i])
        j1.append(row)
        j2.append(reff)
        if w.constrains_sliding:
            (cs if w.steerable else cf).append(sliding_row(xp, tab["alpha"][i], betas[i],
                                                           tab["l"][i]))
    def mat(rows):
        return _stack(xp, rows) if rows else _empty(xp)

    return Constraints(mat(j1), _vector(xp, j2), mat(cf + cs), mat(cf), mat(cs), robot.driven)


def _rank(a: np.ndarray, scale: float | None = None) -> int:
    if a.size == 0:
        return 0
    s = np.linalg.svd(a, compute_uv=False)
    ref = max(scale or 0.0, s[0] if s.size else 0.0, 1.0)
    return int(np.sum(s > 1e-9 * ref))


def _null_space(a: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3, k) of the null space of ``a`` (k, 3), by SVD."""
    if a.size == 0:
        return np.eye(3)
    _, s, vt = np.linalg.svd(a)
    rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
    return vt[rank:].T


def forward_jacobian(robot: Robot, steer=None, xp=np, table=None):
    """Forward Jacobian J (3 × n_driven): ``ξ̇_R = J φ̇_d``, ``J = pinv([J1_d; C1]) [diag(r_d); 0]``
    (``xp``: numpy or jax.numpy; the exact form is :func:`wmrsim.kinematics.symbolic.jacobian`).

    For a robot with only Swedish wheels this is Guide 1's ``J = A# B`` (eq. 7).
    """
    c = constraint_matrices(robot, steer, xp, table)
    idx = np.array([i for i, d in enumerate(c.driven) if d], dtype=int)
    A = xp.concatenate([c.J1[idx], c.C1], axis=0)
    B = xp.concatenate([xp.diag(c.J2[idx]), xp.zeros((c.C1.shape[0], idx.size))], axis=0)
    return xp.linalg.pinv(A) @ B


def world_jacobian(robot: Robot, theta: float, steer=None) -> np.ndarray:
    """World-frame Jacobian (3 × n_driven): ``ξ̇_I = R(θ)ᵀ J φ̇_d`` (Guide 1's eqs. 10–12)."""
    return rotation(theta).T @ forward_jacobian(robot, steer)


@dataclass(frozen=True)
class ForwardResult:
    """Result of :func:`forward_kinematics`.

    twist: (3,) ``(ẋ, ẏ, θ̇)`` in the robot frame (or world frame if θ was given) [m/s, rad/s].
    residual: (n_driven + k,) ``[J1_d; C1] ξ̇_R − [J2 φ̇; 0]`` [m/s]: zero for consistent speeds.
    consistent: bool, residual norm below 1e-9 relative to the wheel rim speeds.
    """

    twist: np.ndarray
    residual: np.ndarray
    consistent: bool


def forward_kinematics(robot: Robot, phi_dot, steer=None, theta: float | None = None):
    """Twist from driven-wheel spin rates ``phi_dot`` (n_driven,) [rad/s], least squares.

    ``phi_dot``: a sequence in the order of ``robot.driven_names`` or a mapping driven-wheel
    name → spin rate; ``steer``: None (all 0), a sequence in the order of
    ``robot.steering_names`` or a mapping steering-group name → angle [rad]. A mapping must
    name every wheel (group) once; an unknown or missing name is an :class:`InputError`.
    Returns a :class:`ForwardResult`; with ``theta`` the twist is in the world frame.
    """
    phi = np.asarray(by_name(phi_dot, robot.driven_names, "driven wheel", "phi_dot"),
                     dtype=float)
    c = constraint_matrices(robot, steer)
    d = np.array(c.driven)
    if phi.shape != (int(d.sum()),):
        raise InputError(f"expected {int(d.sum())} spin rates for driven wheels "
                         f"{list(robot.driven_names)}, got shape {phi.shape}", "phi_dot")
    A = np.vstack([c.J1[d], c.C1])
    b = np.concatenate([c.J2[d] * phi, np.zeros(c.C1.shape[0])])
    twist = np.linalg.pinv(A) @ b
    res = A @ twist - b
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    if theta is not None:
        twist = rotation(theta).T @ twist
    return ForwardResult(twist, res, bool(np.linalg.norm(res) <= 1e-9 * scale))


#: |r_eff| / r below which a wheel's rolling row does not determine its spin (cos γ ≈ 0).
SINGULAR_RADIUS = 1e-9


def _wheel_selection(robot: Robot, wheels) -> np.ndarray:
    """Indices of the wheels named by ``wheels``: None (all), ``"driven"``, or names."""
    if wheels is None:
        return np.arange(len(robot.wheels))
    if isinstance(wheels, str) and wheels == "driven":
        return np.array([i for i, w in enumerate(robot.wheels) if w.driven], dtype=int)
    names = [w.name for w in robot.wheels]
    if isinstance(wheels, str):
        wheels = [wheels]
    out = []
    for n in wheels:
        if n not in names:
            raise InputError(f"no wheel named {n!r}; wheels: {names}", "wheels")
        out.append(names.index(n))
    return np.array(out, dtype=int)


def singular_wheels(robot: Robot, c: Constraints | None = None, idx=None) -> list[str]:
    """Wheels (of ``idx``, default all) whose rolling row cannot determine their spin rate.

    The rolling row reads ``row_i · ξ̇_R = r_i cos γ_i φ̇_i``; where the effective radius
    ``|r_i cos γ_i| ≤ 1e-9 r_i`` (a Swedish wheel at γ = ±π/2) φ̇_i drops out and no twist
    fixes it. Returns one description per such wheel (name, γ, r_eff in m).
    """
    if c is None:
        c = constraint_matrices(robot)
    tab = robot.table()
    idx = range(len(robot.wheels)) if idx is None else idx
    out = []
    for i in idx:
        if abs(float(c.J2[i])) <= SINGULAR_RADIUS * abs(tab["r"][i]):
            w = robot.wheels[i]
            out.append(f"{w.name!r} ({w.kind}, gamma = {tab['gamma'][i]:.6g} rad, r cos gamma = "
                       f"{float(c.J2[i]):.3g} m)")
    return out


def inverse_kinematics(robot: Robot, twist, steer=None, theta: float | None = None,
                       check: bool = True, wheels=None) -> np.ndarray:
    """Spin rates (n_sel,) [rad/s] of the selected wheels for a twist ``(ẋ, ẏ, θ̇)``.

    ``φ̇_i = row_i(β_s) · ξ̇_R / (r_i cos γ_i)`` — each wheel's own rolling constraint,
    ``φ̇ = J2⁻¹ J1(β_s) ξ̇_R``; with ``theta`` the twist is in the world frame and is first
    rotated, ``ξ̇_R = R(θ) ξ̇_I``. ``wheels``: None (every wheel, table order), ``"driven"``, or
    a list of wheel names (in that order). ``steer``: None (all 0), a sequence in the order of
    ``robot.steering_names`` or a mapping steering-group name → angle [rad]. With
    ``check`` an :class:`InputError` is raised when the twist violates the sliding
    constraints (``C1 ξ̇_R ≠ 0``) — it says which wheels would slip. A selected wheel whose
    rolling row does not contain its spin (``r cos γ ≈ 0``, a Swedish wheel at γ = ±π/2)
    raises :class:`LayoutError` naming it: its spin is undetermined.
    """
    xi = np.asarray(twist, dtype=float)
    if xi.shape != (3,):
        raise InputError(f"expected a twist of shape (3,), got {xi.shape}", "twist")
    if theta is not None:
        xi = rotation(theta) @ xi
    sel = _wheel_selection(robot, wheels)
    c = constraint_matrices(robot, steer)
    bad = singular_wheels(robot, c, sel)
    if bad:
        raise LayoutError(f"the spin rate of wheel(s) {', '.join(bad)} is undetermined: at "
                          "r cos gamma = 0 the rolling row does not contain the spin, so no "
                          "twist fixes it (it only constrains the chassis); leave the wheel out "
                          "(wheels = 'driven' or a list of names) or use another gamma",
                          f"robot {robot.name!r}")
    if check and c.C1.shape[0]:
        slip = c.C1 @ xi
        tol = 1e-9 * max(1.0, float(np.abs(xi).max()))
        if np.abs(slip).max() > tol:
            sliders = [w.name for w in robot.wheels if w.constrains_sliding]
            bad = [f"{n} ({s:+.3g} m/s)" for n, s in zip(sliders, slip) if abs(s) > tol]
            raise InputError(f"twist {xi.tolist()} is not admissible: wheels {', '.join(bad)} "
                             "would slide sideways", "twist")
    return (c.J1[sel] @ xi) / c.J2[sel]


def describe_motion(v: np.ndarray, tol: float = 1e-9) -> str:
    """Words for one robot-frame twist ``(vx, vy, ω)``: a translation or a rotation about a
    point (the instantaneous centre of rotation ``(−vy/ω, vx/ω)``)."""
    vx, vy, w = (float(a) for a in v)
    if abs(w) <= tol * max(1.0, abs(vx), abs(vy)):
        ang = math.degrees(math.atan2(vy, vx))
        return f"translation along the direction ({vx / math.hypot(vx, vy):.3g}, " \
               f"{vy / math.hypot(vx, vy):.3g}) of the robot frame ({ang:.1f}° from x)"
    px, py = -vy / w, vx / w
    scale = max(abs(px), abs(py))
    px, py = (0.0 if abs(c) <= 1e-12 * scale else c for c in (px, py))
    if math.hypot(px, py) < 1e-9:
        return "rotation about the reference point P (spin in place)"
    return f"rotation about the point ({px:.4g}, {py:.4g}) m of the robot frame"


@dataclass(frozen=True)
class Mobility:
    """Mobility of a wheel layout (Campion et al. 1996; docs/physics.md §1.2).

    delta_m, delta_s, delta_M: degrees of mobility, steerability, maneuverability at a generic
    steering configuration (δs: rank of C1s, counted over independent steering groups).
    ``class_`` is the effective ``(δm, δs)``: ``(δm, 0)`` when steering has no effect on the
    admissible motions (e.g. Guide 1's tricycle table); ``name`` the Campion class name or
    ``"degenerate"``/``"immobile"``. ``null_space`` (3, δm) spans the admissible robot-frame
    twists at the evaluated configuration; ``motions`` describes them in words.
    ``steering_effective`` is False when steering does not change the admissible motions.
    ``diagnosis`` is empty for an admissible layout, otherwise the reasons.
    """

    delta_m: int
    delta_s: int
    delta_M: int
    class_: tuple[int, int]
    name: str
    null_space: np.ndarray
    motions: tuple[str, ...]
    steering_effective: bool
    diagnosis: tuple[str, ...]

    @property
    def admissible(self) -> bool:
        return not self.diagnosis

    def as_dict(self) -> dict:
        return {
            "delta_m": self.delta_m,
            "delta_s": self.delta_s,
            "delta_M": self.delta_M,
            "class": list(self.class_),
            "name": self.name,
            "admissible": self.admissible,
            "motions": list(self.motions),
            "diagnosis": " ".join(self.diagnosis) if self.diagnosis else None,
        }


def _generic(robot: Robot, k: int = 0) -> list[float]:
    n = len(robot.groups)
    return [_GENERIC_STEER[(i + k) % len(_GENERIC_STEER)] for i in range(n)]


def mobility(robot: Robot, steer=None) -> Mobility:
    """Degrees of mobility/steerability and the Campion class, with a diagnosis.

    The class is evaluated at generic steering angles (``steer`` overrides them). δs is the
    rank of C1s capped by the number of independent steering groups (an Ackermann pair counts
    once). Steering is *effective* when the admissible twist space changes with the steering
    angles; if it does not, the layout behaves as class (δm, 0).
    """
    s0 = list(steer) if steer is not None else _generic(robot)
    c = constraint_matrices(robot, s0)
    rank_c1 = _rank(c.C1)
    dm = 3 - rank_c1
    ds = min(_rank(c.C1s), len(robot.groups))
    N = _null_space(c.C1)
    effective = True
    if ds > 0 and dm > 0:
        spans = [N] + [_null_space(constraint_matrices(robot, _generic(robot, k)).C1)
                       for k in (1, 2, 3)]
        effective = _rank(np.hstack(spans).T) > dm
    motions = tuple(describe_motion(N[:, j]) + _at_wheel(robot, N[:, j])
                    for j in range(N.shape[1]))
    if robot.groups and not (ds > 0 and not effective):
        at = ", ".join(f"beta_{g.name} = {v:.4g} rad" for g, v in zip(robot.groups, s0))
        motions = tuple(f"{m} (at steering {at})" for m in motions)
    diag = []
    if dm == 0:
        diag.append("The robot cannot move: the sliding constraints of its fixed and steered "
                    "wheels have rank 3, so no twist satisfies all of them (δm = 0).")
        if len(robot.groups) >= 2:
            diag.append("If some steered wheels are mechanically coupled (e.g. Ackermann), "
                        "declare them as one [[steering]] group.")
        linked = [g.name for g in robot.groups if g.kind == "linked" and len(g.wheels) > 1]
        if linked:
            diag.append(f"Steering group(s) {', '.join(map(repr, linked))} turn all their wheels "
                        "by the same angle, so their axles cannot meet in one point; for car "
                        "steering use type = \"ackermann\".")
    elif ds > 0 and not effective:
        diag.append(f"Steering has no effect: for every steering angle the only admissible "
                    f"motion is the same ({'; '.join(motions)}). The layout is effectively "
                    f"class ({dm}, 0)" + (", which can only run on one fixed circle." if dm == 1
                                          else "."))
    elif (dm, ds) not in CAMPION_CLASSES:
        if (dm, ds) == (1, 0):
            diag.append(f"Class (1, 0): the robot can only run on one fixed circle "
                        f"({motions[0]}).")
        else:
            diag.append(f"(δm, δs) = ({dm}, {ds}) is not one of Campion's five admissible "
                        "classes.")
    cls = (dm, ds if effective else 0)
    name = CAMPION_CLASSES.get(cls, "immobile" if dm == 0 else "degenerate")
    if diag and name != "immobile":
        name = "degenerate"
    return Mobility(dm, ds, dm + ds, cls, name, N, motions, effective, tuple(diag))


def _at_wheel(robot: Robot, v: np.ndarray, tol: float = 1e-9) -> str:
    """``", the contact point of wheel 'F'"`` when twist ``v`` rotates about a wheel centre."""
    vx, vy, w = (float(a) for a in v)
    if abs(w) <= tol * max(1.0, abs(vx), abs(vy)):
        return ""
    icr = (-vy / w, vx / w)
    try:
        pos = robot.positions()
    except InputError:  # symbolic table without parameter values
        return ""
    scale = max([math.hypot(x, y) for x, y in pos] + [1e-3])
    names = [w_.name for w_, p in zip(robot.wheels, pos) if math.dist(p, icr) <= 1e-6 * scale]
    if not names:
        return ""
    return ", the contact point of wheel" + ("s " if len(names) > 1 else " ") + ", ".join(
        map(repr, names))


def diagnose(robot: Robot) -> list[str]:
    """Every reason the layout cannot be simulated, in words (empty list: fine).

    Checks driven castor and spherical wheels (their spin cannot be an input), coincident
    wheels, absence of driven wheels able to produce the admissible motions, and the mobility
    class (:func:`mobility`).
    """
    out = _driven_passive(robot)
    pos = robot.positions()
    scale = max([math.hypot(x, y) for x, y in pos] + [1e-3])
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            if math.dist(pos[i], pos[j]) <= 1e-9 * scale:
                out.append(f"Wheels {robot.wheels[i].name!r} and {robot.wheels[j].name!r} are "
                           f"at the same point ({pos[i][0]:.4g}, {pos[i][1]:.4g}) m.")
    m = mobility(robot)
    out.extend(m.diagnosis)
    if m.delta_m == 0:
        out.extend(_ackermann_hint(robot))
    if m.delta_m > 0 and not m.diagnosis:
        c = constraint_matrices(robot, _generic(robot))
        d = np.array(c.driven)
        if not d.any():
            out.append("No wheel is driven: declare at least one wheel driven = true.")
        elif _rank(c.J1[d] @ m.null_space) < m.delta_m:
            out.append(f"The driven wheels ({', '.join(robot.driven_names)}) cannot produce all "
                       f"{m.delta_m} admissible motions; drive more wheels.")
    return out


def _driven_passive(robot: Robot) -> list[str]:
    """Reasons against driven castor and spherical wheels and Swedish wheels at γ = ±π/2
    (physics in docs/kinematics.md)."""
    out = []
    for w in robot.wheels:
        if not w.driven:
            continue
        if w.kind == "castor":
            out.append(
                f"Castor wheel {w.name!r} is declared driven, but its rolling row "
                "[sin(α+β), −cos(α+β), −l cos β]·ξ̇_R = r φ̇ depends on its swivel angle β, "
                "which is not an input: it follows the motion (d β̇ = −[cos(α+β), sin(α+β), "
                "d + l sin β]·ξ̇_R), and wmrsim keeps β at its table value. Declare it "
                "driven = false, or make it a steered wheel if its angle is actuated.")
        elif w.kind == "spherical":
            out.append(
                f"Spherical wheel {w.name!r} is declared driven, but a ball turns freely about "
                "every axis: it has no spin axis whose rate could be an input. Declare it "
                "driven = false; a wheel driven about one axis and free across it is a "
                "swedish wheel with gamma = 0.")
    try:
        c = constraint_matrices(robot)
    except InputError:  # symbolic table without parameter values
        return out
    for name in singular_wheels(robot, c):
        out.append(
            f"Swedish wheel {name} has its rollers across its plane: its rolling row "
            "[cos(α+β), sin(α+β), l sin β]·ξ̇_R = 0 no longer contains φ̇ — it is a sliding "
            "constraint like a fixed wheel's (no motion along its axle), which the mobility "
            "analysis and the models do not include for Swedish wheels. Use a fixed wheel "
            "(driven = false) at its place, or another gamma.")
    return out


def _ackermann_hint(robot: Robot) -> list[str]:
    """Why an Ackermann group does not help: the fixed wheels' axles are not one line."""
    if not any(g.kind == "ackermann" for g in robot.groups):
        return []
    fixed = [i for i, w in enumerate(robot.wheels) if w.kind == "fixed"]
    if len(fixed) < 2:
        return []
    (px, py), (nx, ny) = rear_axle(robot)
    tab = robot.table()
    off = []
    for i in fixed[1:]:
        a, b, li = tab["alpha"][i], tab["beta"][i], tab["l"][i]
        x, y = li * math.cos(a), li * math.sin(a)
        par = abs(math.sin(a + b) * ny + math.cos(a + b) * nx)  # |u_i × n|: 0 when parallel
        if par > 1e-9 or abs((x - px) * nx + (y - py) * ny) > 1e-9 * max(1.0, li):
            off.append(robot.wheels[i].name)
    if not off:
        return []
    return [f"An ackermann group puts the ICR on the rear-axle line, the axle of fixed wheel "
            f"{robot.wheels[fixed[0]].name!r}; the axle(s) of fixed wheel(s) "
            f"{', '.join(map(repr, off))} are not on that line."]


def check_layout(robot: Robot, where: str | None = None) -> Mobility:
    """Raise :class:`LayoutError` with the diagnosis if the layout is not simulable."""
    problems = diagnose(robot)
    if problems:
        raise LayoutError(" ".join(problems), where or f"robot {robot.name!r}")
    return mobility(robot)
