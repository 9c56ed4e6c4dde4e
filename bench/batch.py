"""Batch benchmark (issue 5): robot-seconds simulated per wall-second.

Run: ``python bench/batch.py`` (or ``make bench`` via bench/run.py ``--only batch``). It sets
``XLA_FLAGS=--xla_force_host_platform_device_count=<cores>`` before importing jax so blocks run
on every host core. Cases:

* ``one_wheel_10k``: the skid-steer/LuGre one-wheel scenario (scenarios/guide1/
  p4_one_wheel_20s.toml), 10,000 robots, 20 s, dopri5 rtol 1e-6 atol 1e-8, with randomised
  torques (τ_L ~ U(−2, 2), τ_R ~ U(5, 15) N m) and masses (m ~ U(40, 60) kg): ``stacked`` vs
  ``vmap`` vs a fixed-step rk4 vs the implicit kvaerno5 stacked, with the flop estimate
  against the cores' peak.
* ``stiff_2k``: the stiff LuGre scenario (σ0 = 1e5 N/m), 2048 robots, kvaerno5: the stacked
  implicit block against vmap of per-robot implicit solves.
* ``throughput``: N = 1, 100, 10,000 for skid-steer and the 2-trailer model, against a scipy
  ``solve_ivp`` RK45 loop (timed on a subset and extrapolated linearly, as said in the output).
* ``first_call``: in a fresh process (nothing compiled, no compilation cache), the first
  ``simulate_batch`` call of ``one_wheel_10k`` against the next two, with the CPU seconds of
  tracing and compiling each program (the stacked block solve, the pilot's power iteration);
  and the first chunk of the sweep ``scenarios/sweeps/p4_one_wheel_uncertain.toml`` against
  the next two chunks of the same size (``python bench/batch.py --first-call``).
No GPU was available when these figures were taken; the code is device-agnostic.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

if "jax" not in sys.modules:
    os.environ.setdefault("XLA_FLAGS",
                          f"--xla_force_host_platform_device_count={os.cpu_count() or 1}")

ROOT = Path(__file__).resolve().parents[1]
ONE_WHEEL = ROOT / "scenarios" / "guide1" / "p4_one_wheel_20s.toml"


def _one_wheel(n: int, seed: int = 0):
    import numpy as np

    from wmrsim.scenario.load import load_scenario
    from wmrsim.sim.batch import stack_params  # noqa: F401

    scn = load_scenario(ONE_WHEEL)
    rng = np.random.default_rng(seed)
    import equinox as eqx

    p = eqx.tree_at(lambda q: q.m, scn.params, rng.uniform(40, 60, n))
    inputs = {"tau_left": rng.uniform(-2, 2, n), "tau_right": rng.uniform(5, 15, n)}
    x0 = np.zeros((n, len(scn.model.state_names)))
    return scn, x0, inputs, p


def _time(fn, repeats=1, warm=True):
    if warm:
        fn()  # compile (and warm the caches)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        r = fn()
        best = min(best, time.perf_counter() - t)
    return best, r


def _skid_numpy(m, tl, tr):
    """Skid-steer/LuGre rhs in numpy (Table IV/V, x_ICR = 0), as bench/skid_steer.py."""
    import numpy as np

    C, R, I, S0, S1, S2, FC, FS, VS = 0.215, 0.1, 2.0, 20.0, 5.0, 20.0, 0.28, 0.34, 12.5
    y = np.array([C, C, -C, -C])

    def f(t, q):
        th, vx, w, z = q[2], q[3], q[4], q[5:9]
        v = vx - y * w
        g = FC + (FS - FC) * np.exp(-((v / VS) ** 2))
        zd = v - S0 * np.abs(v) * z / g
        F = S0 * z + S1 * zd + S2 * v
        out = np.empty(9)
        out[:5] = (np.cos(th) * vx, np.sin(th) * vx, w, ((tl + tr) / R - F.sum()) / m,
                   (C * (tr - tl) / R + (y * F).sum()) / I)
        out[5:] = zd
        return out

    return f


def _trailer_numpy(w0, v0, L=0.66, Lh=0.2):
    import numpy as np

    def f(t, q):
        th = q[2:][::-1]
        beta = th[:-1] - th[1:]
        s, c = np.sin(beta), np.cos(beta)
        w, v = [w0], [v0]
        for i in range(2):
            w.append(-Lh / L * c[i] * w[i] + s[i] / L * v[i])
            v.append(Lh * s[i] * w[i] + c[i] * v[i])
        return np.array([v[2] * np.cos(th[2]), v[2] * np.sin(th[2]), w[2], w[1], w[0]])

    return f


def _cases(n):
    """(label, model, x0s, inputs, params, rtol, atol, scipy rhs of robot i)."""
    import numpy as np

    from wmrsim.models.trailers import Trailers

    scn, x0, inputs, p = _one_wheel(n)
    yield ("skid_steer", scn.model, x0, inputs, p, scn.rtol, scn.atol,
           lambda i: _skid_numpy(float(p.m[i]), inputs["tau_left"][i], inputs["tau_right"][i]))
    rng = np.random.default_rng(1)
    tin = {"omega_0": rng.uniform(-0.3, 0.3, n), "v_0": rng.uniform(0.5, 1.5, n)}
    yield ("trailers_2", Trailers(n=2), np.zeros((n, 5)), tin, None, 1e-6, 1e-9,
           lambda i: _trailer_numpy(tin["omega_0"][i], tin["v_0"][i]))


def throughput(ns=(1, 100, 10_000), t1: float = 20.0, scipy_subset: int = 20) -> dict:
    """Robot-seconds per wall-second, wmrsim (method auto) vs a scipy RK45 loop (timed on
    ``scipy_subset`` robots and extrapolated linearly)."""
    from scipy.integrate import solve_ivp

    from wmrsim.sim.batch import simulate_batch

    out: dict = {}
    for n in ns:
        for label, model, x0, inputs, p, rtol, atol, np_rhs in _cases(n):
            def run(model=model, x0=x0, inputs=inputs, p=p, rtol=rtol, atol=atol):
                return simulate_batch(model, x0, inputs, (0.0, t1), p, rtol=rtol, atol=atol,
                                      ts=[0.0, t1], validate=False)
            # the block shapes are compiled by the smaller runs before: no warm-up at 1M
            wall, b = _time(run, warm=n < 100_000)
            k = min(n, scipy_subset)
            tic = time.perf_counter()
            for i in range(k):
                solve_ivp(np_rhs(i), (0.0, t1), x0[i], method="RK45", rtol=rtol, atol=atol)
            sc = (time.perf_counter() - tic) / k * n
            out[f"{label}_N{n}"] = {
                "wall_s": wall, "method": b.stats["method"],
                "robot_s_per_s": n * t1 / wall, "scipy_loop_s": sc,
                "scipy_robot_s_per_s": n * t1 / sc, "scipy_extrapolated_from": k,
                "speedup_vs_scipy": sc / wall, "failed": int((b.status == "failed").sum()),
                "mean_steps": b.stats["mean_steps"]}
            print(label, n, out[f"{label}_N{n}"], file=sys.stderr, flush=True)
    return out


def rhs_flops(n: int = 2500) -> float:
    """XLA's flop count of one vectorised skid-steer rhs evaluation, per robot (the rhs as the
    engine evaluates it: sin/cos lowered)."""
    import jax
    import jax.numpy as jnp

    from wmrsim.sim._lowering import lowered

    jax.config.update("jax_enable_x64", True)

    from wmrsim.sim.batch import _batch_params

    scn, x0, inputs, p = _one_wheel(n)
    pp, pax, _ = _batch_params(scn.model, p, n)
    u = jnp.stack([jnp.asarray(inputs["tau_left"]), jnp.asarray(inputs["tau_right"])])
    f = jax.vmap(lowered(scn.model.rhs), in_axes=(None, 1, 1, pax), out_axes=1)
    c = jax.jit(lambda y: f(0.0, y, u, pp)).lower(jnp.zeros((9, n))).compile().cost_analysis()
    c = c[0] if isinstance(c, list) else c
    return float(c.get("flops", float("nan"))) / n


def _reference_final(scn, x0, inputs, p, idx, solver="dopri5", rtol=1e-11, atol=1e-13):
    """Final states of robots ``idx`` solved alone at a tight tolerance (the accuracy
    reference); ``p`` carries per-robot masses, as every case here draws them."""
    import equinox as eqx
    import numpy as np

    from wmrsim.sim.batch import simulate_batch

    sub = {k: np.asarray(v)[idx] for k, v in inputs.items()}
    q = eqx.tree_at(lambda r: r.m, p, np.asarray(p.m)[idx])
    b = simulate_batch(scn.model, x0[idx], sub, scn.t_span, q, solver=solver, method="vmap",
                       rtol=rtol, atol=atol, ts=list(scn.t_span), validate=False)
    return b.x_end


def one_wheel_10k(n: int = 10_000, n_check: int = 200) -> dict:
    """The issue's case: stacked (grouped by stiffness, and by index) vs vmap vs fixed-step
    rk4, each with its error against a tight per-robot reference; flops against the peak."""
    import numpy as np

    from wmrsim.sim.batch import simulate_batch

    scn, x0, inputs, p = _one_wheel(n)
    idx = np.linspace(0, n - 1, n_check).astype(int)
    ref = _reference_final(scn, x0, inputs, p, idx)
    scale = scn.atol + scn.rtol * np.abs(ref)
    res: dict = {}
    cases = (("stacked_grouped", dict(method="stacked", sort_blocks=8)),      # default block
             ("stacked_grouped_block1024", dict(method="stacked", block=1024, sort_blocks=8)),
             ("stacked_by_index", dict(method="stacked", sort_blocks=1)),
             ("vmap", dict(method="vmap", block=5000)),
             ("rk4_dt0.01", dict(method="stacked", block=1024, solver="rk4", dt=0.01)),
             ("stacked_kvaerno5", dict(method="stacked", block=1024, solver="kvaerno5")))
    for label, kw in cases:
        def run(kw=kw):
            kw = dict(kw)
            solver = kw.pop("solver", "dopri5")
            return simulate_batch(scn.model, x0, inputs, scn.t_span, p, solver=solver,
                                  rtol=scn.rtol, atol=scn.atol, ts=[0.0, 20.0],
                                  validate=False, **kw)
        wall, b = _time(run)
        err = np.abs(b.x_end[idx] - ref) / scale
        res[label] = {"wall_s": wall, "mean_steps": b.stats["mean_steps"],
                      "max_steps": int(b.num_steps.max()),
                      "robot_steps_per_s": float(b.num_steps.sum() / wall),
                      "pilot_s": b.stats.get("pilot_s", 0.0),
                      "failed": int((b.status == "failed").sum()),
                      "max_error_over_tolerance": float(np.max(err))}
        print(label, res[label], file=sys.stderr, flush=True)
    fl = rhs_flops()
    best = res["stacked_grouped"]
    # dopri5: 6 rhs evaluations per step (FSAL) + ~60 flops per state for the stages/error
    per_step = 6 * fl + 60 * 9
    total = per_step * best["mean_steps"] * n
    ghz = 2.0
    try:
        mhz = [float(ln.split(":")[1]) for ln in open("/proc/cpuinfo") if "MHz" in ln]
        ghz = max(mhz) / 1000 if mhz else ghz
    except OSError:
        pass
    peak = (os.cpu_count() or 1) * ghz * 1e9 * 32     # AVX-512: 2 FMA units x 8 doubles x 2
    res["flops"] = {"rhs_per_robot": fl, "per_robot_step": per_step, "total": total,
                    "peak_flops_per_s": peak, "time_at_peak_s": total / peak,
                    "fraction_of_peak": total / peak / best["wall_s"],
                    "assumed": f"{os.cpu_count()} cores x {ghz:.2f} GHz x 32 flop/cycle"}
    return res


STIFF = ROOT / "scenarios" / "guide1" / "p4_stiff_lugre.toml"


def stiff_2k(n: int = 2048, n_check: int = 32) -> dict:
    """Stiff LuGre (σ0 = 1e5 N/m, scenarios/guide1/p4_stiff_lugre.toml), n robots with
    τ_L, τ_R ~ U(5, 15) N m and m ~ U(40, 60) kg, 5 s, kvaerno5 rtol 1e-6 atol 1e-8: the
    stacked implicit block (Newton systems robot by robot) against vmap of per-robot solves,
    each with its error against a per-robot reference at rtol 1e-10."""
    import equinox as eqx
    import numpy as np

    from wmrsim.scenario.load import load_scenario
    from wmrsim.sim.batch import simulate_batch

    scn = load_scenario(STIFF)
    rng = np.random.default_rng(0)
    p = eqx.tree_at(lambda q: q.m, scn.params, rng.uniform(40, 60, n))
    inputs = {"tau_left": rng.uniform(5, 15, n), "tau_right": rng.uniform(5, 15, n)}
    x0 = np.zeros((n, len(scn.model.state_names)))
    idx = np.linspace(0, n - 1, n_check).astype(int)
    ref = _reference_final(scn, x0, inputs, p, idx, solver="kvaerno5", rtol=1e-10, atol=1e-12)
    scale = scn.atol + scn.rtol * np.abs(ref)
    res: dict = {"n": n, "t_end": scn.t_span[1]}
    for label, kw in (("stacked", dict(method="stacked", block=1024)),
                      ("vmap", dict(method="vmap", block=1024))):
        def run(kw=kw):
            return simulate_batch(scn.model, x0, inputs, scn.t_span, p, solver="kvaerno5",
                                  rtol=scn.rtol, atol=scn.atol, ts=list(scn.t_span),
                                  validate=False, **kw)
        wall, b = _time(run)
        err = np.abs(b.x_end[idx] - ref) / scale
        res[label] = {"wall_s": wall, "mean_steps": b.stats["mean_steps"],
                      "robot_steps_per_s": float(b.num_steps.sum() / wall),
                      "failed": int((b.status == "failed").sum()),
                      "n_rerun": b.stats["n_rerun"],
                      "max_error_over_tolerance": float(np.max(err))}
        print("stiff", label, res[label], file=sys.stderr, flush=True)
    return res


SWEEP = ROOT / "scenarios" / "sweeps" / "p4_one_wheel_uncertain.toml"


def _first_call_child(chunk: int = 2048) -> dict:
    """Run in a fresh process: the first call and the steady calls (module docstring)."""
    import dataclasses

    import jax
    import numpy as np

    from wmrsim._float64 import with_float64
    from wmrsim.scenario.sweep import load_sweep
    from wmrsim.scenario.sweep_run import _resolve_solver, run_chunk
    from wmrsim.sim import stacked as S
    from wmrsim.sim.batch import _batch_inputs, _batch_params, simulate_batch
    from wmrsim.sim.integrate import break_times
    from wmrsim.sim.solvers import get_solver

    res: dict = {"devices": len(jax.devices())}
    scn, x0, inputs, p = _one_wheel(10_000)

    def run():
        return simulate_batch(scn.model, x0, inputs, scn.t_span, p, rtol=scn.rtol,
                              atol=scn.atol, ts=[0.0, 20.0], validate=False)

    walls = []
    for _ in range(3):
        t = time.perf_counter()
        b = run()
        walls.append(time.perf_counter() - t)
    res["batch"] = {"first_s": walls[0], "steady_s": min(walls[1:]),
                    "first_adds_s": walls[0] - min(walls[1:]), "block": b.stats["block"]}
    # trace and compile of each program, CPU seconds, on fresh copies (a new jit of the same
    # functions: nothing reused from the calls above)
    m = scn.model
    u, uax, n = _batch_inputs(m, inputs, None)
    pp, pax, n = _batch_params(m, p, n)
    axes = S.Axes.of(uax, pax)
    jumps, kinks = (S.breaks_before(b, 20.0)
                    for b in break_times(u, 0.0, 20.0, get_solver("dopri5")))
    devs = tuple(jax.devices())
    B = b.stats["block"]
    idx = np.arange(len(devs) * B)
    u_b, p_b = S.index_tree(u, uax, idx), S.index_tree(pp, pax, idx)
    grid = np.array([0.0, 20.0])
    progs = {
        "stacked_block": (S.program.__wrapped__("stacked", m, "dopri5", 100_000, axes,
                                                jumps is not None, kinks is not None, True,
                                                devs),
                          (x0[idx], u_b, p_b, 0.0, 20.0, grid, 0.0, scn.rtol, scn.atol, jumps,
                           kinks)),
        "pilot_power_iteration": (S._pilot_program.__wrapped__(m, axes, devs),
                                  (np.stack([x0[idx], x0[idx]]), np.array([0.0, 0.4]), u_b,
                                   p_b))}
    for label, (fn, args) in progs.items():
        c = time.process_time()
        lo = with_float64(fn.lower)(*args)
        tr = time.process_time() - c
        c = time.process_time()
        exe = with_float64(lo.compile)()
        res[label] = {"trace_cpu_s": tr, "compile_cpu_s": time.process_time() - c,
                      "stablehlo_kB": len(lo.as_text()) // 1000,
                      "fusions": exe.as_text().count("fusion(")}
    scn_s, spec = load_sweep(SWEEP)
    spec = dataclasses.replace(spec, samples=3 * chunk, chunk=chunk, method="stacked")
    solver, _ = _resolve_solver(scn_s)
    chunks = []
    for c in range(3):
        t = time.perf_counter()
        run_chunk(scn_s, spec, c * chunk, (c + 1) * chunk, solver)
        chunks.append(time.perf_counter() - t)
    res["sweep"] = {"file": str(SWEEP.relative_to(ROOT)), "chunk": chunk,
                    "block": spec.block, "chunks_s": chunks,
                    "first_adds_s": chunks[0] - min(chunks[1:])}
    return res


def first_call() -> dict:
    """The first-call figures (module docstring), measured in a fresh process."""
    import subprocess

    r = subprocess.run([sys.executable, __file__, "--first-call-child"], capture_output=True,
                       text=True, timeout=1800, env=dict(os.environ))
    if r.returncode != 0:
        return {"error": r.stderr[-2000:]}
    res = json.loads(r.stdout.strip().splitlines()[-1])
    print("first_call", res, file=sys.stderr, flush=True)
    return res


def main(argv=None) -> int:
    import argparse

    import jax

    ap = argparse.ArgumentParser(description="wmrsim batch benchmark")
    ap.add_argument("--json", action="store_true", help="print only the JSON on stdout")
    ap.add_argument("--million", action="store_true",
                    help="also N = 1,000,000 (skid-steer ≈ 6–10 min on 2 cores)")
    ap.add_argument("--first-call", action="store_true",
                    help="only the first-call figures (a fresh process)")
    ap.add_argument("--first-call-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.first_call_child:
        print(json.dumps(_first_call_child()))
        return 0
    if args.first_call:
        print(json.dumps(first_call(), indent=2))
        return 0
    ns = (1, 100, 10_000) + ((1_000_000,) if args.million else ())
    out = {"devices": [str(d) for d in jax.devices()], "gpu": any(
        d.platform == "gpu" for d in jax.devices()),
        "one_wheel_10k": one_wheel_10k(), "stiff_2k": stiff_2k(),
        "throughput": throughput(ns), "first_call": first_call()}
    if not args.million:
        out["n_1000000"] = "not run (pass --million)"
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
