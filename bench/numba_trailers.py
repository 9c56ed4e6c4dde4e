"""Benchmark peer: one trajectory of the 2-trailer circle, wmrsim's ``simulate`` against a
hand-written, numba-compiled Dormand–Prince of the same kinematic chain.

The scenario is ``scenarios/guide1/p3_circle.toml`` (Guide 1 problem 3, Table III: L = 0.66 m,
Lh = 0.2 m, v0 = 0.5 m/s on R = 2 m for 25 s, rtol 1e-8, atol 1e-10). The peer integrates
``q̇ = S(q) u0`` (docs/physics.md §3: ω_i = −Lh_i/L_i cos β_i ω_{i−1} + sin β_i / L_i v_{i−1},
v_i = Lh_i sin β_i ω_{i−1} + cos β_i v_{i−1}) with scipy RK45's algorithm (the same loop as
``bench/numba_peer.py``: :func:`make_dp5`). Both are compared per step and in units of the
tolerance against a tight solve (scipy DOP853, rtol 1e-13). Target: wmrsim no slower than the
peer per step by more than 3×. The per-step figures are given twice: the whole call over its
steps (what a user's one run costs; for this 77-step run mostly the call's fixed cost), and a
step alone (the slope between one lap and three).

Run: ``python bench/numba_trailers.py [--json]`` (numba and scipy: the ``bench`` extra).
"""
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("EQX_ON_ERROR", "nan")
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "guide1" / "p3_circle.toml"

