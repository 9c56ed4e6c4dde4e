"""wmrsim.inputs.wheel_speeds: wheel speeds along a path (Guide 1's eq. 13 and variants), tables,
files and the exact reconstruction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.angles import wrap_angle
from wmrsim.errors import InputError
from wmrsim.inputs.paths import PosePath, circle, line, polyline
from wmrsim.inputs.wheel_speeds import (
    WheelSpeeds,
    path_error,
    reconstruct,
    wheel_speed_table,
    wheel_speeds,
    write_wheel_speeds_csv,
)
from wmrsim.kinematics.constraints import inverse_kinematics
from wmrsim.kinematics.robot import robot_from_dict

R_BODY, R_WHEEL, N_WHEELS = 0.2, 0.04, 5
ALPHAS = 2 * np.pi * np.arange(N_WHEELS) / N_WHEELS


@pytest.fixture(scope="module")
def omni():
    """Guide 1's 5-wheel omni robot: Swedish wheels γ = 0, α_i = 2π(i−1)/5, l = R = 0.2 m."""
    return robot_from_dict({"name": "omni5", "parameters": {"R": R_BODY, "r": R_WHEEL},
                            "wheels": [{"name": str(i + 1), "type": "swedish",
                                        "alpha": f"2*pi*{i}/5", "beta": 0, "l": "R", "r": "r",
                                        "gamma": 0} for i in range(N_WHEELS)]})


@pytest.fixture(scope="module")
def diff():
    """Differential drive (docs/physics.md §1.4), half axle 0.25 m, r = 0.1 m, plus a castor."""
    return robot_from_dict({"wheels": [
        {"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi", "l": 0.25, "r": 0.1},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.1},
        {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.05, "d": 0.05}]})


def guide1_path() -> PosePath:
    """Guide 1 problem 2: line (0,0) → (2,0) in 20 points, θ: 0 → 2π, t_s = 0.5 s."""
    return line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})


def closed_form_J() -> np.ndarray:
    """docs/physics.md §1.4: J = r (2/N) [sin α_i; −cos α_i; −1/(2R)] (3 × 5)."""
    return R_WHEEL * (2 / N_WHEELS) * np.vstack(
        [np.sin(ALPHAS), -np.cos(ALPHAS), -np.ones(N_WHEELS) / (2 * R_BODY)])


