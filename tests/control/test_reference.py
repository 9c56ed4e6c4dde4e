"""References a robot can follow: the kinematic identities of every reference type, the smooth
curve through typed points (through the points, C², arc length), nearest points (global and
windowed), the ends of finite references, gears, speed profiles and the curvature report.

Oracles: jax.jacfwd of the reference's own pose against (v cos θ, v sin θ, ω); scipy's
CubicSpline, quad and brentq as an independent arc-length parametrisation of the same spline;
closed forms for lines and circles."""

from __future__ import annotations

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from wmrsim._float64 import float64
from wmrsim.control.reference import (
    Circle,
    ConstantSpeed,
    Line,
    ProfileLaw,
    Reference,
    ReferenceWarning,
    SampledCurve,
    Trapezoid,
    curvature_report,
)
from wmrsim.control.table import reference_from_table
from wmrsim.errors import InputError

#: a coarse waypoint list with sharp corners (the chords turn by up to 137°)
COARSE = [[0, 0], [3, 0], [4, 2], [7, 2.5], [8, 0], [11, 0]]


def csv_reference(tmp_path, gear="forward"):
    t = np.linspace(0.0, 12.0, 37)
    x, y = 0.5 * t, 0.8 * np.sin(0.4 * t) + 0.05 * np.cos(1.3 * t)
    f = tmp_path / "log.csv"
    f.write_text("t [s],x [m],y [m]\n" + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n"
                                                 for a, b, c in zip(t, x, y)))
    return reference_from_table({"type": "csv", "file": str(f), "gear": gear}), t, x, y


def references(tmp_path, name):
    coarse = {"type": "polyline", "points": COARSE}
    return {
        "line": lambda: Reference(Line(1.0, -2.0, 0.7), ConstantSpeed(-0.4, 0.3, 0.5)),
        "line_reverse": lambda: Reference(Line(0.0, 0.0, -2.0), Trapezoid(0.6, 0.4, 3.0),
                                          gear=-1.0),
        "circle": lambda: Reference(Circle(1.0, 2.0, 1.5, 0.3, -1.0),
                                    Trapezoid(0.5, 0.3, 5.0, 1.0)),
        "circle_ccw": lambda: Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.8)),
        "polyline": lambda: reference_from_table({**coarse, "speed": 0.7}),
        "polyline_reverse": lambda: reference_from_table({**coarse, "speed": 0.7,
                                                          "gear": "reverse"}),
        "polyline_backwards": lambda: reference_from_table({**coarse, "speed": -0.5,
                                                            "s0": 12.0}),
        "polyline_profile": lambda: reference_from_table({**coarse,
                                                          "profile": {"v": 0.8, "a": 0.4}}),
        "polyline_a_lat": lambda: reference_from_table(
            {**coarse, "profile": {"v": 1.2, "a": 0.5, "a_lat": 0.3}}),
        "closed": lambda: reference_from_table({"type": "polyline", "speed": 0.5, "points": [
            [0, 0], [2, 0], [3, 1.5], [2, 3], [0, 3], [-1, 1.5], [0, 0]]}),
        "csv": lambda: csv_reference(tmp_path)[0],
        "csv_reverse": lambda: csv_reference(tmp_path, "reverse")[0],
        "spin": lambda: reference_from_table({**coarse, "speed": 0.5, "spin": [0.0, 3.0]}),
    }[name]()


def run_end(ref):
    """A time past which the reference has stood for a while (or 20 s)."""
    law = ref.law
    if isinstance(law, ProfileLaw):
        return float(law.t0) + float(np.asarray(law.ts)[-1]) + 2.0
    length = ref.curve.length()
    if math.isfinite(length) and isinstance(law, ConstantSpeed):
        return float(law.t0) + length / abs(float(law.v)) + 2.0
    return 20.0


@pytest.mark.parametrize("name", ["line", "line_reverse", "circle", "circle_ccw", "polyline",
                                  "polyline_reverse", "polyline_backwards", "polyline_profile",
                                  "polyline_a_lat", "closed", "csv", "csv_reverse", "spin"])
