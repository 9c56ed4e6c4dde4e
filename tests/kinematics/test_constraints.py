"""Wheel-constraint kinematics against docs/physics.md §1.4 and Campion's classes.

Conventions (docs/physics.md §1.1): body x forward, y to the left, angles counter-clockwise; a wheel
at polar (l, α) about P, wheel-plane angle β; rolling row
``[sin(α+β), −cos(α+β), −l cos β]·ξ̇_R = r φ̇``, sliding row ``[cos(α+β), sin(α+β), l sin β]``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from wmrsim.errors import InputError, LayoutError
from wmrsim.kinematics import constraints as K
from wmrsim.kinematics import symbolic as S
from wmrsim.kinematics.robot import robot_from_dict

TIGHT = 1e-12


# -- robots ------------------------------------------------------------------------------------
def omni(n: int, offset: str = "0", R="R", r="r", params: dict | None = None):
    """n omni wheels (γ = 0, β = 0) on a circle of radius R, α_i = 2π(i−1)/n + offset."""
    return robot_from_dict({
        "name": f"omni{n}",
        "parameters": params if params is not None else {"R": 0.2, "r": 0.04},
        "wheels": [{"name": f"w{i + 1}", "type": "swedish", "alpha": f"2*pi*{i}/{n} + {offset}",
                    "beta": 0, "l": R, "r": r} for i in range(n)],
    })


def omni_alphas(n: int, offset: float) -> np.ndarray:
    return 2 * np.pi * np.arange(n) / n + offset


def differential(l=0.25, r=0.1):
    return robot_from_dict({"parameters": {"l": l, "r": r}, "wheels": [
        {"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi", "l": "l", "r": "r"},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "l", "r": "r"},
        {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.03, "d": 0.04}]})


B, D, RW = 0.2, 0.5, 0.1  # tricycle half-track b, wheelbase d, wheel radius r [m]


def tricycle_guide1():
    """Guide 1's Table I: every contact on the body x axis (degenerate, docs/physics.md §1.4)."""
    return robot_from_dict({"parameters": {"b": B, "d": D, "r": RW}, "wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi", "beta": 0, "l": "b", "r": "r"},
        {"name": "R", "type": "fixed", "alpha": "pi", "beta": 0, "l": "-b", "r": "r"},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi", "l": "d", "r": "r"}]})


def tricycle():
    """The consistent table: P at the rear-axle midpoint, front wheel at (d, 0)."""
    return robot_from_dict({"parameters": {"b": B, "d": D, "r": RW}, "wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "b", "r": "r"},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "-b", "r": "r"},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": "d", "r": "r"}]})


def _w(name, kind, alpha, beta, l, r=0.05, **kw):
    return {"name": name, "type": kind, "alpha": alpha, "beta": beta, "l": l, "r": r, **kw}


def _along_x(name, kind, x, y, r=0.05, **kw):
    """A wheel at (x, y) whose plane is along the body x axis (rolls forward)."""
    a = math.atan2(y, x)
    return _w(name, kind, a, math.pi / 2 - a, math.hypot(x, y), r, **kw)


def mecanum(gammas=("pi/4", "-pi/4", "-pi/4", "pi/4"), a=0.3, b=0.2):
    """Four Mecanum wheels FL, FR, RL, RR at (±a, ±b), planes along x, rollers at γ."""
    corners = [("FL", a, b), ("FR", a, -b), ("RL", -a, b), ("RR", -a, -b)]
    return robot_from_dict({"wheels": [_along_x(n, "swedish", x, y, gamma=g)
                                       for (n, x, y), g in zip(corners, gammas)]})


def car(steering: list | None = None, L=0.5, t=0.25):
    """Two fixed rear wheels on the axle through P, two steered front wheels at x = L."""
    data = {"wheels": [_along_x("RL", "fixed", 0.0, t), _along_x("RR", "fixed", 0.0, -t),
                       _along_x("FL", "steered", L, t), _along_x("FR", "steered", L, -t)]}
    if steering is not None:
        data["steering"] = steering
    return robot_from_dict(data)


ACKERMANN = [{"name": "front", "type": "ackermann", "wheels": ["FL", "FR"], "wheelbase": 0.5}]

EXAMPLES = {
    "3 omni": lambda: omni(3),
    "4 mecanum": mecanum,
    "5 omni (seed)": lambda: omni(5),
    "differential + castor": differential,
    "steered + 2 swedish": lambda: robot_from_dict({"wheels": [
        _w("F", "steered", 0, "pi/2", 0.3), _w("s1", "swedish", "2*pi/3", 0, 0.3),
        _w("s2", "swedish", "-2*pi/3", 0, 0.3)]}),
    "tricycle": tricycle,
    "ackermann car": lambda: car(ACKERMANN),
    "two steered + castor": lambda: robot_from_dict({"wheels": [
        _w("F", "steered", 0, "pi/2", 0.3), _w("B", "steered", "pi", "pi/2", 0.3),
        _w("c", "castor", "pi/2", 0, 0.25, d=0.04)]}),
}
EXPECTED_CLASS = {
    "3 omni": ((3, 0), "omnidirectional"),
    "4 mecanum": ((3, 0), "omnidirectional"),
    "5 omni (seed)": ((3, 0), "omnidirectional"),
    "differential + castor": ((2, 0), "differential"),
    "steered + 2 swedish": ((2, 1), "omni-steer"),
    "tricycle": ((1, 1), "car-like"),
    "ackermann car": ((1, 1), "car-like"),
    "two steered + castor": ((1, 2), "two-steer"),
}


