"""A trajectory as a rosbag2 bag (sqlite3 or MCAP storage) through ``rosbags``.

Topics (``topic_prefix`` in front of each):

================ ============================ =================================================
topic            type                         content
================ ============================ =================================================
``/odom``        ``nav_msgs/msg/Odometry``    ``header.frame_id = world``, ``child_frame_id =
                                              base_link``; pose in ``world``; twist ``(v_x,
                                              v_y, ω)`` in ``base_link`` (the model's speeds
                                              or finite differences, :func:`~wmrsim.export.
                                              frames.body_twist`); covariances zero (exact
                                              simulated values)
``/pose``        ``geometry_msgs/msg/         the pose of ``base_link`` in ``world``
                 PoseStamped``
``/joint_states`` ``sensor_msgs/msg/          wheel spin angles [rad] and rates [rad/s],
                 JointState``                 steering and hitch angles (velocity NaN where
                                              unknown); only when the model has joints
``/tf``          ``tf2_msgs/msg/TFMessage``   ``world → base_link``, ``world → trailer_<i>``,
                                              ``base_link → wheel_<w>``
``/reference``   ``nav_msgs/msg/Path``        a path scenario's requested path, one message
                                              (only when given)
================ ============================ =================================================

One message per sample on each topic, stamped (header and bag time) at
:func:`~wmrsim.export.frames.stamps_ns`; samples whose pose is not finite are left out of
``/odom``, ``/pose`` and ``/tf`` (counted in the report).
"""

from __future__ import annotations

import numpy as np

from ._atomic import atomic_path
from .frames import (
    Layout,
    body_twist,
    joint_values,
    layout_for,
    split_ns,
    stamps_ns,
    with_drawing,
)
from .frames import yaw_quaternion as _yaw
from .mcap_file import frame_transforms, need

__all__ = ["to_rosbag2", "STORAGES", "DISTROS"]

#: Storage plugins by name.
STORAGES = ("sqlite3", "mcap")
#: Message definitions by ROS 2 distribution (the types used here are the same in all).
DISTROS = ("humble", "jazzy", "kilted")


