"""wmrsim.fit.diagnostics: the verdict's false-alarm rate over seeded white noise (numpy draws,
a linear fit's residuals), its indifference to significant-but-immaterial departures on a long
log, its detection of each kind of misfit, and the metrics against their formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.fit import diagnostics as dg
from wmrsim.fit.diagnostics import goodness_of_fit, information_criteria, validation_metrics

CH = ["x", "y", "theta"]


def _linear_fit_residuals(rng, X, n_logs, n, k):
    """Residuals (I − H) e of a least-squares fit of X to white noise, split into logs."""
    e = rng.normal(size=X.shape[0])
    beta, *_ = np.linalg.lstsq(X, e, rcond=None)
    r = e - X @ beta
    return [r.reshape(n_logs, n, k)[i] for i in range(n_logs)]


def _draws(seeds, p=4, n_logs=2, n=60, k=3):
    rng = np.random.default_rng(seeds)
    X = rng.normal(size=(n_logs * n * k, p))
    return [goodness_of_fit(_linear_fit_residuals(rng, X, n_logs, n, k), CH, p)
            for _ in range(2000)]


def test_p_values_are_uniform_and_the_false_alarm_rate_is_the_stated_one(monkeypatch):
    """2000 linear fits (4 parameters) to white noise, 2 logs × 60 samples × 3 channels: the χ²
    and Ljung–Box p-values are uniform (their 5 % tails hold 5 % of the draws: the degrees of
    freedom are counted right), and with the materiality thresholds switched off the
    significance tests alone fail α = 1 % of the fits (Bonferroni over 3 × 3 tests); with them,
    no more."""
    res = _draws(0)
    se5 = 3 * math.sqrt(0.05 * 0.95 / 2000)                      # 3 binomial SDs: 0.015
    p_all = np.array([r["p_value"] for r in res])
    assert abs(np.mean(p_all < 0.05) - 0.05) < se5
    assert abs(np.mean(p_all < 0.5) - 0.5) < 0.04
    for c in CH:
        pc = np.array([r["channels"][c]["p_value"] for r in res])
        pl = np.array([r["channels"][c]["ljung_box"]["p_value"] for r in res])
        pb = np.array([r["channels"][c]["bias_p_value"] for r in res])
        assert abs(np.mean(pc < 0.05) - 0.05) < se5, c
        assert abs(np.mean(pl < 0.05) - 0.05) < se5 + 0.01, c     # LB is asymptotic
        assert abs(np.mean(pb < 0.05) - 0.05) < se5, c
    fails = np.mean([not r["passed"] for r in res])
    assert fails <= dg.ALPHA + 3 * math.sqrt(dg.ALPHA / 2000)
    monkeypatch.setattr(dg, "MAX_VARIANCE_RATIO", 1.0)
    monkeypatch.setattr(dg, "MAX_AUTOCORRELATION", 0.0)
    monkeypatch.setattr(dg, "MAX_BIAS", 0.0)
    raw = np.mean([not r["passed"] for r in _draws(0)])
    band = 3 * math.sqrt(dg.ALPHA / 2000)                        # 0.0067
    assert dg.ALPHA / 2 - band < raw <= dg.ALPHA + band, raw    # ≈ α (some tests overlap)


def test_a_long_log_fails_only_on_material_departures():
    """30 000 samples of a right model: σ stated 5 % low on x, residuals with lag-1 correlation
    0.1 on y, a smooth integration error of 10⁻³ σ on theta — each significant (p < 10⁻⁶), none
    material: the fit passes, the correlation is noted."""
    rng = np.random.default_rng(1)
    n = 10_000
    z = rng.normal(size=(n, 3))
    z[:, 0] *= 1.05
    e = rng.normal(size=n)
    ar = np.empty(n)
    ar[0] = e[0]
    for i in range(1, n):
        ar[i] = 0.1 * ar[i - 1] + math.sqrt(1 - 0.01) * e[i]
    z[:, 1] = ar
    z[:, 2] += 1e-3 * np.sin(np.linspace(0, 20, n))
    g = goodness_of_fit([z], CH, 5)
    assert g["channels"]["x"]["p_value"] < 1e-6
    assert g["channels"]["y"]["ljung_box"]["p_value"] < 1e-6
    assert g["passed"] and g["failed_channels"] == [], g["channels"]
    assert g["channels"]["y"]["notes"] and not g["channels"]["x"]["notes"]
    assert g["channels"]["x"]["noise_estimate_ratio"] == pytest.approx(1.05, abs=0.02)


def _white(seed, n=300, logs=2):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=(n, 3)) for _ in range(logs)]


@pytest.mark.parametrize("seed", range(20))
def test_twice_the_stated_variance_is_detected_on_its_channel_only(seed):
    z = _white(seed)
    for r in z:
        r[:, 1] *= math.sqrt(2.0)
    g = goodness_of_fit(z, CH, 6)
    assert g["failed_channels"] == ["y"], g["channels"]
    assert g["channels"]["y"]["variance_ratio"] == pytest.approx(2.0, rel=0.2)
    assert any("noise levels" in a for a in g["advice"])


def _ar1(rng, n, rho):
    e = rng.normal(size=n) * math.sqrt(1 - rho**2)
    x = np.empty(n)
    x[0] = rng.normal()
    for i in range(1, n):
        x[i] = rho * x[i - 1] + e[i]
    return x


@pytest.mark.parametrize("seed", range(10))
def test_correlated_residuals_are_detected(seed):
    """AR(1), ρ = 0.5, unit variance: the size is right, the whiteness is not."""
    z = _white(seed)
    rng = np.random.default_rng(100 + seed)
    for r in z:
        r[:, 2] = _ar1(rng, r.shape[0], 0.5)
    g = goodness_of_fit(z, CH, 6)
    assert g["failed_channels"] == ["theta"], g["channels"]
    ch = g["channels"]["theta"]
    assert ch["lag1_autocorrelation"] == pytest.approx(0.5, abs=0.12)
    assert ch["ljung_box"]["lags"] == 40 and ch["ljung_box"]["lags_per_log"] == [20, 20]
    assert any("subsample" in a for a in g["advice"])


def test_a_bias_on_one_channel_is_detected():
    z = _white(3)
    for r in z:
        r[:, 0] += 0.7
    g = goodness_of_fit(z, CH, 6)
    assert g["failed_channels"] == ["x"]
    assert any("offset" in p for p in g["channels"]["x"]["problems"])
    assert any("offset" in a for a in g["advice"])


def test_a_local_minimum_is_detected_with_its_advice():
    """The issue's residual variance of 5958: heading residuals 0.84 rad against 0.005."""
    z = _white(4)
    t = np.linspace(0, 60, 300)
    for r in z:
        r[:, 2] += 0.84 / 0.005 * np.sin(0.3 * t)
        r[:, :2] += 30 * np.cos(0.2 * t)[:, None]
    g = goodness_of_fit(z, CH, 6)
    assert set(g["failed_channels"]) == set(CH)
    assert g["residual_variance"] > 1000
    assert any("local minimum" in a and "segments" in a and "units" in a for a in g["advice"])


