"""Benchmark peer: a hand-written, numba-compiled Dormand–Prince beside wmrsim, same problem.

What a user who writes the integrator by hand in numba gets: scipy RK45's algorithm (RMS error
norm, safety 0.9, step factors in [0.2, 10], the Dormand–Prince 1980 pair) compiled per robot,
robots spread over all cores with ``prange``. The batch is exactly bench/batch.py's
``one_wheel_10k``: ``default_rng(0)``; m ~ U(40, 60) kg, tau_L ~ U(−2, 2), tau_R ~ U(5, 15) N m;
x_ICR = 0; Guide 1's Table IV/V with the LuGre law ż = v − σ0 |v| z / g(v) (docs/physics.md
§4); 20 s; rtol 1e-6, atol 1e-8. Also one trajectory (the 0 / 10 N m scenario,
``scenarios/guide1/p4_one_wheel_20s.toml``): scipy RK45, this peer and wmrsim's ``simulate``.
Every time is reported beside the largest error against a tight reference (scipy DOP853 at
rtol 1e-12) in units of the tolerance, so the speeds compare runs of the same accuracy.

numba is a benchmark-only dependency (the ``bench`` extra, installed by ``make bench``).
Run: ``python bench/numba_peer.py [N] [--json]``. Ratios within one run are the figures to
report; absolute times drift on a shared machine.
"""
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count()}")
os.environ.setdefault("EQX_ON_ERROR", "nan")
import numpy as np
from numba import njit, prange, set_num_threads  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peer import best, make_dp5  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

M0, I, R, C = 50.0, 2.0, 0.1, 0.215
S0, S1, S2, FC, FS, VS = 20.0, 5.0, 20.0, 0.28, 0.34, 12.5
RTOL, ATOL, T1 = 1e-6, 1e-8, 20.0


@njit(inline="always")
def rhs(q, out, prm):
    tl, tr, mm = prm
    th, vx, w = q[2], q[3], q[4]
    vL = vx - C * w
    vR = vx + C * w
    aL = S0 * abs(vL) / (FC + (FS - FC) * np.exp(-(vL / VS) ** 2))
    aR = S0 * abs(vR) / (FC + (FS - FC) * np.exp(-(vR / VS) ** 2))
    dz1 = vL - aL * q[5]
    dz2 = vL - aL * q[6]
    dz3 = vR - aR * q[7]
    dz4 = vR - aR * q[8]
    F1 = S0 * q[5] + S1 * dz1 + S2 * vL
    F2 = S0 * q[6] + S1 * dz2 + S2 * vL
    F3 = S0 * q[7] + S1 * dz3 + S2 * vR
    F4 = S0 * q[8] + S1 * dz4 + S2 * vR
    out[0] = vx * np.cos(th)
    out[1] = vx * np.sin(th)
    out[2] = w
    out[3] = ((tl + tr) / R - (F1 + F2 + F3 + F4)) / mm
    out[4] = (C * (tr - tl) / R - C * (-F1 - F2 + F3 + F4)) / I
    out[5] = dz1
    out[6] = dz2
    out[7] = dz3
    out[8] = dz4


#: scipy RK45's algorithm compiled for this right-hand side (bench/_peer.py)
dp5_one = make_dp5(rhs, 9)


@njit(parallel=True)
def dp5_batch(Q0, t1, rtol, atol, tl, tr, mm):
    B = Q0.shape[0]
    Qf = np.empty_like(Q0)
    steps = np.empty(B, dtype=np.int64)
    for b in prange(B):
        y, na, nr = dp5_one(Q0[b], t1, rtol, atol, (tl[b], tr[b], mm[b]))
        Qf[b] = y
        steps[b] = na + nr
    return Qf, steps


