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
* ``skid_steer_rough``: issue 25's case — a 60 s, 100 Hz skid-steer log with LuGre friction
  made by the independent oracle (tests/fit/_oracle.py, numpy/scipy), pose, vx and ω
  measured (σ 0.01 m, 0.01 m, 0.005 rad, 0.02 m/s, 0.02 rad/s), m, I, friction.sigma2,
  friction.Fc, friction.Fs from 40 % off: ``wmrsim fit`` in a fresh process with an empty
  on-disk cache (compile included; target ≤ 10 s), against ``scipy.optimize.least_squares``
  (``trf``, 2-point finite differences, the same normalised residuals with θ wrapped, single
  shooting over ``solve_ivp`` DOP853 of the oracle's model, the five parameters and the five
  measured initial states free, the same start) under an evaluation and a time cap: wall
  times, final costs, the time ratio. wmrsim's cost of the measurements alone (without its
  shooting-continuity penalties) is the figure comparable to scipy's.
* ``success_rates``: per bundled fit (scenarios/fit/*.toml) and for the three oracle logs
  of tests/fit/test_global.py, how many of 20 random starts within ±50 % of the truth end
  "converged" at the cost of a fit started at the truth (to 1e-6 relative).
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
    from wmrsim.inputs.signals import Table
    from wmrsim.models.skid_steer import SkidSteer
    from wmrsim.scenario.fit_params import FreeParam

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


def skid_steer_rough(scipy_max_s: float = 240.0, scipy_max_nfev: int = 300) -> dict:
    """Issue 25's 60 s skid-steer fit from 40 % off: wmrsim (fresh process, empty cache)
    against scipy least_squares over solve_ivp (module docstring)."""
    import os
    import subprocess
    import tempfile

    import _oracle as orc
    from scipy.optimize import least_squares

    tmp = Path(tempfile.mkdtemp(prefix="wmrsim-bench-fit-"))
    log = orc.issue25_skid_steer_case(tmp, segments="auto")
    names = list(orc.SKID_TRUTH)
    env = dict(os.environ, WMRSIM_CACHE_DIR=str(tmp / "cache"))
    exe = Path(sys.executable).with_name("wmrsim")
    cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "wmrsim.cli"]) + [
        "fit", str(log.scenario), "--out", str(tmp / "out")]
    tic = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - tic
    rep = json.loads((tmp / "out" / "skid_steer_rough_fit" / "fit.json").read_text())
    meas = sum(0.5 * lg["samples"] * len(lg["channels"]) * lg["rms_normalised_residual"] ** 2
               for lg in rep["logs"])
    wm = {"exit_code": proc.returncode, "status": rep["status"], "wall_s": wall,
          "compile_s": rep["timing"]["compile_s"], "iterations": rep["iterations"],
          "cost": rep["cost"], "measurement_cost": meas,
          "residual_variance": rep["residual_variance"],
          "estimates": {k: rep["parameters"][k].get("estimate") for k in names},
          "segments": rep["settings"]["segments"],
          "cache": "fresh process, empty on-disk cache (WMRSIM_CACHE_DIR in a new folder)"}

    # the peer: single shooting of the oracle's model, same residuals, same start
    t, u, y, sig = log.t, np.column_stack([log.inputs["tau_left"], log.inputs["tau_right"]]), \
        log.y, log.sigma
    theta0 = np.array([log.start[k] for k in names])
    z0 = np.concatenate([np.log(theta0), y[0]])        # log-parameters: positivity kept
    deadline = time.perf_counter() + scipy_max_s
    best = {"cost": np.inf, "z": z0, "nfev": 0}

    class _TimeUp(Exception):
        pass

    def residuals(z):
        if time.perf_counter() > deadline:
            raise _TimeUp
        vals = dict(zip(names, np.exp(z[:5])))
        x0 = np.concatenate([z[5:], np.zeros(4)])
        try:
            X = orc.integrate_held(orc.skid_rhs(orc.skid_params(vals)), x0, t, u,
                                   rtol=1e-10, atol=1e-12)
        except RuntimeError:
            return np.full(y.size, 1e6)
        r = X[:, :5] - y
        r[:, 2] = (r[:, 2] + np.pi) % (2 * np.pi) - np.pi
        r = (r / sig).ravel()
        c = 0.5 * float(r @ r)
        best["nfev"] += 1
        if c < best["cost"]:
            best.update(cost=c, z=z.copy())
        return r

    tic = time.perf_counter()
    try:
        ls = least_squares(residuals, z0, method="trf", jac="2-point", x_scale="jac",
                           max_nfev=scipy_max_nfev)
        why = f"{ls.message} (status {ls.status})"
    except _TimeUp:
        why = f"stopped at the time cap of {scipy_max_s:g} s"
    sw = time.perf_counter() - tic
    sp = {"wall_s": sw, "cost": best["cost"], "evaluations": best["nfev"], "stopped": why,
          "estimates": dict(zip(names, np.exp(best["z"][:5]).tolist())),
          "caps": {"max_s": scipy_max_s, "max_nfev": scipy_max_nfev},
          "method": "least_squares trf, 2-point finite differences, solve_ivp DOP853 rtol "
                    "1e-10 atol 1e-12 between held commands, log-parameters"}
    return {"truth": log.truth, "start": log.start, "samples": int(t.size),
            "wmrsim": wm, "scipy": sp, "time_ratio_scipy_over_wmrsim": sw / wall,
            "measurement_cost_ratio_wmrsim_over_scipy": meas / best["cost"],
            "command": "python bench/fit.py rough"}


def _truth_start(scn, names, values):
    """``scn`` with the free parameters ``names`` set to ``values`` (the fit's start)."""
    import dataclasses

    from wmrsim._float64 import float64
    from wmrsim.models.param_names import parse_name
    from wmrsim.scenario.fit_params import FreeParam, get_value, set_values

    free = []
    for n in names:
        path, idx = parse_name(n, "bench")
        free.append(FreeParam(n, path, idx, float(get_value(scn.params, path, idx, n, "b"))))
    with float64():
        p = set_values(scn.params, free, np.asarray(values, float))
    return dataclasses.replace(scn, params=p)


#: the true values of the bundled logs (their CSV headers, scenarios/fit/make_logs.py)
BUNDLED_TRUTH = {
    "skid_steer": {"m": 50.0, "I": 2.0, "friction.sigma2": 20.0, "friction.Fc": 5.0,
                   "x_icr": 0.05},
    "trailers_reverse": {"L[0]": 0.66, "L[1]": 0.5, "Lh[0]": 0.2, "Lh[1]": 0.15},
    "odometry": {"r[0]": 0.0805, "r[1]": 0.0795, "l[0,1]": 0.262},
}


def success_rates(n: int = 20, only=None) -> dict:
    """Per bundled fit and oracle log: of ``n`` starts within ±50 % of the truth (seeded,
    valid for the model), how many end "converged" at the truth-started fit's cost (to 1e-6
    relative)."""
    import tempfile
    import warnings

    import _oracle as orc

    import wmrsim
    from wmrsim.scenario.load import load_scenario

    tmp = Path(tempfile.mkdtemp(prefix="wmrsim-bench-starts-"))
    cases = {}
    for name, truth in BUNDLED_TRUTH.items():
        cases[name] = (load_scenario(ROOT / "scenarios" / "fit" / f"{name}.toml"), truth)
    oracle = {"oracle_diffdrive": orc.diffdrive_log(tmp / "d", T=16.0, hz=10.0, seed=11,
                                                    cmd_seed=3),
              "oracle_bicycle": orc.bicycle_log(tmp / "b", T=15.0, hz=10.0, seed=12,
                                                cmd_seed=4),
              "oracle_skid_steer": orc.skid_log(tmp / "s", T=20.0, hz=20.0, seed=13,
                                                cmd_seed=5)}
    for name, log in oracle.items():
        cases[name] = (load_scenario(log.scenario), log.truth)
    out = {}
    for name, (scn, truth) in cases.items():
        if only and name not in only:
            continue
        names = list(truth)
        valid = orc.skid_valid if "friction.Fs" in truth else None
        tic = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = wmrsim.fit(_truth_start(scn, names, [truth[k] for k in names]),
                             params=names, plots=False)
            rows = []
            for s in orc.random_starts(truth, n, 0.5, seed=100, valid=valid):
                r = wmrsim.fit(_truth_start(scn, names, [s[k] for k in names]), params=names,
                               plots=False)
                rows.append((r.status, r.report["cost"]))
        ok = sum(st == "converged" and c <= ref.report["cost"] * (1 + 1e-6) for st, c in rows)
        out[name] = {"reached": ok, "of": n, "truth_cost": ref.report["cost"],
                     "truth_status": ref.status,
                     "statuses": {st: sum(1 for s_, _ in rows if s_ == st)
                                  for st in {s_ for s_, _ in rows}},
                     "worst_cost_ratio": max(c / ref.report["cost"] for _, c in rows),
                     "wall_s": time.perf_counter() - tic}
        print(name, out[name], file=sys.stderr, flush=True)
    out["command"] = "python bench/fit.py starts"
    return out


def run() -> dict:
    import jax

    with jax.enable_x64(True):
        return {"vs_scipy": vs_scipy(), "skid_steer_60s": skid_steer_60s(),
                "skid_steer_rough": skid_steer_rough(), "success_rates": success_rates()}


if __name__ == "__main__":
    import jax

    arg = sys.argv[1:]
    with jax.enable_x64(True):
        if arg == ["coverage"]:
            r = coverage()
        elif arg == ["rough"]:
            r = skid_steer_rough()
        elif arg[:1] == ["starts"]:
            r = success_rates(only=arg[1:] or None)
        else:
            r = run()
    print(json.dumps(r, indent=2))
