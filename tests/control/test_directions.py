"""Every controller in both directions of travel, against independent loops of the textbook laws.

Each case runs the wmrsim closed loop and a scipy ``solve_ivp`` loop written here — the plant's
equations, the reference (a line or a circle, forward or reversing) and the controller's law,
with nothing taken from wmrsim — from the same offset start, and checks (1) that the two agree
and (2) that the robot has converged to the reference by the stated time.

Reversing is written both ways the reference API allows: ``gear = -1`` (the vehicle faces
backwards along the curve and drives it in the order given: ``ṡ > 0``, ``v = −ṡ``) on the
line, and a negative speed with ``gear = +1`` (the curve run backwards, heading its tangent)
on the circle.
"""

from __future__ import annotations

import equinox as eqx
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmrsim import simulate
from wmrsim.control import Circle, ClosedLoop, ConstantSpeed, Line, Reference
from wmrsim.control.controllers.kanayama import Kanayama
from wmrsim.control.controllers.off_axle import OffAxle
from wmrsim.control.controllers.pure_pursuit import PurePursuit
from wmrsim.control.controllers.rear_wheel import RearWheel
from wmrsim.control.controllers.stanley import Stanley
from wmrsim.models import Bicycle, Unicycle

SPEED = 0.5
PHI = 0.3                    # the line's heading
R = 2.0                      # the circle's radius (centre 0, start angle −π/2, CCW)
D = 1.0                      # the bicycle's wheelbase (its default)


def wrap(a):
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


class PathRef:
    """The test's own reference: curve point, tangent τ, curvature κ_τ by arc length, the time
    law s = ds t, and the vehicle's pose/speeds with the gear (θ_r = τ + (1 − g) π/2,
    v_r = g ṡ, ω_r = v_r g κ_τ)."""

    def __init__(self, kind, gear, ds):
        self.kind, self.g, self.ds = kind, gear, ds

    def curve(self, s):
        if self.kind == "line":
            return s * np.cos(PHI), s * np.sin(PHI), PHI, 0.0
        a = -np.pi / 2 + s / R
        return R * np.cos(a), R * np.sin(a), a + np.pi / 2, 1.0 / R

    def nearest(self, x, y, s_hint):
        """Arc length of the curve's nearest point to (x, y) (the branch nearest s_hint)."""
        if self.kind == "line":
            return x * np.cos(PHI) + y * np.sin(PHI)
        a0 = -np.pi / 2 + s_hint / R
        return s_hint + wrap(np.arctan2(y, x) - a0) * R

    def pose(self, s):
        """(x, y, θ, κ) the vehicle should have at s: heading and body curvature with gear."""
        x, y, tau, k = self.curve(s)
        return x, y, tau + (1 - self.g) * np.pi / 2, self.g * k

    def at(self, t):
        s = self.ds * t
        x, y, th, kb = self.pose(s)
        v = self.g * self.ds
        return s, x, y, th, v, v * kb

    def wm(self):
        curve = Line(0.0, 0.0, PHI) if self.kind == "line" else Circle(0.0, 0.0, R)
        return Reference(curve, ConstantSpeed(self.ds), None, float(self.g))


# -- the textbook laws, in numpy ----------------------------------------------------------
def kanayama(t, q, ref):
    _s, xr, yr, thr, vr, wr = ref.at(t)
    c, s = np.cos(q[2]), np.sin(q[2])
    ex, ey = c * (xr - q[0]) + s * (yr - q[1]), -s * (xr - q[0]) + c * (yr - q[1])
    eth = wrap(thr - q[2])
    kx, ky, kth = 1.0, 4.0, 3.0
    return vr * np.cos(eth) + kx * ex, wr + vr * ky * ey + abs(vr) * kth * np.sin(eth)


def off_axle(t, q, ref):
    _s, xr, yr, thr, vr, wr = ref.at(t)
    b, k = 0.2 * np.sign(vr), 1.0          # the point ahead in the direction of travel
    c, s = np.cos(q[2]), np.sin(q[2])
    cr, sr = np.cos(thr), np.sin(thr)
    wx = vr * cr - b * wr * sr + k * (xr + b * cr - q[0] - b * c)
    wy = vr * sr + b * wr * cr + k * (yr + b * sr - q[1] - b * s)
    return c * wx + s * wy, (-s * wx + c * wy) / b


