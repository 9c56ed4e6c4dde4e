"""MCAP files read back with mcap's own reader: every message, poses and stamps exact."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmrsim.export import to_mcap

reader = pytest.importorskip("mcap.reader")
writer = pytest.importorskip("mcap.writer")

START = 1_700_000_000_250_000_000


def read(path):
    with open(path, "rb") as f:
        r = reader.make_reader(f)
        msgs = [(s, c, m) for s, c, m in r.iter_messages(log_time_order=False)]
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        summary = r.get_summary()
    return msgs, meta, summary


def by_topic(msgs):
    out = {}
    for s, c, m in msgs:
        out.setdefault(c.topic, []).append((s, c, m, json.loads(m.data)))
    return out


def ns(t):
    return [START + round(Fraction(v) * 10**9) for v in np.asarray(t).tolist()]


def yaw(q):
    return 2 * np.arctan2(q["z"], q["w"])


def test_bicycle_every_message_with_exact_poses_and_stamps(tmp_path, bicycle):
    p = tmp_path / "b.mcap"
    rep = to_mcap(bicycle, p, start=START)
    msgs, meta, summary = read(p)
    topics = by_topic(msgs)
    n = bicycle.t.size
    assert set(topics) == {"/tf", "/path", "/states", "/inputs", "/derived"}
    frames = ["base_link", "wheel_L", "wheel_R", "wheel_F"]
    assert rep["frames"] == frames
    assert len(topics["/tf"]) == 4 * n and len(topics["/states"]) == n
    assert {c.message_encoding for _, c, _ in msgs} == {"json"}
    assert {s.encoding for s, _, _ in msgs} == {"jsonschema"}
    assert {s.name for s, c, _ in msgs if c.topic == "/tf"} == {"foxglove.FrameTransform"}
    assert rep["messages"] == {k: len(v) for k, v in topics.items()}
    assert summary.statistics.message_count == sum(rep["messages"].values())
    stamps = ns(bicycle.t)
    base = [d for *_, d in topics["/tf"] if d["child_frame_id"] == "base_link"]
    logt = [m.log_time for _, _, m, d in topics["/tf"] if d["child_frame_id"] == "base_link"]
    assert logt == stamps
    assert [d["timestamp"]["sec"] * 10**9 + d["timestamp"]["nsec"] for d in base] == stamps
    assert all(0 <= d["timestamp"]["nsec"] < 10**9 for d in base)
    x = np.array([d["translation"]["x"] for d in base])
    y = np.array([d["translation"]["y"] for d in base])
    th = np.array([yaw(d["rotation"]) for d in base])
    assert np.array_equal(x, bicycle["x"]) and np.array_equal(y, bicycle["y"])  # JSON: repr
    assert np.allclose(np.angle(np.exp(1j * (th - bicycle["theta"]))), 0, atol=1e-15)
    assert all(d["parent_frame_id"] == "world" for d in base)
    # the front wheel: at (d, 0) in base_link, steered by beta_s
    front = [d for *_, d in topics["/tf"] if d["child_frame_id"] == "wheel_F"]
    assert all(d["parent_frame_id"] == "base_link" for d in front)
    assert front[5]["translation"] == {"x": 1.2, "y": 0.0, "z": 0.0}
    # the scalar channels: exact copies of the columns, units in the schema
    st = [d for *_, d in topics["/derived"]]
    assert np.array_equal([d["phi_dot_L"] for d in st], bicycle["phi_dot_L"])
    sch = json.loads(topics["/derived"][0][0].data)
    assert sch["properties"]["omega"]["description"] == "rad/s"
    # the path: one message at the first stamp with every pose
    ((_, _, pm, path),) = topics["/path"]
    assert pm.log_time == stamps[0] and path["frame_id"] == "world"
    assert np.array_equal([q["position"]["x"] for q in path["poses"]], bicycle["x"])
    assert meta["wmrsim"]["model"] == "bicycle" and meta["wmrsim"]["twist"] == "model"
    assert json.loads(meta["wmrsim"]["units"])["beta_s"] == "rad"


def test_trailers_have_a_frame_each_and_options_rename_frames_and_topics(tmp_path, trailers):
    p = tmp_path / "t.mcap"
    rep = to_mcap(trailers, p, world_frame="map", base_frame="tractor", frame_prefix="r1/",
                  topic_prefix="/robot1")
    topics = by_topic(read(p)[0])
    assert rep["frames"] == ["r1/tractor", "r1/trailer_1", "r1/trailer_2"]
    assert set(topics) == {"/robot1/tf", "/robot1/path", "/robot1/states", "/robot1/inputs",
                           "/robot1/derived"}
    tf = [d for *_, d in topics["/robot1/tf"]]
    assert len(tf) == 3 * trailers.t.size and {d["parent_frame_id"] for d in tf} == {"map"}
    t2 = [d for d in tf if d["child_frame_id"] == "r1/trailer_2"]
    assert np.array_equal([d["translation"]["x"] for d in t2], trailers["x_2"])
    tractor = [d for d in tf if d["child_frame_id"] == "r1/tractor"]
    assert np.array_equal([d["translation"]["y"] for d in tractor], trailers["y_0"])


def test_non_finite_samples_are_left_out_and_counted(tmp_path, bicycle):
    import dataclasses

    x = bicycle.x.copy()
    x[-3:, 0] = np.nan
    bad = dataclasses.replace(bicycle, x=x)
    rep = to_mcap(bad, tmp_path / "n.mcap")
    topics = by_topic(read(tmp_path / "n.mcap")[0])
    base = [d for *_, d in topics["/tf"] if d["child_frame_id"] == "base_link"]
    assert len(base) == bad.t.size - 3 and rep["skipped"] == {"/tf": 3}
    assert [d["x"] for *_, d in topics["/states"]][-1] is None     # JSON null, never NaN


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path, bicycle,
                                                                    monkeypatch):
    p = tmp_path / "b.mcap"
    to_mcap(bicycle, p)
    before = p.read_bytes()
    calls = {"n": 0}
    real = writer.Writer.add_message

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 50:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(writer.Writer, "add_message", flaky)
    with pytest.raises(KeyboardInterrupt):
        to_mcap(bicycle, p, start=5)
    assert p.read_bytes() == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["b.mcap"]


def conforms(value, schema, where="$"):
    """The subset of JSON Schema the package's schemas use: type (one or a list), properties,
    required, items, minimum, maximum. Returns the first violation, or None."""
    types = schema.get("type")
    if types is not None:
        ok = {"object": dict, "array": list, "string": str, "null": type(None),
              "integer": int, "number": (int, float)}
        names = types if isinstance(types, list) else [types]
        if isinstance(value, bool) or not any(isinstance(value, ok[t]) for t in names):
            return f"{where}: {value!r} is not {types}"
    if "minimum" in schema and value < schema["minimum"]:
        return f"{where}: {value} < {schema['minimum']}"
    if "maximum" in schema and value > schema["maximum"]:
        return f"{where}: {value} > {schema['maximum']}"
    if isinstance(value, dict):
        for k in schema.get("required", ()):
            if k not in value:
                return f"{where}: no {k!r}"
        for k, sub in schema.get("properties", {}).items():
            if k in value and (bad := conforms(value[k], sub, f"{where}.{k}")):
                return bad
    if isinstance(value, list) and "items" in schema:
        for i, v in enumerate(value):
            if bad := conforms(v, schema["items"], f"{where}[{i}]"):
                return bad
    return None


def test_every_message_conforms_to_its_channels_schema(tmp_path, bicycle, trailers):
    """Each message against the JSON schema written in its channel's schema record; every
    column of the trajectory is a property of its channel's schema."""
    for traj in (bicycle, trailers):
        p = tmp_path / f"{traj.model}.mcap"
        to_mcap(traj, p, start=START)
        msgs, _, _ = read(p)
        schemas = {}
        for s, _, m in msgs:
            sch = schemas.setdefault(s.id, json.loads(s.data))
            assert sch["title"] == s.name
            assert conforms(json.loads(m.data), sch) is None
        props = set()
        for s, _, _ in msgs:
            if s.name == "wmrsim.Scalars":
                props |= set(json.loads(s.data)["properties"])
        assert set(traj.names) | {"t", "timestamp"} == props
    # the checker would catch a bad message
    bad = {"timestamp": {"sec": 1, "nsec": 10**9}, "parent_frame_id": "w", "child_frame_id": "b",
           "translation": {"x": 0, "y": 0, "z": 0}, "rotation": {"x": 0, "y": 0, "z": 0}}
    from wmrsim.export.mcap_file import schema

    assert "nsec" in conforms(bad, schema("FrameTransform"))
    bad["timestamp"]["nsec"] = 0
    assert "'w'" in conforms(bad, schema("FrameTransform"))