def R_T(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- wheel speeds ----------------------------------------------------------------------------
def test_forward_jacobian_is_the_closed_form(omni):
    from wmrsim.kinematics.constraints import forward_jacobian

    np.testing.assert_allclose(forward_jacobian(omni), closed_form_J(), atol=1e-15)


@pytest.mark.parametrize("method", ["difference", "difference-mid", "difference-arc", "spline"])
def test_pure_translation_equals_inverse_kinematics(omni, method):
    """Fixed heading, constant velocity: φ̇ = J1 R(θ) v / r (J1 rows [sin α, −cos α, −l])."""
    th = 0.7
    p = line((0.2, -0.1), (1.7, 0.9), n=11, ts=0.4, heading=th)
    v = np.array([1.5, 1.0, 0.0]) / 4.0  # (Δx, Δy) / (10 · 0.4 s)
    J1 = np.column_stack([np.sin(ALPHAS), -np.cos(ALPHAS), -R_BODY * np.ones(N_WHEELS)])
    Rw = np.array([[math.cos(th), math.sin(th), 0], [-math.sin(th), math.cos(th), 0], [0, 0, 1]])
    expect = J1 @ Rw @ v / R_WHEEL
    ws = wheel_speeds(omni, p, method)
    assert ws.names == tuple(f"phi_dot_{i}" for i in range(1, 6))
    rows = 10 if method != "spline" else 11
    assert ws.phi_dot.shape == (rows, 5)
    np.testing.assert_allclose(ws.phi_dot, np.tile(expect, (rows, 1)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(expect, inverse_kinematics(omni, v, theta=th), atol=1e-12)
    np.testing.assert_allclose(ws.residual, 0, atol=1e-14)


def test_difference_is_exactly_guide1_eq13(omni):
    """φ̇_k = J_I(θ_k)# (P_{k+1} − P_k)/t_s with J_I = R(θ)ᵀ J, computed independently."""
    p = guide1_path()
    J = closed_form_J()
    expect = np.array([np.linalg.pinv(R_T(p.theta[k]) @ J) @ (p.pose[k + 1] - p.pose[k]) / 0.5
                       for k in range(p.n - 1)])
    ws = wheel_speeds(omni, p, ik="pinv")  # default method, Guide 1's pseudoinverse
    assert ws.method == "difference" and ws.hold == "previous" and ws.ik == "pinv"
    np.testing.assert_array_equal(ws.t, p.t)
    assert ws.phi_dot.shape == (19, 5)
    np.testing.assert_allclose(ws.phi_dot, expect, rtol=0, atol=1e-12)
    # and with a random path and uneven times
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.1, 0.6, 15))
    q = PosePath(t, np.column_stack([rng.normal(size=(15, 2)), rng.uniform(-1, 1, 15)]))
    d = np.diff(q.pose, axis=0) / np.diff(t)[:, None]
    expect = np.array([np.linalg.pinv(R_T(q.theta[k]) @ J) @ d[k] for k in range(14)])
    np.testing.assert_allclose(wheel_speeds(omni, q, ik="pinv").phi_dot, expect, rtol=0,
                               atol=1e-12)


def test_heading_difference_is_wrapped(omni):
    """θ: 3.0 → −3.0 crosses π: a +0.283 rad turn, not −6 rad."""
    p = PosePath([0.0, 1.0], [[0, 0, 3.0], [0, 0, -3.0]])
    ws = wheel_speeds(omni, p)
    omega = closed_form_J() @ ws.phi_dot[0]
    np.testing.assert_allclose(omega, [0, 0, 2 * np.pi - 6.0], atol=1e-13)
    back = reconstruct(omni, ws.t, ws.phi_dot, p.pose[0])
    assert path_error(p, back)["max_heading"] < 1e-13
    assert back.theta[-1] == pytest.approx(2 * np.pi - 3.0)
    # the spline method unwraps a wrapped heading before fitting
    th = wrap_angle(2.6 + 0.2 * np.arange(8))
    q = PosePath(np.arange(8.0), np.column_stack([np.zeros(8), np.zeros(8), th]))
    assert np.abs(np.diff(th)).max() > 6
    wss = wheel_speeds(omni, q, "spline")
    np.testing.assert_allclose((closed_form_J() @ wss.phi_dot.T)[2], 0.2, atol=1e-12)


def test_difference_reconstruction_of_translation_is_exact(omni):
    p = polyline([(0, 0), (1.0, 0.3), (0.5, 1.2), (-0.4, 0.8)], n=40, ts=0.2, heading=-1.1)
    ws = wheel_speeds(omni, p, "difference")
    back = reconstruct(omni, ws.t, ws.phi_dot, p.pose[0])
    e = path_error(p, back)
    assert e["max_position"] < 1e-12 and e["max_heading"] < 1e-12


def test_guide1_path_reconstruction_errors(omni):
    """The finding: eq. 13 (θ_k) drifts on Guide 1's path; the midpoint heading nearly fixes
    it; the arc form hits every point. Numbers are those reported in the docs."""
    p = guide1_path()
    err = {}
    for m in ("difference", "difference-mid", "difference-arc"):
        ws = wheel_speeds(omni, p, m)
        err[m] = path_error(p, reconstruct(omni, ws.t, ws.phi_dot, p.pose[0]))
    ws = wheel_speeds(omni, p, "spline")
    err["spline"] = path_error(p, reconstruct(omni, ws.t, ws.phi_dot, p.pose[0], hold="linear"))
    # each eq. 13 step is turned by Δθ/2 = π/19: the end point drifts sideways by ≈ 0.33 m
    assert err["difference"]["final_position"] == pytest.approx(0.3297, abs=1e-3)
    assert err["difference-mid"]["final_position"] == pytest.approx(0.00910, abs=1e-4)
    assert err["difference-arc"]["max_position"] < 1e-12
    assert 0.01 < err["spline"]["max_position"] < 0.03
    for e in err.values():  # the heading is right in every variant (ω = Δθ/t_s exactly)
        assert e["max_heading"] < 1e-12
    # midpoint: the chord is shortened by S = sin(π/19)/(π/19) per step, no sideways drift
    S = math.sin(math.pi / 19) / (math.pi / 19)
    assert err["difference-mid"]["final_position"] == pytest.approx(2 * (1 - S), rel=1e-9)


def test_difference_arc_follows_circle_with_differential_drive(diff):
    """Tangent heading on a circle: the arc form is admissible for a differential robot (zero
    residual, exact reconstruction); eq. 13 asks for a sideways slip (non-zero residual)."""
    p = circle((0, 1.0), 1.0, n=25, ts=0.2, start_angle=-np.pi / 2, sweep=3.0)
    arc = wheel_speeds(diff, p, "difference-arc")
    assert np.abs(arc.residual).max() < 1e-12
    back = reconstruct(diff, arc.t, arc.phi_dot, p.pose[0])
    assert path_error(p, back)["max_position"] < 1e-12
    eq13 = wheel_speeds(diff, p, "difference")
    assert np.abs(eq13.residual[:, :2]).max() > 1e-2
    assert arc.names == ("phi_dot_R", "phi_dot_L")


def test_steer_is_passed_through_for_car_like_robot():
    """Tricycle (docs/physics.md §1.4, consistent table), rear wheels driven, front steered at β_s:
    on the circle of radius d / tan β_s the arc form is exact and r φ̇_L,R = v ∓ b ω."""
    b, d, r, bs = 0.3, 0.5, 0.1, 0.3
    car = robot_from_dict({"wheels": [
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": b, "r": r},
        {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": -b, "r": r},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": d, "r": r,
         "driven": False}]})
    rho = d / math.tan(bs)
    p = circle((0, rho), rho, n=30, ts=0.1, start_angle=-np.pi / 2, sweep=2.0)
    ws = wheel_speeds(car, p, "difference-arc", steer=[bs])
    assert ws.steer == (bs,) and np.abs(ws.residual).max() < 1e-12
    back = reconstruct(car, ws.t, ws.phi_dot, p.pose[0], steer=[bs])
    assert path_error(p, back)["max_position"] < 1e-12
    v, om = rho * 2.0 / 2.9, 2.0 / 2.9
    np.testing.assert_allclose(ws.phi_dot * r, np.tile([v - b * om, v + b * om], (29, 1)),
                               atol=1e-12)
    with pytest.raises(InputError, match="steer"):
        wheel_speeds(car, p, steer=[0.1, 0.2])


def test_spline_derivative_converges_on_circle(omni):
    rho, T, sweep = 1.5, 10.0, 3.0
    errs = []
    for n in (21, 41, 81):
        p = circle((0.3, -0.2), rho, n, T / (n - 1), start_angle=0.4, sweep=sweep)
        ws = wheel_speeds(omni, p, "spline")
        om = sweep / T
        phi = 0.4 + om * p.t
        ref = np.array([inverse_kinematics(omni, [-rho * om * np.sin(f), rho * om * np.cos(f),
                                                  om], theta=th)
                        for f, th in zip(phi, p.theta, strict=True)])
        errs.append(np.abs(ws.phi_dot - ref).max())
    assert errs[-1] < 2e-4
    assert errs[0] / errs[1] > 6 and errs[1] / errs[2] > 6  # ≈ third order (natural ends)
    fine = wheel_speeds(omni, p, "spline", refine=4)
    assert fine.t.shape == (321,) and fine.phi_dot.shape == (321, 5)
    np.testing.assert_allclose(fine.t[::4], p.t, atol=1e-12)
    np.testing.assert_allclose(fine.phi_dot[::4], ws.phi_dot, atol=1e-10)


def test_wheel_speed_errors(omni):
    p = guide1_path()
    with pytest.raises(InputError, match=r"^method: .*'spline'"):
        wheel_speeds(omni, p, "splin")
    with pytest.raises(InputError, match=r"^refine: "):
        wheel_speeds(omni, p, "difference", refine=2)
    with pytest.raises(InputError, match=r"^path: "):
        wheel_speeds(omni, p.pose)


# -- tables and files ------------------------------------------------------------------------
def test_wheel_speed_table_and_csv(omni, tmp_path):
    p = guide1_path()
    ws = wheel_speeds(omni, p)
    t, v = wheel_speed_table(ws)
    assert t.shape == (20,) and v.shape == (20, 5)
    np.testing.assert_array_equal(v[:-1], ws.phi_dot)
    np.testing.assert_array_equal(v[-1], ws.phi_dot[-1])
    with pytest.raises(InputError, match=r"^hold: .*previous"):
        wheel_speed_table(ws, "linear")
    with pytest.raises(InputError, match=r"^hold: "):
        ws.table("zoh")
    f = tmp_path / "speeds.csv"
    ws.to_csv(f)
    lines = f.read_text().splitlines()
    assert lines[0] == "t,phi_dot_1,phi_dot_2,phi_dot_3,phi_dot_4,phi_dot_5"
    data = np.loadtxt(f, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], t)
    np.testing.assert_array_equal(data[:, 1:], v)
    # the table rows, read back as a zero-order hold, reconstruct the same path
    back = reconstruct(omni, data[:, 0], data[:, 1:], p.pose[0])
    assert path_error(p, back)["max_position"] == pytest.approx(0.3297, abs=1e-3)
    g = tmp_path / "w.csv"
    write_wheel_speeds_csv(g, [0, 1], [[1, 2], [3, 4]], ["a", "phi_dot_b"])
    assert g.read_text().splitlines()[0] == "t,phi_dot_a,phi_dot_b"
    with pytest.raises(InputError, match=r"^speeds: "):
        write_wheel_speeds_csv(g, [0, 1], [[1, 2]], ["a", "b"])
    sp = wheel_speeds(omni, p, "spline")
    ts_, vs = sp.table("previous")
    np.testing.assert_array_equal(vs, sp.phi_dot)
    assert sp.table()[1].shape == (20, 5)
    assert isinstance(sp, WheelSpeeds) and sp.units == ("rad/s",) * 5


