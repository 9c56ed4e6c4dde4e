"""The ``[estimator]`` table: every bad value is an InputError naming the file, the key, the
value and what was expected (read strictly, when the scenario is loaded — so ``wmrsim
validate`` and ``wmrsim estimate`` exit 2 before anything is compiled)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from wmrsim.cli import main
from wmrsim.errors import InputError
from wmrsim.scenario.estimator_table import (
    ESTIMATOR_KEYS,
    EstimatorSpec,
    check_estimator,
    read_estimator_table,
)
from wmrsim.scenario.load import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
EST = ROOT / "scenarios" / "estimation"

BASE = {
    "name": "t", "model": "unicycle", "inputs": {"v": 1.0, "omega": 0.2},
    "simulation": {"t_end": 2},
    "sensors": {"gnss": {"type": "gnss", "rate_hz": 5, "sigma": 0.1},
                "gyro": {"type": "gyro", "rate_hz": 20, "noise_density": 0.01}},
    "estimator": {"method": "ekf", "P0": {"x": 0.1, "y": 0.1, "theta": 0.05}},
}


def with_(**changes) -> dict:
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        if v is None:
            d["estimator"].pop(k, None)
        else:
            d["estimator"][k] = v
    return d


def test_defaults_and_a_full_table():
    assert read_estimator_table(None) == EstimatorSpec()
    scn = scenario_from_dict(with_(smoother="rts", sensors=["gnss"], dt_max=0.05, substeps=2,
                                   gate=0.99, level=0.9, state_density={"theta": 1e-4},
                                   input_sigma={"v": 0.05}, x0={"x": 0.5}))
    spec = check_estimator(scn)
    assert spec.method == "ekf" and spec.smoother == "rts" and spec.label == "ekf+rts"
    assert spec.sensors == ("gnss",) and spec.dt_max == 0.05 and spec.substeps == 2
    assert spec.gate == 0.99 and spec.level == 0.9
    assert spec.P0 == {"x": 0.1, "y": 0.1, "theta": 0.05}
    assert spec.state_density == {"theta": 1e-4} and spec.input_sigma == {"v": 0.05}
    assert spec.x0 == {"x": 0.5}


@pytest.mark.parametrize("doc", ["estimation.md", "scenarios.md"])
def test_every_key_is_documented(doc):
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    missing = [k for k in ESTIMATOR_KEYS if f"`{k}`" not in text and f"`[{k}]`" not in text]
    assert not missing, missing


@pytest.mark.parametrize("changes, key, words", [
    ({"method": "kalman"}, "estimator.method", ["'kalman'", "ekf, ukf, pf"]),
    ({"metod": "ekf"}, "estimator", ["unknown key 'metod'", "did you mean 'method'"]),
    ({"smoother": "urts"}, "estimator.smoother", ["'urts'", "\"rts\""]),
    ({"method": "pf", "smoother": "rts"}, "estimator.smoother", ["Gaussian filter"]),
    ({"sensors": ["gnns"]}, "estimator.sensors", ["no sensor 'gnns'", "did you mean 'gnss'",
                                                  "it has gnss, gyro"]),
    ({"sensors": ["gnss", "gnss"]}, "estimator.sensors", ["named twice"]),
    ({"sensors": []}, "estimator.sensors", ["expected a list of sensor names"]),
    ({"dt_max": 0}, "estimator.dt_max", ["0", "expected a value > 0"]),
    ({"dt_max": 1e6}, "estimator.dt_max", ["1e+06", "expected 1e-06 to 1000 s"]),
    ({"substeps": 0}, "estimator.substeps", ["expected an integer from 1 to 1000"]),
    ({"substeps": 1.5}, "estimator.substeps", ["1.5", "expected an integer"]),
    ({"gate": 1.2}, "estimator.gate", ["1.2", "confidence level in (0, 1)"]),
    ({"level": 0}, "estimator.level", ["confidence level in (0, 1)"]),
    ({"particles": 100}, "estimator.particles", ["method = \"pf\""]),
    ({"method": "pf", "particles": 5}, "estimator.particles", ["from 10 to"]),
    ({"seed": -1}, "estimator.seed", ["-1", "expected an integer from 0"]),
    ({"P0": {"x": 0.1, "y": 0.1}}, "estimator.P0", ["no initial standard deviation for theta"]),
    ({"P0": {"x": 0.1, "y": 0.1, "theta": 0}}, "estimator.P0.theta",
     ["theta = 0", "a positive number"]),
    ({"P0": {"x": 0.1, "y": 0.1, "theta": 0.1, "z": 1}}, "estimator.P0.z",
     ["'z' is not a state or augmented parameter of the unicycle model"]),
    ({"x0": {"tehta": 0.1}}, "estimator.x0.tehta", ["not a state", "did you mean 'theta'"]),
    ({"x0": {"x": "inf"}}, "estimator.x0.x", ["x"]),
    ({"state_density": {"x": -1}}, "estimator.state_density.x", ["x = -1", "a number ≥ 0"]),
    ({"state_density": {"v": 1}}, "estimator.state_density.v", ["'v' is not a state"]),
    ({"input_sigma": {"x": 1}}, "estimator.input_sigma.x", ["'x' is not a input", "v, omega"]),
    ({"input_sigma": {"v": [1]}}, "estimator.input_sigma.v", ["[1]", "expected a number"]),
    ({"augment": {"wheelbase": 0.1}}, "estimator.augment", ["unknown parameter 'wheelbase'"]),
    ({"augment_density": {"x_icr": 1e-6}}, "estimator.augment_density.x_icr",
     ["not an augmented parameter"]),
    ({"params": {"nope": 1}}, "estimator.params", ["unknown parameter 'nope'"]),
    ({"odometry": "gyro"}, "estimator.odometry", ["is a Gyro", "encoders"]),
    ({"odometry": "wheels"}, "estimator.odometry", ["no sensor 'wheels'"]),
])
def test_bad_values_name_key_value_and_what_was_expected(changes, key, words):
    with pytest.raises(InputError) as e:
        scenario_from_dict(with_(**changes))
    msg = str(e.value)
    assert e.value.where == key or (e.value.where or "").startswith(key), msg
    for w in words:
        assert w in msg, msg


def test_an_estimator_needs_sensors():
    d = with_()
    d.pop("sensors")
    with pytest.raises(InputError, match=r"estimator: an estimator needs sensors"):
        scenario_from_dict(d)


def test_encoders_are_odometry_not_a_measurement():
    d = copy.deepcopy(BASE)
    d["model"] = "wheeled"
    d["robot"] = str(ROOT / "scenarios" / "robots" / "diffdrive.toml")
    d["inputs"] = {"phi_dot_R": 5.0, "phi_dot_L": 4.0}
    d["sensors"]["wheels"] = {"type": "encoders", "rate_hz": 50, "ticks_per_rev": 1024}
    with pytest.raises(InputError, match=r"estimator.sensors: sensor 'wheels' is wheel "
                       r"encoders"):
        scenario_from_dict(d)
    d["estimator"]["odometry"] = "wheels"
    spec = check_estimator(scenario_from_dict(d))
    assert spec.odometry == "wheels"
    d["estimator"]["sensors"] = ["wheels"]
    with pytest.raises(InputError, match=r"drives the model's inputs"):
        scenario_from_dict(d)


def test_the_file_and_key_are_named_and_validate_exits_2(tmp_path, capsys):
    text = (EST / "skid_steer_gyro_gnss.toml").read_text()
    assert "\ngate = 0.999\n" in text
    f = tmp_path / "bad.toml"
    f.write_text(text.replace("\ngate = 0.999\n", "\ngate = 2\n"))
    with pytest.raises(InputError) as e:
        load_scenario(f)
    assert str(e.value).startswith(f"{f}: estimator.gate: 2"), str(e.value)
    assert main(["validate", str(f)]) == 2
    assert "estimator.gate" in capsys.readouterr().err
    assert main(["estimate", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{f}: estimator.gate: 2: expected a confidence level in (0, 1)" in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("path", sorted(EST.glob("*.toml")), ids=lambda p: p.stem)
def test_the_bundled_estimation_scenarios_load(path):
    scn = load_scenario(path)
    spec = check_estimator(scn)
    assert spec.P0 and set(spec.P0) >= set(scn.model.state_names)
