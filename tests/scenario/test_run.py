"""wmrsim.scenario.run, end to end: every bundled scenario runs and writes the files it
promises, the physics in those files is right (bicycle ODE, Guide 1's eq. 13, the path
reconstructions), output files are whole or absent, and a diverging run still writes what it
computed.

The bundled scenarios are run once per module (:func:`bundled`); several tests read their
outputs. Extra runs reuse the compiled program of ``p1_tricycle``: :func:`p1_variant` keeps
its input tables' shapes, time grid and solver and changes only values and outputs (the tests
that run variants take the ``bundled`` fixture so that the program is compiled before them).
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import wmrsim
from wmrsim.scenario.files import find_scenarios, is_sweep_file
from wmrsim.scenario.load import load_scenario
from wmrsim.scenario.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
GUIDE = SCENARIOS / "guide1"
ROBOTS = SCENARIOS / "robots"
BUNDLED = ("p1_tricycle", "p2_omni5_circle_spline", "p2_omni5_line", "p2_omni5_line_arc")
PATH_SCENARIOS = BUNDLED[1:]
ANIMATED = "p2_omni5_line"  # the one bundled scenario run with its animation
META_KEYS = {"scenario", "model", "solver", "stats", "status", "message", "versions", "timings"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and (n, k) float data of a CSV file written by wmrsim."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def column(header: list[str], data: np.ndarray, name: str) -> np.ndarray:
    return data[:, header.index(name)]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (hidden ones too): relative path → bytes."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    """Temporary files of interrupted atomic writes (``.<name>.<random>.tmp``)."""
    return sorted(p.name for p in folder.glob(".*.tmp"))


# p1_tricycle's input tables, rewritten with the same number of rows so that variants reuse its
# compiled program (8 rows of beta_s; the values are the only change).
P1_BETA = 'beta_s = { table = [[0, 0], [2, 0], [3, 0.4], [6, 0.4], [7, -0.35], [10, -0.35], ' \
          '[11, 0], [16, 0]], interp = "linear" }'
DIVERGING_BETA = 'beta_s = { table = [[0, 0], [2, 0], [3, "pi/2"], [6, "pi/2"], [7, "pi/2"], ' \
                 '[10, "pi/2"], [11, "pi/2"], [16, "pi/2"]], interp = "linear" }'


def p1_variant(folder: Path, name: str, *, beta: str | None = None, output: str = "") -> Path:
    """Write a copy of p1_tricycle.toml to ``folder/<name>.toml`` with another name, optional
    steering table ``beta`` (8 rows) and ``output`` as the lines of its ``[output]`` table;
    returns its path."""
    text = (GUIDE / "p1_tricycle.toml").read_text(encoding="utf-8")
    assert P1_BETA in text, "p1_tricycle.toml changed: update P1_BETA"
    text = text.replace('name = "p1_tricycle"', f'name = "{name}"')
    text = text.replace('robot = "../robots/tricycle.toml"',
                        f'robot = {json.dumps(str(ROBOTS / "tricycle.toml"))}')
    if beta is not None:
        text = text.replace(P1_BETA, beta)
    head, sep, _ = text.partition("\n[output]\n")
    assert sep, "p1_tricycle.toml: no [output] table"
    f = folder / f"{name}.toml"
    f.write_text(f"{head}\n[output]\n{output}\n", encoding="utf-8")
    return f


@pytest.fixture(scope="module")
def bundled(tmp_path_factory):
    """Every bundled scenario run once into a temporary folder: name → RunResult."""
    out = tmp_path_factory.mktemp("bundled")
    results = {}
    for f in find_scenarios([SCENARIOS]):
        if f.stem not in BUNDLED:
            continue
        scn = load_scenario(f)
        results[scn.name] = run_scenario(scn, out, animation=(scn.name == ANIMATED))
    return results


# -- bundled scenarios ------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("path", [f for f in find_scenarios([SCENARIOS])
                                  if f.stem not in BUNDLED and not is_sweep_file(f)],
                         ids=lambda p: p.stem)
def test_every_other_bundled_scenario_runs(path, tmp_path):
    """Every scenario shipped under scenarios/ (``make demo`` runs them all) completes: a
    success, or a model event that is the scenario's point (e.g. a jackknife)."""
    res = run_scenario(load_scenario(path), tmp_path, animation=False)
    assert res.trajectory.status in ("success", "event"), res.trajectory.message
    assert (res.folder / "trajectory.csv").exists() and (res.folder / "meta.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("path", [f for f in find_scenarios([SCENARIOS]) if is_sweep_file(f)],
                         ids=lambda p: p.stem)
