"""Benchmark of the N-trailer model (issue 3): cost per step vs N, a 25 s circle with N = 100,
compile times, and scipy's ``solve_ivp`` (RK45, numpy right-hand side) on the same problem.

Run alone: ``.venv/bin/python bench/trailers.py`` (prints JSON), or through ``make bench``
(``bench/run.py --only trailers``). The measurements run in a child process with no on-disk
cache (the library's default), so compile times are real compiles and the parent's jax
set-up does not interfere.

Problem: the chain L_i = 0.66 m, Lh_i = 0.2 m (Guide 1's Table III, repeated N times), starting
straight, driven at v0 = 0.5 m/s on a circle of R_0 = 25 m (feasible for N ≤ 1000: the smallest
feasible radius is sqrt(N · 0.3956) m, 19.9 m for N = 1000) for 25 s; dopri5 vs RK45 at
rtol = 1e-6, atol = 1e-9 (RMS error norms both), jackknife event on, 201 output samples.

* ``per_step``: for N = 2, 20, 100, 1000: steps, the compiled solve's wall time (best of 5,
  after compilation; it includes the derived columns at the 201 samples, also timed alone as
  ``derived_201_samples_s``), the integration time per step (solve minus derived, over the
  steps), and the cost of one right-hand-side evaluation alone (a jitted loop of 2000
  evaluations), which should grow linearly with N.
* ``circle_N100_s``: the N = 100 wall time (target ≤ 0.05 s).
* ``compile_s``: first call minus a warm call, for N = 100 and N = 1000 (after one warm-up
  compile of N = 2 that pays the one-off tracing of diffrax itself).
* ``scipy``: ``solve_ivp(method="RK45")`` with a numpy right-hand side (vectorised sin/cos, a
  Python loop over the segments for the recurrence), same tolerances, for N = 2 and 100:
  wall time, steps, the ratio scipy / wmrsim, and the largest difference of the final states.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

NS = (2, 20, 100, 1000)
V0, R0, T = 0.5, 25.0, 25.0
RTOL, ATOL = 1e-6, 1e-9
K_EVALS = 2000


def _numpy_rhs(L, Lh, w0, v0):
    import numpy as np

    n = len(L)
    a_ = -np.asarray(Lh) / np.asarray(L)
    invL = 1.0 / np.asarray(L)
    Lh = np.asarray(Lh)

    def f(t, q):
        th = q[2:][::-1]
        beta = th[:-1] - th[1:]
        s, c = np.sin(beta), np.cos(beta)
        w = np.empty(n + 1)
        v = np.empty(n + 1)
        w[0], v[0] = w0, v0
        for i in range(n):
            w[i + 1] = a_[i] * c[i] * w[i] + s[i] * invL[i] * v[i]
            v[i + 1] = Lh[i] * s[i] * w[i] + c[i] * v[i]
        out = np.empty(n + 3)
        out[0] = v[n] * math.cos(th[n])
        out[1] = v[n] * math.sin(th[n])
        out[2:] = w[::-1]
        return out

    return f


def _measure() -> dict:
    import jax
    import numpy as np

    from wmrsim import simulate
    from wmrsim.models.trailers import TrailerParams, Trailers
    from wmrsim.sim._lowering import lowered

    # the rhs and derived timed alone: in float64, as the engine evaluates them (lowered)
    jax.config.update("jax_enable_x64", True)

    w0 = V0 / R0
    inputs = {"omega_0": w0, "v_0": V0}
    ts = np.linspace(0.0, T, 201)

    def run(n):
        p = TrailerParams(np.full(n, 0.66), np.full(n, 0.2), 0.0)
        return simulate(Trailers(n), {}, inputs, (0.0, T), p, rtol=RTOL, atol=ATOL, ts=ts)

    out: dict = {"problem": {"L": 0.66, "Lh": 0.2, "v0": V0, "R0": R0, "t_end": T,
                             "rtol": RTOL, "atol": ATOL, "solver": "dopri5", "samples": 201}}
    tic = time.perf_counter()
    run(2)
    out["warmup_first_compile_N2_s"] = time.perf_counter() - tic
    per_step, compile_s, finals = {}, {}, {}
    for n in NS:
        tic = time.perf_counter()
        tr = run(n)
        first = time.perf_counter() - tic
        walls = []
        for _ in range(5):
            tr = run(n)
            walls.append(tr.stats["wall_s"])
        best = min(walls)
        steps = tr.stats["num_steps"]
        if n != 2:
            compile_s[str(n)] = first - best
        finals[n] = tr.x[-1]

        # one right-hand side alone: a jitted loop of k evaluations (no solver, no dispatch)
        m = Trailers(n)
        prm = m.default_params()

        @jax.jit
        def loop(x, prm=prm, m=m, k=K_EVALS):
            u = jax.numpy.array([w0, V0])

            def body(i, y):
                return y + 1e-9 * lowered(m.rhs)(0.0, y, u, prm)

            return jax.lax.fori_loop(0, k, body, x)

        x0 = jax.numpy.zeros(n + 3)
        loop(x0).block_until_ready()
        rb = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            loop(x0).block_until_ready()
            rb = min(rb, time.perf_counter() - t0)

        # the derived columns at the 201 samples (post-processing inside the same program)
        der = jax.jit(jax.vmap(lambda x, u, m=m, prm=prm: lowered(m.derived)(0.0, x, u, prm)))
        xs, us = jax.numpy.asarray(tr.x), jax.numpy.asarray(tr.u)
        der(xs, us).block_until_ready()
        db = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            der(xs, us).block_until_ready()
            db = min(db, time.perf_counter() - t0)
        per_step[str(n)] = {"status": tr.status, "steps": steps, "solve_s": best,
                            "derived_201_samples_s": db,
                            "per_step_us": 1e6 * max(best - db, 0.0) / steps,
                            "rhs_eval_us": 1e6 * rb / K_EVALS,
                            "rhs_eval_ns_per_segment": 1e9 * rb / K_EVALS / (n + 1)}
    out["per_step"] = per_step
    out["circle_N100_s"] = per_step["100"]["solve_s"]
    out["circle_N100_target_s"] = 0.05
    out["compile_s"] = {k: v for k, v in compile_s.items() if k in ("100", "1000")}

    from scipy.integrate import solve_ivp

    sc = {}
    for n in (2, 100):
        f = _numpy_rhs(np.full(n, 0.66), np.full(n, 0.2), w0, V0)
        best, sol = math.inf, None
        for _ in range(3):
            t0 = time.perf_counter()
            sol = solve_ivp(f, (0.0, T), np.zeros(n + 3), method="RK45", rtol=RTOL, atol=ATOL,
                            t_eval=ts)
            best = min(best, time.perf_counter() - t0)
        mine = per_step[str(n)]["solve_s"]
        sc[str(n)] = {"scipy_s": best, "scipy_steps": int(sol.t.size and (sol.nfev - 1) // 6),
                      "scipy_nfev": int(sol.nfev), "wmrsim_s": mine,
                      "ratio_scipy_over_wmrsim": best / mine,
                      "max_final_state_difference": float(np.abs(sol.y[:, -1]
                                                                 - finals[n]).max())}
    out["scipy"] = sc
    return out


def bench_trailers() -> dict:
    """Run :func:`_measure` in a child process (the library uses no on-disk cache unless
    asked: compile times are real compiles)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    cmd = [sys.executable, os.path.abspath(__file__), "--child"]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res["command"] = ".venv/bin/python bench/trailers.py   (or: make bench)"
    return res


if __name__ == "__main__":
    if "--child" in sys.argv:
        print(json.dumps(_measure()))
    else:
        print(json.dumps(bench_trailers(), indent=2))
