"""NetCDF round trips through xarray: values, units and attributes come back as written."""

from __future__ import annotations

import json
from typing import ClassVar

import equinox as eqx
import numpy as np
import pytest

from wmrsim.export import dataset, to_netcdf, to_zarr

xr = pytest.importorskip("xarray")


def batch(n=4, n_t=30):
    """A BatchTrajectory of unicycles made by hand: robot i at speed v_i on a line, the
    last stopped by an event at t = 1 s; parameter ``d`` differs between robots, ``r`` not."""
    from wmrsim.sim.batch import BatchTrajectory

    t = np.linspace(0.0, 2.9, n_t)
    v = 0.5 + 0.1 * np.arange(n)
    x = np.zeros((n, n_t, 3))
    x[..., 0] = v[:, None] * t
    u = np.stack([np.broadcast_to(v[:, None], (n, n_t)), np.zeros((n, n_t))], axis=2)
    t_end = np.full(n, t[-1])
    t_end[-1] = 1.0
    x[-1, t > 1.0] = np.inf
    status = np.array(["success"] * (n - 1) + ["event"])
    event = np.array([""] * (n - 1) + ["wall"])
    return BatchTrajectory(t, x, u, np.zeros((n, n_t, 0)), x[:, -1], u[:, -1],
                           np.zeros((n, 0)), t_end, status, event, np.full(n, 7),
                           ("x", "y", "theta"), ("m", "m", "rad"), ("v", "omega"),
                           ("m/s", "rad/s"), model="unicycle",
                           stats={"method": "vmap", "solver": "dopri5", "rtol": 1e-8,
                                  "atol": 1e-10},
                           params=Params(np.linspace(1.0, 1.3, n), np.full(n, 0.1)),
                           param_axes=Params(0, 0))


class Params(eqx.Module):
    """A parameter pytree that declares its units, as the models' do."""

    d: object
    r: object
    units: ClassVar[dict[str, str]] = {"d": "m", "r": "m"}


def check_run(back, traj):
    for nm, un in zip(traj.names, traj.units):
        assert np.array_equal(back[nm].values, traj[nm]), nm
        assert back[nm].attrs["units"] == un
    assert np.array_equal(back["time"].values, traj.t) and back["time"].attrs["units"] == "s"
    assert back["phi_dot_L"].attrs["kind"] == "derived" and back["v"].attrs["kind"] == "input"
    assert back.attrs["model"] == "bicycle" and back.attrs["status"] == "success"
    assert json.loads(back.attrs["params"]) == traj.params
    assert json.loads(back.attrs["stats"]) == {"solver": "closed form"}


def test_run_round_trips_through_netcdf3(tmp_path, bicycle):
    """NetCDF-3 (scipy's writer): what runs where h5py cannot be installed."""
    rep = to_netcdf(bicycle, tmp_path / "r.nc", format="NETCDF3_64BIT")
    assert rep["dims"] == {"time": bicycle.t.size} and rep["variables"] == len(bicycle.names)
    with xr.open_dataset(tmp_path / "r.nc", engine="scipy") as back:
        check_run(back.load(), bicycle)


def test_run_round_trips_through_netcdf4(tmp_path, bicycle):
    pytest.importorskip("h5py", reason="NetCDF-4 through h5netcdf needs h5py "
                        "(pip install 'wmrsim[netcdf]')")
    to_netcdf(bicycle, tmp_path / "r.nc")
    with xr.open_dataset(tmp_path / "r.nc", engine="h5netcdf") as back:
        check_run(back.load(), bicycle)


@pytest.mark.parametrize("fmt", ["NETCDF3_64BIT", "NETCDF4"])
def test_to_xarray_of_a_batch_round_trips(tmp_path, fmt):
    if fmt == "NETCDF4":
        pytest.importorskip("h5py", reason="NetCDF-4 needs h5py (pip install 'wmrsim[netcdf]')")
    b = batch()
    ds = b.to_xarray()
    assert "param.d" in ds.coords and "param.r" not in ds.coords
    to_netcdf(b, tmp_path / "b.nc", format=fmt)
    engine = "scipy" if fmt.startswith("NETCDF3") else "h5netcdf"
    with xr.open_dataset(tmp_path / "b.nc", engine=engine) as back:
        back = back.load()
    xr.testing.assert_identical(back, ds)          # values (inf included), coords, attrs
    assert back["x"].attrs["units"] == "m" and back["t_end"].attrs["units"] == "s"
    assert back["param.d"].attrs["units"] == "m" and back.attrs["rtol"] == 1e-8
    assert np.array_equal(back["param.d"].values, np.linspace(1.0, 1.3, 4))
    assert list(back["event"].values) == ["", "", "", "wall"]


def test_bad_format_and_missing_packages_are_named(tmp_path, bicycle, monkeypatch):
    from wmrsim.errors import InputError

    with pytest.raises(InputError, match="format"):
        to_netcdf(bicycle, tmp_path / "x.nc", format="HDF4")
    try:
        import zarr  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install zarr"):
            to_zarr(bicycle, tmp_path / "x.zarr")
    import wmrsim.export.netcdf as N

    real = N.need

    def no_h5py(module, extra):
        if module == "h5py":
            raise ImportError(f"needs h5py; pip install 'wmrsim[{extra}]'")
        return real(module, extra)

    monkeypatch.setattr(N, "need", no_h5py)
    with pytest.raises(ImportError, match=r"wmrsim\[netcdf\]"):
        to_netcdf(bicycle, tmp_path / "x.nc")
    assert list(tmp_path.iterdir()) == []


def test_dataset_is_labelled(bicycle):
    ds = dataset(bicycle)
    assert list(ds.data_vars) == list(bicycle.names)
    assert ds["x"].dims == ("time",)


def test_to_pandas_carries_units_and_metadata(bicycle):
    pytest.importorskip("pandas")
    df = bicycle.to_pandas()
    assert df.attrs["units"]["phi_dot_F"] == "rad/s" and df.attrs["units"]["t"] == "s"
    assert (df.attrs["model"], df.attrs["status"], df.attrs["message"]) == (
        "bicycle", "success", "closed form")
    assert df.attrs["params"] == bicycle.params
    assert np.array_equal(df["x"].to_numpy(), bicycle["x"])
