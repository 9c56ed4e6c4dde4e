"""Wheel tables in the loop (wmrsim.control.drive): unicycle controllers and omni_pose driving
wheel tables by their wheel speeds, with wheel-speed limits that scale the whole command.

Oracles: the unicycle loop itself (same reference, same gains) for the trajectory when no
limit binds; the textbook differential-drive wheel speeds ``φ̇_L = (v − bω)/r_L``,
``φ̇_R = (v + bω)/r_R`` at the axle midpoint; a scipy ``solve_ivp`` loop of Kanayama's law with
the uniform scaling written here in numpy for the limited case; the rigid-motion (no slip)
residual of the wheel speeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.load import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "scenarios" / "robots"
AGV = ROBOTS / "agv_diffdrive.toml"                 # origin 0.15 m ahead of the axle
SCENARIO = ROOT / "scenarios" / "control" / "agv_wheel_table_kanayama.toml"
B, A, R_L, R_R = 0.21, 0.15, 0.0752, 0.0748          # the AGV file's parameters

#: The same AGV with its frame origin on the axle midpoint (castors, radii as the file's).
ON_AXLE = """
name = "agv_on_axle"
[[wheels]]
name = "left"
type = "fixed"
x = 0
y = 0.21
heading = 0
r = 0.0752
[[wheels]]
name = "right"
type = "fixed"
x = 0
y = -0.21
heading = 0
r = 0.0748
[[wheels]]
name = "castor_front"
type = "castor"
x = 0.45
y = 0
heading = 0
r = 0.04
d = 0.04
[[wheels]]
name = "castor_rear"
type = "castor"
x = -0.25
y = 0
heading = 0
r = 0.04
d = 0.04
"""

#: The on-axle AGV with its frame turned: body y forward (the wheels roll along +y), so the
#: unicycle heading is θ + π/2.
TURNED = """
name = "agv_turned"
[[wheels]]
name = "left"
type = "fixed"
x = -0.21
y = 0
heading = "pi/2"
r = 0.0752
[[wheels]]
name = "right"
type = "fixed"
x = 0.21
y = 0
heading = "pi/2"
r = 0.0748
[[wheels]]
name = "castor_front"
type = "castor"
x = 0
y = 0.45
heading = "pi/2"
r = 0.04
d = 0.04
"""

TIGHT = {"rtol": 1e-10, "atol": 1e-12}
CIRCLE = {"type": "circle", "center": [0, 0], "radius": 2, "speed": 0.5}
GAINS = {"kx": 1.0, "ky": 4.0, "ktheta": 3.0}


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robots")
    out = {}
    for name, text in (("on_axle", ON_AXLE), ("turned", TURNED)):
        out[name] = folder / f"agv_{name}.toml"
        out[name].write_text(text, encoding="utf-8")
    out["off_axle"] = AGV
    return out


@pytest.fixture(scope="module")
def on_axle(robots):
    return robots["on_axle"]


def scenario(robot, controller, initial, t_end=8.0, sim=None, **top):
    d = {"model": "wheeled" if robot else "unicycle", "initial": initial,
         "simulation": {"t_end": t_end, "dt_out": 0.05, **(sim or TIGHT)},
         "controller": controller, **top}
    if robot:
        d["robot"] = str(robot)
    return scenario_from_dict(d)


def axle_pose(tr, a, psi=0.0):
    """The axle midpoint's pose (the unicycle point) of a table whose origin is ``a`` ahead
    of it and whose wheels roll at ``psi`` from the body x axis."""
    th = np.asarray(tr["theta"]) + psi
    return np.column_stack([tr["x"] - a * np.cos(th), tr["y"] - a * np.sin(th), th])


def test_the_agv_table_is_the_robot_the_tests_assume():
    from wmrsim.kinematics.constraints import mobility
    from wmrsim.kinematics.robot import load_robot

    robot = load_robot(AGV)
    assert mobility(robot).class_ == (2, 0)
    assert robot.driven_names == ("left", "right")
    np.testing.assert_allclose(robot.positions()[:2], [(-A, B), (-A, -B)], atol=1e-15)
    np.testing.assert_allclose(robot.table()["r"][:2], [R_L, R_R], rtol=0, atol=0)


# -- no limit reached: the unicycle loop's trajectory --------------------------------------
@pytest.mark.parametrize("controller, gains", [
    ("kanayama", GAINS), ("off_axle", {"b": 0.3, "k": 0.8}), ("pure_pursuit",
                                                              {"lookahead": 0.6})])
@pytest.mark.parametrize("where, a, psi", [("on_axle", 0.0, 0.0), ("off_axle", A, 0.0),
                                           ("turned", 0.0, np.pi / 2)])
def test_wheel_table_under_a_unicycle_controller_is_the_unicycle_loop(where, a, psi,
                                                                     controller, gains,
                                                                     robots):
    """Same reference and gains, no limit: the table's axle midpoint follows the unicycle
    loop's pose to 1e-8 (both solved at rtol 1e-10, atol 1e-12), the errors are the same, the
    wheel speeds are the textbook ones of the unicycle's (v, ω), and the wheels do not slip.
    Tables: origin on the axle, 0.15 m ahead of it, and on it with the wheels rolling along
    body y."""
    robot = robots[where]
    q0 = {"x": 0.3, "y": -2.3, "theta": 0.3}
    th = q0["theta"] - psi
    p0 = {"x": q0["x"] + a * np.cos(q0["theta"]), "y": q0["y"] + a * np.sin(q0["theta"]),
          "theta": th}
    ctl = {"type": controller, "gains": gains, "reference": CIRCLE}
    uni, tab = scenario(None, ctl, q0), scenario(robot, ctl, p0)
    tu, tw = uni.simulate(), tab.simulate()
    assert tu.ok and tw.ok
    np.testing.assert_allclose(tw.t, tu.t, rtol=0, atol=1e-12)
    pose_u = np.column_stack([tu["x"], tu["y"], tu["theta"]])
    assert np.abs(axle_pose(tw, a, psi) - pose_u).max() < 1e-8
    for k in ("e_cross", "e_heading", "e_along"):
        assert np.abs(tw[k] - tu[k]).max() < 1e-8, k
    v, w = tu["v_applied"], tu["omega_applied"]
    scale = np.abs(tw["phi_dot_left_applied"]).max()
    assert scale > 1.0                                               # the robot does move
    np.testing.assert_allclose(tw["phi_dot_left_applied"], (v - B * w) / R_L, rtol=0,
                               atol=1e-7 * scale)
    np.testing.assert_allclose(tw["phi_dot_right_applied"], (v + B * w) / R_R, rtol=0,
                               atol=1e-7 * scale)
    # the frame origin's velocity in its own frame: (v, a ω) turned by −ψ; no slip
    vf, vl = np.cos(psi) * tw["vx_R"] + np.sin(psi) * tw["vy_R"], \
        -np.sin(psi) * tw["vx_R"] + np.cos(psi) * tw["vy_R"]
    np.testing.assert_allclose(vf, v, rtol=0, atol=1e-7)
    np.testing.assert_allclose(vl, a * tw["omega"], rtol=0, atol=1e-12)
    assert np.abs(tw["residual"]).max() < 1e-12
    assert set(tab.model.plant.input_names) == {"phi_dot_left", "phi_dot_right"}
    assert tab.model.controller.name == controller


# -- wheel-speed limits ------------------------------------------------------------------
def _kanayama_np(q, t, kx, ky, kth, R=2.0, speed=0.5):
    """Kanayama's law (textbook form, v_r > 0) on the circle reference, numpy."""
    phi = -np.pi / 2 + speed * t / R
    xr, yr, thr, wr = R * np.cos(phi), R * np.sin(phi), phi + np.pi / 2, speed / R
    c, s = np.cos(q[2]), np.sin(q[2])
    ex = c * (xr - q[0]) + s * (yr - q[1])
    ey = -s * (xr - q[0]) + c * (yr - q[1])
    eth = np.angle(np.exp(1j * (thr - q[2])))
    return speed * np.cos(eth) + kx * ex, wr + speed * (ky * ey + kth * np.sin(eth))