def to_rosbag2(traj, path, *, storage: str = "sqlite3", start=0, world_frame: str = "world",
               base_frame: str = "base_link", frame_prefix: str = "", topic_prefix: str = "",
               distro: str = "jazzy", layout: Layout | None = None, drawing=None,
               steer_columns=None, reference=None) -> dict:
    """Write ``traj`` as a rosbag2 bag, the folder ``path`` (``metadata.yaml`` and one
    ``.db3`` or ``.mcap`` file), atomically: built in a hidden folder beside ``path`` and
    renamed over it (a previous bag there is replaced) when complete.

    ``storage``: ``"sqlite3"`` or ``"mcap"``; ``start``: ROS time of ``t = 0`` (int ns, or
    seconds as float/str; default 0); ``world_frame``, ``base_frame``, ``frame_prefix``,
    ``topic_prefix``, ``layout``, ``drawing``, ``steer_columns``: as in
    :func:`~wmrsim.export.to_mcap`; ``reference``: ``(t, pose)``, a requested path, written
    as one ``nav_msgs/msg/Path`` on ``/reference`` at the first stamp, each pose stamped at
    its own time; ``distro``: the message definitions (and their type
    hashes) written into the bag, from ``rosbags``' type store for that ROS 2 distribution.
    Bag format version 8.

    Returns a report ``{"file", "format", "storage", "messages": {topic: count}, "joints",
    "frames", "twist", "notes", "skipped"}``. Needs ``rosbags`` (``pip install
    'wmrsim[ros]'``); :class:`InputError` for an unknown storage or distro, a negative start,
    or a trajectory without a planar pose.
    """
    from ..errors import InputError, suggest
    from .frames import parse_start

    if storage not in STORAGES:
        raise InputError(f"storage = {storage!r}{suggest(str(storage), STORAGES)}; expected "
                         f"one of {', '.join(STORAGES)}", "argument storage")
    if distro not in DISTROS:
        raise InputError(f"distro = {distro!r}{suggest(str(distro), DISTROS)}; expected one "
                         f"of {', '.join(DISTROS)}", "argument distro")
    r2 = need("rosbags.rosbag2", "ros")
    ts_mod = need("rosbags.typesys", "ros")
    start_ns = parse_start(start)
    layout = layout or layout_for(traj)
    if drawing is not None:
        layout = with_drawing(layout, traj, drawing, steer_columns)
    from .mcap_file import _reference

    ref = _reference(reference)
    ts = ts_mod.get_typestore(getattr(ts_mod.Stores, f"ROS2_{distro.upper()}"))
    T = ts.types
    stamps = stamps_ns(traj.t, start_ns)
    x, y, th = (np.asarray(traj[c], dtype=float) for c in layout.pose)
    fine = np.isfinite(x) & np.isfinite(y) & np.isfinite(th)
    q = _yaw(th)
    tw = body_twist(traj, layout)
    tfs = frame_transforms(traj, layout, stamps, world_frame=world_frame, base_frame=base_frame,
                           frame_prefix=frame_prefix)
    joints = [(j.name, *joint_values(traj, j)) for j in layout.joints]
    base = frame_prefix + base_frame
    zeros36 = np.zeros(36)

    def header(ns, frame):
        sec, nsec = split_ns(ns)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec, nsec),
                                        frame_id=frame)

    def pose(k):
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](float(x[k]), float(y[k]), 0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](*map(float, q[k])))

    def vec(a, b, c):
        return T["geometry_msgs/msg/Vector3"](float(a), float(b), float(c))

    def tf_msg(ns, m):
        tr, ro = m["translation"], m["rotation"]
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(ns, m["parent_frame_id"]), child_frame_id=m["child_frame_id"],
            transform=T["geometry_msgs/msg/Transform"](
                translation=vec(tr["x"], tr["y"], tr["z"]),
                rotation=T["geometry_msgs/msg/Quaternion"](ro["x"], ro["y"], ro["z"], ro["w"])))

    plugin = r2.StoragePlugin.MCAP if storage == "mcap" else r2.StoragePlugin.SQLITE3
    counts: dict[str, int] = {}
    with atomic_path(path, folder=True, marker=("metadata.yaml",)) as tmp:
        with r2.Writer(tmp, version=8, storage_plugin=plugin) as bag:
            def conn(topic, typ):
                counts[topic_prefix + topic] = 0
                return bag.add_connection(topic_prefix + topic, typ, typestore=ts)

            c_odom = conn("/odom", "nav_msgs/msg/Odometry")
            c_pose = conn("/pose", "geometry_msgs/msg/PoseStamped")
            c_js = conn("/joint_states", "sensor_msgs/msg/JointState") if joints else None
            c_tf = conn("/tf", "tf2_msgs/msg/TFMessage")
            c_ref = conn("/reference", "nav_msgs/msg/Path") if ref is not None else None

            def write(c, ns, msg):
                bag.write(c, ns, ts.serialize_cdr(msg, msg.__msgtype__))
                counts[c.topic] += 1

            names = [j[0] for j in joints]
            if c_ref is not None and stamps:
                rt = stamps_ns(ref[0], start_ns)
                rq = _yaw(ref[1][:, 2])
                write(c_ref, stamps[0], T["nav_msgs/msg/Path"](
                    header=header(stamps[0], world_frame),
                    poses=[T["geometry_msgs/msg/PoseStamped"](
                        header=header(rt[i], world_frame),
                        pose=T["geometry_msgs/msg/Pose"](
                            position=T["geometry_msgs/msg/Point"](float(p_[0]), float(p_[1]),
                                                                  0.0),
                            orientation=T["geometry_msgs/msg/Quaternion"](*map(float, rq[i]))))
                        for i, p_ in enumerate(ref[1])]))
            for k, ns in enumerate(stamps):
                if fine[k]:
                    write(c_odom, ns, T["nav_msgs/msg/Odometry"](
                        header=header(ns, world_frame), child_frame_id=base,
                        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose(k), zeros36),
                        twist=T["geometry_msgs/msg/TwistWithCovariance"](
                            T["geometry_msgs/msg/Twist"](vec(tw[k, 0], tw[k, 1], 0.0),
                                                         vec(0.0, 0.0, tw[k, 2])), zeros36)))
                    write(c_pose, ns, T["geometry_msgs/msg/PoseStamped"](
                        header=header(ns, world_frame), pose=pose(k)))
                if c_js is not None:
                    write(c_js, ns, T["sensor_msgs/msg/JointState"](
                        header=header(ns, base), name=names,
                        position=np.array([j[1][k] for j in joints], dtype=np.float64),
                        velocity=np.array([j[2][k] for j in joints], dtype=np.float64),
                        effort=np.zeros(0, dtype=np.float64)))
                if tfs[k]:
                    write(c_tf, ns, T["tf2_msgs/msg/TFMessage"](
                        transforms=[tf_msg(ns, m) for m in tfs[k]]))
    frames = list(dict.fromkeys(m["child_frame_id"] for per in tfs for m in per))
    skipped = int(np.sum(~fine))
    return {"file": str(path), "format": "rosbag2", "storage": storage, "messages": counts,
            "joints": [j[0] for j in joints], "frames": frames, "twist": layout.twist_source,
            "notes": list(layout.notes),
            "skipped": {t: skipped for t in (topic_prefix + "/odom", topic_prefix + "/pose")}
            if skipped else {}}
