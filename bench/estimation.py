"""State estimation (issue 28): the particle filter and the EKF against their peers, in one run.

* ``pf_range_bearing``: the particle filter (:func:`wmrsim.estimation.particle.pf_arrays`),
  10,000 particles, on a unicycle with range–bearing updates to 20 landmarks (10 Hz, 60 s:
  a whole log), against a vectorised NumPy particle filter written here — the same algorithm
  (RK4 of the same model, each landmark's block in turn with its NIS from the predicted cloud,
  ESS-triggered systematic resampling, the same summaries). Updates per second of the whole
  log; target ≥ 10× NumPy. Also the two resamplers (pure JAX, cuthbertlib's numba callback).
* ``pf_lidar``: the same filter with a 2D lidar of 61 beams against a polygon map
  (:func:`wmrsim.sensors.lidar.ray_cast` for every particle), 10,000 particles: updates per
  second; target ≥ 40 Hz on this 2-core machine (the published anchor, CDDT: 2,500
  particles × 61 rays at 40 Hz on one core).
* ``ekf_step``: the EKF step against FilterPy's ``ExtendedKalmanFilter`` on the same model
  (FilterPy given a NumPy Jacobian); target ≥ 20×.
* ``ekf_monte_carlo``: 1,000 Monte-Carlo EKF runs in one ``jax.vmap``: steps/s/run.

Every figure is a ratio against its peer measured in this same process, one after the other.
Times are best of ``repeats``, wall clock and the process's CPU time (XLA may use more than
one thread: the CPU time says how much of the machine each took). Usage: ``python
bench/estimation.py [--only NAME ...] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

#: the log's inputs: v [m/s] and ω [rad/s] as sines (``wmrsim.inputs`` vocabulary)
INPUTS = {"v": {"sine": {"offset": 1.0, "amplitude": 0.3, "frequency": 0.05}},
          "omega": {"sine": {"offset": 0.0, "amplitude": 0.4, "frequency": 0.03}}}
INPUT_SIGMA = {"v": 0.05, "omega": 0.02}
STATE_DENSITY = 1e-4


def _best(fn, repeats):
    """(best wall [s], CPU [s] of that call, the last result) of ``repeats`` calls."""
    best, cpu, out = math.inf, math.inf, None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        w, c = time.perf_counter() - t0, time.process_time() - c0
        if w < best:
            best, cpu = w, c
    return best, cpu, out


# ---- the range–bearing log ------------------------------------------------------------------

def _landmarks(n=20, seed=3):
    rng = np.random.default_rng(seed)
    return tuple(map(tuple, rng.uniform(-25.0, 25.0, (n, 2))))


def range_bearing_problem(t1=60.0, landmarks=20, rate_hz=10.0):
    """The unicycle, its 60 s log of range–bearing rows, the epochs and the truth."""
    from wmrsim.estimation import (
        epochs_from_streams,
        range_bearing_measurement,
        state_space,
    )
    from wmrsim.models import Unicycle
    from wmrsim.sensors import RangeBearing, simulate_sensors
    from wmrsim.sim import prepare

    model = Unicycle()
    x0 = {"x": 0.0, "y": 0.0, "theta": 0.2}
    dev = RangeBearing(rate_hz, _landmarks(landmarks), sigma_range=0.1, sigma_bearing=0.02,
                       seed=7, name="rb")
    tr, streams = simulate_sensors(model, x0, INPUTS, (0.0, t1), sensors=[dev], rtol=1e-10,
                                   atol=1e-12)
    _, u, p = prepare(model, x0, INPUTS)
    ss = state_space(model, p, u, state_density=STATE_DENSITY, input_sigma=INPUT_SIGMA)
    meas = range_bearing_measurement(dev, model)
    ep = epochs_from_streams(streams, [meas], 0.0, t1, dt_max=1.0 / rate_hz)
    truth = np.column_stack([np.interp(ep.t, tr.t, tr.x[:, i]) for i in range(3)])
    return dict(model=model, ss=ss, meas=meas, epochs=ep, truth=truth, device=dev,
                x0=np.array([0.0, 0.0, 0.2]), P0=np.diag([0.25, 0.25, 0.01]))


def _numpy_inputs(t):
    v = INPUTS["v"]["sine"]
    w = INPUTS["omega"]["sine"]
    return (v["offset"] + v["amplitude"] * np.sin(2 * np.pi * v["frequency"] * t),
            w["offset"] + w["amplitude"] * np.sin(2 * np.pi * w["frequency"] * t))


def _np_wrap(a):
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def numpy_pf(t, y, x0, P0, landmarks, sigma, input_sigma, density, N, seed=0,
             ess_threshold=0.5, h=None):
    """The peer: the same bootstrap filter as :func:`wmrsim.estimation.particle.pf_arrays`,
    vectorised over the particles in NumPy (one RK4 step of the unicycle per interval, the
    inputs as the same sines plus a held perturbation; each block in turn; systematic
    resampling by ``np.searchsorted``). ``h(X) -> (N, B, d)`` (default: range–bearing to
    ``landmarks``). Returns the means (K, 3) and the ESS (K,)."""
    rng = np.random.default_rng(seed)
    lm = np.asarray(landmarks)
    d = sigma.size
    ang = np.zeros(d, bool)
    if h is None:
        ang[1] = True

        def h(X):
            dx = lm[None, :, 0] - X[:, 0:1]
            dy = lm[None, :, 1] - X[:, 1:2]
            return np.stack([np.hypot(dx, dy), np.arctan2(dy, dx) - X[:, 2:3]], axis=2)

    const = -np.sum(np.log(sigma)) - 0.5 * d * math.log(2 * math.pi)
    lam, V = np.linalg.eigh(P0)
    X = x0 + rng.standard_normal((N, 3)) @ (V * np.sqrt(np.clip(lam, 0, None))).T
    lw = np.full(N, -math.log(N))
    means, esss = np.empty((t.size, 3)), np.empty(t.size)

    def rhs(s, X, wv, ww):
        v, om = _numpy_inputs(s)
        return np.column_stack([(v + wv) * np.cos(X[:, 2]), (v + wv) * np.sin(X[:, 2]),
                                np.broadcast_to(om + ww, (X.shape[0],))])

    for k in range(t.size):
        if k:
            dt, s = t[k] - t[k - 1], t[k - 1]
            W = rng.standard_normal((N, 2)) * input_sigma
            k1 = rhs(s, X, W[:, 0], W[:, 1])
            k2 = rhs(s + dt / 2, X + dt / 2 * k1, W[:, 0], W[:, 1])
            k3 = rhs(s + dt / 2, X + dt / 2 * k2, W[:, 0], W[:, 1])
            k4 = rhs(s + dt, X + dt * k3, W[:, 0], W[:, 1])
            X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            X += rng.standard_normal((N, 3)) * np.sqrt(density * dt)
        if np.isfinite(y[k]).all(axis=1).any():
            H = h(X)
            for b in np.flatnonzero(np.isfinite(y[k]).all(axis=1)):
                D = H[:, b] - y[k, b]
                D[:, ang] = _np_wrap(D[:, ang])
                w = np.exp(lw)
                md = w @ D
                C = D - md
                S = (C * w[:, None]).T @ C + np.diag(sigma ** 2)
                _nis = md @ np.linalg.solve(S, md)     # (no gate: computed, as the filter does)
                lwn = lw + const - 0.5 * np.sum((D / sigma) ** 2, axis=1)
                m = lwn.max()
                lw = lwn - (m + np.log(np.sum(np.exp(lwn - m))))
        w = np.exp(lw)
        ess = 1.0 / np.sum(w ** 2)
        ref = X[np.argmax(w)]
        Dx = X - ref
        Dx[:, 2] = _np_wrap(Dx[:, 2])
        md = w @ Dx
        Cx = Dx - md
        _cov = (Cx * w[:, None]).T @ Cx
        means[k], esss[k] = ref + md, ess
        if ess < ess_threshold * N:
            c = np.cumsum(w)
            idx = np.searchsorted(c, (rng.uniform() + np.arange(N)) / N, side="left")
            X = X[np.minimum(idx, N - 1)]
            lw = np.full(N, -math.log(N))
    return means, esss


def _rmse(mean, truth):
    return float(np.sqrt(np.mean(np.sum((mean[:, :2] - truth[:, :2]) ** 2, axis=1))))


def _time_pf(pr, particles, repeats, resampler):
    """First call and best of ``repeats`` runs of the PF over the whole log."""
    import jax

    from wmrsim.estimation.particle import pf_arrays

    ss, m, ep = pr["ss"], pr["meas"], pr["epochs"]
    y = ep.y[m.name]
    updates = int(np.sum(np.isfinite(y).all(axis=2).any(axis=1)))      # epochs updated
    f = jax.jit(lambda t, y, x0, P0, key: pf_arrays(
        ss, (m,), t, (y,), x0, P0, key, particles=particles, resampler=resampler))
    args = (ep.t, y, pr["x0"], pr["P0"], jax.random.PRNGKey(0))
    t0 = time.perf_counter()
    o = jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    if not repeats:
        return {"first_call_s": first}
    wall, cpu, o = _best(lambda: jax.block_until_ready(f(*args)), repeats)
    return {"first_call_s": first, "wall_s": wall, "cpu_s": cpu,
            "updates_per_s": updates / wall, "updates_per_cpu_s": updates / cpu,
            "rmse_position_m": _rmse(np.asarray(o["mean"]), pr["truth"]),
            "mean_ess": float(np.mean(np.asarray(o["ess"]))),
            "resampled": int(np.sum(np.asarray(o["resampled"])))}


def bench_pf_range_bearing(particles=10_000, repeats=3, numpy_repeats=1) -> dict:
    from wmrsim._float64 import float64

    pr = range_bearing_problem()
    ss, m, ep = pr["ss"], pr["meas"], pr["epochs"]
    y = ep.y[m.name]
    K = ep.t.size
    updates = int(np.sum(np.isfinite(y).all(axis=2).any(axis=1)))
    out = {"particles": particles, "landmarks": int(y.shape[1]), "epochs": K,
           "updates": updates, "blocks_used": int(np.isfinite(y).all(axis=2).sum()),
           "log_s": float(ep.t[-1] - ep.t[0])}
    with float64():
        out["wmrsim_jax"] = _time_pf(pr, particles, repeats, "jax")
        try:                              # cuthbertlib's resampler under wmrsim's float64()
            _time_pf(pr, particles, 0, "cuthbertlib")
            out["cuthbertlib_under_float64_context"] = "ran"
        except Exception as e:            # noqa: BLE001 (reported, not hidden)
            out["cuthbertlib_under_float64_context"] = f"fails: {str(e).splitlines()[-1]}"
    # cuthbertlib's resampler with the process-wide jax_enable_x64, as it expects (a child)
    import subprocess

    r = subprocess.run([sys.executable, __file__, "--cuthbertlib-child", str(particles),
                        str(repeats)], capture_output=True, text=True, check=True)
    out["wmrsim_cuthbertlib"] = json.loads(r.stdout)
    dev = pr["device"]
    wall, cpu, (mean, ess) = _best(lambda: numpy_pf(
        ep.t, y, pr["x0"], pr["P0"], dev.landmarks, m.sigma, np.asarray(ss.input_sigma),
        np.asarray(ss.state_density), particles), numpy_repeats)
    out["numpy"] = {"wall_s": wall, "cpu_s": cpu, "updates_per_s": updates / wall,
                    "updates_per_cpu_s": updates / cpu,
                    "rmse_position_m": _rmse(mean, pr["truth"]),
                    "mean_ess": float(np.mean(ess))}
    j = out["wmrsim_jax"]
    out["speedup_wall"] = out["numpy"]["wall_s"] / j["wall_s"]
    out["speedup_cpu"] = out["numpy"]["cpu_s"] / j["cpu_s"]
    out["resampler_cuthbertlib_over_jax_wall"] = out["wmrsim_cuthbertlib"]["wall_s"] / j["wall_s"]
    out["target_speedup"] = 10.0
    out["met"] = bool(out["speedup_wall"] >= 10.0)
    return out


# ---- the lidar ------------------------------------------------------------------------------

#: a 30 m × 20 m room with four boxes and a wall (24 segments)
ROOM = ([[-15, -10], [15, -10], [15, 10], [-15, 10]],
        [[3, 2], [5, 2], [5, 4], [3, 4]], [[-6, -5], [-3, -5], [-3, -3], [-6, -3]],
        [[8, -7], [10, -7], [10, -4], [8, -4]], [[-10, 4], [-8, 4], [-8, 7], [-10, 7]],
        [[0, -9], [0, -6]])


def lidar_problem(t1=10.0, beams=61, rate_hz=10.0, sigma_model=0.3):
    """The unicycle in :data:`ROOM` with a 61-beam, 270° lidar (σ 0.05 m) at 10 Hz; the
    filter's measurement reads it with σ = ``sigma_model`` (inflated, as particle filters on
    lidar do, so that 61 beams do not leave one particle)."""
    from wmrsim.estimation import Measurement, epochs_from_streams, state_space
    from wmrsim.models import Unicycle
    from wmrsim.sensors import simulate_sensors
    from wmrsim.sensors.lidar import Lidar, ray_cast
    from wmrsim.sim import prepare

    model = Unicycle()
    x0 = {"x": -12.0, "y": 0.0, "theta": 0.2}
    dev = Lidar(rate_hz, beams, math.radians(270), 30.0, ROOM, sigma=0.05, seed=4,
                name="lidar")
    inputs = {"v": 1.0, "omega": {"sine": {"amplitude": 0.3, "frequency": 0.05}}}
    tr, streams = simulate_sensors(model, x0, inputs, (0.0, t1), sensors=[dev], rtol=1e-10,
                                   atol=1e-12)
    _, u, p = prepare(model, x0, inputs)
    ss = state_space(model, p, u, state_density=STATE_DENSITY, input_sigma=INPUT_SIGMA)
    mount, angles, segs = np.asarray(dev.mount), dev.angles, dev.segments

    def h(t, x):
        return ray_cast(x[:3], mount, angles, segs, dev.max_range)[None, :]

    meas = Measurement("lidar", h, np.full(beams, sigma_model),
                       tuple(f"r_{i}" for i in range(beams)))
    ep = epochs_from_streams(streams, [meas], 0.0, t1, dt_max=1.0 / rate_hz)
    truth = np.column_stack([np.interp(ep.t, tr.t, tr.x[:, i]) for i in range(3)])
    return dict(ss=ss, meas=meas, epochs=ep, truth=truth, segments=segs.shape[0],
                x0=np.array([-12.0, 0.0, 0.2]), P0=np.diag([0.09, 0.09, 0.003]))


def bench_pf_lidar(particles=10_000, repeats=3) -> dict:
    from wmrsim._float64 import float64

    pr = lidar_problem()
    y = pr["epochs"].y["lidar"]
    out = {"particles": particles, "beams": int(y.shape[2]), "segments": pr["segments"],
           "epochs": int(y.shape[0]), "updates_per_s_target": 40.0,
           "anchor": "CDDT: 2,500 particles × 61 rays at 40 Hz on one core"}
    with float64():
        out.update(_time_pf(pr, particles, repeats, "jax"))
    out["met"] = bool(out["updates_per_s"] >= 40.0)
    return out


# ---- the EKF -------------------------------------------------------------------------------

def ekf_problem(t1=60.0, rate_hz=100.0, gnss_hz=5.0):
    """The unicycle with GNSS (σ 0.5 m) at 5 Hz, filtered at 100 Hz epochs (a predict every
    10 ms, an update every 200 ms)."""
    from wmrsim.estimation import epochs_from_streams, gnss_measurement, state_space
    from wmrsim.models import Unicycle
    from wmrsim.sensors import Gnss, simulate_sensors
    from wmrsim.sim import prepare

    model = Unicycle()
    x0 = {"x": 0.0, "y": 0.0, "theta": 0.2}
    dev = Gnss(gnss_hz, 0.5, seed=11, name="gnss")
    tr, streams = simulate_sensors(model, x0, INPUTS, (0.0, t1), sensors=[dev], rtol=1e-10,
                                   atol=1e-12)
    _, u, p = prepare(model, x0, INPUTS)
    ss = state_space(model, p, u, state_density=STATE_DENSITY, input_sigma=INPUT_SIGMA)
    meas = gnss_measurement(dev, model)
    ep = epochs_from_streams(streams, [meas], 0.0, t1, dt_max=1.0 / rate_hz)
    truth = np.column_stack([np.interp(ep.t, tr.t, tr.x[:, i]) for i in range(3)])
    return dict(ss=ss, meas=meas, epochs=ep, truth=truth, x0=np.array([0.3, -0.2, 0.15]),
                P0=np.diag([0.5, 0.5, 0.05]))


def numpy_rk4_tangent(t, x, dt, w):
    """One RK4 step of the unicycle in NumPy with its exact Jacobians by forward-mode
    tangents through the four stages: ``(x1 (3,), F = ∂x1/∂x (3, 3), G = ∂x1/∂w (3, 2))``
    (the inputs the sines of :data:`INPUTS` plus the held perturbation ``w``)."""
    def f(s, x):
        v, om = _numpy_inputs(s)
        v = v + w[0]
        c, sn = math.cos(x[2]), math.sin(x[2])
        fx = np.array([[0.0, 0.0, -v * sn], [0.0, 0.0, v * c], [0.0, 0.0, 0.0]])
        fw = np.array([[c, 0.0], [sn, 0.0], [0.0, 1.0]])
        return np.array([v * c, v * sn, om + w[1]]), fx, fw

    T0 = np.hstack([np.eye(3), np.zeros((3, 2))])                  # ∂(stage state)/∂(x, w)
    ks, dks, xs, Ts = [], [], x, T0
    for i, (cs, cx) in enumerate(((0.0, 0.0), (0.5, 0.5), (0.5, 0.5), (1.0, 1.0))):
        if i:
            xs = x + cx * dt * ks[-1]
            Ts = T0 + cx * dt * dks[-1]
        k, fx, fw = f(t + cs * dt, xs)
        ks.append(k)
        dks.append(fx @ Ts + np.hstack([np.zeros((3, 3)), fw]))
    x1 = x + dt / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
    T1 = T0 + dt / 6 * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
    return x1, T1[:, :3], T1[:, 3:]


def filterpy_ekf(pr):
    """FilterPy's ExtendedKalmanFilter on the same model and discretisation: ``predict_x``
    is the NumPy RK4 step, ``F`` and ``Q = diag(q) Δt + G diag(σ²) Gᵀ`` from its exact
    tangents (:func:`numpy_rk4_tangent`), updates with NumPy ``h`` and ``H``. Returns the
    means (K, 3)."""
    from filterpy.kalman import ExtendedKalmanFilter

    ss, m, ep = pr["ss"], pr["meas"], pr["epochs"]
    q, s2 = np.asarray(ss.state_density), np.asarray(ss.input_sigma) ** 2
    y = ep.y[m.name][:, 0]
    H = np.eye(3)[:2]

    class Ekf(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = self.x_next

    fp = Ekf(dim_x=3, dim_z=2)
    fp.x, fp.P, fp.R = pr["x0"][:, None].copy(), pr["P0"].copy(), np.diag(m.sigma ** 2)
    means = np.empty((ep.t.size, 3))
    zero = np.zeros(2)
    for k, tk in enumerate(ep.t):
        if k:
            dt = tk - ep.t[k - 1]
            x1, F, G = numpy_rk4_tangent(ep.t[k - 1], fp.x[:, 0], dt, zero)
            fp.x_next, fp.F, fp.Q = x1[:, None], F, np.diag(q) * dt + (G * s2) @ G.T
            fp.predict()
        if np.isfinite(y[k]).all():
            fp.update(y[k][:, None], lambda x: H, lambda x: x[:2])
        means[k] = fp.x[:, 0]
    return means


def bench_ekf_step(repeats=3) -> dict:
    import jax

    from wmrsim._float64 import float64
    from wmrsim.estimation.gaussian import ekf_arrays

    pr = ekf_problem()
    ss, m, ep = pr["ss"], pr["meas"], pr["epochs"]
    K = ep.t.size
    y = ep.y[m.name]
    out = {"epochs": K, "updates": int(np.isfinite(y).all(axis=2).any(axis=1).sum()),
           "setup": "unicycle, RK4 step at 100 Hz epochs, GNSS 5 Hz; FilterPy "
                    "ExtendedKalmanFilter with predict_x = a NumPy RK4 step, F and G its "
                    "exact NumPy tangents, Q per step, NumPy h and H at the fixes"}
    with float64():
        f = jax.jit(lambda t, y, x0, P0: ekf_arrays(ss, (m,), t, (y,), x0, P0)["mean"])
        args = (ep.t, y, pr["x0"], pr["P0"])
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        first = time.perf_counter() - t0
        wall, cpu, mean = _best(lambda: jax.block_until_ready(f(*args)), repeats)
    fwall, fcpu, fmean = _best(lambda: filterpy_ekf(pr), 1)
    out["wmrsim"] = {"first_call_s": first, "wall_s": wall, "cpu_s": cpu,
                     "us_per_step": wall / K * 1e6, "us_per_cpu_step": cpu / K * 1e6}
    out["filterpy"] = {"wall_s": fwall, "cpu_s": fcpu, "us_per_step": fwall / K * 1e6,
                       "us_per_cpu_step": fcpu / K * 1e6}
    out["max_mean_difference"] = float(np.max(np.abs(np.asarray(mean) - fmean)))
    out["speedup_wall"] = fwall / wall
    out["speedup_cpu"] = fcpu / cpu
    out["target_speedup"] = 20.0
    out["met"] = bool(out["speedup_wall"] >= 20.0)
    return out


def bench_ekf_monte_carlo(runs=1000, t1=20.0) -> dict:
    """``runs`` EKF runs of the 20 s GNSS log, each with its own GNSS noise, in one
    ``jax.vmap``, against one run of the same compiled size."""
    import jax
    import jax.numpy as jnp

    from wmrsim._float64 import float64
    from wmrsim.estimation.gaussian import ekf_arrays

    pr = ekf_problem(t1=t1)
    ss, m, ep = pr["ss"], pr["meas"], pr["epochs"]
    K = ep.t.size
    y0 = ep.y[m.name]
    have = np.isfinite(y0).all(axis=2)
    rng = np.random.default_rng(5)
    clean = pr["truth"][:, None, :2]
    Y = np.where(have[None, ..., None], clean[None] + 0.5 * rng.standard_normal(
        (runs,) + y0.shape), np.nan)
    out = {"runs": runs, "epochs": K}
    with float64():
        def one(y):
            o = ekf_arrays(ss, (m,), ep.t, (y,), pr["x0"], pr["P0"])
            e = o["mean"][:, :2] - jnp.asarray(pr["truth"][:, :2])
            return o["loglik"], jnp.mean(jnp.sum(e ** 2, axis=1))

        batch = jax.jit(jax.vmap(one))
        single = jax.jit(one)
        t0 = time.perf_counter()
        jax.block_until_ready(batch(Y))
        out["first_call_s"] = time.perf_counter() - t0
        wall, cpu, (ll, mse) = _best(lambda: jax.block_until_ready(batch(Y)), 2)
        jax.block_until_ready(single(Y[0]))
        w1, c1, _ = _best(lambda: jax.block_until_ready(single(Y[0])), 3)
    out.update({"wall_s": wall, "cpu_s": cpu,
                "steps_per_s_per_run": K / wall, "run_steps_per_s": runs * K / wall,
                "run_steps_per_cpu_s": runs * K / cpu,
                "single_run_steps_per_s": K / w1, "batch_gain": (runs * K / wall) / (K / w1),
                "rmse_position_m": float(np.sqrt(np.mean(np.asarray(mse))))})
    return out


BENCHES = {"pf_range_bearing": bench_pf_range_bearing, "pf_lidar": bench_pf_lidar,
           "ekf_step": bench_ekf_step, "ekf_monte_carlo": bench_ekf_monte_carlo}


def run(only=None) -> dict:
    return {name: BENCHES[name]() for name in (only or BENCHES)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(BENCHES))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cuthbertlib-child", nargs=2, type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.cuthbertlib_child:
        import jax

        jax.config.update("jax_enable_x64", True)
        print(json.dumps(_time_pf(range_bearing_problem(), *a.cuthbertlib_child,
                                  "cuthbertlib")))
        return 0
    r = run(a.only)
    print(json.dumps(r, indent=None if a.json else 2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