def _scaled(phi, lim):
    """The whole command scaled so that the fastest wheel is at ``lim`` (numpy)."""
    return phi * min(1.0, lim / np.abs(phi).max())


def _body(phl, phr):
    """(v, ω) of the axle midpoint from the wheel speeds (textbook forward kinematics)."""
    return (R_L * phl + R_R * phr) / 2, (R_R * phr - R_L * phl) / (2 * B)


def test_wheel_speed_limit_scales_the_command_and_keeps_its_curvature():
    """limits = { wheels = 7.6 } on the AGV (origin off the axle): no wheel ever exceeds it,
    where the command is scaled the faster wheel is at its limit and the applied motion has the
    commanded curvature ω/v (a per-wheel clip would not); the loop equals a scipy loop of
    Kanayama's law with the uniform scaling, to 1e-6 m."""
    from scipy.integrate import solve_ivp

    lim = 7.6                                  # the circle itself needs 7.39 rad/s
    p0 = {"x": 0.3, "y": -2.6, "theta": 0.6}
    ctl = {"type": "kanayama", "gains": GAINS, "reference": CIRCLE,
           "limits": {"wheels": lim}}
    scn = scenario(AGV, ctl, p0, t_end=10.0)
    tr = scn.simulate()
    assert tr.ok
    app = np.column_stack([tr["phi_dot_left_applied"], tr["phi_dot_right_applied"]])
    cmd = np.column_stack([tr["phi_dot_left_cmd"], tr["phi_dot_right_cmd"]])
    assert np.abs(app).max() <= lim                              # every sample, every wheel
    scaled = np.abs(cmd).max(axis=1) > lim
    assert 0.05 < scaled.mean() < 0.95                           # the limit binds, not always
    np.testing.assert_allclose(np.abs(app[scaled]).max(axis=1), lim, rtol=1e-12)
    np.testing.assert_allclose(app[~scaled], cmd[~scaled], rtol=0, atol=0)
    va, wa = _body(*app.T)
    vc, wc = _body(*cmd.T)
    assert np.all(va * vc + wa * wc > 0)                         # same direction
    np.testing.assert_allclose(wa * vc - wc * va, 0.0, atol=1e-12 * np.abs(vc * wc).max())
    vk, wk = _body(*np.clip(cmd, -lim, lim).T)                    # what a clip would do
    assert np.abs(wk / vk - wc / vc)[scaled].max() > 0.05
    # the saturation report sees it: cmd ≠ applied on the scaled samples
    share = scn.model.report(tr, scn.params)["control"]["saturated_share"]
    assert share["phi_dot_left"] == pytest.approx(scaled.mean())
    assert np.abs(tr["residual"]).max() < 1e-12                  # rolling, no slip

    def rhs(t, q):
        v, w = _kanayama_np(q, t, 1.0, 4.0, 3.0)
        phi = _scaled(np.array([(v - B * w) / R_L, (v + B * w) / R_R]), lim)
        v, w = _body(*phi)
        return [v * np.cos(q[2]), v * np.sin(q[2]), w]

    q0 = [p0["x"] - A * np.cos(p0["theta"]), p0["y"] - A * np.sin(p0["theta"]), p0["theta"]]
    ref = solve_ivp(rhs, (0.0, 10.0), q0, t_eval=tr.t, rtol=1e-11, atol=1e-12,
                    method="DOP853")
    assert np.abs(axle_pose(tr, A) - ref.y.T).max() < 1e-6


