"""Sweeps: analytic statistics, reproducibility whatever the chunking, Dask, CLI, bad specs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wmrsim.cli import main
from wmrsim.errors import InputError
from wmrsim.scenario.sweep import load_sweep
from wmrsim.scenario.sweep_run import run_sweep

V0, W, T, SIG = 1.0, 0.5, 4.0, 0.2

BASE = f"""
name = "uni"
model = "unicycle"
[inputs]
v = {V0}
omega = {W}
[simulation]
t_end = {T}
dt_out = 0.5
rtol = 1e-8
atol = 1e-10
"""


def _write(tmp_path, sweep: str, name="s.toml"):
    p = tmp_path / name
    p.write_text(BASE + "[sweep]\n" + sweep)
    return p


def _check_moments(res, mean, var, n):
    """Sample mean and variance of the final (x, y) against analytic values, 4 sigma."""
    xy = res.finals[:, :2]
    for j in range(2):
        sd = math.sqrt(var[j])
        assert abs(xy[:, j].mean() - mean[j]) < 4 * sd / math.sqrt(n), j
        assert abs(xy[:, j].var(ddof=1) / var[j] - 1) < 4 * math.sqrt(2 / (n - 1)), j


@pytest.mark.slow
def test_gaussian_speed_per_robot_matches_analytic(tmp_path):
    # v = V0 + e, e ~ N(0, SIG²), theta = W t: x(T) = v sin(WT)/W, y(T) = v (1 - cos WT)/W
    n = 4000
    p = _write(tmp_path, f"samples = {n}\nseed = 3\n[sweep.inputs]\n"
                         f"v = {{ noise = {{ std = {SIG}, per = \"robot\" }} }}\n")
    scn, spec = load_sweep(p)
    res = run_sweep(scn, spec, None)
    gx, gy = math.sin(W * T) / W, (1 - math.cos(W * T)) / W
    _check_moments(res, (V0 * gx, V0 * gy), (SIG**2 * gx**2, SIG**2 * gy**2), n)


@pytest.mark.slow
def test_gaussian_speed_per_sample_matches_analytic(tmp_path):
    # a new draw e_k every dt: x(T) = sum_k (V0 + e_k) (sin W t_{k+1} - sin W t_k) / W, so
    # Var x = SIG² sum_k c_k², c_k = (sin W t_{k+1} - sin W t_k)/W (and cos for y)
    n, dt = 4000, 0.5
    p = _write(tmp_path, f"samples = {n}\nseed = 5\n[sweep.inputs]\n"
                         f"v = {{ noise = {{ std = {SIG}, per = \"sample\", dt = {dt} }} }}\n")
    scn, spec = load_sweep(p)
    res = run_sweep(scn, spec, None)
    tk = np.arange(0, T + 1e-9, dt)
    c = np.diff(np.sin(W * tk)) / W
    s = -np.diff(np.cos(W * tk)) / W
    _check_moments(res, (V0 * c.sum(), V0 * s.sum()),
                   (SIG**2 * np.sum(c**2), SIG**2 * np.sum(s**2)), n)


SWEEP = """samples = 200
seed = 7
block = 32
sort_blocks = 2
keep = 40
[sweep.params]
[sweep.initial]
theta = { dist = "truncnormal", mean = 0, std = 0.2, low = -0.3, high = 0.3 }
y = { dist = "grid", values = [0, 1] }
[sweep.inputs]
omega = { dist = "uniform", low = 0.2, high = 0.6 }
v = { dist = "choice", values = [0.5, 1.0], noise = { std = 0.05, per = "sample", dt = 1 } }
"""


@pytest.mark.slow
def test_same_seed_same_numbers_whatever_the_chunking(tmp_path):
    scn, spec = load_sweep(_write(tmp_path, SWEEP))
    a = run_sweep(scn, spec, tmp_path / "a", chunk=64)     # groups of 2 blocks of 32
    b = run_sweep(scn, spec, None, chunk=192)
    np.testing.assert_array_equal(a.finals, b.finals)
    for k in ("final", "counts", "final_position_covariance"):
        assert a.summary[k] == b.summary[k]
    c = run_sweep(scn, spec, None, seed=8)
    assert not np.array_equal(a.finals, c.finals)
    th = a.finals[:, 2]
    assert np.all(np.abs(th) <= 0.3 + 0.6 * T)   # truncated initial heading + bounded turn
    folder = tmp_path / "a" / "uni_sweep"
    summ = json.loads((folder / "summary.json").read_text())
    assert summ["counts"] == {"success": 200, "event": 0, "failed": 0}
    assert {"p5", "p50", "p95", "mean"} <= set(summ["final"]["x"])
    z = np.load(folder / "trajectories.npz")
    assert z["x"].shape == (40, z["t"].size, 3) and z["finals"].shape == (200, 3)
    for f in ("fan.png", "final_poses.png", "histograms.png"):
        assert (folder / f).stat().st_size > 1000


def test_method_vmap_agrees_with_stacked_and_ignores_chunking(tmp_path):
    """``method`` in the [sweep] table: per-robot solves give the stacked pass's numbers to
    the tolerance, and the same numbers bit for bit whatever the chunking."""
    scn, spec = load_sweep(_write(tmp_path, SWEEP + "\n"))
    scn_v, spec_v = load_sweep(_write(tmp_path, "method = \"vmap\"\n" + SWEEP, "v.toml"))
    assert spec_v.method == "vmap" and spec.method == "auto"
    a = run_sweep(scn_v, spec_v, None, chunk=64)
    b = run_sweep(scn_v, spec_v, None, chunk=192)
    assert a.summary["method"] == "vmap"
    np.testing.assert_array_equal(a.finals, b.finals)
    ref = run_sweep(scn, spec, None, chunk=64)
    assert ref.summary["method"] == "stacked"
    np.testing.assert_allclose(a.finals, ref.finals, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_dask_local_cluster_equals_in_process(tmp_path):
    distributed = pytest.importorskip("distributed")
    scn, spec = load_sweep(_write(tmp_path, SWEEP))
    ref = run_sweep(scn, spec, None, chunk=64)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=":0") as cl:
        assert cl.scheduler_address.startswith("tcp://127.0.0.1:")
        got = run_sweep(scn, spec, None, chunk=64, cluster=cl.scheduler_address)
    np.testing.assert_array_equal(ref.finals, got.finals)
    assert ref.summary["final"] == got.summary["final"]


@pytest.mark.parametrize("sweep, key", [
    ("[sweep.params]\nmass = { dist = \"normal\", std = 1 }\n", "sweep.params.mass"),
    ("[sweep.inputs]\nv = { dist = \"normal\", std = -1 }\n", "sweep.inputs.v.std"),
    ("[sweep.initial]\nx = { dist = \"truncnormal\", mean = 0, std = 1, low = 50, high = 60 }\n",
     "sweep.initial.x"),
    ("[sweep.initial]\nx = { dist = \"uniform\", low = 1, high = 0 }\n", "sweep.initial.x.low"),
    ("[sweep.initial]\nx = { dist = \"gauss\" }\n", "sweep.initial.x.dist"),
    ("samplez = 3\n", "sweep.samplez"),
    ("method = \"stack\"\n", "sweep.method"),
])
def test_bad_sweep_specs_exit_2_naming_the_key(tmp_path, capsys, sweep, key):
    p = _write(tmp_path, sweep)
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        load_sweep(p)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "-q"]) == 2
    assert key in capsys.readouterr().err


def test_cli_sweep_writes_summary(tmp_path):
    p = _write(tmp_path, SWEEP)
    assert main(["sweep", str(p), "--samples", "64", "--chunk", "32", "--out",
                 str(tmp_path / "o"), "-q"]) == 0
    s = json.loads((tmp_path / "o" / "uni_sweep" / "summary.json").read_text())
    assert s["samples"] == 64 and s["counts"]["success"] == 64
    assert main(["sweep", str(p), "--samples", "0", "--out", str(tmp_path / "o"), "-q"]) == 2


def test_run_and_validate_take_sweep_files_beside_plain_ones(tmp_path, capsys):
    folder = tmp_path / "scn"
    folder.mkdir()
    _write(folder, "samples = 40\nblock = 16\n[sweep.inputs]\n"
                   "v = { noise = { std = 0.1, per = \"robot\" } }\n", name="s.toml")
    (folder / "plain.toml").write_text(BASE.replace('"uni"', '"plain"'))
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "s.toml: sweep ok" in out and "plain.toml: scenario ok" in out
    assert main(["run", str(folder), "--out", str(tmp_path / "o"), "--no-animation", "-q"]) == 0
    s = json.loads((tmp_path / "o" / "uni_sweep" / "summary.json").read_text())
    assert s["samples"] == 40 and s["counts"]["success"] == 40
    assert (tmp_path / "o" / "plain" / "trajectory.csv").exists()


def test_bundled_sweeps_validate():
    from pathlib import Path

    from wmrsim.scenario.files import find_scenarios

    files = find_scenarios([Path(__file__).parents[2] / "scenarios" / "sweeps"])
    assert len(files) >= 3
    for f in files:
        scn, spec = load_sweep(f)
        assert spec.samples >= 1000 and (spec.params or spec.initial or spec.inputs)


def test_a_chunk_keeps_only_its_summaries_alive(tmp_path):
    """Memory stays bounded by the chunk: what a chunk hands back must not hold views of its
    trajectories (a view of an (n, n_t, n_x) array keeps all of it alive)."""
    from wmrsim.scenario.sweep_run import run_chunk

    p = _write(tmp_path, "samples = 64\nblock = 16\nkeep = 0\n[sweep.inputs]\n"
                         "v = { noise = { std = 0.1, per = \"robot\" } }\n")
    p.write_text(p.read_text().replace("dt_out = 0.5", "dt_out = 0.25"))
    scn, spec = load_sweep(p)
    r = run_chunk(scn, spec, 0, 64, "dopri5")

    def retained(v):
        if isinstance(v, np.ndarray):
            base = v
            while isinstance(base.base, np.ndarray):
                base = base.base
            return base.nbytes
        if isinstance(v, (list, tuple)):
            return sum(retained(e) for e in v)
        return 0

    def arrays(v):
        if isinstance(v, np.ndarray):
            yield v
        elif isinstance(v, (list, tuple)):
            for e in v:
                yield from arrays(e)

    for k, v in r.items():
        for a in arrays(v):
            assert retained(a) == a.nbytes, k      # owns its memory: no view of a bigger array
    per_robot = sum(retained(v) for v in r.values()) / 64
    n_t = len(r["t"])
    # finals, samples, status, event, t_end per robot; the trajectories: n_t × 5 × 8 B each
    assert per_robot < n_t * 5 * 8 / 4, per_robot


@pytest.mark.slow
def test_every_summary_field_is_the_same_whatever_the_chunking(tmp_path):
    """A bundled sweep on 33 robots in blocks of 8: one chunk, chunks of 32 + 1 and of
    8 + 8 + 8 + 8 + 1 write the same summary.json — means over robots, not over chunks — but
    for the chunk setting itself and the timings, and the same trajectories.npz."""
    import dataclasses
    from pathlib import Path

    bundled = Path(__file__).parents[2] / "scenarios" / "sweeps" / "unicycle_motion_model.toml"
    scn, spec = load_sweep(bundled)
    spec = dataclasses.replace(spec, samples=33, block=8, sort_blocks=1, keep=12)
    summaries, npz = [], []
    for chunk in (64, 32, 8):
        res = run_sweep(scn, spec, tmp_path / str(chunk), chunk=chunk)
        folder = tmp_path / str(chunk) / "unicycle_motion_model_sweep"
        s = json.loads((folder / "summary.json").read_text())
        assert s["chunk"] == min(chunk, 64) and s == res.summary
        summaries.append(s)
        with np.load(folder / "trajectories.npz") as z:
            npz.append({k: z[k] for k in z.files})
    timings = {"wall_s", "robots_per_s"}
    ref = summaries[0]
    assert ref["counts"]["success"] + ref["counts"]["event"] == 33 and ref["method"] == "stacked"
    assert ref["mean_steps"] > 0
    for s in summaries[1:]:
        assert set(s) == set(ref)
        for k in sorted(set(ref) - timings - {"chunk"}):
            assert s[k] == ref[k], k
    for z in npz[1:]:
        assert set(z) == set(npz[0])
        for k in z:
            np.testing.assert_array_equal(z[k], npz[0][k], err_msg=k)


def test_a_sweep_rerun_replaces_its_folder_whole(tmp_path):
    """A sweep's folder is swapped in whole: the previous run's files go (a name it listed but
    this run does not write), files it did not write stay, no hidden folder is left."""
    p = _write(tmp_path, "samples = 16\nblock = 16\n[sweep.inputs]\n"
                         "v = { noise = { std = 0.1, per = \"robot\" } }\n")
    scn, spec = load_sweep(p)
    folder = tmp_path / "o" / "uni_sweep"
    folder.mkdir(parents=True)
    (folder / "fan.png").write_bytes(b"previous")
    (folder / "notes.txt").write_text("mine")
    (folder / "summary.json").write_text('{"files": ["fan.png", "summary.json"]}')
    res = run_sweep(scn, spec, tmp_path / "o", plots=False)
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["uni_sweep"]
    # scenario/: the copy of the scenario file as run (the folder describes itself)
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt", "scenario",
                                                         "summary.json", "trajectories.npz"]
    assert (folder / "notes.txt").read_text() == "mine"
    assert [f.relative_to(folder).as_posix() for f in res.files] == [
        "trajectories.npz", "scenario", "summary.json"]
    assert json.loads((folder / "summary.json").read_text())["samples"] == 16