def test_every_bundled_sweep_runs(path, tmp_path):
    """The bundled sweeps (``make demo`` runs them whole) on 48 robots: no robot fails, the
    files are written."""
    from wmrsim.scenario.sweep import load_sweep
    from wmrsim.scenario.sweep_run import run_sweep

    scn, spec = load_sweep(path)
    res = run_sweep(scn, spec, tmp_path, samples=48)
    c = res.summary["counts"]
    assert c["failed"] == 0 and c["success"] + c["event"] == 48
    folder = tmp_path / f"{scn.name}_sweep"
    assert {"summary.json", "fan.png", "final_poses.png", "histograms.png",
            "trajectories.npz"} <= {f.name for f in folder.iterdir()}


def test_every_bundled_scenario_succeeds(bundled):
    assert sorted(bundled) == sorted(BUNDLED)
    for name, res in bundled.items():
        assert res.ok, (name, res.trajectory.message)
        assert res.trajectory.status == "success"
        assert res.folder.name == name


@pytest.mark.parametrize("name", BUNDLED)
def test_trajectory_csv_columns_follow_the_model(bundled, name):
    res = bundled[name]
    scn, m = res.scenario, res.scenario.model
    header, data = read_csv(res.folder / "trajectory.csv")
    assert header == ["t", *m.state_names, *m.input_names, *m.derived_names]
    assert data.shape[1] == len(header) and np.all(np.isfinite(data))
    t = column(header, data, "t")
    t0, t1 = scn.t_span
    n = round((t1 - t0) / scn.dt_out) + 1
    np.testing.assert_allclose(t, t0 + scn.dt_out * np.arange(n), rtol=0, atol=1e-12)
    assert t[-1] == pytest.approx(t1)
    # the file holds exactly what run_scenario returned
    np.testing.assert_array_equal(data, res.trajectory.table())


@pytest.mark.parametrize("name", BUNDLED)
def test_meta_json(bundled, name):
    res = bundled[name]
    meta = json.loads((res.folder / "meta.json").read_text(encoding="utf-8"))
    assert META_KEYS <= set(meta)
    assert meta["scenario"]["name"] == name
    assert meta["scenario"]["source"].endswith(f"{name}.toml")
    assert meta["model"] == res.scenario.model.name
    assert meta["solver"] == meta["stats"]["solver"] == res.scenario.solver
    assert meta["stats"]["num_steps"] > 0
    assert meta["status"] == "success" and meta["message"]
    assert meta["versions"]["wmrsim"] == wmrsim.__version__ and meta["versions"]["python"]
    assert meta["timings"]["simulate_s"] >= 0 and meta["timings"]["plots_s"] >= 0
    assert ("animation_s" in meta["timings"]) == (name == ANIMATED)
    assert ("path" in meta) == (name in PATH_SCENARIOS)
    # "files" lists exactly what is in the folder, and no temporary file was left behind
    assert sorted(meta["files"]) == sorted(p.name for p in res.folder.iterdir())
    assert sorted(f.name for f in res.files) == sorted(meta["files"])


@pytest.mark.parametrize("name", BUNDLED)
def test_png_plots(bundled, name):
    from PIL import Image

    res = bundled[name]
    expected = {"path", "states", "inputs", "derived"} | (
        {"poses", "wheel_speeds"} if name in PATH_SCENARIOS else set())
    assert set(res.scenario.plots) == expected
    for kind in expected:
        f = res.folder / f"{kind}.png"
        assert f.read_bytes()[:8] == PNG_MAGIC, f
        with Image.open(f) as im:
            im.verify()
    assert sorted(p.stem for p in res.folder.glob("*.png")) == sorted(expected)


