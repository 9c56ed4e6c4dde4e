"""A run's sensor streams exported (``wmrsim export RUN --to rosbag2|mcap``) and read back with
rosbags and mcap: every message equals its CSV row, on its topic with its standard message,
with the covariances of the sensor's settings and ROS's conventions (Imu's -1 for fields not
measured, LaserScan's +inf for no return)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wmrsim.export import export_folder
from wmrsim.export.sensor_streams import UNMEASURED_VARIANCE
from wmrsim.scenario.load import scenario_from_dict
from wmrsim.scenario.run import run_scenario
from wmrsim.sensors.stream import read_stream_csv

r2 = pytest.importorskip("rosbags.rosbag2")
typesys = pytest.importorskip("rosbags.typesys")
mreader = pytest.importorskip("mcap.reader")
TS = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)

ROOM = [[[-4, -4], [4, -4], [4, 4], [-4, 4]]]
SCENARIO = {
    "name": "dd_sensors", "model": "wheeled",
    "robot": {"name": "dd", "parameters": {"l": 0.25, "r": 0.08},
              "wheels": [{"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi",
                          "l": "l", "r": "r"},
                         {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": "l",
                          "r": "r"}]},
    "inputs": {"phi_dot_R": 6.0, "phi_dot_L": 4.0},
    "simulation": {"t_end": 3, "dt_out": 0.1}, "output": {"animation": False, "plots": []},
    "sensors": {
        "odo": {"type": "encoders", "rate_hz": 20, "ticks_per_rev": 512},
        "gyro": {"type": "gyro", "rate_hz": 50, "noise_density": 2e-3, "seed": 1},
        "imu": {"type": "accelerometer", "rate_hz": 50, "noise_density": 1e-2, "seed": 2},
        "gps": {"type": "gnss", "rate_hz": 5, "sigma": 0.3, "dropout": 0.3, "seed": 3,
                "mount": [0.1, 0.05]},
        "cam": {"type": "range_bearing", "rate_hz": 10, "landmarks": [[3, 0], [0, 3], [-3, 0]],
                "sigma_range": 0.05, "sigma_bearing": 0.01, "fov": "pi", "seed": 4},
        "scan": {"type": "lidar", "rate_hz": 10, "beams": 37, "fov": "2*pi", "max_range": 5,
                 "sigma": 0.01, "polygons": ROOM, "mount": [0.2, 0.0], "seed": 5},
    }}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    res = run_scenario(scenario_from_dict(SCENARIO), tmp_path_factory.mktemp("out"),
                       animation=False)
    return res.folder


def _csv(run, name):
    return read_stream_csv(run / "sensors" / f"{name}.csv")


def _bag(path):
    out, types = {}, {}
    with r2.Reader(path) as r:
        for c in r.connections:
            types[c.topic] = c.msgtype
        for c, ns, raw in r.messages(r.connections):
            out.setdefault(c.topic, []).append((ns, TS.deserialize_cdr(raw, c.msgtype)))
    return out, types


def _stamp(msg_header):
    return msg_header.stamp.sec + msg_header.stamp.nanosec * 1e-9


def test_rosbag2_has_each_stream_with_its_standard_message(run, tmp_path):
    rep = export_folder(run, "rosbag2", tmp_path / "bag")
    msgs, types = _bag(tmp_path / "bag")
    assert types["/sensors/gyro"] == types["/sensors/imu"] == "sensor_msgs/msg/Imu"
    assert types["/sensors/odo"] == "sensor_msgs/msg/JointState"
    assert types["/sensors/gps"] == "geometry_msgs/msg/PoseWithCovarianceStamped"
    assert types["/sensors/cam"] == "std_msgs/msg/Float64MultiArray"
    assert types["/sensors/scan"] == "sensor_msgs/msg/LaserScan"
    assert types["/odom"] == "nav_msgs/msg/Odometry"                 # the run's own, as before

    t, _, v, _ = _csv(run, "gyro")
    g = [m for _, m in msgs["/sensors/gyro"]]
    assert len(g) == t.size == rep["messages"]["/sensors/gyro"]
    np.testing.assert_array_equal([m.angular_velocity.z for m in g], v[:, 0])
    np.testing.assert_allclose([_stamp(m.header) for m in g], t, atol=1e-9)
    assert all(m.orientation_covariance[0] == -1 and m.linear_acceleration_covariance[0] == -1
               for m in g)
    np.testing.assert_allclose(g[0].angular_velocity_covariance,
                               np.diag([0, 0, 2e-3**2 * 50]).ravel(), rtol=1e-15)

    t, _, v, _ = _csv(run, "imu")
    a = [m for _, m in msgs["/sensors/imu"]]
    np.testing.assert_array_equal([[m.linear_acceleration.x, m.linear_acceleration.y,
                                    m.linear_acceleration.z] for m in a], v)
    assert a[0].angular_velocity_covariance[0] == -1
    np.testing.assert_allclose(a[0].linear_acceleration_covariance,
                               np.diag([1e-2**2 * 50] * 3).ravel(), rtol=1e-15)

    t, cols, v, _ = _csv(run, "odo")
    j = [m for _, m in msgs["/sensors/odo"]]
    assert list(j[0].name) == ["wheel_R", "wheel_L"]
    np.testing.assert_array_equal([m.position for m in j],
                                  v[:, [cols.index("phi_R"), cols.index("phi_L")]])
    # the position is the ticks read as an angle
    np.testing.assert_allclose(v[:, cols.index("phi_R")],
                               v[:, cols.index("ticks_R")] * 2 * math.pi / 512, rtol=1e-15)

    t, _, v, _ = _csv(run, "gps")
    p = [m for _, m in msgs["/sensors/gps"]]
    assert len(p) == t.size and all(m.header.frame_id == "world" for m in p)
    np.testing.assert_array_equal([[m.pose.pose.position.x, m.pose.pose.position.y]
                                   for m in p], v)
    np.testing.assert_allclose(p[0].pose.covariance,
                               np.diag([0.09, 0.09] + [UNMEASURED_VARIANCE] * 4).ravel())

    t, _, v, _ = _csv(run, "cam")
    rb = msgs["/sensors/cam"]
    rows = np.concatenate([m.data.reshape(-1, 3) for _, m in rb])
    np.testing.assert_array_equal(rows, v)
    times = np.repeat([ns * 1e-9 for ns, _ in rb], [m.layout.dim[0].size for _, m in rb])
    np.testing.assert_allclose(times, t, atol=1e-9)

    t, _, v, _ = _csv(run, "scan")
    s = [m for _, m in msgs["/sensors/scan"]]
    assert len(s) == t.size and s[0].header.frame_id == "scan"
    assert s[0].range_max == 5.0 and s[0].angle_min == pytest.approx(-math.pi)
    n = len(s[0].ranges)
    assert n == 37 and s[0].angle_min + (n - 1) * s[0].angle_increment == \
        pytest.approx(s[0].angle_max)
    expect = np.where(v >= 5.0, np.inf, v).astype(np.float32)
    np.testing.assert_array_equal(np.stack([m.ranges for m in s]), expect)
    assert np.isinf(expect).any()                   # the room's corners are past 5 m

    (tf,) = [m for _, m in msgs["/tf_static"]]
    frames = {x.child_frame_id: (x.transform.translation.x, x.transform.translation.y)
              for x in tf.transforms}
    assert frames == {"gps": (0.1, 0.05), "cam": (0.0, 0.0), "scan": (0.2, 0.0)}
    assert all(x.header.frame_id == "base_link" for x in tf.transforms)


def test_mcap_has_each_stream_on_its_channel(run, tmp_path):
    export_folder(run, "mcap", tmp_path / "f.mcap")
    out, schemas = {}, {}
    with open(tmp_path / "f.mcap", "rb") as fh:
        for sch, c, m in mreader.make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(c.topic, []).append(json.loads(m.data))
            schemas[c.topic] = sch.name
    assert schemas["/sensors/scan"] == "foxglove.LaserScan"
    assert schemas["/sensors/gps"] == "foxglove.PoseInFrame"
    assert schemas["/sensors/gyro"] == "wmrsim.Scalars"
    for name in ("gyro", "imu", "odo", "cam"):
        t, cols, v, _ = _csv(run, name)
        got = out[f"/sensors/{name}"]
        np.testing.assert_array_equal([m["t"] for m in got], t)
        np.testing.assert_array_equal([[m[c] for c in cols] for m in got], v)
    t, _, v, _ = _csv(run, "gps")
    np.testing.assert_array_equal([[m["pose"]["position"]["x"], m["pose"]["position"]["y"]]
                                   for m in out["/sensors/gps"]], v)
    t, _, v, _ = _csv(run, "scan")
    got = np.array([[np.inf if r is None else r for r in m["ranges"]]
                    for m in out["/sensors/scan"]])
    np.testing.assert_array_equal(got, np.where(v >= 5.0, np.inf, v))
    assert out["/sensors/scan"][0]["start_angle"] == pytest.approx(-math.pi)
    assert {m["child_frame_id"] for m in out["/tf_static"]} == {"gps", "cam", "scan"}


def test_a_run_without_sensors_exports_no_sensor_topics(tmp_path):
    data = {k: v for k, v in SCENARIO.items() if k != "sensors"}
    res = run_scenario(scenario_from_dict(data), tmp_path / "o", animation=False)
    rep = export_folder(res.folder, "rosbag2", tmp_path / "bag")
    assert not any(t.startswith("/sensors") or t == "/tf_static" for t in rep["messages"])


@pytest.mark.parametrize("listing, words", [
    ({"x": {"kind": "sonar", "file": "sensors/gyro.csv"}}, "expected {kind"),
    ({"x": {"kind": "gyro", "file": "../../elsewhere.csv"}}, "outside the folder"),
    ({"x": {"kind": "gyro", "file": "trajectory.csv"}}, "true_<values>"),
])
def test_a_listing_that_does_not_match_the_folder_is_refused(run, listing, words):
    from wmrsim.errors import InputError
    from wmrsim.export.folder import read_sensor_streams

    with pytest.raises(InputError) as e:
        read_sensor_streams(run, {"sensors": listing})
    assert words in str(e.value)
