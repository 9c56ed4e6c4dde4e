"""A closed loop's figures and viewer pages show what the robot was driven with, and the
reference: the run page leads with the tracking errors and the inputs as applied (the
controller's own states last), the inputs plot and the control figure draw the applied
inputs, the trailer paths and the sweep page draw the reference."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from wmrsim.scenario.load import scenario_from_dict

SAMPLED = {
    "name": "pp_sampled", "model": "bicycle", "params": {"d": 1.0}, "initial": {"y": 0.4},
    "controller": {"type": "pure_pursuit", "gains": {"lookahead": 1.2}, "rate": 20,
                   "limits": {"beta_s": 0.5, "v": 2},
                   "reference": {"type": "polyline", "speed": 1.0,
                                 "points": [[0, 0], [2, 0], [4, 0.5], [6, 1.5]]}},
    "simulation": {"t_end": 3, "dt_out": 0.05}, "output": {"animation": False}}
CHAIN = {
    "name": "chain", "model": "trailers", "params": {"L": [0.66, 0.66], "Lh": [0.2, 0.2]},
    "initial": {"x_2": "-2*(0.2 + 0.66)", "y_2": -1.7},
    "controller": {"type": "trailer_tractor", "limits": {"omega_0": 1, "v_0": 1},
                   "reference": {"type": "circle", "center": [0, 0], "radius": 2,
                                 "speed": 0.5}},
    "simulation": {"t_end": 3, "dt_out": 0.1}, "output": {"animation": False}}


def dec(a):
    dt = {"f8": "<f8", "f4": "<f4", "i4": "<i4"}[a["dtype"]]
    return np.frombuffer(base64.b64decode(a["b64"]), dtype=dt).reshape(a["shape"])


@pytest.fixture(scope="module")
def sampled():
    scn = scenario_from_dict(SAMPLED)
    return scn, scn.simulate()


def test_run_page_leads_with_errors_and_applied_inputs_controller_states_last(sampled):
    pytest.importorskip("plotly")
    from wmrsim.scenario.viewer import run_page

    scn, raw = sampled
    d = run_page(scn, raw)
    titles = [g["title"] for g in d["groups"]]
    assert d["groups"][0]["names"] == ["e_along", "e_cross"]
    assert d["groups"][1]["names"] == ["e_heading"]
    assert titles[2].startswith("inputs as applied")
    applied = [n for g in d["groups"] if g["title"].startswith("inputs as applied")
               for n in g["names"]]
    assert sorted(applied) == ["beta_s", "v"]
    internal = [n for g in d["groups"] if g["title"].startswith("controller states")
                for n in g["names"]]
    assert set(internal) == {"s_lag", "held_v", "held_beta_s", "cmd_v", "cmd_beta_s", "samples"}
    assert titles[-1].startswith("controller states")
    rows = dec(d["rows"])
    assert np.array_equal(dec(d["cols"]["v"]), raw["v_applied"][rows])
    assert np.array_equal(dec(d["cols"]["beta_s"]), raw["beta_s_applied"][rows])
    assert np.array_equal(dec(d["cols"]["v_ff"]), raw["v"][rows])       # the feedforward
    assert d["ref"] is not None


def test_inputs_plot_and_control_figure_draw_the_applied_inputs(sampled):
    from wmrsim.scenario.run import figures

    scn, raw = sampled
    from wmrsim.control.closed_loop import output_trajectory

    figs = figures(scn, output_trajectory(raw))
    lines = {ln.get_label(): ln for ax in figs["inputs"].axes for ln in ax.get_lines()}
    assert np.array_equal(lines["v"].get_ydata(), raw["v_applied"])
    assert np.abs(raw["v_applied"]).min() > 0.5 and np.all(raw["v"] == 0)
    lines = {ln.get_label(): ln for ax in figs["control"].axes for ln in ax.get_lines()}
    assert np.array_equal(lines["beta_s applied"].get_ydata(), raw["beta_s_applied"])
    assert np.array_equal(lines["beta_s commanded"].get_ydata(), raw["beta_s_cmd"])
    path = {ln.get_label(): ln for ax in figs["path"].axes for ln in ax.get_lines()}
    assert np.array_equal(path["reference"].get_xdata(), raw["ref_x"])


def test_trailer_paths_draw_the_reference():
    from wmrsim.control.closed_loop import output_trajectory
    from wmrsim.scenario.run import figures

    scn = scenario_from_dict(CHAIN)
    raw = scn.simulate()
    fig = figures(scn, output_trajectory(raw))["segment_paths"]
    ref = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_label() == "reference"]
    assert len(ref) == 1
    assert np.array_equal(ref[0].get_xdata(), raw["ref_x"])
    assert np.allclose(np.hypot(*ref[0].get_data()), 2.0, atol=1e-12)


def test_sweep_page_draws_the_reference():
    from wmrsim.viz.html import _sweep_reference

    t = np.linspace(0, 1, 11)
    names = ["x", "y", "ref_x", "ref_y"]
    kept = np.zeros((3, t.size, 4))
    kept[:, :, 2], kept[:, :, 3] = np.cos(t), np.sin(t)
    r = _sweep_reference(names, kept, np.arange(t.size))
    assert r["name"] == "reference" and np.allclose(r["x"], np.cos(t))
    kept[1, :, 2] += 0.1                      # a swept reference: robot 0's, named so
    assert _sweep_reference(names, kept, np.arange(t.size))["name"] == "reference of robot 0"
    assert _sweep_reference(["x", "y"], kept[:, :, :2], np.arange(t.size)) is None
