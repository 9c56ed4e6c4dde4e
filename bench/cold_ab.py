"""Benchmark: the time to a first result of two source trees, interleaved (before / after).

For comparing a change on a busy host, whose speed drifts by ±30 % from minute to minute: each
measurement runs in a fresh process, alternating between the two trees (``PYTHONPATH``).

* ``program``: CPU seconds to trace, lower and compile the single-robot program that
  ``simulate`` runs (``wmrsim.sim.integrate._RUN``, with the scenario's own arguments), the
  compile the least of three in the process (each a new trace of the same program), and its
  fused kernel count — for the cases of ``bench/cold.py`` and a tracking controller;
* ``cold``: ``bench/cold.py``'s cold and warm ``wmrsim run`` of its six cases.

Run: ``python bench/cold_ab.py BEFORE_SRC AFTER_SRC [program|cold] [ROUNDS]``, e.g. with the
code before a change unpacked by ``git archive REV src | tar -x -C /tmp/before``:
``python bench/cold_ab.py /tmp/before/src src program 2``. Prints one line per measurement.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRAM_CASES = ("guide1/p1_tricycle", "guide1/p2_omni5_line", "guide1/p4_forward",
                 "five_trailers", "omni3_own", "control/unicycle_csv_kanayama")

_CHILD = r"""
import json, sys, time
import jax, numpy as np
from wmrsim.scenario import load_scenario
from wmrsim.sim import integrate as sim
from wmrsim.sim.solvers import COMPILER_OPTIONS
scn = load_scenario(sys.argv[1])
with jax.enable_x64(True):
    s = sim.check_settings("dopri5", scn.t_span, scn.rtol, scn.atol, None, scn.dt_out,
                           scn.max_steps)
    x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
    grid = sim.output_grid(s.t0, s.t1, s.dt_out)
    jumps, kinks = sim.break_times(u, s.t0, s.t1, sim.get_solver("dopri5"))
    args = (np.asarray(x, float), u, p, s.t0, s.t1, grid, 0.0, s.rtol, s.atol, jumps, kinks)
    static = dict(model=scn.model, solver="dopri5", max_steps=s.max_steps, has_jumps=True,
                  has_kinks=True)
    a = time.process_time()
    low = sim._RUN.trace(*args, **static).lower()
    b = time.process_time()
    exe = low.compile()
    comp = [time.process_time() - b]
    for _ in range(2):
        fn = jax.jit(lambda *a: sim._run(*a, **static), compiler_options=COMPILER_OPTIONS)
        c = time.process_time()
        fn.trace(*args).lower().compile()
        comp.append(time.process_time() - c)
print(json.dumps({"trace_lower_s": b - a, "compile_s": min(comp),
                  "kernels": exe.as_text().count(" fusion(")}))
"""


def _paths(tmp: Path) -> dict[str, Path]:
    sys.path.insert(0, str(ROOT / "bench"))
    import cold

    out = {}
    for c in PROGRAM_CASES:
        if "/" in c:
            out[c] = ROOT / "scenarios" / f"{c}.toml"
        else:
            out[c] = tmp / f"{c}.toml"
            out[c].write_text(cold.FIVE_TRAILERS if c == "five_trailers" else cold.OMNI3)
    return out


def program(trees: dict[str, str], rounds: int) -> None:
    """The ``program`` figures (module docstring), one line per tree, case and round."""
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for case, path in _paths(Path(tmp)).items():
                for name, src in trees.items():
                    env = dict(os.environ, PYTHONPATH=src, EQX_ON_ERROR="nan")
                    res = subprocess.run([sys.executable, "-c", _CHILD, str(path)], env=env,
                                         capture_output=True, text=True, check=True)
                    d = json.loads(res.stdout.strip().splitlines()[-1])
                    print(f"{r} {case:32s} {name:7s} trace+lower {d['trace_lower_s']:.3f} s  "
                          f"compile {d['compile_s']:.3f} s  kernels {d['kernels']}  "
                          f"load {os.getloadavg()[0]:.1f}", flush=True)


def cold_runs(trees: dict[str, str], rounds: int) -> None:
    """``bench/cold.py``'s cold/warm runs, the trees alternating case by case."""
    sys.path.insert(0, str(ROOT / "bench"))
    import cold

    with tempfile.TemporaryDirectory() as tmp:
        files = {n: cold.GUIDE / f"{n}.toml" for n in cold.BUNDLED}
        for text in (cold.FIVE_TRAILERS, cold.OMNI3):
            name = text.split('"')[1]
            files[name] = Path(tmp) / f"{name}.toml"
            files[name].write_text(text)
        saved = os.environ.get("PYTHONPATH")
        for r in range(rounds):
            for case, path in files.items():
                for name in (list(trees) if r % 2 == 0 else list(trees)[::-1]):
                    os.environ["PYTHONPATH"] = trees[name]
                    x = cold.cold_warm(path)
                    print(f"{r} {case:15s} {name:7s} cold {x['cold_s']:.2f} s  warm "
                          f"{x['warm_s']:.2f} s  cold/warm {x['cold_over_warm']:.2f}  CPU "
                          f"{x['cold_cpu_s']:.2f} / {x['warm_cpu_s']:.2f} s  load "
                          f"{os.getloadavg()[0]:.1f}", flush=True)
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved


if __name__ == "__main__":
    before, after = sys.argv[1], sys.argv[2]
    what = sys.argv[3] if len(sys.argv) > 3 else "program"
    n = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    t = time.perf_counter()
    trees = {"before": str(Path(before).resolve()), "after": str(Path(after).resolve())}
    (program if what == "program" else cold_runs)(trees, n)
    print(f"{time.perf_counter() - t:.0f} s", file=sys.stderr)