def pursuit_curvature(t, q, ref):
    s_r = ref.at(t)[0]
    s_n = ref.nearest(q[0], q[1], s_r)
    gx, gy, _, _ = ref.curve(s_n + np.sign(ref.ds) * 0.5)     # L_d = 0.5 along the travel
    dx, dy = gx - q[0], gy - q[1]
    ly = -np.sin(q[2]) * dx + np.cos(q[2]) * dy
    return 2 * ly / (dx * dx + dy * dy)


def pure_pursuit_unicycle(t, q, ref):
    v = ref.at(t)[4]
    return v, v * pursuit_curvature(t, q, ref)


def pure_pursuit_bicycle(t, q, ref):
    return ref.at(t)[4], np.arctan(D * pursuit_curvature(t, q, ref))


def cross_heading(ref, s, x, y, th):
    px, py, pth, kb = ref.pose(s)
    return -np.sin(pth) * (x - px) + np.cos(pth) * (y - py), wrap(pth - th), kb


def stanley(t, q, ref):
    s_r, *_r, v, _w = ref.at(t)
    k, ks = 2.0, 0.1
    if v > 0:                              # front axle (Hoffmann et al. 2007)
        fx, fy = q[0] + D * np.cos(q[2]), q[1] + D * np.sin(q[2])
        e, psi, _ = cross_heading(ref, ref.nearest(fx, fy, s_r), fx, fy, q[2])
        beta = psi - np.arctan2(k * e, ks + abs(v))
    else:                                  # rear axle, the vehicle turned round
        e, psi, kb = cross_heading(ref, ref.nearest(q[0], q[1], s_r), q[0], q[1], q[2])
        beta = -psi - np.arctan2(k * e, ks + abs(v)) + np.arctan(D * kb)
    return v, np.clip(beta, -1.2, 1.2)


def rear_wheel(t, q, ref):
    s_r, *_r, v, _w = ref.at(t)
    ke, kth = 2.0, 2.0
    e, psi, kb = cross_heading(ref, ref.nearest(q[0], q[1], s_r), q[0], q[1], q[2])
    te = -psi
    w = (v * kb * np.cos(te) / (1 - kb * e) - kth * abs(v) * te
         - ke * v * np.sinc(te / np.pi) * e)                  # Paden et al. (2016)
    return v, np.arctan(D * w / v)


def unicycle(q, u):
    return [u[0] * np.cos(q[2]), u[0] * np.sin(q[2]), u[1]]


def bicycle(q, u):
    return [u[0] * np.cos(q[2]), u[0] * np.sin(q[2]), u[0] * np.tan(u[1]) / D]


CASES = {   # name: (wmrsim plant, controller, numpy law, numpy plant, t_end)
    "kanayama": (Unicycle, Kanayama, kanayama, unicycle, 16.0),
    "off_axle": (Unicycle, OffAxle, off_axle, unicycle, 16.0),
    "pure_pursuit_unicycle": (Unicycle, PurePursuit, pure_pursuit_unicycle, unicycle, 20.0),
    "pure_pursuit_bicycle": (Bicycle, PurePursuit, pure_pursuit_bicycle, bicycle, 20.0),
    "stanley": (Bicycle, Stanley, stanley, bicycle, 20.0),
    "rear_wheel": (Bicycle, RearWheel, rear_wheel, bicycle, 16.0),
}
#: (curve, gear, ṡ): forward, reversing with gear −1, reversing with a negative speed
DIRECTIONS = {"line-forward": ("line", 1, SPEED), "line-reversing": ("line", -1, SPEED),
              "circle-forward": ("circle", 1, SPEED),
              "circle-reversing": ("circle", 1, -SPEED)}
#: stated bounds at t_end: |e_cross| [m] and |e_heading| [rad] of the tracked pose
BOUND_CROSS, BOUND_HEADING = 2e-3, 5e-3
#: the wmrsim loop against the scipy loop: positions [m] and heading [rad], every 0.1 s
ORACLE_TOL = 1e-6


