"""Output feedback: the controller on an EKF's estimate (wmrsim.estimation.feedback)."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import numpy as np
import pytest
from scipy.stats import chi2

from wmrsim import simulate
from wmrsim.control import ClosedLoop
from wmrsim.control.controllers.kanayama import Kanayama
from wmrsim.control.reference import Circle, ConstantSpeed, Reference
from wmrsim.errors import InputError
from wmrsim.estimation.feedback import estimated_loop
from wmrsim.models import Unicycle
from wmrsim.sensors import Accelerometer, Gnss, Gyro, RangeBearing
from wmrsim.sim.batch import simulate_batch

T = 0.05
X0 = {"x": 0.3, "y": -2.3, "theta": 0.2}
U0 = {"v": 0.0, "omega": 0.0}
SD0 = np.array([0.1, 0.1, 0.05])


def _circle(loop):
    return eqx.tree_at(lambda q: q.reference, loop.default_params(),
                       Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.5)))


def _loop(sensors, **kw):
    base = ClosedLoop(Unicycle(), Kanayama(), T)
    base = dataclasses.replace(base, defaults=_circle(base))
    return estimated_loop(base, sensors, **kw), base


def _cols(tr_x, names, prefix=""):
    return tr_x[..., [names.index(prefix + s) for s in ("x", "y", "theta")]]


def test_precise_sensors_track_as_the_state_feedback_loop():
    """With sensors a thousand times finer than the motion, the estimate is the state to
    within their noise and the plant moves as under state feedback."""
    el, base = _loop([Gnss(rate_hz=20, sigma=1e-5, name="gnss"),
                      Gyro(rate_hz=20, noise_density=1e-7, name="gyro")],
                     state_density=[1e-12] * 3, seed=4)
    tr = simulate(el, el.initial_state(X0, SD0, mean=np.array([0.35, -2.25, 0.25])), U0,
                  (0.0, 10.0), el.default_params(), dt_out=0.05)
    ref = simulate(base, X0, U0, (0.0, 10.0), base.default_params(), dt_out=0.05)
    assert tr.ok and ref.ok
    names = el.state_names
    est, true = _cols(tr.x, names, "est_"), _cols(tr.x, names)
    # sample instants (none at t1: the last sample is the one before it)
    on = np.isclose(np.mod(tr.t / T + 0.5, 1.0), 0.5) & (tr.t > 1.0) & (tr.t < 10.0 - 1e-9)
    assert np.abs(est[on] - true[on]).max() < 1e-4
    # the first samples steer on a prior 7 cm off: the paths agree once it is corrected
    late = tr.t > 5.0
    assert np.abs(true[late] - _cols(ref.x, base.state_names)[late]).max() < 2e-3
    assert np.all(tr["std_x"][on] < 1e-4)


@pytest.mark.slow
def test_monte_carlo_nees_in_band_and_batches_agree_with_single_runs():
    """40 robots, each its own prior error (drawn from P0) and sensor noise stream: at each
    sample instant the mean NEES over the robots is inside the 99 % χ² band of 3·40 dof —
    the loop's filter is consistent on the robot it drives. The batch's robot 3 is the
    single run of robot 3."""
    el, _ = _loop([Gnss(rate_hz=5, sigma=0.05, name="gnss"),
                   Gyro(rate_hz=20, noise_density=0.002, name="gyro")],
                  state_density=[1e-9] * 3, seed=1)
    rng = np.random.default_rng(0)
    n = 40
    xt = np.array([X0["x"], X0["y"], X0["theta"]])
    x0s = np.stack([el.initial_state(X0, SD0, mean=xt + SD0 * rng.standard_normal(3),
                                     noise_seed=i) for i in range(n)])
    ts = np.arange(0.0, 19.0 + 1e-9, 1.0)
    bt = simulate_batch(el, x0s, U0, (0.0, 20.0), el.default_params(), ts=ts)
    assert all(s == "success" for s in bt.status)
    names = el.state_names
    X = np.asarray(bt.x)
    err = _cols(X, names, "est_") - _cols(X, names)
    i0 = names.index("chol_0_0")
    L = X[..., i0:i0 + 9].reshape(n, ts.size, 3, 3)
    P = L @ np.swapaxes(L, -1, -2)
    nees = np.einsum("nki,nkij,nkj->nk", err, np.linalg.inv(P), err).mean(axis=0)
    lo, hi = chi2.ppf([0.005, 0.995], 3 * n) / n
    assert np.all((nees[1:] > lo) & (nees[1:] < hi)), (nees, lo, hi)
    one = simulate(el, x0s[3], U0, (0.0, 20.0), el.default_params(), ts=ts)
    assert np.abs(one.x - X[3]).max() < 1e-7
    # the check can fail: priors 10× further off than P0 says leave the band at first
    bad = np.stack([el.initial_state(X0, SD0, mean=xt + 10 * SD0 * rng.standard_normal(3),
                                     noise_seed=i) for i in range(n)])
    Xb = np.asarray(simulate_batch(el, bad, U0, (0.0, 20.0), el.default_params(), ts=ts).x)
    eb = _cols(Xb, names, "est_") - _cols(Xb, names)
    Lb = Xb[..., i0:i0 + 9].reshape(n, ts.size, 3, 3)
    Pb = Lb @ np.swapaxes(Lb, -1, -2)
    assert np.einsum("ni,nij,nj->n", eb[:, 0], np.linalg.inv(Pb[:, 0]), eb[:, 0]).mean() > hi


def test_the_loop_refuses_what_it_cannot_run():
    base = ClosedLoop(Unicycle(), Kanayama(), T)
    with pytest.raises(InputError, match="whole number"):
        estimated_loop(base, [Gnss(rate_hz=3, sigma=0.1)])
    with pytest.raises(InputError, match="sampled controller"):
        estimated_loop(ClosedLoop(Unicycle(), Kanayama()), [Gnss(rate_hz=5, sigma=0.1)])
    with pytest.raises(InputError, match="Accelerometer"):
        estimated_loop(base, [Accelerometer(rate_hz=20)])
    with pytest.raises(InputError, match="distinct"):
        estimated_loop(base, [Gnss(rate_hz=5, sigma=0.1), Gnss(rate_hz=10, sigma=0.1)])
    with pytest.raises(InputError, match="state_density"):
        estimated_loop(base, [Gnss(rate_hz=5, sigma=0.1)], state_density=[1.0, -1.0, 0.0])
    el = estimated_loop(base, [Gnss(rate_hz=5, sigma=0.1)])
    with pytest.raises(InputError, match="P0"):
        el.initial_state(X0, [[1.0, 2.0, 0], [2.0, 1.0, 0], [0, 0, 1]])


@pytest.mark.slow
def test_range_bearing_in_the_loop_sees_only_what_is_in_range():
    """Landmarks out of range give no update: with all of them beyond max_range the estimate
    is the prior's prediction (its covariance only grows)."""
    far = RangeBearing(rate_hz=5, landmarks=((50.0, 50.0), (-50.0, 40.0)), sigma_range=0.05,
                       sigma_bearing=0.01, max_range=10.0, name="lm")
    el, _ = _loop([far], state_density=[1e-6] * 3)
    tr = simulate(el, el.initial_state(X0, SD0), U0, (0.0, 2.0), el.default_params(),
                  ts=np.arange(0.0, 2.0, 0.5))
    assert tr.ok
    assert np.all(np.diff(tr["std_x"]) > 0)
