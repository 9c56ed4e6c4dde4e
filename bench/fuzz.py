"""Fuzz the scenario loaders and the runner with mutated versions of the bundled files.

    python bench/fuzz.py --n 5000 --seed 0 [--runs 40] [--keep DIR]

Each mutant is one of the bundled files (``scenarios/**/*.toml``: scenarios, sweeps and robot
files) with one change — a value replaced by another type, a huge, tiny, negative or
non-finite number, a deep table, a long string, a special file (``/dev/zero``, a FIFO, a
folder, a broken CSV); a key deleted; an unknown key added; a number scaled — written next to
its original (so relative robot paths still work) and validated in this process as
``wmrsim validate`` does, with a time limit per file. A bounded sample of the accepted ones is
then run with ``wmrsim run`` (``--no-animation`` unless the change is in ``[output]``;
``wmrsim sweep --samples 64`` for sweeps, ``wmrsim derive`` for robot files) in a subprocess
with a timeout and an address-space limit (``resource.setrlimit``).

The rules checked: a rejected file is an ``InputError`` whose message starts with the file's
name and is at most a couple of thousand characters; validating never takes longer than the
limit; an accepted file runs to exit 0 or 1 with no traceback, within the timeout and memory.
Printed: the counts (mutants, InputError, accepted, ran ok / failed, tracebacks, hangs, ...)
and, for every broken rule, the mutation that broke it (the files are kept with ``--keep``).
Exit status 1 when a rule was broken.

The mutation functions (:func:`locations`, :func:`mutate`, :func:`to_toml`) are also used by
``tests/scenario/test_fuzz.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

#: Longest message an InputError may have (the command line cuts longer ones).
MAX_MESSAGE = 2000


class _Deep:
    """A value nested ``depth`` lists deep, written as raw brackets (no recursion)."""

    def __init__(self, depth: int, table: bool = False):
        self.depth, self.table = depth, table

    def __repr__(self):
        return f"<{'table' if self.table else 'list'} nested {self.depth} deep>"


#: Replacement values: other types, huge, tiny, negative, non-finite, deep, long.
VALUES: list = [
    "abc", "", " ", "nan", "inf", "-inf", "1/0", "2**999", "pi*1e300", "1e-400", "(-1)**0.5",
    "R", "x" * 300, "y" * 200_000, "é/\\\x01", True, False, 0, 1, -1, 2, -7, 3.5, -0.25,
    1e-9, 1e-300, -1e-300, 5e-324, 1e9, 1e12, 1e300, -1e300, float("nan"), float("inf"),
    float("-inf"), 2**31, 2**63 - 1, 2**63, 2**64, -(2**63), 10**30, 10**400, 3e6,
    [], [1], [1, 2], [1, 2, 3], [[0, 1]], [[0, 1], [1, 2]], ["a", "b"], [0.0] * 1000,
    [[i, i] for i in range(5000)], {}, {"a": 1}, {"table": 1}, {"dist": "normal"},
    {"ramp": {"t0": 0}}, {"sine": {"amplitude": 1e300, "frequency": 1e300}},
    {"spin": [0, 1e300]}, {"x": {"y": {"z": {"w": 1}}}},
    _Deep(12), _Deep(30), _Deep(3000), _Deep(3000, table=True),
]
#: Special files a string key (robot, path.file) may point at; made by :func:`specials`.
SPECIAL_NAMES = ("/dev/zero", "/dev/null", "@fifo", "@folder", "@big_cell.csv", "@nul.csv",
                 "@missing.toml", "@deep.toml", "@bad_utf8.toml", "@empty.csv", "@words.csv",
                 "@dangling")
KINDS = ("replace", "replace", "replace", "delete", "add_key", "scale", "special", "truncate")


def specials(folder: Path) -> dict[str, str]:
    """Create the special files of :data:`SPECIAL_NAMES` in ``folder``: name → path."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {"/dev/zero": "/dev/zero", "/dev/null": "/dev/null"}
    fifo = folder / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    out["@fifo"] = str(fifo)
    (folder / "folder.toml").mkdir(exist_ok=True)
    out["@folder"] = str(folder / "folder.toml")
    (folder / "big_cell.csv").write_text("x,y,theta\n" + "1" * 200_000 + ",0,0\n1,0,0\n")
    (folder / "nul.csv").write_text("t,x,y,theta\n0,0,0,0\n1,1\x00,0,0\n")
    (folder / "empty.csv").write_text("")
    (folder / "words.csv").write_text("t,x,y,theta\n0,a,b,c\n1,1,1,1\n")
    (folder / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    (folder / "bad_utf8.toml").write_bytes(b"name = \"\xff\xfe\"\n")
    dangling = folder / "dangling.toml"
    if not dangling.is_symlink():
        dangling.symlink_to(folder / "nowhere.toml")
    for n in ("big_cell.csv", "nul.csv", "empty.csv", "words.csv", "deep.toml",
              "bad_utf8.toml", "dangling"):
        out["@" + n] = str(folder / (n if n != "dangling" else "dangling.toml"))
    out["@missing.toml"] = str(folder / "missing.toml")
    return out


# -- locations and mutations -----------------------------------------------------------------
def locations(data) -> list[tuple]:
    """Every key path in a parsed TOML table (tables, list elements and leaves), in order."""
    out, stack = [], [((), data)]
    while stack:
        path, v = stack.pop()
        if path:
            out.append(path)
        if isinstance(v, dict):
            stack.extend((path + (k,), w) for k, w in reversed(list(v.items())))
        elif isinstance(v, list) and len(v) <= 50:
            stack.extend((path + (i,), w) for i, w in reversed(list(enumerate(v))))
    return out


def _copy(v):
    if isinstance(v, dict):
        return {k: _copy(w) for k, w in v.items()}
    if isinstance(v, list):
        return [_copy(w) for w in v]
    return v


def _get(data, path):
    for k in path:
        data = data[k]
    return data


def mutate(data: dict, path: tuple, kind: str, value=None, special: dict | None = None):
    """A copy of ``data`` with one change at ``path``: ``kind`` is ``replace`` (by ``value``),
    ``delete``, ``add_key`` (an unknown key beside or inside), ``scale`` (a number times
    ``value``, default −1e6), ``special`` (a special file's path from ``special``, keyed by
    ``value``), or ``truncate`` (a list or string cut to half). Returns ``(data, text)`` where
    ``text`` describes the change."""
    d = _copy(data)
    parent, key = _get(d, path[:-1]), path[-1]
    where = ".".join(str(k) for k in path)
    old = parent[key]
    if kind == "replace":
        parent[key] = _copy(value)
        return d, f"{where} = {_short(value)}"
    if kind == "delete":
        if isinstance(parent, list):
            del parent[key]
        else:
            del parent[key]
        return d, f"delete {where}"
    if kind == "add_key":
        target = old if isinstance(old, dict) else parent
        if isinstance(target, list):
            target.append({"unknown_key": 1})
        else:
            target["unknwn_key" if value is None else str(value)[:40]] = 1
        return d, f"add unknown key at {where}"
    if kind == "scale":
        f = -1e6 if value is None or not isinstance(value, (int, float)) else value
        if isinstance(old, bool) or not isinstance(old, (int, float)):
            parent[key] = f"({old})*{f!r}" if isinstance(old, str) else f
        else:
            parent[key] = old * f
            if isinstance(old, int) and isinstance(f, int):
                parent[key] = int(old * f)
        return d, f"{where} scaled by {f!r}"
    if kind == "special":
        name = value if isinstance(value, str) and value in (special or {}) else "/dev/zero"
        parent[key] = (special or {}).get(name, "/dev/zero")
        return d, f"{where} = special file {name}"
    if kind == "truncate":
        if isinstance(old, (list, str)):
            parent[key] = old[: len(old) // 2]
        else:
            parent[key] = [old]
        return d, f"{where} truncated"
    raise ValueError(kind)


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:50] + f"… ({len(r)} chars)"


def _key(k) -> str:
    return json.dumps(str(k))


def _value(v) -> str:
    if isinstance(v, _Deep):
        if v.table:
            return "{a = " * v.depth + "1" + "}" * v.depth
        return "[" * v.depth + "]" * v.depth
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**4000 else "1" + "0" * 4000
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(w) for w in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(w)}" for k, w in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML text of a table: one ``key = value`` line per top-level key, inline below."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in data.items())