def test_exactly_one_animation(bundled):
    from PIL import Image

    for name, res in bundled.items():
        anims = sorted(p.name for p in res.folder.glob("animation.*"))
        assert anims == (["animation.gif"] if name == ANIMATED else []), name
    gif = bundled[ANIMATED].folder / "animation.gif"
    assert gif.read_bytes()[:6] == b"GIF89a"
    scn = bundled[ANIMATED].scenario
    duration = scn.t_span[1] - scn.t_span[0]
    with Image.open(gif) as im:  # frames: min(max_frames, round(T·fps) + 1) (viz.animate)
        assert im.n_frames == min(scn.max_frames, round(duration * scn.fps) + 1)
        assert im.size == (640, 480)


@pytest.mark.parametrize("name", BUNDLED)
def test_wheel_speeds_csv_only_for_path_scenarios(bundled, name):
    res = bundled[name]
    f = res.folder / "wheel_speeds.csv"
    if name not in PATH_SCENARIOS:
        assert not f.exists()
        return
    header, data = read_csv(f)
    assert header == ["t"] + [f"phi_dot_{i}" for i in range(1, 6)]
    np.testing.assert_allclose(data[:, 0], res.scenario.path.t, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(data))


# -- physics in the outputs ------------------------------------------------------------------
def _central_rate_check(t, y, rate, breaks):
    """Check ẏ = rate on a uniform grid with central differences; returns the worst errors.

    ``(y[k+1] − y[k−1]) / 2h`` is the mean of ẏ over ``[t_k − h, t_k + h]``, so it differs
    from ``rate(t_k)`` by at most ``L h / 2`` with ``L`` a bound on |d rate/dt| (first order,
    valid everywhere), and by ``h² |rate''| / 6`` where the rate is smooth on the whole window
    (second order; windows that contain a break point of the piecewise-linear input tables are
    left out of that check). ``L`` and ``|rate''|`` are estimated from the sampled rate with a
    factor 2 of safety; 1e-5 covers the solver error (rtol 1e-8) divided by 2h.
    """
    h = float(t[1] - t[0])
    fd = (y[2:] - y[:-2]) / (2 * h)
    err = np.abs(fd - rate[1:-1])
    lip = np.max(np.abs(np.diff(rate))) / h
    assert np.all(err <= 2 * lip * h / 2 + 1e-5), err.max()
    tm = t[1:-1]
    smooth = np.array([not np.any(np.abs(breaks - tk) <= h + 1e-12) for tk in tm])
    dd = (rate[2:] - 2 * rate[1:-1] + rate[:-2]) / h**2  # same windows as fd
    curv = np.max(np.abs(dd[smooth]))
    assert np.all(err[smooth] <= 2 * curv * h**2 / 6 + 1e-5), err[smooth].max()
    return err.max(), err[smooth].max()


def test_p1_tricycle_obeys_the_bicycle_model(bundled):
    """θ̇ = v tan(β_s)/d, ẋ = v cos θ, ẏ = v sin θ with d from the robot file (0.5 m)."""
    res = bundled["p1_tricycle"]
    header, data = read_csv(res.folder / "trajectory.csv")
    t, x, y, th, v, beta = (column(header, data, n) for n in
                            ("t", "x", "y", "theta", "v", "beta_s"))
    robot = tomllib.loads((ROBOTS / "tricycle.toml").read_text(encoding="utf-8"))
    d = robot["parameters"]["d"]
    assert d == 0.5
    breaks = np.array([0, 2, 3, 6, 7, 10, 11, 14, 16], dtype=float)  # table times of v, beta_s
    omega = v * np.tan(beta) / d
    _central_rate_check(t, th, omega, breaks)
    _central_rate_check(t, x, v * np.cos(th), breaks)
    _central_rate_check(t, y, v * np.sin(th), breaks)
    # the check has teeth: the robot really turns, and a 5 % error in d is caught
    assert np.max(np.abs(omega)) > 0.4
    with pytest.raises(AssertionError):
        _central_rate_check(t, th, v * np.tan(beta) / (1.05 * d), breaks)
    # the derived omega column is the same formula
    np.testing.assert_allclose(column(header, data, "omega"), omega, rtol=1e-12, atol=1e-15)


