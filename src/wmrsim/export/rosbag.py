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
``/reference``   ``nav_msgs/msg/Path``        a path scenario's requested path, or a closed
                                              loop's reference (its pose at every sample),
                                              one message at the first stamp
``/reference_    ``geometry_msgs/msg/         a closed loop's reference pose at each sample
pose``           PoseStamped``
``/cmd_vel``     ``geometry_msgs/msg/Twist``  a closed loop's command as applied, as a body
                                              twist (:func:`~wmrsim.export.frames.
                                              command_twist`; kinematic plants only: the
                                              same numbers as ``/odom``'s twist)
================ ============================ =================================================

A run's sensor streams (``streams``) go on ``/sensors/<name>`` with their standard
messages, and the mounted sensors' frames on ``/tf_static``
(:mod:`wmrsim.export.sensor_streams`).

A closed loop's trajectory is exported with its inputs as applied
(:func:`~wmrsim.export.frames.as_applied`): ``/odom``'s twist is what the robot was driven
with, and the report's ``twist`` says so (``"applied command (closed loop: …)"``).

One message per sample on each topic, stamped (header and bag time) at
:func:`~wmrsim.export.frames.stamps_ns`; samples whose pose is not finite are left out of
``/odom``, ``/pose`` and ``/tf`` (counted in the report).
"""

from __future__ import annotations

import numpy as np

from ._atomic import atomic_path
from .frames import (
    Layout,
    as_applied,
    body_twist,
    command_twist,
    joint_values,
    layout_for,
    reference_poses,
    split_ns,
    stamps_ns,
    with_drawing,
)
from .frames import yaw_quaternion as _yaw
from .mcap_file import frame_transforms, need

__all__ = ["to_rosbag2", "to_rosbag2_robots", "STORAGES", "DISTROS"]

#: Storage plugins by name.
STORAGES = ("sqlite3", "mcap")
#: Message definitions by ROS 2 distribution (the types used here are the same in all).
DISTROS = ("humble", "jazzy", "kilted")


def to_rosbag2(traj, path, *, storage: str = "sqlite3", start=0, world_frame: str = "world",
               base_frame: str = "base_link", frame_prefix: str = "", topic_prefix: str = "",
               distro: str = "jazzy", layout: Layout | None = None, drawing=None,
               steer_columns=None, reference=None, streams=()) -> dict:
    """Write ``traj`` as a rosbag2 bag, the folder ``path`` (``metadata.yaml`` and one
    ``.db3`` or ``.mcap`` file), atomically: built in a hidden folder beside ``path`` and
    renamed over it (a previous bag there is replaced) when complete.

    ``storage``: ``"sqlite3"`` or ``"mcap"``; ``start``: ROS time of ``t = 0`` (int ns, or
    seconds as float/str; default 0); ``world_frame``, ``base_frame``, ``frame_prefix``,
    ``topic_prefix``, ``layout``, ``drawing``, ``steer_columns``: as in
    :func:`~wmrsim.export.to_mcap`; ``reference``: ``(t, pose)``, a requested path, written
    as one ``nav_msgs/msg/Path`` on ``/reference`` at the first stamp, each pose stamped at
    its own time; ``distro``: the message definitions (and their type
    hashes) written into the bag, from ``rosbags``' type store for that ROS 2 distribution;
    ``streams``: a run's sensor streams
    (:func:`~wmrsim.export.folder.read_sensor_streams`), each on
    ``/sensors/<name>`` with its standard message (:mod:`wmrsim.export.sensor_streams`),
    and the mounted sensors' frames on ``/tf_static``. Bag format version 8.

    Returns a report ``{"file", "format", "storage", "messages": {topic: count}, "joints",
    "frames", "twist", "notes", "skipped"}``. Needs ``rosbags`` (``pip install
    'wmrsim[ros]'``); :class:`InputError` for an unknown storage or distro, a negative start,
    or a trajectory without a planar pose.
    """
    from .frames import parse_start

    _check(storage, distro)
    start_ns = parse_start(start)
    traj = as_applied(traj)
    layout = layout or layout_for(traj)
    if drawing is not None:
        layout = with_drawing(layout, traj, drawing, steer_columns)
    from .mcap_file import _reference

    return _write(path, [(traj, layout, frame_prefix, topic_prefix, _reference(reference))],
                  storage, start_ns, world_frame, base_frame, distro, streams)


def to_rosbag2_robots(trajs, path, *, storage: str = "sqlite3", start=0,
                      world_frame: str = "world", base_frame: str = "base_link",
                      prefix: str = "robot_{i}", distro: str = "jazzy") -> dict:
    """Several robots in one bag (e.g. the kept robots of a sweep): robot ``i``'s frames are
    prefixed ``robot_<i>/`` and its topics ``/robot_<i>`` (``/robot_3/odom``), ``prefix``
    being the format of that name; everything else as :func:`to_rosbag2`, all robots on the
    same clock. Returns the report of :func:`to_rosbag2` over all robots."""
    from .frames import parse_start

    _check(storage, distro)
    start_ns = parse_start(start)
    trajs = [as_applied(tr) for tr in trajs]
    items = [(tr, layout_for(tr), f"{prefix.format(i=i)}/", f"/{prefix.format(i=i)}", None)
             for i, tr in enumerate(trajs)]
    return _write(path, items, storage, start_ns, world_frame, base_frame, distro)


def _check(storage: str, distro: str) -> None:
    from ..errors import InputError, suggest

    if storage not in STORAGES:
        raise InputError(f"storage = {storage!r}{suggest(str(storage), STORAGES)}; expected "
                         f"one of {', '.join(STORAGES)}", "argument storage")
    if distro not in DISTROS:
        raise InputError(f"distro = {distro!r}{suggest(str(distro), DISTROS)}; expected one "
                         f"of {', '.join(DISTROS)}", "argument distro")


def _write(path, items, storage, start_ns, world_frame, base_frame, distro,
           streams=()) -> dict:
    """Write the robots ``items`` — ``(traj, layout, frame_prefix, topic_prefix, reference)``
    each — into one bag at ``path``, atomically; the report of :func:`to_rosbag2`."""
    r2 = need("rosbags.rosbag2", "ros")
    ts_mod = need("rosbags.typesys", "ros")
    store = getattr(ts_mod.Stores, f"ROS2_{distro.upper()}", None)
    if store is None:
        from ..errors import InputError

        raise InputError(f"distro = {distro!r}: the installed rosbags has no type store for it; "
                         "upgrade rosbags (pip install -U rosbags) or choose another distro",
                         "argument distro")
    ts = ts_mod.get_typestore(store)
    plugin = r2.StoragePlugin.MCAP if storage == "mcap" else r2.StoragePlugin.SQLITE3
    counts: dict[str, int] = {}
    rep = {"joints": [], "frames": [], "notes": [], "skipped": {}}
    with atomic_path(path, folder=True, marker=("metadata.yaml",), what="rosbag2") as tmp:
        with r2.Writer(tmp, version=8, storage_plugin=plugin) as bag:
            def conn(topic, typ):
                counts[topic] = 0
                return bag.add_connection(topic, typ, typestore=ts)

            def write(c, ns, msg):
                bag.write(c, ns, ts.serialize_cdr(msg, msg.__msgtype__))
                counts[c.topic] += 1

            for traj, layout, frame_prefix, topic_prefix, ref in items:
                _write_robot(conn, write, ts.types, rep, traj, layout, start_ns, world_frame,
                             base_frame, frame_prefix, topic_prefix, ref)
            if streams:
                _write_streams(conn, write, ts.types, streams, start_ns, world_frame,
                               base_frame, items[0][2], items[0][3])
    return {"file": str(path), "format": "rosbag2", "storage": storage, "messages": counts,
            "joints": rep["joints"], "frames": rep["frames"],
            "twist": items[0][1].twist_source, "notes": rep["notes"], "skipped": rep["skipped"]}


def _header(T, ns: int, frame: str):
    sec, nsec = split_ns(ns)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec, nsec),
                                    frame_id=frame)


def _write_streams(conn, write, T, streams, start_ns, world_frame, base_frame, frame_prefix,
                   topic_prefix) -> None:
    """The sensor streams, each on ``<topic_prefix>/sensors/<name>``, and the mounted
    sensors' frames ``base_link → <name>`` as one ``/tf_static`` message at the first stamp
    of any stream (:mod:`wmrsim.export.sensor_streams`)."""
    from .sensor_streams import mounted, ros_messages

    first = None
    for rec in streams:
        stamps = stamps_ns(rec.t, start_ns)
        typ, msgs = ros_messages(rec, T, lambda ns, f: _header(T, ns, f), stamps,
                                 world_frame=world_frame, base_frame=base_frame,
                                 frame_prefix=frame_prefix)
        c = conn(f"{topic_prefix}/sensors/{rec.name}", typ)
        for ns, m in msgs:
            write(c, ns, m)
        if stamps:
            first = stamps[0] if first is None else min(first, stamps[0])
    mounts = mounted(streams)
    if mounts and first is not None:
        base = frame_prefix + base_frame
        c = conn(f"{topic_prefix}/tf_static", "tf2_msgs/msg/TFMessage")
        write(c, first, T["tf2_msgs/msg/TFMessage"](transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=_header(T, first, base), child_frame_id=frame_prefix + name,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](rx, ry, 0.0),
                    rotation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)))
            for name, rx, ry in mounts]))


def _write_robot(conn, write, T, rep, traj, layout, start_ns, world_frame, base_frame,
                 frame_prefix, topic_prefix, ref) -> None:
    """One robot's connections and messages; what it wrote is added to ``rep``."""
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

    c_odom = conn(topic_prefix + "/odom", "nav_msgs/msg/Odometry")
    c_pose = conn(topic_prefix + "/pose", "geometry_msgs/msg/PoseStamped")
    c_js = conn(topic_prefix + "/joint_states", "sensor_msgs/msg/JointState") if joints \
        else None
    c_tf = conn(topic_prefix + "/tf", "tf2_msgs/msg/TFMessage")
    cmd = command_twist(traj, layout)
    c_cmd = conn(topic_prefix + "/cmd_vel", "geometry_msgs/msg/Twist") if cmd is not None \
        else None
    ref_now = reference_poses(traj, layout)
    if ref is None:          # a closed loop's reference, as its time law ran
        ref = ref_now
    c_rp = None
    if ref_now is not None:
        c_rp = conn(topic_prefix + "/reference_pose", "geometry_msgs/msg/PoseStamped")
        rx, ry, rth = (np.asarray(traj[c], dtype=float) for c in layout.reference)
        rfine = np.isfinite(rx) & np.isfinite(ry) & np.isfinite(rth)
        rq_now = _yaw(rth)
    if ref is not None and stamps:
        rt = stamps_ns(ref[0], start_ns)
        rq = _yaw(ref[1][:, 2])
        write(conn(topic_prefix + "/reference", "nav_msgs/msg/Path"), stamps[0],
              T["nav_msgs/msg/Path"](
                  header=header(stamps[0], world_frame),
                  poses=[T["geometry_msgs/msg/PoseStamped"](
                      header=header(rt[i], world_frame),
                      pose=T["geometry_msgs/msg/Pose"](
                          position=T["geometry_msgs/msg/Point"](float(p_[0]), float(p_[1]), 0.0),
                          orientation=T["geometry_msgs/msg/Quaternion"](*map(float, rq[i]))))
                      for i, p_ in enumerate(ref[1])]))
    names = [j[0] for j in joints]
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
        if c_cmd is not None and np.all(np.isfinite(cmd[k])):
            write(c_cmd, ns, T["geometry_msgs/msg/Twist"](vec(cmd[k, 0], cmd[k, 1], 0.0),
                                                          vec(0.0, 0.0, cmd[k, 2])))
        if c_rp is not None and rfine[k]:
            write(c_rp, ns, T["geometry_msgs/msg/PoseStamped"](
                header=header(ns, world_frame), pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](float(rx[k]), float(ry[k]), 0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](*map(float, rq_now[k])))))
        if c_js is not None:
            write(c_js, ns, T["sensor_msgs/msg/JointState"](
                header=header(ns, base), name=names,
                position=np.array([j[1][k] for j in joints], dtype=np.float64),
                velocity=np.array([j[2][k] for j in joints], dtype=np.float64),
                effort=np.zeros(0, dtype=np.float64)))
        if tfs[k]:
            write(c_tf, ns, T["tf2_msgs/msg/TFMessage"](
                transforms=[tf_msg(ns, m) for m in tfs[k]]))
    rep["frames"] += [f for f in dict.fromkeys(m["child_frame_id"] for per in tfs for m in per)
                      if f not in rep["frames"]]
    rep["joints"] += [n for n in names if n not in rep["joints"]]
    rep["notes"] += [n for n in layout.notes if n not in rep["notes"]]
    if cmd is None and layout.twist_from:
        note = (f"no /cmd_vel: the {traj.model} model's inputs "
                f"({', '.join(traj.input_names)}) are not a body velocity")
        rep["notes"] += [note] if note not in rep["notes"] else []
    bad = int(np.sum(~fine))
    if bad:
        rep["skipped"].update({topic_prefix + "/odom": bad, topic_prefix + "/pose": bad})
