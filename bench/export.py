"""Export speed and file size: a closed-form bicycle run (4 frames, 4 joints, 9 columns) of
N samples to MCAP, rosbag2 (sqlite3 and MCAP storage) and NetCDF.

    PYTHONPATH=src python bench/export.py [N]      # default N = 20000

Prints, per format, the wall time of the export call (the trajectory is in memory), samples
per second, messages and the size on disk. Not part of ``make bench`` (it compares with no
peer); a figure of docs/export.md.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def bicycle(n: int):
    from wmrsim.sim.trajectory import Trajectory

    v, beta, d, b, r = 0.8, 0.25, 1.2, 0.4, 0.2
    w = v * np.tan(beta) / d
    t = np.linspace(0.0, n / 100, n)
    x = np.column_stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t)), w * t])
    u = np.column_stack([np.full(n, v), np.full(n, beta)])
    der = np.column_stack([np.full(n, w), np.full(n, (v - b * w) / r),
                           np.full(n, (v + b * w) / r), np.full(n, v / np.cos(beta) / r)])
    return Trajectory(t, x, u, der, ("x", "y", "theta"), ("m", "m", "rad"), ("v", "beta_s"),
                      ("m/s", "rad"), ("omega", "phi_dot_L", "phi_dot_R", "phi_dot_F"),
                      ("rad/s",) * 4, model="bicycle", params={"d": d, "b": b, "r": r})


def size(p: Path) -> int:
    return p.stat().st_size if p.is_file() else sum(f.stat().st_size for f in p.rglob("*"))


def main(n: int) -> None:
    from wmrsim import export

    tr = bicycle(n)
    d = Path(tempfile.mkdtemp())
    cases = [("mcap", d / "a.mcap", lambda p: export.to_mcap(tr, p)),
             ("rosbag2 sqlite3", d / "b", lambda p: export.to_rosbag2(tr, p)),
             ("rosbag2 mcap", d / "c", lambda p: export.to_rosbag2(tr, p, storage="mcap"))]
    try:
        import h5py  # noqa: F401
        cases.append(("netcdf-4", d / "d.nc", lambda p: export.to_netcdf(tr, p)))
    except ImportError:
        cases.append(("netcdf-3 (no h5py)", d / "d.nc",
                      lambda p: export.to_netcdf(tr, p, format="NETCDF3_64BIT")))
    for name, p, fn in cases:
        t0 = time.perf_counter()
        rep = fn(p)
        dt = time.perf_counter() - t0
        msgs = sum(rep.get("messages", {}).values())
        print(f"{name:20s} {n} samples: {dt:6.2f} s, {n / dt:8,.0f} samples/s"
              + (f", {msgs} messages" if msgs else "") + f", {size(p) / 1e6:.1f} MB")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
