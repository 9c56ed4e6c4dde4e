"""wmrsim benchmarks: ``make bench`` runs them all and writes a JSON results file.

Each benchmark prints what it measured and the command that reproduces it. Absolute times
drift ±20 % on a shared machine; ratios measured in one run are the reliable figures.

* ``omni_warm_run``: ``wmrsim run scenarios/guide1/p2_omni5_line.toml --no-animation``, the
  second of two runs (warm caches), wall-clock and the CPU seconds of its processes, with the
  split into import, simulate, plots (from ``meta.json``) and the rest. Target ≤ 1.5 s.
* ``skid_steer``: Guide 1 problem 4, one side driven, 20 s — wmrsim per trajectory vs scipy
  ``solve_ivp`` RK45 (numpy rhs) vs GNU Octave ``ode45`` (installed with apt-get if missing,
  skipped if that fails); target ≥ 50× faster than scipy (bench/skid_steer.py).
* ``derive``: ``wmrsim derive`` of decimal Mecanum, decimal 4-omni, a random decimal 8-wheel
  mixed layout and the bundled exact omni5 robot; target < 3 s each (bench/derive.py).
* ``cold``: time to the first result for model structures never compiled — cold vs warm
  ``wmrsim run`` (target cold/warm ≤ 1.5, cold ≤ 3 s), the trace/compile split of the
  single-robot program against diffrax's loop, and the compile time of ``jax.grad`` /
  ``jax.jacfwd`` through a skid-steer simulation (target ≤ 5 s) (bench/cold.py).
* ``numba_peer``: the 10,000-robot one-wheel batch and one trajectory against a hand-written
  numba Dormand–Prince (benchmark-only extra ``bench``) and scipy RK45; targets: batch ≥ 1.5×
  the peer, one trajectory ≥ 100× scipy and ≤ 1 ms (bench/numba_peer.py).
* ``numba_trailers``: one trajectory of the 2-trailer circle (Guide 1 problem 3) against a
  numba Dormand–Prince of the same chain; target ≤ 3× the peer's time per step
  (bench/numba_trailers.py).
* ``step_floor``: the 20 s one-wheel run's cost per step for the whole ``simulate`` call, the
  compiled solve alone and a loop of the seven stages only — the floor of a JAX
  Dormand–Prince on XLA's CPU backend for that model (bench/step_floor.py).
* ``fit``: a fit against ``scipy.optimize.least_squares`` (finite differences over
  ``solve_ivp``) on the same log, target ≥ 20× faster, compile time apart; a 60 s, 100 Hz,
  5-parameter skid-steer fit of vx and ω, target ≤ 5 s compile included; the 60 s / 100 Hz
  pose-and-speed skid-steer fit from 40 % off with automatic segments against scipy
  (target ≤ 10 s compile included, the same or a lower cost); success rates over 20 random
  starts within ±50 % per bundled and oracle fit (bench/fit.py).
* ``fit_solver``: the own Levenberg–Marquardt loop against optimistix's on the bundled fits,
  same residuals, same start (bench/fit_solver.py).
* ``omni_gif_100``: a 100-frame 640×480 GIF of the omni robot, in-process after one warm-up.
  Target ≤ 2 s.
* ``estimation``: the particle filter (10,000 particles, 20 landmarks, a whole log) against a
  vectorised NumPy PF (target ≥ 10×), the PF with a 61-beam lidar (target ≥ 40 Hz), the EKF
  step against FilterPy's (target ≥ 20×) and 1,000 Monte-Carlo EKF runs in one vmap
  (bench/estimation.py).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OMNI = ROOT / "scenarios" / "guide1" / "p2_omni5_line.toml"


def _wmrsim() -> list[str]:
    exe = Path(sys.executable).with_name("wmrsim")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "wmrsim.cli"]


def bench_omni_warm_run(repeats: int = 3) -> dict:
    out = Path(tempfile.mkdtemp(prefix="wmrsim-bench-"))
    cmd = _wmrsim() + ["run", str(OMNI), "--no-animation", "-q", "--out", str(out)]
    subprocess.run(cmd, check=True)  # cold (fills the caches)
    import resource

    walls, cpus = [], []
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(cmd, check=True)
        walls.append(time.perf_counter() - t)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    meta = json.loads((out / "p2_omni5_line" / "meta.json").read_text())
    # what the run's own process imports (diffrax is not: the saved program is called)
    imp = subprocess.run([sys.executable, "-c", "import time; t=time.perf_counter(); "
                          "import wmrsim.cli, wmrsim.scenario.run, wmrsim.sim.integrate; "
                          "print(time.perf_counter()-t)"],
                         capture_output=True, text=True, check=True)
    return {
        "command": " ".join(["wmrsim", "run", str(OMNI.relative_to(ROOT)), "--no-animation"]),
        "wall_s_best": min(walls),
        "wall_s_all": walls,
        "cpu_s_all": cpus,
        "split": {
            "python_and_imports_s": float(imp.stdout.strip()),
            "simulate_s": meta["timings"]["simulate_s"],
            # plots run in a worker pool in parallel: time spent submitting, then waiting
            "plots_s": meta["timings"]["plots_s"],
            "plots_wait_s": meta["timings"].get("plots_wait_s", 0.0),
        },
        "target_s": 1.5,
    }


def bench_omni_gif(frames: int = 100) -> dict:
    os.environ.setdefault("MPLBACKEND", "Agg")
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import drawing
    from wmrsim.sim.integrate import simulate
    from wmrsim.viz import animate

    scn = load_scenario(OMNI)
    tr = simulate(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params, rtol=scn.rtol,
                  atol=scn.atol, dt_out=scn.dt_out)
    robot_drawing = drawing(scn)
    out = Path(tempfile.mkdtemp(prefix="wmrsim-bench-")) / "omni.gif"
    fps = frames / (tr.t[-1] - tr.t[0])
    animate(tr, robot_drawing, out, fps=fps, max_frames=frames)  # warm-up (fonts, caches)
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        anim = animate(tr, robot_drawing, out, fps=fps, max_frames=frames)
        best = min(best, time.perf_counter() - t)
    return {"frames": getattr(anim, "frames", frames), "size": [640, 480], "wall_s_best": best,
            "bytes": out.stat().st_size, "target_s": 2.0}


def bench_trailers() -> dict:
    """N-trailer model: cost per step vs N, N = 100 circle, compile times, vs scipy
    (bench/trailers.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from trailers import bench_trailers as run

    return run()


def bench_skid_steer() -> dict:
    """Skid-steer/LuGre one-wheel case over 20 s: wmrsim vs scipy RK45 vs Octave ode45
    (bench/skid_steer.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from skid_steer import run

    return run()


def bench_batch() -> dict:
    """Batches (issue 5): robot-seconds per wall-second, stacked vs vmap vs a scipy loop
    (bench/batch.py; run in a subprocess so it can use every host core as a jax device)."""
    r = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / "batch.py"),
                        "--json"], capture_output=True, text=True, check=True)
    return json.loads(r.stdout)


def bench_derive() -> dict:
    """``wmrsim derive`` of decimal and exact wheel tables, in-process and as a fresh process
    (bench/derive.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from derive import run

    return run()


def bench_cold() -> dict:
    """Time to the first result: cold vs warm ``wmrsim run`` of model structures never
    compiled, trace/compile split, derivative compile times (bench/cold.py; a subprocess, so
    that the in-process figures start from nothing compiled)."""
    r = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / "cold.py"),
                        "--json"], capture_output=True, text=True, check=True)
    sys.stderr.write(r.stderr)
    return json.loads(r.stdout)


