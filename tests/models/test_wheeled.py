"""The wheel-table model: slipping wheels are reported (and fail under ``strict``), car-like
tables driven by body inputs (v, beta_s) keep every constraint, and the bicycle model built
from an Ackermann table.

Closed forms (Ackermann car, P at the rear-axle midpoint, wheelbase L, half track w, wheel
radius r; constant steering δ of the virtual centre wheel): ω = v tan δ / L, the turn centre
at (0, R) with R = L / tan δ, so P runs on the circle x = R sin θ, y = R (1 − cos θ);
r φ̇_RL,RR = v ∓ w ω; the front wheels' angles tan δ_FL,FR = L / (R ∓ w) and rim speeds
ω · √(L² + (R ∓ w)²).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmrsim import cli, simulate
from wmrsim.errors import InputError, LayoutError
from wmrsim.inputs.signals import Table
from wmrsim.kinematics import constraints as kinematics
from wmrsim.kinematics.robot import load_robot, robot_from_dict
from wmrsim.models import Bicycle, BicycleParams, WheeledRobot
from wmrsim.scenario.load import scenario_from_dict
from wmrsim.scenario.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
ACKERMANN = ROOT / "scenarios" / "robots" / "ackermann_car.toml"
L, W, R_WHEEL = 0.9, 0.3, 0.12  # the file's wheelbase, half track, wheel radius [m]
T = 10.0
TS = np.linspace(0.0, T, 41)


def flat(value: float) -> Table:
    """A constant as a table on the output grid: every body-input run here then shares one
    compiled program (same input shapes, same grid)."""
    return Table(TS, np.full(TS.size, float(value)), "linear")


def steady(delta: float) -> dict:
    """A constant steering angle written as the reproducer's sine (amplitude 0): the wheel-speed
    runs here share the reproducer's compiled program."""
    return {"sine": {"amplitude": 0.0, "frequency": 0.1, "offset": delta}}


@pytest.fixture(scope="module")
def ackermann():
    return load_robot(ACKERMANN)


def ackermann_table(rear_driven: bool = True) -> dict:
    """The Ackermann car's robot table, both rear wheels driven."""
    data = tomllib.loads(ACKERMANN.read_text(encoding="utf-8"))
    data["wheels"][1]["driven"] = rear_driven
    return data


def slipping_scenario(name: str, strict: bool | None = None) -> dict:
    """The reproducer: both rear wheels driven at the same rate while the front group steers a
    sine — no rigid motion rolls all four wheels, so the least-squares twist slips them."""
    d = {"name": name, "model": "wheeled", "robot": ackermann_table(),
         "inputs": {"phi_dot_RL": 5.0, "phi_dot_RR": 5.0,
                    "beta_front": {"sine": {"amplitude": 0.4, "frequency": 0.1}}},
         "simulation": {"t_end": T, "dt_out": 0.25},
         "output": {"plots": [], "animation": False}}
    if strict is not None:
        d["options"] = {"strict": strict}
    return d


