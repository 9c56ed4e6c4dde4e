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
step alone (the slope between one lap and ten).

Run: ``python bench/numba_trailers.py [--json]`` (numba and scipy: the ``bench`` extra).
"""
import os
import sys
from pathlib import Path

os.environ.setdefault("EQX_ON_ERROR", "nan")
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peer import best, main, make_dp5  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "guide1" / "p3_circle.toml"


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
    # the cost of a step alone (no call overhead): the slope between one lap and ten
    t_nb3, _, n_nb3, t_w3, _, n_w3 = both(t0 + 10 * (t1 - t0))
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


def summary(r) -> str:
    s, e = r["us_per_step"], r["max_err_over_tol"]
    return (f"2-trailer circle, one trajectory: numba {r['numba_ms']:.3f} ms "
            f"({r['steps']['numba']} steps, {s['numba']:.2f} µs/step, err/tol {e['numba']:.2f}); "
            f"wmrsim simulate {r['wmrsim_simulate_ms']:.3f} ms ({r['steps']['wmrsim']} steps, "
            f"{s['wmrsim']:.2f} µs/step, err/tol {e['wmrsim']:.2f}); per step "
            f"{r['wmrsim_over_numba_per_step']:.1f}× the peer (target ≤ 3×); a step alone "
            f"(one lap vs ten): numba {r['us_per_step_marginal']['numba']:.2f} µs, wmrsim "
            f"{r['us_per_step_marginal']['wmrsim']:.2f} µs, "
            f"{r['wmrsim_over_numba_per_step_marginal']:.1f}×")


if __name__ == "__main__":
    sys.exit(main(run, summary))
