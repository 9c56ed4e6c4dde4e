"""The Python path as a user writes it: load a scenario, simulate, look at and tabulate it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wmrsim
from wmrsim.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
SLALOM = ROOT / "scenarios" / "examples" / "unicycle_slalom.toml"


@pytest.fixture(scope="module")
def scn():
    return wmrsim.load_scenario(SLALOM)


@pytest.fixture(scope="module")
def traj(scn):
    return scn.simulate()


def test_simulate_is_what_the_run_computes(scn, traj, tmp_path):
    from wmrsim.scenario.run import run_scenario

    res = run_scenario(scn, tmp_path, animation=False)
    assert traj.ok and traj.model == scn.model.name
    np.testing.assert_array_equal(traj.t, res.trajectory.t)
    np.testing.assert_array_equal(traj.x, res.trajectory.x)


def test_simulate_overrides(scn, traj):
    short = scn.simulate(t_end=scn.t_span[0] + 1.0, x0={"theta": 0.5})
    assert short.t[-1] == pytest.approx(scn.t_span[0] + 1.0)
    assert short["theta"][0] == 0.5
    assert traj["theta"][0] == scn.x0.get("theta", 0.0)  # the scenario itself is unchanged


@pytest.mark.parametrize("kw, word", [({"t_ned": 1.0}, "t_end"), ({"x0": {"thta": 1.0}}, "theta"),
                                      ({"inputs": {"vv": 1.0}}, "vv")])
def test_simulate_bad_overrides(scn, kw, word):
    with pytest.raises(InputError, match=word):
        scn.simulate(**kw)


def test_repr_is_short_and_shows_no_arrays(traj):
    r = repr(traj)
    assert len(r) < 500 and "array" not in r and "\n" in r
    assert traj.model in r and traj.status in r and str(traj.t.size) in r
    assert all(n in r for n in traj.state_names + traj.input_names)
    assert str(traj.stats["num_steps"]) in r
    html = traj._repr_html_()
    assert html.startswith("<") and "<table>" in html and traj.model in html
    assert "data:image/png;base64," in html  # the unicycle's state has x and y: a path


def test_repr_says_why_a_run_failed(scn):
    bad = scn.simulate(max_steps=3)
    assert bad.status == "failed" and "message:" in repr(bad) and len(repr(bad)) < 500


@pytest.fixture(scope="module")
def batch():
    import dataclasses

    from wmrsim.models import Bicycle

    model = Bicycle()
    p = model.default_params()
    params = [dataclasses.replace(p, d=float(p.d) * k) for k in (1.0, 1.1, 1.2)]
    return wmrsim.simulate_batch(model, {"theta": np.array([0.0, 0.1, 0.2])},
                                 {"v": 1.0, "beta_s": 0.2}, (0.0, 1.0), params, dt_out=0.1)


def test_batch_repr(batch):
    r = repr(batch)
    assert len(r) < 500 and "array" not in r
    assert "3 robots" in r and "3 success" in r and batch.model in r
    assert "<table>" in batch._repr_html_()


def test_to_pandas_equals_the_arrays(traj):
    df = traj.to_pandas()
    assert list(df.columns) == list(traj.names)
    assert df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), traj.t)
    for n in traj.names:
        np.testing.assert_array_equal(df[n].to_numpy(), traj[n])
    assert df.attrs["units"]["t"] == "s"
    assert df.attrs["units"] == {"t": "s"} | {n: traj.unit(n) for n in traj.names}


def test_to_xarray_dims_and_coordinates(batch):
    ds = batch.to_xarray()
    assert dict(ds.sizes) == {"robot": 3, "time": batch.t.size}
    assert set(batch.names) <= set(ds.data_vars)
    for n in batch.names:
        assert ds[n].dims == ("robot", "time")
        np.testing.assert_array_equal(ds[n].to_numpy(), batch[n])
    np.testing.assert_array_equal(ds["time"].to_numpy(), batch.t)
    assert list(ds["status"].to_numpy()) == list(batch.status)
    np.testing.assert_allclose(ds["param.d"].to_numpy(), batch.params.d)
    assert ds["param.d"].dims == ("robot",)
    assert "param.b" not in ds.coords  # the same for every robot: not a coordinate
    assert ds["x"].attrs["units"] == batch.state_units[batch.state_names.index("x")]


def test_missing_table_library_names_the_extra(traj, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"wmrsim\[tables\]"):
        traj.to_pandas()


def test_import_wmrsim_loads_no_table_library():
    import subprocess
    import sys

    code = ("import sys, wmrsim; wmrsim.Trajectory; "
            "print(any(m in sys.modules for m in ('pandas', 'xarray')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT / "src")}, check=True).stdout
    assert out.strip() == "False"


@pytest.fixture(scope="module")
def tricycle():
    return wmrsim.load_robot(ROOT / "scenarios" / "robots" / "tricycle.toml")


def test_kinematics_take_names(tricycle):
    from wmrsim.kinematics.constraints import forward_kinematics, inverse_kinematics

    (g,), (a, b) = tricycle.steering_names, tricycle.driven_names
    pos = forward_kinematics(tricycle, [2.0, 3.0], [0.3])
    named = forward_kinematics(tricycle, {b: 3.0, a: 2.0}, {g: 0.3})
    np.testing.assert_array_equal(named.twist, pos.twist)
    assert not np.allclose(pos.twist, forward_kinematics(tricycle, [2.0, 3.0]).twist)
    twist = [0.5, 0.0, 0.5 * np.tan(0.3) / 0.5]
    np.testing.assert_array_equal(inverse_kinematics(tricycle, twist, {g: 0.3}),
                                  inverse_kinematics(tricycle, twist, [0.3]))


@pytest.mark.parametrize("phi, steer, words", [
    ([1.0, 1.0], {"front": 0.3}, ["'front'", "steering group", "F"]),
    ([1.0, 1.0], {}, ["missing", "'F'"]),
    ({"L": 1.0, "X": 1.0}, None, ["'X'", "driven wheel", "L, R"]),
    ({"L": 1.0}, None, ["missing", "'R'"]),
])
def test_kinematics_bad_names(tricycle, phi, steer, words):
    from wmrsim.kinematics.constraints import forward_kinematics

    with pytest.raises(InputError) as e:
        forward_kinematics(tricycle, phi, steer)
    assert all(w in str(e.value) for w in words), str(e.value)


def test_readme_python_path_runs(monkeypatch, capsys):
    """The README's load_scenario → simulate → to_pandas example runs and prints what it
    says."""
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "load_scenario" in b]
    assert len(blocks) == 1
    monkeypatch.chdir(ROOT)
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("<Trajectory unicycle: success, 121 samples, t in [0, 6] s")
    assert out.rstrip().endswith(" m")