def test_the_kinematic_identities_hold_for_every_reference_type(tmp_path, name):
    """ẋ_r = v cos θ_r, ẏ_r = v sin θ_r, θ̇_r = ω_r to 1e-9 at 1,000 random times (the spin
    reference's θ excepted: its ω is the spin's rate), with v = gear ṡ, θ = τ + π for reverse,
    κ = gear κ_τ, ω = v κ."""
    ref = references(tmp_path, name)
    with float64():
        def pose(t):
            r = ref(t)
            return jnp.stack([r.x, r.y, r.theta])

        ts = np.random.default_rng(7).uniform(0.0, run_end(ref), 1000)
        d = np.asarray(jax.jit(jax.vmap(jax.jacfwd(pose)))(jnp.asarray(ts)))
        r = jax.jit(jax.vmap(ref))(jnp.asarray(ts))
        v, th, w = (np.asarray(q) for q in (r.v, r.theta, r.omega))
        # (a spinning reference moves along its tangent, not its heading)
        hd = np.asarray(r.tangent) + (1 - float(ref.gear)) * np.pi / 2 if name == "spin" else th
        np.testing.assert_allclose(d[:, 0], v * np.cos(hd), rtol=0, atol=1e-9)
        np.testing.assert_allclose(d[:, 1], v * np.sin(hd), rtol=0, atol=1e-9)
        if name != "spin":
            np.testing.assert_allclose(d[:, 2], w, rtol=0, atol=1e-9)
            np.testing.assert_allclose(w, v * np.asarray(r.kappa), rtol=0, atol=1e-12)
        g = float(ref.gear)
        np.testing.assert_allclose(v, g * np.asarray(r.ds), atol=0)
        if name != "spin":
            np.testing.assert_allclose(np.cos(th - np.asarray(r.tangent)), g, atol=1e-12)
        # and the time law's ṡ is the derivative of its s (through the clamp at the ends)
        ds = np.asarray(jax.jit(jax.vmap(jax.grad(lambda t: ref(t).s)))(jnp.asarray(ts)))
        np.testing.assert_allclose(ds, np.asarray(r.ds), rtol=0, atol=1e-9)
    assert np.any(np.abs(v) > 0.1)          # the identities were checked on a moving reference


def scipy_arc_length_curve(points):
    """An independent arc-length parametrisation of the natural spline through ``points``:
    scipy's CubicSpline in chord length, the arc length by adaptive quadrature, its
    inverse by root finding."""
    p = np.asarray(points, float)
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    cs = CubicSpline(u, p, bc_type="natural")

    def speed(q):
        return float(np.hypot(*cs(q, 1)))

    knots_s = np.concatenate([[0.0], np.cumsum([quad(speed, a, b, epsabs=1e-13,
                                                     epsrel=1e-13, limit=200)[0]
                                                for a, b in zip(u[:-1], u[1:])])])

    def pos(s):
        i = min(np.searchsorted(knots_s, s, side="right") - 1, len(u) - 2)
        q = brentq(lambda q: knots_s[i] + quad(speed, u[i], q, epsabs=1e-13,
                                               epsrel=1e-13, limit=200)[0] - s, u[i], u[i + 1],
                   xtol=1e-14)
        return cs(q)

    return knots_s, pos


