"""The particle filter against oracles: a Kalman filter written here on a linear-Gaussian model
(the PF's mean and covariance converge to it at the Monte-Carlo rate 1/√N), its own
invariants (seed reproducibility, a gated block is no sample, angle wrapping is a shift), and
robustness to dropouts and outliers."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.estimation import (
    Epochs,
    Measurement,
    StateSpace,
    gnss_measurement,
    range_bearing_measurement,
    state_space,
)
from wmrsim.estimation.particle import pf, pf_arrays, standard_normal, systematic_indices
from wmrsim.models import Unicycle
from wmrsim.sensors import Gnss, RangeBearing
from wmrsim.sim import prepare

# ---- a linear-Gaussian model: 1D constant velocity, the acceleration an input perturbation

DT, K, SA, SIG = 0.1, 40, 0.5, 0.3
DENSITY = np.array([1e-3, 1e-3])


def _cv_step(t, x, dt, w):
    return jnp.stack([x[0] + x[1] * dt + 0.5 * dt * dt * w[0], x[1] + dt * w[0]])


CV = StateSpace(("p", "v"), ("m", "m/s"), (), _cv_step, DENSITY, np.array([SA]))
POS = Measurement("pos", lambda t, x: x[None, :1], np.array([SIG]), ("p",))
X0, P0 = np.array([0.0, 1.0]), np.diag([0.5, 0.2])


def _cv_data(seed=1):
    rng = np.random.default_rng(seed)
    x, X = X0.copy(), []
    for k in range(K):
        if k:
            w = SA * rng.standard_normal()
            x = np.array([x[0] + x[1] * DT + 0.5 * DT * DT * w, x[1] + DT * w]) \
                + np.sqrt(DENSITY * DT) * rng.standard_normal(2)
        X.append(x)
    Y = np.array(X)[:, :1] + SIG * rng.standard_normal((K, 1))
    Y[rng.random(K) < 0.2] = np.nan                                 # dropouts
    return np.arange(K) * DT, Y[:, None, :]


def _kalman(Y):
    """The plain Kalman filter of the same model: F, Q = diag(q) Δt + G σ² Gᵀ exactly."""
    F = np.array([[1.0, DT], [0.0, 1.0]])
    G = np.array([[DT * DT / 2], [DT]])
    Q = np.diag(DENSITY) * DT + G @ G.T * SA ** 2
    m, P, ms, Ps, ll = X0.copy(), P0.copy(), [], [], 0.0
    for k in range(K):
        if k:
            m, P = F @ m, F @ P @ F.T + Q
        y = Y[k, 0]
        if np.all(np.isfinite(y)):
            S = P[0, 0] + SIG ** 2
            r = y[0] - m[0]
            g = P[:, 0] / S
            m, P = m + g * r, P - np.outer(g, g) * S
            ll += -0.5 * (r * r / S + math.log(2 * math.pi * S))
        ms.append(m)
        Ps.append(P)
    return np.array(ms), np.array(Ps), ll


@pytest.mark.slow
def test_the_pf_converges_to_the_kalman_filter_at_the_monte_carlo_rate():
    """On a linear-Gaussian model the filtering distribution is the Kalman filter's, so the
    PF's mean and covariance errors are Monte-Carlo errors ∝ 1/√N: ×4 particles, ÷2 error.
    16 seeds per N (one vmap); the ratio's tolerance is four standard errors from the seeds'
    own spread. The log-likelihood estimate is unbiased up to O(1/N): its mean error within
    four standard errors of 0."""
    t, Y = _cv_data()
    mk, Pk, llk = _kalman(Y)
    sd = np.sqrt(np.diagonal(Pk, axis1=1, axis2=2))                 # (K, 2)
    seeds = 16
    keys = jax.random.split(jax.random.PRNGKey(0), seeds)
    err = {}
    for N in (1000, 4000, 16000):
        run = jax.jit(jax.vmap(lambda key, N=N: pf_arrays(CV, (POS,), t, (Y,), X0, P0, key,
                                                           particles=N)))
        o = jax.device_get(run(keys))
        e_mean = np.sqrt(np.mean(((o["mean"] - mk) / sd) ** 2, axis=(1, 2)))
        e_cov = np.sqrt(np.mean(((o["cov"] - Pk) / (sd[:, :, None] * sd[:, None, :])) ** 2,
                                axis=(1, 2, 3)))
        e_ll = o["loglik"] - llk
        assert abs(e_ll.mean()) < 4 * e_ll.std(ddof=1) / math.sqrt(seeds), N
        err[N] = (e_mean, e_cov)
    for kind in (0, 1):
        for a, b in ((1000, 4000), (4000, 16000)):
            ea, eb = err[a][kind], err[b][kind]
            ratio = ea.mean() / eb.mean()
            rse = math.hypot(ea.std(ddof=1) / ea.mean(), eb.std(ddof=1) / eb.mean()) \
                / math.sqrt(seeds)
            assert abs(ratio - 2.0) < 4 * rse * ratio, (kind, a, ratio, rse)
    # and the errors are Monte-Carlo sized: a few times 1/√N of the Kalman filter's spread
    assert err[16000][0].mean() < 5 / math.sqrt(16000)
    assert err[16000][1].mean() < 5 / math.sqrt(16000)


# ---- a unicycle with GNSS and range–bearing

LANDMARKS = ((4.0, 1.0), (-2.0, 3.0), (1.0, -3.0), (6.0, 5.0))


def _unicycle_problem(K=60, seed=0, gate=None):
    model = Unicycle()
    x0, u, p = prepare(model, {"theta": 0.3}, {"v": 1.0, "omega": 0.2})
    ss = state_space(model, p, u, state_density=1e-4, input_sigma={"v": 0.05, "omega": 0.02})
    gnss = gnss_measurement(Gnss(5.0, 0.5, name="gnss"), model, gate=gate)
    rb = range_bearing_measurement(RangeBearing(10.0, LANDMARKS, 0.1, 0.03, name="rb"), model,
                                   gate=gate)
    rng = np.random.default_rng(seed)
    t = np.arange(K) * 0.1
    x = np.asarray(x0)
    X = [x]
    for k in range(1, K):
        x = np.asarray(ss.step(t[k - 1], jnp.asarray(x), 0.1, jnp.zeros(2)))
        X.append(x)
    X = np.array(X)
    hg = np.array([np.asarray(gnss.h(tk, jnp.asarray(xk))) for tk, xk in zip(t, X)])
    hr = np.array([np.asarray(rb.h(tk, jnp.asarray(xk))) for tk, xk in zip(t, X)])
    yg = hg + 0.5 * rng.standard_normal(hg.shape)
    yr = hr + np.array([0.1, 0.03]) * rng.standard_normal(hr.shape)
    yr[..., 1] = np.pi - np.mod(np.pi - yr[..., 1], 2 * np.pi)
    yg[np.arange(K) % 2 == 1] = np.nan                              # GNSS at 5 Hz
    return ss, (gnss, rb), t, {"gnss": yg, "rb": yr}, X


def test_the_same_seed_gives_the_same_estimate_to_the_bit():
    ss, ms, t, y, X = _unicycle_problem(K=30)
    ep = Epochs(t, y)
    x0, P0u = X[0], np.diag([0.1, 0.1, 0.01])
    a = pf(ss, ms, ep, x0, P0u, particles=500, seed=3)
    b = pf(ss, ms, ep, x0, P0u, particles=500, seed=3)
    c = pf(ss, ms, ep, x0, P0u, particles=500, seed=4)
    assert a.method == "pf" and a.names == ("x", "y", "theta")
    assert a.mean.shape == (30, 3) and a.cov.shape == (30, 3, 3) and a.info["ess"].shape == (30,)
    for f in ("mean", "cov"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert not np.array_equal(getattr(a, f), getattr(c, f))
    assert a.loglik == b.loglik != c.loglik
    assert np.array_equal(a.innovations["rb"].nis, b.innovations["rb"].nis)
    # the estimate is where the robot is, and its spread is honest (NEES of 3 states)
    assert np.sqrt(np.mean(np.sum((a.mean[:, :2] - X[:, :2]) ** 2, axis=1))) < 0.2
    assert np.mean(a.nees(X)) < 3 * 3


def test_dropouts_and_outliers_leave_no_nan_and_a_positive_definite_covariance():
    """Random block dropouts (whole epochs too) and 50 m / 3 rad outliers under a 99 % gate:
    every mean and covariance finite, symmetric positive definite; NIS exactly where a sample
    is; every outlier gated, no missing block used; the ESS within [1, N]."""
    ss, ms, t, y, X = _unicycle_problem(K=120, seed=5, gate=0.99)
    rng = np.random.default_rng(9)
    yg, yr = y["gnss"].copy(), y["rb"].copy()
    yr[rng.random(yr.shape[:2]) < 0.3] = np.nan
    yr[rng.random(t.size) < 0.2] = np.nan
    yg[rng.random(t.size) < 0.3] = np.nan
    out_r = (rng.random(yr.shape[:2]) < 0.05) & np.isfinite(yr[..., 0])
    yr[out_r] += np.array([50.0, 3.0])
    out_g = (rng.random(t.size) < 0.05) & np.isfinite(yg[:, 0, 0])
    yg[out_g] += 50.0
    N = 2000
    e = pf(ss, ms, Epochs(t, {"gnss": yg, "rb": yr}), X[0], np.diag([0.1, 0.1, 0.01]),
           particles=N, seed=1)
    assert np.all(np.isfinite(e.mean)) and np.all(np.isfinite(e.cov))
    assert np.allclose(e.cov, np.swapaxes(e.cov, 1, 2), rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(e.cov).min() > 0
    for name, yy, out in (("gnss", yg, out_g[:, None]), ("rb", yr, out_r)):
        inn = e.innovations[name]
        have = np.isfinite(yy).all(axis=2)
        assert np.array_equal(np.isfinite(inn.nis), have)
        assert not np.any(inn.used & ~have) and not np.any(inn.used & inn.gated)
        assert np.all(inn.gated[out]) and inn.threshold == pytest.approx(9.21034, rel=1e-5)
        assert np.all(inn.nis[inn.gated] > inn.threshold)
    ess = e.info["ess"]
    assert np.all((ess >= 1 - 1e-9) & (ess <= N * (1 + 1e-12)))
    assert np.sqrt(np.mean(np.sum((e.mean[:, :2] - X[:, :2]) ** 2, axis=1))) < 0.3


@pytest.mark.slow
def test_a_gated_block_is_as_if_it_had_no_sample():
    """Under the same seed, a block rejected by the gate leaves the estimate exactly as that
    block's absence does (its weights untouched, no log-likelihood)."""
    ss, ms, t, y, X = _unicycle_problem(K=40, gate=0.99)
    yr = y["rb"].copy()
    yr[20, 2] += np.array([30.0, 0.0])
    ya = y["rb"].copy()
    ya[20, 2] = np.nan
    P0u = np.diag([0.1, 0.1, 0.01])
    a = pf(ss, ms, Epochs(t, {"gnss": y["gnss"], "rb": yr}), X[0], P0u, particles=1000)
    b = pf(ss, ms, Epochs(t, {"gnss": y["gnss"], "rb": ya}), X[0], P0u, particles=1000)
    ga, gb = a.innovations["rb"].gated.copy(), b.innovations["rb"].gated
    assert ga[20, 2] and not gb[20, 2]
    ga[20, 2] = False
    assert np.array_equal(ga, gb)           # (a 99 % gate rejects ~1 % of good blocks too)
    assert a.innovations["rb"].nis[20, 2] > 100
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.cov, b.cov)
    assert a.loglik == b.loglik