def _span_contains(N: np.ndarray, v) -> bool:
    """True when the unit vector along v lies in the column span of the orthonormal N."""
    v = np.asarray(v, dtype=float) / np.linalg.norm(v)
    return np.linalg.norm(v - N @ (N.T @ v)) < 1e-9


def _null(a: np.ndarray) -> np.ndarray:
    if a.size == 0:
        return np.eye(3)
    _, s, vt = np.linalg.svd(a)
    return vt[int(np.sum(s > 1e-9 * max(1.0, s[0]))):].T


# -- N equally spaced omni wheels (docs/physics.md §1.4) -------------------------------------
@pytest.mark.parametrize("n", [3, 4, 5, 6, 8])
@pytest.mark.parametrize("offset", ["0", "pi/7", "-pi/4", "0.3", "2.5"])
def test_omni_closed_form_numeric(n, offset):
    R, r = 0.2, 0.04
    rb = omni(n, offset, params={"R": R, "r": r})
    a = omni_alphas(n, float(sp.sympify(offset)))
    c = K.constraint_matrices(rb)
    A = c.J1
    np.testing.assert_allclose(A.T @ A, np.diag([n / 2, n / 2, n * R**2]), rtol=0, atol=TIGHT)
    np.testing.assert_allclose(c.J2, np.full(n, r), rtol=0, atol=TIGHT)
    assert c.C1.shape == (0, 3)
    J_closed = r * (2 / n) * np.vstack([np.sin(a), -np.cos(a), np.full(n, -1 / (2 * R))])
    np.testing.assert_allclose(K.forward_jacobian(rb), J_closed, rtol=0, atol=TIGHT)


@pytest.mark.parametrize(
    ("n", "offset"),
    [(3, "0"), (3, "pi/4"), (4, "0"), (4, "pi/6"), (5, "0"), (6, "0"), (6, "pi/12"), (8, "0"),
     (8, "pi/4")],
)
def test_omni_closed_form_exact(n, offset):
    R, r = sp.symbols("R r", positive=True)
    rb = omni(n, offset, params={})
    A = S.constraints(rb).J1
    AtA = sp.diag(sp.Rational(n, 2), sp.Rational(n, 2), n * R**2)
    assert sp.simplify(A.T * A - AtA) == sp.zeros(3, 3)
    al = [2 * sp.pi * i / n + sp.sympify(offset) for i in range(n)]
    J_closed = sp.Matrix([[2 * r / n * sp.sin(x) for x in al],
                          [-2 * r / n * sp.cos(x) for x in al],
                          [-r / (2 * R) * 2 / n] * n])
    J = S.jacobian(rb)
    assert sp.simplify(J - J_closed) == sp.zeros(3, n)
    if n == 5:
        assert all(J[2, i] == -r / (5 * R) for i in range(5))


def test_guide1_eq8_is_the_closed_form_rounded():
    r, R = 1.0, 0.2
    printed = r * np.array([[0, .38, .24, -.24, -.38], [-.4, -.12, .32, .32, -.12], [-.2 / R] * 5])
    J = K.forward_jacobian(omni(5, params={"R": R, "r": r}))
    dev = np.abs(printed - J)
    assert dev.max() <= 0.005 * r
    assert dev.max() > 0.0048 * r  # the 0.24 entries: 2 sin(4π/5)/5 = 0.23511
    assert np.isclose(dev[0, 2], 0.24 - 0.4 * math.sin(4 * math.pi / 5))
    # ... and it is not exact, also in exact arithmetic:
    rs, Rs = sp.symbols("r R", positive=True)
    guide1_exact = rs * sp.Matrix([[0, sp.Rational(38, 100), sp.Rational(24, 100),
                                  -sp.Rational(24, 100), -sp.Rational(38, 100)],
                                 [-sp.Rational(4, 10), -sp.Rational(12, 100),
                                  sp.Rational(32, 100), sp.Rational(32, 100),
                                  -sp.Rational(12, 100)],
                                 [-sp.Rational(2, 10) / Rs] * 5])
    diff = sp.simplify(S.jacobian(omni(5, params={})) - guide1_exact)
    assert diff[2, :] == sp.zeros(1, 5)  # the third row, −r/(5R), is exact
    assert all(diff[i, j] != 0 for i in range(2) for j in range(1, 5))


# -- differential drive ------------------------------------------------------------------------
def test_differential_inverse_exact():
    l = sp.Symbol("l", positive=True)
    c = S.constraints(differential())
    M = sp.Matrix.vstack(c.J1[0, :], c.J1[1, :], c.C1[0, :])  # rows: R rolling, L rolling, slide
    expected = sp.Matrix([[sp.Rational(1, 2), sp.Rational(1, 2), 0], [0, 0, 1],
                          [1 / (2 * l), -1 / (2 * l), 0]])
    assert sp.simplify(M.inv() - expected) == sp.zeros(3, 3)
    assert sp.simplify(c.C1[1, :] - c.C1[0, :]) == sp.zeros(1, 3)  # both wheels: ẏ_R = 0


