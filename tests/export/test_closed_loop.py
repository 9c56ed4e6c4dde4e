"""A closed loop's run exported: the robot's speeds are what it was driven with.

A closed loop's own inputs are its feedforward (0 here); the plant gets the controller's
command after the limits (``<input>_applied`` of the raw trajectory). Exported through the
run folder (``wmrsim export``) and straight from ``simulate``, the rosbag2 ``/odom`` twist and
``/cmd_vel``, and the MCAP ``/inputs``, must equal that applied command at every sample (read
back with rosbags and mcap), and the reference goes out as a path and a pose per sample.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from wmrsim.export import export_folder, read_run, to_mcap, to_rosbag2
from wmrsim.scenario.load import scenario_from_dict
from wmrsim.scenario.run import run_scenario

r2 = pytest.importorskip("rosbags.rosbag2")
typesys = pytest.importorskip("rosbags.typesys")
mreader = pytest.importorskip("mcap.reader")
TS = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)

UNICYCLE = {
    "name": "pp_unicycle", "model": "unicycle", "initial": {"y": 0.3},
    "controller": {"type": "pure_pursuit", "gains": {"lookahead": 0.8},
                   "limits": {"omega": 1.0},
                   "reference": {"type": "polyline", "speed": 0.4,
                                 "points": [[0, 0], [2, 0], [3, 1], [5, 1]]}},
    "simulation": {"t_end": 6, "dt_out": 0.1}, "output": {"animation": False, "plots": []}}
CHAIN = {
    "name": "chain_circle", "model": "trailers", "params": {"L": [0.66, 0.66],
                                                            "Lh": [0.2, 0.2]},
    "initial": {"x_2": "-2*(0.2 + 0.66)", "y_2": -1.7},
    "controller": {"type": "trailer_tractor", "limits": {"omega_0": 1, "v_0": 1},
                   "reference": {"type": "circle", "center": [0, 0], "radius": 2,
                                 "speed": 0.5}},
    "simulation": {"t_end": 4, "dt_out": 0.1}, "output": {"animation": False, "plots": []}}


def bag(path):
    out, types = {}, {}
    with r2.Reader(path) as r:
        for c in r.connections:
            types[c.topic] = c.msgtype
        for c, _ts, raw in r.messages(r.connections):
            out.setdefault(c.topic, []).append(TS.deserialize_cdr(raw, c.msgtype))
    return out, types


def mcap_topics(path):
    out = {}
    with open(path, "rb") as f:
        for _s, c, m in mreader.make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(c.topic, []).append(json.loads(m.data))
    return out


@pytest.fixture(scope="module", params=["unicycle", "chain"])
def run(request, tmp_path_factory):
    d = UNICYCLE if request.param == "unicycle" else CHAIN
    scn = scenario_from_dict(d)
    raw = scn.simulate()
    res = run_scenario(scn, tmp_path_factory.mktemp(request.param))
    v, w = ("v", "omega") if request.param == "unicycle" else ("v_0", "omega_0")
    return scn, raw, res, v, w


def test_the_defect_is_there_to_fix(run):
    """The loop's own input is the feedforward, 0, while the robot drives at speed."""
    _scn, raw, _res, v, _w = run
    assert np.all(raw[v] == 0.0)
    assert np.abs(raw[f"{v}_applied"]).min() > 0.3