def bundled() -> list[Path]:
    """The bundled TOML files (scenarios, sweeps, robots), sorted."""
    return sorted(SCENARIOS.rglob("*.toml"))


# -- validating ------------------------------------------------------------------------------
class _Timeout(BaseException):
    pass


def _alarm(signum, frame):
    raise _Timeout


def validate(f: Path) -> tuple[str, str]:
    """Validate one file as ``wmrsim validate`` does: ``("accepted" | "input_error" |
    "no_file_name" | "long_message" | "traceback", detail)``."""
    from wmrsim.cli import validate_file
    from wmrsim.errors import InputError

    try:
        validate_file(f)
    except InputError as e:
        msg = str(e)
        if not msg.startswith(str(f)):
            return "no_file_name", msg[:300]
        if len(msg) > MAX_MESSAGE:
            return "long_message", f"{len(msg)} characters: {msg[:200]}"
        return "input_error", msg[:300]
    except _Timeout:
        raise
    except BaseException as e:  # noqa: BLE001 - everything else is what we look for
        import traceback

        tb = traceback.extract_tb(e.__traceback__)
        last = tb[-1] if tb else None
        at = f" at {Path(last.filename).name}:{last.lineno}" if last else ""
        return "traceback", f"{type(e).__name__}{at}: {str(e)[:200]}"
    return "accepted", ""


