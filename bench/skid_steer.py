"""Benchmark: Guide 1's problem 4, one side driven (0 / 10 N m), 20 s, side by side.

Three integrations of the same equations (docs/physics.md §3–4: skid-steer dynamics, x_ICR = 0,
LuGre in force units with Guide 1's Table IV/V, 9 states), all Dormand–Prince 5(4) with
rtol 1e-6, atol 1e-8:

* wmrsim — ``simulate`` on ``scenarios/guide1/p4_one_wheel_20s.toml``'s model, in-process,
  after one call that compiles; best and median of repeated calls (the whole ``simulate``:
  argument checks, the compiled solve with 501 output samples, the Trajectory), and the
  compiled solve alone (the jitted program, no Python around it);
  and, per trajectory, a batch of 64 one-wheel variants solved together (``jax.vmap``
  of the compiled solve: parameter sweeps and Monte-Carlo runs cost this much each);
* ``scipy.integrate.solve_ivp`` (RK45) with a numpy right-hand side (vectorised over the
  four wheels), dense output off, evaluated at the same 501 times;
* GNU Octave's ``ode45`` (Guide 1's tool) on the same equations written as an .m function,
  timed inside Octave with tic/toc after a warm-up run. If ``octave`` is missing it is
  installed from Debian's packages (``apt-get update && apt-get install -y octave``, as root);
  if that fails the Octave column is skipped with a message.

Also reported: steps, right-hand-side evaluations and the largest difference of the final
states from a tight reference (scipy DOP853 at 1e-12), so the speeds compare runs of the same
accuracy. Run: ``python bench/skid_steer.py`` (or ``make bench``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "guide1" / "p4_one_wheel_20s.toml"
RTOL, ATOL = 1e-6, 1e-8
T1 = 20.0
TAU = (0.0, 10.0)
# Table IV / V (force units)
M, I, R, C, S0, S1, S2, FC, FS, VS = 50.0, 2.0, 0.1, 0.215, 20.0, 5.0, 20.0, 0.28, 0.34, 12.5


def numpy_rhs(t, q):
    """The skid-steer/LuGre right-hand side in numpy (x_ICR = 0, wheels FL, RL, RR, FR)."""
    th, vx, w = q[2], q[3], q[4]
    z = q[5:9]
    y = np.array([C, C, -C, -C])
    v = vx - y * w
    g = FC + (FS - FC) * np.exp(-((v / VS) ** 2))
    zd = v - S0 * np.abs(v) * z / g
    F = S0 * z + S1 * zd + S2 * v
    tl, tr = TAU
    vxd = ((tl + tr) / R - F.sum()) / M
    wd = (C * (tr - tl) / R + (y * F).sum()) / I
    out = np.empty(9)
    out[0], out[1], out[2], out[3], out[4] = np.cos(th) * vx, np.sin(th) * vx, w, vxd, wd
    out[5:] = zd
    return out


OCTAVE_M = r"""
function dq = ss_rhs(t, q)
  M = 50; I = 2; R = 0.1; C = 0.215; S0 = 20; S1 = 5; S2 = 20; FC = 0.28; FS = 0.34; VS = 12.5;
  tl = 0; tr = 10;
  th = q(3); vx = q(4); w = q(5); z = q(6:9);
  y = [C; C; -C; -C];
  v = vx - y * w;
  g = FC + (FS - FC) * exp(-(v / VS).^2);
  zd = v - S0 * abs(v) .* z ./ g;
  F = S0 * z + S1 * zd + S2 * v;
  dq = [cos(th) * vx; sin(th) * vx; w; ((tl + tr) / R - sum(F)) / M; ...
        (C * (tr - tl) / R + sum(y .* F)) / I; zd];
end
"""

OCTAVE_MAIN = r"""
1;
opts = odeset('RelTol', 1e-6, 'AbsTol', 1e-8);
tspan = linspace(0, 20, 501);
q0 = zeros(9, 1);
[t, q] = ode45(@ss_rhs, tspan, q0, opts);   % warm-up (parses the function)
best = inf;
for k = 1:3
  tic; [t, q] = ode45(@ss_rhs, tspan, q0, opts); best = min(best, toc);