def test_differential_numeric():
    l, r = 0.25, 0.1
    dd = differential(l, r)
    expected = np.array([[0.5, 0.5, 0], [0, 0, 1], [1 / (2 * l), -1 / (2 * l), 0]])
    c = K.constraint_matrices(dd)
    np.testing.assert_allclose(np.linalg.inv(np.vstack([c.J1[:2], c.C1[:1]])), expected,
                               atol=TIGHT)
    np.testing.assert_allclose(K.forward_jacobian(dd), r * expected[:, :2], atol=TIGHT)
    # right wheel faster than left: counter-clockwise turn
    fk = K.forward_kinematics(dd, [12.0, 8.0])
    np.testing.assert_allclose(fk.twist, [r * 10, 0, r * 4 / (2 * l)], atol=TIGHT)
    assert fk.consistent


# -- tricycle, both tables (docs/physics.md §1.4) ---------------------------------------------
@pytest.mark.parametrize("steer", [0.3, -0.7, 1.2])
def test_guide1_tricycle_table_is_degenerate(steer):
    rb = tricycle_guide1()
    assert all(abs(y) < 1e-15 for _, y in rb.positions())  # every contact on the x axis
    m = K.mobility(rb, [steer])
    assert m.delta_m == 1
    assert m.name == "degenerate"
    assert not m.steering_effective
    assert m.class_ == (1, 0)
    assert _span_contains(m.null_space, [0, -D, 1])
    assert "contact point of wheel 'F'" in m.motions[0]


def test_guide1_tricycle_null_space_exact_and_diagnosis():
    d = sp.Symbol("d", positive=True)
    rb = tricycle_guide1()
    (v,) = S.constraints(rb).C1.nullspace()
    assert sp.simplify(v / v[2] - sp.Matrix([0, -d, 1])) == sp.zeros(3, 1)
    text = " ".join(K.diagnose(rb))
    assert "Steering has no effect" in text
    assert f"rotation about the point ({D:g}, 0) m" in text
    assert "contact point of wheel 'F'" in text
    assert "class (1, 0)" in text
    with pytest.raises(LayoutError, match="Steering has no effect"):
        K.check_layout(rb)


def test_tricycle_left_right_from_first_principles():
    # y is to the left, so the wheel with l = +b at α = π/2 (centre (0, +b)) is the left one.
    rb = tricycle()
    pos = dict(zip([w.name for w in rb.wheels], rb.positions()))
    np.testing.assert_allclose(pos["L"], (0, B), atol=1e-15)
    np.testing.assert_allclose(pos["R"], (0, -B), atol=1e-15)
    np.testing.assert_allclose(pos["F"], (D, 0), atol=1e-15)
    # Each wheel's rim speed is the velocity of its contact point, v_P + ω ẑ × p, along its
    # rolling direction u = (sin(α+β), −cos(α+β)).
    twist = np.array([1.3, 0.0, 0.9])
    c = K.constraint_matrices(rb, [0.0])
    t = rb.table()
    for i, (x, y) in enumerate(rb.positions()):
        vp = np.array([twist[0] - twist[2] * y, twist[1] + twist[2] * x])
        u = np.array([math.sin(t["alpha"][i] + t["beta"][i]),
                      -math.cos(t["alpha"][i] + t["beta"][i])])
        assert c.J1[i] @ twist == pytest.approx(u @ vp, abs=TIGHT)


@pytest.mark.parametrize("beta_s", [0.35, -0.6, 1.0, 0.0])
def test_consistent_tricycle(beta_s):
    rb = tricycle()
    m = K.mobility(rb)
    assert (m.class_, m.name, m.admissible) == ((1, 1), "car-like", True)
    assert K.diagnose(rb) == []
    ms = K.mobility(rb, [beta_s])
    assert _span_contains(ms.null_space, [1, 0, math.tan(beta_s) / D])
    v = 0.8
    w = v * math.tan(beta_s) / D
    phi = K.inverse_kinematics(rb, [v, 0, w], [beta_s])
    np.testing.assert_allclose(RW * phi, [v - B * w, v + B * w, v / math.cos(beta_s)],
                               atol=TIGHT)
    if beta_s > 0:  # positive steering turns left (counter-clockwise), the left wheel is inner
        assert w > 0 and phi[0] < phi[1]
    # rear drive: the twist comes back from the two rear wheel speeds, consistent
    rear = robot_from_dict({"parameters": {"b": B, "d": D, "r": RW}, "wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "b", "r": "r"},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "-b", "r": "r"},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": "d", "r": "r",
         "driven": False}]})
    fk = K.forward_kinematics(rear, phi[:2], [beta_s])
    np.testing.assert_allclose(fk.twist, [v, 0, w], atol=1e-12)
    assert fk.consistent


def test_inverse_kinematics_rejects_sliding_twist():
    with pytest.raises(InputError, match=r"not admissible.*L.*R.*slide sideways"):
        K.inverse_kinematics(tricycle(), [0.0, 0.5, 0.0], [0.2])


