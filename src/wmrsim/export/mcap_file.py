"""A trajectory as an MCAP file for Foxglove: frame transforms, the driven path and every column
on JSON channels (JSON-schema encoding; the schemas are the files in ``export/schemas/``).

Channels (``topic_prefix`` in front of each topic):

========== ========================= ===========================================================
topic      schema                    messages
========== ========================= ===========================================================
``/tf``    ``foxglove.FrameTransform`` per sample: ``world → base_link``, ``world → trailer_<i>``,
                                     ``base_link → wheel_<w>`` (see :mod:`wmrsim.export.frames`)
``/path``  ``foxglove.PosesInFrame``   one message at the first stamp: the whole driven path of
                                     ``base_link`` in ``world`` (so that it shows from the start)
``/reference`` ``foxglove.PosesInFrame`` the requested path of a path scenario, or a closed
                                     loop's reference (its pose at every sample), likewise
``/reference_pose`` ``foxglove.PoseInFrame`` a closed loop's reference pose at each sample
``/states`` ``wmrsim.Scalars``       per sample: ``timestamp``, ``t`` [s] and one number per
``/inputs``                          state / input / derived column (``null`` where not finite);
``/derived``                         the units are the schema's property descriptions
========== ========================= ===========================================================

A closed loop's trajectory goes out with its inputs as applied
(:func:`~wmrsim.export.frames.as_applied`): ``/inputs`` is what the plant was driven with,
the feedforward and the raw command are the ``/derived`` columns ``<input>_ff`` and
``<input>_cmd``.

A run's sensor streams (``streams``) go on ``/sensors/<name>`` (``foxglove.LaserScan``,
``foxglove.PoseInFrame`` or ``wmrsim.Scalars``), the mounted sensors' frames on
``/tf_static`` (:mod:`wmrsim.export.sensor_streams`).

A metadata record ``wmrsim`` holds the model, status, message, twist source and the units.
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

from ._atomic import atomic_path
from .frames import (
    Layout,
    as_applied,
    layout_for,
    reference_poses,
    split_ns,
    stamps_ns,
    wheel_quaternion,
    with_drawing,
    yaw_quaternion,
)

__all__ = ["to_mcap", "to_mcap_robots", "schema", "MCAP_MAGIC"]

#: The first bytes of every MCAP file (an existing file is replaced only when it starts so).
MCAP_MAGIC = b"\x89MCAP0\r\n"


def schema(name: str) -> dict:
    """The JSON schema ``export/schemas/<name>.json`` (e.g. ``"FrameTransform"``) as a dict."""
    return json.loads(resources.files(__package__).joinpath("schemas", f"{name}.json")
                      .read_text(encoding="utf-8"))


def need(module: str, extra: str):
    """Import an optional package of an export, or raise ImportError with the pip command."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this export needs {module.split('.')[0]}, which is not installed; "
                          f"install wmrsim's '{extra}' extra: pip install 'wmrsim[{extra}]'") \
            from e


def _num(v: float):
    return float(v) if np.isfinite(v) else None


def _scalars_schema(names, units) -> dict:
    s = schema("Scalars")
    for n, u in zip(names, units):
        s["properties"][n] = {"type": ["number", "null"], "description": u}
    return s


def _time(ns: int) -> dict:
    sec, nsec = split_ns(ns)
    return {"sec": sec, "nsec": nsec}


def _tf(ns: int, parent: str, child: str, x: float, y: float, q) -> dict:
    return {"timestamp": _time(ns), "parent_frame_id": parent, "child_frame_id": child,
            "translation": {"x": float(x), "y": float(y), "z": 0.0},
            "rotation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]),
                         "w": float(q[3])}}


