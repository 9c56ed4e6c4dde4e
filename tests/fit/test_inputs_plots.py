"""The figures never cost a fit's result (issue 26): a figure that cannot be drawn is skipped
and reported, ``fit.json`` and ``fitted.toml`` are written, the command exits 1."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace as NS

import _oracle as orc
import numpy as np
import pytest

from wmrsim.cli import main


def _result(y, pred):
    t = np.linspace(0.0, 1.0, y.shape[0])
    e = NS(t=t, y=y, channels=("x", "y"), sigma=np.array([0.01, 0.01]), name="log")
    model = NS(state_names=("x", "y"), state_units=("m", "m"), derived_names=(),
               derived_units=())
    return NS(scenario=NS(model=model), experiments=[e], estimate=NS(predictions=[pred]))


def test_figures_of_a_recording_at_1e308_are_skipped_and_reported(tmp_path):
    from wmrsim.fit.plots import write_plots

    y = np.column_stack([np.linspace(0, 1, 20), np.linspace(0, 2, 20)])
    y[5, 0], y[6, 0] = 1e308, -1e308                  # the axes' span overflows
    failed: list[str] = []
    files = write_plots(_result(y, 0.5 * y), tmp_path, failed)
    assert failed and all(f.split(":")[0].endswith(".png") for f in failed), failed
    assert {f.split(":")[0] for f in failed} | set(files) == {
        "log_fit.png", "log_residuals.png", "log_residual_acf.png", "log_path.png"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)   # no partial file
    with pytest.raises(ValueError):                  # without a list: the error itself
        write_plots(_result(y, 0.5 * y), tmp_path / "again")
    ok: list[str] = []
    assert len(write_plots(_result(y[:4] * 0 + 1, y[:4] * 0 + 1), tmp_path / "fine", ok)) == 4
    assert ok == []


@pytest.mark.slow
def test_a_figure_that_fails_keeps_the_fit_and_exits_1(tmp_path, monkeypatch, capsys):
    """A converged bicycle fit (independent oracle log) whose path figure cannot be drawn."""
    import wmrsim.viz.plots as vp

    log = orc.bicycle_log(tmp_path, T=4.0, hz=10.0, segments=1)
    save = vp.save_figure

    def broken(fig, path, *a, **kw):
        if Path(path).name.endswith("_path.png"):
            raise OverflowError("cannot scale the axes")
        return save(fig, path, *a, **kw)

    monkeypatch.setattr(vp, "save_figure", broken)
    out = tmp_path / "out"
    code = main(["fit", str(log.scenario), "--out", str(out)])
    err = capsys.readouterr().err
    folder = out / f"{log.scenario.stem}_fit"
    rep = json.loads((folder / "fit.json").read_text())
    assert rep["status"] == "converged", rep["message"]
    assert code == 1, err
    assert rep["figures_failed"] == ["bicycle_path.png: OverflowError: cannot scale the axes"]
    assert "figure(s) could not be drawn" in err and "Traceback" not in err
    assert (folder / "fitted.toml").is_file() and (folder / "bicycle_fit.png").is_file()
    assert not (folder / "bicycle_path.png").exists()
    assert "bicycle_path.png" not in rep["files"] and "bicycle_fit.png" in rep["files"]


def test_figures_drawn_by_the_plot_workers_are_written_and_failures_reported(tmp_path):
    """With the command line's plot workers (forked before JAX is imported, as ``wmrsim fit``
    starts them) the figures are drawn there: the same files, and a figure that fails in a
    worker is skipped and reported, not lost."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import json, sys
        from pathlib import Path
        from types import SimpleNamespace as NS
        import numpy as np
        from wmrsim.cli import plot_pool
        pool = plot_pool(2)
        assert pool is not None and "jax" not in sys.modules
        from wmrsim.fit.plots import write_plots

        def result(y):
            t = np.linspace(0.0, 1.0, y.shape[0])
            e = NS(t=t, y=y, channels=("x", "y"), sigma=np.array([0.01, 0.01]), name="log")
            model = NS(state_names=("x", "y"), state_units=("m", "m"), derived_names=(),
                       derived_units=())
            return NS(scenario=NS(model=model), experiments=[e],
                      estimate=NS(predictions=[0.5 * y]))

        out = {{}}
        for name, y in (("fine", np.ones((4, 2))), ("bad", np.column_stack(
                [np.r_[0.0, 1e308, -1e308, 1.0], np.ones(4)]))):
            folder = Path({str(tmp_path)!r}) / name
            folder.mkdir()
            failed = []
            out[name] = [write_plots(result(y), folder, failed, pool), failed,
                         sorted(p.name for p in folder.iterdir())]
        pool.shutdown()
        print(json.dumps(out))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    files, failed, present = out["fine"]
    assert failed == [] and sorted(files) == present == sorted(
        ["log_fit.png", "log_residuals.png", "log_residual_acf.png", "log_path.png"])
    files, failed, present = out["bad"]
    assert failed and all(f.split(":")[0].endswith(".png") for f in failed), failed
    assert {f.split(":")[0] for f in failed} | set(files) == set(out["fine"][0])
    assert sorted(files) == present                   # no partial file
