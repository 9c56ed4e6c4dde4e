"""Sweeps over a closed loop: parameter names (``plant.``, ``controller.`` prefixes, quoted or
not), per-robot tracking statistics in summary.json against numpy over the kept robots, the
kept robots' inputs as applied, and the reference in the fan."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.sweep import load_sweep, sample_names
from wmrsim.scenario.sweep_run import run_sweep

UNI = """
name = "uni_loop"
model = "unicycle"
[initial]
y = -2.3
[controller]
type = "kanayama"
limits = { v = [-1, 1], omega = 2 }
[controller.reference]
type = "{ref}"
{ref_keys}
speed = 0.5
[simulation]
t_end = 4
dt_out = 0.1
rtol = 1e-10
atol = 1e-12
[sweep]
samples = 6
keep = 6
seed = 2
"""
CIRCLE = UNI.replace("{ref}", "circle").replace("{ref_keys}", "center = [0, 0]\nradius = 2")
POLY = UNI.replace("{ref}", "polyline").replace(
    "{ref_keys}", "points = [[0, -2], [0.5, -2], [1.5, -1.8], [2.5, -2.0]]")

CHAIN = """
name = "chain_loop"
model = "trailers"
[params]
L = [0.66, 0.66]
Lh = [0.2, 0.2]
[initial]
x_2 = "-2*(0.2 + 0.66)"
y_2 = -1.7
[controller]
type = "trailer_tractor"
limits = { omega_0 = 1, v_0 = 1 }
[controller.reference]
type = "circle"
center = [0, 0]
radius = 2
speed = 0.5
[simulation]
t_end = 3
dt_out = 0.1
[sweep]
samples = 4
keep = 4
seed = 1
"""


def write(tmp_path, text, extra, name="s.toml"):
    p = tmp_path / name
    p.write_text(text + extra)
    return p


@pytest.mark.parametrize("key", ['"plant.L"', "plant.L", '"plant".L'])
def test_plant_parameters_of_a_closed_loop_quoted_or_not(tmp_path, key):
    """`"plant.L"` (one quoted key), `plant.L` (a dotted key) and `"plant".L` name the same
    parameter: the same sample names and the same draws."""
    p = write(tmp_path, CHAIN, f'[sweep.params]\n{key} = {{ dist = "normal", std = 0.01 }}\n')
    scn, spec = load_sweep(p)
    assert sample_names(spec) == ("params.plant.L[0]", "params.plant.L[1]")


def test_a_plant_parameter_without_its_prefix_is_refused_with_the_right_name(tmp_path):
    p = write(tmp_path, CHAIN, '[sweep.params]\nL = { dist = "normal", std = 0.01 }\n')
    with pytest.raises(InputError, match=r"sweep\.params\.L.*did you mean 'plant\.L'.*"
                                         r"plant\.<name>, controller\.<gain>"):
        load_sweep(p)


def test_controller_gains_are_swept_under_controller(tmp_path):
    p = write(tmp_path, CIRCLE, '[sweep.params]\n"controller.ky" = { dist = "uniform", '
                                'low = 2, high = 6 }\n')
    scn, spec = load_sweep(p)
    assert sample_names(spec) == ("params.controller.ky",)


def _kept(folder):
    data = dict(np.load(folder / "trajectories.npz"))
    names = {k: [str(v) for v in data[k]] for k in ("state_names", "input_names",
                                                      "derived_names")}
    return data, names


def test_tracking_statistics_against_numpy_over_the_kept_robots(tmp_path):
    p = write(tmp_path, CIRCLE, '[sweep.initial]\ny = { dist = "uniform", low = -2.5, '
                                'high = -2.1 }\n')
    scn, spec = load_sweep(p)
    res = run_sweep(scn, spec, tmp_path / "out")
    folder = tmp_path / "out" / "uni_loop_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    data, names = _kept(folder)
    d = data["derived"]
    ec = d[:, :, names["derived_names"].index("e_cross")]
    rms = np.sqrt(np.mean(ec**2, axis=1))
    tr = summary["tracking"]
    assert tr["rms_cross_track"]["unit"] == "m" and tr["rms_cross_track"]["n"] == 6
    assert tr["rms_cross_track"]["max"] == pytest.approx(rms.max(), rel=1e-12)
    assert tr["rms_cross_track"]["min"] == pytest.approx(rms.min(), rel=1e-12)
    assert tr["max_cross_track"]["max"] == pytest.approx(np.abs(ec).max(), rel=1e-12)
    # a circle has no goal: the distance from the reference point at the end
    assert "goal_distance" not in tr
    x = data["x"]
    lag = np.hypot(x[:, -1, 0] - d[:, -1, names["derived_names"].index("ref_x")],
                   x[:, -1, 1] - d[:, -1, names["derived_names"].index("ref_y")])
    assert tr["final_lag"]["max"] == pytest.approx(lag.max(), rel=1e-9, abs=1e-15)
    # the kept robots' inputs are the applied ones; the feedforward is v_ff (0)
    assert names["input_names"] == ["v", "omega"]
    assert "v_ff" in names["derived_names"] and "v_applied" not in names["derived_names"]
    v = data["u"][:, :, 0]
    assert np.all(np.abs(v) > 0.1)
    assert np.all(d[:, :, names["derived_names"].index("v_ff")] == 0.0)
    # robot 0 alone: the same applied speed (to the solver's tolerances: the batch and a
    # single run take their own steps)
    import dataclasses

    y0 = float(res.samples[0, list(res.sample_names).index("initial.y")])
    one = dataclasses.replace(scn, x0={**scn.x0, "y": y0}).simulate()
    assert np.allclose(one["v_applied"], v[0], rtol=1e-8, atol=1e-10)


def test_goal_distance_of_a_finite_reference(tmp_path):
    p = write(tmp_path, POLY, '[sweep.initial]\ny = { dist = "uniform", low = -2.3, '
                              'high = -1.9 }\n')
    scn, spec = load_sweep(p)
    run_sweep(scn, spec, tmp_path / "out")
    folder = tmp_path / "out" / "uni_loop_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    data, names = _kept(folder)
    x = data["x"]
    dist = np.hypot(x[:, -1, 0] - 2.5, x[:, -1, 1] + 2.0)    # the last waypoint
    g = summary["tracking"]["goal_distance"]
    assert g["min"] == pytest.approx(dist.min(), rel=1e-9)
    assert g["max"] == pytest.approx(dist.max(), rel=1e-9)


def test_trailer_joint_angles_and_jackknife_margin(tmp_path):
    p = write(tmp_path, CHAIN, '[sweep.initial]\ny_2 = { dist = "uniform", low = -1.8, '
                               'high = -1.6 }\n')
    scn, spec = load_sweep(p)
    run_sweep(scn, spec, tmp_path / "out")
    folder = tmp_path / "out" / "chain_loop_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    data, names = _kept(folder)
    dn = names["derived_names"]
    beta = np.abs(np.stack([data["derived"][:, :, dn.index(c)] for c in ("beta_1", "beta_2")]))
    worst = beta.max(axis=(0, 2))                     # per robot
    tr = summary["tracking"]
    assert tr["max_joint_angle"]["max"] == pytest.approx(worst.max(), rel=1e-12)
    assert tr["jackknife_margin"]["min"] == pytest.approx(math.pi / 2 - worst.max(),
                                                          rel=1e-12)
    assert tr["jackknife_margin"]["unit"] == "rad"


def test_the_fan_draws_the_reference(tmp_path):
    from wmrsim.scenario.sweep_run import sweep_figures

    p = write(tmp_path, CIRCLE, '[sweep.initial]\ny = { dist = "uniform", low = -2.5, '
                                'high = -2.1 }\n')
    scn, spec = load_sweep(p)
    run_sweep(scn, spec, tmp_path / "out", plots=False)
    folder = tmp_path / "out" / "uni_loop_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    data = dict(np.load(folder / "trajectories.npz"))
    fig = sweep_figures(summary, data)["fan.png"]
    plane = fig.axes[3]
    ref = [ln for ln in plane.get_lines() if ln.get_label() == "reference"]
    assert len(ref) == 1
    x, y = ref[0].get_data()
    assert np.allclose(np.hypot(x, y), 2.0, atol=1e-12)    # the circle of radius 2