# -- Campion's classes ---------------------------------------------------------------------
@pytest.mark.parametrize("name", list(EXAMPLES))
def test_campion_classes(name):
    rb = EXAMPLES[name]()
    m = K.mobility(rb)
    cls, cname = EXPECTED_CLASS[name]
    assert (m.class_, m.name) == (cls, cname)
    assert (m.delta_m, m.delta_s, m.delta_M) == (cls[0], cls[1], sum(cls))
    assert m.null_space.shape == (3, cls[0])
    assert len(m.motions) == cls[0]
    assert m.admissible and K.diagnose(rb) == []
    assert K.check_layout(rb).class_ == cls
    assert m.as_dict()["class"] == list(cls)


def test_omni_steer_with_castors_is_2_1_but_underactuated():
    # One driven steered wheel + passive castors: class (2, 1), but nothing fixes the rotation
    # about the steered wheel's contact point; diagnose says so.
    rb = robot_from_dict({"wheels": [
        _w("F", "steered", 0, "pi/2", 0.3), _w("c1", "castor", "3*pi/4", 0, 0.3, d=0.05),
        _w("c2", "castor", "-3*pi/4", 0, 0.3, d=0.05)]})
    m = K.mobility(rb)
    assert (m.class_, m.name) == ((2, 1), "omni-steer")
    assert any("cannot produce all 2 admissible motions" in p for p in K.diagnose(rb))


def test_mecanum_needs_mirrored_rollers():
    # All four rollers of the same hand: the rolling rows have rank 2 (no strafing).
    rb = mecanum(gammas=("pi/4",) * 4)
    assert np.linalg.matrix_rank(K.constraint_matrices(rb).J1) == 2
    assert any("cannot produce all 3" in p for p in K.diagnose(rb))
    ok = mecanum()
    phi = K.inverse_kinematics(ok, [0.0, 1.0, 0.0])  # pure strafe left
    np.testing.assert_allclose(K.forward_kinematics(ok, phi).twist, [0, 1, 0], atol=TIGHT)


def test_three_fixed_wheels_cannot_move():
    rb = robot_from_dict({"wheels": [_w("1", "fixed", 0, 0, 0.3),
                                     _w("2", "fixed", "2*pi/3", 0, 0.3),
                                     _w("3", "fixed", "4*pi/3", 0.3, 0.3)]})  # β3 ≠ 0
    m = K.mobility(rb)
    assert (m.delta_m, m.name) == (0, "immobile")
    assert m.null_space.shape == (3, 0)
    assert any("cannot move" in p for p in K.diagnose(rb))
    with pytest.raises(LayoutError, match="cannot move"):
        K.check_layout(rb)
    # concurrent axles (all through P): class (1, 0), spin in place only
    spin = robot_from_dict({"wheels": [_w(str(i), "fixed", f"2*pi*{i}/3", 0, 0.3)
                                       for i in range(3)]})
    ms = K.mobility(spin)
    assert ms.delta_m == 1 and ms.name == "degenerate"
    assert _span_contains(ms.null_space, [0, 0, 1])
    assert any("one fixed circle" in p and "spin in place" in p for p in K.diagnose(spin))


@pytest.mark.parametrize("delta", [0.25, -0.4])
def test_ackermann_group_is_car_like(delta):
    rb = car(ACKERMANN)
    m = K.mobility(rb)
    assert (m.class_, m.name) == ((1, 1), "car-like")
    assert len(rb.groups) == 1
    # every axle passes through the ICR (0, L / tan δ): rotation about that point
    ms = K.mobility(rb, [delta])
    assert ms.delta_m == 1
    icr_y = 0.5 / math.tan(delta)
    assert _span_contains(ms.null_space, [icr_y, 0, 1])  # (vx, vy, ω) = ω (y_icr, −x_icr, 1)
    # the inner front wheel turns more than the outer one
    b = K.wheel_betas(rb, [delta])
    s_fl, s_fr = b[2] - rb.table()["beta"][2], b[3] - rb.table()["beta"][3]
    assert abs(s_fl if delta > 0 else s_fr) > abs(delta) > abs(s_fr if delta > 0 else s_fl)


def test_independent_front_groups_are_immobile_with_a_hint():
    rb = car()
    assert len(rb.groups) == 2
    m = K.mobility(rb)
    assert m.delta_m == 0 and m.name == "immobile"
    text = " ".join(K.diagnose(rb))
    assert "cannot move" in text and "declare them as one [[steering]] group" in text
    # a linked pair (same angle on both) has non-concurrent axles too: immobile
    linked = car([{"name": "front", "type": "linked", "wheels": ["FL", "FR"]}])
    assert K.mobility(linked).delta_m == 0
    assert "ackermann" in " ".join(K.diagnose(linked))


# -- bad layouts ---------------------------------------------------------------------------
def test_coincident_wheels_are_diagnosed():
    rb = robot_from_dict({"wheels": [
        _w("R", "fixed", "-pi/2", "pi", 0.2), _w("L", "fixed", "pi/2", 0, 0.2),
        _w("c", "castor", "pi/2", 0, 0.2, d=0.05)]})
    problems = K.diagnose(rb)
    assert any("'L' and 'c' are at the same point" in p for p in problems)
    with pytest.raises(LayoutError, match="same point"):
        K.check_layout(rb)


