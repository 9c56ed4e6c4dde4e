"""Start-up of ``wmrsim run``: the plot workers, the saved executables end to end, the exit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
P4 = ROOT / "scenarios" / "guide1" / "p4_forward.toml"


def test_the_plot_pool_has_two_workers_where_two_cores_are_usable(monkeypatch):
    """Two plot workers from two cores on, for one scenario too (the second is forked from
    the first once it is warm: no second matplotlib import competes with the main process);
    one on a single core."""
    import os

    from wmrsim import cli

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert cli.plot_workers(1) == 2
    assert cli.plot_workers(3) == 2
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert cli.plot_workers(1) == 1
    assert cli.plot_workers(3) == 1


@pytest.mark.slow
def test_a_cold_then_a_warm_run_write_every_plot_and_reuse_the_executable(tmp_path):
    """``wmrsim run`` of the skid-steer scenario (the model's own figures are drawn in the
    main process, the generic one by a worker) twice in a fresh cache folder: both runs write
    every figure meta.json lists, as whole PNG files; the first saves the compiled program,
    the second loads it (the file is not rewritten) and gives the same trajectory."""
    env = dict(os.environ, WMRSIM_CACHE_DIR=str(tmp_path / "cache"))
    runs = []
    for i in range(2):
        out = tmp_path / f"out{i}"
        p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(P4),
                            "--no-animation", "-q", "--out", str(out)], env=env,
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        folder = out / P4.stem
        meta = json.loads((folder / "meta.json").read_text())
        pngs = [f for f in meta["files"] if f.endswith(".png")]
        assert {"trajectory.png", "velocities.png", "friction.png", "energy.png",
                "inputs.png"} <= set(pngs)
        for f in pngs:
            assert (folder / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
        saved = sorted((tmp_path / "cache" / "executables").glob("*.bin"))
        assert len(saved) == 1
        runs.append(((folder / "trajectory.csv").read_text(), saved[0].stat().st_mtime_ns))
    assert runs[0] == runs[1]


def test_preload_changes_no_setting_and_writes_nothing(tmp_path, monkeypatch):
    """viz.plots.preload (run in a thread while a scenario simulates, and in each plot worker)
    leaves matplotlib's settings as they were and writes no file."""
    import matplotlib

    from wmrsim.viz.plots import preload

    monkeypatch.chdir(tmp_path)
    before = dict(matplotlib.rcParams)
    preload()
    assert dict(matplotlib.rcParams) == before
    assert list(tmp_path.iterdir()) == []


def test_main_called_from_python_leaves_the_garbage_collector_as_it_was():
    """``cli.main(argv)`` (a library call) neither pauses nor freezes the collector, and does
    not end the process; :func:`cli.startup_done` does nothing where the collector is on."""
    import gc

    from wmrsim import cli

    frozen = gc.get_freeze_count()
    assert cli.main(["list"]) == 0
    assert gc.isenabled() and gc.get_freeze_count() == frozen
    cli.startup_done()
    assert gc.isenabled() and gc.get_freeze_count() == frozen


def test_startup_done_freezes_and_turns_the_paused_collector_back_on(monkeypatch):
    import gc

    from wmrsim import cli

    calls = []
    monkeypatch.setattr(gc, "isenabled", lambda: False)
    monkeypatch.setattr(gc, "freeze", lambda: calls.append("freeze"))
    monkeypatch.setattr(gc, "enable", lambda: calls.append("enable"))
    cli.startup_done()
    assert calls == ["freeze", "enable"]


@pytest.mark.slow
def test_the_program_ends_with_its_exit_code_and_all_of_its_output(tmp_path):
    """The ``wmrsim`` program ends with ``os._exit`` once its work is done: everything it
    printed still arrives through a pipe, and the exit code is the command's (2 for bad
    input, with the message)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "list", "--json"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "models" in json.loads(p.stdout)
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(tmp_path / "none.toml"),
                        "--out", str(tmp_path / "out")], env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 2
    assert "none.toml" in p.stderr and "Traceback" not in p.stderr
    # bad input found after the plot pool has started (its first worker still warming up)
    bad = tmp_path / "bad.toml"
    bad.write_text('model = "unicycle"\nbogus_key = 1\n')
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(bad), "--out",
                        str(tmp_path / "out")], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2, p.stderr
    assert "bad.toml" in p.stderr and "bogus_key" in p.stderr and "Traceback" not in p.stderr