def test_the_smooth_curve_is_the_natural_spline_in_arc_length_through_the_points():
    c = SampledCurve.from_points(COARSE)
    knots_s, pos = scipy_arc_length_curve(COARSE)
    assert c.length() == pytest.approx(knots_s[-1], abs=1e-10)
    with float64():
        at = jax.jit(jax.vmap(c.at))
        x, y, _, _ = at(jnp.asarray(knots_s))
        np.testing.assert_allclose(np.column_stack([x, y]), COARSE, atol=1e-10)  # through
        s = np.random.default_rng(3).uniform(0.0, c.length(), 25)
        x, y, _, _ = at(jnp.asarray(s))
        np.testing.assert_allclose(np.column_stack([x, y]), [pos(q) for q in s], atol=1e-9)
        # |dr/ds| = 1 and dτ/ds = κ at 1,000 random arc lengths
        s = jnp.asarray(np.random.default_rng(4).uniform(0.0, c.length(), 1000))
        J = np.asarray(jax.jit(jax.vmap(jax.jacfwd(lambda q: jnp.stack(c.at(q)[:3]))))(s))
        np.testing.assert_allclose(np.hypot(J[:, 0], J[:, 1]), 1.0, rtol=0, atol=1e-9)
        _, _, tau, k = at(s)
        np.testing.assert_allclose(J[:, 0], np.cos(tau), atol=1e-9)
        np.testing.assert_allclose(J[:, 2], k, atol=1e-9)


def test_heading_and_curvature_are_continuous_at_the_points():
    """Left and right limits at every interior knot: each segment's own polynomial at its
    end and the next one's at its start."""
    for pts in (COARSE, [[0, 0], [1, 0], [1, 1], [0, 1], [0, 2], [1, 2], [1, 3]]):
        c = SampledCurve.from_points(pts)
        u = np.asarray(c.u)
        with float64():
            for i in range(len(u) - 2):
                left = np.array([float(q) for q in c._pose(i, u[i + 1] - u[i])])
                right = np.array([float(q) for q in c._pose(i + 1, 0.0)])
                np.testing.assert_allclose(left, right, atol=1e-12)
        # natural ends: curvature 0 at both ends
        with float64():
            assert abs(float(c.at(0.0)[3])) < 1e-12
            assert abs(float(c.at(c.length())[3])) < 1e-12
        assert 0 < c.max_curvature() < 10


def test_the_smooth_curve_stays_near_the_chords():
    """The figure reported in docs/control.md: the spline's largest distance from the chord of
    its segment on the coarse waypoints."""
    c = SampledCurve.from_points(COARSE)
    s = np.linspace(0.0, c.length(), 4001)
    with float64():
        x, y, _, _ = jax.vmap(c.at)(jnp.asarray(s))
    p = np.asarray(COARSE, float)
    i = np.clip(np.searchsorted(np.asarray(c.S), s, side="right") - 1, 0, len(p) - 2)
    a, b = p[i], p[i + 1]
    e = (b - a) / np.hypot(*(b - a).T)[:, None]
    dev = np.abs((np.asarray(x) - a[:, 0]) * e[:, 1] - (np.asarray(y) - a[:, 1]) * e[:, 0])
    assert 0.5 < dev.max() < 0.6              # 0.561 m: the corner of 137° at [4, 2]


def test_the_foot_of_a_point_off_the_normal_returns_its_arc_length():
    c = SampledCurve.from_points(COARSE)
    rng = np.random.default_rng(5)
    s = rng.uniform(0.0, c.length(), 300)
    d = rng.uniform(-0.25, 0.25, 300)            # well inside every radius of curvature (≥ 0.88)
    with float64():
        def foot(q, off):
            x, y, tau, _ = c.at(q)
            px, py = x - off * jnp.sin(tau), y + off * jnp.cos(tau)
            return c.project(px, py), c.project(px, py, q + 0.3, 1.0)

        got, got_w = jax.jit(jax.vmap(foot))(jnp.asarray(s), jnp.asarray(d))
    np.testing.assert_allclose(got, s, atol=1e-9)
    np.testing.assert_allclose(got_w, s, atol=1e-9)
    # lines and circles: the closed forms, and the window clamps
    with float64():
        assert float(Line(0, 0, 0.5).project(3 * np.cos(0.5), 3 * np.sin(0.5) + 0.0)) == \
            pytest.approx(3.0)
        assert float(Line().project(5.0, 1.0, 1.0, 2.0)) == pytest.approx(3.0)
        circ = Circle(0.0, 0.0, 2.0, 0.0, 1.0)
        assert float(circ.project(0.0, 3.0)) == pytest.approx(math.pi)
        assert float(circ.project(0.0, 3.0, 0.0, 1.0)) == pytest.approx(1.0)
        # a point after two full turns: near resolves the turn
        assert float(circ.project(2.0, 0.1, 8 * math.pi, 0.5)) == pytest.approx(
            8 * math.pi + 2.0 * math.atan2(0.1, 2.0), abs=1e-12)


