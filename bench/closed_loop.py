"""Closed loop vs open loop on the same model: batch throughput and compile time.

The two-trailer chain reversing at 0.3 m/s for 6 s, ``--robots`` robots with a noisy
turn-rate input (as scenarios/sweeps/p3_reverse_noisy_steering.toml): open loop, and under the
LQR stabiliser of scenarios/control/p3_reverse_stabilised.toml (the same plant, the same
noise as a disturbance). Throughput is robots per wall-second of a warm ``simulate_batch``
(stacked, the sweep's method); compile time is the first ``simulate`` of each structure minus
a warm one, each in a fresh process (the better of two). Usage: ``python bench/closed_loop.py
[--robots N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _cases(robots: int):
    from wmrsim.inputs import Table
    from wmrsim.scenario.sweep import load_sweep

    scn_cl, _spec = load_sweep(ROOT / "scenarios" / "control" / "p3_reverse_stabilised.toml")
    loop, p_cl = scn_cl.model, scn_cl.params
    plant, p_ol = loop.plant, p_cl.plant
    rng = np.random.default_rng(0)
    ts = np.arange(0.0, 6.0, 0.5)
    noise = Table(ts, 0.05 * rng.standard_normal((robots, ts.size)), "previous")
    x0_ol = np.zeros((robots, len(plant.state_names)))
    x0_ol[:, -1] = rng.uniform(-0.02, 0.02, robots)
    x0_cl = np.zeros((robots, len(loop.state_names)))
    x0_cl[:, : x0_ol.shape[1]] = x0_ol
    return {"open_loop": (plant, x0_ol, {"omega_0": noise, "v_0": -0.3}, p_ol),
            "closed_loop": (loop, x0_cl, {"omega_0": noise, "v_0": 0.0}, p_cl)}


def compile_time(name: str) -> float:
    """First minus warm ``simulate`` of case ``name`` in this (fresh) process [s]."""
    import wmrsim

    m, x0, u, p = _cases(1)[name]
    x1 = {k: float(v) for k, v in zip(m.state_names, x0[0])}
    u1 = {"omega_0": 0.0, "v_0": u["v_0"]}
    tic = time.perf_counter()
    wmrsim.simulate(m, x1, u1, (0.0, 6.0), p, rtol=1e-7, atol=1e-9)
    first = time.perf_counter() - tic
    tic = time.perf_counter()
    wmrsim.simulate(m, x1, u1, (0.0, 6.0), p, rtol=1e-7, atol=1e-9)
    return first - (time.perf_counter() - tic)


def run(robots: int = 10_000) -> dict:
    import subprocess

    import wmrsim
    from wmrsim.inputs import Table

    cases = _cases(robots)
    out = {"robots": robots}
    for name, (m, x0, u, p) in cases.items():
        compiles = [float(subprocess.run(
            [sys.executable, __file__, "--compile", name], capture_output=True, text=True,
            check=True).stdout) for _ in range(2)]
        wmrsim.simulate_batch(m, x0[:8], {k: (Table(v.ts, v.values[:8], "previous")
                                               if isinstance(v, Table) else v)
                                          for k, v in u.items()}, (0.0, 6.0), p, rtol=1e-7,
                              atol=1e-9, dt_out=0.1)
        b = wmrsim.simulate_batch(m, x0, u, (0.0, 6.0), p, rtol=1e-7, atol=1e-9, dt_out=0.1)
        tic = time.perf_counter()
        b = wmrsim.simulate_batch(m, x0, u, (0.0, 6.0), p, rtol=1e-7, atol=1e-9, dt_out=0.1)
        wall = time.perf_counter() - tic
        out[name] = {"compile_s": min(compiles), "batch_wall_s": wall,
                     "robots_per_s": robots / wall, "counts": b.counts()}
    out["throughput_ratio"] = (out["closed_loop"]["robots_per_s"]
                               / out["open_loop"]["robots_per_s"])
    out["compile_ratio"] = out["closed_loop"]["compile_s"] / out["open_loop"]["compile_s"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compile", choices=("open_loop", "closed_loop"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.compile:
        print(compile_time(a.compile))
        return 0
    r = run(a.robots)
    print(json.dumps(r, indent=None if a.json else 2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