# -- forward kinematics residual -------------------------------------------------------------
def test_forward_kinematics_reports_inconsistent_speeds():
    rb = omni(5)
    c = K.constraint_matrices(rb)
    xi = np.array([0.3, -0.2, 1.1])
    phi = c.J1 @ xi / c.J2
    good = K.forward_kinematics(rb, phi)
    assert good.consistent
    np.testing.assert_allclose(good.twist, xi, atol=TIGHT)
    assert np.linalg.norm(good.residual) < 1e-12
    # a unit speed on one wheel only is not in the 3-dim range of J1 (R^5): least squares
    bad = K.forward_kinematics(rb, [10.0, 0, 0, 0, 0])
    assert not bad.consistent
    A, b = c.J1, c.J2 * np.array([10.0, 0, 0, 0, 0])
    np.testing.assert_allclose(bad.twist, np.linalg.lstsq(A, b, rcond=None)[0], atol=TIGHT)
    np.testing.assert_allclose(bad.residual, A @ bad.twist - b, atol=TIGHT)
    np.testing.assert_allclose(A.T @ bad.residual, 0, atol=TIGHT)  # normal equations
    assert np.linalg.norm(bad.residual) > 0.1 * np.linalg.norm(b)


def test_four_fixed_wheels_cannot_turn():
    # Two fixed wheels on each side (a skid-steer read as rigid wheels): only straight motion;
    # different left/right speeds are inconsistent, equal speeds are not.
    a, t = 0.2, 0.25
    rb = robot_from_dict({"wheels": [_along_x("FL", "fixed", a, t), _along_x("RL", "fixed", -a, t),
                                     _along_x("FR", "fixed", a, -t),
                                     _along_x("RR", "fixed", -a, -t)]})
    m = K.mobility(rb)
    assert m.delta_m == 1 and _span_contains(m.null_space, [1, 0, 0])
    straight = K.forward_kinematics(rb, [4.0, 4.0, 4.0, 4.0])
    assert straight.consistent
    np.testing.assert_allclose(straight.twist, [0.2, 0, 0], atol=TIGHT)
    turn = K.forward_kinematics(rb, [2.0, 2.0, 6.0, 6.0])
    assert not turn.consistent
    same_side = K.forward_kinematics(rb, [2.0, 3.0, 2.0, 3.0])
    assert not same_side.consistent
    with pytest.raises(InputError, match="expected 4 spin rates"):
        K.forward_kinematics(rb, [1.0, 2.0])


def test_world_frame():
    rb = omni(5)
    th = 0.77
    Rt = K.rotation(th).T
    np.testing.assert_allclose(K.world_jacobian(rb, th), Rt @ K.forward_jacobian(rb), atol=TIGHT)
    np.testing.assert_allclose(K.rotation(th) @ Rt, np.eye(3), atol=TIGHT)
    xi_world = np.array([0.4, 0.1, -0.3])
    phi = K.inverse_kinematics(rb, xi_world, theta=th)
    np.testing.assert_allclose(K.forward_kinematics(rb, phi, theta=th).twist, xi_world,
                               atol=TIGHT)
    # robot frame: the world x velocity seen from a robot turned by θ
    np.testing.assert_allclose(phi, K.inverse_kinematics(rb, K.rotation(th) @ xi_world),
                               atol=TIGHT)


# -- property-based: random layouts ---------------------------------------------------------
_angle = st.floats(-math.pi, math.pi, allow_nan=False)


@st.composite
def layouts(draw, max_wheels=5):
    """Random wheel tables: (table dict, steering angles, parametrised?)."""
    n = draw(st.integers(2, max_wheels))
    use_params = draw(st.booleans())
    wheels, params = [], {}
    for i in range(n):
        kind = draw(st.sampled_from(["swedish", "castor", "fixed", "steered"]))
        l = draw(st.floats(0.05, 1.0))
        r = draw(st.floats(0.02, 0.3))
        w = {"name": f"w{i}", "type": kind, "alpha": draw(_angle), "beta": draw(_angle),
             "l": l, "r": r}
        if use_params:
            params[f"l{i}"], params[f"r{i}"] = l, r
            w["l"], w["r"] = f"l{i}", f"r{i}"
        if kind == "swedish":
            w["gamma"] = draw(st.floats(-1.2, 1.2))
        if kind == "castor":
            w["d"] = draw(st.floats(0.01, 0.1))
            w["driven"] = draw(st.booleans())
        elif kind != "swedish":
            w["driven"] = draw(st.booleans())
        wheels.append(w)
    n_steer = sum(w["type"] == "steered" for w in wheels)
    steer = draw(st.lists(st.floats(-1.0, 1.0), min_size=n_steer, max_size=n_steer))
    return {"parameters": params, "wheels": wheels}, steer


def _robot(data):
    rb = robot_from_dict(data)
    pos = rb.positions()
    assume(all(math.dist(p, q) > 1e-2 for i, p in enumerate(pos) for q in pos[i + 1:]))
    return rb


