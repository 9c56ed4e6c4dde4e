"""Simulated sensors: the motion they see against closed forms, their noise against its Allan
deviation, and each sensor's rules (latency, dropouts, field of view) against the definition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.models import Unicycle
from wmrsim.sensors import (
    STANDARD_GRAVITY,
    Accelerometer,
    Gnss,
    Gyro,
    RangeBearing,
    allan_deviation,
    fit_allan,
    imu_noise,
    motion_at,
    simulate_sensors,
)
from wmrsim.sim import prepare


def _circle(v=0.8, w=0.5, t1=6.0, mount=(0.0, 0.0)):
    model = Unicycle()
    x0, u, p = prepare(model, {"theta": 0.3}, {"v": v, "omega": w})
    t = np.linspace(0.0, t1, 61)
    th = 0.3 + w * t
    x = np.column_stack([(np.sin(th) - np.sin(0.3)) * v / w,
                         -(np.cos(th) - np.cos(0.3)) * v / w, th])
    return motion_at(model, p, u, t, x, mount), th


def test_a_circle_is_seen_with_its_centripetal_acceleration():
    v, w = 0.8, 0.5
    m, th = _circle(v, w)
    np.testing.assert_allclose(m.v_fwd, v, rtol=1e-12)
    np.testing.assert_allclose(m.v_lat, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.a_fwd, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.a_lat, v * w, rtol=1e-12)           # v²/R toward the centre
    np.testing.assert_allclose(m.omega, w, rtol=1e-12)
    np.testing.assert_allclose(m.alpha, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(m.ax, m.ay), v * w, rtol=1e-12)


def test_a_mount_ahead_of_the_axle_adds_the_rigid_body_terms():
    """A point d ahead: lateral velocity ω d, forward acceleration −ω² d (the centripetal
    term of the offset), lateral v ω as before; its position is the pose moved by d."""
    v, w, d = 0.8, 0.5, 0.3
    m, th = _circle(v, w, mount=(d, 0.0))
    m0, _ = _circle(v, w)
    np.testing.assert_allclose(m.v_lat, w * d, rtol=1e-12)
    np.testing.assert_allclose(m.a_fwd, -w * w * d, rtol=1e-12)
    np.testing.assert_allclose(m.a_lat, v * w, rtol=1e-12)
    np.testing.assert_allclose(m.x, m0.x + d * np.cos(th), rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.y, m0.y + d * np.sin(th), rtol=0, atol=1e-12)


def test_an_inputs_slope_is_the_forward_acceleration():
    """v = 0.2 + 0.5 t (a ramp input): the forward acceleration is the ramp's slope (through
    ∂f/∂t), checked against finite differences of the simulated speed too."""
    from wmrsim import simulate

    model = Unicycle()
    inputs = {"v": {"table": [[0, 0.2], [4, 2.2]], "interp": "linear"}, "omega": 0.3}
    tr = simulate(model, {}, inputs, (0.0, 4.0), ts=np.linspace(0.0, 4.0, 401), rtol=1e-10,
                  atol=1e-12)
    _, u, p = prepare(model, {}, inputs)
    m = motion_at(model, p, u, tr.t, tr.x)
    inner = slice(1, -1)                         # the kinks of the table are at its ends
    np.testing.assert_allclose(m.a_fwd[inner], 0.5, rtol=1e-9)
    np.testing.assert_allclose(m.a_lat[inner], m.v_fwd[inner] * 0.3, rtol=1e-9)
    fd = np.gradient(m.vx, tr.t)
    np.testing.assert_allclose(m.ax[2:-2], fd[2:-2], rtol=0, atol=1e-4)


@pytest.mark.parametrize("seed", [1, 2])
def test_inertial_noise_has_the_allan_deviation_it_was_given(seed):
    """A gyro at rest, 200 Hz, four channels of 2,000 s: the Allan deviation's fit recovers
    the white noise density and the bias random walk within 5 % (their estimates' spread
    over seeds is 0.05 % and 1 %)."""
    N, K, rate = 1e-3, 2e-3, 200.0
    avar = 0.0
    for c in range(4):
        g = Gyro(rate_hz=rate, noise_density=N, bias_walk=K, seed=seed * 10 + c)
        t = g.sample_times(0.0, 2000.0)
        rest = _rest(t)
        s = g.measure(rest)
        tau, ad = allan_deviation(s["omega_z"], 1.0 / rate)
        avar = avar + ad**2 / 4
    n_hat, k_hat = fit_allan(tau, np.sqrt(avar))
    assert n_hat == pytest.approx(N, rel=0.05)
    assert k_hat == pytest.approx(K, rel=0.05)
    # where white noise dominates the curve falls as 1/√τ
    small = tau < 0.05
    slope = np.polyfit(np.log(tau[small]), np.log(np.sqrt(avar[small])), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.02)


def _rest(t):
    from wmrsim.sensors import Motion

    z = np.zeros_like(t)
    return Motion(t=t, x=z, y=z, theta=z, vx=z, vy=z, ax=z, ay=z, v_fwd=z, v_lat=z, a_fwd=z,
                  a_lat=z, omega=z, alpha=z)


def test_imu_noise_discretisation_is_the_datasheet_convention():
    """σ of the white part N/√Δt; the bias's increments K√Δt; the bias starts at b0."""
    rng = np.random.default_rng(0)
    n, b = imu_noise(rng, 200_000, 0.01, 2e-3, 5e-4, bias=0.1)
    assert b[0] == 0.1
    assert np.std(n) == pytest.approx(2e-3 / math.sqrt(0.01), rel=0.01)
    assert np.std(np.diff(b)) == pytest.approx(5e-4 * math.sqrt(0.01), rel=0.01)


