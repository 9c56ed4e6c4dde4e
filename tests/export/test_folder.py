"""``wmrsim export``: run and sweep folders read back and exported; bad input is exit 2."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmrsim._files import write_json
from wmrsim.cli import main
from wmrsim.errors import InputError
from wmrsim.export import read_run, read_sweep

ROOT = Path(__file__).resolve().parents[2]


def run_folder(tmp_path: Path, traj, *, groups: bool = True) -> Path:
    """A run folder as ``wmrsim run`` writes it: trajectory.csv and the meta.json keys that
    come from the trajectory (scenario/run.py)."""
    f = tmp_path / "run"
    f.mkdir()
    traj.to_csv(f / "trajectory.csv")
    s = traj.summary()
    meta = {"model": traj.model, "params": traj.params, "stats": traj.stats,
            "status": traj.status, "message": traj.message, "columns": s["columns"]}
    if groups:
        meta["column_groups"] = s["column_groups"]
    write_json(f / "meta.json", meta)
    return f


def cli(capsys, *argv):
    rc = main(list(map(str, argv)))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_read_run_gives_the_trajectory_back_exactly(tmp_path, bicycle):
    back, notes = read_run(run_folder(tmp_path, bicycle))
    assert notes == []
    for k in ("t", "x", "u", "derived"):
        assert np.array_equal(getattr(back, k), getattr(bicycle, k))
    assert back.names == bicycle.names and back.units == bicycle.units
    assert (back.model, back.params, back.status) == ("bicycle", bicycle.params, "success")
    (tmp_path / "o").mkdir()
    old, notes = read_run(run_folder(tmp_path / "o", bicycle, groups=False))
    assert old.state_names == bicycle.names and "column_groups" in notes[0]


def test_cli_exports_a_run_to_mcap_and_rosbag2(tmp_path, capsys, bicycle):
    pytest.importorskip("mcap")
    pytest.importorskip("rosbags")
    f = run_folder(tmp_path, bicycle)
    rc, out, err = cli(capsys, "export", f, "--to", "mcap", "--start-time", "12.5")
    assert rc == 0 and err == ""
    assert f"{f / 'trajectory.mcap'}: mcap, {4 * 121 + 1 + 3 * 121} messages" in out
    rc, out, _ = cli(capsys, "export", f, "--to", "rosbag2", "--storage", "mcap", "--out",
                     tmp_path / "bag", "--json")
    rep = json.loads(out)
    assert rc == 0 and rep["storage"] == "mcap" and rep["messages"]["/odom"] == 121
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


@pytest.mark.parametrize("argv, where", [
    (["--to", "netcdf", "--storage", "mcap"], "--storage"),
    (["--to", "netcdf", "--start-time", "1"], "--start-time"),
    (["--to", "mcap", "--start-time", "-3"], "start"),
    (["--to", "mcap", "--start-time", "noon"], "start"),
])
def test_cli_bad_options_are_exit_2(tmp_path, capsys, bicycle, argv, where):
    f = run_folder(tmp_path, bicycle)
    rc, out, err = cli(capsys, "export", f, *argv)
    assert rc == 2 and where in err and "Traceback" not in err
    assert sorted(p.name for p in f.iterdir()) == ["meta.json", "trajectory.csv"]


def test_cli_bad_folders_are_exit_2(tmp_path, capsys):
    rc, _, err = cli(capsys, "export", tmp_path / "nothing", "--to", "mcap")
    assert rc == 2 and "not found" in err
    (tmp_path / "empty").mkdir()
    rc, _, err = cli(capsys, "export", tmp_path / "empty", "--to", "mcap")
    assert rc == 2 and "neither meta.json" in err
    f = tmp_path / "broken"
    f.mkdir()
    (f / "meta.json").write_text('{"columns": {"t": "s", "x": "m"}}')
    (f / "trajectory.csv").write_text("t,x\n0.0,1.0\n0.1,oops\n")
    rc, _, err = cli(capsys, "export", f, "--to", "mcap")
    assert rc == 2 and "trajectory.csv" in err and "not a number" in err


def test_cli_missing_extra_is_exit_2_with_the_pip_command(tmp_path, capsys, bicycle,
                                                          monkeypatch):
    import importlib

    real = importlib.import_module

    def no_mcap(name, *a, **k):
        if name.startswith("mcap"):
            raise ImportError(f"No module named {name!r}")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", no_mcap)
    rc, _, err = cli(capsys, "export", run_folder(tmp_path, bicycle), "--to", "mcap")
    assert rc == 2 and "pip install 'wmrsim[ros]'" in err


def sweep_folder(tmp_path: Path, k=3, n=5, n_t=11) -> Path:
    """A sweep folder with the arrays and summary keys scenario/sweep_run.py writes."""
    f = tmp_path / "s_sweep"
    f.mkdir()
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, n_t)
    data = dict(t=t, x=rng.normal(size=(k, n_t, 3)), u=rng.normal(size=(k, n_t, 2)),
                derived=np.zeros((k, n_t, 0)), status=np.array(["success"] * k),
                state_names=np.array(["x", "y", "theta"]), input_names=np.array(["v", "omega"]),
                derived_names=np.array([], dtype=str), state_units=np.array(["m", "m", "rad"]),
                input_units=np.array(["m/s", "rad/s"]), derived_units=np.array([], dtype=str),
                final_columns=np.array(["x", "y", "theta"]), finals=rng.normal(size=(n, 3)),
                final_status=np.array(["success"] * (n - 1) + ["event"]),
                final_event=np.array([""] * (n - 1) + ["jackknife"]), t_end=np.ones(n),
                sample_names=np.array(["params.d", "initial.theta"]),
                samples=rng.normal(size=(n, 2)))
    np.savez_compressed(f / "trajectories.npz", **data)
    write_json(f / "summary.json", {
        "scenario": "s", "model": "unicycle", "samples": n, "seed": 0, "solver": "dopri5",
        "counts": {"success": n - 1, "event": 1, "failed": 0},
        "final": {"x": {"unit": "m"}}, "sampled": {"params.d": {"unit": "m"},
                                                   "initial.theta": {"unit": "rad"}}})
    return f, data


def test_a_sweep_folder_to_netcdf_keeps_units_and_sampled_values(tmp_path, capsys, bicycle):
    f, data = sweep_folder(tmp_path)
    ds = read_sweep(f)
    assert ds["x"].dims == ("robot", "time") and ds["x"].attrs["units"] == "m"
    assert ds["omega"].attrs["units"] == "rad/s"
    assert np.array_equal(ds["params.d"].values, data["samples"][:3, 0])
    assert ds["params.d"].attrs["units"] == "m"
    assert np.array_equal(ds["sampled.initial.theta"].values, data["samples"][:, 1])
    assert list(ds["final_event"].values)[-1] == "jackknife"
    assert ds.attrs["model"] == "unicycle"
    from wmrsim.scenario.sweep_run import kept_dataset

    with np.load(f / "trajectories.npz") as z:
        kept = kept_dataset(z)
    assert kept["theta"].attrs["units"] == "rad" and kept["v"].attrs["units"] == "m/s"
    rc, out, err = cli(capsys, "export", f, "--to", "mcap", "--frame-prefix", "a/")
    assert rc == 2 and "--frame-prefix" in err
    import wmrsim.export.netcdf as N

    xr = pytest.importorskip("xarray")
    N.to_netcdf(ds, tmp_path / "s.nc", format="NETCDF3_64BIT")
    with xr.open_dataset(tmp_path / "s.nc", engine="scipy") as back:
        xr.testing.assert_identical(back.load(), ds)
    with pytest.raises(InputError, match="not a sweep"):
        read_sweep(run_folder(tmp_path, bicycle))


@pytest.mark.slow
def test_wmrsim_run_then_export_every_format(tmp_path):
    """The real commands in subprocesses: a bundled scenario run, then exported; the files
    read back hold every sample."""
    pytest.importorskip("mcap")
    pytest.importorskip("rosbags")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    exe = [sys.executable, "-m", "wmrsim.cli"]
    p = subprocess.run(exe + ["run", "scenarios/examples/unicycle_slalom.toml", "--out",
                              str(tmp_path), "--no-animation", "-q"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    f = tmp_path / "unicycle_slalom"
    traj, notes = read_run(f)
    assert notes == [] and traj.input_names == ("v", "omega")
    for to in ("mcap", "rosbag2"):
        p = subprocess.run(exe + ["export", str(f), "--to", to, "--json"], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        rep = json.loads(p.stdout)
        assert rep["messages"]["/tf"] == traj.t.size
    from rosbags.rosbag2 import Reader

    with Reader(f / "rosbag2") as r:
        assert r.message_count == 3 * traj.t.size


@pytest.mark.slow
def test_wheel_frames_of_a_wheel_table_robot_turn_with_its_steering(tmp_path, capsys):
    """Ackermann car driven by body inputs: the front-left wheel frame's heading changes by
    exactly the model's own steer_FL column (mod π: the spin about the axle flips the
    projected x axis), and a scenario edited after the run changes nothing: the folder's
    own data (meta.json's drawing, the copies under scenario/) give the same file."""
    mcap_reader = pytest.importorskip("mcap.reader")
    src = tmp_path / "car.toml"
    text = (ROOT / "scenarios/examples/ackermann_body_inputs.toml").read_text()
    src.write_text(text.replace('"../robots/', f'"{ROOT / "scenarios/robots"}/'))
    assert main(["run", str(src), "--out", str(tmp_path / "out"), "--no-animation", "-q"]) == 0
    f = next((tmp_path / "out").iterdir())
    rc, out, err = cli(capsys, "export", f, "--to", "mcap", "--json")
    rep = json.loads(out)
    assert rc == 0 and {"wheel_FL", "wheel_FR", "wheel_RL", "wheel_RR"} <= set(rep["frames"])
    traj, _ = read_run(f)
    with open(f / "trajectory.mcap", "rb") as fh:
        fl = [json.loads(m.data) for _, c, m in mcap_reader.make_reader(fh).iter_messages()
              if c.topic == "/tf" and json.loads(m.data)["child_frame_id"] == "wheel_FL"]
    assert len(fl) == traj.t.size
    x, y, z, w = np.array([[d["rotation"][k] for k in "xyzw"] for d in fl]).T
    psi = np.arctan2(2 * (x * y + z * w), 1 - 2 * (y * y + z * z))
    st = traj["steer_FL"]
    d = (psi - psi[0]) - (st - st[0])
    assert np.max(np.abs((d + np.pi / 2) % np.pi - np.pi / 2)) < 1e-12
    assert np.ptp(st) > 0.3                        # it does steer
    before = (f / "trajectory.mcap").read_bytes()
    src.write_text(src.read_text().replace('description = "', 'description = "edited: '))
    rc, out, _ = cli(capsys, "export", f, "--to", "mcap", "--json")
    rep = json.loads(out)
    assert rc == 0 and "wheel_FL" in rep["frames"] and rep["notes"] == []
    assert (f / "trajectory.mcap").read_bytes() == before


@pytest.mark.slow
def test_a_real_sweep_exports_to_netcdf(tmp_path, capsys):
    """`wmrsim sweep` of 6 robots, then `wmrsim export --to netcdf`: the kept robots, the
    finals and the sampled noise come back from the file with the sweep's units."""
    xr = pytest.importorskip("xarray")
    assert main(["sweep", str(ROOT / "scenarios/sweeps/unicycle_motion_model.toml"),
                 "--samples", "6", "--out", str(tmp_path), "-q"]) == 0
    f = tmp_path / "unicycle_motion_model_sweep"
    capsys.readouterr()
    ds = read_sweep(f)
    assert ds.sizes["all_robots"] == 6 and ds["x"].attrs["units"] == "m"
    assert ds["omega"].attrs["units"] == "rad/s"
    try:
        import h5py  # noqa: F401
    except ImportError:       # NetCDF-4 needs h5py: the classic format through scipy instead
        import wmrsim.export.netcdf as N

        N.to_netcdf(ds, tmp_path / "s.nc", format="NETCDF3_64BIT")
        engine = "scipy"
    else:
        rc, out, err = cli(capsys, "export", f, "--to", "netcdf", "--out", tmp_path / "s.nc")
        assert rc == 0, err
        engine = "h5netcdf"
    with xr.open_dataset(tmp_path / "s.nc", engine=engine) as back:
        xr.testing.assert_identical(back.load(), ds)
    with np.load(f / "trajectories.npz") as z:
        assert np.array_equal(ds["final.x"].values, z["finals"][:, 0])
    if importlib.util.find_spec("mcap") is not None:
        rc, out, err = cli(capsys, "export", f, "--to", "mcap", "--json")
        assert rc == 0, err
        assert len(json.loads(out)["frames"]) == 6      # keep = 300 > 6 robots: all kept


@pytest.mark.slow
def test_sigterm_during_an_export_leaves_the_previous_file_and_no_temporary(tmp_path,
                                                                          make_bicycle):
    """SIGTERM once the temporary file exists: exit 143, the previous export unchanged, no
    temporary file left."""
    import signal
    import time

    pytest.importorskip("mcap")
    f = run_folder(tmp_path, make_bicycle(n=30_000, t1=300.0))
    previous = b"\x89MCAP0\r\n previous"    # an earlier MCAP (only those are replaced)
    (f / "trajectory.mcap").write_bytes(previous)
    p = subprocess.Popen([sys.executable, "-m", "wmrsim.cli", "export", str(f), "--to", "mcap"],
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(x.name.endswith(".tmp") for x in f.iterdir()):
        assert p.poll() is None and time.monotonic() < deadline, "no temporary file seen"
        time.sleep(0.005)
    p.send_signal(signal.SIGTERM)
    assert p.wait(60) == 143 and "terminated" in p.stderr.read()
    assert sorted(x.name for x in f.iterdir()) == ["meta.json", "trajectory.csv",
                                                    "trajectory.mcap"]
    assert (f / "trajectory.mcap").read_bytes() == previous


def test_a_failed_run_exports_what_it_computed_and_says_so(tmp_path, capsys, bicycle):
    import dataclasses

    pytest.importorskip("mcap")
    failed = dataclasses.replace(bicycle, status="failed", message="step size too small")
    rc, out, _ = cli(capsys, "export", run_folder(tmp_path, failed), "--to", "mcap")
    assert rc == 0 and "note: the run failed (step size too small)" in out


def test_a_sweeps_kept_robots_go_into_one_mcap_file(tmp_path, capsys):
    """Every kept robot on its own frames and topics; poses exact; a robot's samples after it
    stopped (inf) are left out of its frames and counted."""
    reader = pytest.importorskip("mcap.reader")
    f, data = sweep_folder(tmp_path)
    data["x"][2, 7:] = np.inf                     # robot 2 stopped after 7 samples
    np.savez_compressed(f / "trajectories.npz", **data)
    rc, out, err = cli(capsys, "export", f, "--to", "mcap", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["file"] == str(f / "robots.mcap")
    assert rep["frames"] == ["robot_0/base_link", "robot_1/base_link", "robot_2/base_link"]
    assert rep["skipped"] == {"/robot_2/tf": 4}
    with open(f / "robots.mcap", "rb") as fh:
        msgs = [(c.topic, json.loads(m.data), m.log_time)
                for _, c, m in reader.make_reader(fh).iter_messages()]
    for i in range(3):
        tf = [d for topic, d, _ in msgs if topic == f"/robot_{i}/tf"]
        n = 7 if i == 2 else 11
        assert [d["child_frame_id"] for d in tf] == [f"robot_{i}/base_link"] * n
        assert np.array_equal([d["translation"]["x"] for d in tf], data["x"][i, :n, 0])
        states = [d for topic, d, _ in msgs if topic == f"/robot_{i}/states"]
        assert len(states) == 11
    assert [lt for topic, _, lt in msgs if topic == "/robot_0/tf"] == [
        round(v * 10**9) for v in data["t"].tolist()]


def test_a_sweeps_kept_robots_go_into_one_bag(tmp_path, capsys):
    r2 = pytest.importorskip("rosbags.rosbag2")
    typesys = pytest.importorskip("rosbags.typesys")
    ts = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    f, data = sweep_folder(tmp_path)
    rc, out, err = cli(capsys, "export", f, "--to", "rosbag2", "--storage", "mcap", "--json")
    assert rc == 0, err
    assert json.loads(out)["messages"]["/robot_1/odom"] == 11
    with r2.Reader(f / "rosbag2") as r:
        odom = [ts.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages(r.connections)
                if c.topic == "/robot_1/odom"]
    assert {m.child_frame_id for m in odom} == {"robot_1/base_link"}
    assert np.array_equal([m.pose.pose.position.y for m in odom], data["x"][1, :, 1])
    assert np.array_equal([m.twist.twist.linear.x for m in odom], data["u"][1, :, 0])
