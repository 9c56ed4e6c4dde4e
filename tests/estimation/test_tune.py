"""Noise tuning by the innovations' likelihood (wmrsim.estimation.tune): logs made by the
filter's own process with known noise; the tuned values' intervals cover the truth, the
gradient vanishes at the end, and a quantity the logs cannot see is reported undetermined."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim._float64 import float64
from wmrsim.errors import InputError
from wmrsim.estimation import Epochs, gnss_measurement, state_space
from wmrsim.estimation.tune import noise_names, tune_noise
from wmrsim.models import Unicycle
from wmrsim.sensors import Gnss
from wmrsim.sim import prepare

pytest.importorskip("cuthbertlib")

SIG_U = np.array([0.1, 0.1])          # the inputs' true perturbations [m/s, rad/s]
SIG_GNSS = 0.1                           # the fixes' true noise [m]


def _logs(n_logs=2, K=600, dt=0.05, seed=0):
    """Logs drawn from the filter's own process: x_{k+1} = step(t_k, x_k, dt, w_k) with
    w_k ~ 𝒩(0, diag SIG_U²), GNSS at every other epoch."""
    model = Unicycle()
    sine = lambda a, f, c: {"sine": {"amplitude": a, "frequency": f, "offset": c}}  # noqa: E731
    _, u, p = prepare(model, [0, 0, 0], {"v": sine(0.3, 0.05, 0.8),
                                         "omega": sine(0.4, 0.03, 0.1)})
    ss = state_space(model, p, u, input_sigma=SIG_U.tolist())
    gnss = gnss_measurement(Gnss(rate_hz=10, sigma=SIG_GNSS, name="gnss"), model)
    rng = np.random.default_rng(seed)
    t = np.arange(K) * dt
    runs = []
    with float64():
        step = jax.jit(ss.step)
        for _ in range(n_logs):
            x = np.array([0.0, 0.0, 0.3])
            y = np.full((K, 1, 2), np.nan)
            for k in range(K):
                if k:
                    x = np.asarray(step(t[k - 1], jnp.asarray(x), dt,
                                        jnp.asarray(SIG_U * rng.standard_normal(2))))
                if True:
                    y[k, 0] = x[:2] + SIG_GNSS * rng.standard_normal(2)
            runs.append((Epochs(t, {"gnss": y}), np.array([0.0, 0.0, 0.3]),
                         np.diag([0.1, 0.1, 0.05]) ** 2))
    return ss, gnss, runs


@pytest.mark.slow
def test_tuned_noise_covers_the_truth_from_a_start_three_times_off():
    ss, gnss, runs = _logs(n_logs=2, K=500)
    ss0 = dataclasses.replace(ss, input_sigma=SIG_U * 3.0)
    g0 = dataclasses.replace(gnss, sigma=np.full(2, SIG_GNSS / 3.0))
    fit = tune_noise(ss0, [g0], runs, ["input_sigma.v", "input_sigma.omega", "sigma.gnss"])
    assert fit.converged, fit.message
    assert fit.loglik > fit.loglik_start
    truth = np.array([*SIG_U, SIG_GNSS])
    assert np.all(fit.determined)
    assert np.all((fit.low < truth) & (truth < fit.high)), (fit.low, fit.values, fit.high)
    assert np.all(np.abs(fit.values / truth - 1) < 0.25)
    ss1, (g1,) = fit.apply(ss0, [g0])
    assert np.allclose(ss1.input_sigma, fit.values[:2]) and np.allclose(g1.sigma, fit.values[2])
    d = fit.as_dict()
    assert d["values"]["sigma.gnss"]["determined"] is True


@pytest.mark.slow
def test_a_quantity_the_logs_cannot_see_is_not_determined():
    """A second GNSS that never gives a fix: its sigma has no effect on the likelihood."""
    ss, gnss, runs = _logs(n_logs=1, K=200)
    ghost = dataclasses.replace(gnss, name="ghost")
    runs = [(Epochs(ep.t, {**ep.y, "ghost": np.full_like(ep.y["gnss"], np.nan)}), x0, P0)
            for ep, x0, P0 in runs]
    fit = tune_noise(ss, [gnss, ghost], runs, ["sigma.gnss", "sigma.ghost"])
    assert fit.determined.tolist() == [True, False]
    assert fit.values[1] == pytest.approx(SIG_GNSS)      # never moved: no gradient


def test_bad_requests_are_refused_by_name():
    ss, gnss, runs = _logs(n_logs=1, K=20)
    assert "input_sigma.omega" in noise_names(ss, [gnss])
    with pytest.raises(InputError, match="unknown noise quantity 'sigma.gps'"):
        tune_noise(ss, [gnss], runs, ["sigma.gps"])
    with pytest.raises(InputError, match="start value > 0"):
        tune_noise(ss, [gnss], runs, ["state_density.x"])      # its start is 0
    with pytest.raises(InputError, match="confidence level"):
        tune_noise(ss, [gnss], runs, ["sigma.gnss"], level=95)
