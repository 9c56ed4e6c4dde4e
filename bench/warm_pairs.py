"""Warm ``wmrsim run`` of one scenario from several source trees, interleaved run by run.

On a shared host the wall time of a run swings 2–4× from one minute to the next, so two
versions of the code are compared in pairs: each round runs every tree once (the order
alternating), and the figures are medians and the ratio pair by pair, with the CPU seconds of
each run's processes (the main one and its plot workers), which move much less.

    python bench/warm_pairs.py 10 /path/to/before /path/to/after
    python bench/warm_pairs.py 10 . --scenario scenarios/guide1/p4_forward.toml

Each tree is a checkout (its ``src`` goes first on ``PYTHONPATH``); every tree runs once
before the rounds, so that each has its own warm cache entry (a program's key includes a hash
of the sources). Prints one line per tree and, for two trees, the ratios second/first.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(tree: Path, scenario: str, out: Path) -> tuple[float, float]:
    """One ``wmrsim run SCENARIO --no-animation -q`` from ``tree``: (wall s, CPU s)."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    cmd = [sys.executable, "-m", "wmrsim.cli", "run", scenario, "--no-animation", "-q",
           "--out", str(out)]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, check=True, timeout=600)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rounds", type=int)
    ap.add_argument("trees", nargs="+", type=Path)
    ap.add_argument("--scenario", default="scenarios/guide1/p2_omni5_line.toml")
    args = ap.parse_args()
    trees = [t.resolve() for t in args.trees]
    out = Path(tempfile.mkdtemp(prefix="wmrsim-pairs-"))
    walls: dict[Path, list[float]] = {t: [] for t in trees}
    cpus: dict[Path, list[float]] = {t: [] for t in trees}
    for i, t in enumerate(trees):
        run_once(t, args.scenario, out / str(i))  # warm this tree's cache entry
    for r in range(args.rounds):
        for t in trees if r % 2 == 0 else trees[::-1]:
            w, c = run_once(t, args.scenario, out / str(trees.index(t)))
            walls[t].append(w)
            cpus[t].append(c)
    print(f"{args.scenario}, {args.rounds} rounds, load average {os.getloadavg()[0]:.1f}")
    for t in trees:
        print(f"{t}: wall median {statistics.median(walls[t]):.3f} s, best "
              f"{min(walls[t]):.3f} s; CPU median {statistics.median(cpus[t]):.3f} s; walls "
              + " ".join(f"{w:.2f}" for w in walls[t]))
    if len(trees) == 2:
        ratios = [b / a for a, b in zip(walls[trees[0]], walls[trees[1]])]
        print("wall second/first, pair by pair: " + " ".join(f"{q:.2f}" for q in ratios)
              + f"; median {statistics.median(ratios):.3f}")


if __name__ == "__main__":
    main()