def test_rate_limits_of_a_sampled_loop_step_along_the_command(on_axle):
    """20 Hz, wheels within ±8 rad/s, rate limits 20 rad/s² (1 rad/s per sample): every held
    step is at most 1 rad/s on every wheel and points from the held speeds to the scaled
    command (one factor for both wheels), so the speeds stay within the limits."""
    lim, rho, T = 8.0, 20.0, 0.05
    ctl = {"type": "kanayama", "gains": GAINS, "reference": CIRCLE, "rate": 1 / T,
           "limits": {"wheels": lim}, "rate_limits": {"wheels": rho}}
    scn = scenario(on_axle, ctl, {"x": 0.4, "y": -2.6, "theta": 0.8}, t_end=6.0,
                   sim={"dt_out": T / 4})
    tr = scn.simulate()
    assert tr.ok
    held = np.column_stack([tr["phi_dot_left_applied"], tr["phi_dot_right_applied"]])
    cmd = np.column_stack([tr["phi_dot_left_cmd"], tr["phi_dot_right_cmd"]])
    assert np.abs(held).max() <= lim
    k = np.flatnonzero(np.abs(np.diff(held, axis=0)).max(axis=1) > 0) + 1
    assert k.size > 50
    step = held[k] - held[k - 1]
    assert np.abs(step).max() <= rho * T * (1 + 1e-12)
    target = np.array([_scaled(c, lim) for c in cmd[k]]) - held[k - 1]
    limited = np.abs(target).max(axis=1) > rho * T
    assert limited.sum() > 5                                  # the rate limit binds
    np.testing.assert_allclose(np.abs(step[limited]).max(axis=1), rho * T, rtol=1e-12)
    cross = step[:, 0] * target[:, 1] - step[:, 1] * target[:, 0]
    assert np.abs(cross).max() < 1e-12 * max(1.0, np.abs(target).max()) ** 2
    assert np.all((step * target).sum(axis=1) > 0)
    np.testing.assert_allclose(step[~limited], target[~limited], rtol=0, atol=1e-12)