def bench_numba_peer() -> dict:
    """The 10,000-robot one-wheel batch and one trajectory against a hand-written numba
    Dormand–Prince and scipy RK45, with errors against a tight reference (bench/numba_peer.py;
    a subprocess: it uses every host core as a jax device)."""
    r = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / "numba_peer.py"),
                        "--json"], capture_output=True, text=True, check=True)
    return json.loads(r.stdout)


def bench_numba_trailers() -> dict:
    """One trajectory of the 2-trailer circle against a numba Dormand–Prince of the same
    chain, per step (bench/numba_trailers.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from numba_trailers import run

    return run()


def bench_step_floor() -> dict:
    """One trajectory's step three ways: the whole ``simulate`` call, the compiled solve
    alone, and a loop of the seven stages only (bench/step_floor.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from step_floor import run

    return run()


def bench_closed_loop() -> dict:
    """Closed vs open loop on the reversing two-trailer chain: 10,000-robot batch throughput
    and compile time (bench/closed_loop.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from closed_loop import run

    return run()


def bench_fit() -> dict:
    """Parameter fitting: wmrsim against scipy least_squares over solve_ivp on one log, and
    a 60 s / 100 Hz / 5-parameter skid-steer fit (bench/fit.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from fit import run

    return run()


def bench_fit_solver() -> dict:
    """The fit's own Levenberg–Marquardt against optimistix's (bench/fit_solver.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from fit_solver import run

    return {"fits": run()}


def bench_viewer(repeat: int = 3) -> dict:
    """The viewer page of a bundled run, self-contained and sharing one copy of plotly:
    bytes, and in headless chromium the time to the first paint (the preview's paths) and to
    ready, cold and warm (bench/viewer_open.py); only the sizes where chromium is missing."""
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(_wmrsim() + ["run", str(ROOT / "scenarios" / "examples" /
                                               "unicycle_slalom.toml"), "--out", tmp,
                                    "--html", "--no-animation", "-q"], check=True)
        page = Path(tmp) / "unicycle_slalom" / "viewer.html"
        import re

        from wmrsim.viz.html import shared_plotly, write_page

        block = re.search(r"<script type='application/json' id='wmrsim-data'>(.*?)</script>",
                          page.read_text(), re.S).group(1)
        name = shared_plotly(tmp)
        shared = write_page(Path(tmp) / "unicycle_slalom" / "viewer_shared.html",
                            json.loads(block), "../" + name)
        out = {"page_bytes": page.stat().st_size, "shared_page_bytes": shared.stat().st_size,
               "shared_plotly_bytes": (Path(tmp) / name).stat().st_size}
        if not (Path("/usr/bin/chromium").exists() and Path("/usr/bin/chromedriver").exists()):
            out["browser"] = "not measured: no /usr/bin/chromium and chromedriver"
            return out
        from viewer_open import measure

        got = measure([str(page), str(shared)], repeat)
        out["browser"] = {"plotly.js only": got["plotly.js only"],
                          "self-contained page": got[str(page)],
                          "page sharing plotly": got[str(shared)]}
    return out


def bench_estimation() -> dict:
    """State estimation: the PF against a NumPy PF, the PF with a lidar, the EKF against
    FilterPy, 1,000 batched EKF runs (bench/estimation.py; a subprocess: it compares the
    resamplers under different float64 settings)."""
    r = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / "estimation.py"),
                        "--json"], capture_output=True, text=True, check=True)
    sys.stderr.write(r.stderr)
    return json.loads(r.stdout)


BENCHES = {"cold": bench_cold, "numba_peer": bench_numba_peer,
           "numba_trailers": bench_numba_trailers, "step_floor": bench_step_floor,
           "omni_warm_run": bench_omni_warm_run, "omni_gif_100": bench_omni_gif,
           "trailers": bench_trailers, "skid_steer": bench_skid_steer, "batch": bench_batch,
           "derive": bench_derive, "closed_loop": bench_closed_loop, "fit": bench_fit,
           "fit_solver": bench_fit_solver, "viewer": bench_viewer,
           "estimation": bench_estimation}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "bench" / "results.json"))
    ap.add_argument("--only", nargs="*", choices=sorted(BENCHES))
    args = ap.parse_args(argv)
    results = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                           "platform": platform.platform()}, "results": {}}
    for name in args.only or BENCHES:
        print(f"[bench] {name} …", flush=True)
        r = BENCHES[name]()
        results["results"][name] = r
        print(json.dumps(r, indent=2), flush=True)
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print(f"[bench] results written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
