"""wmrsim.sim.cache: the opt-in on-disk caches (compiled executables, traced programs and JAX's
compilation cache)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SCRIPT = textwrap.dedent("""
    import json, sys
    import wmrsim
    from wmrsim import simulate
    from wmrsim.models import Unicycle

    if sys.argv[1] != "off":
        wmrsim.enable_cache(sys.argv[1])

    traces = []
    rhs = Unicycle.rhs

    def counting(self, t, x, u, p):
        traces.append(1)
        return rhs(self, t, x, u, p)

    Unicycle.rhs = counting
    tr = simulate(Unicycle(), {"theta": 0.1}, {"v": 1.0, "omega": 0.5}, (0.0, 1.0), dt_out=0.25)
    print(json.dumps({"x": tr.x.tolist(), "traces": len(traces), "status": tr.status}))
""")


def _start(cache: str, home: Path, **extra_env: str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("JAX_COMPILATION_CACHE") and k != "WMRSIM_CACHE_DIR"}
    # the process owner's setting that lets programs be saved (the command line sets it)
    env.update(EQX_ON_ERROR="nan", HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"),
               **extra_env)
    return subprocess.Popen([sys.executable, "-c", SCRIPT, cache], cwd=home, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.slow
def test_traced_programs_are_reused_across_processes(tmp_path):
    """enable_cache(folder): the second process loads the saved program instead of tracing;
    the same numbers with and without the cache; without enable_cache nothing is written."""
    cache, home, home_off = tmp_path / "cache", tmp_path / "home", tmp_path / "home-off"
    home.mkdir()
    home_off.mkdir()
    # the first run and the run without a cache are independent: run them side by side
    first, off = _start(str(cache), home), _start("off", home_off)
    r1, r_off = _result(first), _result(off)
    saved = sorted((cache / "executables").glob("*.bin"))
    assert len(saved) == 1 and r1["traces"] > 0 and r1["status"] == "success"
    assert not (cache / "exported").exists()   # no custom calls: no traced program needed
    mtime = saved[0].stat().st_mtime_ns
    r2 = _result(_start(str(cache), home))
    assert r2["traces"] == 0, "the second process traced again instead of loading the program"
    assert r2["x"] == r1["x"] == r_off["x"]
    assert sorted((cache / "executables").glob("*.bin")) == saved
    assert saved[0].stat().st_mtime_ns == mtime
    # a damaged executable (here: cut short) costs a compile, never a failed run
    saved[0].write_bytes(saved[0].read_bytes()[:1000])
    r3 = _result(_start(str(cache), home))
    assert r3["traces"] > 0 and r3["x"] == r1["x"]
    assert len(saved[0].read_bytes()) > 1000   # rebuilt whole
    # without enable_cache: nothing written anywhere we can see (home, cache home, cwd)
    assert [p for p in home_off.rglob("*")] == []


@pytest.mark.slow
def test_executables_are_reused_with_several_host_devices(tmp_path):
    """With several host devices (as ``wmrsim`` sets for a sweep) the saved executable runs
    on the default device: the second process loads it, and the file is kept, not replaced
    after a failed run."""
    cache, home = tmp_path / "cache", tmp_path / "home"
    home.mkdir()
    flags = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    r1 = _result(_start(str(cache), home, **flags))
    saved = sorted((cache / "executables").glob("*.bin"))
    assert len(saved) == 1 and r1["traces"] > 0
    mtime = saved[0].stat().st_mtime_ns
    r2 = _result(_start(str(cache), home, **flags))
    assert r2["traces"] == 0 and r2["x"] == r1["x"]
    assert sorted((cache / "executables").glob("*.bin")) == saved
    assert saved[0].stat().st_mtime_ns == mtime


def test_host_key_is_stable_and_names_the_machine():
    """The executables' machine key: 16 hex digits, the same on every call in a process."""
    from wmrsim.sim.cache import host_key

    k = host_key()
    assert len(k) == 16 and int(k, 16) >= 0
    host_key.cache_clear()
    assert host_key() == k


def test_an_unreadable_executable_is_no_executable(tmp_path):
    """A missing, empty or foreign file loads as None (then the program is compiled anew)."""
    from wmrsim.sim.cache import _load_executable

    assert _load_executable(tmp_path / "missing.bin", 3, 2) is None
    (tmp_path / "empty.bin").write_bytes(b"")
    assert _load_executable(tmp_path / "empty.bin", 3, 2) is None
    (tmp_path / "junk.bin").write_bytes(b"\x80\x04junk" * 100)
    assert _load_executable(tmp_path / "junk.bin", 3, 2) is None


class _Plain:
    """A stand-in model class with a readable source file (this one)."""


def test_an_executable_that_fails_to_run_is_removed_and_the_run_recomputed(tmp_path,
                                                                           monkeypatch):
    """A saved executable that loads but fails when run (e.g. built by another jaxlib) gives
    the plain result, is deleted, and is not tried again in this process."""
    import jax
    import numpy as np

    from wmrsim.sim import cache

    made = []

    def broken(*a):
        raise jax.errors.JaxRuntimeError("NOT_FOUND: Function iota.0_kernel not found")

    def fake_build(fn, folder, stem, tdef, leaves, out_keys):
        f = folder / "executables" / f"{stem}-0123456789abcdef.bin"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"saved")
        made.append(f)
        return broken

    monkeypatch.setattr(cache, "_FOLDER", tmp_path)
    monkeypatch.setattr(cache, "_load_or_build", fake_build)
    monkeypatch.setattr(cache, "_LOADED", type(cache._LOADED)())

    def fn(x):
        return {"y": x + 1.0}

    for _ in range(2):
        out = cache.run_saved(fn, "plain", ("k",), (np.arange(3.0),), ("y",), _Plain)
        assert np.array_equal(out["y"], np.arange(3.0) + 1.0)
    assert len(made) == 1 and not made[0].exists()



def test_an_executable_that_cannot_be_serialized_leaves_no_file(tmp_path, monkeypatch):
    """Saving is all or nothing: a serialization error writes nothing (the next process only
    compiles again), and a written file is whole (atomic replace)."""
    from jax.experimental import serialize_executable

    from wmrsim.sim import cache

    def refuse(compiled):
        raise ValueError("Compilation does not support serialization")

    monkeypatch.setattr(serialize_executable, "serialize", refuse)
    path = tmp_path / "executables" / "x.bin"
    assert cache._save_executable(object(), path) is False
    assert not path.exists()
    monkeypatch.setattr(serialize_executable, "serialize", lambda c: (b"whole", None, None))
    assert cache._save_executable(object(), path) is True
    assert path.read_bytes() == b"whole"
    assert [p.name for p in path.parent.iterdir()] == ["x.bin"]   # no temporary file left