def frame_transforms(traj, layout: Layout, stamps: list[int], *, world_frame: str = "world",
                     base_frame: str = "base_link", frame_prefix: str = "") -> list[list[dict]]:
    """The ``foxglove.FrameTransform`` messages (dicts) of each sample: a list per sample of
    ``world → base_link``, ``world → trailer_<i>``, ``base_link → wheel_<w>`` (wheel centre,
    rotation ``q_z(ψ) ⊗ q_y(spin angle)``); a frame whose pose is not finite at a sample is
    left out of that sample."""
    from .frames import joint_values

    base = frame_prefix + base_frame
    frames = [(world_frame, base, layout.pose)] + [
        (world_frame, frame_prefix + f, cols) for f, cols in layout.links]
    per = [[] for _ in stamps]
    for parent, child, cols in frames:
        x, y, th = (np.asarray(traj[c], dtype=float) for c in cols)
        q = yaw_quaternion(th)
        for k, ns in enumerate(stamps):
            if np.isfinite(x[k]) and np.isfinite(y[k]) and np.isfinite(th[k]):
                per[k].append(_tf(ns, parent, child, x[k], y[k], q[k]))
    joints = {j.name: j for j in layout.joints}
    n = len(stamps)
    for w in layout.wheels:
        spin = joint_values(traj, joints[w.spin])[0] if w.spin in joints else np.zeros(n)
        psi = w.heading(traj)
        q = wheel_quaternion(psi, spin)
        cx, cy = w.x + w.offset * np.cos(psi), w.y + w.offset * np.sin(psi)
        for k, ns in enumerate(stamps):
            if np.all(np.isfinite(q[k])):
                per[k].append(_tf(ns, base, f"{frame_prefix}wheel_{w.name}", cx[k], cy[k],
                                  q[k]))
    return per


def to_mcap(traj, path, *, start=0, world_frame: str = "world", base_frame: str = "base_link",
            frame_prefix: str = "", topic_prefix: str = "", layout: Layout | None = None,
            drawing=None, steer_columns=None, reference=None, streams=()) -> dict:
    """Write ``traj`` (a :class:`~wmrsim.sim.Trajectory`) as an MCAP file for Foxglove at
    ``path``, atomically (a temporary file beside it, renamed when complete).

    ``start``: ROS time of ``t = 0`` (int nanoseconds, or seconds as a float/str; default 0);
    every message's log and publish time is its sample's stamp
    (:func:`~wmrsim.export.frames.stamps_ns`). ``world_frame``/``base_frame``: the frame ids;
    ``frame_prefix`` goes in front of every robot frame (``base_link``, trailers, wheels) and
    ``topic_prefix`` in front of every topic (several robots in one scene). ``layout``: the
    frames and joints (default :func:`~wmrsim.export.frames.layout_for`); ``drawing``: a
    :class:`~wmrsim.viz.draw.RobotDrawing` whose wheels become the wheel frames
    (:func:`~wmrsim.export.frames.with_drawing`; the wheel-table models need it for theirs),
    steered by the trajectory's ``steer_columns`` (one per steering group). ``reference``:
    ``(t, pose)`` — (m,) [s] and (m, 3) ``[X, Y, θ]`` — a requested path (a path scenario's
    ``scn.path.t, scn.path.pose``), written as one ``foxglove.PosesInFrame`` on
    ``/reference`` at the first stamp. ``streams``: a run's sensor streams
    (:func:`~wmrsim.export.folder.read_sensor_streams`), each on
    ``/sensors/<name>`` (:mod:`wmrsim.export.sensor_streams`), the mounted sensors' frames
    on ``/tf_static``.

    Returns a report: ``{"file", "format", "messages": {topic: count}, "frames", "twist",
    "notes", "skipped": {topic: samples left out as not finite}}``. Needs the ``mcap`` package
    (``pip install 'wmrsim[ros]'``; ImportError naming it otherwise); :class:`InputError` for a
    negative start or a trajectory without a planar pose.
    """
    from .frames import parse_start

    start_ns = parse_start(start)
    traj = as_applied(traj)
    layout = layout or layout_for(traj)
    if drawing is not None:
        layout = with_drawing(layout, traj, drawing, steer_columns)
    ref = _reference(reference)
    return _write(path, [(traj, layout, frame_prefix, topic_prefix, ref)], start_ns,
                  world_frame, base_frame, streams)


def _reference(reference):
    """``(t, pose)`` checked: (m,) and (m, 3) finite floats; None passes through."""
    if reference is None:
        return None
    from ..errors import InputError

    try:
        t, pose = (np.asarray(a, dtype=float) for a in reference)
    except (TypeError, ValueError):
        raise InputError("expected (t, pose): (m,) times [s] and (m, 3) poses",
                         "argument reference") from None
    if t.ndim != 1 or pose.shape != (t.size, 3) or not (np.all(np.isfinite(t))
                                                       and np.all(np.isfinite(pose))):
        raise InputError(f"t {t.shape}, pose {pose.shape}; expected finite (m,) and (m, 3)",
                         "argument reference")
    return t, pose