#: Runs ``wmrsim.cli`` in a child process under an address-space limit (set there, with
#: ``resource.setrlimit``, rather than by forking this multithreaded process).
_CHILD = ("import resource, runpy, sys; n = int(sys.argv[1]); "
          "resource.setrlimit(resource.RLIMIT_AS, (n, n)); sys.argv = ['wmrsim'] + sys.argv[2:]; "
          "runpy.run_module('wmrsim.cli', run_name='__main__')")


def run_one(f: Path, out: Path, timeout: float, mem: int, animation: bool = True
            ) -> tuple[str, str]:
    """Run an accepted file in a subprocess (``animation=False``: ``--no-animation``):
    ``("ok" | "failed" | "exit_N" | "traceback" | "hang", detail)``."""
    from wmrsim.scenario.files import is_robot_file, is_sweep_file

    exe = [sys.executable, "-c", _CHILD, str(mem)]
    if is_robot_file(f):  # a robot file is not run: its model is derived
        cmd = exe + ["derive", str(f)]
    elif is_sweep_file(f):
        cmd = exe + ["sweep", str(f), "--samples", "64", "--out", str(out), "-q"]
    else:
        cmd = exe + ["run", str(f), "--out", str(out), "-q"] + (
            [] if animation else ["--no-animation"])
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), WMRSIM_CACHE_DIR="off",
               XLA_FLAGS="--xla_force_host_platform_device_count=1")
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return "hang", f"no exit within {timeout:g} s"
    err = p.stderr
    if "Traceback" in err:
        return "traceback", err.strip().splitlines()[-1][:300]
    if p.returncode == 0:
        return "ok", ""
    if p.returncode == 1:
        return "failed", err.strip()[-200:]
    return f"exit_{p.returncode}", err.strip()[-300:]