def test_p2_omni5_line_wheel_speeds_are_the_seeds_eq13(bundled):
    """φ̇_k = pinv(R(θ_k)ᵀ J) (P_{k+1} − P_k)/t_s, J = r(2/5)[sin α; −cos α; −1/(2R)],
    computed here from Guide 1's numbers only: 20 poses on the line (0,0)→(2,0), θ: 0→2π,
    t_s = 0.5 s, r = 0.04 m, R = 0.2 m, α_i = 2π(i−1)/5. The last row holds the last value."""
    res = bundled["p2_omni5_line"]
    header, data = read_csv(res.folder / "wheel_speeds.csv")
    r, R, n, ts = 0.04, 0.2, 20, 0.5
    alpha = 2 * np.pi * np.arange(5) / 5
    J = r * (2 / 5) * np.vstack([np.sin(alpha), -np.cos(alpha), -np.ones(5) / (2 * R)])
    P = np.column_stack([np.linspace(0, 2, n), np.zeros(n), np.linspace(0, 2 * np.pi, n)])
    dP = np.diff(P, axis=0)
    dP[:, 2] = np.angle(np.exp(1j * dP[:, 2]))  # heading differences wrapped to (−π, π]
    expected = []
    for k in range(n - 1):
        c, s = math.cos(P[k, 2]), math.sin(P[k, 2])
        Rt = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # R(θ)ᵀ: robot → world
        expected.append(np.linalg.pinv(Rt @ J) @ (dP[k] / ts))
    expected = np.array(expected + [expected[-1]])
    np.testing.assert_allclose(data[:, 0], ts * np.arange(n), atol=1e-12)
    np.testing.assert_allclose(data[:, 1:], expected, rtol=1e-10, atol=1e-12)
    # the simulation was driven by these speeds, held over each interval
    th, tr = read_csv(res.folder / "trajectory.csv")
    k = np.minimum(np.floor(column(th, tr, "t") / ts + 1e-9).astype(int), n - 1)
    for i in range(5):
        np.testing.assert_array_equal(column(th, tr, f"phi_dot_{i + 1}"), data[k, i + 1])


@pytest.mark.parametrize("name", PATH_SCENARIOS)
def test_ode_reconstruction_matches_the_exact_arc_one(bundled, name):
    meta = json.loads((bundled[name].folder / "meta.json").read_text(encoding="utf-8"))
    rep = meta["path"]
    assert rep["samples"] == bundled[name].scenario.path.t.size
    ode, exact = rep["reconstruction_ode"], rep["reconstruction_exact"]
    for k in ("max_position", "rms_position", "final_position"):
        assert abs(ode[k] - exact[k]) <= 1e-6, (k, ode[k], exact[k])
    assert ode["max_heading"] < 1e-9 and exact["max_heading"] < 1e-9
    if name == "p2_omni5_line":  # eq. 13 drifts sideways by 0.33 m (paths.py docstring)
        assert 0.32 < exact["max_position"] < 0.34
    if name == "p2_omni5_line_arc":  # the arc rule is exact
        assert exact["max_position"] < 1e-12 and ode["max_position"] < 1e-8