# -- exact reconstruction --------------------------------------------------------------------
def _ivp(omni, t, speeds, pose0, hold):
    from scipy.integrate import solve_ivp

    J = closed_form_J()

    def rhs(tt, q, k):
        if hold == "previous":
            ph = speeds[k]
        else:
            a = (tt - t[k]) / (t[k + 1] - t[k])
            ph = (1 - a) * speeds[k] + a * speeds[k + 1]
        return R_T(q[2]) @ J @ ph

    q = np.array(pose0, dtype=float)
    out = [q]
    for k in range(len(t) - 1):
        sol = solve_ivp(rhs, (t[k], t[k + 1]), q, args=(k,), method="DOP853", rtol=1e-13,
                        atol=1e-13)
        q = sol.y[:, -1]
        out.append(q)
    return np.array(out)


@pytest.mark.parametrize("hold", ["previous", "linear"])
def test_exact_integration_matches_solve_ivp(omni, hold):
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 0.8, 12))])
    speeds = rng.normal(scale=20.0, size=(13, 5))  # ω up to a few rad/s, large turns per step
    speeds[3] = speeds[3] - speeds[3].mean()  # an interval with ω = 0 exactly
    pose0 = [0.3, -0.4, 2.0]
    back = reconstruct(omni, t, speeds, pose0, hold=hold)
    ref = _ivp(omni, t, speeds, pose0, hold)
    assert np.abs(np.diff(ref[:, 2])).max() > 1.0
    np.testing.assert_allclose(back.pose, ref, rtol=0, atol=1e-9)
    if hold == "previous":  # m − 1 rows (one per interval) give the same result
        np.testing.assert_array_equal(reconstruct(omni, t, speeds[:-1], pose0).pose, back.pose)


