"""Wheel encoders: the wheel angles against their closed form, the ticks against the
definition floor(φ N / 2π), slip noise against its distribution, and the models without
wheels refused by name."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.models import Unicycle
from wmrsim.sensors import simulate_sensors
from wmrsim.sensors.encoders import Encoders, spin_sources

ROOT = Path(__file__).resolve().parents[2]


def _ramp_integral(table, t):
    """∫_0^t of the piecewise-linear signal through ``table`` (held at its ends)."""
    ts = np.array([a for a, _ in table], float)
    vs = np.array([b for _, b in table], float)
    out = np.zeros_like(t)
    for k, tk in enumerate(t):
        knots = np.concatenate([ts[ts < tk], [tk]])
        knots = np.concatenate([[0.0], knots[knots > 0]]) if knots[0] > 0 else knots
        y = np.interp(knots, ts, vs)
        out[k] = np.sum(np.diff(knots) * (y[1:] + y[:-1]) / 2)  # exact on a linear piece
    return out


def _diffdrive():
    from wmrsim.scenario import load_scenario

    return load_scenario(ROOT / "scenarios" / "examples" / "diffdrive_wheels.toml")


def test_wheel_angles_are_the_integral_of_the_spin_rates_and_ticks_their_floor():
    """The wheel-table differential drive driven by piecewise-linear spin rates: the angles
    integrated with the robot match the closed form to rounding (the solver steps onto the
    kinks, and Dormand–Prince with its dense output is exact on a quadratic), the ticks are
    floor(φ N / 2π) of the angle and ``phi_<w>`` reads them back in rad."""
    scn = _diffdrive()
    enc = Encoders(rate_hz=50.0, ticks_per_rev=1024, name="enc")
    tr, streams = simulate_sensors(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params,
                                   sensors=[enc], rtol=1e-6, atol=1e-9)
    s = streams["enc"]
    assert s.columns == ("ticks_R", "ticks_L", "phi_R", "phi_L")
    assert s.t.size == 401 and s.t[-1] == pytest.approx(8.0)
    tables = {w: scn.raw["inputs"][f"phi_dot_{w}"]["table"] for w in ("R", "L")}
    for j, w in enumerate(("R", "L")):
        exact = _ramp_integral(tables[w], s.t)
        np.testing.assert_allclose(s.truth[:, 2 + j], exact, rtol=0, atol=1e-12)
        n = 1024 / (2 * math.pi)
        np.testing.assert_array_equal(s[f"ticks_{w}"], np.floor(s.truth[:, 2 + j] * n))
        np.testing.assert_allclose(s.truth[:, j], s.truth[:, 2 + j] * n, rtol=1e-15)
        np.testing.assert_allclose(s[f"phi_{w}"], s[f"ticks_{w}"] / n, rtol=1e-15)
        # a quantisation error in [0, one tick)
        err = s.truth[:, 2 + j] - s[f"phi_{w}"]
        assert np.all(err >= 0) and np.all(err < 1 / n)
    assert s.truth[-1, 2] == pytest.approx(49.0, abs=1e-12)     # 6.5·3 + 6.5·3 + 5·2
    assert s.truth[-1, 3] == pytest.approx(34.0, abs=1e-12)     # 4·3 + 4·3 + 5·2
    # the augmented run's pose is the plain run's (within the solver's tolerance)
    plain = scn.simulate(rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.interp(8.0, tr.t, tr["x"]), plain["x"][-1], atol=1e-5)


def test_a_smooth_spin_rate_is_integrated_within_the_solvers_tolerance():
    """φ̇_R = 5 + 2 sin(2π 0.3 t) over 20 s: φ_R = 5t + 2(1 − cos ωt)/ω. The angle's error
    is the solver's, within 5 rtol |φ| (measured: 2.6e-4 rad of 100 rad at rtol 1e-6, 0.04 of
    a tick of 1024 per turn), and falls with the tolerance."""
    scn = _diffdrive()
    inputs = {"phi_dot_R": {"sine": {"amplitude": 2.0, "frequency": 0.3, "offset": 5.0}},
              "phi_dot_L": 4.0}
    w = 2 * math.pi * 0.3
    errs = []
    for rtol in (1e-6, 1e-8):
        _, st = simulate_sensors(scn.model, scn.x0, inputs, (0.0, 20.0), scn.params,
                                 sensors=[Encoders(rate_hz=20.0, ticks_per_rev=1024, name="e")],
                                 rtol=rtol, atol=rtol * 1e-3)
        s = st["e"]
        exact = 5 * s.t + 2 * (1 - np.cos(w * s.t)) / w
        err = float(np.abs(s.truth[:, 2] - exact).max())
        assert err < 5 * rtol * float(np.abs(exact).max())
        np.testing.assert_allclose(s.truth[:, 3], 4.0 * s.t, rtol=0, atol=1e-12)
        errs.append(err)
    assert errs[1] < errs[0] / 30


@pytest.mark.filterwarnings("ignore::wmrsim.friction.FrictionWarning")
def test_a_wheel_spin_state_is_integrated_too():
    """The skid-steer with slip has its wheel spins as states: d/dt angle_1 = phi_dot_1
    (checked by the trajectory's own samples: composite Simpson on 1 kHz samples)."""
    from wmrsim.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios" / "guide1" / "p4_tire_slip.toml")
    enc = Encoders(rate_hz=1000.0, ticks_per_rev=4096, wheels=("1", "3"), name="enc")
    tr, streams = simulate_sensors(scn.model, scn.x0, scn.inputs, (0.0, 2.0), scn.params,
                                   sensors=[enc], rtol=1e-8, atol=1e-10)
    s = streams["enc"]
    for j, w in enumerate(("1", "3")):
        rate = tr[f"phi_dot_{w}"]
        h = tr.t[1] - tr.t[0]
        simpson = h / 3 * (rate[0] + 4 * rate[1:-1:2].sum() + 2 * rate[2:-1:2].sum()
                           + rate[-1])
        assert s.truth[-1, 2 + j] == pytest.approx(simpson, abs=1e-6)
        assert s.truth[-1, 2 + j] > 1.0                             # the wheel did turn


def test_slip_noise_scales_each_increment():
    """With slip σ the increments the encoder counts are the true ones times 1 + σ w, w
    standard normal: the normalised residuals pass a χ² test (4σ), and the true angle is
    unchanged."""
    scn = _diffdrive()
    sig = 0.05
    enc = Encoders(rate_hz=100.0, ticks_per_rev=2**40, slip=sig, seed=3, name="enc")
    _, streams = simulate_sensors(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params,
                                  sensors=[enc])
    s = streams["enc"]
    inc_true = np.diff(s.truth[:, 2:], axis=0)
    inc_seen = np.diff(s.values[:, 2:], axis=0)
    w = ((inc_seen - inc_true) / (sig * inc_true)).ravel()
    dof = w.size
    assert abs(float(np.sum(w * w)) - dof) < 4 * math.sqrt(2 * dof)
    assert abs(float(np.mean(w))) < 4 / math.sqrt(dof)


def test_a_model_without_wheels_is_refused_with_the_key():
    with pytest.raises(InputError) as e:
        simulate_sensors(Unicycle(), {}, {"v": 1.0, "omega": 0.0}, (0.0, 1.0),
                         sensors=[Encoders(rate_hz=10.0, ticks_per_rev=100, name="odo")])
    assert "odo.wheels" in str(e.value) and "no wheel spin rates" in str(e.value)


def test_an_unknown_wheel_is_refused_with_a_suggestion():
    scn = _diffdrive()
    with pytest.raises(InputError) as e:
        spin_sources(scn.model, ("RR",), "enc.wheels")
    assert "enc.wheels" in str(e.value) and "did you mean 'R'" in str(e.value)
    assert spin_sources(scn.model) == (("R", ("input", 0)), ("L", ("input", 1)))


@pytest.mark.parametrize("kw, key", [
    ({"rate_hz": 10.0, "ticks_per_rev": 0}, "encoders.ticks_per_rev"),
    ({"rate_hz": 10.0, "ticks_per_rev": 10.5}, "encoders.ticks_per_rev"),
    ({"rate_hz": -1.0, "ticks_per_rev": 10}, "encoders.rate_hz"),
    ({"rate_hz": 10.0, "ticks_per_rev": 10, "slip": -0.1}, "encoders.slip"),
    ({"rate_hz": 10.0, "ticks_per_rev": 10, "wheels": "R"}, "encoders.wheels"),
])
def test_bad_encoder_settings_name_the_key(kw, key):
    with pytest.raises(InputError) as e:
        Encoders(**kw)
    assert key in str(e.value)
