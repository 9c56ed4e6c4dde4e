"""The ``[sensors]`` table: strict reading (every error names the file, the key, the value and
what was expected), and ``wmrsim run`` writing the streams — the same numbers as
``simulate_sensors``, ``trajectory.csv`` byte for byte the run without sensors, and a run that
stops early keeping its streams up to its end."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario import load_scenario, scenario_from_dict
from wmrsim.scenario.files import read_toml
from wmrsim.scenario.run import run_scenario
from wmrsim.sensors import Encoders, Gnss, Gyro, Lidar, RangeBearing, simulate_sensors
from wmrsim.sensors.stream import read_stream_csv

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "scenarios" / "examples" / "diffdrive_sensors.toml"


def _unicycle(sensors, t_end=4.0):
    return {"name": "u", "model": "unicycle", "inputs": {"v": 0.8, "omega": 0.3},
            "simulation": {"t_end": t_end, "dt_out": 0.1}, "output": {"plots": []},
            "sensors": sensors}


def _toml(v) -> str:
    """A value as TOML (inline tables; strings, numbers and lists as JSON writes them)."""
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(v)


def test_the_bundled_example_reads_into_its_devices():
    scn = load_scenario(EXAMPLE)
    assert list(scn.sensors) == ["wheels", "gyro", "gps", "camera", "scan"]
    assert scn.sensors["wheels"] == Encoders(rate_hz=50.0, ticks_per_rev=2048, seed=1,
                                             name="wheels")
    assert isinstance(scn.sensors["gyro"], Gyro) and scn.sensors["gyro"].noise_density == 2e-3
    gps = scn.sensors["gps"]
    assert isinstance(gps, Gnss) and gps.dropout == 0.2 and gps.mount == (0.1, 0.0)
    cam = scn.sensors["camera"]
    assert isinstance(cam, RangeBearing) and cam.fov == pytest.approx(2 * math.pi / 3)
    assert isinstance(scn.sensors["scan"], Lidar) and scn.sensors["scan"].segments.shape == (8, 4)
    assert load_scenario(ROOT / "scenarios" / "examples" / "diffdrive_wheels.toml").sensors == {}


@pytest.mark.parametrize("sensors, key, words", [
    ({"gps": {"type": "gnns", "rate_hz": 5, "sigma": 1}}, "sensors.gps.type",
     "did you mean 'gnss'"),
    ({"gps": {"type": "gnss", "rate_hz": 5, "sigmaa": 1}}, "sensors.gps (a gnss)",
     "did you mean 'sigma'"),
    ({"gps": {"type": "gnss", "sigma": 1}}, "sensors.gps", "missing key 'rate_hz'"),
    ({"gps": {"type": "gnss", "rate_hz": 5}}, "sensors.gps", "missing key 'sigma'"),
    ({"gps": {"rate_hz": 5}}, "sensors.gps", "missing key 'type'"),
    ({"gps": {"type": "gnss", "rate_hz": 5, "sigma": 1, "dropout": 1}}, "sensors.gps.dropout",
     "[0, 1)"),
    ({"gps": {"type": "gnss", "rate_hz": "fast", "sigma": 1}}, "sensors.gps.rate_hz", "fast"),
    ({"gps": {"type": "gnss", "rate_hz": 5, "sigma": 1, "mount": [1]}}, "sensors.gps.mount",
     "[r_x, r_y]"),
    ({"odo": {"type": "encoders", "rate_hz": 5, "ticks_per_rev": 100}}, "sensors.odo.wheels",
     "no wheel spin rates"),
    ({"g": {"type": "gyro", "rate_hz": 5, "seed": 1.5}}, "sensors.g.seed", "whole number"),
    ({"a/b": {"type": "gyro", "rate_hz": 5}}, "sensors.a/b", "letters, digits"),
    ({"s": {"type": "lidar", "rate_hz": 5, "beams": 3, "fov": 1, "max_range": 5,
            "polygons": [[[0, 0]]]}}, "sensors.s.polygons[0]", "[x, y]"),
    ({"s": {"type": "lidar", "rate_hz": 5, "beams": 3, "fov": 1, "max_range": 5,
            "polygons": [[[0, 0], [1, 0], [1, 0]]]}}, "sensors.s.polygons[0]", "zero length"),
    ({"s": {"type": "gyro", "rate_hz": 1e7}}, "sensors.s.rate_hz", "lower rate_hz"),
    ({}, "sensors", "one table per sensor"),
])
def test_a_bad_sensor_table_names_the_file_and_key(tmp_path, sensors, key, words):
    f = tmp_path / "s.toml"
    f.write_text("\n".join(f"{k} = {_toml(v)}" for k, v in _unicycle(sensors).items()),
                 encoding="utf-8")
    with pytest.raises(InputError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(str(f)) and f"{key}:" in msg and words in msg, msg


def test_run_writes_each_stream_as_simulate_sensors_computes_it(tmp_path):
    """The stream files hold the numbers of simulate_sensors with the scenario's settings;
    meta.json lists each; trajectory.csv is byte for byte the run without [sensors]."""
    sensors = {"gyro": {"type": "gyro", "rate_hz": 50, "noise_density": 1e-3, "seed": 7},
               "gps": {"type": "gnss", "rate_hz": 5, "sigma": 0.2, "dropout": 0.3,
                       "latency": 0.05, "mount": [0.1, 0.0], "seed": 8}}
    scn = scenario_from_dict(_unicycle(sensors))
    res = run_scenario(scn, tmp_path / "a", animation=False)
    plain = run_scenario(dataclasses.replace(scn, sensors={}), tmp_path / "b", animation=False)
    assert (res.folder / "trajectory.csv").read_bytes() == \
        (plain.folder / "trajectory.csv").read_bytes()
    assert not (plain.folder / "sensors").exists() and "sensors" not in plain.meta
    _, expect = simulate_sensors(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params,
                                 sensors=scn.sensors, rtol=scn.rtol, atol=scn.atol)
    meta = json.loads((res.folder / "meta.json").read_text())
    assert "sensors" in meta["files"]
    for name, s in expect.items():
        t, cols, values, truth = read_stream_csv(res.folder / "sensors" / f"{name}.csv")
        assert cols == s.columns
        np.testing.assert_array_equal(t, s.t)
        np.testing.assert_array_equal(values, s.values)
        np.testing.assert_array_equal(truth, s.truth)
        m = meta["sensors"][name]
        assert m["rows"] == s.t.size and m["file"] == f"sensors/{name}.csv"
        assert m["kind"] == s.kind and m["columns"]["t"] == "s"
    # the instants 0, 0.2, …, 3.8 s: their stamps (+ 0.05 s) within the 4 s run
    assert meta["sensors"]["gps"]["info"]["dropped"] + meta["sensors"]["gps"]["rows"] == 20
    assert meta["sensors"]["gps"]["settings"]["sigma"] == 0.2


def test_a_run_that_stops_early_keeps_its_streams_up_to_its_end(tmp_path):
    """The trailer chain reversing into a jackknife (7.0 s of 40): the gyro's stream ends
    where the run ended, and has every instant up to there."""
    data = read_toml(ROOT / "scenarios" / "guide1" / "p3_reverse_jackknife.toml")
    data = {**data, "output": {"plots": []},
            "sensors": {"gyro": {"type": "gyro", "rate_hz": 20}}}
    scn = scenario_from_dict(data, base=ROOT / "scenarios" / "guide1")
    res = run_scenario(scn, tmp_path, animation=False)
    assert res.meta["status"] == "event"
    m = res.meta["sensors"]["gyro"]
    until = m["info"]["until"]
    assert until == pytest.approx(float(res.trajectory.t[-1]), abs=1e-6) and until < 8.0
    t, *_ = read_stream_csv(res.folder / "sensors" / "gyro.csv")
    assert t[-1] <= until and t.size == math.floor(until * 20 + 1e-9) + 1
    assert m["status"] == "event"


def test_a_failed_sensor_simulation_fails_the_run(tmp_path, monkeypatch):
    """Should the sensors' own simulation fail where the run's did not, the run is not a
    success: meta.json says failed, with the stage and where the streams end."""
    import wmrsim.sensors as sensors

    real = sensors.simulate_sensors

    def failing(*a, **kw):
        tr, streams = real(*a, **kw)
        return dataclasses.replace(tr, status="failed", message="max_steps reached"), streams

    monkeypatch.setattr(sensors, "simulate_sensors", failing)
    scn = scenario_from_dict(_unicycle({"g": {"type": "gyro", "rate_hz": 10}}))
    res = run_scenario(scn, tmp_path, animation=False)
    assert res.meta["status"] == "failed" and not res.ok
    (f,) = res.meta["report_failures"]
    assert f["stage"] == "the sensor streams (sensors/)" and "max_steps reached" in f["error"]
    assert (res.folder / "sensors" / "g.csv").exists()          # what it computed is kept