def write_toml(path: Path, data: dict) -> Path:
    """A minimal TOML writer for the scenario dicts above (tables of scalars, one level of
    inline tables, lists of tables for the robot's wheels)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(e) for e in v) + "]"
        return "{ " + ", ".join(f"{k} = {val(e)}" for k, e in v.items()) + " }"

    lines = [f"{k} = {val(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# -- slipping wheels are reported --------------------------------------------------------------

@pytest.fixture(scope="module")
def slipping(tmp_path_factory):
    out = tmp_path_factory.mktemp("slip")
    return run_scenario(scenario_from_dict(slipping_scenario("ackermann_slip")), out)


def test_slipping_rear_axle_is_reported_in_the_message_and_meta(slipping):
    tr = slipping.trajectory
    assert tr.status == "success" and slipping.ok  # not strict: reported, not a failure
    meta = json.loads((slipping.folder / "meta.json").read_text(encoding="utf-8"))
    assert meta["status"] == "success" and meta["message"] == tr.message
    assert tr.message.startswith(f"integrated to t = {T:g} s")
    assert "CONSTRAINTS VIOLATED" in tr.message
    check = meta["report"]["constraints"]
    assert check["violated"] and meta["report"]["violation"]["strict"] is False
    # how much and when: the largest residual of the run, at the sample where it occurs
    k = int(np.argmax(tr["residual"]))
    assert check["max_residual"] == pytest.approx(tr["residual"][k], rel=1e-12)
    assert check["t_max_residual"] == pytest.approx(tr.t[k])
    assert check["max_residual"] > 0.05  # m/s, rim speed 0.6 m/s
    assert f"residual up to {check['max_residual']:.3g} m/s" in tr.message
    # where: the rear wheels (rolling rows along y at x = 0) slide sideways at P's vy_R
    rows = {(r["wheel"], r["constraint"]): r for r in check["rows"]}
    vy = np.abs(tr["vy_R"])
    for wheel in ("RL", "RR"):
        assert rows[(wheel, "sliding")]["max_abs"] == pytest.approx(vy.max(), rel=1e-9)
    assert vy.max() > 0.01
    worst_sliding = max((r for r in check["rows"] if r["constraint"] == "sliding"),
                        key=lambda r: r["max_abs"])
    assert f"wheel {worst_sliding['wheel']!r} slides sideways" in tr.message
    assert check["samples_violated"] > 0.9 * check["samples"]
    # and the motion is not the car's: ω differs from vx tan δ / L
    assert np.abs(tr["omega"] - tr["vx_R"] * np.tan(tr["beta_front"]) / L).max() > 0.01


def test_strict_makes_a_slipping_run_a_failure_that_keeps_its_results(tmp_path, capsys):
    f = write_toml(tmp_path / "strict_slip.toml", slipping_scenario("strict_slip", strict=True))
    g = write_toml(tmp_path / "lax_slip.toml", slipping_scenario("lax_slip"))
    code = cli.main(["run", str(f), str(g), "--out", str(tmp_path / "o"), "--no-animation"])
    out, err = capsys.readouterr()
    assert code == 1
    line = next(s for s in out.splitlines() if s.startswith("strict_slip:"))
    assert line.startswith("strict_slip: FAILED — CONSTRAINTS VIOLATED")
    assert "strict = true makes this a failure" in line
    lax = next(s for s in out.splitlines() if s.startswith("lax_slip:"))
    assert lax.startswith("lax_slip: ok — integrated") and "CONSTRAINTS VIOLATED" in lax
    assert "1/2 scenarios ran to their end" in err
    folder = tmp_path / "o" / "strict_slip"
    meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    assert meta["status"] == "failed" and meta["report"]["violation"]["strict"] is True
    rows = (folder / "trajectory.csv").read_text(encoding="utf-8").splitlines()
    assert len(rows) == 1 + round(T / 0.25) + 1  # every sample written


# -- body inputs --------------------------------------------------------------------------------

@pytest.mark.parametrize("delta", [0.3, -0.5])
def test_body_inputs_constant_steer_is_the_ackermann_circle(ackermann, delta):
    v = 0.6
    model = WheeledRobot(ackermann, drive="body")
    assert model.input_names == ("v", "beta_s") and model.input_units == ("m/s", "rad")
    tr = simulate(model, {}, {"v": flat(v), "beta_s": flat(delta)}, (0.0, T), ts=TS,
                  rtol=1e-11, atol=1e-12)
    assert tr.status == "success"
    w = v * math.tan(delta) / L
    R = L / math.tan(delta)
    np.testing.assert_allclose(tr["residual"], 0.0, atol=1e-14)
    np.testing.assert_allclose(tr["omega"], w, rtol=1e-13)
    np.testing.assert_allclose(tr["vx_R"], v, rtol=1e-13)
    np.testing.assert_allclose(tr["vy_R"], 0.0, atol=1e-15)
    th = w * TS
    np.testing.assert_allclose(tr["theta"], th, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr["x"], R * np.sin(th), rtol=0, atol=1e-8)
    np.testing.assert_allclose(tr["y"], R * (1 - np.cos(th)), rtol=0, atol=1e-8)
    # every wheel's spin rate and angle, in closed form
    np.testing.assert_allclose(R_WHEEL * tr["phi_dot_RL"], v - W * w, rtol=1e-12)
    np.testing.assert_allclose(R_WHEEL * tr["phi_dot_RR"], v + W * w, rtol=1e-12)
    np.testing.assert_allclose(np.tan(tr["steer_FL"]), L / (R - W), rtol=1e-12)
    np.testing.assert_allclose(np.tan(tr["steer_FR"]), L / (R + W), rtol=1e-12)
    np.testing.assert_allclose(R_WHEEL * tr["phi_dot_FL"], abs(w) * math.hypot(L, R - W),
                               rtol=1e-12)
    np.testing.assert_allclose(R_WHEEL * tr["phi_dot_FR"], abs(w) * math.hypot(L, R + W),
                               rtol=1e-12)
    rep = model.report(tr, model.default_params())
    assert not rep["constraints"]["violated"] and rep["constraints"]["max_residual"] < 1e-14


def test_body_input_wheel_speeds_drive_the_wheel_model_without_slip(ackermann):
    """The derived rear spin rates, fed to the wheel-speed model with the same steering, give
    the same motion with no slip: the body-input mode's speeds are the consistent ones."""
    v, delta = 0.7, 0.35
    body = simulate(WheeledRobot(ackermann, drive="body"), {},
                    {"v": flat(v), "beta_s": flat(delta)}, (0.0, T), ts=TS, rtol=1e-11,
                    atol=1e-12)
    model = WheeledRobot(robot_from_dict(ackermann_table()))
    tw = simulate(model, {}, {"phi_dot_RL": float(body["phi_dot_RL"][0]),
                              "phi_dot_RR": float(body["phi_dot_RR"][0]),
                              "beta_front": steady(delta)}, (0.0, T), ts=TS, rtol=1e-11,
                  atol=1e-12)
    np.testing.assert_allclose(tw["residual"], 0.0, atol=1e-14)
    np.testing.assert_allclose(tw.x, body.x, rtol=0, atol=1e-9)
    assert not model.report(tw, model.default_params())["constraints"]["violated"]


