"""Runs and sweeps as NetCDF-4 (xarray with the h5netcdf engine) or Zarr.

* A :class:`~wmrsim.sim.Trajectory` becomes a Dataset with dim ``time`` (:func:`dataset`):
  one variable per state, input and derived column with ``units`` and ``kind`` (``state``,
  ``input``, ``derived``) attributes; global attributes ``model``, ``status``, ``message``,
  ``params`` (JSON text), ``stats`` (JSON text), ``wmrsim_version``.
* A :class:`~wmrsim.sim.batch.BatchTrajectory` through its own
  :meth:`~wmrsim.sim.batch.BatchTrajectory.to_xarray` (``robot × time``, the differing
  parameters as coordinates).
* An :class:`xarray.Dataset` (e.g. a saved sweep, :func:`wmrsim.export.read_sweep`) as it is.

Attributes NetCDF cannot hold (dicts, lists of mixed types, ``None``, booleans) are written as
JSON text, so that a file always writes and reads back.
"""

from __future__ import annotations

import json

import numpy as np

from ._atomic import atomic_path
from .mcap_file import need

__all__ = ["dataset", "to_netcdf", "to_zarr", "NETCDF_FORMATS", "NETCDF_MAGIC"]

#: The first bytes of a NetCDF file: NetCDF-4 (HDF5) and the classic formats. An existing file
#: is replaced only when it starts with one of them (:mod:`._atomic`).
NETCDF_MAGIC = (b"\x89HDF\r\n\x1a\n", b"CDF\x01", b"CDF\x02", b"CDF\x05")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("wmrsim")
    except PackageNotFoundError:
        return "unknown"


def dataset(traj):
    """The trajectory as an :class:`xarray.Dataset` with dim ``time`` (n) [s]: one (n,)
    variable per column of :attr:`~wmrsim.sim.Trajectory.names` with attributes ``units``
    and ``kind``; global attributes ``model``, ``status``, ``message``, ``params`` and
    ``stats`` (JSON text), ``wmrsim_version``. Needs xarray (``pip install
    'wmrsim[tables]'``). A closed loop's raw trajectory goes in with its inputs as applied
    (:func:`~wmrsim.export.frames.as_applied`)."""
    from .frames import as_applied

    xr = need("xarray", "tables")
    traj = as_applied(traj)
    data = {}
    for kind, names, units, arr in (("state", traj.state_names, traj.state_units, traj.x),
                                    ("input", traj.input_names, traj.input_units, traj.u),
                                    ("derived", traj.derived_names, traj.derived_units,
                                     traj.derived)):
        for j, (nm, un) in enumerate(zip(names, units)):
            data[nm] = xr.Variable("time", np.asarray(arr[:, j], dtype=float),
                                   attrs={"units": un, "kind": kind})
    coords = {"time": xr.Variable("time", np.asarray(traj.t, dtype=float),
                                  attrs={"units": "s", "long_name": "simulation time"})}
    attrs = {"model": str(traj.model), "status": str(traj.status), "message": str(traj.message),
             "params": json.dumps(traj.params, default=_plain),
             "stats": json.dumps(traj.stats, default=_plain), "wmrsim_version": _version()}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _plain(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return str(o)


def _safe_attrs(attrs: dict) -> dict:
    out = {}
    for k, v in attrs.items():
        if isinstance(v, bool) or v is None or isinstance(v, (dict, list, tuple)):
            out[k] = json.dumps(v, default=_plain)
        elif isinstance(v, (str, int, float, np.number, np.ndarray)):
            out[k] = v
        else:
            out[k] = str(v)
    return out


def _as_dataset(obj):
    xr = need("xarray", "tables")
    if isinstance(obj, xr.Dataset):
        ds = obj.copy()
    elif hasattr(obj, "to_xarray") and hasattr(obj, "robot"):      # a BatchTrajectory
        ds = obj.to_xarray()
    elif hasattr(obj, "state_names") and hasattr(obj, "t"):
        ds = dataset(obj)
    else:
        from ..errors import InputError

        raise InputError(f"{type(obj).__name__}; expected a Trajectory, a BatchTrajectory or "
                         "an xarray.Dataset", "argument obj")
    if "time" in ds.coords:   # the one rule of every exporter (frames.check_times)
        from .frames import check_times

        check_times(ds["time"].values)
    ds.attrs = _safe_attrs(ds.attrs)
    for v in ds.variables.values():
        v.attrs = _safe_attrs(v.attrs)
    return ds


#: NetCDF flavours: ``format`` → (xarray engine, packages it needs).
NETCDF_FORMATS = {"NETCDF4": ("h5netcdf", ("h5netcdf", "h5py")),
                  "NETCDF3_64BIT": ("scipy", ("scipy",))}


def to_netcdf(obj, path, *, format: str = "NETCDF4") -> dict:
    """Write a Trajectory, BatchTrajectory or Dataset (see module docstring) as a NetCDF file
    at ``path``, atomically (temporary file beside it, renamed when complete).

    ``format``: ``"NETCDF4"`` (default; HDF5-based, written with the h5netcdf engine — read it
    back with ``xarray.open_dataset(path, engine="h5netcdf")`` or any netCDF-4 reader) or
    ``"NETCDF3_64BIT"`` (the classic format through scipy, for where h5py cannot be
    installed; strings become character arrays). Returns a report ``{"file", "format",
    "dims", "variables"}``. Needs xarray, h5netcdf and h5py (``pip install
    'wmrsim[netcdf]'``; ImportError naming the extra otherwise); :class:`InputError` for an
    unknown format."""
    from ..errors import InputError

    if format not in NETCDF_FORMATS:
        raise InputError(f"format = {format!r}; expected one of {', '.join(NETCDF_FORMATS)}",
                         "argument format")
    engine, mods = NETCDF_FORMATS[format]
    ds = _as_dataset(obj)
    for m in mods:
        need(m, "netcdf")
    with atomic_path(path, magic=NETCDF_MAGIC, what="NetCDF") as tmp:
        ds.to_netcdf(tmp, engine=engine, format=format)
    return {"file": str(path), "format": f"netcdf ({format})",
            "dims": {str(k): int(v) for k, v in ds.sizes.items()},
            "variables": len(ds.data_vars)}


def to_zarr(obj, path) -> dict:
    """Write a Trajectory, BatchTrajectory or Dataset as a Zarr store (a folder) at ``path``,
    built beside it and renamed over it when complete. Needs the ``zarr`` package (the ``zarr``
    extra: ``pip install 'wmrsim[zarr]'``): ImportError naming it otherwise."""
    ds = _as_dataset(obj)
    try:
        import zarr  # noqa: F401
    except ImportError as e:
        raise ImportError("Zarr output needs the zarr package, which is not installed: "
                          "pip install zarr, or the wmrsim[zarr] extra (or write NetCDF-4: "
                          "--to netcdf)") from e
    with atomic_path(path, folder=True, marker=(".zattrs", ".zgroup", "zarr.json"),
                     what="Zarr") as tmp:
        ds.to_zarr(tmp, mode="w-")
    return {"file": str(path), "format": "zarr",
            "dims": {str(k): int(v) for k, v in ds.sizes.items()},
            "variables": len(ds.data_vars)}
