"""Goals and the in-order nearest point.

* Past the end of a finite reference every controller stops AT the goal, by position: the
  trackers because the reference stops there, the path followers because their speed is
  limited by the distance left along the path (controllers/_path.py) — with finite commands
  throughout, although the time law's constant speed ends long before the run does.
* A figure eight, and a nearly closed loop started nearer its END than its start, are
  followed in order by every path follower: the nearest point's arc length is monotone from
  0 to the goal (a global nearest point would take the loop's goal at t = 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.load import scenario_from_dict


def _l_path(h=0.05):
    """A straight metre, a quarter circle of 1 m radius, a straight metre (3.57 m), sampled
    every ~h m (densely: the waypoint smoothing is the reference's business, tested there)."""
    a = np.linspace(-np.pi / 2, 0.0, int(np.pi / 2 / h) + 1)[1:-1]
    line1 = np.column_stack([np.linspace(0, 1, int(1 / h) + 1), np.zeros(int(1 / h) + 1)])
    arc = np.column_stack([1 + np.cos(a), 1 + np.sin(a)])
    line2 = np.column_stack([np.full(int(1 / h) + 1, 2.0), np.linspace(1, 2, int(1 / h) + 1)])
    return np.vstack([line1, arc, line2]).tolist()


#: a finite path as waypoints: a straight run, a quarter turn, a straight run
POINTS = _l_path()
#: stated bounds at the end of the run: distance of the tracked point to the goal [m] and the
#: speed [m/s] (at rest)
GOAL_DIST, AT_REST = 0.02, 1e-3
#: the car-like cases drive a bicycle of 0.4 m wheelbase (Stanley's rear axle cuts a 1 m
#: radius turn by R − √(R² − d²): 1 m for the default d = 1 m)
CAR = {"params": {"d": 0.4}}
PATH_FOLLOWERS = ("pure_pursuit", "stanley", "rear_wheel", "trailer_path")


def run(model, controller, reference, initial, t_end, extra=None, dt_out=0.05, **ctrl):
    d = {"model": model, "initial": initial,
         "simulation": {"t_end": t_end, "rtol": 1e-9, "atol": 1e-11, "dt_out": dt_out},
         "controller": {"type": controller, "reference": reference, **ctrl}}
    d.update(extra or {})
    scn = scenario_from_dict(d)
    tr = scn.simulate()
    assert tr.ok, (controller, tr.message if hasattr(tr, "message") else "")
    return scn, tr


GOAL_CASES = [  # model, controller, gear, speed input, extra scenario keys, controller keys
    ("unicycle", "kanayama", "forward", "v", {}, {}),
    ("unicycle", "kanayama", "reverse", "v", {}, {}),
    ("unicycle", "off_axle", "reverse", "v", {}, {}),
    ("unicycle", "pure_pursuit", "forward", "v", {}, {}),
    ("bicycle", "pure_pursuit", "reverse", "v", CAR, {"rate": 50}),
    ("bicycle", "stanley", "forward", "v", CAR, {}),
    ("bicycle", "stanley", "reverse", "v", CAR, {}),
    ("bicycle", "rear_wheel", "reverse", "v", CAR, {}),
    ("trailers", "trailer_tractor", "forward", "v_0", {"params": {"L": [0.66], "Lh": [0.2]}},
     {}),
    ("trailers", "trailer_path", "reverse", "v_0", {"params": {"L": [0.66], "Lh": [0.2]}},
     {"options": {"v": -0.3}}),
]


@pytest.mark.slow
@pytest.mark.parametrize("model, controller, gear, vin, extra, keys", GOAL_CASES,
                         ids=[f"{c[1]}-{c[0]}-{c[2]}" for c in GOAL_CASES])
def test_past_the_end_of_a_finite_reference_the_robot_rests_at_the_goal(
        model, controller, gear, vin, extra, keys):
    """A constant 0.4 m/s (0.3 m/s for the reversing chain) along the waypoints, ending after
    9–12 s, run for 22 s from 0.1 m off the start: commands finite, the tracked point within
    GOAL_DIST of the goal and at rest at the end; the robot never drove the other way."""
    speed = 0.3 if model == "trailers" and gear == "reverse" else 0.4
    ref = {"type": "polyline", "points": POINTS, "speed": speed, "gear": gear}
    th0 = 0.0 if gear == "forward" else np.pi
    if model == "trailers":
        initial = {"y_1": 0.1, "theta_1": th0, "theta_0": th0}
        if controller == "trailer_tractor":   # the tractor (tracked) at the start, the
            initial = {"x_1": -0.86, "y_1": 0.1}   # trailer behind it
    else:
        initial = {"y": 0.1, "theta": th0}
    scn, tr = run(model, controller, ref, initial, 22.0, extra, **keys)
    loop = scn.model
    cmds = np.column_stack([tr[f"{n}_cmd"] for n in loop.plant.input_names])
    assert np.isfinite(cmds).all() and np.abs(cmds).max() < 10.0
    dist = np.hypot(tr["e_along"][-1], tr["e_cross"][-1])
    assert dist < GOAL_DIST, (controller, dist)
    gx, gy, _gth, _sg = scn.params.reference.goal()
    px, py, _ = (np.asarray(a) for a in loop.controller.tracked_pose(
        loop.plant, np.asarray(tr.x[-1][:len(loop.plant.state_names)]), scn.params.plant))
    assert np.hypot(px - gx, py - gy) < GOAL_DIST + 1e-9
    v = np.asarray(tr[f"{vin}_applied"])
    assert abs(v[-1]) < AT_REST
    if controller in PATH_FOLLOWERS:   # never backed onto the goal (a tracker may: its
        want = 1.0 if gear == "forward" else -1.0     # v = v_r cos e_θ + k_x e_x at rest)
        assert np.all(v * want >= -1e-9)


def figure_eight(n=121, a=2.5, u0=0.2):
    u = np.linspace(u0, 2 * np.pi - u0, n)
    return np.column_stack([a * np.sin(u), a * np.sin(u) * np.cos(u)])


IN_ORDER = [("unicycle", "pure_pursuit"), ("bicycle", "stanley"), ("bicycle", "rear_wheel")]


@pytest.mark.parametrize("model, controller", IN_ORDER)
def test_a_figure_eight_is_followed_in_order(model, controller):
    """Through the crossing twice: the reported arc length of the nearest point runs
    monotonically from 0 to the goal, the robot never leaves for the other branch, and it
    rests at the goal."""
    from wmrsim.control.table import reference_from_table

    pts = figure_eight()
    ref_t = {"type": "polyline", "points": pts.tolist(), "speed": 0.8}
    L = reference_from_table(ref_t).curve.length()
    t0 = (pts[1] - pts[0]) / np.hypot(*(pts[1] - pts[0]))
    th0 = float(np.arctan2(t0[1], t0[0]))
    p0 = pts[0] + 0.1 * np.array([-t0[1], t0[0]])                  # 0.1 m left of the start
    _scn, tr = run(model, controller, ref_t, {"x": p0[0], "y": p0[1], "theta": th0},
                   L / 0.8 + 10.0, CAR if model == "bicycle" else None)
    s_near = tr["e_along"] + np.clip(0.8 * tr.t, 0.0, L)            # its arc length
    assert s_near[0] < 0.05
    assert np.diff(s_near).min() > -1e-6
    assert abs(s_near[-1] - L) < GOAL_DIST
    assert np.abs(tr["e_cross"]).max() < 0.2
    assert abs(np.asarray(tr["v_applied"])[-1]) < AT_REST


@pytest.mark.slow
@pytest.mark.parametrize("model, controller", IN_ORDER)
def test_a_nearly_closed_loop_started_near_its_end_is_followed_from_its_start(model, controller):
    """The issue's case: a loop of radius 2 m open by 0.6 m, the robot 0.45 m off the path at
    the start, on the side of the end — nearer the end (the goal) than the start, so a global
    nearest point says "arrived" at t = 0. The windowed search around the reference's own
    start drives the whole loop, in order, to rest at the goal."""
    from wmrsim.control.table import reference_from_table

    a = np.linspace(0.0, 2 * np.pi - 0.3, 120)
    pts = np.column_stack([2 * np.sin(a), 2 - 2 * np.cos(a)])         # starts at 0, +x
    ref_t = {"type": "polyline", "points": pts.tolist(), "speed": 0.8}
    ref = reference_from_table(ref_t)
    L = ref.curve.length()
    p0 = np.array([-0.45, 0.0])
    assert np.hypot(*(p0 - pts[-1])) < 0.45
    assert float(ref.curve.project(p0[0], p0[1])) > 0.99 * L           # the global trap
    _scn, tr = run(model, controller, ref_t, {"x": p0[0], "y": p0[1]}, L / 0.8 + 10.0,
                   CAR if model == "bicycle" else None)
    s_near = tr["e_along"] + np.clip(0.8 * tr.t, 0.0, L)
    assert s_near[0] < 0.05
    assert np.diff(s_near).min() > -1e-6
    assert abs(s_near[-1] - L) < GOAL_DIST
    # Stanley steers the FRONT axle onto the path: on the loop's curvature (R = 2 m) its rear
    # axle runs R − √(R² − d²) = 0.040 m inside
    bound = 0.045 if controller == "stanley" else GOAL_DIST
    assert np.hypot(tr["x"][-1] - pts[-1, 0], tr["y"][-1] - pts[-1, 1]) < bound
    assert abs(np.asarray(tr["v_applied"])[-1]) < AT_REST


def test_sampled_loops_take_the_progress_estimator_but_not_integrators():
    """The path followers' progress state runs continuously in a sampled loop (it moves
    between samples); a controller with integrators is still refused a rate."""
    scn, tr = run("bicycle", "pure_pursuit", {"type": "line", "speed": 0.5},
                  {"y": 0.3}, 1.0, dt_out=0.01, rate=10)
    lag = np.asarray(tr["s_lag"])[(tr.t > 0.105) & (tr.t < 0.195)]   # within one sample
    assert lag.size >= 8 and np.all(np.abs(np.diff(lag)) > 1e-9)
    beta = np.asarray(tr["beta_s_applied"])[(tr.t > 0.105) & (tr.t < 0.195)]
    assert np.ptp(beta) == 0.0                                          # the command is held
    with pytest.raises(InputError, match="integrator"):
        scenario_from_dict({"model": "skid_steer", "simulation": {"t_end": 1},
                            "controller": {"type": "skid_steer_pi", "rate": 10}})
