"""Model parameters as states: the augmented step is the model's step with those parameters
(and its Jacobian theirs, against finite differences), and an EKF on GNSS fixes recovers a
differential drive's wheel radius it started wrong."""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim._float64 import float64
from wmrsim.errors import InputError
from wmrsim.estimation import epochs_from_streams, gnss_measurement, state_space
from wmrsim.estimation.augment import param_values
from wmrsim.estimation.gaussian import ekf
from wmrsim.kinematics.robot import load_robot
from wmrsim.models.wheeled import WheeledRobot
from wmrsim.sensors import Gnss, simulate_sensors
from wmrsim.sim import prepare

ROBOT = Path(__file__).resolve().parents[2] / "scenarios" / "robots" / "diffdrive.toml"
INPUTS = {"phi_dot_R": 10.0, "phi_dot_L": {"sine": {"amplitude": 3.0, "frequency": 0.05,
                                                    "offset": 8.0}}}


def _diffdrive():
    model = WheeledRobot(load_robot(ROBOT))
    _, u, p = prepare(model, {}, INPUTS)
    return model, u, p


def _set_r(p, value):
    return eqx.tree_at(lambda q: q.r, p, jnp.asarray(p.r).at[jnp.array([0, 1])].set(value))


def test_the_augmented_step_is_the_models_step_with_those_parameters():
    model, u, p = _diffdrive()
    ss = state_space(model, p, u, augment=["r[0,1]", "l[0]"])
    assert ss.names == ("x", "y", "theta", "r[0,1]", "l[0]") and ss.angles == (2,)
    np.testing.assert_allclose(param_values(p, ss.names[3:]), [0.08, 0.25])
    x, dt = np.array([0.3, -0.2, 0.4]), 0.1
    w0 = jnp.zeros(2)

    def plain(r):
        return jax.jit(state_space(model, _set_r(p, r), u).step)(0.5, jnp.asarray(x), dt, w0)

    with float64():
        step = jax.jit(ss.step)
        for r in (0.08, 0.07):
            z1 = np.asarray(step(0.5, jnp.array([*x, r, 0.25]), dt, w0))
            np.testing.assert_allclose(z1[:3], plain(r), rtol=0, atol=1e-15)
            np.testing.assert_array_equal(z1[3:], [r, 0.25])
        J = np.asarray(jax.jit(jax.jacfwd(lambda z: ss.step(0.5, z, dt, w0)))(
            jnp.array([*x, 0.08, 0.25])))
        h = 1e-7
        fd = np.asarray(plain(0.08 + h)) - np.asarray(plain(0.08 - h))
    np.testing.assert_allclose(J[:3, 3], fd / (2 * h), rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(J[3:, 3:], np.eye(2))


@pytest.mark.parametrize("names, match", [(["rr[0]"], "unknown parameter"),
                                          (["r"], "name one entry"),
                                          (["r[0]", "r[0]"], "named twice"),
                                          (["r[0"], "not a parameter name"),
                                          (["r[7]"], "entries")])
def test_bad_augmented_names_are_refused(names, match):
    model, u, p = _diffdrive()
    with pytest.raises(InputError, match=match):
        state_space(model, p, u, augment=names)


def test_the_ekf_recovers_a_wheel_radius_it_started_wrong():
    model, u, p = _diffdrive()
    gps = Gnss(5.0, 0.05, seed=3, name="gps")
    tr, streams = simulate_sensors(model, {}, INPUTS, (0.0, 30.0), p, sensors=[gps],
                                   rtol=1e-10, atol=1e-10)
    ss = state_space(model, p, u, augment=["r[0,1]"], input_sigma=0.05, state_density=1e-6,
                     augment_density=[0.0])
    meas = [gnss_measurement(gps, model)]
    ep = epochs_from_streams(streams, meas, 0.0, 30.0, dt_max=0.05)
    x0 = np.array([0.0, 0.0, 0.0, 0.07])                     # 1 cm too small
    est = ekf(ss, meas, ep, x0, np.diag([0.01, 0.01, 0.01, 0.01**2]))
    r, sd = est.mean[-1, 3], np.sqrt(est.cov[-1, 3, 3])
    assert sd < 1e-3 and abs(r - 0.08) < 3 * sd, (r, sd)
    assert abs(r - 0.08) < 0.05 * abs(0.07 - 0.08)
