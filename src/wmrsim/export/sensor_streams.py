"""A run's sensor streams (``sensors/<name>.csv``, listed in ``meta.json``'s ``sensors``) as
ROS 2 and Foxglove messages, for :func:`~wmrsim.export.rosbag.to_rosbag2` and
:func:`~wmrsim.export.mcap_file.to_mcap`.

Each stream goes on the topic ``<topic_prefix>/sensors/<name>``, one message per stamp:

================= ====================================== ======================================
sensor            rosbag2                                MCAP (JSON)
================= ====================================== ======================================
``gyro``          ``sensor_msgs/msg/Imu``                ``wmrsim.Scalars``
``accelerometer`` ``sensor_msgs/msg/Imu``                ``wmrsim.Scalars``
``encoders``      ``sensor_msgs/msg/JointState``         ``wmrsim.Scalars``
``gnss``          ``geometry_msgs/msg/                   ``foxglove.PoseInFrame``
                  PoseWithCovarianceStamped``
``range_bearing`` ``std_msgs/msg/Float64MultiArray``     ``wmrsim.Scalars`` (a row per
                                                         landmark seen)
``lidar``         ``sensor_msgs/msg/LaserScan``          ``foxglove.LaserScan``
================= ====================================== ======================================

Conventions (and why):

* **Imu**: each inertial sensor is its own topic; what it does not measure is marked as ROS's
  ``sensor_msgs/Imu`` asks, element 0 of that covariance ``-1``: always the orientation (no
  orientation estimate), the linear acceleration on a gyro's topic, the angular velocity on
  an accelerometer's. The covariances of what it measures are the white noise's discrete
  variance ``σ² = N² · rate_hz`` (the noise density N of :mod:`wmrsim.sensors.noise`) on the
  diagonal; the bias (random walk) is not in them. A z-axis gyro's x and y rates are 0 with
  variance 0 (planar motion). Frame: ``base_link``.
* **JointState** (encoders): ``name`` the wheels' joints ``wheel_<w>``, ``position`` the angle
  the ticks read (``phi_<w>`` = ticks · 2π / N) [rad]; no velocity, no effort.
* **GNSS** as ``PoseWithCovarianceStamped`` in the ``world`` frame, not ``NavSatFix``: the
  simulated fix is a position in the world's metres, and a ``NavSatFix`` needs a geodetic
  datum (latitude, longitude, altitude of the world's origin) that a scenario does not give.
  The position's variance is ``sigma²`` for x and y; z, roll, pitch and yaw are not measured:
  variance 10⁶ (a "don't know" for fusion filters such as robot_localization), orientation
  the identity.
* **Range–bearing** has no standard ROS message: each instant's landmarks seen are one
  ``Float64MultiArray``, ``data = [landmark, range, bearing, …]`` with ``layout.dim`` =
  ``("landmarks", k, 3k), ("landmark_range_bearing", 3, 3)``, ranges in m and bearings in rad
  (the stamp is the bag's time: the message has no header).
* **LaserScan**: ``angle_min`` … ``angle_max`` the beams of ``fov`` (from the body's x axis),
  ``range_max`` the sensor's ``max_range``, ``range_min`` 0, ``scan_time`` 1 / rate; a beam with
  no return is ``+inf`` (REP 117). Frame: ``<frame_prefix><name>``, placed on the body by
  ``/tf_static`` (``base_link → <name>`` at its mount), as for every sensor with a ``mount``.

Only the measured values go out; the truth columns stay in the CSV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SensorRecord", "KINDS", "UNMEASURED_VARIANCE", "mounted", "ros_messages",
           "mcap_channel_kind", "mcap_messages"]

#: The kinds of stream the exporters know.
KINDS = ("gyro", "accelerometer", "encoders", "gnss", "range_bearing", "lidar")
#: The variance written for a pose component a GNSS fix does not measure [m², rad²].
UNMEASURED_VARIANCE = 1e6


@dataclass(frozen=True)
class SensorRecord:
    """One stream of a run folder: ``name``, ``kind`` (:data:`KINDS`), stamps ``t`` (k,) [s],
    ``columns`` (m,) and ``values`` (k, m) as in the CSV, and the ``settings``, ``info`` and
    ``units`` (column → unit) that ``meta.json`` keeps for it."""

    name: str
    kind: str
    t: np.ndarray
    columns: tuple[str, ...]
    values: np.ndarray
    settings: dict
    info: dict
    units: dict

    def __getitem__(self, column: str) -> np.ndarray:
        return self.values[:, self.columns.index(column)]


def mounted(records) -> list[tuple[str, float, float]]:
    """``(name, r_x, r_y)`` of each stream whose sensor has a ``mount`` [m, body frame]."""
    out = []
    for r in records:
        m = r.settings.get("mount")
        if m is not None:
            out.append((r.name, float(m[0]), float(m[1])))
    return out


def _variance(rec: SensorRecord) -> float:
    """The discrete white-noise variance ``N² · rate_hz`` of an inertial stream."""
    return float(rec.settings.get("noise_density", 0.0)) ** 2 * float(rec.settings["rate_hz"])


def _wheels(rec: SensorRecord) -> list[str]:
    return [c[len("phi_"):] for c in rec.columns if c.startswith("phi_")]


def _rb_groups(rec: SensorRecord) -> list[tuple[int, np.ndarray]]:
    """Range–bearing rows grouped by stamp: ``(first row, rows (j, 3))`` per instant."""
    if rec.t.size == 0:
        return []
    cut = np.flatnonzero(np.diff(rec.t) > 0) + 1
    starts = np.concatenate([[0], cut])
    return [(int(s), rec.values[s:e]) for s, e in zip(starts, np.append(cut, rec.t.size))]


def _scan(rec: SensorRecord) -> tuple[float, float, float, float]:
    """``(angle_min, angle_max, angle_increment, max_range)`` of a lidar stream."""
    a0 = float(rec.info["angle_min"])
    inc = float(rec.info["angle_increment"])
    n = len(rec.columns)
    return a0, a0 + inc * (n - 1), inc, float(rec.settings["max_range"])


def _ranges(rec: SensorRecord, k: int, rmax: float) -> np.ndarray:
    r = np.asarray(rec.values[k], float)
    return np.where(r >= rmax, math.inf, r)


def ros_messages(rec: SensorRecord, T, header, stamps, *, world_frame: str, base_frame: str,
                 frame_prefix: str):
    """``(type, [(ns, message), ...])`` of one stream for rosbag2 (module docstring): ``T``
    the type store's classes, ``header(ns, frame)`` a ``std_msgs/Header``, ``stamps`` (k,)
    [ns]."""
    base = frame_prefix + base_frame
    vec = T["geometry_msgs/msg/Vector3"]
    quat = T["geometry_msgs/msg/Quaternion"]
    kind = rec.kind
    if kind in ("gyro", "accelerometer"):
        var = _variance(rec)
        unknown = np.zeros(9)
        unknown[0] = -1.0                  # sensor_msgs/Imu: "no estimate of this field"
        if kind == "gyro":
            w_cov, a_cov = np.diag([0.0, 0.0, var]).ravel(), unknown
        else:
            w_cov, a_cov = unknown, np.diag([var] * 3).ravel()
        msgs = []
        for k, ns in enumerate(stamps):
            if kind == "gyro":
                w, a = vec(0.0, 0.0, float(rec["omega_z"][k])), vec(0.0, 0.0, 0.0)
            else:
                w = vec(0.0, 0.0, 0.0)
                a = vec(*(float(rec[c][k]) for c in ("a_x", "a_y", "a_z")))
            msgs.append((ns, T["sensor_msgs/msg/Imu"](
                header=header(ns, base), orientation=quat(0.0, 0.0, 0.0, 1.0),
                orientation_covariance=unknown.copy(), angular_velocity=w,
                angular_velocity_covariance=w_cov.copy(), linear_acceleration=a,
                linear_acceleration_covariance=a_cov.copy())))
        return "sensor_msgs/msg/Imu", msgs
    if kind == "encoders":
        wheels = _wheels(rec)
        return "sensor_msgs/msg/JointState", [
            (ns, T["sensor_msgs/msg/JointState"](
                header=header(ns, base), name=[f"wheel_{w}" for w in wheels],
                position=np.array([rec[f"phi_{w}"][k] for w in wheels], np.float64),
                velocity=np.zeros(0, np.float64), effort=np.zeros(0, np.float64)))
            for k, ns in enumerate(stamps)]
    if kind == "gnss":
        s2 = float(rec.settings.get("sigma", 0.0)) ** 2
        cov = np.diag([s2, s2] + [UNMEASURED_VARIANCE] * 4).ravel()
        return "geometry_msgs/msg/PoseWithCovarianceStamped", [
            (ns, T["geometry_msgs/msg/PoseWithCovarianceStamped"](
                header=header(ns, world_frame),
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](float(rec["x"][k]),
                                                              float(rec["y"][k]), 0.0),
                        orientation=quat(0.0, 0.0, 0.0, 1.0)), cov.copy())))
            for k, ns in enumerate(stamps)]
    if kind == "range_bearing":
        dim = T["std_msgs/msg/MultiArrayDimension"]
        msgs = []
        for first, rows in _rb_groups(rec):
            j = rows.shape[0]
            msgs.append((stamps[first], T["std_msgs/msg/Float64MultiArray"](
                layout=T["std_msgs/msg/MultiArrayLayout"](
                    dim=[dim("landmarks", j, 3 * j), dim("landmark_range_bearing", 3, 3)],
                    data_offset=0),
                data=np.asarray(rows, np.float64).ravel())))
        return "std_msgs/msg/Float64MultiArray", msgs
    a0, a1, inc, rmax = _scan(rec)
    rate = float(rec.settings["rate_hz"])
    return "sensor_msgs/msg/LaserScan", [
        (ns, T["sensor_msgs/msg/LaserScan"](
            header=header(ns, frame_prefix + rec.name), angle_min=a0, angle_max=a1,
            angle_increment=inc, time_increment=0.0, scan_time=1.0 / rate, range_min=0.0,
            range_max=rmax, ranges=_ranges(rec, k, rmax).astype(np.float32),
            intensities=np.zeros(0, np.float32)))
        for k, ns in enumerate(stamps)]


def mcap_channel_kind(rec: SensorRecord) -> str:
    """The schema of one stream's MCAP channel (module docstring): ``"foxglove.LaserScan"``,
    ``"foxglove.PoseInFrame"`` or ``"wmrsim.Scalars"`` (its columns, with their units)."""
    return {"lidar": "foxglove.LaserScan", "gnss": "foxglove.PoseInFrame"}.get(
        rec.kind, "wmrsim.Scalars")


def mcap_messages(rec: SensorRecord, stamps, time_of, *, world_frame: str,
                  frame_prefix: str) -> list[tuple[int, dict]]:
    """``[(ns, message dict), ...]`` of one stream on its MCAP channel (:func:`mcap_channel_kind`):
    ``time_of(ns)`` the ``{sec, nsec}`` of a stamp."""
    out = []
    if rec.kind == "lidar":
        a0, a1, inc, rmax = _scan(rec)
        for k, ns in enumerate(stamps):
            r = _ranges(rec, k, rmax)
            # JSON has no infinity: Foxglove reads a range past range_max as no return
            out.append((ns, {"timestamp": time_of(ns), "frame_id": frame_prefix + rec.name,
                             "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                      "orientation": {"x": 0.0, "y": 0.0, "z": 0.0,
                                                      "w": 1.0}},
                             "start_angle": a0, "end_angle": a1,
                             "ranges": [float(v) if math.isfinite(v) else None for v in r],
                             "intensities": []}))
        return out
    if rec.kind == "gnss":
        for k, ns in enumerate(stamps):
            out.append((ns, {"timestamp": time_of(ns), "frame_id": world_frame,
                             "pose": {"position": {"x": float(rec["x"][k]),
                                                   "y": float(rec["y"][k]), "z": 0.0},
                                      "orientation": {"x": 0.0, "y": 0.0, "z": 0.0,
                                                      "w": 1.0}}}))
        return out
    for k, ns in enumerate(stamps):
        msg = {"timestamp": time_of(ns), "t": float(rec.t[k])}
        msg.update({c: (float(v) if math.isfinite(v) else None)
                    for c, v in zip(rec.columns, rec.values[k])})
        out.append((ns, msg))
    return out
