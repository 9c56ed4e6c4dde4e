"""rosbag2 bags read back with rosbags' own reader and deserializer, in both storages."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.export import to_rosbag2

r2 = pytest.importorskip("rosbags.rosbag2")
typesys = pytest.importorskip("rosbags.typesys")
TS = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
START = 1_700_000_000_000_000_017


def read(path):
    """topic → [(bag time, message)], and the connections' types."""
    out, types = {}, {}
    with r2.Reader(path) as r:
        for c in r.connections:
            types[c.topic] = c.msgtype
        for c, ts, raw in r.messages(r.connections):
            out.setdefault(c.topic, []).append((ts, TS.deserialize_cdr(raw, c.msgtype)))
    return out, types


def stamp(h):
    return h.stamp.sec * 10**9 + h.stamp.nanosec


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bicycle_bag_every_message_poses_twist_joints_and_stamps(tmp_path, bicycle, storage):
    p = tmp_path / "bag"
    rep = to_rosbag2(bicycle, p, storage=storage, start=START)
    msgs, types = read(p)
    n = bicycle.t.size
    assert types == {"/odom": "nav_msgs/msg/Odometry", "/pose": "geometry_msgs/msg/PoseStamped",
                     "/joint_states": "sensor_msgs/msg/JointState",
                     "/tf": "tf2_msgs/msg/TFMessage"}
    assert {k: len(v) for k, v in msgs.items()} == {k: n for k in types} == rep["messages"]
    want = [START + round(Fraction(t) * 10**9) for t in bicycle.t.tolist()]
    for topic in types:
        assert [ts for ts, _ in msgs[topic]] == want
    odom = [m for _, m in msgs["/odom"]]
    assert [stamp(m.header) for m in odom] == want
    assert {m.header.frame_id for m in odom} == {"world"}
    assert {m.child_frame_id for m in odom} == {"base_link"}
    px = np.array([m.pose.pose.position.x for m in odom])
    py = np.array([m.pose.pose.position.y for m in odom])
    q = np.array([[m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odom])
    assert np.array_equal(px, bicycle["x"]) and np.array_equal(py, bicycle["y"])
    th = 2 * np.arctan2(q[:, 0], q[:, 1])
    assert np.allclose(np.angle(np.exp(1j * (th - bicycle["theta"]))), 0, atol=1e-15)
    # twist in base_link: the model's own v and ω (bicycle: no sideways speed)
    assert np.array_equal([m.twist.twist.linear.x for m in odom], bicycle["v"])
    assert np.array_equal([m.twist.twist.linear.y for m in odom], np.zeros(n))
    assert np.array_equal([m.twist.twist.angular.z for m in odom], bicycle["omega"])
    ps = [m for _, m in msgs["/pose"]]
    assert np.array_equal([m.pose.position.x for m in ps], bicycle["x"])
    assert [stamp(m.header) for m in ps] == want
    # joints: wheel angles integrate the (constant) rates exactly; steering is beta_s
    js = [m for _, m in msgs["/joint_states"]]
    assert list(js[0].name) == ["wheel_L", "wheel_R", "wheel_F", "steer_F"]
    pos = np.array([m.position for m in js])
    vel = np.array([m.velocity for m in js])
    assert np.allclose(pos[:, 0], bicycle["phi_dot_L"] * bicycle.t, rtol=1e-13, atol=1e-13)
    assert np.array_equal(vel[:, 1], bicycle["phi_dot_R"])
    assert np.array_equal(pos[:, 3], bicycle["beta_s"]) and np.all(np.isnan(vel[:, 3]))
    # /tf: base_link and the three wheels
    tf = [m for _, m in msgs["/tf"]]
    assert [t.child_frame_id for t in tf[0].transforms] == ["base_link", "wheel_L", "wheel_R",
                                                            "wheel_F"]
    assert np.array_equal([m.transforms[0].transform.translation.x for m in tf], bicycle["x"])


def test_replacing_a_bag_and_a_failed_write_keep_a_whole_bag(tmp_path, bicycle, trailers,
                                                             monkeypatch):
    p = tmp_path / "bag"
    to_rosbag2(bicycle, p)
    to_rosbag2(trailers, p)             # replaced whole
    msgs, types = read(p)
    assert len(msgs["/odom"]) == trailers.t.size and "/joint_states" in types
    assert sorted(f.name for f in p.iterdir()) == ["bag.db3", "metadata.yaml"]
    real = r2.Writer.write
    calls = {"n": 0}

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 20:
            raise RuntimeError("disk full")
        return real(self, *a, **k)

    monkeypatch.setattr(r2.Writer, "write", flaky)
    with pytest.raises(RuntimeError):
        to_rosbag2(bicycle, p)
    monkeypatch.undo()
    msgs, _ = read(p)
    assert len(msgs["/odom"]) == trailers.t.size             # the previous bag, whole
    assert sorted(f.name for f in tmp_path.iterdir()) == ["bag"]


def test_trailer_hitches_are_joints_and_twist_is_the_tractors(tmp_path, trailers):
    rep = to_rosbag2(trailers, tmp_path / "bag", storage="mcap")
    msgs, _ = read(tmp_path / "bag")
    assert rep["joints"] == ["hitch_1", "hitch_2"]
    js = [m for _, m in msgs["/joint_states"]]
    assert np.array_equal([m.position[1] for m in js], trailers["beta_2"])
    odom = [m for _, m in msgs["/odom"]]
    assert np.array_equal([m.twist.twist.linear.x for m in odom], trailers["v_0"])
    assert np.array_equal([m.pose.pose.position.x for m in odom], trailers["x_0"])
    assert [t.child_frame_id for t in msgs["/tf"][0][1].transforms] == [
        "base_link", "trailer_1", "trailer_2"]


def test_bad_arguments_name_themselves(tmp_path, bicycle):
    with pytest.raises(InputError, match="storage.*sqlite3"):
        to_rosbag2(bicycle, tmp_path / "b", storage="sqlite")
    with pytest.raises(InputError, match="distro"):
        to_rosbag2(bicycle, tmp_path / "b", distro="rolling")
    with pytest.raises(InputError, match="start"):
        to_rosbag2(bicycle, tmp_path / "b", start=-1.0)
    with pytest.raises(InputError, match="earlier start"):      # int32 seconds: 2038
        to_rosbag2(bicycle, tmp_path / "b", start=2**31 * 10**9)
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="in the way"):
        to_rosbag2(bicycle, tmp_path / "f")
    run = tmp_path / "run"                  # a folder that is not a bag is never replaced
    run.mkdir()
    (run / "meta.json").write_text("{}")
    with pytest.raises(InputError, match="not an earlier export"):
        to_rosbag2(bicycle, run)
    assert (run / "meta.json").read_text() == "{}"
    assert not (tmp_path / "b").exists()


def test_a_reference_path_is_a_nav_msgs_path_stamped_per_pose(tmp_path, bicycle):
    t = np.array([0.0, 0.5, 1.25])
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.3], [2.0, 0.0, -0.2]])
    rep = to_rosbag2(bicycle, tmp_path / "bag", start=START, reference=(t, pose))
    msgs, types = read(tmp_path / "bag")
    assert types["/reference"] == "nav_msgs/msg/Path" and rep["messages"]["/reference"] == 1
    ((ts, path),) = msgs["/reference"]
    assert ts == START and path.header.frame_id == "world"
    assert [stamp(p.header) for p in path.poses] == [START, START + 500_000_000,
                                                     START + 1_250_000_000]
    assert np.array_equal([p.pose.position.x for p in path.poses], pose[:, 0])