def start(ref):
    """The robot 0.3 m left of the reference's start, 0.1 m behind it, heading off by 0.2."""
    _s, x, y, th, _v, _w = ref.at(0.0)
    return {"x": x - 0.1 * np.cos(th) - 0.3 * np.sin(th),
            "y": y - 0.1 * np.sin(th) + 0.3 * np.cos(th), "theta": th + 0.2}


@pytest.mark.parametrize("name", list(CASES))
def test_both_directions_against_the_textbook_loop(name):
    plant_cls, ctrl_cls, law, plant_eq, t_end = CASES[name]
    loop = ClosedLoop(plant_cls(), ctrl_cls())
    for label, (kind, gear, ds) in DIRECTIONS.items():
        ref = PathRef(kind, gear, ds)
        p = eqx.tree_at(lambda q: q.reference, loop.default_params(), ref.wm())
        x0 = start(ref)
        tr = simulate(loop, x0, dict.fromkeys(loop.input_names, 0.0), (0.0, t_end), p,
                      rtol=1e-10, atol=1e-12, dt_out=0.1)
        assert tr.ok, (name, label)
        sol = solve_ivp(lambda t, q, ref=ref: plant_eq(q, law(t, q, ref)), (0.0, t_end),
                        [x0["x"], x0["y"], x0["theta"]], t_eval=tr.t, rtol=1e-11,
                        atol=1e-12, method="DOP853")
        assert sol.success
        got = np.column_stack([tr["x"], tr["y"], tr["theta"]])
        err = np.abs(got - sol.y.T).max()
        assert err < ORACLE_TOL, (name, label, err)
        # converged: the robot on the reference (Stanley forward: the FRONT axle on the
        # path, its rear axle then √(R² − d²) from the circle's centre), facing its way
        if ctrl_cls is Stanley and gear * ds > 0 and kind == "circle":
            fx = tr["x"][-1] + D * np.cos(tr["theta"][-1])
            fy = tr["y"][-1] + D * np.sin(tr["theta"][-1])
            assert abs(np.hypot(fx, fy) - R) < BOUND_CROSS, (name, label)
        else:
            assert abs(tr["e_cross"][-1]) < BOUND_CROSS, (name, label, tr["e_cross"][-1])
            assert abs(tr["e_heading"][-1]) < BOUND_HEADING, (name, label)
        # the robot drove the reference's way: its body speed has the reference's sign
        # throughout and it went along the curve in the reference's direction
        v = np.asarray(tr["v_applied"])
        assert np.all(np.sign(v[1:]) == np.sign(gear * ds)), (name, label)
        s_end = ref.nearest(tr["x"][-1], tr["y"][-1], ds * t_end)
        assert np.sign(s_end) == np.sign(ds) and abs(s_end) > 0.8 * SPEED * t_end


def test_kanayama_lyapunov_is_non_increasing_reversing():
    """V = (e_x² + e_y²)/2 + (1 − cos e_θ)/k_y along reversing loops (gear −1 on a line, a
    negative speed on a circle), computed here from the states: V̇ = −k_x e_x² −
    |v_r| k_θ sin² e_θ / k_y ≤ 0. And the issue's case: a 1e-4 rad heading error reversing
    on the reference does not grow (it grew 160× in 8 s with v_r k_θ on the heading term)."""
    loop = ClosedLoop(Unicycle(), Kanayama())
    for kind, gear, ds in (("line", -1, SPEED), ("circle", 1, -SPEED)):
        ref = PathRef(kind, gear, ds)
        p = eqx.tree_at(lambda q: q.reference, loop.default_params(), ref.wm())
        tr = simulate(loop, start(ref), {"v": 0.0, "omega": 0.0}, (0.0, 12.0), p,
                      rtol=1e-11, atol=1e-13, dt_out=0.02)
        _s, xr, yr, thr, _v, _w = ref.at(tr.t)
        c, s = np.cos(tr["theta"]), np.sin(tr["theta"])
        ex = c * (xr - tr["x"]) + s * (yr - tr["y"])
        ey = -s * (xr - tr["x"]) + c * (yr - tr["y"])
        V = 0.5 * (ex**2 + ey**2) + (1 - np.cos(wrap(thr - tr["theta"]))) / 4.0
        assert np.diff(V).max() <= 1e-10 * V[0], kind
        assert V[-1] < 1e-6 * V[0], kind
    ref = PathRef("line", -1, SPEED)
    p = eqx.tree_at(lambda q: q.reference, loop.default_params(), ref.wm())
    tr = simulate(loop, {"theta": PHI + np.pi + 1e-4}, {"v": 0.0, "omega": 0.0}, (0.0, 8.0),
                  p, rtol=1e-11, atol=1e-14)
    assert np.abs(tr["e_heading"]).max() <= 1.0001e-4
    assert abs(tr["e_heading"][-1]) < 1e-6