def figure_eight(n=41):
    a = np.linspace(0.0, 2 * np.pi, n)
    return np.column_stack([3 * np.sin(a), 1.5 * np.sin(2 * a)])


def test_a_windowed_projection_follows_a_figure_eight_in_order():
    c = SampledCurve.from_points(figure_eight())
    assert c.closed
    L = c.length()
    with float64():
        proj = jax.jit(lambda x, y, near, window: c.project(x, y, near, window))
        # the crossing at (0, 0) is passed at s = 0, L/2 and L: near the middle lobe boundary
        assert float(proj(0.02, 0.01, 0.45 * L, 1.0)) == pytest.approx(0.5 * L, abs=0.1)
        assert float(proj(0.02, 0.01, 0.05 * L, 1.0)) == pytest.approx(0.0, abs=0.1)
        assert float(proj(0.02, 0.01, 0.95 * L, 1.0)) == pytest.approx(L, abs=0.1)
        # walking along the curve 0.1 m to its left, each search near the last answer
        s = np.linspace(0.0, L, 400)
        x, y, tau, _ = jax.vmap(c.at)(jnp.asarray(s))
        px, py = np.asarray(x) - 0.1 * np.sin(tau), np.asarray(y) + 0.1 * np.cos(tau)
        got, near = [], 0.0
        for a, b in zip(px, py):
            near = float(proj(a, b, near, 0.5))
            got.append(near)
    got = np.asarray(got)
    assert np.all(np.diff(got) > 0)                       # in order, through the crossings
    np.testing.assert_allclose(got, s, atol=1e-6)


def test_a_finite_reference_stops_at_its_end_and_names_its_goal():
    ref = reference_from_table({"type": "polyline", "points": COARSE, "speed": 0.7})
    L = ref.curve.length()
    with float64():
        r = ref(L / 0.7 + 5.0)
        assert float(r.s) == pytest.approx(L)
        assert float(r.v) == 0.0 and float(r.omega) == 0.0 and float(r.a) == 0.0
        assert float(ref(L / 0.7 - 1.0).v) == pytest.approx(0.7)
    x, y, th, sg = ref.goal()
    assert (x, y, sg) == (pytest.approx(11.0), pytest.approx(0.0), pytest.approx(L))
    p = np.asarray(COARSE, float)
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    dx, dy = CubicSpline(u, p, bc_type="natural")(u[-1], 1)
    assert th == pytest.approx(math.atan2(dy, dx), abs=1e-12)   # the spline's end tangent
    back = reference_from_table({"type": "polyline", "points": COARSE, "speed": -0.7,
                                 "s0": L})
    assert back.goal()[3] == 0.0 and back.goal()[:2] == (pytest.approx(0), pytest.approx(0))
    rev = reference_from_table({"type": "polyline", "points": COARSE, "speed": 0.7,
                                "gear": "reverse"})
    assert rev.goal()[2] == pytest.approx(th + math.pi, abs=1e-12)   # facing backwards
    assert Reference(Line(), ConstantSpeed(1.0)).goal() is None
    assert Reference(Circle(), ConstantSpeed(1.0)).goal() is None


