"""wmrsim.sim.cache.remember / prefetch: a process notes the saved executables a source ran; the
next one loads them in a background thread beside its imports and the simulation takes the
loaded program — the same numbers, no second load, and a stale or damaged note is harmless."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
SCRIPT = textwrap.dedent("""
    import json, sys, threading
    import wmrsim
    from wmrsim.sim import cache

    wmrsim.enable_cache(sys.argv[1])
    reads = []
    read = cache._read_executable

    def counting(path, n_in, n_out):
        reads.append(threading.current_thread().name)
        return read(path, n_in, n_out)

    cache._read_executable = counting
    ahead = cache.prefetch(["scenario-a"]) if sys.argv[2] == "prefetch" else None

    from wmrsim import simulate
    from wmrsim.models import Unicycle

    tr = simulate(Unicycle(), {"theta": 0.1}, {"v": 1.0, "omega": 0.5}, (0.0, 1.0), dt_out=0.25)
    cache.remember("scenario-a")
    print(json.dumps({"x": tr.x.tolist(), "ahead": ahead, "reads": reads,
                      "left": sorted(cache._AHEAD)}))
""")


def _run(cache: Path, home: Path, mode: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("JAX_COMPILATION_CACHE") and k != "WMRSIM_CACHE_DIR"}
    env.update(EQX_ON_ERROR="nan", HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"),
               PYTHONPATH=str(SRC))   # this checkout's sources, whatever the cwd
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(cache), mode], cwd=home, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_next_process_loads_the_noted_executable_ahead_and_uses_it(tmp_path):
    cache, home = tmp_path / "cache", tmp_path / "home"
    home.mkdir()
    first = _run(cache, home, "plain")              # compiles, saves, notes
    notes = list((cache / "notes").glob("*.txt"))
    assert len(notes) == 1
    saved = [p.name for p in (cache / "executables").glob("*.bin")]
    name, n_in, n_out = notes[0].read_text().split()
    assert [name] == saved and int(n_in) > 0 and int(n_out) > 0
    second = _run(cache, home, "prefetch")
    assert second["ahead"] == 1
    assert second["reads"] == ["wmrsim-prefetch"]   # loaded once, in the background thread
    assert second["left"] == []                     # and taken by the simulation
    assert second["x"] == first["x"]
    mtime = notes[0].stat().st_mtime_ns
    _run(cache, home, "prefetch")
    assert notes[0].stat().st_mtime_ns == mtime     # an unchanged note is not rewritten
    # a stale note (a file that is gone, garbage lines): ignored or loaded for nothing, and the
    # program is loaded as usual
    gone = f"gone-0123-{name.rsplit('-', 1)[1]}"
    notes[0].write_text(f"{gone} 3 2\n../evil.bin 1 1\nnot a line\n{name} x 2\n")
    third = _run(cache, home, "prefetch")
    assert third["ahead"] == 1 and third["x"] == first["x"]
    assert third["reads"] == ["wmrsim-prefetch", "MainThread"]
    assert third["left"] == [gone]                 # loaded (as nothing) for no program
    assert notes[0].read_text() == f"{name} {n_in} {n_out}\n"   # and noted right again


def test_without_the_caches_nothing_is_noted_or_loaded(tmp_path, monkeypatch):
    from wmrsim.sim import cache

    monkeypatch.setattr(cache, "_FOLDER", None)
    monkeypatch.setattr(cache, "_RAN", [("x-0-0.bin", 1, 1)])
    assert cache.prefetch(["anything"]) == 0
    cache.remember("anything")
    assert cache._RAN == [] and list(tmp_path.iterdir()) == []


def _noted(tmp_path, monkeypatch, read):
    """A cache folder whose note for "src" names one executable of this machine; the file
    reads go to ``read(path, n_in, n_out)``. Returns the executable's path."""
    from wmrsim.sim import cache

    monkeypatch.setattr(cache, "_FOLDER", tmp_path)
    monkeypatch.setattr(cache, "_AHEAD", {})
    monkeypatch.setattr(cache, "_read_executable", read)
    name = f"m-dopri5-0123-{cache.host_key()}.bin"
    (tmp_path / "notes").mkdir()
    cache._note(tmp_path, "src").write_text(f"{name} 3 2\n")
    return tmp_path / "executables" / name


def test_a_program_asked_for_while_it_is_loaded_ahead_waits_for_that_load(tmp_path,
                                                                          monkeypatch):
    """The simulation takes the future of a load still under way (here: 0.3 s) and gets its
    result — once loaded, in the background thread, and without waiting for the time-out."""
    import threading
    import time

    from wmrsim.sim import cache

    reads, started = [], threading.Event()

    def slow(path, n_in, n_out):
        reads.append(threading.current_thread().name)
        started.set()
        time.sleep(0.3)
        return ("loaded", path.name, n_in, n_out)

    path = _noted(tmp_path, monkeypatch, slow)
    monkeypatch.setattr(cache, "PREFETCH_WAIT_S", 20.0)
    assert cache.prefetch(["src"]) == 1
    assert started.wait(10)
    t = time.monotonic()
    assert cache._load_executable(path, 3, 2) == ("loaded", path.name, 3, 2)
    assert time.monotonic() - t < 10
    assert reads == ["wmrsim-prefetch"] and cache._AHEAD == {}


def test_a_load_ahead_that_never_ends_is_not_waited_for_beyond_the_time_out(tmp_path,
                                                                           monkeypatch):
    import threading

    from wmrsim.sim import cache

    release = threading.Event()

    def stuck_in_the_thread(path, n_in, n_out):
        if threading.current_thread().name == "wmrsim-prefetch":
            release.wait(30)
            return None
        return ("loaded here", n_in, n_out)

    path = _noted(tmp_path, monkeypatch, stuck_in_the_thread)
    monkeypatch.setattr(cache, "PREFETCH_WAIT_S", 0.2)
    try:
        assert cache.prefetch(["src"]) == 1
        assert cache._load_executable(path, 3, 2) == ("loaded here", 3, 2)
    finally:
        release.set()