# -- the trailer chain's path LQR, both ways ----------------------------------------------
LT, LH = 0.66, 0.2       # one trailer: length hitch → axle, hitch offset behind the tractor


def chain_rhs(q, u):
    """One trailer (states x_1, y_1, θ_1, θ_0; inputs ω_0, v_0), from the hitch's velocity:
    H = P_0 − Lh t(θ_0), Ḣ = v_0 t(θ_0) − Lh ω_0 n(θ_0); the trailer's axle rolls along
    t(θ_1): ω_1 = n(θ_1)·Ḣ / L, v_1 = t(θ_1)·Ḣ."""
    w0, v0 = u
    b = q[3] - q[2]
    w1 = (v0 * np.sin(b) - LH * w0 * np.cos(b)) / LT
    v1 = v0 * np.cos(b) + LH * w0 * np.sin(b)
    return [v1 * np.cos(q[2]), v1 * np.sin(q[2]), w1, w0]


def chain_gain(v):
    """LQR (Q = I, R = 1, scipy's Riccati solver) on (e, ψ_1, ψ_0) about the line at v."""
    from scipy.linalg import solve_continuous_are

    A = np.array([[0, v, 0], [0, -v / LT, v / LT], [0, 0, 0]])
    B = np.array([[0.0], [-LH / LT], [1.0]])
    return (B.T @ solve_continuous_are(A, B, np.eye(3), np.eye(1))).ravel()


def trailer_path_law(t, q, ref, K, kind):
    s_r, *_r, v, _w = ref.at(t)
    px, py, pth, kb = ref.pose(ref.nearest(q[0], q[1], s_r))
    e = -np.sin(pth) * (q[0] - px) + np.cos(pth) * (q[1] - py)
    psi = wrap(np.array([q[2], q[3]]) - pth)
    rho1 = abs(kb)                 # the steady turn: trailer axle on 1/ρ_1, hitch on
    r0 = np.sqrt(1 / rho1**2 + LT**2 - LH**2) if rho1 else np.inf   # √(R_1² + L²), tractor
    beta = np.sign(kb) * (np.arctan(LT * rho1) + np.arctan(LH / r0))  # on √(R_h² − Lh²)
    xi = np.array([e, psi[0] - 0.0, psi[1] - beta])
    ratio = r0 * rho1 if rho1 else 1.0
    return v * kb - K @ xi, v * ratio


@pytest.mark.parametrize("kind, gear, ds, v_design, t_end", [
    ("line", 1, 0.5, 0.5, 30.0), ("line", -1, 0.3, -0.3, 50.0),
    ("circle", 1, 0.5, 0.5, 30.0), ("circle", 1, -0.3, -0.3, 50.0)])