# -- a wrong friction law and a log in ms read as s, fitted in the test by scipy ------------------
def _mass(theta, t, coulomb=True, stretch=1.0):
    """Speed and position of a mass pushed by F(t/stretch) with viscous (and Coulomb)
    friction: m v' = F − b v − Fc tanh(v/0.05), x' = v, from rest (scipy's LSODA)."""
    from scipy.integrate import odeint

    m, b = theta[0], theta[1]
    fc = theta[2] if coulomb else 0.0

    def rhs(s, tt):
        f = 2.0 * math.sin(0.5 * tt / stretch) + math.sin(1.3 * tt / stretch)
        return [(f - b * s[0] - fc * math.tanh(s[0] / 0.05)) / m, s[0]]

    return odeint(rhs, [0.0, 0.0], t, rtol=1e-9, atol=1e-11, mxstep=50_000)


SIG = np.array([0.01, 0.02])                                       # v [m/s], x [m]


def _fit(t, y, coulomb, start, stretch=1.0):
    from scipy.optimize import least_squares

    def res(th):
        return ((_mass(th, t, coulomb, stretch) - y) / SIG).ravel()

    sol = least_squares(res, start, x_scale="jac", bounds=(1e-2, 1e3))   # m, b, Fc > 0
    return res(sol.x).reshape(-1, 2), sol.x.size


@pytest.fixture(scope="module")
def friction_log():
    t = np.linspace(0, 30, 301)
    rng = np.random.default_rng(5)
    return t, _mass([1.0, 0.5, 0.3], t) + rng.normal(size=(t.size, 2)) * SIG


def test_a_wrong_friction_law_is_a_misfit_and_the_right_one_is_not(friction_log):
    t, y = friction_log
    r, p = _fit(t, y, True, [1.3, 0.35, 0.2])
    good = goodness_of_fit([r], ["v", "x"], p)
    assert good["passed"], good["channels"]
    assert good["residual_variance"] == pytest.approx(1.0, abs=0.2)
    r, p = _fit(t, y, False, [1.3, 0.35])
    bad = goodness_of_fit([r], ["v", "x"], p)
    assert not bad["passed"] and "v" in bad["failed_channels"], bad["channels"]
    assert any("not white" in q for q in bad["channels"]["v"]["problems"])
    assert information_criteria(bad["chi2"], bad["samples"], 2)["aic"] > \
        information_criteria(good["chi2"], good["samples"], 3)["aic"] + 10


def test_time_in_ms_read_as_seconds_is_a_misfit(friction_log):
    """The log's times (and so its inputs' times) 1000× too long: the fit of the right law
    cannot match both the speed and the position."""
    t, y = friction_log
    r, p = _fit(t * 1000.0, y, True, [1.3, 0.35, 0.2], stretch=1000.0)
    g = goodness_of_fit([r], ["v", "x"], p)
    assert not g["passed"] and "x" in g["failed_channels"]
    assert g["residual_variance"] > dg.LOCAL_MINIMUM_RATIO
    assert any("ms read as s" in a for a in g["advice"])


