"""wmrsim.fit.estimator: recovery without noise, coverage of the intervals, identifiability,
multiple shooting against single shooting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _bicycle import CHANNELS, SIGMA, TRUE, clean_log, free

from wmrsim.fit.estimator import Experiment, estimate
from wmrsim.fit.uncertainty import summarise
from wmrsim.models.bicycle import Bicycle, BicycleParams

NAMES = tuple(TRUE)
TRUE_V = np.array([TRUE[k] for k in NAMES])


@pytest.fixture(scope="module")
def log():
    return clean_log()


def _fit(log, y, start=1.3, channels=CHANNELS, cols=None):
    t, sig, _ = log
    cols = list(range(len(CHANNELS))) if cols is None else cols
    exp = Experiment(np.zeros(3), sig, t, tuple(channels), y[:, cols], SIGMA[cols], 1, "b")
    base = BicycleParams(**{k: v * start for k, v in TRUE.items()})
    return estimate(Bicycle(), base, free(start), [exp])


def test_noise_free_log_recovers_the_true_values_from_30_percent_off(log):
    est = _fit(log, log[2])
    assert est.status == "converged", est.message
    np.testing.assert_allclose(est.theta, TRUE_V, rtol=1e-6)
    assert est.cost < 1e-8          # what is left is integration error (rtol 1e-10)


def test_intervals_cover_the_true_values_over_100_noisy_logs(log):
    """Coverage of the 95 % intervals over 100 seeded logs (measurement noise Gaussian with
    the stated σ). The count of intervals holding the truth is Binomial(100, 0.95) if they are
    right: P(count < 90) = 2.8 % and P(count = 100) = 0.6 %, so 90 ≤ count ≤ 99 fails a
    correct implementation with probability ≈ 3.4 % per parameter — the seeds are fixed, so
    the test is deterministic; a wrong scaling (e.g. no √s², or intervals from the wrong
    block) moves the count far outside."""
    rng = np.random.default_rng(20261220)
    hits = np.zeros(len(NAMES), int)
    t, sig, y0 = log
    for _ in range(100):
        y = y0 + rng.normal(size=y0.shape) * SIGMA
        est = _fit(log, y)
        assert est.status == "converged", est.message
        s = summarise(NAMES, est.theta, est.jac, est.residuals, est.meas, [1.0] * 3)
        hits += (s["ci"][:, 0] <= TRUE_V) & (TRUE_V <= s["ci"][:, 1])
    assert np.all((hits >= 90) & (hits <= 99)), dict(zip(NAMES, hits.tolist()))


def test_a_parameter_the_data_do_not_see_is_reported_undetermined(log):
    # pose only: the wheel radius r and the half track b enter only the wheel speeds
    est = _fit(log, log[2], cols=[0, 1, 2], channels=CHANNELS[:3])
    assert est.status == "converged", est.message
    s = summarise(NAMES, est.theta, est.jac, est.residuals, est.meas, [1.0] * 3)
    assert set(s["undetermined"]) == {"b", "r"}
    assert math.isnan(s["se"][1]) and math.isnan(s["se"][2])
    assert math.isfinite(s["se"][0])
    np.testing.assert_allclose(est.theta[0], TRUE["d"], rtol=1e-6)


def test_jacobian_agrees_with_finite_differences(log):
    """∂r/∂θ of the estimator (forward mode) against central differences of the residuals."""
    t, sig, y = log
    exp = Experiment(np.zeros(3), sig, t, CHANNELS, y, SIGMA, 1, "b")
    base = BicycleParams(**TRUE)
    from wmrsim.fit.estimator import Settings

    st = Settings(max_iter=1)
    e0 = estimate(Bicycle(), base, free(1.1), [exp], st)
    th = e0.theta
    fd = np.empty((e0.residuals.size, 3))
    for j in range(3):
        h = 1e-6 * th[j]
        rs = []
        for sgn in (1, -1):
            f = free(1.0)
            f = [type(fp)(fp.name, fp.path, fp.index, float(th[i] + (sgn * h if i == j else 0)))
                 for i, fp in enumerate(f)]
            rs.append(estimate(Bicycle(), base, f, [exp], Settings(max_iter=1)).residuals)
        fd[:, j] = (rs[0] - rs[1]) / (2 * h)
    np.testing.assert_allclose(e0.jac[:, :3], fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