def np_rhs(tl, tr, mm):
    """The same equations in numpy, for scipy (bench/batch.py's, shared)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from batch import _skid_numpy

    return _skid_numpy(mm, tl, tr)


def run(n: int = 10_000) -> dict:
    """Both batches and the one trajectory (module docstring); a dict of the figures."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(0)
    mm = rng.uniform(40, 60, n)
    tl = rng.uniform(-2, 2, n)
    tr = rng.uniform(5, 15, n)
    Q0 = np.zeros((n, 9))
    set_num_threads(os.cpu_count())
    idx = np.linspace(0, n - 1, 50).astype(int)
    ref = np.array([solve_ivp(np_rhs(tl[i], tr[i], mm[i]), (0, T1), np.zeros(9),
                              method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1] for i in idx])
    scale = ATOL + RTOL * np.abs(ref)
    out: dict = {"robots": n, "threads": os.cpu_count()}

    t_nb, (Qf, steps) = best(lambda: dp5_batch(Q0, T1, RTOL, ATOL, tl, tr, mm), 5)
    out["numba_batch"] = {"wall_s": t_nb, "mean_steps": float(steps.mean()),
                          "robot_steps_per_s": float(steps.sum() / t_nb),
                          "max_err_over_tol": float(np.max(np.abs(Qf[idx] - ref) / scale))}

    import equinox as eqx

    from wmrsim import simulate, simulate_batch
    from wmrsim.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios" / "guide1" / "p4_one_wheel_20s.toml")
    p = eqx.tree_at(lambda q: q.m, scn.params, mm)
    inputs = {"tau_left": tl, "tau_right": tr}

    def run_w():
        return simulate_batch(scn.model, Q0, inputs, (0.0, T1), p, rtol=RTOL, atol=ATOL,
                              ts=[0.0, T1], validate=False)

    t_w, b = best(run_w, 3)
    out["wmrsim_batch"] = {"wall_s": t_w, "method": b.stats["method"],
                           "mean_steps": float(b.stats["mean_steps"]),
                           "robot_steps_per_s": float(np.asarray(b.num_steps).sum() / t_w),
                           "max_err_over_tol": float(np.max(np.abs(np.asarray(b.x_end)[idx]
                                                                   - ref) / scale))}
    out["batch_numba_over_wmrsim"] = t_nb / t_w      # > 1: wmrsim faster

    # one trajectory: the scenario itself (0 / 10 N m, m = 50 kg)
    f = np_rhs(0.0, 10.0, M0)
    ref1 = solve_ivp(f, (0, T1), np.zeros(9), method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    s1 = ATOL + RTOL * np.abs(ref1)
    t_sc, r_sc = best(lambda: solve_ivp(f, (0, T1), np.zeros(9), method="RK45", rtol=RTOL,
                                        atol=ATOL), 3)
    t_n1, r_n1 = best(lambda: dp5_one(np.zeros(9), T1, RTOL, ATOL, (0.0, 10.0, M0)), 20)
    t_s1, r_s1 = best(lambda: simulate(scn.model, {}, {"tau_left": 0.0, "tau_right": 10.0},
                                       (0.0, T1), scn.params, rtol=RTOL, atol=ATOL,
                                       ts=[0.0, T1]), 10)
    n_w = r_s1.stats["num_steps"]
    out["one_trajectory"] = {
        "scipy_rk45_ms": 1e3 * t_sc, "numba_ms": 1e3 * t_n1, "wmrsim_simulate_ms": 1e3 * t_s1,
        "steps": {"scipy": int(r_sc.t.size - 1), "numba": int(r_n1[1] + r_n1[2]),
                  "wmrsim": int(n_w)},
        "max_err_over_tol": {
            "scipy": float(np.max(np.abs(r_sc.y[:, -1] - ref1) / s1)),
            "numba": float(np.max(np.abs(r_n1[0] - ref1) / s1)),
            "wmrsim": float(np.max(np.abs(r_s1.x[-1] - ref1) / s1))},
        "wmrsim_over_scipy_speed": t_sc / t_s1, "numba_over_scipy_speed": t_sc / t_n1,
        "us_per_step": {"numba": 1e6 * t_n1 / max(int(r_n1[1] + r_n1[2]), 1),
                        "wmrsim": 1e6 * t_s1 / max(int(n_w), 1)},
        "targets": {"wmrsim_over_scipy_speed": 100, "wmrsim_simulate_ms": 1.0}}
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    n = next((int(a) for a in argv if a.isdigit()), 10_000)
    r = run(n)
    if "--json" in argv:
        print(json.dumps(r))
        return 0
    nb, w, one = r["numba_batch"], r["wmrsim_batch"], r["one_trajectory"]
    print(f"numba DP5, {n} robots, {r['threads']} threads: {nb['wall_s']:.3f} s, mean steps "
          f"{nb['mean_steps']:.0f}, err/tol {nb['max_err_over_tol']:.1f}")
    print(f"wmrsim simulate_batch ({w['method']}): {w['wall_s']:.3f} s, mean steps "
          f"{w['mean_steps']:.0f}, err/tol {w['max_err_over_tol']:.1f}")
    print(f"batch: numba/wmrsim = {r['batch_numba_over_wmrsim']:.2f} (> 1: wmrsim faster)")
    print(f"one trajectory: scipy {one['scipy_rk45_ms']:.1f} ms, numba {one['numba_ms']:.3f} ms, "
          f"wmrsim {one['wmrsim_simulate_ms']:.3f} ms ({one['wmrsim_over_scipy_speed']:.0f}× "
          f"scipy; {one['us_per_step']['wmrsim']:.2f} µs/step vs numba "
          f"{one['us_per_step']['numba']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
