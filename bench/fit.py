"""Fitting benchmark (``python bench/fit.py [--json]``).

* ``vs_scipy``: the bicycle log of ``tests/fit`` (12 s at 10 Hz, pose and wheel speeds, seeded
  noise; d, b, r from 30 % off) fitted by wmrsim (compiled Levenberg–Marquardt, forward-mode
  Jacobian) and by ``scipy.optimize.least_squares`` (``method="lm"``, finite-difference
  Jacobian) over ``scipy.integrate.solve_ivp`` (RK45, numpy right-hand side, integrated
  interval by interval between the logged samples: the inputs are held there), same
  tolerances (rtol 1e-10, atol 1e-12), same residuals. Reported: each one's wall time to its
  final cost, wmrsim's compile time separately, the speed-up (target ≥ 20×).
* ``skid_steer_60s``: a 60 s, 100 Hz skid-steer log (torques in; body speeds vx, omega out)
  with five free parameters (m, I, σ2, Fc, x_ICR) from 30 % off, single shooting: wall time
  compile included (target ≤ 5 s) and the compile time.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fit"))


def vs_scipy() -> dict:
    from _bicycle import CHANNELS, SIGMA, TRUE, clean_log, free, inputs
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    from wmrsim.fit.estimator import Experiment, estimate
    from wmrsim.models.bicycle import Bicycle, BicycleParams

    t, sig, y0 = clean_log()
    rng = np.random.default_rng(7)
    y = y0 + rng.normal(size=y0.shape) * SIGMA
    names = tuple(TRUE)
    start = np.array([TRUE[k] * 1.3 for k in names])

    exp = Experiment(np.zeros(3), sig, t, CHANNELS, y, SIGMA, 1, "bench")
    base = BicycleParams(**dict(zip(names, start)))
    tic = time.perf_counter()
    est = estimate(Bicycle(), base, free(1.3), [exp])
    first = time.perf_counter() - tic
    tic = time.perf_counter()
    est = estimate(Bicycle(), base, free(1.3), [exp])
    warm = time.perf_counter() - tic

    _, v, beta = inputs()

    def residuals(p):
        d, b, r = p
        x = np.zeros(3)
        out = [x.copy()]
        for i in range(t.size - 1):
            vi, bi = v[i], beta[i]

            def f(_t, s, vi=vi, bi=bi):
                return [vi * np.cos(s[2]), vi * np.sin(s[2]), vi * np.tan(bi) / d]

            sol = solve_ivp(f, (t[i], t[i + 1]), x, method="RK45", rtol=1e-10, atol=1e-12)
            x = sol.y[:, -1]
            out.append(x.copy())
        X = np.array(out)
        w = v * np.tan(beta) / d
        pred = np.column_stack([X[:, 0], X[:, 1], X[:, 2], (v - b * w) / r, (v + b * w) / r,
                                v / (r * np.cos(beta))])
        return ((pred - y) / SIGMA).ravel()

    tic = time.perf_counter()
    ls = least_squares(residuals, start, method="lm", xtol=1e-8, ftol=1e-8)
    scipy_wall = time.perf_counter() - tic
    return {"wmrsim_wall_s": warm, "wmrsim_first_call_s": first,
            "wmrsim_compile_s": first - warm, "wmrsim_cost": est.cost,
            "wmrsim_iterations": est.iterations, "scipy_wall_s": scipy_wall,
            "scipy_cost": float(0.5 * np.sum(ls.fun ** 2)), "scipy_nfev": int(ls.nfev),
            "speedup_warm": scipy_wall / warm, "speedup_first_call": scipy_wall / first,
            "max_rel_difference_of_estimates": float(np.max(np.abs(est.theta - ls.x)
                                                            / np.abs(ls.x))),
            "command": "python bench/fit.py"}


def skid_steer_60s() -> dict:
    import equinox as eqx

    from wmrsim import simulate
    from wmrsim.fit.estimator import Experiment, estimate
    from wmrsim.fit.params import FreeParam
    from wmrsim.inputs.signals import Table
    from wmrsim.models.skid_steer import SkidSteer

    m = SkidSteer()
    true = {"m": 50.0, "I": 2.0, "friction.sigma2": 20.0, "friction.Fc": 5.0, "x_icr": 0.05}
    p = eqx.tree_at(lambda q: (q.m, q.I, q.friction.sigma2, q.friction.Fc, q.x_icr,
                               q.friction.Fs, q.friction.vs),
                    m.default_params(), (50.0, 2.0, 20.0, 5.0, 0.05, 7.0, 0.2))
    t = np.round(np.arange(0, 60.0 + 1e-9, 0.01), 6)
    tl = 8 + 4 * np.sin(2 * np.pi * 0.13 * t) + 3 * np.sin(2 * np.pi * 0.41 * t + 1)
    tr = 8 + 4 * np.sin(2 * np.pi * 0.17 * t + 2) + 3 * np.sin(2 * np.pi * 0.37 * t)
    u = (Table(t, tl, "previous"), Table(t, tr, "previous"))
    traj = simulate(m, {}, {"tau_left": u[0], "tau_right": u[1]}, (0.0, 60.0), p, ts=t,
                    rtol=1e-11, atol=1e-13)
    rng = np.random.default_rng(3)
    ch = ("vx", "omega")
    sig = np.array([0.02, 0.02])
    y = np.column_stack([traj[c] for c in ch]) + rng.normal(size=(t.size, 2)) * sig
    free = [FreeParam(k, tuple(k.split(".")), None, v * 1.3) for k, v in true.items()]
    base = eqx.tree_at(lambda q: (q.m, q.I, q.friction.sigma2, q.friction.Fc, q.x_icr), p,
                       tuple(v * 1.3 for v in true.values()))
    exp = Experiment(np.zeros(len(m.state_names)), u, t, ch, y, sig, 1, "skid60")
    tic = time.perf_counter()
    est = estimate(m, base, free, [exp])
    wall = time.perf_counter() - tic
    return {"wall_s_compile_included": wall, "compile_s": est.compile_s,
            "iterations": est.iterations, "status": est.status,
            "max_rel_error": float(np.max(np.abs(est.theta - np.array(list(true.values())))
                                          / np.abs(np.array(list(true.values()))))),
            "samples": int(t.size), "command": "python bench/fit.py"}


def coverage(n: int = 100) -> dict:
    """The coverage test's figures (tests/fit/test_estimator.py, same seeds): how many of the
    n 95 % intervals hold the true value, per parameter, and the recovery error of the
    noise-free fit."""
    from _bicycle import CHANNELS, SIGMA, TRUE, clean_log, free

    from wmrsim.fit.estimator import Experiment, estimate
    from wmrsim.fit.uncertainty import summarise
    from wmrsim.models.bicycle import Bicycle, BicycleParams

    t, sig, y0 = clean_log()
    names = tuple(TRUE)
    true = np.array([TRUE[k] for k in names])
    base = BicycleParams(**{k: v * 1.3 for k, v in TRUE.items()})

    def fit(y):
        exp = Experiment(np.zeros(3), sig, t, CHANNELS, y, SIGMA, 1, "b")
        return estimate(Bicycle(), base, free(1.3), [exp])

    clean = fit(y0)
    rng = np.random.default_rng(20261220)
    hits = np.zeros(3, int)
    tic = time.perf_counter()
    for _ in range(n):
        est = fit(y0 + rng.normal(size=y0.shape) * SIGMA)
        s = summarise(names, est.theta, est.jac, est.residuals, est.meas, [1.0] * 3)
        hits += (s["ci"][:, 0] <= true) & (true <= s["ci"][:, 1])
    return {"noise_free_max_rel_error": float(np.max(np.abs(clean.theta - true) / true)),
            f"covered_of_{n}": dict(zip(names, hits.tolist())),
            f"wall_s_{n}_fits": time.perf_counter() - tic,
            "command": "python bench/fit.py coverage"}


def run() -> dict:
    import jax

    with jax.enable_x64(True):
        return {"vs_scipy": vs_scipy(), "skid_steer_60s": skid_steer_60s()}


if __name__ == "__main__":
    if sys.argv[1:] == ["coverage"]:
        import jax

        with jax.enable_x64(True):
            r = coverage()
    else:
        r = run()
    print(json.dumps(r, indent=2))
