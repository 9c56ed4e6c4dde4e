"""Benchmark: time to the first result — a model structure wmrsim has never compiled.

Each case is run as a user runs it, ``wmrsim run FILE --no-animation -q``, twice in a fresh
cache folder (``WMRSIM_CACHE_DIR``): the first run is **cold** (nothing traced or compiled for
this structure), the second **warm** (the saved compiled executable is loaded and called).
Reported: both wall times, cold/warm, and the CPU seconds of each run's processes. The cases
are four bundled Guide 1 scenarios and two structures no file ships, written here: a tractor
with five trailers and a three-wheeled omnidirectional robot with its own wheel table.

In-process, for the skid-steer robot (Guide 1 problem 4) and the five-trailer chain: the
trace and XLA compile times of the single-robot program that ``simulate`` runs (wmrsim's own
Dormand–Prince loop, :mod:`wmrsim.sim._loop`) beside diffrax's loop (``wmrsim.sim.solve``,
the same method) compiled with the same options and with XLA's defaults — the ratio shows what
the loop and the compiler options each remove. And the compile time of a derivative of a final
state through the skid-steer simulation with respect to the mass and the inertia:
``jax.grad`` through diffrax's reverse-mode loop, ``jax.jacfwd`` through wmrsim's loop, and
``jax.grad`` through wmrsim's loop with ``solve_dopri5(grad=True)`` (reverse mode computed
from forward sensitivities).

Run: ``python bench/cold.py [--json]`` (or ``make bench``). CPU times of tracing and
compiling are single-threaded and steadier than wall times on a busy machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "scenarios" / "guide1"
BUNDLED = ("p1_tricycle", "p2_omni5_line", "p3_circle", "p4_forward")

FIVE_TRAILERS = """\
name = "five_trailers"
model = "trailers"
[params]
L = [0.8, 0.7, 0.9, 0.6, 0.75]
Lh = [0.25, 0.1, 0.3, 0.2, 0.15]
[inputs]
v_0 = 0.6
omega_0 = 0.2
[simulation]
t_end = 20
"""

OMNI3 = """\
name = "omni3_own"
model = "wheeled"
[robot]
name = "omni3"
[[robot.wheels]]
name = "a"
type = "swedish"
alpha = 0
beta = 0
l = 0.21
r = 0.04
gamma = 0
[[robot.wheels]]
name = "b"
type = "swedish"
alpha = "2*pi/3"
beta = 0
l = 0.21
r = 0.04
gamma = 0
[[robot.wheels]]
name = "c"
type = "swedish"
alpha = "4*pi/3"
beta = 0
l = 0.21
r = 0.04
gamma = 0
[inputs]
phi_dot_a = 3.0
phi_dot_b = -1.0
phi_dot_c = { table = [[0, -2.0], [2, 1.0]], interp = "previous" }
[simulation]
t_end = 4
"""


def _wmrsim() -> list[str]:
    exe = Path(sys.executable).with_name("wmrsim")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "wmrsim.cli"]


def cold_warm(path: Path) -> dict:
    """Cold and warm wall time of ``wmrsim run path`` in a fresh cache folder, and the CPU
    seconds of each run's processes (the run and its plot workers: steadier than wall times
    on a busy machine)."""
    import resource

    with tempfile.TemporaryDirectory(prefix="wmrsim-cold-") as tmp:
        env = dict(os.environ, WMRSIM_CACHE_DIR=str(Path(tmp) / "cache"))
        cmd = _wmrsim() + ["run", str(path), "--no-animation", "-q", "--out",
                           str(Path(tmp) / "out")]
        walls, cpus = [], []
        for _ in range(2):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run(cmd, check=True, env=env, capture_output=True)
            walls.append(time.perf_counter() - t)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return {"cold_s": walls[0], "warm_s": walls[1], "cold_over_warm": walls[0] / walls[1],
            "cold_cpu_s": cpus[0], "warm_cpu_s": cpus[1]}


def _compile_split(scn, which: str) -> dict:
    """CPU seconds to trace and to compile the single-robot program of ``scn`` (module doc)."""
    from functools import partial

    import jax
    import jax.numpy as jnp

    from wmrsim.sim import integrate as sim
    from wmrsim.sim.solvers import COMPILER_OPTIONS

    with jax.enable_x64(True):
        x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
        t0, t1 = scn.t_span
        grid = jnp.asarray(sim.output_grid(t0, t1, scn.dt_out or (t1 - t0) / 200))
        jumps, kinks = (jnp.asarray(v) for v in
                        sim.break_times(u, t0, t1, sim.get_solver("dopri5")))
        solve = sim.solve_dopri5 if which == "wmrsim" else partial(sim.solve, solver="dopri5")
        fn = jax.jit(lambda x, u, p: solve(scn.model, x, u, (t0, t1), p, ts=grid, rtol=scn.rtol,
                                           atol=scn.atol, jump_ts=jumps, step_ts=kinks,
                                           max_steps=scn.max_steps))
        a = time.process_time()
        low = fn.trace(jnp.asarray(x), u, p).lower()
        b = time.process_time()
        opts = {} if which == "diffrax, XLA defaults" else COMPILER_OPTIONS
        exe = low.compile(compiler_options=opts) if opts else low.compile()
        c = time.process_time()
        out = exe(jnp.asarray(x), u, p)
        jax.block_until_ready(out)
        t = time.perf_counter()
        for _ in range(10):
            jax.block_until_ready(exe(jnp.asarray(x), u, p))
        run = (time.perf_counter() - t) / 10
    return {"trace_s": b - a, "compile_s": c - b, "total_s": c - a, "run_ms": 1e3 * run,
            "steps": int(out["num_steps"])}


def _grad_compile() -> dict:
    """Compile CPU seconds of d x(T) / d (m, I) through the skid-steer simulation."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    import wmrsim
    from wmrsim.sim import integrate as sim

    scn = wmrsim.load_scenario(GUIDE / "p4_forward.toml")
    out = {}
    with jax.enable_x64(True):
        x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
        t0, t1 = scn.t_span
        ts = jnp.asarray([t1])

        def final_x(mi, solve):
            q = eqx.tree_at(lambda q: (q.m, q.I), p, (mi[0], mi[1]))
            return solve(scn.model, jnp.asarray(x), u, (t0, t1), q, ts=ts, rtol=scn.rtol,
                         atol=scn.atol, max_steps=4096)["x"][-1, 0]

        def diffrax_dopri5(*a, **k):
            return sim.solve(*a, solver="dopri5", **k)

        mi = jnp.asarray([float(p.m), float(p.I)])
        for name, f in (("grad (reverse, diffrax loop)",
                         jax.grad(lambda mi: final_x(mi, diffrax_dopri5))),
                        ("jacfwd (forward, wmrsim loop)",
                         jax.jacfwd(lambda mi: final_x(mi, sim.solve_dopri5))),
                        ("grad (reverse by forward sensitivities, wmrsim loop)",
                         jax.grad(lambda mi: final_x(mi, partial(sim.solve_dopri5,
                                                                 grad=True))))):
            a = time.process_time()
            low = jax.jit(f).trace(mi).lower()
            b = time.process_time()
            exe = low.compile(compiler_options=sim.COMPILER_OPTIONS)
            c = time.process_time()
            val = exe(mi)
            out[name] = {"trace_s": b - a, "compile_s": c - b, "value": [float(v) for v in val]}
    return out