def test_body_inputs_with_p_off_the_axle():
    """P between the axles (rear axle at x = −a, steered front wheel at x = d − a): the turn
    centre is (−a, d / tan δ), so ω = v tan δ / d still and P's sideways speed is a ω."""
    a, d, delta, v = 0.25, 0.5, 0.35, 0.8
    robot = robot_from_dict({"name": "mid", "wheels": [
        {"name": "L", "type": "fixed", "alpha": math.atan2(0.2, -a), "beta": -math.atan2(0.2, -a)
         + math.pi / 2, "l": math.hypot(a, 0.2), "r": 0.1},
        {"name": "R", "type": "fixed", "alpha": math.atan2(-0.2, -a),
         "beta": -math.atan2(-0.2, -a) + math.pi / 2, "l": math.hypot(a, 0.2), "r": 0.1},
        {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": d - a, "r": 0.1,
         "driven": False}]})
    import jax.numpy as jnp

    model = WheeledRobot(robot, drive="body")
    vx, vy, omega, res = np.asarray(model.derived(0.0, jnp.array([1.0, 2.0, 0.3]),
                                                  jnp.array([v, delta]),
                                                  model.default_params()))[:4]
    w = v * math.tan(delta) / d
    assert (vx, vy, omega) == pytest.approx((v, a * w, w), rel=1e-12)
    assert abs(res) < 1e-15
    with pytest.raises(LayoutError, match="x = 0"):  # the bicycle model needs P on the axle
        Bicycle.from_robot(robot)


def test_body_inputs_with_rate_steering(ackermann):
    model = WheeledRobot(ackermann, "rate", drive="body")
    assert model.state_names == ("x", "y", "theta", "beta_s")
    assert model.input_names == ("v", "beta_dot_s")
    assert model.steer_columns == ("beta_s",)
    import jax.numpy as jnp

    p = model.default_params()
    for beta in (-0.2, 0.0, 0.45):
        x, u = jnp.array([0.5, -1.0, 0.8, beta]), jnp.array([0.7, 0.05])
        dx = np.asarray(model.rhs(0.0, x, u, p))
        w = 0.7 * math.tan(beta) / L
        np.testing.assert_allclose(dx, [0.7 * math.cos(0.8), 0.7 * math.sin(0.8), w, 0.05],
                                   rtol=1e-13, atol=1e-15)  # the angle integrates its rate
        d = np.asarray(model.derived(0.0, x, u, p))
        assert d[2] == pytest.approx(w, rel=1e-13, abs=1e-16) and abs(d[3]) < 1e-15


def test_body_inputs_are_refused_for_other_layouts(omni5, diff_drive):
    for robot, cls in ((omni5, "(3, 0)"), (diff_drive, "(2, 0)")):
        with pytest.raises(InputError) as e:
            WheeledRobot(robot, drive="body")
        assert e.value.where == "drive" and cls in e.value.detail
    with pytest.raises(InputError, match="drive"):
        WheeledRobot(omni5, drive="bodies")