# -- the driver ------------------------------------------------------------------------------
def make_mutants(n: int, seed: int, work: Path) -> list[tuple[Path, str]]:
    """Write ``n`` mutants into a copy of ``scenarios/`` under ``work``: (file, change)."""
    rng = random.Random(seed)
    tree = work / "scenarios"
    shutil.copytree(SCENARIOS, tree)
    special = specials(work / "special")
    bases = [(p, tomllib.loads(p.read_text(encoding="utf-8"))) for p in bundled()]
    out = []
    for i in range(n):
        src, data = rng.choice(bases)
        locs = locations(data)
        path = rng.choice(locs)
        kind = rng.choice(KINDS)
        value = None
        if kind == "replace":
            value = rng.choice(VALUES)
        elif kind == "scale":
            value = rng.choice((-1, -1e6, 1e6, 1e-6, 1e12, 0, 1e300, 10**20))
        elif kind == "special":
            value = rng.choice(SPECIAL_NAMES)
            strings = [p for p in locs if isinstance(_get(data, p), str)]
            path = rng.choice(strings) if strings and rng.random() < 0.7 else path
        elif kind == "add_key":
            value = rng.choice(("unknwn_key", "inptus", "x" * 300, "t_ned"))
        mdata, change = mutate(data, path, kind, value, special)
        rel = src.relative_to(SCENARIOS)
        f = tree / rel.parent / f"m{i:05d}_{rel.stem}.toml"
        f.write_text(to_toml(mdata), encoding="utf-8")
        out.append((f, f"{rel}: {change}"))
    return out


def main(argv=None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5000, help="mutants (default 5000)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--runs", type=int, default=40,
                    help="accepted mutants run with wmrsim (default 40)")
    ap.add_argument("--time-limit", type=float, default=20.0,
                    help="seconds to validate one file (default 20)")
    ap.add_argument("--run-timeout", type=float, default=180.0,
                    help="seconds for one wmrsim run (default 180)")
    ap.add_argument("--mem-gib", type=float, default=6.0,
                    help="address-space limit of one wmrsim run [GiB] (default 6)")
    ap.add_argument("--keep", default=None, help="keep the mutants in this folder")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    os.environ.setdefault("EQX_ON_ERROR", "nan")
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="wmrsim-fuzz-"))
    if args.keep and work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    mutants = make_mutants(args.n, args.seed, work)
    counts: Counter = Counter(mutants=len(mutants))
    problems: list[str] = []
    accepted = []
    signal.signal(signal.SIGALRM, _alarm)
    for k, (f, change) in enumerate(mutants):
        signal.setitimer(signal.ITIMER_REAL, args.time_limit)
        try:
            res, detail = validate(f)
        except _Timeout:
            res, detail = "hang", f"validation took more than {args.time_limit:g} s"
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        counts[res] += 1
        if res == "accepted":
            accepted.append((f, change))
        elif res != "input_error":
            problems.append(f"validate {res}: {change} ({f.name}): {detail}")
        if (k + 1) % 500 == 0:
            print(f"  validated {k + 1}/{len(mutants)} in {time.perf_counter() - tic:.0f} s",
                  file=sys.stderr)
    rng = random.Random(args.seed + 1)
    to_run = rng.sample(accepted, min(args.runs, len(accepted)))
    out = work / "out"
    for j, (f, change) in enumerate(to_run):
        # the animation (seconds of rendering) only where the change is in [output]
        res, detail = run_one(f, out, args.run_timeout, int(args.mem_gib * 2**30),
                              animation=": output" in change)
        counts[f"run_{res}"] += 1
        if res not in ("ok", "failed"):
            problems.append(f"run {res}: {change} ({f.name}): {detail}")
        print(f"  ran {j + 1}/{len(to_run)}: {res}", file=sys.stderr)
    wall = time.perf_counter() - tic
    c = counts
    print(f"mutants {c['mutants']}: InputError {c['input_error']}, accepted {c['accepted']}, "
          f"InputError without the file name {c['no_file_name']}, long messages "
          f"{c['long_message']}, tracebacks {c['traceback']}, hangs {c['hang']}")
    print(f"ran {len(to_run)} accepted: ok {c['run_ok']}, failed (exit 1) {c['run_failed']}, "
          f"tracebacks {c['run_traceback']}, hangs {c['run_hang']}, other exits "
          f"{sum(v for k, v in c.items() if k.startswith('run_exit_'))}")
    print(f"in {wall:.0f} s (python bench/fuzz.py --n {args.n} --seed {args.seed} "
          f"--runs {args.runs})")
    for p in problems:
        print("  " + p)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
