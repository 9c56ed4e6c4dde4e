"""Robot logs from rosbag2 and MCAP recordings (optional extra ``ros``: ``pip install
'wmrsim[ros]'``), as the same :class:`~wmrsim.inputs.logs.Log` a CSV file gives.

Topics of these message types become columns (SI units, as ROS defines them):

=============================  ============================================================
``nav_msgs/msg/Odometry``      ``x``, ``y`` [m] (pose.position), ``theta`` [rad] (yaw of
                               pose.orientation: ``atan2(2(wz + xy), 1 − 2(y² + z²))``,
                               unwrapped), ``vx``, ``vy`` [m/s] (twist.linear), ``omega``
                               [rad/s] (twist.angular.z)
``geometry_msgs/msg/Twist``    ``v``, ``vy`` [m/s] (linear.x, .y), ``omega`` [rad/s]
``geometry_msgs/msg/TwistStamped``  the same, from ``twist``
``sensor_msgs/msg/JointState`` per joint ``<name>_position`` [rad], ``<name>_velocity``
                               [rad/s], ``<name>_effort`` [N m] (those the message fills)
=============================  ============================================================

A message's time is its ``header.stamp`` where it has one, else the time the recorder
received it; times start at 0 at the first message read. With several topics the first is the
clock: the others are interpolated linearly onto its times (their first and last values hold
outside their own span) — say so in a report, since interpolating a measured stream adds
error. Column names clash between topics of one type: give each topic a prefix,
``{"/odom": "", "/cmd_vel": "cmd_"}``.

What is read: a rosbag2 folder (``metadata.yaml`` and its ``.db3`` or ``.mcap`` files, sqlite3
or mcap storage) or a single ROS 2 ``.mcap`` / ``.db3`` file — an MCAP file of profile
``ros2`` with CDR messages. An MCAP of another profile, such as the JSON channels ``wmrsim
export --to mcap`` writes for Foxglove, is refused with a message saying so (``wmrsim export
--to rosbag2`` writes a recording this module reads). As for CSV logs
(:mod:`wmrsim.inputs.logs`): the file, and every file of a folder, must be a regular file (a
FIFO, a device or a socket is refused before anything opens it); a topic has at most
:data:`~wmrsim.inputs.logs.MAX_LOG_ROWS` messages (more are refused as soon as counted); a
topic named twice is an error; and messages quote the recording's topic names only when plain
(:mod:`wmrsim.inputs._text`), never more than the first line of the reader's own error.
"""

from __future__ import annotations

import math
import stat
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import InputError, shown, suggest
from ._text import check_regular, names_shown, plain_names, quoted
from .logs import MAX_LOG_BYTES, MAX_LOG_ROWS, Log

__all__ = ["read_bag", "BAG_TYPES", "is_bag", "check_recording", "mcap_profile"]

#: The message types read, and their columns' units.
BAG_TYPES = {
    "nav_msgs/msg/Odometry": {"x": "m", "y": "m", "theta": "rad", "vx": "m/s", "vy": "m/s",
                              "omega": "rad/s"},
    "geometry_msgs/msg/Twist": {"v": "m/s", "vy": "m/s", "omega": "rad/s"},
    "geometry_msgs/msg/TwistStamped": {"v": "m/s", "vy": "m/s", "omega": "rad/s"},
    "sensor_msgs/msg/JointState": {},
}