# -- whole or nothing ------------------------------------------------------------------------
def test_png_writer_failing_midway_leaves_no_partial_file(bundled, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    scn = load_scenario(p1_variant(tmp_path, "p1_png", output='plots = ["path"]\n'
                                   'animation = false'))
    folder = tmp_path / "out" / "p1_png"
    folder.mkdir(parents=True)
    (folder / "path.png").write_bytes(b"old")  # a previous run's file stays as it was

    def broken_savefig(self, fname, *args, **kwargs):
        fname.write(PNG_MAGIC + b"partial")
        raise RuntimeError("renderer crashed midway")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    # a figure that fails costs only itself (issue 26): the run's other files replace the
    # previous ones, meta.json says what failed, and no partial PNG is anywhere
    res = run_scenario(scn, tmp_path / "out")
    assert not res.ok
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "failed"
    assert [(f["stage"], f["error"]) for f in meta["report_failures"]] == [
        ("the plot path.png", "RuntimeError: renderer crashed midway")]
    # path.png was no run's file (no manifest listed it): carried over as it was, untouched
    assert (folder / "path.png").read_bytes() == b"old"
    assert "path.png" not in meta["files"]
    assert {"trajectory.csv", "meta.json"} <= {p.name for p in folder.iterdir()}
    assert leftovers(folder) == []
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["p1_png"]


def test_gif_writer_failing_midway_leaves_no_partial_file(bundled, tmp_path, monkeypatch):
    from PIL import Image

    scn = load_scenario(p1_variant(tmp_path, "p1_gif", output="plots = []\nmax_frames = 4"))

    def broken_save(self, fp, *args, **kwargs):
        fp.write(b"GIF89a partial")
        raise OSError("encoder crashed midway")

    folder = tmp_path / "out" / "p1_gif"
    folder.mkdir(parents=True)
    (folder / "trajectory.csv").write_bytes(b"previous")  # a previous run's results
    (folder / "meta.json").write_text('{"files": ["trajectory.csv", "meta.json"]}')
    monkeypatch.setattr(Image.Image, "save", broken_save)
    # the animation that fails costs only itself (issue 26): the simulation's files replace
    # the previous ones, meta.json says what failed, and no partial GIF is anywhere
    res = run_scenario(scn, tmp_path / "out")
    assert not res.ok
    meta = json.loads((folder / "meta.json").read_text())
    assert [(f["stage"], f["error"]) for f in meta["report_failures"]] == [
        ("the animation (animation.gif)", "OSError: encoder crashed midway")]
    assert sorted(p.name for p in folder.iterdir()) == ["meta.json", "scenario",
                                                        "trajectory.csv"]
    assert (folder / "trajectory.csv").read_bytes() != b"previous"
    assert leftovers(folder) == []
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["p1_gif"]


def test_disk_full_while_writing_leaves_no_partial_file(bundled, tmp_path, monkeypatch):
    """The writes themselves fail halfway (as on a full disk): nothing at the target path."""
    import os

    scn = load_scenario(p1_variant(tmp_path, "p1_full", output="plots = []\nanimation = false"))
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()
            return False

        def write(self, data):
            self.f.write(data[: len(data) // 2])
            self.f.flush()
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: HalfWriter(
        real_fdopen(fd, *a, **k)))
    with pytest.raises(OSError, match="No space left"):
        run_scenario(scn, tmp_path / "out")
    monkeypatch.setattr(os, "fdopen", real_fdopen)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == []


# -- reruns: the folder is replaced whole ----------------------------------------------------
def dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_rerun_replaces_the_previous_results_and_cleans_up_killed_runs(bundled, tmp_path):
    """A complete rerun swaps its folder in for the previous one: the files the previous run
    listed go (also one this run does not write), a file it did not write stays; what runs
    killed earlier left behind is cleaned up (a staging folder removed, an ``old`` folder whose
    swap was cut short merged), a live run's staging folder is left alone."""
    import os

    scn = load_scenario(p1_variant(tmp_path, "p1_re", output="plots = []\nanimation = false"))
    out = tmp_path / "out"
    folder = out / "p1_re"
    folder.mkdir(parents=True)
    (folder / "trajectory.csv").write_text("previous")
    (folder / "animation.gif").write_bytes(b"GIF89a previous")
    (folder / "notes.txt").write_text("mine")
    (folder / "meta.json").write_text(json.dumps(
        {"files": ["trajectory.csv", "animation.gif", "meta.json"]}))
    dead = dead_pid()
    killed_partial = out / f".p1_re.partial-{dead}-abc123"
    killed_partial.mkdir()
    (killed_partial / "trajectory.csv").write_text("half")
    killed_old = out / f".p1_re.old-{dead}-0f0f"
    killed_old.mkdir()
    (killed_old / "meta.json").write_text(json.dumps({"files": ["meta.json"]}))
    (killed_old / "older_notes.txt").write_text("mine too")
    live = out / f".p1_re.partial-{os.getppid()}-live"   # a run still going
    live.mkdir()
    other = out / f".p1_other.partial-{dead}-abc"          # another scenario's business
    other.mkdir()

    res = run_scenario(scn, out)
    assert res.ok and res.folder == folder
    assert sorted(p.name for p in out.iterdir()) == sorted([live.name, other.name, "p1_re"])
    assert sorted(json.loads((folder / "meta.json").read_text())["files"]) == [
        "meta.json", "scenario", "trajectory.csv"]
    assert sorted(p.name for p in folder.iterdir()) == ["meta.json", "notes.txt",
                                                        "older_notes.txt", "scenario",
                                                        "trajectory.csv"]
    assert (folder / "notes.txt").read_text() == "mine"
    assert (folder / "trajectory.csv").read_text() != "previous"
    assert all(f.parent == folder and f.exists() for f in res.files)


def test_a_killed_swap_is_put_back_before_the_next_run(bundled, tmp_path):
    """Killed between the two renames of a swap: ``<name>/`` is missing and the previous
    results are in the ``old`` folder. The next run puts them back first, so a file they hold
    that no run wrote survives the new run."""
    scn = load_scenario(p1_variant(tmp_path, "p1_swap", output="plots = []\nanimation = false"))
    out = tmp_path / "out"
    old = out / f".p1_swap.old-{dead_pid()}-1a2b"
    old.mkdir(parents=True)
    (old / "trajectory.csv").write_text("previous")
    (old / "notes.txt").write_text("mine")
    (old / "meta.json").write_text(json.dumps({"files": ["trajectory.csv", "meta.json"]}))
    run_scenario(scn, out)
    assert sorted(p.name for p in out.iterdir()) == ["p1_swap"]
    assert sorted(p.name for p in (out / "p1_swap").iterdir()) == ["meta.json", "notes.txt",
                                                                  "scenario",
                                                                  "trajectory.csv"]


@pytest.mark.parametrize("case", ["staging name", "out is a file", "name is a file"])
def test_output_folder_that_cannot_be_written_is_bad_input_before_running(tmp_path, case):
    from wmrsim.errors import InputError

    name = ".p1.partial-12-abc" if case == "staging name" else "p1_bad"
    scn = load_scenario(p1_variant(tmp_path, name, output="plots = []\nanimation = false"))
    out = tmp_path / "out"
    if case == "out is a file":
        out.write_text("a file")
    elif case == "name is a file":
        out.mkdir()
        (out / name).write_text("a file")
    with pytest.raises(InputError, match="staging|not a folder|a file is in the way"):
        run_scenario(scn, out)
    if case == "staging name":
        assert not out.exists()
    elif case == "name is a file":
        assert sorted(p.name for p in out.iterdir()) == [name]


# -- a failing simulation --------------------------------------------------------------------
def test_diverging_simulation_writes_what_it_computed(bundled, tmp_path):
    """beta_s ramps to exactly pi/2 at t = 3 s and stays there: tan(pi/2) ≈ 1.6e16."""
    scn = load_scenario(p1_variant(tmp_path, "p1_diverge", beta=DIVERGING_BETA,
                                   output="plots = []"))
    res = run_scenario(scn, tmp_path / "out", animation=False)
    assert not res.ok and res.trajectory.status == "failed"
    folder = tmp_path / "out" / "p1_diverge"
    meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    assert meta["status"] == "failed"
    # the solver either steps into the blow-up (non-finite state) or stalls at the tan
    # singularity (too many steps); both are failures with a message
    assert meta["message"] and meta["message"] == res.trajectory.message
    assert sorted(meta["files"]) == ["meta.json", "scenario", "trajectory.csv"]
    header, data = read_csv(folder / "trajectory.csv")
    t = column(header, data, "t")
    assert np.all(np.isfinite(data[:, : 1 + 3]))  # t and the states kept are finite
    assert 2.0 < t[-1] <= 3.0  # everything before the blow-up is kept, nothing after
    np.testing.assert_array_equal(t, res.trajectory.t)