#: Dormand–Prince 5(4) as scipy's RK45 writes it
A = np.array([[0, 0, 0, 0, 0], [1 / 5, 0, 0, 0, 0], [3 / 40, 9 / 40, 0, 0, 0],
              [44 / 45, -56 / 15, 32 / 9, 0, 0],
              [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
              [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
BW = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])


def make_dp5(rhs, n):
    """``dp5(y0, t1, rtol, atol, prm) -> (y(t1), accepted, rejected)``: scipy RK45's
    algorithm (RMS norm, safety 0.9, factors in [0.2, 10]) compiled with numba for the
    right-hand side ``rhs(q, out, prm)`` of ``n`` states."""

    @njit
    def dp5(y0, t1, rtol, atol, prm):
        y = y0.copy()
        K = np.empty((7, n))
        ynew = np.empty(n)
        tmp = np.empty(n)
        t = 0.0
        rhs(y, K[0], prm)
        h = 1e-3
        nacc = 0
        nrej = 0
        while t < t1:
            rejected = False
            while True:
                if t + h > t1:
                    h = t1 - t
                for s in range(1, 6):
                    for j in range(n):
                        acc = y[j]
                        for k in range(s):
                            acc += h * A[s, k] * K[k, j]
                        tmp[j] = acc
                    rhs(tmp, K[s], prm)
                for j in range(n):
                    acc = y[j]
                    for k in range(6):
                        acc += h * BW[k] * K[k, j]
                    ynew[j] = acc
                rhs(ynew, K[6], prm)
                en = 0.0
                for j in range(n):
                    e = 0.0
                    for k in range(7):
                        e += E[k] * K[k, j]
                    x = h * e / (atol + max(abs(y[j]), abs(ynew[j])) * rtol)
                    en += x * x
                en = np.sqrt(en / n)
                if en < 1.0:
                    fac = 10.0 if en == 0.0 else min(10.0, 0.9 * en ** (-0.2))
                    if rejected:
                        fac = min(1.0, fac)
                    t += h
                    h *= fac
                    y[:] = ynew
                    K[0, :] = K[6, :]
                    nacc += 1
                    break
                h *= max(0.2, 0.9 * en ** (-0.2))
                rejected = True
                nrej += 1
        return y, nacc, nrej

    return dp5


@njit(inline="always")
def rhs_trailers(q, out, prm):
    """q = (x_N, y_N, θ_N, …, θ_0); prm = (ω0, v0, L (N,), Lh (N,))."""
    w, v, L, Lh = prm
    N = L.shape[0]
    out[2 + N] = w
    for i in range(1, N + 1):
        b = q[2 + N - (i - 1)] - q[2 + N - i]          # β_i = θ_{i−1} − θ_i
        s, c = np.sin(b), np.cos(b)
        w, v = -Lh[i - 1] / L[i - 1] * c * w + s / L[i - 1] * v, Lh[i - 1] * s * w + c * v
        out[2 + N - i] = w
    out[0] = v * np.cos(q[2])
    out[1] = v * np.sin(q[2])


def best(fn, k):
    fn()
    b = 1e9
    for _ in range(k):
        t = time.perf_counter()
        r = fn()
        b = min(b, time.perf_counter() - t)
    return b, r


def run() -> dict:
    """The figures (module docstring) as a dict."""
    from scipy.integrate import solve_ivp

    from wmrsim import simulate
    from wmrsim.scenario import load_scenario

    scn = load_scenario(SCENARIO)
    p, model = scn.params, scn.model
    L, Lh = np.asarray(p.L, float), np.asarray(p.Lh, float)
    w0, v0 = (float(scn.inputs[k](0.0)) for k in model.input_names)   # constants here
    x0 = np.array([float(scn.x0.get(k, 0.0)) for k in model.state_names])
    t0, t1 = scn.t_span
    rtol, atol = scn.rtol, scn.atol
    prm = (w0, v0, L, Lh)

    def f(t, q):
        out = np.empty_like(q)
        rhs_trailers.py_func(q, out, prm)
        return out

    ref = solve_ivp(f, (t0, t1), x0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    scale = atol + rtol * np.abs(ref)
    dp5 = make_dp5(rhs_trailers, x0.size)

    def both(t_end):
        t_nb, (y_nb, na, nr) = best(lambda: dp5(x0, t_end - t0, rtol, atol, prm), 50)
        t_w, tr = best(lambda: simulate(model, scn.x0, scn.inputs, (t0, t_end), p, rtol=rtol,
                                        atol=atol, ts=[t0, t_end]), 20)
        return t_nb, y_nb, int(na + nr), t_w, tr, int(tr.stats["num_steps"])

    t_nb, y_nb, n_nb, t_w, tr, n_w = both(t1)
    # the cost of a step alone (no call overhead): the slope between one lap and three
    t_nb3, _, n_nb3, t_w3, _, n_w3 = both(t0 + 3 * (t1 - t0))
    slope_nb = 1e6 * (t_nb3 - t_nb) / (n_nb3 - n_nb)
    slope_w = 1e6 * (t_w3 - t_w) / (n_w3 - n_w)
    return {
        "scenario": "p3_circle", "rtol": rtol, "atol": atol,
        "numba_ms": 1e3 * t_nb, "wmrsim_simulate_ms": 1e3 * t_w,
        "steps": {"numba": n_nb, "wmrsim": n_w},
        "us_per_step": {"numba": 1e6 * t_nb / n_nb, "wmrsim": 1e6 * t_w / n_w},
        "wmrsim_over_numba_per_step": (t_w / n_w) / (t_nb / n_nb),
        "us_per_step_marginal": {"numba": slope_nb, "wmrsim": slope_w},
        "wmrsim_over_numba_per_step_marginal": slope_w / slope_nb,
        "max_err_over_tol": {"numba": float(np.max(np.abs(y_nb - ref) / scale)),
                             "wmrsim": float(np.max(np.abs(tr.x[-1] - ref) / scale))},
        "target_wmrsim_over_numba_per_step": 3.0}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    r = run()
    if "--json" in argv:
        print(json.dumps(r))
        return 0
    s, e = r["us_per_step"], r["max_err_over_tol"]
    print(f"2-trailer circle, one trajectory: numba {r['numba_ms']:.3f} ms "
          f"({r['steps']['numba']} steps, {s['numba']:.2f} µs/step, err/tol {e['numba']:.2f}); "
          f"wmrsim simulate {r['wmrsim_simulate_ms']:.3f} ms ({r['steps']['wmrsim']} steps, "
          f"{s['wmrsim']:.2f} µs/step, err/tol {e['wmrsim']:.2f}); per step "
          f"{r['wmrsim_over_numba_per_step']:.1f}× the peer (target ≤ 3×); a step alone "
          f"(one lap vs three): numba {r['us_per_step_marginal']['numba']:.2f} µs, wmrsim "
          f"{r['us_per_step_marginal']['wmrsim']:.2f} µs, "
          f"{r['wmrsim_over_numba_per_step_marginal']:.1f}×")
    return 0


if __name__ == "__main__":
    sys.exit(main())