def test_trailer_path_both_ways_against_the_textbook_loop(kind, gear, ds, v_design, t_end):
    """The last trailer on a line and a circle (R = 2 m), forward at 0.5 m/s and reversing at
    0.3 m/s (gear = "reverse" on the line, a negative speed on the circle), from 0.2 m off
    with the tractor turned 0.05 rad: equals the scipy loop to 1e-6, and ends within 1e-3 m of
    the path with the joint on the steady turn."""
    from wmrsim.scenario.load import scenario_from_dict

    ref = PathRef(kind, gear, ds)
    _s, x, y, th, _v, _w = ref.at(0.0)
    x0 = {"x_1": x - 0.2 * np.sin(th), "y_1": y + 0.2 * np.cos(th), "theta_1": th,
          "theta_0": th + 0.05}
    table = {"type": kind, "speed": ds, "gear": "forward" if gear > 0 else "reverse"}
    table.update({"heading": PHI} if kind == "line" else {"radius": R})
    d = {"model": "trailers", "params": {"L": [LT], "Lh": [LH]}, "initial": x0,
         "simulation": {"t_end": t_end, "rtol": 1e-10, "atol": 1e-12, "dt_out": 0.1},
         "controller": {"type": "trailer_path", "options": {"v": v_design},
                        "reference": table}}
    tr = scenario_from_dict(d).simulate()
    assert tr.ok
    K = chain_gain(v_design)
    q0 = [x0["x_1"], x0["y_1"], x0["theta_1"], x0["theta_0"]]
    sol = solve_ivp(lambda t, q: chain_rhs(q, trailer_path_law(t, q, ref, K, kind)),
                    (0.0, t_end), q0, t_eval=tr.t, rtol=1e-11, atol=1e-12, method="DOP853")
    got = np.column_stack([tr[n] for n in ("x_1", "y_1", "theta_1", "theta_0")])
    assert np.abs(got - sol.y.T).max() < 1e-6
    assert abs(tr["e_cross"][-1]) < 1e-3 and abs(tr["e_heading"][-1]) < 1e-3
    assert np.all(np.sign(tr["v_0_applied"]) == np.sign(gear * ds))


def test_controllers_refuse_what_they_cannot_drive():
    """Refusals at build time, each a clear InputError naming what to do instead."""
    from wmrsim.errors import InputError
    from wmrsim.scenario.load import scenario_from_dict

    chain = {"model": "trailers", "params": {"L": [0.66, 0.66], "Lh": [0.2, 0.2]},
             "simulation": {"t_end": 1}}
    rev = {"type": "line", "speed": -0.3}
    with pytest.raises(InputError, match="trailer_path.*lqr"):     # tracked tractor reversing
        scenario_from_dict({**chain, "controller": {"type": "trailer_tractor",
                                                    "reference": rev}})
    with pytest.raises(InputError, match="forward only"):          # gear = "reverse" too
        scenario_from_dict({**chain, "controller": {"type": "trailer_tractor", "reference": {
            "type": "line", "speed": 0.3, "gear": "reverse"}}})
    with pytest.raises(InputError, match="designed for forward"):  # gains the other way
        scenario_from_dict({**chain, "controller": {"type": "trailer_path",
                                                    "options": {"v": 0.3}, "reference": rev}})
    with pytest.raises(InputError, match="designed for reversing"):
        scenario_from_dict({**chain, "controller": {"type": "trailer_path", "options": {
            "v": -0.3}, "reference": {"type": "line", "speed": 0.3}}})
    bike = {"model": "bicycle", "simulation": {"t_end": 1}}
    with pytest.raises(InputError, match="trailers"):               # was an AttributeError
        scenario_from_dict({**bike, "controller": {"type": "trailer_path",
                                                   "options": {"v": 0.3}}})
    with pytest.raises(InputError, match="b = "):                   # a trailing point
        scenario_from_dict({"model": "unicycle", "simulation": {"t_end": 1},
                            "controller": {"type": "off_axle", "gains": {"b": -0.2}}})
    # the same refusals from Python, before a run
    from wmrsim.control.controllers.trailer_tractor import TrailerTractor
    from wmrsim.models.trailers import Trailers

    loop = ClosedLoop(Trailers(), TrailerTractor())
    p = eqx.tree_at(lambda q: q.reference, loop.default_params(),
                    Reference(Line(), ConstantSpeed(0.3), None, -1.0))
    with pytest.raises(InputError, match="forward only"):
        simulate(loop, {}, dict.fromkeys(loop.input_names, 0.0), (0.0, 1.0), p)