def to_mcap_robots(trajs, path, *, start=0, world_frame: str = "world",
                   base_frame: str = "base_link", prefix: str = "robot_{i}") -> dict:
    """Several robots in one MCAP file (e.g. the kept robots of a sweep): robot ``i``'s
    frames are prefixed ``robot_<i>/`` (``robot_3/base_link``) and its topics
    ``/robot_<i>`` (``/robot_3/tf``), ``prefix`` being the format of that name; everything else
    as :func:`to_mcap`, all robots on the same clock. Returns the report of :func:`to_mcap`
    over all robots."""
    from .frames import parse_start

    start_ns = parse_start(start)
    items = []
    for i, tr in enumerate(trajs):
        tr = as_applied(tr)
        name = prefix.format(i=i)
        items.append((tr, layout_for(tr), f"{name}/", f"/{name}", None))
    return _write(path, items, start_ns, world_frame, base_frame)


def _write(path, items, start_ns: int, world_frame: str, base_frame: str,
           streams=()) -> dict:
    """Write the robots ``items`` — ``(traj, layout, frame_prefix, topic_prefix, reference)``
    each — into one MCAP file at ``path``, atomically; the report of :func:`to_mcap`."""
    mw = need("mcap.writer", "ros")
    counts: dict[str, int] = {}
    frames_seen: list[str] = []
    skipped: dict[str, int] = {}
    notes: list[str] = []
    with atomic_path(path, magic=(MCAP_MAGIC,), what="MCAP") as tmp, open(tmp, "wb") as f:
        w = mw.Writer(f)
        w.start(profile="", library="wmrsim")
        sids: dict[str, int] = {}

        def channel(topic, sname, sdict):
            data = json.dumps(sdict).encode()
            key = sname + "\0" + data.decode()
            if key not in sids:
                sids[key] = w.register_schema(sname, "jsonschema", data)
            counts[topic] = 0
            return w.register_channel(topic, "json", sids[key])

        def emit(cid, topic, ns, msg):
            w.add_message(cid, log_time=ns, publish_time=ns, sequence=counts[topic],
                          data=json.dumps(msg, allow_nan=False, separators=(",", ":")).encode())
            counts[topic] += 1

        for traj, layout, frame_prefix, topic_prefix, ref in items:
            n_bad = _write_robot(channel, emit, frames_seen, traj, layout, start_ns,
                                 world_frame, base_frame, frame_prefix, topic_prefix, ref)
            if n_bad:
                skipped[topic_prefix + "/tf"] = n_bad
            notes += [nt for nt in layout.notes if nt not in notes]
        if streams:
            _write_streams(channel, emit, streams, start_ns, world_frame, base_frame,
                           items[0][2], items[0][3])
        traj, layout = items[0][0], items[0][1]
        w.add_metadata("wmrsim", {
            "model": str(traj.model), "status": str(traj.status), "message": str(traj.message),
            "twist": layout.twist_source, "start_ns": str(start_ns),
            "robots": str(len(items)),
            "units": json.dumps(dict(zip(("t",) + traj.names, ("s",) + traj.units)))})
        w.finish()
    return {"file": str(path), "format": "mcap", "messages": counts, "frames": frames_seen,
            "twist": items[0][1].twist_source, "notes": notes, "skipped": skipped}


def _write_streams(channel, emit, streams, start_ns, world_frame, base_frame, frame_prefix,
                   topic_prefix) -> None:
    """The sensor streams on ``<topic_prefix>/sensors/<name>`` and the mounted sensors'
    frames ``base_link → <name>`` on ``/tf_static`` at the first stamp of any stream
    (:mod:`wmrsim.export.sensor_streams`)."""
    from .sensor_streams import mcap_channel_kind, mcap_messages, mounted

    first = None
    for rec in streams:
        stamps = stamps_ns(rec.t, start_ns, max_sec=2**32 - 1)
        topic = f"{topic_prefix}/sensors/{rec.name}"
        kind = mcap_channel_kind(rec)
        sch = schema(kind.split(".")[1]) if kind.startswith("foxglove.") else \
            _scalars_schema(rec.columns, [str(rec.units.get(c, "")) for c in rec.columns])
        cid = channel(topic, kind, sch)
        for ns, m in mcap_messages(rec, stamps, _time, world_frame=world_frame,
                                   frame_prefix=frame_prefix):
            emit(cid, topic, ns, m)
        if stamps:
            first = stamps[0] if first is None else min(first, stamps[0])
    mounts = mounted(streams)
    if mounts and first is not None:
        topic = f"{topic_prefix}/tf_static"
        cid = channel(topic, "foxglove.FrameTransform", schema("FrameTransform"))
        for name, rx, ry in mounts:
            emit(cid, topic, first, _tf(first, frame_prefix + base_frame, frame_prefix + name,
                                        rx, ry, (0.0, 0.0, 0.0, 1.0)))