def _well_conditioned_rank(a: np.ndarray) -> None:
    """Reject matrices whose rank is a near tie (rank decisions must be structural)."""
    if a.size:
        s = np.linalg.svd(a, compute_uv=False)
        ref = max(1.0, s[0])
        assume(not np.any((s > 1e-11 * ref) & (s < 1e-5 * ref)))


PROPS = settings(max_examples=50, deadline=None,
                 suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


@PROPS
@given(layouts(), st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3), _angle)
def test_inverse_then_forward_is_identity_on_admissible_twists(layout, coeffs, theta):
    data, steer = layout
    rb = _robot(data)
    c = K.constraint_matrices(rb, steer)
    N = _null(c.C1)
    assume(N.shape[1] >= 1)
    d = np.array(c.driven)
    assume(d.any())
    A = np.vstack([c.J1[d], c.C1])
    s = np.linalg.svd(A, compute_uv=False)
    assume(s.size == 3 and s[-1] > 1e-3 * s[0])  # driven wheels determine the twist
    event(f"delta_m = {N.shape[1]}")
    xi = N @ np.array(coeffs[: N.shape[1]])
    assume(np.linalg.norm(xi) > 1e-3)
    phi = K.inverse_kinematics(rb, xi, steer)
    fk = K.forward_kinematics(rb, phi[d], steer)
    assert fk.consistent
    np.testing.assert_allclose(fk.twist, xi, atol=1e-9 * max(1, np.abs(xi).max()))
    # the same in the world frame
    xi_w = K.rotation(theta).T @ xi
    phi_w = K.inverse_kinematics(rb, xi_w, steer, theta=theta)
    np.testing.assert_allclose(phi_w, phi, atol=1e-9 * max(1, np.abs(phi).max()))
    np.testing.assert_allclose(K.forward_kinematics(rb, phi_w[d], steer, theta=theta).twist,
                               xi_w, atol=1e-9 * max(1, np.abs(xi).max()))