def test_a_reference_path_is_one_message_with_every_pose(tmp_path, bicycle):
    from wmrsim.errors import InputError

    t = np.linspace(0.0, 3.0, 7)
    pose = np.column_stack([t, 0.5 * t, 0.1 * t])
    rep = to_mcap(bicycle, tmp_path / "r.mcap", reference=(t, pose))
    assert rep["messages"]["/reference"] == 1
    ((s, _, m, d),) = by_topic(read(tmp_path / "r.mcap")[0])["/reference"]
    assert s.name == "foxglove.PosesInFrame" and m.log_time == 0
    assert np.array_equal([q["position"]["y"] for q in d["poses"]], pose[:, 1])
    assert np.allclose([yaw(q["orientation"]) for q in d["poses"]], pose[:, 2], atol=1e-15)
    with pytest.raises(InputError, match="reference"):
        to_mcap(bicycle, tmp_path / "bad.mcap", reference=(t, pose[:, :2]))
    assert not (tmp_path / "bad.mcap").exists()


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@given(st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=12),
       st.integers(min_value=0, max_value=2**32 * 10**9 - 10**11))
@settings(max_examples=10, deadline=None)
def test_any_poses_and_start_come_back_exactly(poses, start):
    """Random poses (any heading, far from the origin) and starts: MCAP and rosbag2 give the
    positions back bit for bit, the heading to round-off, the stamps exactly."""
    import tempfile

    from wmrsim.export import to_rosbag2
    from wmrsim.sim.trajectory import Trajectory

    p = np.array(poses, dtype=float)
    n = p.shape[0]
    t = np.cumsum(np.full(n, 0.37)) - 0.37
    tr = Trajectory(t, p, np.zeros((n, 0)), np.zeros((n, 0)), ("x", "y", "theta"),
                    ("m", "m", "rad"), (), (), model="unicycle_like")
    with tempfile.TemporaryDirectory() as d:
        to_mcap(tr, f"{d}/a.mcap", start=start)
        tf = [d_ for *_, d_ in by_topic(read(f"{d}/a.mcap")[0])["/tf"]]
        assert np.array_equal([m["translation"]["x"] for m in tf], p[:, 0])
        assert np.array_equal([m["translation"]["y"] for m in tf], p[:, 1])
        th = np.array([yaw(m["rotation"]) for m in tf])
        err = np.angle(np.exp(1j * (th - p[:, 2])))
        assert np.all(np.abs(err) <= 4e-16 * np.maximum(1.0, np.abs(p[:, 2])) + 1e-15)
        want = [start + round(Fraction(v) * 10**9) for v in t.tolist()]
        assert [m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] for m in tf] == want
        if start // 10**9 + 5 < 2**31:
            rb = pytest.importorskip("rosbags.rosbag2")
            typesys = pytest.importorskip("rosbags.typesys")
            ts = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
            to_rosbag2(tr, f"{d}/bag", start=start)
            with rb.Reader(f"{d}/bag") as r:
                odom = [(tt, ts.deserialize_cdr(raw, c.msgtype))
                        for c, tt, raw in r.messages(r.connections) if c.topic == "/odom"]
            assert [tt for tt, _ in odom] == want
            assert np.array_equal([m.pose.pose.position.x for _, m in odom], p[:, 0])
