"""Honest closed-loop reports: every verdict rests on a check that can fail, and fails.

The checks of :func:`wmrsim.control.closed_loop.control_metrics` are tested on trajectories
written here in closed form (a robot driving the wrong way, stopping short of the goal, facing
backwards, held at a limit), so that the oracle does not depend on any controller; then end
to end through ``wmrsim run``: a flagged run says FLAGGED on its summary line and in
meta.json, and fails (exit 1) under ``[options] strict = true``; a good run is not flagged.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wmrsim.cli import main
from wmrsim.control import ClosedLoop, ClosedLoopParams
from wmrsim.control.closed_loop import (
    GOAL_TOLERANCE,
    control_metrics,
    output_trajectory,
    report_options,
    summary_words,
)
from wmrsim.control.controllers.kanayama import Kanayama
from wmrsim.control.controllers.pure_pursuit import PurePursuit
from wmrsim.control.table import reference_from_table
from wmrsim.errors import InputError
from wmrsim.models import Unicycle
from wmrsim.sim.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]


def loop_and_params(controller, ref_table, limits=None):
    loop = ClosedLoop(Unicycle(), controller)
    d = loop.default_params()
    lo, hi = (np.full(2, -np.inf), np.full(2, np.inf)) if limits is None else limits
    p = ClosedLoopParams(d.plant, d.controller, reference_from_table(ref_table), lo, hi,
                         np.full(2, np.inf))
    return loop, p


def synthetic(t, x, y, th, ref_x, ref_y, ref_th, v, w, v_cmd=None, w_cmd=None):
    """A unicycle loop's trajectory as a run writes it, with the errors in the frame of a
    reference pose (closed form, numpy)."""
    c, s = np.cos(ref_th), np.sin(ref_th)
    dx, dy = x - ref_x, y - ref_y
    eh = np.pi - np.mod(np.pi - (th - ref_th), 2 * np.pi)
    n = t.size
    v_cmd = v if v_cmd is None else v_cmd
    w_cmd = w if w_cmd is None else w_cmd
    der = np.column_stack([ref_x, ref_y, ref_th, np.zeros(n), c * dx + s * dy,
                           -s * dx + c * dy, eh, v_cmd, w_cmd, np.zeros(n), np.zeros(n)])
    names = ("ref_x", "ref_y", "ref_theta", "ref_v", "e_along", "e_cross", "e_heading",
             "v_cmd", "omega_cmd", "v_ff", "omega_ff")
    return Trajectory(t, np.column_stack([x, y, th]), np.column_stack([v, w]), der,
                      ("x", "y", "theta"), ("m", "m", "rad"), ("v", "omega"),
                      ("m/s", "rad/s"), names, ("m",) * 2 + ("rad", "m/s", "m", "m", "rad",
                                                         "m/s", "rad/s", "m/s", "rad/s"),
                      model="unicycle")


T = np.linspace(0.0, 10.0, 201)
N = T.size
Z = np.zeros(N)


def test_wrong_way_on_a_line_is_flagged_and_the_right_way_is_not():
    """The reference runs along −x at 0.4 m/s (a reversing line); a robot driving +x at
    0.4 m/s, turned round (heading π), travels against it all the time."""
    loop, p = loop_and_params(PurePursuit(), {"type": "line", "speed": -0.4})
    rx = -0.4 * T
    wrong = synthetic(T, 0.4 * T, Z, np.full(N, np.pi), rx, Z, Z, np.full(N, 0.4), Z)
    m = control_metrics(wrong, loop, p)
    assert m["verdict"] == "flagged"
    assert {f["check"] for f in m["flags"]} == {"direction", "heading"}
    assert m["against_share"] == 1.0 and m["reversed_heading_share"] == 1.0
    assert m["goal"] is None                       # a line has no goal: the lag instead
    assert m["final_lag"]["along"] == pytest.approx(0.8 * 10.0, abs=1e-12)
    assert "FLAGGED" in summary_words(m)
    # reversing along the reference, facing +x (the reference heading): nothing to flag
    right = synthetic(T, rx, Z, Z, rx, Z, Z, np.full(N, -0.4), Z)
    m = control_metrics(right, loop, p)
    assert m["verdict"] == "ok" and m["flags"] == [] and m["against_share"] == 0.0
    assert "FLAGGED" not in summary_words(m)


def test_a_short_wrong_way_spell_is_under_the_share_and_a_longer_one_over_it():
    """Against the reference in 8 % of the samples: not flagged; in 15 %: flagged."""
    loop, p = loop_and_params(Kanayama(), {"type": "line", "speed": 0.5})
    for frac, flagged in ((0.08, False), (0.15, True)):
        k = int(round(frac * N))
        vel = np.where(np.arange(N) < k, -0.5, 0.5)
        x = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(T))])
        tr = synthetic(T, x, Z, Z, 0.5 * T, Z, Z, vel, Z)
        m = control_metrics(tr, loop, p)
        assert ("direction" in {f["check"] for f in m["flags"]}) is flagged, frac
        assert abs(m["against_share"] - frac) < 0.02


def test_goal_distance_reached_and_the_tolerance():
    """A 5 m polyline at 1 m/s (at its end by t = 5 s): a robot stopping at x = 4.5 is
    0.5 m from the goal — flagged; with a tolerance of 0.6 m reached; a robot at the goal
    reached with the default tolerance."""
    loop, p = loop_and_params(Kanayama(), {"type": "polyline", "points": [[0, 0], [2.5, 0], [5, 0]],
                                           "speed": 1.0})
    rx = np.minimum(T, 5.0)
    short = synthetic(T, np.minimum(T, 4.5), Z, Z, rx, Z, Z, (T < 4.5) * 1.0, Z)
    m = control_metrics(short, loop, p)
    g = m["goal"]
    assert (g["x"], g["y"], g["s"]) == pytest.approx((5.0, 0.0, 5.0), abs=1e-12)
    assert g["distance"] == pytest.approx(0.5, abs=1e-12)
    assert g["reference_at_goal"] and not g["reached"]
    assert [f["check"] for f in m["flags"]] == ["goal"]
    assert "goal NOT reached: 0.5 m" in summary_words(m)
    m = control_metrics(short, loop, p, goal_tolerance=0.6)
    assert m["goal"]["reached"] and m["verdict"] == "ok"
    there = synthetic(T, rx, Z, Z, rx, Z, Z, (T < 5.0) * 1.0, Z)
    m = control_metrics(there, loop, p)
    assert m["goal"]["reached"] and m["goal"]["distance"] <= GOAL_TOLERANCE
    assert m["verdict"] == "ok" and "goal reached" in summary_words(m)
    # heading matters at the goal: at the end point but facing 0.5 rad off
    off = synthetic(T, rx, Z, np.full(N, 0.5), rx, Z, Z, (T < 5.0) * 1.0, Z)
    m = control_metrics(off, loop, p)
    assert not m["goal"]["reached"] and m["goal"]["heading_error"] == pytest.approx(0.5)
    assert "rad off its heading" in m["flags"][0]["message"]


def test_a_reference_still_short_of_its_goal_is_not_a_tracking_failure():
    """The reference needs 50 s to run the 5 m at 0.1 m/s; after 10 s neither it nor the
    robot (on it) is at the goal: reported as not reached within the run, not flagged."""
    loop, p = loop_and_params(Kanayama(), {"type": "polyline", "points": [[0, 0], [2.5, 0], [5, 0]],
                                           "speed": 0.1})
    tr = synthetic(T, 0.1 * T, Z, Z, 0.1 * T, Z, Z, np.full(N, 0.1), Z)
    m = control_metrics(tr, loop, p)
    assert not m["goal"]["reached"] and not m["goal"]["reference_at_goal"]
    assert m["goal"]["reference_to_go"] == pytest.approx(4.0, abs=1e-9)
    assert m["verdict"] == "ok"
    assert "goal not reached within the run" in summary_words(m)


def test_an_input_held_at_its_limit_most_of_the_time_is_flagged():
    loop, p = loop_and_params(Kanayama(), {"type": "line", "speed": 0.5},
                              limits=(np.array([-0.5, -1.0]), np.array([0.5, 1.0])))
    for frac, flagged in ((0.4, False), (0.6, True)):
        cmd = np.where(np.arange(N) < frac * N, 0.9, 0.5)
        tr = synthetic(T, 0.5 * T, Z, Z, 0.5 * T, Z, Z, np.full(N, 0.5), Z, v_cmd=cmd)
        m = control_metrics(tr, loop, p)
        assert m["saturated_share"]["v"] == pytest.approx(np.mean(cmd != 0.5))
        assert ("saturation" in {f["check"] for f in m["flags"]}) is flagged


def test_raw_and_written_trajectories_give_the_same_report():
    from wmrsim.scenario.load import load_scenario

    scn = load_scenario(ROOT / "scenarios" / "control" / "unicycle_circle_kanayama.toml")
    raw = scn.simulate()
    a = control_metrics(raw, scn.model, scn.params)
    b = control_metrics(output_trajectory(raw), scn.model, scn.params)
    assert a == b
    assert a["verdict"] == "ok" and a["goal"] is None
    assert a["final_lag"]["distance"] < 1e-4       # on the circle's moving point by 30 s
    # the effort is of the applied inputs, not the feedforward (0 here)
    assert a["effort"]["v"] == pytest.approx(np.trapezoid(raw["v_applied"] ** 2, raw.t))


def test_report_options_are_checked():
    assert report_options({}) == {"strict": False, "goal_tolerance": 0.05,
                                  "heading_tolerance": 0.1}
    with pytest.raises(InputError, match="options.strict"):
        report_options({"strict": "yes"})
    with pytest.raises(InputError, match="options.goal_tolerance"):
        report_options({"goal_tolerance": -1})


# -- end to end -----------------------------------------------------------------------------

SLOW = """name = "{name}"
model = "unicycle"
{options}
[controller]
type = "kanayama"
limits = {{ v = [-0.1, 0.1] }}
[controller.reference]
type = "polyline"
points = [[0, 0], [1, 0], [2, 0.5]]
speed = 0.5
[simulation]
t_end = 6
dt_out = 0.05
[output]
animation = false
plots = []
"""


def cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out + out.err


def ctl_warned(folder) -> bool:
    """meta.json names what the reference asks beyond the limits (the speed, here)."""
    meta = json.loads((folder / "meta.json").read_text())
    return any("v is limited" in w for w in meta["report"]["control"]["reference_warnings"])


def test_a_robot_too_slow_for_its_goal_is_flagged_and_fails_under_strict(tmp_path, capsys):
    """Speed limited to 0.1 m/s behind a reference at 0.5 m/s on a 2.1 m path: at the end
    the reference is at its goal, the robot ~0.6 m along — far from the goal, the speed at
    its limit nearly all the time."""
    f = tmp_path / "slow.toml"
    f.write_text(SLOW.format(name="slow", options=""))
    rc, out = cli(capsys, "run", f, "--out", tmp_path / "out")
    assert rc == 1 and "slow: FLAGGED" in out and "goal NOT reached" in out
    assert "1/1 scenarios ran to their end (1 of them FLAGGED by their checks)" in out
    assert ctl_warned(tmp_path / "out" / "slow")
    meta = json.loads((tmp_path / "out" / "slow" / "meta.json").read_text())
    assert meta["status"] == "success" and meta["verdict"] == "flagged"
    ctl = meta["report"]["control"]
    x_end = np.loadtxt(tmp_path / "out" / "slow" / "trajectory.csv", delimiter=",",
                       skiprows=1, usecols=1)[-1]
    assert x_end < 0.7                                   # at most 0.1 m/s × 6 s
    assert ctl["goal"]["distance"] > math.hypot(2 - 0.7, 0.5)
    assert {f["check"] for f in ctl["flags"]} == {"goal", "saturation"}
    f.write_text(SLOW.format(name="slow", options="[options]\nstrict = true"))
    rc, out = cli(capsys, "run", f, "--out", tmp_path / "out")
    assert rc == 1 and "slow: FAILED" in out and "strict = true makes this a failure" in out
    meta = json.loads((tmp_path / "out" / "slow" / "meta.json").read_text())
    assert meta["status"] == "failed"


def test_a_good_run_is_not_flagged_even_under_strict(tmp_path, capsys):
    src = (ROOT / "scenarios" / "control" / "unicycle_csv_kanayama.toml").read_text()
    f = tmp_path / "good.toml"
    # the CSV log next to the scenario
    (tmp_path / "weave_log.csv").write_text(
        (ROOT / "scenarios" / "control" / "weave_log.csv").read_text())
    f.write_text(src.replace("[controller]\n", "[options]\nstrict = true\n\n[controller]\n", 1))
    rc, out = cli(capsys, "run", f, "--out", tmp_path / "out", "--no-animation")
    assert rc == 0 and ": ok —" in out and "goal reached" in out and "FLAGGED" not in out
    meta = json.loads(next((tmp_path / "out").glob("*/meta.json")).read_text())
    assert meta["verdict"] == "ok" and meta["report"]["control"]["goal"]["reached"]


def test_strict_with_a_wrong_value_names_the_key(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(SLOW.format(name="bad", options="[options]\nstrict = 1"))
    rc, out = cli(capsys, "run", f, "--out", tmp_path / "out")
    assert rc == 2 and "options.strict" in out