@PROPS
@given(layouts(), st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_rows_are_contact_point_velocities(layout, twist):
    # Rigid body: the centre of wheel i at p_i = l_i (cos α_i, sin α_i) moves at
    # v_i = (ẋ − ω p_y, ẏ + ω p_x). Rolling rows project v_i on the rolling direction
    # (Swedish: the direction turned by γ), sliding rows on the axle e = (cos(α+β), sin(α+β)).
    data, steer = layout
    rb = robot_from_dict(data)
    xi = np.array(twist)
    c = K.constraint_matrices(rb, steer)
    t, betas = rb.table(), K.wheel_betas(rb, steer)
    slide = []
    for i, (w, (px, py)) in enumerate(zip(rb.wheels, rb.positions())):
        vi = np.array([xi[0] - xi[2] * py, xi[1] + xi[2] * px])
        a = t["alpha"][i] + betas[i] + (t["gamma"][i] if w.kind == "swedish" else 0.0)
        assert c.J1[i] @ xi == pytest.approx(np.array([np.sin(a), -np.cos(a)]) @ vi, abs=1e-12)
        if w.constrains_sliding:
            e = np.array([np.cos(t["alpha"][i] + betas[i]), np.sin(t["alpha"][i] + betas[i])])
            slide.append((w.steerable, e @ vi))
    expected = [s for steered, s in slide if not steered] + [s for steered, s in slide if steered]
    np.testing.assert_allclose(c.C1 @ xi, expected, atol=1e-12)


@PROPS
@given(layouts())
def test_sympy_and_numpy_rows_agree(layout):
    data, steer = layout
    rb = robot_from_dict(data)
    cn = K.constraint_matrices(rb, steer)
    ce = S.constraints(rb, [sp.Rational(repr(s)) for s in steer], numeric=True)

    def f(m):
        m = sp.Matrix(m)
        assert not m.free_symbols
        return np.array(m.evalf(30), dtype=float).reshape(m.shape)

    for name in ("J1", "C1", "C1f", "C1s"):
        a, b = f(getattr(ce, name)), getattr(cn, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(f(ce.J2).ravel(), cn.J2, rtol=0, atol=1e-12)
    assert ce.driven == cn.driven


@PROPS
@given(layouts(), _angle)
def test_class_is_invariant_under_rotating_the_frame(layout, phi):
    data, steer = layout
    rb = _robot(data)
    rot = {**data, "wheels": [{**w, "alpha": w["alpha"] + phi} for w in data["wheels"]]}
    rb2 = robot_from_dict(rot)
    for s in (steer, *(K._generic(rb, k) for k in range(4))):  # the angles mobility() uses
        _well_conditioned_rank(K.constraint_matrices(rb, s).C1)
        _well_conditioned_rank(K.constraint_matrices(rb, s).C1s)
    m1, m2 = K.mobility(rb), K.mobility(rb2)
    event(f"class {m1.class_} {m1.name}")
    assert (m1.delta_m, m1.delta_s, m1.class_, m1.name, m1.steering_effective) == (
        m2.delta_m, m2.delta_s, m2.class_, m2.name, m2.steering_effective)
    c1, c2 = K.constraint_matrices(rb, steer), K.constraint_matrices(rb2, steer)
    assert np.linalg.matrix_rank(c1.C1) == np.linalg.matrix_rank(c2.C1)
    # twists transform with T = diag(Rot(φ), 1): C1' T = C1, J1' T = J1, N' = T N
    cp, sp_ = math.cos(phi), math.sin(phi)
    T = np.array([[cp, -sp_, 0], [sp_, cp, 0], [0, 0, 1]])
    np.testing.assert_allclose(c2.C1 @ T, c1.C1, atol=1e-12)
    np.testing.assert_allclose(c2.J1 @ T, c1.J1, atol=1e-12)
    P1, P2 = m1.null_space @ m1.null_space.T, m2.null_space @ m2.null_space.T
    np.testing.assert_allclose(P2, T @ P1 @ T.T, atol=1e-8)


# -- jax.numpy -----------------------------------------------------------------------------------
jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)
jnp = jax.numpy


def _as_np(c):
    return [np.asarray(x) for x in (c.J1, c.J2, c.C1, c.C1f, c.C1s)]


@PROPS
@given(layouts(max_wheels=4))
def test_jax_rows_match_numpy(layout):
    data, steer = layout
    rb = robot_from_dict(data)
    for a, b in zip(_as_np(K.constraint_matrices(rb, steer, xp=jnp)),
                    _as_np(K.constraint_matrices(rb, steer))):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


def _table(rb):
    return {k: jnp.asarray(v, dtype=jnp.float64) for k, v in rb.table().items()
            if k in ("alpha", "beta", "l", "r", "gamma")}


def _perturbed(data, k):
    """Same structure, different numbers (a second table for one compiled function)."""
    wheels = []
    for i, w in enumerate(data["wheels"]):
        rb_w = {**w}
        for key, dv in (("alpha", 0.01), ("l", 0.003), ("r", 0.001)):
            if isinstance(w[key], (int, float)):
                rb_w[key] = w[key] + dv * (k + i + 1)
        wheels.append(rb_w)
    return {**data, "wheels": wheels}


@pytest.mark.parametrize("name", ["5 omni (seed)", "tricycle", "ackermann car", "4 mecanum"])
def test_constraint_matrices_under_jit_with_traced_table(name):
    rb = EXAMPLES[name]()
    ng = len(rb.groups)
    traces = []

    @jax.jit
    def rows(tab, steer):
        traces.append(1)
        c = K.constraint_matrices(rb, [steer[i] for i in range(ng)], xp=jnp, table=tab)
        J = K.forward_jacobian(rb, [steer[i] for i in range(ng)], xp=jnp, table=tab)
        return c.J1, c.J2, c.C1, J

    steer = np.linspace(0.2, 0.5, ng)
    data = {"wheels": [{"name": w.name, "type": w.kind, "alpha": rb.table()["alpha"][i],
                        "beta": rb.table()["beta"][i], "l": rb.table()["l"][i],
                        "r": rb.table()["r"][i], **({"gamma": rb.table()["gamma"][i]}
                                                    if w.kind == "swedish" else {})}
                       for i, w in enumerate(rb.wheels)],
            "steering": [{"name": g.name, "type": g.kind, "wheels": list(g.wheels),
                          **({"wheelbase": rb.value(g.wheelbase)} if g.wheelbase else {})}
                         for g in rb.groups if g.kind != "single"]}
    for k in range(3):
        rk = robot_from_dict(_perturbed(data, k)) if k else rb
        out = rows(_table(rk), jnp.asarray(steer))
        ref = K.constraint_matrices(rk, list(steer))
        for a, b in zip(out, (ref.J1, ref.J2, ref.C1, K.forward_jacobian(rk, list(steer)))):
            np.testing.assert_allclose(np.asarray(a), b, rtol=0, atol=1e-12)
    assert len(traces) == 1  # the table was a traced argument: no retrace for new numbers

    # vmap over a batch of tables
    tabs = [_table(robot_from_dict(_perturbed(data, k))) for k in (1, 2)]
    batch = {key: jnp.stack([t[key] for t in tabs]) for key in tabs[0]}
    J1b = jax.vmap(lambda t: rows(t, jnp.asarray(steer))[0])(batch)
    for i, k in enumerate((1, 2)):
        ref = K.constraint_matrices(robot_from_dict(_perturbed(data, k)), list(steer))
        np.testing.assert_allclose(np.asarray(J1b[i]), ref.J1, rtol=0, atol=1e-12)


def test_jax_rotation_and_gradient():
    np.testing.assert_allclose(np.asarray(K.rotation(0.4, xp=jnp)), K.rotation(0.4), atol=1e-15)
    rb = tricycle()
    tab = _table(rb)

    def front_slide_omega(alpha):  # d/dα of the C1 entry l sin β does not depend on α
        t = {**tab, "alpha": alpha}
        return K.constraint_matrices(rb, [0.3], xp=jnp, table=t).C1[2, 0]

    g = jax.grad(front_slide_omega)(tab["alpha"])
    # C1[2, 0] = cos(α_F + β_F): derivative −sin(α_F + β_F) on α_F only
    aF, bF = float(tab["alpha"][2]), float(tab["beta"][2]) + 0.3
    np.testing.assert_allclose(np.asarray(g), [0, 0, -math.sin(aF + bF)], atol=1e-15)


# -- edge cases: Ackermann reference point, driven passive wheels, singular rows -------------
@pytest.mark.parametrize("x_rear", [-0.25, -0.5, 0.1])
@pytest.mark.parametrize("delta", [0.3, -0.45])
def test_ackermann_with_reference_point_off_the_rear_axle(x_rear, delta):
    """A car referenced anywhere on its centre line (rear axle at x = x_rear, front at
    x_rear + L): every axle meets the others at the ICR (x_rear, L / tan δ)."""
    L, t = 0.5, 0.25
    rb = robot_from_dict({"wheels": [
        _along_x("RL", "fixed", x_rear, t), _along_x("RR", "fixed", x_rear, -t),
        _along_x("FL", "steered", x_rear + L, t), _along_x("FR", "steered", x_rear + L, -t)],
        "steering": [{"name": "front", "type": "ackermann", "wheels": ["FL", "FR"],
                      "wheelbase": L}]})
    assert K.diagnose(rb) == []
    assert (K.mobility(rb).class_, K.mobility(rb).name) == ((1, 1), "car-like")
    icr = (x_rear, L / math.tan(delta))
    assert _span_contains(K.mobility(rb, [delta]).null_space, [icr[1], -icr[0], 1])
    # each wheel plane is perpendicular to the line from the wheel to the ICR (independent)
    tab, betas = rb.table(), K.wheel_betas(rb, [delta])
    for a, b, li in zip(tab["alpha"], betas, tab["l"]):
        u = np.array([math.sin(a + b), -math.cos(a + b)])
        to_icr = np.array(icr) - li * np.array([math.cos(a), math.sin(a)])
        assert abs(u @ to_icr) < 1e-12 * np.linalg.norm(to_icr)


def test_ackermann_with_split_rear_axles_says_why():
    L, t = 0.5, 0.25
    rb = robot_from_dict({"wheels": [
        _along_x("RL", "fixed", -0.25, t), _along_x("RR", "fixed", -0.1, -t),
        _along_x("FL", "steered", 0.25, t), _along_x("FR", "steered", 0.25, -t)],
        "steering": [{"name": "front", "type": "ackermann", "wheels": ["FL", "FR"],
                      "wheelbase": L}]})
    text = " ".join(K.diagnose(rb))
    assert "cannot move" in text and "'RR' are not on that line" in text
    assert "declare them as one [[steering]] group" not in text


@pytest.mark.parametrize("kind, extra, words", [
    ("castor", {"d": 0.05}, "swivel angle"),
    ("spherical", {}, "no spin axis"),
])
def test_driven_castor_or_spherical_wheel_is_refused(kind, extra, words):
    rb = robot_from_dict({"wheels": [
        _w("R", "fixed", "-pi/2", "pi", 0.25, 0.1), _w("L", "fixed", "pi/2", 0, 0.25, 0.1),
        _w("c", kind, "pi", 0, 0.3, 0.05, driven=True, **extra)]})
    problems = K.diagnose(rb)
    assert any("wheel 'c' is declared driven" in p and words in p for p in problems)
    with pytest.raises(LayoutError, match="driven = false"):
        K.check_layout(rb)
    # the same wheel passive is fine
    ok = robot_from_dict({"wheels": [
        _w("R", "fixed", "-pi/2", "pi", 0.25, 0.1), _w("L", "fixed", "pi/2", 0, 0.25, 0.1),
        _w("c", kind, "pi", 0, 0.3, 0.05, **extra)]})
    assert K.diagnose(ok) == []


def test_inverse_kinematics_of_a_wheel_at_gamma_pi_half_is_an_error():
    rb = robot_from_dict({"wheels": [
        *(_w(str(i), "swedish", f"2*pi*{i}/3", 0, 0.2, 0.04) for i in range(3)),
        _w("s", "swedish", "pi/4", 0, 0.1, 0.04, gamma="pi/2", driven=False)]})
    xi = np.array([0.1, 0.2, 0.3])
    with pytest.raises(LayoutError, match=r"wheel\(s\) 's' \(swedish, gamma = 1.5708"):
        K.inverse_kinematics(rb, xi)
    with pytest.raises(LayoutError, match="'s'"):
        K.inverse_kinematics(rb, xi, wheels=["1", "s"])
    # the determined wheels are still available, by their own rolling rows
    phi = K.inverse_kinematics(rb, xi, wheels="driven")
    c = K.constraint_matrices(rb)
    np.testing.assert_allclose(phi * c.J2[:3], c.J1[:3] @ xi, atol=TIGHT)
    np.testing.assert_array_equal(K.inverse_kinematics(rb, xi, wheels=["2", "0"]), phi[[2, 0]])
    with pytest.raises(InputError, match="no wheel named 'x'"):
        K.inverse_kinematics(rb, xi, wheels=["x"])
    # its row [cos(α+β), sin(α+β), l sin β] is a sliding constraint (a fixed wheel's), which
    # the Swedish-wheel model does not impose: the layout is refused, not silently omni
    a = math.pi / 4  # wheel at l = 0.1 m, β = 0: l sin β = 0
    np.testing.assert_allclose(c.J1[3], [math.cos(a), math.sin(a), 0.0], atol=1e-15)
    with pytest.raises(LayoutError, match="'s'.*sliding constraint like a fixed wheel's"):
        K.check_layout(rb)