def run() -> dict:
    import wmrsim

    res: dict = {"cases": {}, "compile": {}, "derivatives": None}
    with tempfile.TemporaryDirectory(prefix="wmrsim-own-") as tmp:
        own = {}
        for text in (FIVE_TRAILERS, OMNI3):
            name = text.split('"')[1]
            own[name] = Path(tmp) / f"{name}.toml"
            own[name].write_text(text)
        files = {n: GUIDE / f"{n}.toml" for n in BUNDLED} | own
        for name, path in files.items():
            res["cases"][name] = r = cold_warm(path)
            print(f"{name:16s} cold {r['cold_s']:.2f} s  warm {r['warm_s']:.2f} s  "
                  f"cold/warm {r['cold_over_warm']:.2f}  (CPU {r['cold_cpu_s']:.2f} / "
                  f"{r['warm_cpu_s']:.2f} s)", file=sys.stderr)
        for name, path in (("p4_forward", GUIDE / "p4_forward.toml"),
                           ("five_trailers", own["five_trailers"])):
            scn = wmrsim.load_scenario(path)
            res["compile"][name] = {w: _compile_split(scn, w) for w in
                                    ("wmrsim", "diffrax", "diffrax, XLA defaults")}
            for w, r in res["compile"][name].items():
                print(f"{name:16s} {w:22s} trace {r['trace_s']:.2f} s compile "
                      f"{r['compile_s']:.2f} s run {r['run_ms']:.2f} ms ({r['steps']} steps)",
                      file=sys.stderr)
    res["derivatives"] = _grad_compile()
    for k, v in res["derivatives"].items():
        print(f"{k:30s} trace {v['trace_s']:.2f} s compile {v['compile_s']:.2f} s",
              file=sys.stderr)
    ratios = [c["cold_over_warm"] for c in res["cases"].values()]
    res["summary"] = {"cold_over_warm_max": max(ratios),
                      "cold_s_max_bundled": max(res["cases"][n]["cold_s"] for n in BUNDLED),
                      "targets": {"cold_over_warm": 1.5, "cold_s": 3.0, "grad_compile_s": 5.0}}
    return res


if __name__ == "__main__":
    r = run()
    if "--json" in sys.argv:
        print(json.dumps(r))
    else:
        print(json.dumps(r, indent=2))
