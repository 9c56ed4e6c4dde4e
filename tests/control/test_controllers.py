"""Closed-form oracles of the controllers: exponential error decay where the law linearises
exactly, geometric steady states, Lyapunov functions."""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.control import Circle, ClosedLoop, ConstantSpeed, Line, Reference, Trapezoid
from wmrsim.control.controllers.off_axle import OffAxle, OffAxleGains
from wmrsim.control.controllers.omni_pose import OmniPose, OmniPoseGains
from wmrsim.control.controllers.rear_wheel import RearWheel, RearWheelGains
from wmrsim.control.controllers.stanley import Stanley
from wmrsim.errors import InputError
from wmrsim.kinematics.robot import load_robot
from wmrsim.models import Bicycle, Unicycle
from wmrsim.models.wheeled import WheeledRobot

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"


def params(loop, ref, gains=None):
    p = eqx.tree_at(lambda q: q.reference, loop.default_params(), ref)
    return p if gains is None else eqx.tree_at(lambda q: q.controller, p, gains)


def test_off_axle_point_error_decays_exponentially():
    g = OffAxleGains(0.3, 0.8)
    loop = ClosedLoop(Unicycle(), OffAxle())
    ref = Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.5))
    tr = simulate(loop, {"x": 0.4, "y": -2.5, "theta": 0.6}, {"v": 0.0, "omega": 0.0},
                  (0.0, 6.0), params(loop, ref, g), rtol=1e-10, atol=1e-12)
    assert tr.ok

    def point(x, y, th):
        return np.column_stack([x + 0.3 * np.cos(th), y + 0.3 * np.sin(th)])

    e = point(tr["ref_x"], tr["ref_y"], tr["ref_theta"]) - point(tr["x"], tr["y"], tr["theta"])
    np.testing.assert_allclose(e, e[0] * np.exp(-0.8 * tr.t)[:, None], atol=1e-7)


def test_omni_pose_errors_decay_exponentially_through_the_wheel_speeds():
    robot = load_robot(ROBOTS / "omni5.toml")
    loop = ClosedLoop(WheeledRobot(robot), OmniPose())
    ref = Reference(Line(0.0, 0.0, 0.0), Trapezoid(0.3, 0.3, 2.0), spin=(0.0, 2 * np.pi, 2.0))
    g = OmniPoseGains(1.5, 0.7)
    x0 = {"x": -0.1, "y": 0.2, "theta": 0.3}
    tr = simulate(loop, x0, dict.fromkeys(loop.input_names, 0.0), (0.0, 9.0),
                  params(loop, ref, g), rtol=1e-10, atol=1e-12)
    assert tr.ok
    ex, ey = tr["ref_x"] - tr["x"], tr["ref_y"] - tr["y"]
    eth = np.angle(np.exp(1j * (tr["ref_theta"] - tr["theta"])))
    np.testing.assert_allclose(ex, 0.1 * np.exp(-1.5 * tr.t), atol=1e-7)
    np.testing.assert_allclose(ey, -0.2 * np.exp(-1.5 * tr.t), atol=1e-7)
    np.testing.assert_allclose(eth, -0.3 * np.exp(-0.7 * tr.t), atol=1e-7)
    assert np.abs(tr["residual"]).max() < 1e-9         # the IK speeds roll without slipping


def test_omni_pose_refuses_a_robot_that_is_not_omnidirectional():
    from wmrsim.scenario.load import scenario_from_dict

    d = {"model": "wheeled", "robot": str(ROBOTS / "diffdrive.toml"),
         "simulation": {"t_end": 1}, "controller": {"type": "omni_pose"}}
    with pytest.raises(InputError, match="not omnidirectional"):
        scenario_from_dict(d)


def test_stanley_puts_the_front_axle_on_the_circle():
    """At steady state the front axle runs on the path: the rear axle on √(R² − d²)."""
    loop = ClosedLoop(Bicycle(), Stanley())
    ref = Reference(Circle(0.0, 3.0, 3.0), ConstantSpeed(1.0))
    tr = simulate(loop, {"y": 0.5, "theta": 0.3}, {"v": 0.0, "beta_s": 0.0}, (0.0, 30.0),
                  params(loop, ref), rtol=1e-10, atol=1e-12)
    r = np.hypot(tr["x"][-20:], tr["y"][-20:] - 3.0)
    np.testing.assert_allclose(r, np.sqrt(9.0 - 1.0), atol=1e-6)