def test_angles_are_wrapped_a_heading_across_pi_is_a_shifted_heading_near_zero():
    """A heading random walk (x ← x + Δt w, w ~ 𝒩(0, 0.3²)) measured directly, once around
    π (the particles and the measurements straddle ±π, the measurements wrapped) and once the
    same shifted by −π (around 0, nothing to wrap): the same estimate, shifted, to rounding."""
    def step(t, x, dt, w):
        return x + dt * w

    ss = StateSpace(("theta",), ("rad",), (0,), step, np.array([0.0]), np.array([0.3]))
    m = Measurement("heading", lambda t, x: x[None, :1], np.array([0.05]), ("theta",), (0,))
    rng = np.random.default_rng(2)
    truth = np.cumsum(np.r_[0.1, np.full(49, 0.1 * 0.3)] * rng.standard_normal(50))
    y0 = (truth + 0.05 * rng.standard_normal(50))[:, None, None]   # around 0
    yp = np.pi - np.mod(np.pi - (y0 + np.pi), 2 * np.pi)            # around π, wrapped
    t = np.arange(50) * 0.1
    assert np.any(yp > 3.0) and np.any(yp < -3.0)
    a = pf(ss, (m,), Epochs(t, {"heading": y0}), [0.0], [[0.01]], particles=2000)
    b = pf(ss, (m,), Epochs(t, {"heading": yp}), [np.pi], [[0.01]], particles=2000)
    d = a.mean[:, 0] + np.pi - b.mean[:, 0]
    assert np.max(np.abs(np.pi - np.mod(np.pi - d, 2 * np.pi))) < 1e-9
    np.testing.assert_allclose(b.cov, a.cov, rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(b.innovations["heading"].nis, a.innovations["heading"].nis,
                               rtol=1e-6)
    # and honest: the mean NEES of 50 epochs (1 dof; its standard error ≈ 0.2) below 2
    assert np.mean(a.nees(truth[:, None])) < 2.0


def test_a_particle_the_model_cannot_step_gets_weight_zero():
    """A model that fails (NaN) where v > 1.5 m/s — about 13 % of the prior's particles: they
    are counted as lost at the first predict, the estimate stays finite, and its velocity
    is that of the particles kept (below 1.5 at the epoch they were dropped)."""
    def step(t, x, dt, w):
        return jnp.where(x[1] > 1.5, jnp.nan, _cv_step(t, x, dt, w))

    ss = StateSpace(("p", "v"), ("m", "m/s"), (), step, DENSITY, np.array([SA]))
    t, Y = _cv_data()
    N = 4000
    e = pf(ss, (POS,), Epochs(t, {"pos": Y}), X0, P0, particles=N, seed=2)
    lost = e.info["lost"]
    assert lost[0] == 0 and 0.10 * N < lost[1] < 0.16 * N
    assert np.all(np.isfinite(e.mean)) and np.all(np.isfinite(e.cov))
    assert np.all(np.isfinite(e.innovations["pos"].nis) == np.isfinite(Y[:, :, 0]))
    assert e.mean[1, 1] < 1.5 and np.linalg.eigvalsh(e.cov).min() > 0


@pytest.mark.slow
def test_the_box_muller_draws_are_standard_normal():
    """200,001 draws (an odd count: the last pair cut): Kolmogorov–Smirnov against 𝒩(0, 1),
    mean, variance and kurtosis within four standard errors, the two halves of each pair
    uncorrelated."""
    from scipy.stats import kstest

    n = 200_001
    z = np.asarray(standard_normal(jax.random.PRNGKey(7), (n,)))
    assert z.shape == (n,) and np.all(np.isfinite(z))
    assert kstest(z, "norm").pvalue > 1e-3
    se = 1 / math.sqrt(n)
    assert abs(z.mean()) < 4 * se and abs(z.var() - 1) < 4 * math.sqrt(2) * se
    assert abs(np.mean(z ** 4) - 3) < 4 * math.sqrt(96) * se
    m = (n + 1) // 2
    assert abs(np.corrcoef(z[: n - m], z[m:])[0, 1]) < 4 / math.sqrt(n - m)
    assert np.asarray(standard_normal(jax.random.PRNGKey(7), (3, 5))).shape == (3, 5)


@pytest.mark.parametrize("N", [1, 7, 1000])
def test_systematic_indices_are_cuthbertlibs_and_keep_each_weights_share(N):
    """The pure-JAX systematic resampler gives cuthbertlib's indices for the same key, and
    (systematic's defining property) particle j has ⌊N w_j⌋ or ⌈N w_j⌉ offspring."""
    systematic = pytest.importorskip("cuthbertlib.resampling.systematic")
    for s in range(5):
        k1, k2 = jax.random.split(jax.random.PRNGKey(s))
        logw = 3.0 * jax.random.normal(k1, (N,))
        idx = np.asarray(systematic_indices(k2, logw, N))
        assert np.array_equal(idx, np.asarray(systematic.resampling(k2, logw, logw, N)[0]))
        w = np.exp(np.asarray(logw) - np.logaddexp.reduce(np.asarray(logw)))
        counts = np.bincount(idx, minlength=N)
        assert np.all(counts >= np.floor(N * w - 1e-9)) and np.all(counts <= np.ceil(N * w + 1e-9))
        assert np.all(np.diff(idx) >= 0)


@pytest.mark.parametrize("kw, key", [({"particles": 0}, "particles"),
                                     ({"particles": 10.5}, "particles"),
                                     ({"seed": -1}, "seed"),
                                     ({"ess_threshold": 1.5}, "ess_threshold"),
                                     ({"x0": [0.0]}, "x0"),
                                     ({"P0": [[1.0, 0.0], [0.0, -1.0]]}, "P0"),
                                     ({"epochs": Epochs(np.arange(3.0), {})}, "epochs"),
                                     ({"epochs": Epochs(np.arange(3.0),
                                                        {"pos": np.zeros((3, 1, 2))})},
                                      "pos")])
def test_bad_arguments_are_refused_by_name(kw, key):
    args = {"epochs": Epochs(np.arange(3.0), {"pos": np.zeros((3, 1, 1))}), "x0": X0,
            "P0": P0} | kw
    with pytest.raises(InputError, match=key):
        pf(CV, (POS,), args.pop("epochs"), args.pop("x0"), args.pop("P0"), **args)