def test_arc_formula_small_rotation_limit(omni):
    """ω h → 0: the safe form matches the straight step, and is continuous in ω."""
    J = closed_form_J()
    base = np.linalg.pinv(J) @ np.array([0.3, -0.2, 0.0])
    nullw = np.linalg.pinv(J) @ np.array([0.0, 0.0, 1.0])
    p0 = [0.0, 0.0, 0.5]
    straight = reconstruct(omni, [0.0, 2.0], [base], p0).pose[-1]
    c, s = math.cos(0.5), math.sin(0.5)
    np.testing.assert_allclose(straight, [2 * (0.3 * c + 0.2 * s), 2 * (0.3 * s - 0.2 * c), 0.5],
                               atol=1e-15)
    for eps in (1e-14, 1e-10, 1e-7):
        tiny = reconstruct(omni, [0.0, 2.0], [base + eps * nullw], p0).pose[-1]
        np.testing.assert_allclose(tiny, straight, atol=5 * eps + 1e-15)


def test_reconstruct_and_error_inputs(omni):
    p = guide1_path()
    ws = wheel_speeds(omni, p)
    with pytest.raises(InputError, match=r"^speeds: .*\(19, 5\) or \(20, 5\)"):
        reconstruct(omni, ws.t, ws.phi_dot[:, :4], p.pose[0])
    with pytest.raises(InputError, match=r"^speeds: .*\(20, 5\)"):
        reconstruct(omni, ws.t, ws.phi_dot, p.pose[0], hold="linear")
    with pytest.raises(InputError, match=r"^pose0: "):
        reconstruct(omni, ws.t, ws.phi_dot, [0, 0])
    with pytest.raises(InputError, match=r"^t: "):
        reconstruct(omni, ws.t[::-1], ws.phi_dot, p.pose[0])
    with pytest.raises(InputError, match=r"^hold: "):
        reconstruct(omni, ws.t, ws.phi_dot, p.pose[0], hold="cubic")
    with pytest.raises(InputError, match=r"^reconstructed: "):
        path_error(p, np.zeros((3, 3)))
    e = path_error(p, p.pose + [0.0, 0.0, 2 * np.pi])  # heading error is wrapped
    assert e["max_heading"] < 1e-12 and e["max_position"] == 0.0
    # a finer reconstruction is compared with the linear interpolant of the path
    fine = PosePath(np.linspace(0, 9.5, 77), np.column_stack(
        [np.linspace(0, 2, 77), np.zeros(77), np.linspace(0, 2 * np.pi, 77)]))
    assert path_error(p, fine)["max_position"] < 1e-14
    with pytest.raises(InputError, match=r"^reconstructed: .*outside"):
        path_error(p, PosePath([0.0, 20.0], np.zeros((2, 3))))