def _write_robot(channel, emit, frames_seen, traj, layout, start_ns, world_frame, base_frame,
                 frame_prefix, topic_prefix, reference=None) -> int:
    """One robot's channels and messages; returns how many samples had no finite pose."""
    stamps = stamps_ns(traj.t, start_ns, max_sec=2**32 - 1)
    tfs = frame_transforms(traj, layout, stamps, world_frame=world_frame,
                           base_frame=base_frame, frame_prefix=frame_prefix)
    groups = [(g, names, units, arr) for g, names, units, arr in (
        ("states", traj.state_names, traj.state_units, traj.x),
        ("inputs", traj.input_names, traj.input_units, traj.u),
        ("derived", traj.derived_names, traj.derived_units, traj.derived)) if names]
    x, y, th = (np.asarray(traj[c], dtype=float) for c in layout.pose)
    fine = np.isfinite(x) & np.isfinite(y) & np.isfinite(th)
    tf_topic, path_topic = topic_prefix + "/tf", topic_prefix + "/path"
    tf_id = channel(tf_topic, "foxglove.FrameTransform", schema("FrameTransform"))
    path_id = channel(path_topic, "foxglove.PosesInFrame", schema("PosesInFrame"))
    gid = {g: channel(f"{topic_prefix}/{g}", "wmrsim.Scalars", _scalars_schema(names, units))
           for g, names, units, _ in groups}
    t = np.asarray(traj.t, dtype=float)
    if stamps:
        q = yaw_quaternion(th)
        poses = [{"position": {"x": float(x[k]), "y": float(y[k]), "z": 0.0},
                  "orientation": dict(zip("xyzw", map(float, q[k])))}
                 for k in range(len(stamps)) if fine[k]]
        emit(path_id, path_topic, stamps[0],
             {"timestamp": _time(stamps[0]), "frame_id": world_frame, "poses": poses})
        if reference is None:        # a closed loop's reference, as its time law ran
            reference = reference_poses(traj, layout)
        if reference is not None:
            rt = topic_prefix + "/reference"
            rid = channel(rt, "foxglove.PosesInFrame", schema("PosesInFrame"))
            rp = reference[1]
            rq = yaw_quaternion(rp[:, 2])
            emit(rid, rt, stamps[0], {
                "timestamp": _time(stamps[0]), "frame_id": world_frame,
                "poses": [{"position": {"x": float(a[0]), "y": float(a[1]), "z": 0.0},
                           "orientation": dict(zip("xyzw", map(float, b)))}
                          for a, b in zip(rp, rq)]})
    ref_now = reference_poses(traj, layout)
    if ref_now is not None and stamps:
        rp_topic = topic_prefix + "/reference_pose"
        rp_id = channel(rp_topic, "foxglove.PoseInFrame", schema("PoseInFrame"))
        rx, ry, rth = (np.asarray(traj[c], dtype=float) for c in layout.reference)
        rq = yaw_quaternion(rth)
    for k, ns in enumerate(stamps):
        if ref_now is not None and np.isfinite(rx[k]) and np.isfinite(ry[k]) \
                and np.isfinite(rth[k]):
            emit(rp_id, rp_topic, ns, {
                "timestamp": _time(ns), "frame_id": world_frame,
                "pose": {"position": {"x": float(rx[k]), "y": float(ry[k]), "z": 0.0},
                         "orientation": dict(zip("xyzw", map(float, rq[k])))}})
        for m in tfs[k]:
            if m["child_frame_id"] not in frames_seen:
                frames_seen.append(m["child_frame_id"])
            emit(tf_id, tf_topic, ns, m)
        for g, names, _, arr in groups:
            msg = {"timestamp": _time(ns), "t": float(t[k])}
            msg.update({nm: _num(arr[k, j]) for j, nm in enumerate(names)})
            emit(gid[g], f"{topic_prefix}/{g}", ns, msg)
    return int(np.sum(~fine))