def test_gear_reverse_faces_backwards_along_the_points_in_their_order():
    fwd = reference_from_table({"type": "polyline", "points": COARSE, "speed": 0.6})
    rev = reference_from_table({"type": "polyline", "points": COARSE, "speed": 0.6,
                                "gear": "reverse"})
    with float64():
        for t in (0.5, 3.0, 9.0, 14.0):
            a, b = fwd(t), rev(t)
            assert float(b.s) == pytest.approx(float(a.s)) and float(b.ds) == 0.6
            assert float(b.x) == float(a.x) and float(b.y) == float(a.y)
            assert float(b.theta) == pytest.approx(float(a.tangent) + math.pi)
            assert float(b.v) == -0.6 and float(b.gear) == -1.0
            assert float(b.kappa) == pytest.approx(-float(a.kappa))
            assert float(b.omega) == pytest.approx(float(a.omega))   # (−v)(−κ)
    with pytest.raises(InputError, match=r"gear.*expected \"forward\" or \"reverse\""):
        reference_from_table({"type": "line", "gear": "backwards"})
    with pytest.raises(InputError, match="did you mean 'reverse'"):
        reference_from_table({"type": "line", "gear": "revers"})


def test_a_negative_speed_from_a_finite_curves_start_is_refused():
    for key, val in (("speed", -0.5), ("profile", {"v": -0.5, "a": 0.5})):
        with pytest.raises(InputError, match=r"gear = \"reverse\"") as e:
            reference_from_table({"type": "polyline", "points": COARSE, key: val})
        assert "s0" in str(e.value)
    # lines and circles keep running backwards along s
    ref = reference_from_table({"type": "line", "speed": -0.5})
    with float64():
        assert float(ref(2.0).s) == -1.0 and float(ref(2.0).v) == -0.5
    with pytest.raises(InputError, match=r"s0 = 20 m is off the polyline"):
        reference_from_table({"type": "polyline", "points": COARSE, "s0": 20})


def test_the_profile_length_defaults_to_the_path_and_is_checked():
    ref = reference_from_table({"type": "polyline", "points": COARSE,
                                "profile": {"v": 0.8, "a": 0.4}})
    L = ref.curve.length()
    assert float(ref.law.length) == L
    with float64():
        assert float(ref(100.0).s) == pytest.approx(L)
    half = reference_from_table({"type": "polyline", "points": COARSE, "s0": 5.0,
                                 "profile": {"v": -0.8, "a": 0.4}})
    assert float(half.law.length) == 5.0 and half.goal()[3] == 0.0
    with pytest.raises(InputError, match=r"profile\.length.*length = 20 m is longer") as e:
        reference_from_table({"type": "polyline", "points": COARSE,
                              "profile": {"v": 0.8, "a": 0.4, "length": 20}})
    assert f"{L:.6g} m" in str(e.value)
    with pytest.raises(InputError, match=r"missing key 'length'.*no end"):
        reference_from_table({"type": "line", "profile": {"v": 0.8, "a": 0.4}})


@pytest.mark.parametrize("pts, v, a, a_lat", [(COARSE, 1.2, 0.5, 0.3),
                                              (figure_eight(), 2.0, 1.0, 0.5)])
def test_a_lateral_acceleration_profile_keeps_its_limits(pts, v, a, a_lat):
    ref = reference_from_table({"type": "polyline", "points": pts.tolist() if
                                isinstance(pts, np.ndarray) else pts,
                                "profile": {"v": v, "a": a, "a_lat": a_lat}})
    T = float(np.asarray(ref.law.ts)[-1])
    ts = np.random.default_rng(9).uniform(0.0, T, 2000)
    with float64():
        r = jax.jit(jax.vmap(ref))(jnp.asarray(ts))
        end = ref(T + 1.0)
        assert float(end.s) == pytest.approx(ref.curve.length()) and float(end.v) == 0.0
    speed, k, acc = np.abs(np.asarray(r.v)), np.abs(np.asarray(r.kappa)), np.asarray(r.a)
    assert np.all(speed <= v * (1 + 1e-12))
    assert np.all(speed <= np.sqrt(a_lat / k) * (1 + 1e-4))
    assert np.all(np.abs(acc) <= a * (1 + 1e-9))
    assert np.all(speed**2 * k <= a_lat * (1 + 2e-4))            # the lateral acceleration
    assert np.max(speed**2 * k) > 0.9 * a_lat                    # and it is used
    assert np.max(speed) > 0.9 * min(v, math.sqrt(a_lat / np.min(k[k > 0])))