def test_rear_wheel_feedback_lyapunov_on_a_line():
    """On a straight path V = e² + θ_e²/k_e is non-increasing (Paden et al. 2016)."""
    g = RearWheelGains(1.5, 2.0)
    loop = ClosedLoop(Bicycle(), RearWheel())
    ref = Reference(Line(0.0, 0.0, 0.2), ConstantSpeed(1.0))
    tr = simulate(loop, {"y": 0.8, "theta": -0.5}, {"v": 0.0, "beta_s": 0.0}, (0.0, 12.0),
                  params(loop, ref, g), rtol=1e-10, atol=1e-12, dt_out=0.01)
    assert tr.ok
    e = -np.sin(0.2) * tr["x"] + np.cos(0.2) * tr["y"]
    te = tr["theta"] - 0.2
    V = e**2 + te**2 / 1.5
    assert np.diff(V).max() <= 1e-9 * V[0]
    assert V[-1] < 1e-4 * V[0]


@pytest.mark.parametrize("v, radius", [(0.5, 2.0), (-0.3, 3.0)])
def test_last_trailer_follows_a_circle_on_the_models_own_steady_turn(v, radius):
    """Forward and reversing: the last trailer ends on the circle, and the joint angles are
    the steady turn that wmrsim.models.trailer_turns.steady_turn computes for the tractor's
    feedforward inputs (an independent implementation of the chain geometry)."""
    from wmrsim.control.controllers.trailer_path import steady_chain
    from wmrsim.models.trailer_turns import steady_turn
    from wmrsim.scenario.load import scenario_from_dict

    d = {"model": "trailers", "params": {"L": [0.66, 0.66], "Lh": [0.2, 0.2]},
         "initial": {"x_2": 0.1, "y_2": -radius - 0.2},
         "simulation": {"t_end": 40 if v > 0 else 80, "rtol": 1e-9, "atol": 1e-11},
         "controller": {"type": "trailer_path", "options": {"v": v}, "limits": {"omega_0": 1.5},
                        "reference": {"type": "circle", "radius": radius, "speed": v}}}
    tr = scenario_from_dict(d).simulate()
    assert tr.ok
    assert abs(np.hypot(tr["x_2"][-1], tr["y_2"][-1]) - radius) < 1e-5
    import jax.numpy as jnp

    beta, ratio = steady_chain(jnp.asarray(1 / radius), jnp.array([0.66, 0.66]),
                               jnp.array([0.2, 0.2]))
    st = steady_turn([0.66, 0.66], [0.2, 0.2], omega0=v / radius, v0=v * float(ratio))
    np.testing.assert_allclose(st.R[-1], radius, rtol=1e-9)
    np.testing.assert_allclose([tr["beta_1"][-1], tr["beta_2"][-1]], np.asarray(beta),
                               atol=1e-5)
    np.testing.assert_allclose(np.hypot(tr["x_0"][-1], tr["y_0"][-1]), st.R[0], atol=1e-5)


def test_stanley_drives_an_ackermann_wheel_table_by_body_inputs():
    """The same geometry on Guide 1's Ackermann table (wheelbase 0.9 m read from the table),
    with every wheel rolling without slipping."""
    from wmrsim.scenario.load import scenario_from_dict

    d = {"model": "wheeled", "robot": str(ROBOTS / "ackermann_car.toml"),
         "options": {"drive": "body"}, "initial": {"y": -0.5},
         "simulation": {"t_end": 30, "rtol": 1e-10, "atol": 1e-12},
         "controller": {"type": "stanley", "reference": {"type": "circle", "center": [0, 4],
                                                          "radius": 4, "speed": 1.0}}}
    tr = scenario_from_dict(d).simulate()
    r = np.hypot(tr["x"][-10:], tr["y"][-10:] - 4.0)
    np.testing.assert_allclose(r, np.sqrt(16.0 - 0.81), atol=1e-6)
    assert np.abs(tr["residual"]).max() < 1e-9
    d["options"] = {}
    with pytest.raises(InputError, match="drive"):
        scenario_from_dict(d)


def test_circle_projection_is_the_nearest_point_and_follows_the_turns():
    import jax

    c = Circle(1.0, -2.0, 2.0, 0.3, -1.0)
    rng = np.random.default_rng(4)
    with jax.enable_x64(True):
        pts = zip(rng.normal(1, 3, 20), rng.normal(-2, 3, 20), rng.uniform(-30, 30, 20))
        for x, y, near in pts:
            s = float(c.project(x, y, near))
            assert abs(s - near) <= np.pi * 2.0 + 1e-9
            grid = near + np.linspace(-np.pi * 2, np.pi * 2, 4001)
            px, py, _, _ = (np.asarray(v) for v in c.at(grid))
            d = np.hypot(px - x, py - y)
            pxs, pys, _, _ = (float(v) for v in c.at(s))
            assert np.hypot(pxs - x, pys - y) <= d.min() + 1e-9
