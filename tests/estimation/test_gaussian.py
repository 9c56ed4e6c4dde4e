"""The Gaussian filters against oracles: on a linear-Gaussian model the EKF and UKF are the
Kalman filter written here (and the smoother the RTS written here) to 1e-10; on the nonlinear
unicycle the EKF is FilterPy's ExtendedKalmanFilter on the same RK4 step to 1e-10; the χ² gate
rejects exactly what its threshold says; 10⁴ epochs of dropouts, outliers and pauses keep the
covariance symmetric positive definite."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim._float64 import float64
from wmrsim.errors import InputError
from wmrsim.estimation import (
    Epochs,
    Measurement,
    StateSpace,
    gnss_measurement,
    range_bearing_measurement,
    state_space,
)
from wmrsim.estimation.gaussian import ekf, ekf_arrays, rts, ukf
from wmrsim.models import Unicycle
from wmrsim.sensors import Gnss, RangeBearing
from wmrsim.sim import prepare

pytest.importorskip("cuthbertlib")


# == a linear-Gaussian model: 2D constant velocity, acceleration inputs perturbed ==========
def _F(dt):
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def _B(dt):
    return np.array([[dt * dt / 2, 0], [0, dt * dt / 2], [dt, 0], [0, dt]])


A_CMD = np.array([0.2, -0.1])         # the commanded acceleration [m/s²]


def _linear():
    def step(t, x, dt, w):
        F = jnp.eye(4).at[0, 2].set(dt).at[1, 3].set(dt)
        B = jnp.array([[dt * dt / 2, 0], [0, dt * dt / 2], [dt, 0], [0, dt]])
        return F @ x + B @ (jnp.asarray(A_CMD) + w)

    q = np.array([1e-3, 2e-3, 1e-3, 5e-4])
    sig = np.array([0.3, 0.2])
    ss = StateSpace(("x", "y", "vx", "vy"), ("m", "m", "m/s", "m/s"), (), step, q, sig,
                    ("ax", "ay"))
    pos = Measurement("pos", lambda t, x: x[None, :2], np.array([0.5, 0.7]), ("x", "y"))
    # two blocks of one component each: the two speeds, measured separately
    vel = Measurement("vel", lambda t, x: x[2:4, None], np.array([0.2]), ("v",), blocks=2,
                      block_column="axis")
    rng = np.random.default_rng(3)
    K = 200
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.3, K - 1))])
    x = np.array([0.0, 0.0, 1.0, 0.5])
    m0, P0 = np.array([0.1, -0.2, 0.8, 0.6]), np.diag([1.0, 1.0, 0.3, 0.3])
    yp, yv = np.full((K, 1, 2), np.nan), np.full((K, 2, 1), np.nan)
    for k in range(K):
        if k:
            dt = t[k] - t[k - 1]
            x = _F(dt) @ x + _B(dt) @ (A_CMD + sig * rng.standard_normal(2)) \
                + np.sqrt(q * dt) * rng.standard_normal(4)
        if rng.random() < 0.6:
            yp[k, 0] = x[:2] + np.array([0.5, 0.7]) * rng.standard_normal(2)
        for b in range(2):
            if rng.random() < 0.4:
                yv[k, b, 0] = x[2 + b] + 0.2 * rng.standard_normal()
    return ss, (pos, vel), Epochs(t, {"pos": yp, "vel": yv}), m0, P0


def _kf(ss, meas, ep, m0, P0):
    """The plain Kalman filter (covariance form), block by block, and its RTS smoother."""
    m, P = m0.copy(), P0.copy()
    ms, Ps, mps, Pps, ll = [], [], [], [], 0.0
    nis = {mm.name: np.full(ep.y[mm.name].shape[:2], np.nan) for mm in meas}
    Hs = {"pos": [np.eye(4)[:2]], "vel": [np.eye(4)[2:3], np.eye(4)[3:4]]}
    for k, tk in enumerate(ep.t):
        if k:
            dt = tk - ep.t[k - 1]
            G = _B(dt)
            Q = np.diag(ss.state_density) * dt + G @ np.diag(ss.input_sigma**2) @ G.T
            m = _F(dt) @ m + G @ A_CMD
            P = _F(dt) @ P @ _F(dt).T + Q
        mps.append(m.copy())
        Pps.append(P.copy())
        for mm in meas:
            R = np.diag(mm.sigma**2)
            for b in range(mm.blocks):
                y = ep.y[mm.name][k, b]
                if np.any(np.isnan(y)):
                    continue
                H = Hs[mm.name][b]
                S = H @ P @ H.T + R
                nu = y - H @ m
                K_ = P @ H.T @ np.linalg.inv(S)
                m = m + K_ @ nu
                P = (np.eye(4) - K_ @ H) @ P
                P = 0.5 * (P + P.T)
                nis[mm.name][k, b] = nu @ np.linalg.solve(S, nu)
                ll += -0.5 * (nu @ np.linalg.solve(S, nu) + np.linalg.slogdet(2 * np.pi * S)[1])
        ms.append(m.copy())
        Ps.append(P.copy())
    msm, Psm = [ms[-1]], [Ps[-1]]
    for k in range(len(ep.t) - 2, -1, -1):
        F = _F(ep.t[k + 1] - ep.t[k])
        Gk = Ps[k] @ F.T @ np.linalg.inv(Pps[k + 1])
        msm.insert(0, ms[k] + Gk @ (msm[0] - mps[k + 1]))
        Psm.insert(0, Ps[k] + Gk @ (Psm[0] - Pps[k + 1]) @ Gk.T)
    return np.array(ms), np.array(Ps), ll, nis, np.array(msm), np.array(Psm)


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_on_a_linear_model_the_filters_are_the_kalman_filter(method):
    ss, meas, ep, m0, P0 = _linear()
    ms, Ps, ll, nis, _, _ = _kf(ss, meas, ep, m0, P0)
    est = (ekf if method == "ekf" else ukf)(ss, meas, ep, m0, P0)
    assert est.method == method
    np.testing.assert_allclose(est.mean, ms, rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.cov, Ps, rtol=0, atol=1e-10)
    assert abs(est.loglik - ll) < 1e-10 * max(1.0, abs(ll))
    for name, want in nis.items():
        got = est.innovations[name]
        np.testing.assert_allclose(got.nis, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(got.used, np.isfinite(want))
        assert not got.gated.any() and got.threshold is None
    assert est.innovations["pos"].updates == np.sum(np.isfinite(nis["pos"]))


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_the_smoother_is_the_rts_smoother(method):
    """Over the EKF (its Jacobians) and over the UKF (the unscented regression of each
    interval): on a linear model both are the plain RTS smoother."""
    ss, meas, ep, m0, P0 = _linear()
    *_, msm, Psm = _kf(ss, meas, ep, m0, P0)
    est = (ekf if method == "ekf" else ukf)(ss, meas, ep, m0, P0)
    sm = rts(ss, est, ep)
    assert sm.method == f"{method}+rts" and sm.loglik == est.loglik
    np.testing.assert_allclose(sm.mean, msm, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sm.cov, Psm, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(sm.mean[-1], est.mean[-1])
    assert np.all(np.trace(sm.cov, axis1=1, axis2=2) <= np.trace(est.cov, axis1=1, axis2=2)
                  + 1e-12)


# == the nonlinear unicycle =================================================================
def _unicycle_data(K=400, dt=0.01, every=20, sigma=0.5, seed=0, outliers=()):
    model = Unicycle()
    inputs = {"v": 1.0, "omega": {"sine": {"amplitude": 0.3, "frequency": 0.05}}}
    _, u, p = prepare(model, {}, inputs)
    ss = state_space(model, p, u, state_density=[1e-4, 1e-4, 1e-5], input_sigma=[0.05, 0.02])
    rng = np.random.default_rng(seed)
    t = np.arange(K) * dt
    x = np.array([0.0, 0.0, 0.1])
    X = [x]
    with float64():
        step = jax.jit(ss.step)
        for k in range(1, K):
            w = ss.input_sigma * rng.standard_normal(2)
            x = np.asarray(step(t[k - 1], x, dt, w)) + np.sqrt(ss.state_density * dt) \
                * rng.standard_normal(3)
            X.append(x)
    X = np.array(X)
    y = np.full((K, 1, 2), np.nan)
    idx = np.arange(every, K, every)
    y[idx, 0] = X[idx, :2] + sigma * rng.standard_normal((idx.size, 2))
    for i in outliers:
        y[idx[i], 0] += 20.0
    gnss = gnss_measurement(Gnss(1 / (every * dt), sigma), model)
    return model, ss, gnss, Epochs(t, {gnss.name: y}), X, idx


def test_the_ekf_is_filterpys_on_the_same_discretisation():
    from filterpy.kalman import ExtendedKalmanFilter

    model, ss, gnss, ep, X, idx = _unicycle_data()
    m0, P0 = np.array([0.2, -0.1, 0.0]), np.diag([0.5, 0.5, 0.05])
    est = ekf(ss, [gnss], ep, m0, P0)

    with float64():
        w0 = jnp.zeros(2)
        f = jax.jit(lambda t, x, dt: ss.step(t, x, dt, w0))
        Fj = jax.jit(jax.jacfwd(lambda t, x, dt: ss.step(t, x, dt, w0), argnums=1))

        class Ekf(ExtendedKalmanFilter):
            def predict_x(self, u=0):
                self.x = np.asarray(f(self.tk, self.x[:, 0], self.dt))[:, None]

        fp = Ekf(dim_x=3, dim_z=2)
        fp.x, fp.P, fp.R = m0[:, None].copy(), P0.copy(), np.diag(gnss.sigma**2)
        G = jax.jit(jax.jacfwd(lambda t, x, dt, w: ss.step(t, x, dt, w), argnums=3))
        means, covs, ll = [], [], 0.0
        for k, tk in enumerate(ep.t):
            if k:
                fp.tk, fp.dt = ep.t[k - 1], tk - ep.t[k - 1]
                fp.F = np.asarray(Fj(fp.tk, fp.x[:, 0], fp.dt))
                Gk = np.asarray(G(fp.tk, fp.x[:, 0], fp.dt, jnp.zeros(2)))
                fp.Q = np.diag(ss.state_density) * fp.dt \
                    + Gk @ np.diag(ss.input_sigma**2) @ Gk.T
                fp.predict()
            y = ep.y[gnss.name][k, 0]
            if np.all(np.isfinite(y)):
                fp.update(y[:, None], lambda x: np.eye(3)[:2], lambda x: x[:2])
                ll += fp.log_likelihood
            means.append(fp.x[:, 0].copy())
            covs.append(fp.P.copy())
    np.testing.assert_allclose(est.mean, np.array(means), rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.cov, np.array(covs), rtol=0, atol=1e-10)
    assert abs(est.loglik - ll) < 1e-10 * abs(ll)


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_the_gate_rejects_outliers_at_its_threshold(method):
    outliers = (3, 7, 11, 15)
    model, ss, _, ep, X, idx = _unicycle_data(K=2000, outliers=outliers)
    gnss = gnss_measurement(Gnss(5.0, 0.5), model, gate=0.99)
    m0, P0 = np.array([0.0, 0.0, 0.1]), np.diag([0.2, 0.2, 0.02])
    filt = ekf if method == "ekf" else ukf
    est = filt(ss, [gnss], ep, m0, P0)
    inn = est.innovations[gnss.name]
    assert inn.threshold == pytest.approx(9.2103404, rel=1e-7) and inn.dof == 2
    present = np.isfinite(inn.nis[:, 0])
    # the rule, exactly: a sample is gated iff its NIS exceeds the threshold
    np.testing.assert_array_equal(inn.gated[:, 0], present & (inn.nis[:, 0] > inn.threshold))
    np.testing.assert_array_equal(inn.used[:, 0], present & ~inn.gated[:, 0])
    assert inn.gated[idx[list(outliers)], 0].all()
    assert inn.gated.sum() <= len(outliers) + 4      # 1 % of 99 good fixes falsely rejected
    err = np.hypot(*(est.mean[:, :2] - X[:, :2]).T)
    assert np.sqrt(np.mean(err[200:] ** 2)) < 0.3
    ungated = filt(ss, [gnss_measurement(Gnss(5.0, 0.5), model)], ep, m0, P0)
    err_u = np.hypot(*(ungated.mean[:, :2] - X[:, :2]).T)
    assert np.sqrt(np.mean(err_u[200:] ** 2)) > 3 * np.sqrt(np.mean(err[200:] ** 2))


@pytest.mark.parametrize("method", ["ekf", pytest.param("ukf", marks=pytest.mark.slow)])
def test_ten_thousand_epochs_of_dropouts_outliers_and_pauses_stay_positive_definite(method):
    """GNSS with 30 % dropouts, 2 % outliers of 50 m and pauses of 60 s with no fix, and
    range–bearing to three landmarks (bearings across ±π): the estimate has no NaN and every
    covariance is symmetric with eigenvalues > 0."""
    model = Unicycle()
    inputs = {"v": 0.5, "omega": {"sine": {"amplitude": 0.4, "frequency": 0.01}}}
    _, u, p = prepare(model, {}, inputs)
    ss = state_space(model, p, u, input_sigma=[0.05, 0.02])
    K, dt = 10_000, 0.1
    rng = np.random.default_rng(7)
    t = np.arange(K) * dt
    with float64():
        step = jax.jit(ss.step)
        X = [np.array([0.0, 0.0, 0.0])]
        for k in range(1, K):
            X.append(np.asarray(step(t[k - 1], X[-1], dt, ss.input_sigma
                                     * rng.standard_normal(2))))
    X = np.array(X)
    lm = np.array([[5.0, 5.0], [-10.0, 3.0], [0.0, -20.0]])
    g = gnss_measurement(Gnss(2.0, 1.0), model, gate=0.999)
    rbm = range_bearing_measurement(RangeBearing(2.0, tuple(map(tuple, lm)), 0.2, 0.05),
                                    model, gate=0.999)
    yg = X[:, None, :2] + rng.standard_normal((K, 1, 2))
    yg[rng.random(K) < 0.3] = np.nan
    out = rng.random(K) < 0.02
    yg[out] += 50.0
    d = lm[None] - X[:, None, :2]
    yr = np.stack([np.hypot(d[..., 0], d[..., 1]) + 0.2 * rng.standard_normal((K, 3)),
                   np.angle(np.exp(1j * (np.arctan2(d[..., 1], d[..., 0]) - X[:, None, 2]
                                         + 0.05 * rng.standard_normal((K, 3)))))], axis=-1)
    yr[rng.random((K, 3)) < 0.5] = np.nan
    yr[rng.random((K, 3)) < 0.01, 1] += 2.0                  # bearing outliers
    for start in (2000, 5000, 8000):                          # 60 s with nothing at all
        yg[start:start + 600] = np.nan
        yr[start:start + 600] = np.nan
    ep = Epochs(t, {g.name: yg, rbm.name: yr})
    filt = ekf if method == "ekf" else ukf
    est = filt(ss, [g, rbm], ep, np.zeros(3), np.diag([1.0, 1.0, 0.1]))
    assert np.all(np.isfinite(est.mean)) and np.all(np.isfinite(est.cov))
    np.testing.assert_allclose(est.cov, np.swapaxes(est.cov, 1, 2), rtol=0, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(est.cov)) > 0
    out &= np.isfinite(yg[:, 0, 0])                           # the outliers not dropped
    assert out.sum() > 50 and est.innovations[g.name].gated[out, 0].mean() > 0.95
    err = np.hypot(*(est.mean[:, :2] - X[:, :2]).T)
    assert np.median(err) < 0.5 and math.isfinite(est.loglik)
    sm = rts(ss, est, ep)                                       # and so does the smoother
    assert np.all(np.isfinite(sm.mean)) and np.min(np.linalg.eigvalsh(sm.cov)) > 0
    np.testing.assert_allclose(sm.cov, np.swapaxes(sm.cov, 1, 2), rtol=0, atol=1e-12)
    assert np.median(np.hypot(*(sm.mean[:, :2] - X[:, :2]).T)) < np.median(err)


def test_bad_priors_and_epochs_are_refused():
    ss, meas, ep, m0, P0 = _linear()
    with pytest.raises(InputError, match="x0"):
        ekf(ss, meas, ep, m0[:3], P0)
    with pytest.raises(InputError, match="P0"):
        ekf(ss, meas, ep, m0, -P0)
    with pytest.raises(InputError, match="epochs"):
        ekf(ss, meas, Epochs(ep.t, {"pos": ep.y["pos"]}), m0, P0)
    with pytest.raises(InputError, match="kappa"):
        ukf(ss, meas, ep, m0, P0, kappa=-5.0)


@pytest.mark.slow
def test_the_core_vmaps_and_differentiates():
    """One jax.vmap over data sets gives each run's filter; jax.grad of the log-likelihood
    with respect to a measurement's σ matches central differences."""
    ss, meas, ep, m0, P0 = _linear()
    ep = Epochs(ep.t[:60], {k: v[:60] for k, v in ep.y.items()})
    with float64():
        ys = tuple(ep.y[m.name] for m in meas)
        batch = tuple(np.stack([y, y + 0.1]) for y in ys)
        run = jax.jit(jax.vmap(lambda ys: ekf_arrays(ss, meas, ep.t, ys, m0, P0)))
        out = run(batch)
        one = ekf(ss, meas, Epochs(ep.t, {m.name: y[1] for m, y in zip(meas, batch)}), m0, P0)
        np.testing.assert_allclose(out["mean"][1], one.mean, rtol=0, atol=1e-12)

        def ll(s):
            return ekf_arrays(ss, meas, ep.t, ys, m0, P0,
                              {"sigma": (s, jnp.asarray(meas[1].sigma))})["loglik"]

        s0 = jnp.asarray(meas[0].sigma)
        g = np.asarray(jax.jit(jax.grad(ll))(s0))
        llj, h = jax.jit(ll), 1e-6
        fd = [(float(llj(s0.at[i].add(h))) - float(llj(s0.at[i].add(-h)))) / (2 * h)
              for i in range(2)]
    np.testing.assert_allclose(g, fd, rtol=1e-6)