def test_a_noise_level_stated_too_large_is_reported_not_failed():
    z = _white(6)
    for r in z:
        r[:, 1] *= 0.4
    g = goodness_of_fit(z, CH, 6)
    assert g["passed"]
    assert g["channels"]["y"]["notes"] and g["channels"]["y"]["passed"]
    assert any("smaller than stated" in a for a in g["advice"])


def test_ljung_box_against_the_textbook_formula_with_gaps():
    """One log: Q = n(n+2) Σ ρ_k²/(n−k) by an explicit loop, its p-value scipy's χ² tail for a
    long log, a Monte-Carlo one for a short log; a NaN sample drops its pairs."""
    from scipy import stats

    rng = np.random.default_rng(7)
    for n, h in ((1200, 20), (57, 11)):
        x = rng.normal(size=n)
        lb = dg.ljung_box([x])
        rho = [sum(x[i] * x[i + k] for i in range(n - k)) / sum(v * v for v in x)
               for k in range(1, h + 1)]
        q = n * (n + 2) * sum(r * r / (n - k) for k, r in zip(range(1, h + 1), rho))
        assert lb["lags"] == h and lb["statistic"] == pytest.approx(q, rel=1e-12)
        if n >= dg.MC_SAMPLES:
            assert lb["null"] == "chi2"
            assert lb["p_value"] == pytest.approx(stats.chi2.sf(q, h), rel=1e-12)
        else:
            assert lb["null"] == "monte_carlo"
            mc = dg._q_null(n, h)
            assert lb["p_value"] == pytest.approx((1 + np.sum(mc >= q)) / (1 + mc.size))
    y = x.copy()
    y[10] = np.nan
    lb2 = dg.ljung_box([y])
    rho1 = sum(y[i] * y[i + 1] for i in range(n - 1) if i not in (9, 10)) / \
        sum(v * v for v in y if v == v)
    assert lb2["rho"][0] == pytest.approx(rho1, rel=1e-12) and lb2["lags"] == 11
    two = dg.ljung_box([x, x[:20]])                                # statistics add over logs
    assert two["statistic"] == pytest.approx(q + dg.ljung_box([x[:20]])["statistic"])
    assert two["lags"] == h + 4


def test_too_few_samples_cannot_pass():
    g = goodness_of_fit([np.zeros((4, 3))], CH, 12)
    assert not g["passed"] and g["dof"] == 0
    assert any("more samples" in a for a in g["advice"])


def test_information_criteria_are_minus_twice_the_log_likelihood_plus_penalty():
    rng = np.random.default_rng(8)
    sigma = np.array([0.1, 0.3])
    e = rng.normal(size=(50, 2)) * sigma
    from scipy import stats

    m2ll = -2 * float(np.sum(stats.norm.logpdf(e, scale=sigma)))
    const = 100 * math.log(2 * math.pi) + 2 * 50 * float(np.sum(np.log(sigma)))
    chi2 = float(np.sum((e / sigma) ** 2))
    ic = information_criteria(chi2, 100, 3)
    assert ic["aic"] == pytest.approx(m2ll - const + 6, rel=1e-12)
    assert ic["bic"] == pytest.approx(m2ll - const + 3 * math.log(100), rel=1e-12)


def test_validation_metrics_against_their_formulas():
    rng = np.random.default_rng(9)
    t = np.linspace(0, 10, 200)
    y = np.column_stack([np.sin(t), 0.5 * t, np.pi - 0.001 + 0 * t])
    sig = np.array([0.05, 0.05, 0.01])
    yh = y + rng.normal(size=y.shape) * sig
    yh[:, 2] = -np.pi + 0.001 + rng.normal(size=200) * 0.01        # across the ±π cut
    yh[5, 0] = np.nan
    v = validation_metrics(y, yh, sig, CH, angles=[False, False, True])
    ok = np.isfinite(yh[:, 0])
    e = y[ok, 0] - yh[ok, 0]
    nrmse = np.linalg.norm(e) / np.linalg.norm(y[ok, 0] - y[ok, 0].mean())
    c = v["channels"]["x"]
    assert c["samples"] == 199 and c["nrmse"] == pytest.approx(nrmse, rel=1e-12)
    assert c["fit_percent"] == pytest.approx(100 * (1 - nrmse), rel=1e-12)
    assert c["chi2_per_sample"] == pytest.approx(np.mean((e / 0.05) ** 2), rel=1e-12)
    assert c["rms"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert v["channels"]["theta"]["rms"] < 0.03                    # wrapped: 0.002 + noise
    assert v["channels"]["theta"]["fit_percent"] is None           # a constant channel
    assert v["passed"]
    bad = validation_metrics(y, y + rng.normal(size=y.shape) * sig * [1, 1.6, 1], sig, CH)
    assert bad["failed_channels"] == ["y"]