def is_bag(path: str | Path) -> bool:
    """A rosbag2 folder (with ``metadata.yaml``) or an ``.mcap`` / ``.db3`` file (by its name:
    nothing is opened)."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").exists()) or p.suffix in (".mcap", ".db3")


def check_recording(path: str | Path) -> None:
    """:class:`~wmrsim.errors.InputError` naming ``path`` unless it is a regular ``.mcap`` /
    ``.db3`` file or a folder whose entries are all regular files or folders (a rosbag2
    folder): FIFOs, devices and sockets — which a reader opening them could wait on for ever
    — are refused before anything is opened (links are followed to what they name)."""
    p = Path(path)
    st = check_regular(p, "a rosbag2 folder or an .mcap / .db3 recording", folder=True)
    if stat.S_ISDIR(st.st_mode):
        try:
            entries = sorted(p.iterdir())[:10_000]
        except OSError as e:
            raise InputError(f"cannot list the recording folder: {e.strerror or e}",
                             str(p)) from None
        for q in entries:
            st = check_regular(q, "a file of a rosbag2 recording", folder=True)
            if q.name == "metadata.yaml" and st.st_size > MAX_LOG_BYTES:
                raise InputError(f"is {st.st_size} bytes; a recording's metadata of over "
                                 f"{MAX_LOG_BYTES} bytes is not read", str(q))


#: The first bytes of an MCAP file.
_MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_profile(path: str | Path) -> str | None:
    """The profile of an MCAP file's header record (``"ros2"`` for a ROS 2 recording, ``""``
    for the JSON channels of ``wmrsim export --to mcap``), ``None`` if it is no MCAP file."""
    import struct

    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    if not head.startswith(_MCAP_MAGIC) or len(head) < 22 or head[8] != 0x01:
        return None
    (n,) = struct.unpack_from("<I", head, 17)
    if n > 256 or 21 + n > len(head):
        return None
    return head[21:21 + n].decode("utf-8", "replace")


def _reader_error(e: Exception, p: Path) -> InputError:
    """rosbags' error as an :class:`InputError`: the first line of its message only (a YAML
    error goes on to quote the file), and what ``fit`` reads for an MCAP of another profile."""
    first = (str(e).strip().splitlines() or [type(e).__name__])[0]
    if p.suffix == ".mcap" and p.is_file():
        prof = mcap_profile(p)
        if prof is not None and prof != "ros2":
            what = ("no profile (JSON channels, as `wmrsim export --to mcap` writes them for "
                    "Foxglove)" if prof == "" else f"profile {quoted(prof)}")
            return InputError(f"an MCAP file of {what}; fit reads ROS 2 recordings: MCAP "
                              "files of profile 'ros2' (CDR messages) or rosbag2 folders — "
                              "`wmrsim export --to rosbag2` writes one", str(p))
    return InputError(f"cannot read the recording: {first[:160]}", str(p))


def _twist(t) -> dict:
    return {"v": t.linear.x, "vy": t.linear.y, "omega": t.angular.z}


def _row(msg, msgtype: str) -> dict:
    if msgtype == "nav_msgs/msg/Odometry":
        q = msg.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        tw = msg.twist.twist
        return {"x": msg.pose.pose.position.x, "y": msg.pose.pose.position.y, "theta": yaw,
                "vx": tw.linear.x, "vy": tw.linear.y, "omega": tw.angular.z}
    if msgtype == "geometry_msgs/msg/Twist":
        return _twist(msg)
    if msgtype == "geometry_msgs/msg/TwistStamped":
        return _twist(msg.twist)
    out = {}
    for k, name in enumerate(msg.name):
        for field, arr in (("position", msg.position), ("velocity", msg.velocity),
                           ("effort", msg.effort)):
            if len(arr) > k:
                out[f"{name}_{field}"] = float(arr[k])
    return out


def _unit(col: str, msgtype: str) -> str:
    if msgtype == "sensor_msgs/msg/JointState":
        return {"position": "rad", "velocity": "rad/s", "effort": "N m"}[col.rsplit("_", 1)[1]]
    return BAG_TYPES[msgtype][col]


def read_bag(path: str | Path, topics: Mapping[str, str] | list[str]) -> Log:
    """Read ``topics`` (a list, or a mapping topic → column prefix) of a rosbag2 folder or
    MCAP file into a :class:`~wmrsim.inputs.logs.Log` (module docstring). Errors
    (:class:`~wmrsim.errors.InputError`) name the file and the topic."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError("reading rosbag2/MCAP logs needs the optional package rosbags: "
                         "pip install 'wmrsim[ros]'", str(path)) from None
    p = Path(path)
    f = str(p)
    if not isinstance(topics, Mapping):
        topics = list(topics)
        dup = next((t for t in topics if topics.count(t) > 1), None)
        if dup is not None:
            raise InputError(f"topic {shown(dup)} is named twice; name each topic once", f)
    prefixes = dict(topics) if isinstance(topics, Mapping) else {t: "" for t in topics}
    if not prefixes:
        raise InputError("no topic named; give the topics to read", f)
    check_recording(p)
    store = get_typestore(Stores.LATEST)
    series: dict[str, tuple[list, list, dict]] = {}
    try:
        with AnyReader([p], default_typestore=store) as reader:
            have = {c.topic: c.msgtype for c in reader.connections}
            for top in prefixes:
                if top not in have:
                    raise InputError(f"no topic {shown(top)}"
                                     f"{suggest(str(top), plain_names(have))} in the "
                                     f"recording; it has {names_shown(sorted(have), 'topics')}",
                                     f)
                if have[top] not in BAG_TYPES:
                    raise InputError(f"topic {shown(top)} is {quoted(have[top], 60)}; readable "
                                     f"types: {', '.join(BAG_TYPES)}", f)
            conns = [c for c in reader.connections if c.topic in prefixes]
            for conn, stamp, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                h = getattr(msg, "header", None)
                t = (h.stamp.sec + 1e-9 * h.stamp.nanosec) if h is not None else 1e-9 * stamp
                ts, rows, units = series.setdefault(conn.topic, ([], [], {}))
                if len(ts) >= MAX_LOG_ROWS:
                    raise InputError(f"topic {shown(conn.topic)} has more than {MAX_LOG_ROWS} "
                                     f"messages; a log has at most {MAX_LOG_ROWS} rows", f)
                row = _row(msg, conn.msgtype)
                ts.append(t)
                rows.append(row)
                for k in row:
                    units.setdefault(k, _unit(k, conn.msgtype))
    except InputError:
        raise
    except Exception as e:  # rosbags' own errors: a folder that is no bag, a broken file
        raise _reader_error(e, p) from None
    clock = next(iter(prefixes))
    if clock not in series or len(series[clock][0]) < 2:
        raise InputError(f"topic {clock!r} has fewer than 2 messages", f)
    t_clock = np.asarray(series[clock][0])
    order = np.argsort(t_clock, kind="stable")
    t_clock = t_clock[order]
    bad = np.flatnonzero(np.diff(t_clock) <= 0)
    if bad.size:
        raise InputError(f"topic {clock!r}: messages {bad[0]} and {bad[0] + 1} have the same "
                         f"time {t_clock[bad[0]]!r}; times must be strictly increasing", f)
    t0 = t_clock[0]
    names, units, cols = [], [], []
    for top, prefix in prefixes.items():
        if top not in series:
            raise InputError(f"topic {top!r} has no message", f)
        ts, rows, us = series[top]
        tt = np.asarray(ts)
        o = np.argsort(tt, kind="stable")
        for k, u in us.items():
            vals = np.array([r.get(k, np.nan) for r in rows], float)[o]
            if k == "theta":
                vals = np.unwrap(vals)
            if not np.all(np.isfinite(vals)):
                raise InputError(f"topic {top!r}: {k} is missing or not finite in "
                                 f"{int(np.sum(~np.isfinite(vals)))} messages", f)
            v = vals[order] if top == clock else np.interp(t_clock, tt[o], vals)
            name = prefix + k
            if name in names:
                raise InputError(f"column {name!r} comes from two topics; give them "
                                 f"prefixes, e.g. {{{shown(top)}: \"{top.strip('/')}_\"}}", f)
            names.append(name)
            units.append(u)
            cols.append(v)
    n = t_clock.size
    return Log(file=f, t=t_clock - t0, names=tuple(names), units=tuple(units),
               data=np.column_stack(cols) if cols else np.zeros((n, 0)),
               lines=np.arange(1, n + 1), comments=(f"topics {', '.join(prefixes)}; clock "
                                                    f"{clock}",), time="t")
