"""Simulated sensors on the robot's own model.

* :mod:`.motion` — :func:`motion_at`: a body point's exact velocity and acceleration
* :mod:`.noise` — inertial noise (white noise density, bias random walk) and
  :func:`allan_deviation`
* :mod:`.devices` — :class:`Gyro`, :class:`Accelerometer`, :class:`Gnss`,
  :class:`RangeBearing`
* :mod:`.encoders` — :class:`Encoders`: wheel ticks from the wheel angles integrated with the
  robot
* :mod:`.lidar` — :class:`Lidar` and :func:`ray_cast`: a 2D scanner against a polygon map
* :mod:`.stream` — :class:`Stream`, a sensor's messages
* :mod:`.run` — :func:`simulate_sensors`: a run measured by its sensors

See docs/sensors.md.
"""

from __future__ import annotations

from .devices import STANDARD_GRAVITY, Accelerometer, Gnss, Gyro, RangeBearing
from .encoders import Encoders, WithWheelAngles, spin_sources
from .lidar import Lidar, ray_cast, segments_of
from .motion import Motion, motion_at
from .noise import allan_deviation, fit_allan, imu_noise
from .run import simulate_sensors
from .stream import Stream

__all__ = ["Encoders", "WithWheelAngles", "spin_sources", "Lidar", "ray_cast", "segments_of",
           "Accelerometer", "Gnss", "Gyro", "RangeBearing", "STANDARD_GRAVITY", "Motion",
           "motion_at", "allan_deviation", "fit_allan", "imu_noise", "simulate_sensors",
           "Stream"]