# -- inverse kinematics: each wheel's rolling row vs Guide 1's pseudoinverse ----------------
RADII = (0.04, 0.04, 0.05, 0.04, 0.06)


def omni_radii(radii, gammas=(0.0,) * 5):
    return robot_from_dict({"wheels": [
        {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/5", "beta": 0,
         "l": R_BODY, "r": r, "gamma": g} for i, (r, g) in enumerate(zip(radii, gammas))]})


def _robot_frame_twists(p: PosePath) -> np.ndarray:
    """ξ̇_R,k = R(θ_k) (P_{k+1} − P_k)/h_k, heading difference wrapped (eq. 13's twist)."""
    d = np.diff(p.pose, axis=0)
    d[:, 2] = wrap_angle(d[:, 2])
    xi = d / np.diff(p.t)[:, None]
    return np.array([R_T(th).T @ x for th, x in zip(p.theta[:-1], xi)])


@pytest.mark.parametrize("gammas", [(0.0,) * 5, (0.3, -0.2, 0.0, 0.5, -0.4)])
def test_rolling_ik_satisfies_every_rolling_constraint_with_unequal_radii(gammas):
    """Rows of Guide 1's robot (β = 0, l = R): [sin(α+γ), −cos(α+γ), −R cos γ]·ξ̇_R =
    r cos γ φ̇ — written out here, not taken from the library."""
    rb = omni_radii(RADII, gammas)
    p = guide1_path()
    xr = _robot_frame_twists(p)
    a, g, r = ALPHAS, np.array(gammas), np.array(RADII)
    rows = np.column_stack([np.sin(a + g), -np.cos(a + g), -R_BODY * np.cos(g)])
    ws = wheel_speeds(rb, p)  # default ik: rolling
    assert ws.ik == "rolling"
    rim = xr @ rows.T
    np.testing.assert_allclose(ws.phi_dot * r * np.cos(g), rim, rtol=0, atol=1e-15)
    assert ws.max_rolling_violation < 1e-15 and ws.ik_note() is None
    # Guide 1's eq. 13 (pseudoinverse of R(θ)ᵀ J, J = pinv(rows) diag(r cos γ)) breaks them
    J = np.linalg.pinv(rows) @ np.diag(r * np.cos(g))
    eq13 = np.array([np.linalg.pinv(R_T(th) @ J) @ (R_T(th) @ x)
                     for th, x in zip(p.theta[:-1], xr)])
    ws13 = wheel_speeds(rb, p, ik="pinv")
    np.testing.assert_allclose(ws13.phi_dot, eq13, rtol=0, atol=1e-12)
    slip = np.abs(rim - eq13 * r * np.cos(g)).max()
    assert slip > 0.05  # 0.098 m/s for γ = 0
    assert ws13.max_rolling_violation == pytest.approx(slip, rel=1e-9)
    assert ws13.ik_difference == pytest.approx(np.abs(eq13 - ws.phi_dot).max(), rel=1e-9)
    assert ws.ik_difference == ws13.ik_difference
    note = ws13.ik_note()
    assert note is not None and f"{slip:.3g} m/s" in note and "ik = 'pinv'" in note
    # both move the body along the same twist (J is onto): the paths agree
    for w in (ws, ws13):
        np.testing.assert_allclose(np.abs(w.residual).max(), 0.0, atol=1e-14)