# -- omnidirectional tables ----------------------------------------------------------------
def _omni_rows():
    from wmrsim.kinematics.constraints import constraint_matrices
    from wmrsim.kinematics.robot import load_robot

    c = constraint_matrices(load_robot(ROBOTS / "omni5.toml"))
    return c.J1 / c.J2[:, None]                                # φ̇ = M ξ̇_R, (5, 3)


def _slip(M, phi):
    """Norm of the part of the wheel speeds ``phi`` (n, 5) that no twist produces [rad/s]."""
    xi = np.linalg.lstsq(M, phi.T, rcond=None)[0]
    return np.linalg.norm(M @ xi - phi.T, axis=0)


def test_omni_pose_with_a_wheel_limit_scales_all_five_wheels():
    """omni5 under omni_pose, wheels within 8 rad/s (binding): applied = s · command with one
    s per sample, the fastest wheel at 8, the speeds those of a twist (no slip; a per-wheel
    clip would slip)."""
    lim = 8.0
    ctl = {"type": "omni_pose", "reference": {"type": "line", "speed": 0.2,
                                               "spin": [0, "pi/2"], "spin_length": 2},
           "limits": {"wheels": lim}}
    scn = scenario(ROBOTS / "omni5.toml", ctl, {"y": 0.3, "theta": 0.5}, t_end=6.0)
    tr = scn.simulate()
    assert tr.ok
    names = [f"phi_dot_{i}" for i in range(1, 6)]
    app = np.column_stack([tr[f"{n}_applied"] for n in names])
    cmd = np.column_stack([tr[f"{n}_cmd"] for n in names])
    assert np.abs(app).max() <= lim
    scaled = np.abs(cmd).max(axis=1) > lim
    assert 0.02 < scaled.mean() < 0.98
    s = np.abs(app).max(axis=1) / np.abs(cmd).max(axis=1)
    np.testing.assert_allclose(app, s[:, None] * cmd, rtol=0, atol=1e-12 * lim)
    np.testing.assert_allclose(np.abs(app[scaled]).max(axis=1), lim, rtol=1e-12)
    M = _omni_rows()
    assert _slip(M, app).max() < 1e-9 and np.abs(tr["residual"]).max() < 1e-9
    assert _slip(M, np.clip(cmd, -lim, lim))[scaled].max() > 1e-2


def test_omni_table_under_kanayama_drives_its_origin_as_a_unicycle():
    """omni5 under Kanayama: with a limit that is not reached the pose equals the unicycle
    loop's to 1e-8 with no sideways speed; with a binding limit the wheels stay within it
    and roll without slipping."""
    omni, p0 = ROBOTS / "omni5.toml", {"x": 0.2, "y": -2.3, "theta": 0.2}
    ctl = {"type": "kanayama", "gains": GAINS, "reference": CIRCLE}
    tu = scenario(None, ctl, p0).simulate()
    free = scenario(omni, {**ctl, "limits": {"wheels": 1e3}}, p0).simulate()
    assert tu.ok and free.ok
    for k in ("x", "y", "theta", "e_cross"):
        assert np.abs(free[k] - tu[k]).max() < 1e-8, k
    assert np.abs(free["vy_R"]).max() < 1e-12
    lim = 10.0
    names = [f"phi_dot_{i}" for i in range(1, 6)]
    assert np.abs(np.column_stack([free[f"{n}_cmd"] for n in names])).max() > lim
    tr = scenario(omni, {**ctl, "limits": {"wheels": lim}}, p0).simulate()
    assert tr.ok
    app = np.column_stack([tr[f"{n}_applied"] for n in names])
    cmd = np.column_stack([tr[f"{n}_cmd"] for n in names])
    assert np.abs(app).max() <= lim
    assert (np.abs(cmd).max(axis=1) > lim).any()
    s = np.abs(app).max(axis=1) / np.abs(cmd).max(axis=1)
    np.testing.assert_allclose(app, s[:, None] * cmd, rtol=0, atol=1e-12 * lim)
    assert np.abs(tr["vy_R"]).max() < 1e-12 and np.abs(tr["residual"]).max() < 1e-9