def test_scenario_options_are_checked(tmp_path):
    def load(options):
        d = slipping_scenario("opts")
        d["options"] = options
        d["inputs"] = {"v": 1.0, "beta_s": 0.1}
        return scenario_from_dict(d)

    scn = load({"drive": "body", "strict": True})
    assert scn.model.body and scn.model.strict and scn.model.input_names == ("v", "beta_s")
    for options, where, words in (({"drive": "bike"}, "options.drive", "wheels, body"),
                                  ({"strict": "yes"}, "options.strict", "true or false"),
                                  ({"strikt": True}, "options.strikt", "strict")):
        with pytest.raises(InputError) as e:
            load(options)
        assert e.value.where == where and words in e.value.detail
    with pytest.raises(InputError) as e:  # body inputs on the omni robot: the file's key
        scenario_from_dict({"model": "wheeled", "robot": str(ROOT / "scenarios/robots/omni5.toml"),
                            "options": {"drive": "body"}, "inputs": {"v": 1, "beta_s": 0},
                            "simulation": {"t_end": 1}})
    assert e.value.where == "options.drive" and "car-like" in e.value.detail


# -- the bicycle from an Ackermann table ----------------------------------------------------------

def test_bicycle_from_an_ackermann_table_is_the_bicycle_built_by_hand(ackermann):
    by_hand = BicycleParams(d=L, b=W, r=R_WHEEL)
    model = Bicycle.from_robot(ackermann)
    p = model.default_params()
    assert (p.d, p.b, p.r) == pytest.approx((by_hand.d, by_hand.b, by_hand.r), abs=1e-15)
    scn = scenario_from_dict({"model": "bicycle", "robot": str(ACKERMANN),
                              "inputs": {"v": 1.0, "beta_s": 0.2}, "simulation": {"t_end": 1}})
    assert (scn.params.d, scn.params.b, scn.params.r) == pytest.approx((L, W, R_WHEEL))
    # the same motion as the hand-built bicycle, and as the table driven by body inputs
    inputs = {"v": Table(TS, 0.5 + 0.04 * TS, "linear"),  # the shapes of flat(): one program
              "beta_s": Table(TS, 0.4 * np.sin(0.6 * TS), "linear")}
    x0 = {"x": 0.2, "y": -0.3, "theta": 0.5}
    kw = dict(ts=TS, rtol=1e-11, atol=1e-12)
    tb = simulate(model, x0, inputs, (0.0, T), p, **kw)
    th = simulate(Bicycle(), x0, inputs, (0.0, T), by_hand, **kw)
    tw = simulate(WheeledRobot(ackermann, drive="body"), x0, inputs, (0.0, T), **kw)
    np.testing.assert_array_equal(tb.x, th.x)
    np.testing.assert_allclose(tw.x, tb.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tw["phi_dot_RL"], tb["phi_dot_L"], rtol=1e-10)
    np.testing.assert_allclose(tw["phi_dot_RR"], tb["phi_dot_R"], rtol=1e-10)


def test_bicycle_refuses_tables_it_cannot_represent(ackermann):
    data = tomllib.loads(ACKERMANN.read_text(encoding="utf-8"))
    data["wheels"][0]["r"] = 0.15  # rear wheels of different radii
    with pytest.raises(LayoutError, match="radius"):
        Bicycle.from_robot(robot_from_dict(data))
    data = tomllib.loads(ACKERMANN.read_text(encoding="utf-8"))
    del data["steering"]  # two independently steered front wheels: not one bicycle wheel
    with pytest.raises(LayoutError):
        Bicycle.from_robot(robot_from_dict(data))


def test_bicycle_wheel_speeds_match_the_ackermann_inverse_kinematics(ackermann):
    """phi_dot_L/R of the bicycle are the rear wheels' inverse kinematics of the table."""
    import jax.numpy as jnp

    model = Bicycle.from_robot(ackermann)
    v, delta = 0.9, 0.45
    w, pl, pr, _ = np.asarray(model.derived(0.0, jnp.zeros(3), jnp.array([v, delta]),
                                            model.default_params()))
    ik = kinematics.inverse_kinematics(ackermann, (v, 0.0, w), steer=[delta])  # RL RR FL FR
    np.testing.assert_allclose([pl, pr], ik[:2], rtol=1e-12)
