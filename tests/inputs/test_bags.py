"""wmrsim.inputs.bags: rosbag2 / MCAP recordings written with rosbags' own writer, read back
as logs (skipped without the optional package rosbags)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError

rosbags = pytest.importorskip("rosbags")


def write_bag(path, storage="sqlite3", n=20):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Pt, Pose = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Pose"]
    Tw = T["geometry_msgs/msg/Twist"]
    Odo = T["nav_msgs/msg/Odometry"]
    PwC, TwC = T["geometry_msgs/msg/PoseWithCovariance"], T["geometry_msgs/msg/TwistWithCovariance"]
    JS = T["sensor_msgs/msg/JointState"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    yaw = np.linspace(0, 4.0, n)                        # past π: read back unwrapped
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c_odo = w.add_connection("/odom", Odo.__msgtype__, typestore=ts)
        c_cmd = w.add_connection("/cmd_vel", Tw.__msgtype__, typestore=ts)
        c_js = w.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        for k in range(n):
            t = 100.0 + 0.1 * k
            st = Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
            hd = Header(stamp=st, frame_id="odom")
            odo = Odo(header=hd, child_frame_id="base", pose=PwC(
                pose=Pose(position=Pt(x=0.5 * k, y=-0.1 * k, z=0.0),
                          orientation=Q(x=0.0, y=0.0, z=math.sin(yaw[k] / 2),
                                        w=math.cos(yaw[k] / 2))),
                covariance=np.zeros(36)), twist=TwC(
                twist=Tw(linear=V3(x=1.0 + k, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.3)),
                covariance=np.zeros(36)))
            stamp = int(t * 1e9)
            w.write(c_odo, stamp, ts.serialize_cdr(odo, Odo.__msgtype__))
            cmd = Tw(linear=V3(x=2.0 * k, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=-0.1))
            w.write(c_cmd, stamp + 50_000_000, ts.serialize_cdr(cmd, Tw.__msgtype__))
            js = JS(header=hd, name=["wheel_L", "wheel_R"], position=np.array([0.1 * k, 0.2 * k]),
                    velocity=np.array([1.0, 2.0]), effort=np.array([], dtype=np.float64))
            w.write(c_js, stamp, ts.serialize_cdr(js, JS.__msgtype__))
    return yaw


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_odometry_twist_and_joint_states_come_back_as_columns(tmp_path, storage):
    from wmrsim.inputs.bags import is_bag, read_bag

    bag = tmp_path / "run"
    yaw = write_bag(bag, storage)
    assert is_bag(bag)
    log = read_bag(bag, {"/odom": "", "/cmd_vel": "cmd_", "/joint_states": ""})
    np.testing.assert_allclose(log.t, 0.1 * np.arange(20), atol=1e-9)
    np.testing.assert_allclose(log["x"], 0.5 * np.arange(20), rtol=1e-12)
    np.testing.assert_allclose(log["theta"], yaw, atol=1e-12)        # unwrapped past π
    np.testing.assert_allclose(log["vx"], 1.0 + np.arange(20))
    assert log.unit("omega") == "rad/s" and log.unit("wheel_R_velocity") == "rad/s"
    np.testing.assert_allclose(log["wheel_R_position"], 0.2 * np.arange(20), rtol=1e-12)
    assert "wheel_L_effort" not in log.names
    # /cmd_vel is received 50 ms after each odometry message and has no header: the
    # receive times, interpolated onto the odometry's
    v = log["cmd_v"]
    np.testing.assert_allclose(v[1:], 2.0 * (np.arange(1, 20) - 0.5), rtol=1e-9)
    assert v[0] == 0.0


def test_bad_topics_name_the_recording_and_the_topic(tmp_path):
    from wmrsim.inputs.bags import read_bag

    bag = tmp_path / "run"
    write_bag(bag)
    with pytest.raises(InputError, match=r"run: no topic '/od'.*/odom"):
        read_bag(bag, ["/od"])
    with pytest.raises(InputError, match=r"column 'vy' comes from two topics"):
        read_bag(bag, ["/odom", "/cmd_vel"])
    with pytest.raises(InputError, match="cannot read the recording"):
        read_bag(tmp_path, ["/odom"])


def test_a_recording_feeds_a_fit(tmp_path):
    """``[fit] topics``: the odometry pose is measured, the commanded speed drives the input;
    checked up to the prepared experiment (nothing compiled)."""
    from wmrsim.fit.run import prepare_fit

    write_bag(tmp_path / "run", "mcap")
    (tmp_path / "s.toml").write_text('''
model = "bicycle"
[params]
d = 1.0
[inputs]
v = 1.0
beta_s = 0.1
[simulation]
t_end = 2
[fit]
data = ["run"]
params = ["d"]
topics = { "/odom" = "", "/cmd_vel" = "cmd_" }
[fit.columns]
v = "cmd_v"
[fit.sigma]
x = 0.01
theta = 0.01
''')
    scn, spec, free, exps, assumed = prepare_fit(tmp_path / "s.toml")
    e = exps[0]
    assert e.channels == ("x", "theta") and assumed == []
    np.testing.assert_allclose(e.y[:, 0], 0.5 * np.arange(20), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(e.inputs[0].values)[1:],
                               2.0 * (np.arange(1, 20) - 0.5), rtol=1e-9)
    assert float(np.asarray(e.inputs[1].values)[0]) == 0.1       # from [inputs]
    (tmp_path / "s.toml").write_text((tmp_path / "s.toml").read_text().replace(
        'topics = { "/odom" = "", "/cmd_vel" = "cmd_" }\n', ""))
    with pytest.raises(InputError, match="name the topics"):
        prepare_fit(tmp_path / "s.toml")