# -- refused tables and keys ------------------------------------------------------------------
@pytest.mark.parametrize("robot, options, ctl, match", [
    ("tricycle.toml", {}, {"type": "kanayama"}, r'steering group.*drive = \\?"body\\?"'),
    ("ackermann_car.toml", {}, {"type": "pure_pursuit"}, "steering group"),
    ("ackermann_car.toml", {"drive": "body"}, {"type": "kanayama"}, "car controller"),
    ("agv_diffdrive.toml", {}, {"type": "omni_pose"}, "not omnidirectional"),
    ("agv_diffdrive.toml", {}, {"type": "stanley"}, r"class \(2, 0\).*kanayama"),
    ("agv_diffdrive.toml", {}, {"type": "kanayama", "limits": {"wheels": [2, 8]}},
     r"controller\.limits\.wheels.*min < 0 < max"),
    ("agv_diffdrive.toml", {}, {"type": "kanayama", "limits": {"phi_dot_left": [-8, 0]}},
     r"controller\.limits\.phi_dot_left.*min < 0 < max"),
    ("agv_diffdrive.toml", {}, {"type": "kanayama",
                                "limits": {"wheels": 8, "phi_dot_left": 6}},
     r"controller\.limits\.phi_dot_left.*one or the other"),
    ("agv_diffdrive.toml", {}, {"type": "kanayama", "rate": 10,
                                "rate_limits": {"wheels": "fast"}}, r"rate_limits\.wheels"),
])
def test_tables_and_limits_the_mapping_cannot_serve_are_refused(robot, options, ctl, match):
    d = {"model": "wheeled", "robot": str(ROBOTS / robot), "simulation": {"t_end": 1},
         "controller": ctl}
    if options:
        d["options"] = options
    with pytest.raises(InputError, match=match):
        scenario_from_dict(d)


def test_wheels_key_on_a_model_without_wheel_speeds_is_refused():
    d = {"model": "unicycle", "simulation": {"t_end": 1},
         "controller": {"type": "kanayama", "limits": {"wheels": 8}}}
    with pytest.raises(InputError, match=r"controller\.limits\.wheels.*wheel speeds"):
        scenario_from_dict(d)


def test_wheels_key_sets_every_driven_wheel():
    scn = scenario(AGV, {"type": "kanayama", "limits": {"wheels": [-5, 7]},
                         "reference": CIRCLE}, {})
    np.testing.assert_array_equal(scn.params.u_min, [-5, -5])
    np.testing.assert_array_equal(scn.params.u_max, [7, 7])


# -- the bundled AGV scenario, end to end ---------------------------------------------------
def test_agv_scenario_runs_through_the_cli_with_wheel_speeds_within_the_limit(tmp_path,
                                                                            capsys):
    """``wmrsim run`` of the bundled AGV scenario: exit 0, the wheel speeds in trajectory.csv
    within 8 rad/s (and reaching it), the limit reported, the table's robot drawn."""
    from wmrsim import cli
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import drawing

    assert cli.main(["run", str(SCENARIO), "--out", str(tmp_path)]) == 0
    out, _err = capsys.readouterr()
    assert "agv_wheel_table_kanayama: ok" in out and "at its limit" in out
    folder = tmp_path / "agv_wheel_table_kanayama"
    data = np.genfromtxt(folder / "trajectory.csv", delimiter=",", names=True)
    # a run's input columns are the inputs as applied; the unscaled command is <input>_cmd
    for wheel in ("left", "right"):
        assert np.abs(data[f"phi_dot_{wheel}"]).max() <= 8.0
    assert np.abs(np.column_stack([data["phi_dot_left"],
                                   data["phi_dot_right"]])).max() == pytest.approx(8.0)
    assert np.abs(np.column_stack([data["phi_dot_left_cmd"],
                                   data["phi_dot_right_cmd"]])).max() > 8.0
    assert abs(data["e_cross"][-1]) < 1e-3
    meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    assert meta["report"]["control"]["saturated_share"]["phi_dot_left"] > 0
    assert not meta["report"]["constraints"]["violated"]
    rd = drawing(load_scenario(SCENARIO))
    assert len(rd.wheels) == 4                        # two drive wheels and two castors
