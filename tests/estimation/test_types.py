"""The estimation layer's types against independent implementations: the RK4 step against a
closed-form circle, the noise Jacobian against finite differences, the measurement functions
against the simulated sensors' own (NumPy) truth, the epochs against their definition."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.estimation import (
    Epochs,
    Estimate,
    Measurement,
    epochs_from_streams,
    gnss_measurement,
    gyro_measurement,
    measurement_for,
    range_bearing_measurement,
    state_space,
)
from wmrsim.estimation.model import noise_sqrt
from wmrsim.models import Unicycle
from wmrsim.sensors import Gnss, Gyro, RangeBearing, Stream, simulate_sensors
from wmrsim.sim import prepare


def _unicycle(v=0.8, w=0.5, theta0=0.3, **kw):
    model = Unicycle()
    x0, u, p = prepare(model, {"theta": theta0}, {"v": v, "omega": w})
    return model, x0, u, p, state_space(model, p, u, **kw)


def test_the_step_is_rk4_of_the_model_and_converges_at_fourth_order():
    """On a circle (v, ω constant) the exact flow is known: the RK4 step's error falls 16×
    when the step halves (its order, 4), and is far below the step itself."""
    v, w, th0 = 0.8, 0.5, 0.3
    model, x0, u, p, ss = _unicycle(v, w, th0)
    assert ss.names == ("x", "y", "theta") and ss.angles == (2,)
    dt = 0.4
    exact = np.array([(math.sin(th0 + w * dt) - math.sin(th0)) * v / w,
                      -(math.cos(th0 + w * dt) - math.cos(th0)) * v / w, th0 + w * dt])
    errs = []
    for sub in (1, 2, 4):
        s = state_space(model, p, u, substeps=sub)
        x1 = np.asarray(s.step(0.0, jnp.asarray(x0), dt, jnp.zeros(2)))
        errs.append(np.max(np.abs(x1 - exact)))
    assert errs[0] < 1e-5
    assert 12 < errs[0] / errs[1] < 20 and 12 < errs[1] / errs[2] < 20


def test_the_process_noise_root_is_the_stated_sum():
    """L_Q L_Qᵀ = diag(q) Δt + G diag(σ²) Gᵀ with G = ∂step/∂w (central differences)."""
    q, sig = np.array([1e-3, 2e-3, 5e-4]), np.array([0.1, 0.05])
    *_, ss = _unicycle(state_density=q.tolist(), input_sigma={"v": 0.1, "omega": 0.05})
    x, dt = jnp.array([0.2, -0.1, 0.7]), 0.25
    L = np.asarray(noise_sqrt(ss, 0.0, x, dt))
    G = np.zeros((3, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-6
        G[:, j] = (np.asarray(ss.step(0.0, x, dt, jnp.asarray(e)))
                   - np.asarray(ss.step(0.0, x, dt, jnp.asarray(-e)))) / 2e-6
    np.testing.assert_allclose(L @ L.T, np.diag(q) * dt + G @ np.diag(sig**2) @ G.T,
                               rtol=1e-8, atol=1e-14)


@pytest.mark.parametrize("kw, key", [({"state_density": -1.0}, "state_density"),
                                     ({"input_sigma": [0.1]}, "input_sigma"),
                                     ({"input_sigma": {"vv": 0.1}}, "input_sigma"),
                                     ({"substeps": 0}, "substeps"),
                                     ({"augment_density": [1.0]}, "augment_density")])
def test_bad_noise_settings_are_refused_by_key(kw, key):
    model = Unicycle()
    _, u, p = prepare(model, {}, {"v": 1.0, "omega": 0.0})
    with pytest.raises(InputError, match=key):
        state_space(model, p, u, **kw)


def _run(sensors, t1=4.0):
    model = Unicycle()
    inputs = {"v": 0.8, "omega": {"sine": {"amplitude": 0.4, "frequency": 0.2}}}
    tr, streams = simulate_sensors(model, {"theta": 0.3}, inputs, (0.0, t1), sensors=sensors,
                                   rtol=1e-11, atol=1e-12)
    _, u, p = prepare(model, {"theta": 0.3}, inputs)
    return model, u, p, tr, streams


def _x_at(tr, t):
    return np.column_stack([np.interp(t, tr.t, tr.x[:, i]) for i in range(tr.x.shape[1])])


def test_the_measurement_functions_give_the_sensors_truth():
    """h at the true state equals the simulated sensors' noiseless columns (their own NumPy
    geometry, a mount off the axle)."""
    lm = ((3.0, 1.0), (-1.0, 2.0), (0.5, -2.5))
    devs = [Gnss(5.0, 0.3, mount=(0.2, 0.1), name="gnss"),
            Gyro(50.0, noise_density=1e-3, bias=0.01, name="gyro"),
            RangeBearing(2.0, lm, 0.1, 0.02, mount=(0.1, -0.05), name="rb")]
    model, u, p, tr, streams = _run(devs)
    ms = [gnss_measurement(devs[0], model), gyro_measurement(devs[1], model, p, u),
          range_bearing_measurement(devs[2], model)]
    assert ms[2].blocks == 3 and ms[2].angles == (1,) and ms[2].block_column == "landmark"
    assert ms[1].sigma[0] == pytest.approx(1e-3 * math.sqrt(50.0))
    for m in ms:
        s = streams[m.name]
        X = _x_at(tr, s.t)
        h = jax.vmap(m.h)(jnp.asarray(s.t), jnp.asarray(X))
        if m.block_column:
            got = np.asarray(h)[np.arange(s.t.size), s[m.block_column].astype(int)]
            want = s.truth[:, 1:]
        else:
            got, want = np.asarray(h)[:, 0], s.truth
        if m.name == "gyro":
            want = want + 0.01
        d = got - want
        for a in m.angles:
            d[:, a] = np.angle(np.exp(1j * d[:, a]))
        assert np.max(np.abs(d)) < 1e-9, m.name


def test_measurement_for_dispatches_and_refuses_what_it_cannot_read():
    model = Unicycle()
    _, u, p = prepare(model, {}, {"v": 1.0, "omega": 0.0})
    assert measurement_for(Gnss(1.0, 0.5), model, p, u, gate=0.99).threshold == \
        pytest.approx(9.21034, rel=1e-5)
    from wmrsim.sensors import Accelerometer

    with pytest.raises(InputError, match="Accelerometer"):
        measurement_for(Accelerometer(100.0), model, p, u)
    with pytest.raises(InputError, match="gate"):
        gnss_measurement(Gnss(1.0, 0.5), model, gate=1.5)
    with pytest.raises(InputError, match="sigma"):
        gnss_measurement(Gnss(1.0, 0.0), model)


def test_epochs_put_each_fix_at_the_instant_measured_and_bound_every_gap():
    lm = ((3.0, 1.0), (-1.0, 2.0))
    devs = [Gnss(3.0, 0.3, latency=0.07, dropout=0.3, seed=4, name="gnss"),
            RangeBearing(2.0, lm, 0.1, 0.02, fov=2.0, name="rb")]
    model, u, p, tr, streams = _run(devs)
    ms = [gnss_measurement(devs[0], model), range_bearing_measurement(devs[1], model)]
    ep = epochs_from_streams(streams, ms, 0.0, 4.0, dt_max=0.1)
    assert ep.t[0] == 0.0 and ep.t[-1] == 4.0 and np.all(np.diff(ep.t) <= 0.1 + 1e-12)
    g = streams["gnss"]
    k = np.searchsorted(ep.t, g.t - 0.07 - 1e-9)
    np.testing.assert_allclose(ep.t[k], g.t - 0.07, atol=1e-9)
    np.testing.assert_array_equal(ep.y["gnss"][k, 0], g.values)
    assert np.sum(np.isfinite(ep.y["gnss"][:, 0, 0])) == g.t.size
    rb = streams["rb"]
    k = np.searchsorted(ep.t, rb.t - 1e-9)
    np.testing.assert_array_equal(ep.y["rb"][k, rb["landmark"].astype(int)], rb.values[:, 1:])
    assert np.sum(np.isfinite(ep.y["rb"][..., 0])) == rb.t.size
    dup = Stream("gnss", "gnss", np.array([1.0, 1.0]), np.zeros((2, 2)), ("x", "y"),
                 ("m", "m"), np.zeros((2, 2)))
    with pytest.raises(InputError, match="two samples"):
        epochs_from_streams({"gnss": dup}, ms[:1], 0.0, 2.0, dt_max=0.5)
    with pytest.raises(InputError, match="no stream"):
        epochs_from_streams({}, ms[:1], 0.0, 2.0, dt_max=0.5)
    with pytest.raises(InputError, match="dt_max"):
        epochs_from_streams(streams, ms, 0.0, 2.0, dt_max=0.0)
    with pytest.raises(InputError, match="increasing"):
        Epochs(np.array([0.0, 0.0]), {})


def test_nees_wraps_the_angle_states():
    """NEES of e = (0.1, −0.2, 2π + 0.05) over P = diag(0.01, 0.04, 0.0025): 1 + 1 + 1."""
    P = np.diag([0.01, 0.04, 0.0025])
    est = Estimate("ekf", ("x", "y", "theta"), np.array([0.0]), np.zeros((1, 3)), P[None],
                   {}, 0.0, {"angles": (2,)})
    truth = np.array([[0.1, -0.2, 2 * np.pi + 0.05]])
    np.testing.assert_allclose(est.nees(truth), [3.0], rtol=1e-12)
    np.testing.assert_allclose(est.nees(truth[:, :2]), [2.0], rtol=1e-12)
    with pytest.raises(InputError, match="truth"):
        est.nees(np.zeros((2, 3)))


def test_a_measurement_checks_its_own_shape():
    with pytest.raises(InputError, match="columns"):
        Measurement("m", lambda t, x: x[None, :2], np.array([1.0, 1.0]), ("x",))
    with pytest.raises(InputError, match="block_column"):
        Measurement("m", lambda t, x: x[None, :2], np.array([1.0]), ("x",), blocks=3)


def test_importing_the_layer_does_not_load_the_filter_library():
    import subprocess
    import sys

    code = ("import sys, wmrsim.estimation; "
            "print(any(m.split('.')[0] in ('cuthbertlib', 'numba') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