end
[tt, qq] = ode45(@ss_rhs, [0 20], q0, opts);
printf('BEST %.9f\n', best);
printf('STEPS %d\n', numel(tt) - 1);
printf('FINAL'); printf(' %.15g', q(end, :)); printf('\n');
"""


def _ensure_octave() -> tuple[str | None, str]:
    exe = shutil.which("octave-cli") or shutil.which("octave")
    if exe:
        return exe, "found"
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        return None, "octave is not installed and apt-get (as root) is not available"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    try:
        subprocess.run(["apt-get", "update"], check=True, capture_output=True, env=env,
                       timeout=600)
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", "octave"],
                       check=True, capture_output=True, env=env, timeout=1500)
    except (subprocess.SubprocessError, OSError) as e:
        err = getattr(e, "stderr", b"") or b""
        return None, f"installing octave failed: {e}; {err.decode(errors='replace')[-300:]}"
    exe = shutil.which("octave-cli") or shutil.which("octave")
    return exe, "installed with apt-get" if exe else "apt-get ran but no octave binary found"


def bench_octave() -> dict:
    exe, how = _ensure_octave()
    if exe is None:
        print(f"[bench] skipping Octave: {how}", flush=True)
        return {"skipped": how}
    with tempfile.TemporaryDirectory(prefix="wmrsim-octave-") as d:
        Path(d, "ss_rhs.m").write_text(OCTAVE_M)
        Path(d, "bench_ss.m").write_text(OCTAVE_MAIN)
        ver = subprocess.run([exe, "--version"], capture_output=True, text=True).stdout
        tic = time.perf_counter()
        out = subprocess.run([exe, "--no-gui", "--norc", "--quiet", "bench_ss.m"], cwd=d,
                             capture_output=True, text=True, timeout=900)
        wall = time.perf_counter() - tic
    if out.returncode != 0:
        return {"skipped": f"octave failed: {out.stderr[-500:]}"}
    vals = {}
    for line in out.stdout.splitlines():
        key, _, rest = line.partition(" ")
        vals[key] = rest
    return {"version": ver.splitlines()[0] if ver else None, "how": how,
            "ms_best": float(vals["BEST"]) * 1e3, "steps": int(vals["STEPS"]),
            "final": [float(v) for v in vals["FINAL"].split()], "process_wall_s": wall}


def bench_scipy(ts) -> dict:
    from scipy.integrate import solve_ivp

    q0 = np.zeros(9)
    times = []
    for _ in range(5):
        tic = time.perf_counter()
        sol = solve_ivp(numpy_rhs, (0.0, T1), q0, method="RK45", t_eval=ts, rtol=RTOL,
                        atol=ATOL)
        times.append(time.perf_counter() - tic)
    ref = solve_ivp(numpy_rhs, (0.0, T1), q0, method="DOP853", rtol=1e-12, atol=1e-12)
    return {"ms_best": min(times) * 1e3, "ms_median": float(np.median(times)) * 1e3,
            "steps": int(len(solve_ivp(numpy_rhs, (0, T1), q0, method="RK45", rtol=RTOL,
                                       atol=ATOL).t) - 1),
            "nfev": int(sol.nfev), "final": sol.y[:, -1].tolist(),
            "reference_final": ref.y[:, -1].tolist()}


def bench_wmrsim(repeats: int = 30) -> dict:
    os.environ.setdefault("MPLBACKEND", "Agg")
    from wmrsim.scenario.load import load_scenario
    from wmrsim.sim import integrate as sim

    scn = load_scenario(SCENARIO)
    kw = dict(solver="dopri5", rtol=RTOL, atol=ATOL, dt_out=scn.dt_out)
    tic = time.perf_counter()
    tr = sim.simulate(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params, **kw)
    first = time.perf_counter() - tic
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        tr = sim.simulate(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params, **kw)
        times.append(time.perf_counter() - tic)
    # the compiled solve alone: the jitted program on device arrays, no Python around it
    # (the pure functions follow the process's JAX setting: this benchmark asks for float64)
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)

    from wmrsim.inputs.signals import parse_signal

    sig = tuple(parse_signal(scn.inputs[n], n) for n in scn.model.input_names)
    grid = jnp.asarray(tr.t)
    core = jax.jit(lambda x0, p: sim.solve(scn.model, x0, sig, (0.0, T1), p, ts=grid,
                                           rtol=RTOL, atol=ATOL)["x"])
    x0 = jnp.zeros(9)
    core(x0, scn.params).block_until_ready()
    ctimes = []
    for _ in range(repeats):
        tic = time.perf_counter()
        core(x0, scn.params).block_until_ready()
        ctimes.append(time.perf_counter() - tic)
    # for reference, what the solver itself costs: diffrax Dopri5 + PID controller on the
    # model's rhs, no output grid, no blow-up event, no break-point clipping (wmrsim's
    # ``solve`` adds those)
    import diffrax as dfx

    u = jnp.asarray(TAU)

    @jax.jit
    def bare(x0, p):
        sol = dfx.diffeqsolve(dfx.ODETerm(lambda t, y, a: scn.model.rhs(t, y, u, a)),
                              dfx.Dopri5(), 0.0, T1, None, x0, args=p,
                              saveat=dfx.SaveAt(t1=True),
                              stepsize_controller=dfx.PIDController(rtol=RTOL, atol=ATOL),
                              max_steps=100_000, throw=False)
        return sol.ys
    bare(x0, scn.params).block_until_ready()
    rtimes = []
    for _ in range(repeats):
        tic = time.perf_counter()
        bare(x0, scn.params).block_until_ready()
        rtimes.append(time.perf_counter() - tic)
    # a batch: jax.vmap of the compiled solve over 64 one-wheel variants (torques
    # τ_L ∈ [−1, 1], τ_R ∈ [8, 12] N m); all robots step together until the slowest is done
    from wmrsim.inputs.signals import Table

    nb = 64
    rng = np.random.default_rng(0)
    tau = np.column_stack([rng.uniform(-1, 1, nb), rng.uniform(8, 12, nb)])
    bsig = tuple(Table(np.zeros(1), tau[:, j:j + 1], "previous") for j in range(2))
    axes = tuple(Table(None, 0, "previous") for _ in range(2))
    batched = jax.jit(jax.vmap(
        lambda s_: sim.solve(scn.model, jnp.zeros(9), s_, (0.0, T1), scn.params, ts=grid,
                             rtol=RTOL, atol=ATOL)["x"], in_axes=(axes,)))
    batched(bsig).block_until_ready()
    btimes = []
    for _ in range(5):
        tic = time.perf_counter()
        batched(bsig).block_until_ready()
        btimes.append(time.perf_counter() - tic)
    return {"ms_best": min(times) * 1e3, "ms_median": float(np.median(times)) * 1e3,
            "core_ms_best": min(ctimes) * 1e3, "first_call_s": first,
            "bare_diffrax_ms_best": min(rtimes) * 1e3,
            "batch64_ms_best": min(btimes) * 1e3,
            "batch64_ms_per_trajectory": min(btimes) * 1e3 / nb,
            "steps": tr.stats["num_steps"], "rhs_evals": tr.stats["num_rhs_evals"],
            "final": tr.x[-1].tolist(), "status": tr.status}


def run() -> dict:
    ts = np.linspace(0.0, T1, 501)
    print("[bench] skid_steer: wmrsim …", flush=True)
    w = bench_wmrsim()
    print("[bench] skid_steer: scipy …", flush=True)
    s = bench_scipy(ts)
    print("[bench] skid_steer: octave …", flush=True)
    o = bench_octave()
    ref = np.array(s.pop("reference_final"))
    scale = np.maximum(np.abs(ref), 1.0)

    def err(final):
        return float(np.max(np.abs(np.asarray(final) - ref) / scale))

    out = {"case": "p4_one_wheel_20s: tau = (0, 10) N m, 20 s, rtol 1e-6, atol 1e-8",
           "command": "python bench/skid_steer.py",
           "wmrsim": {**{k: v for k, v in w.items() if k != "final"},
                      "final_error": err(w["final"])},
           "scipy_rk45": {**{k: v for k, v in s.items() if k != "final"},
                          "final_error": err(s["final"])},
           "octave_ode45": ({**{k: v for k, v in o.items() if k != "final"},
                             "final_error": err(o["final"])} if "final" in o else o),
           "target": "wmrsim >= 50x faster than scipy per trajectory"}
    out["speedup_vs_scipy"] = s["ms_best"] / w["ms_best"]
    out["speedup_core_vs_scipy"] = s["ms_best"] / w["core_ms_best"]
    out["speedup_batch64_per_trajectory_vs_scipy"] = (s["ms_best"]
                                                      / w["batch64_ms_per_trajectory"])
    if "ms_best" in o:
        out["speedup_vs_octave"] = o["ms_best"] / w["ms_best"]
        out["speedup_core_vs_octave"] = o["ms_best"] / w["core_ms_best"]
    return out


def main() -> int:
    r = run()
    print(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
