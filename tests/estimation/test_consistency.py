"""Consistency: the checks themselves on streams of known law, then the EKF and UKF over
Monte-Carlo runs of a unicycle measured by simulated GNSS (wmrsim.sensors.simulate_sensors) —
the average NEES at each epoch and the average NIS inside their 95 % χ² bands."""

from __future__ import annotations

import functools

import jax
import numpy as np
import pytest

from wmrsim._float64 import float64
from wmrsim.estimation import (
    Estimate,
    Innovations,
    epochs_from_streams,
    gnss_measurement,
    state_space,
)
from wmrsim.estimation.consistency import chi2_band, consistency, whiteness
from wmrsim.estimation.gaussian import ekf_arrays, ukf_arrays
from wmrsim.models import Unicycle
from wmrsim.sensors import Gnss, Gyro, simulate_sensors
from wmrsim.sim import prepare


def _est(nu, S):
    K = nu.shape[0]
    nis = np.einsum("kbi,kbij,kbj->kb", nu, np.linalg.inv(S), nu)
    inn = Innovations(nu, nis, np.ones((K, 1), bool), np.zeros((K, 1), bool), nu.shape[2],
                      None, S)
    return Estimate("ekf", ("x",), np.arange(K, dtype=float), np.zeros((K, 1)),
                    np.ones((K, 1, 1)), {"g": inn}, 0.0, {})


def test_the_band_is_chi2s():
    lo, hi = chi2_band(1, 2, 0.95)
    assert lo == pytest.approx(0.0506356, rel=1e-5) and hi == pytest.approx(7.3777589, rel=1e-6)
    lo, hi = chi2_band(100, 2, 0.95)
    assert lo < 2 < hi and hi - lo < 1.2


def test_white_innovations_pass_and_correlated_or_inflated_ones_fail():
    rng = np.random.default_rng(0)
    K = 2000
    S = np.broadcast_to(np.diag([0.25, 4.0]), (K, 1, 2, 2)).copy()
    white = rng.standard_normal((K, 1, 2)) * np.array([0.5, 2.0])
    c = consistency(_est(white, S))
    assert c["consistent"] and c["sensors"]["g"]["inside"]
    assert c["sensors"]["g"]["whiteness"]["white"]
    ar = np.zeros_like(white)                                 # AR(1), ρ = 0.5, same variance
    for k in range(1, K):
        ar[k] = 0.5 * ar[k - 1] + np.sqrt(0.75) * white[k]
    c = consistency(_est(ar, S))
    assert c["sensors"]["g"]["whiteness"]["white"] is False and not c["consistent"]
    c = consistency(_est(1.3 * white, S))
    assert not c["sensors"]["g"]["inside"] and not c["consistent"]
    w = whiteness(white[:10, 0])
    assert w["white"] is None                                 # too few samples: no verdict
    assert not consistency(_est(white[:0], S[:0]))["consistent"]


@functools.lru_cache(maxsize=2)
def _simulate(runs, seed):
    """``runs`` truths: the unicycle from a prior draw, its inputs perturbed by noise held
    over each 0.1 s filter interval (the filter's own process model), measured by GNSS at
    2 Hz."""
    model = Unicycle()
    v, w, sv, sw = 1.0, 0.2, 0.1, 0.05
    _, u, p = prepare(model, {}, {"v": v, "omega": w})
    ss = state_space(model, p, u, input_sigma=[sv, sw])
    m0, P0 = np.array([0.0, 0.0, 0.3]), np.diag([0.5, 0.5, 0.05])
    t1, dt = 20.0, 0.1
    grid = np.round(np.arange(0.0, t1 + dt / 2, dt), 12)
    rng = np.random.default_rng(seed)
    ys, truths = [], []
    for _ in range(runs):
        x0 = m0 + np.linalg.cholesky(P0) @ rng.standard_normal(3)
        dv, dw = sv * rng.standard_normal(grid.size), sw * rng.standard_normal(grid.size)
        inputs = {"v": {"table": [[a, v + b] for a, b in zip(grid, dv)]},
                  "omega": {"table": [[a, w + b] for a, b in zip(grid, dw)]}}
        sensors = [Gnss(2.0, 0.5, seed=int(rng.integers(2**31)), name="gnss"),
                   Gyro(10.0, 1e-3, name="tick")]            # the gyro: truth on the grid
        tr, streams = simulate_sensors(model, dict(zip(model.state_names, x0)), inputs,
                                       (0.0, t1), sensors=sensors, rtol=1e-10, atol=1e-10)
        gnss = gnss_measurement(sensors[0], model)
        ep = epochs_from_streams(streams, [gnss], 0.0, t1, dt_max=dt)
        assert ep.t.size == grid.size
        ys.append(ep.y["gnss"])
        truths.append(tr.x[np.searchsorted(tr.t, ep.t - 1e-9)])
    return ss, gnss, ep, m0, P0, np.stack(ys), np.stack(truths)


