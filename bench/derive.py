"""Benchmark of ``wmrsim derive``: any wheel table within 3 s.

Run alone: ``.venv/bin/python bench/derive.py`` (prints JSON), or through ``make bench``
(``bench/run.py --only derive``).

Cases (robot files written to a temporary folder, except the bundled one):

* ``mecanum_decimal``: 4 Mecanum wheels at (±0.25, ±0.2) m written as decimals
  (alpha = 0.6747409422235527, ...), rollers at ±π/4;
* ``omni4_decimal``: 4 omni wheels at alpha = 0.3, 1.87, 3.44, 5.01 rad, l = 0.2 m;
* ``mixed8_decimal``: 8 wheels at random decimal positions (numpy seed 11): one fixed, one
  steered, six Swedish with roller angles 0, ±π/4 or a decimal;
* ``omni5_exact``: the bundled ``scenarios/robots/omni5.toml`` (exact: ``2*pi/5``, symbols).

For each: ``derive_s`` — the in-process :func:`wmrsim.kinematics.derive.derive_report`, wall
and CPU seconds (best of 3, after one warm-up that pays SymPy's first-use caches), the
arithmetic used; ``cli_s`` / ``cli_cpu_s`` — ``wmrsim derive FILE`` as a fresh process,
wall-clock and CPU (one run, Python start-up and imports included). Target: ``cli_s`` < 3 s
(``target_s``); on a machine shared with other jobs the wall-clock exceeds the CPU time, which
is the load-independent figure.
"""

from __future__ import annotations

import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 3.0


def _toml(name: str, wheels: list[dict]) -> str:
    out = [f'name = "{name}"']
    for w in wheels:
        out.append("[[wheels]]")
        out += [f"{k} = {json.dumps(v)}" for k, v in w.items()]
    return "\n".join(out) + "\n"


def _mecanum() -> str:
    wheels = []
    for n, x, y, g in (("FL", 0.25, 0.2, "-pi/4"), ("FR", 0.25, -0.2, "pi/4"),
                       ("RL", -0.25, 0.2, "pi/4"), ("RR", -0.25, -0.2, "-pi/4")):
        a = math.atan2(y, x)
        wheels.append({"name": n, "type": "swedish", "alpha": a, "beta": math.pi / 2 - a,
                       "l": math.hypot(x, y), "r": 0.05, "gamma": g})
    return _toml("mecanum_decimal", wheels)


def _omni4() -> str:
    return _toml("omni4_decimal", [{"name": str(i + 1), "type": "swedish", "alpha": a,
                                    "beta": 0, "l": 0.2, "r": 0.04}
                                   for i, a in enumerate((0.3, 1.87, 3.44, 5.01))])


def decimal_wheel(rng, i: int, n: int, kind: str) -> dict:
    """Wheel ``i`` of ``n`` at a decimal position near the circle's ``i``-th point (radius
    0.15–0.6 m), random heading and radius, Swedish roller angle 0, ±π/4 or a decimal; the
    keys of a robot file's ``[[wheels]]`` table. Also used by
    ``tests/kinematics/test_derive_any.py``."""
    ang = 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
    rad = rng.uniform(0.15, 0.6)
    w = {"name": f"w{i}", "type": kind, "x": round(rad * math.cos(ang), 4),
         "y": round(rad * math.sin(ang), 4), "heading": round(rng.uniform(-3, 3), 4),
         "r": round(rng.uniform(0.03, 0.1), 3)}
    if kind == "swedish":
        w["gamma"] = float(rng.choice([0.0, math.pi / 4, -math.pi / 4,
                                       round(rng.uniform(-1.2, 1.2), 3)]))
    return w


def _mixed8() -> str:
    import numpy as np

    rng = np.random.default_rng(11)
    kinds = ["fixed", "steered"] + ["swedish"] * 6
    return _toml("mixed8_decimal", [decimal_wheel(rng, i, 8, k) for i, k in enumerate(kinds)])


def _wmrsim() -> list[str]:
    exe = Path(sys.executable).with_name("wmrsim")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "wmrsim.cli"]


def run() -> dict:
    from wmrsim.kinematics.derive import EXACT_BUDGET_S, derive_report
    from wmrsim.kinematics.robot import load_robot

    tmp = Path(tempfile.mkdtemp(prefix="wmrsim-bench-derive-"))
    files = {}
    for name, text in (("mecanum_decimal", _mecanum()), ("omni4_decimal", _omni4()),
                       ("mixed8_decimal", _mixed8())):
        files[name] = tmp / f"{name}.toml"
        files[name].write_text(text)
    files["omni5_exact"] = ROOT / "scenarios" / "robots" / "omni5.toml"
    out: dict = {"target_s": TARGET_S, "cases": {}}
    for name, f in files.items():
        robot = load_robot(f)
        rep = derive_report(robot, budget_s=EXACT_BUDGET_S)  # warm-up, as the CLI
        walls, cpus = [], []
        for _ in range(3):
            t, c = time.perf_counter(), time.process_time()
            rep = derive_report(robot, budget_s=EXACT_BUDGET_S)
            walls.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(_wmrsim() + ["derive", str(f)], check=True, capture_output=True)
        cli = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cli_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        out["cases"][name] = {"wheels": len(robot.wheels), "arithmetic": rep["arithmetic"],
                              "derive_s": min(walls), "derive_cpu_s": min(cpus),
                              "cli_s": cli, "cli_cpu_s": cli_cpu,
                              "under_target": cli < TARGET_S,
                              "command": f"wmrsim derive {f.name}"}
    out["all_under_target"] = all(c["under_target"] for c in out["cases"].values())
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