def closed_loop(model, controller, limits, reference, **params):
    from wmrsim.scenario.load import scenario_from_dict

    d = {"model": model, "simulation": {"t_end": 40},
         "controller": {"type": controller, "limits": limits, "reference": reference}}
    if params:
        d["params"] = params
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        scenario_from_dict(d)
    return [str(m.message) for m in w if issubclass(m.category, ReferenceWarning)]


def test_a_reference_the_plant_cannot_turn_onto_is_reported_before_the_run():
    poly = {"type": "polyline", "points": COARSE, "speed": 0.5}
    kmax = SampledCurve.from_points(COARSE).max_curvature()         # 1.141 1/m
    beta = math.atan(kmax * 1.0)                                     # the steering it needs
    got = closed_loop("bicycle", "pure_pursuit", {"beta_s": 0.9 * beta}, poly, d=1.0)
    assert len(got) == 1 and "curvature reaches 1.141 1/m" in got[0]
    assert got[0].startswith("controller.reference:") and "beta_s" in got[0]
    assert closed_loop("bicycle", "pure_pursuit", {"beta_s": 1.05 * beta}, poly, d=1.0) == []
    # a shorter wheelbase turns tighter at the same steering angle
    assert closed_loop("bicycle", "pure_pursuit", {"beta_s": 0.9 * beta}, poly, d=0.8) == []
    # a unicycle: |ω_r| = |v_r κ| at the reference's own speed
    wmax = 0.5 * kmax
    got = closed_loop("unicycle", "kanayama", {"omega": 0.9 * wmax}, poly)
    assert len(got) == 1 and "turns at" in got[0] and "omega" in got[0]
    assert closed_loop("unicycle", "kanayama", {"omega": 1.05 * wmax}, poly) == []
    # a speed above the limit; and a slower profile passes the corner within the limit
    assert "speed is 0.5 m/s" in closed_loop("unicycle", "kanayama", {"v": 0.4}, poly)[0]
    slow = {"type": "polyline", "points": COARSE,
            "profile": {"v": 0.5, "a": 0.5, "a_lat": 0.9 * wmax**2 / kmax}}
    assert closed_loop("unicycle", "kanayama", {"omega": wmax}, slow) == []
    # the report itself, on a circle: κ = 1/R against a range of body curvatures
    ref = Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(1.0))
    assert curvature_report(ref, (0, 5), kappa=(-0.4, 0.4, "x")) != []
    assert curvature_report(ref, (0, 5), kappa=(-0.6, 0.6, "x")) == []
    assert curvature_report(ref, (0, 5), omega=(-0.6, 0.45, "x")) != []
    assert Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(1.0)).max_curvature() == 0.5


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["kanayama", "off_axle"])
def test_a_tracker_started_on_coarse_waypoints_stays_on_the_reference(controller):
    """The smooth curve is a trajectory a unicycle can drive: a tracker started exactly on it
    stays within 1 cm (within 1e-6 m here; a linear interpolation of the same waypoints left
    Kanayama 0.46 m and off_axle 0.40 m off)."""
    from wmrsim.scenario.load import scenario_from_dict

    ref = reference_from_table({"type": "polyline", "points": COARSE, "speed": 0.5})
    with float64():
        r0 = ref(0.0)
    d = {"model": "unicycle", "simulation": {"t_end": ref.curve.length() / 0.5 + 2,
                                             "rtol": 1e-10, "atol": 1e-12},
         "initial": {"x": float(r0.x), "y": float(r0.y), "theta": float(r0.theta)},
         "controller": {"type": controller, "reference": {"type": "polyline",
                                                          "points": COARSE, "speed": 0.5}}}
    tr = scenario_from_dict(d).simulate()
    assert tr.ok
    dist = np.hypot(tr["x"] - tr["ref_x"], tr["y"] - tr["ref_y"])
    assert dist.max() < 1e-6
    assert tr["ref_v"][-1] == 0.0 and abs(tr["x"][-1] - 11.0) < 1e-6