def test_accelerometer_reads_gravity_and_the_centripetal_force():
    m, _ = _circle(0.8, 0.5)
    s = Accelerometer(rate_hz=10.0).measure(m)
    np.testing.assert_allclose(s["a_z"], STANDARD_GRAVITY)
    np.testing.assert_allclose(s["a_y"], 0.4, rtol=1e-12)
    np.testing.assert_allclose(s["a_x"], 0.0, atol=1e-12)


def test_gnss_latency_dropouts_and_noise():
    """Each fix is stamped `latency` after the instant it measured, lost with probability p
    (the count within 4σ of the binomial's), and its errors have the stated σ (χ² bounds)."""
    model = Unicycle()
    gnss = Gnss(rate_hz=5.0, sigma=0.5, latency=0.15, dropout=0.2, mount=(0.1, 0.0), seed=4,
                name="gps")
    tr, streams = simulate_sensors(model, {}, {"v": 1.0, "omega": 0.2}, (0.0, 400.0),
                                   sensors=[gnss], rtol=1e-10, atol=1e-12)
    s = streams["gps"]
    k = gnss.sample_times(0.0, 400.0).size
    assert s.t[-1] <= 400.0 and np.all(np.diff(s.t) > 0)
    p, dropped = 0.2, s.info["dropped"]
    assert abs(dropped - p * k) < 4 * math.sqrt(k * p * (1 - p))
    assert s.t.size + dropped == k
    # the truth of a fix is the antenna's position at its stamp minus the latency
    th = 0.2 * (s.t - 0.15)
    x = np.sin(th) / 0.2 + 0.1 * np.cos(th)
    np.testing.assert_allclose(s.truth[:, 0], x, rtol=0, atol=1e-8)
    err = (s.values - s.truth).ravel()
    dof = err.size
    chi2 = float(np.sum(err**2) / 0.25)
    assert abs(chi2 - dof) < 4 * math.sqrt(2 * dof)


def test_range_bearing_sees_what_is_in_range_and_in_view():
    m, _ = _circle(0.8, 0.5)
    lm = [(3.0, 0.0), (-3.0, 0.0), (0.0, 50.0)]
    rb = RangeBearing(rate_hz=10.0, landmarks=lm, max_range=10.0, fov=math.pi)
    s = rb.measure(m)
    for t, (i, r, b) in zip(s.t, s.values):
        j = int(np.searchsorted(m.t, t))
        dx, dy = lm[int(i)][0] - m.x[j], lm[int(i)][1] - m.y[j]
        assert r == pytest.approx(math.hypot(dx, dy), rel=1e-12)
        expect = math.atan2(dy, dx) - m.theta[j]
        assert math.cos(b - expect) == pytest.approx(1.0, abs=1e-12)
        assert abs(b) <= math.pi / 2 + 1e-12
    # every (instant, landmark) pair in range and in the front half is there, and no other
    seen = {(round(float(t), 9), int(i)) for t, (i, _r, _b) in zip(s.t, s.values)}
    for j, t in enumerate(m.t):
        for i, (lx, ly) in enumerate(lm):
            dx, dy = lx - m.x[j], ly - m.y[j]
            rel = math.atan2(dy, dx) - m.theta[j]
            visible = math.hypot(dx, dy) <= 10 and math.cos(rel) >= 0
            assert ((round(float(t), 9), i) in seen) == visible
    assert 2 not in {int(i) for i in s["landmark"]}           # 50 m away: never seen


@pytest.mark.parametrize("make, key", [
    (lambda: Gyro(rate_hz=0.0), "gyro.rate_hz"),
    (lambda: Gyro(rate_hz=100.0, noise_density=-1.0, name="g"), "g.noise_density"),
    (lambda: Gnss(rate_hz=1.0, sigma=0.1, dropout=1.0), "gnss.dropout"),
    (lambda: RangeBearing(rate_hz=1.0, landmarks=[[0, 0, 0]]), "range_bearing.landmarks"),
    (lambda: RangeBearing(rate_hz=1.0, landmarks=[[0, 0]], fov=7.0), "range_bearing.fov"),
    (lambda: Accelerometer(rate_hz=1.0, bias=(0.0, 0.0)), "accelerometer.bias"),
])
def test_bad_sensor_settings_name_the_key(make, key):
    with pytest.raises(InputError) as e:
        make()
    assert key in str(e.value)


def test_a_run_that_stops_early_keeps_the_messages_up_to_its_end():
    """A trailer chain that jackknifes: the streams end where the run ended (info["until"]),
    and the gyro's instants up to there are all present."""
    from wmrsim.models.trailers import Trailers

    model = Trailers(n=1)
    g = Gyro(rate_hz=50.0, name="gyro")
    tr, streams = simulate_sensors(model, {"theta_0": 0.3}, {"v_0": -1.0, "omega_0": 0.0},
                                   (0.0, 60.0), sensors=[g])
    assert tr.status == "event"
    s = streams["gyro"]
    assert s.info["until"] == pytest.approx(float(tr.t[-1]))
    assert s.t[-1] <= s.info["until"] < 60.0
    assert s.t.size == np.sum(g.sample_times(0.0, 60.0) <= s.info["until"])


def test_the_docs_example_runs_as_written():
    """docs/sensors.md's first Python block, run as a user would paste it."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "sensors.md").read_text("utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "docs/sensors.md", "exec"), scope)
    streams = scope["streams"]
    assert set(streams) == {"gyro", "gps", "camera"}
    assert streams["gps"].t.size + streams["gps"].info["dropped"] == 150
