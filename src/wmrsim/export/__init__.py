"""Data out to the robotics ecosystem: MCAP for Foxglove, rosbag2, NetCDF-4 and Zarr.

* :func:`to_mcap` — frame transforms, the driven path and every column on JSON channels
  (:mod:`.mcap_file`; ``pip install 'wmrsim[ros]'``); :func:`to_mcap_robots` — several
  robots (a sweep's kept ones) in one file;
* :func:`to_rosbag2` — ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped``,
  ``sensor_msgs/JointState``, ``tf2_msgs/TFMessage`` in sqlite3 or MCAP storage
  (:mod:`.rosbag`; ``[ros]``); :func:`to_rosbag2_robots` — several robots in one bag;
* :func:`to_netcdf`, :func:`to_zarr` — runs and sweeps through xarray (:mod:`.netcdf`;
  ``[netcdf]``; Zarr needs ``zarr``);
* :func:`read_run`, :func:`read_sweep`, :func:`export_folder` — what ``wmrsim run`` /
  ``wmrsim sweep`` wrote, read back and exported (:mod:`.folder`, the ``wmrsim export``
  command).

Frames, time stamps, twist and joints are decided once, in :mod:`.frames`. Every file is
written atomically. Exporters read results only; they never run physics. See docs/export.md.
"""

from __future__ import annotations

from .folder import FORMATS, export_folder, read_run, read_sweep, sweep_robots
from .frames import Layout, layout_for, stamps_ns
from .mcap_file import to_mcap, to_mcap_robots
from .netcdf import dataset, to_netcdf, to_zarr
from .rosbag import to_rosbag2, to_rosbag2_robots

__all__ = ["to_mcap", "to_mcap_robots", "to_rosbag2", "to_rosbag2_robots", "to_netcdf",
           "to_zarr", "dataset", "read_run", "read_sweep", "sweep_robots", "export_folder",
           "FORMATS", "Layout", "layout_for", "stamps_ns"]