def test_csv_inputs_are_the_applied_ones_feedforward_and_command_their_own(run):
    scn, raw, res, v, w = run
    with open(res.folder / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    head, table = rows[0], np.array(rows[1:], dtype=float)
    col = {c: table[:, i] for i, c in enumerate(head)}
    for n in (v, w):
        assert np.array_equal(col[n], raw[f"{n}_applied"])
        assert np.array_equal(col[f"{n}_ff"], raw[n])
        assert np.array_equal(col[f"{n}_cmd"], raw[f"{n}_cmd"])
        assert f"{n}_applied" not in head
    meta = json.loads((res.folder / "meta.json").read_text())
    assert meta["column_groups"]["inputs"] == ([v, w] if v == "v" else [w, v])
    assert f"{v}_ff" in meta["column_groups"]["derived"]
    back, _notes = read_run(res.folder)
    assert np.array_equal(back[v], raw[f"{v}_applied"])


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbag2_twist_and_cmd_vel_equal_the_applied_command(run, tmp_path, storage):
    scn, raw, res, v, w = run
    rep = export_folder(res.folder, "rosbag2", tmp_path / "bag", storage=storage)
    assert "model" not in rep["twist"].split(" (")[0] and "applied" in rep["twist"]
    msgs, types = bag(tmp_path / "bag")
    assert types["/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert types["/reference"] == "nav_msgs/msg/Path"
    assert types["/reference_pose"] == "geometry_msgs/msg/PoseStamped"
    n = raw.t.size
    odom = msgs["/odom"]
    assert len(odom) == len(msgs["/cmd_vel"]) == len(msgs["/reference_pose"]) == n
    for src in (np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y,
                           m.twist.twist.angular.z] for m in odom]),
                np.array([[m.linear.x, m.linear.y, m.angular.z] for m in msgs["/cmd_vel"]])):
        assert np.array_equal(src[:, 0], raw[f"{v}_applied"])
        assert np.array_equal(src[:, 1], np.zeros(n))
        assert np.array_equal(src[:, 2], raw[f"{w}_applied"])
    path = msgs["/reference"][0].poses
    assert len(path) == n
    assert np.array_equal([p.pose.position.x for p in path], raw["ref_x"])
    assert np.array_equal([p.pose.position.y for p in path], raw["ref_y"])
    rp = msgs["/reference_pose"]
    assert np.array_equal([m.pose.position.y for m in rp], raw["ref_y"])
    th = np.array([2 * np.arctan2(m.pose.orientation.z, m.pose.orientation.w) for m in rp])
    assert np.allclose(np.angle(np.exp(1j * (th - raw["ref_theta"]))), 0, atol=1e-14)


def test_mcap_inputs_are_the_applied_ones(run, tmp_path):
    scn, raw, res, v, w = run
    rep = export_folder(res.folder, "mcap", tmp_path / "run.mcap")
    assert "applied" in rep["twist"]
    top = mcap_topics(tmp_path / "run.mcap")
    ins = top["/inputs"]
    assert len(ins) == raw.t.size
    for n in (v, w):
        assert np.array_equal([m[n] for m in ins], raw[f"{n}_applied"])
        assert np.array_equal([m[f"{n}_ff"] for m in top["/derived"]], raw[n])
    assert len(top["/reference"]) == 1 and len(top["/reference"][0]["poses"]) == raw.t.size
    assert np.array_equal([p["position"]["x"] for p in top["/reference"][0]["poses"]],
                          raw["ref_x"])
    assert np.array_equal([m["pose"]["position"]["x"] for m in top["/reference_pose"]],
                          raw["ref_x"])


def test_straight_from_simulate_exports_the_same(run, tmp_path):
    """The raw trajectory (inputs the feedforward) exports as its run folder does."""
    scn, raw, res, v, w = run
    to_rosbag2(raw, tmp_path / "bag")
    msgs, _ = bag(tmp_path / "bag")
    assert np.array_equal([m.twist.twist.linear.x for m in msgs["/odom"]], raw[f"{v}_applied"])
    assert np.array_equal([m.angular.z for m in msgs["/cmd_vel"]], raw[f"{w}_applied"])
    to_mcap(raw, tmp_path / "raw.mcap")
    ins = mcap_topics(tmp_path / "raw.mcap")["/inputs"]
    assert np.array_equal([m[v] for m in ins], raw[f"{v}_applied"])


def test_a_torque_driven_loop_has_no_cmd_vel_and_says_so(tmp_path):
    """A skid-steer's inputs are wheel torques: its twist is the model's states, and no
    velocity command is invented."""
    d = {"name": "ss", "model": "skid_steer", "initial": {"y": -2.1},
         "controller": {"type": "skid_steer_pi",
                        "reference": {"type": "circle", "center": [0, 0], "radius": 2,
                                      "speed": 0.3}},
         "simulation": {"t_end": 0.5, "dt_out": 0.1}, "output": {"animation": False,
                                                                 "plots": []}}
    scn = scenario_from_dict(d)
    raw = scn.simulate()
    rep = to_rosbag2(raw, tmp_path / "bag")
    assert rep["twist"].startswith("model states (closed loop")
    assert any("no /cmd_vel" in n for n in rep["notes"])
    msgs, types = bag(tmp_path / "bag")
    assert "/cmd_vel" not in types
    assert np.array_equal([m.twist.twist.linear.x for m in msgs["/odom"]], raw["vx"])
