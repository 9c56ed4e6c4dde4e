"""Models: the contract every registered model follows, and the physics of each.

The contract test runs over every entry of ``wmrsim.registry.MODELS`` (models that need a wheel
table are built on each bundled robot), so a newly registered model is checked without writing
anything here. The physics tests compare the generic wheel-table model with the bicycle model
and with closed-form motions (docs/physics.md §1.3–1.4).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.errors import InputError, LayoutError
from wmrsim.inputs.signals import Table
from wmrsim.kinematics import constraints as kinematics
from wmrsim.models import Bicycle, BicycleParams, Model, Unicycle, WheeledRobot
from wmrsim.registry import MODELS

T = 2.0
TS = np.linspace(0.0, T, 21)


def flat(value: float) -> Table:
    """A constant as a three-row linear table: the bicycle runs here then use the same
    compiled program as those of tests/test_sim.py (same input shapes and grid)."""
    return Table(np.array([0.0, T / 2, T]), np.full(3, float(value)), "linear")


# -- the contract ---------------------------------------------------------------------------

ROBOT_FIXTURES = ("tricycle", "omni5", "diff_drive")
#: Wheel-table cases beyond one per robot with angle steering: (robot, steering, drive).
TABLE_CASES = ([(r, "angle", "wheels") for r in ROBOT_FIXTURES]
               + [("tricycle", "rate", "wheels"), ("tricycle", "angle", "body"),
                  ("ackermann", "rate", "body")])
CONTRACT_CASES = [
    pytest.param((name, robot, steering, drive),
                 id=(f"{name}-{robot}-{steering}" + ("" if drive == "wheels" else f"-{drive}"))
                 if robot else name)
    for name, entry in MODELS.items()
    for robot, steering, drive in (TABLE_CASES if entry.needs_robot else [(None, None, None)])
]


@pytest.fixture(scope="module")
def ackermann():
    """The bundled Ackermann car (two fixed rear wheels, an Ackermann front group)."""
    from pathlib import Path

    from wmrsim.kinematics.robot import load_robot

    return load_robot(Path(__file__).resolve().parents[2] / "scenarios/robots/ackermann_car.toml")


def build(name, robot, steering, drive=None):
    cls = MODELS[name].model
    if robot is None:
        return cls()
    kw = {} if drive in (None, "wheels") else {"drive": drive}
    return cls(robot, steering, **kw) if steering != "angle" else cls(robot, **kw)


@pytest.fixture(params=CONTRACT_CASES)
def model(request):
    name, robot, steering, drive = request.param
    return build(name, request.getfixturevalue(robot) if robot else None, steering, drive)


def sample_point(model: Model):
    """A generic (t, x, u): no special angles, non-zero inputs."""
    n_x, n_u = len(model.state_names), len(model.input_names)
    x = jnp.asarray(0.1 + 0.37 * np.arange(n_x) % 1.3 - 0.4)
    u = jnp.asarray(0.3 + 0.21 * np.arange(n_u))
    return 0.7, x, u


def test_names_and_units(model):
    for names, units in ((model.state_names, model.state_units),
                         (model.input_names, model.input_units),
                         (model.derived_names, model.derived_units)):
        assert isinstance(names, tuple) and isinstance(units, tuple)
        assert len(names) == len(units)
        assert all(isinstance(n, str) and n.isidentifier() for n in names)
        assert all(isinstance(u, str) and u for u in units)
    columns = model.state_names + model.input_names + model.derived_names
    assert len(set(columns)) == len(columns), "trajectory columns must have unique names"
    assert "t" not in columns
    assert set(model.pose_names) <= set(model.state_names)
    assert model.name in MODELS and model.description


def test_rhs_and_derived_shapes_and_jit(model):
    t, x, u = sample_point(model)
    p = model.default_params()
    model.validate_params(p)
    dx = model.rhs(t, x, u, p)
    assert dx.shape == (len(model.state_names),) and dx.dtype == jnp.float64
    assert np.all(np.isfinite(dx))
    d = model.derived(t, x, u, p)
    assert d.shape == (len(model.derived_names),) and np.all(np.isfinite(d))
    # pure and traceable: the jitted functions give the same numbers
    np.testing.assert_allclose(jax.jit(model.rhs)(t, x, u, p), dx, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(jax.jit(model.derived)(t, x, u, p), d, rtol=1e-13, atol=1e-15)
    # the parameters are a pytree of float leaves (so vmap/grad can reach them)
    assert all(np.asarray(leaf).dtype.kind == "f" for leaf in jax.tree_util.tree_leaves(p))


def test_models_are_frozen_hashable_and_equal_by_structure(model, request):
    name, robot, steering, drive = request.node.callspec.params["model"]
    again = build(name, request.getfixturevalue(robot) if robot else None, steering, drive)
    assert again == model and hash(again) == hash(model)
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.steering = "other"  # any attribute: frozen dataclass
    r = request.getfixturevalue(robot) if robot is not None else None
    if r is not None and r.parameters:  # other numbers, same structure: same compilation
        # (except an Ackermann wheelbase, which is structure: other numbers there compile anew)
        keep = {g.wheelbase.text for g in r.groups if g.wheelbase is not None}
        other = build(name, r.with_parameters(**{k: 1.5 * v for k, v in r.parameters.items()
                                                 if k not in keep}), steering, drive)
        assert other == model and hash(other) == hash(model)
        assert not np.allclose(other.default_params().l, model.default_params().l)


def test_structure_differences_are_unequal(tricycle, omni5):
    assert WheeledRobot(tricycle) != WheeledRobot(tricycle, "rate")
    assert WheeledRobot(tricycle) != WheeledRobot(omni5)
    assert WheeledRobot(tricycle) != WheeledRobot(tricycle, drive="body")
    assert WheeledRobot(tricycle, strict=True) == WheeledRobot(tricycle)  # not structure
    assert Unicycle() != Bicycle()
    assert Bicycle() == Bicycle(BicycleParams(d=2.0))  # parameters are not structure
    with pytest.raises(InputError, match="steering"):
        WheeledRobot(tricycle, "angles")


# -- the tricycle: wheel table vs bicycle ---------------------------------------------------

V, BETA = 0.8, 0.3


def tricycle_speeds(robot, v, beta):
    """Spin rates (φ̇_L, φ̇_R) of the driven rear wheels for the bicycle motion (v, β_s)."""
    d = robot.parameters["d"]
    phi = kinematics.inverse_kinematics(robot, (v, 0.0, v * math.tan(beta) / d), steer=[beta])
    names = [w.name for w in robot.wheels]
    return {f"phi_dot_{n}": float(phi[names.index(n)]) for n in robot.driven_names}


def test_tricycle_table_with_consistent_speeds_is_the_bicycle(tricycle):
    model = WheeledRobot(tricycle)
    assert model.input_names == ("phi_dot_L", "phi_dot_R", "beta_F")
    x0 = {"x": 0.3, "y": -0.1, "theta": 0.4}
    tr = simulate(model, x0, {**tricycle_speeds(tricycle, V, BETA), "beta_F": BETA}, (0.0, T),
                  ts=TS, rtol=1e-10, atol=1e-10)
    ref = simulate(Bicycle.from_robot(tricycle), x0, {"v": flat(V), "beta_s": flat(BETA)},
                   (0.0, T), ts=TS, rtol=1e-10, atol=1e-10)
    assert tr.status == ref.status == "success"
    np.testing.assert_allclose(tr.x, ref.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(tr["residual"], 0.0, atol=1e-12)
    np.testing.assert_allclose(tr["omega"], ref["omega"], rtol=1e-12)
    np.testing.assert_allclose(tr["vx_R"], V, rtol=1e-12)
    np.testing.assert_allclose(tr["vy_R"], 0.0, atol=1e-12)


def test_tricycle_inconsistent_speeds_show_a_residual(tricycle):
    """Equal rear speeds with the front wheel turned: no rigid motion satisfies all rows; the
    model moves by the least-squares twist and reports the misfit."""
    phi = 8.0
    tr = simulate(WheeledRobot(tricycle), {},
                  {"phi_dot_L": phi, "phi_dot_R": phi, "beta_F": BETA}, (0.0, T), ts=TS,
                  rtol=1e-10, atol=1e-10)
    fk = kinematics.forward_kinematics(tricycle, [phi, phi], steer=[BETA])
    assert not fk.consistent
    np.testing.assert_allclose(tr["residual"], np.linalg.norm(fk.residual), rtol=1e-10)
    assert tr["residual"].min() > 0.05  # m/s: clearly not zero (rim speed 0.8 m/s)
    np.testing.assert_allclose(tr.derived[:, :3], np.tile(fk.twist, (TS.size, 1)),
                               rtol=1e-10, atol=1e-12)


def test_rate_steering_integrates_the_steering_angle(tricycle):
    model = WheeledRobot(tricycle, "rate")
    assert model.state_names == ("x", "y", "theta", "beta_F")
    assert model.input_names == ("phi_dot_L", "phi_dot_R", "beta_dot_F")
    assert model.input_units[-1] == "rad/s" and model.state_units[-1] == "rad"
    beta0, rate = -0.2, 0.25
    speeds = tricycle_speeds(tricycle, V, 0.0)
    tr = simulate(model, {"beta_F": beta0}, {**speeds, "beta_dot_F": rate}, (0.0, T), ts=TS,
                  rtol=1e-10, atol=1e-10)
    assert tr.status == "success"
    np.testing.assert_allclose(tr["beta_F"], beta0 + rate * TS, rtol=0, atol=1e-12)
    # at every sample the twist is the forward kinematics at that sample's steering angle
    for k in (0, 7, 20):
        fk = kinematics.forward_kinematics(tricycle, list(speeds.values()),
                                           steer=[tr["beta_F"][k]])
        np.testing.assert_allclose(tr.derived[k, :3], fk.twist, rtol=1e-9, atol=1e-12)
    # and θ̇ = ω along the run (Simpson's rule on the sampled ω)
    from scipy.integrate import simpson

    assert tr["theta"][-1] == pytest.approx(simpson(tr["omega"], x=TS), abs=1e-7)


# -- the 5-wheel omni robot -----------------------------------------------------------------

def test_omni5_constant_world_twist_is_a_straight_line(omni5):
    """Speeds from the inverse kinematics of a world twist (ω = 0) give that exact motion."""
    twist, theta0 = np.array([0.3, -0.2, 0.0]), 0.7
    phi = kinematics.inverse_kinematics(omni5, twist, theta=theta0)
    model = WheeledRobot(omni5)
    tr = simulate(model, {"x": 1.0, "y": 2.0, "theta": theta0},
                  dict(zip(model.input_names, phi)), (0.0, T), ts=TS, rtol=1e-10, atol=1e-10)
    exact = np.column_stack([1.0 + 0.3 * TS, 2.0 - 0.2 * TS, np.full(TS.size, theta0)])
    np.testing.assert_allclose(tr.x, exact, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr["residual"], 0.0, atol=1e-12)


def test_omni5_constant_body_twist_is_a_circle(omni5):
    """Constant wheel speeds = constant body twist (vx, vy, ω): an exact circular arc."""
    vx, vy, w = 0.2, 0.1, 0.5
    phi = kinematics.inverse_kinematics(omni5, (vx, vy, w))
    model = WheeledRobot(omni5)
    tr = simulate(model, {}, dict(zip(model.input_names, phi)), (0.0, T), ts=TS, rtol=1e-10,
                  atol=1e-10)
    th = w * TS
    exact = np.column_stack([(vx * np.sin(th) + vy * np.cos(th) - vy) / w,
                             (-vx * np.cos(th) + vy * np.sin(th) + vx) / w, th])
    assert np.abs(tr.x - exact).max() < 1e-8
    np.testing.assert_allclose(tr.derived[:, :3], np.tile([vx, vy, w], (TS.size, 1)),
                               rtol=1e-12, atol=1e-14)


# -- differential drive ---------------------------------------------------------------------

def test_differential_drive_rhs_is_the_unicycle(diff_drive):
    """docs/physics.md §1.4: v = r(φ̇_R + φ̇_L)/2, ω = r(φ̇_R − φ̇_L)/(2l)."""
    model = WheeledRobot(diff_drive)
    assert model.input_names == ("phi_dot_R", "phi_dot_L")
    r, l = 0.1, 0.25
    x = jnp.array([0.5, -1.0, 0.8])
    for pr, pl in ((10.0, 10.0), (12.0, 4.0), (-3.0, 5.0)):
        dx = model.rhs(0.0, x, jnp.array([pr, pl]), model.default_params())
        ref = Unicycle().rhs(0.0, x, jnp.array([r * (pr + pl) / 2, r * (pr - pl) / (2 * l)]),
                             None)
        np.testing.assert_allclose(dx, ref, rtol=1e-12, atol=1e-14)


# -- the bicycle model ----------------------------------------------------------------------

def test_bicycle_from_robot_reads_the_consistent_tricycle(tricycle):
    p = Bicycle.from_robot(tricycle).default_params()
    assert (float(p.d), float(p.b), float(p.r)) == pytest.approx((0.5, 0.2, 0.1), abs=1e-12)


def test_bicycle_from_robot_rejects_other_layouts(tricycle_guide1, omni5, diff_drive):
    with pytest.raises(LayoutError) as e:
        Bicycle.from_robot(tricycle_guide1)
    assert "tricycle_guide1_table1" in str(e.value)
    for robot in (omni5, diff_drive):
        with pytest.raises(LayoutError, match="car-like"):
            Bicycle.from_robot(robot)


@pytest.mark.parametrize(("v", "beta"), [(1.0, 0.0), (0.8, 0.3), (-0.5, -0.6), (1.2, 1.2)])
def test_bicycle_wheel_speeds_are_the_tricycle_inverse_kinematics(tricycle, v, beta):
    model = Bicycle.from_robot(tricycle)
    p = model.default_params()
    b, d, r = 0.2, 0.5, 0.1
    w, phi_L, phi_R, phi_F = np.asarray(model.derived(0.0, jnp.zeros(3), jnp.array([v, beta]),
                                                      p))
    assert w == pytest.approx(v * math.tan(beta) / d, abs=1e-14)
    ik = kinematics.inverse_kinematics(tricycle, (v, 0.0, w), steer=[beta])  # L, R, F
    np.testing.assert_allclose([phi_L, phi_R, phi_F], ik, rtol=1e-12, atol=1e-12)
    # docs/physics.md §1.4 in closed form
    np.testing.assert_allclose([r * phi_L, r * phi_R, r * phi_F],
                               [v - b * w, v + b * w, v / math.cos(beta)], rtol=1e-12,
                               atol=1e-13)
    dx = model.rhs(0.0, jnp.array([0.0, 0.0, 0.4]), jnp.array([v, beta]), p)
    np.testing.assert_allclose(dx, [v * math.cos(0.4), v * math.sin(0.4), w], rtol=1e-13,
                               atol=1e-15)


def test_bicycle_params_are_checked():
    m = Bicycle()
    for bad, where in ((BicycleParams(d=0.0), "params.d"), (BicycleParams(b=-0.1), "params.b"),
                       (BicycleParams(r=0.0), "params.r")):
        with pytest.raises(InputError) as e:
            m.validate_params(bad)
        assert e.value.where == where