def _monte_carlo(runs, method, seed=0):
    """The NEES (runs, K) and the NIS of every update of one jax.vmap of the filter's core
    over the runs of :func:`_simulate`."""
    ss, gnss, ep, m0, P0, ys, truth = _simulate(runs, seed)
    core = ekf_arrays if method == "ekf" else ukf_arrays
    with float64():
        out = jax.jit(jax.vmap(lambda y: core(ss, [gnss], ep.t, (y,), m0, P0)))(ys)
    e = truth - np.asarray(out["mean"])
    e[..., 2] = np.angle(np.exp(1j * e[..., 2]))
    Pe = np.linalg.solve(np.asarray(out["cov"]), e[..., None])[..., 0]
    nees = np.einsum("rki,rki->rk", e, Pe)
    nis = np.asarray(out["gnss"]["nis"])[..., 0]
    return nees, nis[np.isfinite(nis)]


def _check(runs, method, seed=0):
    """Three 95 % tests, each exact for a consistent filter: the NEES averaged over the
    (independent) runs at the last epoch in χ²_{3R}/R's band; the mean over runs of each run's
    time-averaged NEES within a t interval of 3 (runs independent, epochs not); the NIS over
    all updates in χ²'s band (innovations are independent in time)."""
    from scipy.stats import t as student

    nees, nis = _monte_carlo(runs, method, seed)
    lo, hi = chi2_band(runs, 3)
    assert lo <= nees[:, -1].mean() <= hi, (nees[:, -1].mean(), lo, hi)
    per_run = nees.mean(axis=1)
    half = student.ppf(0.975, runs - 1) * per_run.std(ddof=1) / np.sqrt(runs)
    assert abs(per_run.mean() - 3.0) <= half, (per_run.mean(), half)
    lo, hi = chi2_band(nis.size, 2)
    assert lo <= nis.mean() <= hi, (nis.mean(), lo, hi)


@pytest.mark.parametrize("method", ["ekf", pytest.param("ukf", marks=pytest.mark.slow)])
def test_twenty_monte_carlo_runs_are_consistent(method):
    _check(20, method)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_a_hundred_monte_carlo_runs_are_consistent(method):
    _check(100, method)


def test_consistency_reads_a_filters_estimate():
    """On one run: the report's mean NIS and NEES are those of the estimate, with their
    bands, and the gate's count and threshold come through."""
    from wmrsim.estimation import ekf

    ss, gnss, ep, m0, P0, ys, truth = _simulate(20, 0)
    from wmrsim.estimation import Epochs

    g = gnss_measurement(Gnss(2.0, 0.5, name="gnss"), Unicycle(), gate=0.999)
    est = ekf(ss, [g], Epochs(ep.t, {"gnss": ys[0]}), m0, P0)
    c = consistency(est, truth[0])
    s = c["sensors"]["gnss"]
    inn = est.innovations["gnss"]
    assert s["updates"] == inn.used.sum() == 41 - s["gated"]
    assert s["mean_nis"] == pytest.approx(np.mean(inn.nis[inn.used]), rel=1e-12)
    assert s["band"] == pytest.approx(list(chi2_band(s["updates"], 2)))
    assert s["threshold"] == pytest.approx(13.8155, rel=1e-5)
    assert c["nees"]["mean"] == pytest.approx(est.nees(truth[0]).mean(), rel=1e-12)
    assert c["nees"]["epochs"] == ep.t.size and c["nees"]["dof"] == 3
    assert s["whiteness"]["white"] is not None
    assert c["consistent"] == (s["inside"] and s["whiteness"]["white"]
                               and c["nees"]["inside"])