def test_guide1_unequal_radii_slip_figure():
    ws = wheel_speeds(omni_radii(RADII), guide1_path(), ik="pinv")
    assert ws.max_rolling_violation == pytest.approx(0.0975, abs=5e-4)


@pytest.mark.parametrize("method", ["difference", "difference-arc", "spline"])
def test_equal_radii_both_inverse_kinematics_agree(omni, method):
    p = guide1_path()
    a, b = wheel_speeds(omni, p, method), wheel_speeds(omni, p, method, ik="pinv")
    np.testing.assert_allclose(a.phi_dot, b.phi_dot, rtol=0, atol=1e-12)
    assert a.ik_difference < 1e-12 and b.max_rolling_violation < 1e-14
    assert a.ik_note() is None and b.ik_note() is None


def test_ik_option_is_checked_and_singular_driven_wheel_is_refused(omni):
    with pytest.raises(InputError, match=r"ik = 'pnv'.*did you mean 'pinv'"):
        wheel_speeds(omni, guide1_path(), ik="pnv")
    # a parameter-given γ = π/2 passes the table check; the IK names the wheel
    from wmrsim.errors import LayoutError
    from wmrsim.kinematics.robot import Robot

    rb = omni_radii(RADII)
    w0 = rb.wheels[0]
    bad = Robot("bad", (type(w0)(w0.alpha, w0.beta, w0.l, w0.r, "1", True, "g"),
                        *rb.wheels[1:]), parameters={"g": math.pi / 2})
    with pytest.raises(LayoutError, match=r"driven wheel\(s\) '1' \(swedish"):
        wheel_speeds(bad, guide1_path())


def _scenario_toml(tmp_path, ik_line: str) -> str:
    wheels = "".join(
        f'[[robot.wheels]]\nname = "{i + 1}"\ntype = "swedish"\nalpha = "2*pi*{i}/5"\n'
        f"l = 0.2\nr = {r}\n" for i, r in enumerate(RADII))
    f = tmp_path / "s.toml"
    f.write_text(f'name = "uneq"\nmodel = "wheeled"\n[path]\ntype = "line"\nstart = [0, 0]\n'
                 f'end = [2, 0]\nn = 20\nts = 0.5\nheading = {{ spin = [0, "2*pi"] }}\n'
                 f'{ik_line}\n[output]\nplots = []\n[robot]\nname = "uneq"\n{wheels}',
                 encoding="utf-8")
    return str(f)


@pytest.mark.slow
def test_scenario_ik_option_and_its_report(tmp_path):
    import json

    from wmrsim.cli import _notes
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    assert load_scenario(_scenario_toml(tmp_path, "")).wheel_speeds.ik == "rolling"
    with pytest.raises(InputError, match=r"path\.ik: ik = 'eq13'.*expected one of rolling, pinv"):
        load_scenario(_scenario_toml(tmp_path, 'ik = "eq13"'))
    scn = load_scenario(_scenario_toml(tmp_path, 'ik = "pinv"'))
    res = run_scenario(scn, tmp_path / "out", animation=False)
    rep = json.loads((res.folder / "meta.json").read_text(encoding="utf-8"))["path"]
    assert rep["ik"] == "pinv"
    assert rep["max_rolling_violation"] == pytest.approx(0.0975, abs=5e-4)
    assert rep["ik_difference"] == pytest.approx(scn.wheel_speeds.ik_difference)
    assert _notes({"path": rep}) == [rep["note"]] and "0.0975 m/s" in rep["note"]
