"""``wmrsim estimate`` end to end: a simulated run (truth known), a CSV log (no truth), a filter
whose model is wrong and whose process noise is far too small (exit 1, the check named), and
bad logs (exit 2, the file named)."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from wmrsim.cli import main
from wmrsim.inputs.logs import read_log

ROOT = Path(__file__).resolve().parents[2]
EST = ROOT / "scenarios" / "estimation"

UNICYCLE = """
name = "uni"
model = "unicycle"
[inputs]
v = 1.0
omega = { table = [[0, 0.3], [2, -0.3], [4, 0.3]], interp = "linear" }
[simulation]
t_end = 4
rtol = 1e-9
atol = 1e-11
[sensors.gnss]
type = "gnss"
rate_hz = 10
sigma = 0.1
dropout = 0.2
seed = 1
[sensors.gyro]
type = "gyro"
rate_hz = 50
noise_density = 0.005
seed = 2
[estimator]
method = "ekf"
dt_max = 0.02
gate = 0.999
seed = 3
[estimator.P0]
x = 0.1
y = 0.1
theta = 0.05
[estimator.input_sigma]
v = 0.02
omega = 0.01
"""


@pytest.fixture(scope="module")
def unicycle_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("uni")
    f = d / "uni.toml"
    f.write_text(UNICYCLE)
    code = main(["estimate", str(f), "--out", str(d / "out"), "-q"])
    return code, d / "out" / "uni_estimate"


def test_a_simulated_run_is_consistent_and_writes_its_files(unicycle_run):
    code, folder = unicycle_run
    assert code == 0
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["verdict"] == "consistent" and meta["reasons"] == []
    assert meta["method"] == "ekf" and meta["data"] == "simulated" and meta["truth_known"]
    assert set(meta["files"]) == {"estimate.csv", "innovations.csv", "estimate.png",
                                  "error.png", "nis.png", "nees.png", "meta.json"}
    for f in meta["files"]:
        assert (folder / f).stat().st_size > 0, f
    c = meta["consistency"]
    assert c["level"] == 0.95 and c["check_level"] == pytest.approx(1 - 0.05 / 5)
    for name in ("gnss", "gyro"):
        s = c["sensors"][name]
        lo, hi = s["band"]
        assert lo <= s["mean_nis"] <= hi and s["inside"] is True
    assert meta["gate"]["gnss"]["dof"] == 2 and meta["gate"]["gyro"]["dof"] == 1
    assert meta["gate"]["gnss"]["threshold"] == pytest.approx(13.815510557964274)
    assert c["nees"]["mean"] > 0 and c["nees"]["effective"] <= c["nees"]["epochs"]
    assert c["nees"]["verdict_inside"] is True and c["nees"]["dof"] == 3
    # the GNSS stream lost about a fifth of its 41 fixes; every fix kept is an update or gated
    assert meta["streams"]["gnss"]["rows"] == c["sensors"]["gnss"]["updates"] + \
        c["sensors"]["gnss"]["gated"] < 41


def test_the_estimate_file_holds_mean_std_truth_and_error(unicycle_run):
    _, folder = unicycle_run
    log = read_log(folder / "estimate.csv")
    assert log.names[:6] == ("x", "y", "theta", "std_x", "std_y", "std_theta")
    assert log.units[:3] == ("m", "m", "rad")
    assert log.t[0] == 0 and log.t[-1] == pytest.approx(4.0) and np.all(np.diff(log.t) <= 0.02
                                                                          + 1e-12)
    for n in ("x", "y", "theta"):
        err = log[n] - log[f"true_{n}"]
        if n == "theta":
            err = np.pi - np.mod(np.pi - err, 2 * np.pi)
        assert np.allclose(err, log[f"err_{n}"], atol=1e-12)
        assert np.all(log[f"std_{n}"] > 0)
    # the truth at t = 0 is the scenario's initial state; the filter started from a draw
    assert log["true_x"][0] == 0 and log["x"][0] != 0


def test_innovations_file_has_one_row_per_sample(unicycle_run):
    _, folder = unicycle_run
    meta = json.loads((folder / "meta.json").read_text())
    with open(folder / "innovations.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["t [s]", "sensor", "block", "nis", "gated", "nu_x", "nu_y",
                             "nu_omega_z"]
    for name in ("gnss", "gyro"):
        mine = [r for r in rows if r["sensor"] == name]
        s = meta["consistency"]["sensors"][name]
        assert len(mine) == s["updates"] + s["gated"]
        used = [float(r["nis"]) for r in mine if r["gated"] == "0"]
        assert np.mean(used) == pytest.approx(s["mean_nis"], rel=1e-12)
    times = [float(r["t [s]"]) for r in rows]
    assert times == sorted(times)


def test_a_csv_log_is_filtered_and_smoothed(tmp_path, capsys):
    code = main(["estimate", str(EST / "diffdrive_encoders_gnss.toml"), "--data",
                 str(EST / "diffdrive_log"), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    folder = tmp_path / "diffdrive_encoders_gnss_estimate"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["method"] == "ekf+rts" and meta["verdict"] == "consistent"
    assert meta["data"] == str(EST / "diffdrive_log") and not meta["truth_known"]
    assert "nees" not in meta["consistency"] and not (folder / "nees.png").exists()
    assert meta["odometry"]["inputs"] == ["phi_dot_R", "phi_dot_L"]
    assert meta["streams"] == {"gnss": {"kind": "gnss", "rows": 95},
                               "wheels": {"kind": "encoders", "rows": 1001}}
    log = read_log(folder / "estimate.csv")
    assert "true_x" not in log.names
    assert "gnss: mean NIS" in out and "ekf+rts consistent" in out


def test_a_wrong_model_with_too_little_process_noise_exits_1_naming_the_check(tmp_path,
                                                                               capsys):
    text = (EST / "diffdrive_encoders_gnss.toml").read_text()
    text = text.replace('robot = "../robots/diffdrive.toml"',
                        f'robot = "{EST.parent / "robots" / "diffdrive.toml"}"')
    text = text.replace("phi_dot_R = 0.2\nphi_dot_L = 0.2", "phi_dot_R = 0.005\n"
                        "phi_dot_L = 0.005")
    text += '\n[estimator.params]\n"r[R]" = 0.084\n'   # the filter's right wheel 5 % large
    f = tmp_path / "wrong.toml"
    f.write_text(text)
    code = main(["estimate", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1, err
    # one sensor (NIS, whiteness) and the NEES: each check at 1 − 0.05/3
    assert "the ekf+rts is inconsistent: gnss: mean NIS" in err and "is above its 98.33 % " \
        "band" in err, err
    meta = json.loads((tmp_path / "out" / "diffdrive_encoders_gnss_estimate" / "meta.json")
                      .read_text())
    assert meta["verdict"] == "inconsistent" and meta["reasons"][0].startswith("gnss: ")


def test_a_log_folder_without_a_sensor_file_exits_2(tmp_path, capsys):
    logs = tmp_path / "log"
    logs.mkdir()
    shutil.copy(EST / "diffdrive_log" / "wheels.csv", logs / "wheels.csv")
    code = main(["estimate", str(EST / "diffdrive_encoders_gnss.toml"), "--data", str(logs),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{logs}: no file gnss.csv for the sensor 'gnss' (the folder has wheels.csv)" in err
    assert not (tmp_path / "out").exists()


def test_a_bad_log_names_the_file_line_and_column(tmp_path, capsys):
    logs = tmp_path / "log"
    shutil.copytree(EST / "diffdrive_log", logs)
    lines = (logs / "gnss.csv").read_text().splitlines()
    lines[5] = lines[5].split(",")[0] + ", nan, 0.1"
    (logs / "gnss.csv").write_text("\n".join(lines) + "\n")
    code = main(["estimate", str(EST / "diffdrive_encoders_gnss.toml"), "--data", str(logs),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{logs / 'gnss.csv'}: line 6 (row 3), column 'x'" in err and "not a finite" in err


def test_a_scenario_without_an_estimator_exits_2(tmp_path, capsys):
    f = tmp_path / "plain.toml"
    f.write_text(UNICYCLE.split("[estimator]")[0])
    assert main(["estimate", str(f), "--out", str(tmp_path / "out")]) == 2
    assert "no [estimator] table" in capsys.readouterr().err


@pytest.mark.slow
def test_a_runs_sensor_folder_is_a_log(tmp_path, capsys):
    """``wmrsim run`` writes sensors/<name>.csv; ``wmrsim estimate --data`` reads that folder
    (its plain headers read in the sensors' units, and said so)."""
    scn = EST / "skid_steer_gyro_gnss.toml"
    assert main(["run", str(scn), "--out", str(tmp_path), "--no-animation", "-q"]) == 0
    folder = tmp_path / "skid_steer_gyro_gnss" / "sensors"
    code = main(["estimate", str(scn), "--data", str(folder), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    meta = json.loads((tmp_path / "skid_steer_gyro_gnss_estimate" / "meta.json").read_text())
    assert meta["verdict"] == "consistent" and not meta["truth_known"]
    assert any("column 'omega_z' has no unit; read as rad/s" in n
               for n in meta["assumed_units"])
    assert "note: " in out


@pytest.mark.slow
def test_a_collapsed_particle_cloud_fails_on_its_nees(tmp_path, capsys):
    """A particle filter with little input noise: resampling leaves copies of few particles,
    the cloud's covariance is far too small — the NIS (dominated by the sensors' own noise)
    stays in its bands, the NEES is far above even one epoch's χ²₃ band: exit 1, named."""
    f = tmp_path / "uni.toml"
    f.write_text(UNICYCLE.replace('method = "ekf"', 'method = "pf"\nparticles = 2000'))
    code = main(["estimate", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1, err
    meta = json.loads((tmp_path / "out" / "uni_estimate" / "meta.json").read_text())
    n = meta["consistency"]["nees"]
    assert meta["method"] == "pf" and n["verdict_inside"] is False
    # two sensors (NIS, whiteness each) and the NEES: each check at 1 − 0.05/5 = 99 %
    assert meta["consistency"]["check_level"] == pytest.approx(0.99)
    assert n["verdict_band"] == pytest.approx([chi2.ppf(0.005, 3), chi2.ppf(0.995, 3)])
    assert n["mean"] > n["verdict_band"][1]
    assert all(s["inside"] for s in meta["consistency"]["sensors"].values())
    assert "the pf is inconsistent: NEES: mean" in err and "above even one epoch's 99 % band" \
        in err, err


@pytest.mark.slow
def test_a_rosbag2_recording_gives_the_estimate_its_csv_files_give(tmp_path, capsys):
    """``wmrsim run`` → ``wmrsim export --to rosbag2`` → ``wmrsim estimate --data BAG``: the
    sensors' topics (PoseWithCovarianceStamped, JointState), each at its own stamps, give the
    estimate the run's sensors/*.csv give."""
    pytest.importorskip("rosbags")
    scn = EST / "diffdrive_encoders_gnss.toml"
    assert main(["run", str(scn), "--out", str(tmp_path), "--no-animation", "-q"]) == 0
    run = tmp_path / "diffdrive_encoders_gnss"
    assert main(["export", str(run), "--to", "rosbag2", "--out", str(tmp_path / "bag"),
                 "-q"]) == 0
    est = {}
    for name, data in (("bag", tmp_path / "bag"), ("csv", run / "sensors")):
        assert main(["estimate", str(scn), "--data", str(data), "--out",
                     str(tmp_path / name), "-q"]) == 0, capsys.readouterr().err
        folder = tmp_path / name / "diffdrive_encoders_gnss_estimate"
        est[name] = read_log(folder / "estimate.csv")
        meta = json.loads((folder / "meta.json").read_text())
        assert meta["verdict"] == "consistent" and meta["data"] == str(data)
        assert meta["streams"]["gnss"]["rows"] > 80 and meta["streams"]["wheels"]["rows"] == 1001
    assert np.array_equal(est["bag"].t, est["csv"].t)
    assert np.allclose(est["bag"].data, est["csv"].data, rtol=0, atol=1e-9)


def test_a_recording_without_the_sensors_topic_exits_2(tmp_path, capsys):
    pytest.importorskip("rosbags")
    bag = tmp_path / "empty.mcap"
    bag.write_bytes(b"")
    code = main(["estimate", str(EST / "diffdrive_encoders_gnss.toml"), "--data", str(bag),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and str(bag) in err, err


@pytest.mark.slow
def test_an_augmented_wheel_radius_is_recovered_from_the_log(tmp_path):
    """The bundled log's robot has a right wheel of 0.0802 m (make_logs.py), its table says
    0.08 m: with ``r[0]`` augmented (prior std 2 mm) the smoothed estimate finds 0.0802 m
    within three of its standard deviations, and knows it to better than 0.5 mm."""
    text = (EST / "diffdrive_encoders_gnss.toml").read_text().replace(
        'robot = "../robots/diffdrive.toml"', f'robot = "{ROOT / "scenarios" / "robots"}'
        '/diffdrive.toml"')
    f = tmp_path / "aug.toml"
    f.write_text(text + '\n[estimator.augment]\n"r[0]" = 0.002\n')
    code = main(["estimate", str(f), "--data", str(EST / "diffdrive_log"), "--out",
                 str(tmp_path / "out"), "-q"])
    assert code == 0
    log = read_log(tmp_path / "out" / "diffdrive_encoders_gnss_estimate" / "estimate.csv")
    assert log.unit("r(0)") == "m"                     # r[0]: brackets hold a header's unit
    r, s = log["r(0)"][-1], log["std_r(0)"][-1]
    assert s < 5e-4 and abs(r - 0.0802) < 3 * s, (r, s)


def test_an_augmented_parameter_named_by_its_wheel_is_refused_at_load(tmp_path, capsys):
    text = (EST / "diffdrive_encoders_gnss.toml").read_text().replace(
        'robot = "../robots/diffdrive.toml"', f'robot = "{ROOT / "scenarios" / "robots"}'
        '/diffdrive.toml"')
    f = tmp_path / "aug.toml"
    f.write_text(text + '\n[estimator.augment]\n"r[R]" = 0.002\n')
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"{f}: estimator.augment: 'r[R]' is not a parameter name" in err
    assert "a wheel by its row in the table: \"r[0]\"" in err


def _dd_with(tmp_path, extra_estimator: str) -> Path:
    text = (EST / "diffdrive_encoders_gnss.toml").read_text()
    text = text.replace('robot = "../robots/diffdrive.toml"',
                        f'robot = "{EST.parent / "robots" / "diffdrive.toml"}"')
    text = text.replace("[estimator]\n", "[estimator]\n" + extra_estimator + "\n", 1)
    f = tmp_path / "tuned.toml"
    f.write_text(text)
    return f


@pytest.mark.slow
def test_a_tuned_gnss_sigma_comes_with_its_interval(tmp_path, capsys):
    """tune = ["sigma.gnss"] on the bundled log: the likelihood rises, the tuned σ (the log's
    GNSS is σ = 0.2 m, make_logs.py) is inside its interval, which excludes a value half as
    large; the filter runs with it."""
    f = _dd_with(tmp_path, 'tune = ["sigma.gnss"]')
    code = main(["estimate", str(f), "--data", str(EST / "diffdrive_log"), "--out",
                 str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 0, out
    meta = json.loads((tmp_path / "out" / "diffdrive_encoders_gnss_estimate" / "meta.json")
                      .read_text())
    tn = meta["tuning"]
    assert tn["converged"] and tn["loglik"] > tn["loglik_start"]
    g = tn["values"]["sigma.gnss"]
    assert g["determined"] and g["low"] < 0.2 < g["high"] and g["low"] > 0.1
    assert meta["loglik"] == pytest.approx(tn["loglik"], rel=1e-9)
    assert "sigma.gnss: 0.2 →" in out


@pytest.mark.parametrize("tune, words", [
    ('tune = ["sigma.gps"]', "'gps' is not a sensor the filter updates on"),
    ('tune = ["input_sigma.phi_dot_X"]', "is not an input of the wheeled model"),
    ('tune = ["state_density.theta"]', "must be > 0"),
    ('tune = ["noise.gnss"]', "is not a noise quantity"),
])
def test_a_bad_tune_entry_is_refused_at_load(tmp_path, capsys, tune, words):
    f = _dd_with(tmp_path, tune)
    code = main(["validate", str(f)])
    err = capsys.readouterr().err
    assert code == 2 and words in err and "estimator.tune" in err, err
