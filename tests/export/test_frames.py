"""Time stamps, frames, twist and joints of the exporters, against closed forms."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmrsim.errors import InputError
from wmrsim.export.frames import (
    body_twist,
    joint_values,
    layout_for,
    parse_start,
    stamps_ns,
    wheel_quaternion,
    yaw_quaternion,
)
from wmrsim.sim.trajectory import Trajectory


def circle(model="unicycle", n=401, t1=4.0, v=0.5, w=0.3, extra=None):
    """A robot on the circle of radius v/w: x = R sin ωt, y = R (1 − cos ωt), θ = ωt."""
    t = np.linspace(0.0, t1, n)
    R = v / w
    x = np.column_stack([R * np.sin(w * t), R * (1 - np.cos(w * t)), w * t])
    u = np.column_stack([np.full(n, v), np.full(n, w)])
    d_names, d_units, d = (), (), np.zeros((n, 0))
    if extra:
        d_names = tuple(extra)
        d_units = tuple("rad/s" for _ in extra)
        d = np.column_stack([extra[k] for k in extra])
    return Trajectory(t, x, u, d, ("x", "y", "theta"), ("m", "m", "rad"), ("v", "omega"),
                      ("m/s", "rad/s"), d_names, d_units, model=model)


def exact_ns(t: float) -> int:
    """Nearest integer to t·10⁹ on the float's exact value (ties to even), by Fraction."""
    return round(Fraction(t) * 10**9)


@given(st.floats(min_value=0.0, max_value=1e7, allow_nan=False),
       st.integers(min_value=0, max_value=2**62))
@settings(max_examples=200, deadline=None)
def test_stamps_are_exact_nanoseconds(t, start):
    assert stamps_ns([t], start, max_sec=2**63) == [start + exact_ns(t)]


def test_stamps_of_decimal_times_and_a_start_in_seconds():
    assert stamps_ns([0.0, 0.1, 0.3, 2e-9, 2.5e-9], 0) == [0, 100_000_000, 300_000_000, 2,
                                                        exact_ns(2.5e-9)]
    start = parse_start("1700000000.123456789")
    assert start == 1_700_000_000_123_456_789
    assert stamps_ns([0.05], start) == [1_700_000_000_173_456_789]
    assert parse_start(7) == 7                      # an int is nanoseconds
    assert parse_start(1.5) == 1_500_000_000
    for bad in (-1, "-0.5", "soon", float("nan"), True):
        with pytest.raises(InputError):
            parse_start(bad)
    with pytest.raises(InputError, match="column t"):
        stamps_ns([0.0, float("nan")])


def test_yaw_and_wheel_quaternions_are_unit_and_give_the_angles_back():
    th = np.linspace(-7.0, 7.0, 57)
    q = yaw_quaternion(th)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    back = 2 * np.arctan2(q[:, 2], q[:, 3])
    assert np.allclose(np.angle(np.exp(1j * (back - th))), 0.0, atol=1e-14)
    # steer then spin: the rotation matrix is Rz(steer) @ Ry(spin)
    steer, spin = 0.4, 1.1
    x, y, z, w = wheel_quaternion(np.array([steer]), np.array([spin]))[0]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    cz, sz, cy, sy = np.cos(steer), np.sin(steer), np.cos(spin), np.sin(spin)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    assert np.allclose(R, Rz @ Ry, atol=1e-15)


def test_twist_from_the_model_and_from_finite_differences_agree_with_the_circle():
    own = circle("unicycle")
    lay = layout_for(own)
    assert lay.twist_source == "model"
    assert np.array_equal(body_twist(own, lay), np.column_stack([own["v"], np.zeros(401),
                                                                 own["omega"]]))
    other = circle("somebody_elses_model")
    lay2 = layout_for(other)
    assert lay2.twist_source == "finite differences" and lay2.notes
    tw = body_twist(other, lay2)
    # second-order differences (h = 0.01 s): error ~ h² v ω² inside; first order at the ends
    assert np.allclose(tw[1:-1], [0.5, 0.0, 0.3], atol=1e-5)
    assert np.allclose(tw[[0, -1]], [0.5, 0.0, 0.3], atol=2e-3)


def test_wheel_angle_is_the_integral_of_its_speed():
    t = np.linspace(0.0, 2.0, 201)
    spin = 3.0 + 2.0 * t                         # φ̇ linear in t: the trapezoid rule is exact
    tr = circle("unicycle", n=201, t1=2.0, extra={"phi_dot_L": spin})
    lay = layout_for(tr)
    (j,) = lay.joints
    assert j.name == "wheel_L"
    pos, vel = joint_values(tr, j)
    assert np.array_equal(vel, spin)
    assert np.allclose(pos, 3.0 * t + t**2, atol=1e-13)


def test_trailer_layout_has_the_tractor_as_base_link_and_one_frame_per_trailer():
    n = 5
    t = np.linspace(0, 1, n)
    names = ("x_2", "y_2", "theta_2", "theta_1", "theta_0")
    x = np.random.default_rng(0).normal(size=(n, 5))
    dn = ("x_0", "x_1", "y_0", "y_1", "beta_1", "beta_2")
    d = np.random.default_rng(1).normal(size=(n, 6))
    tr = Trajectory(t, x, np.zeros((n, 2)), d, names, ("m", "m", "rad", "rad", "rad"),
                    ("omega_0", "v_0"), ("rad/s", "m/s"), dn, ("m",) * 4 + ("rad",) * 2,
                    model="trailers")
    lay = layout_for(tr)
    assert lay.pose == ("x_0", "y_0", "theta_0")
    assert lay.links == (("trailer_1", ("x_1", "y_1", "theta_1")),
                         ("trailer_2", ("x_2", "y_2", "theta_2")))
    assert [j.name for j in lay.joints] == ["hitch_1", "hitch_2"]
    assert lay.twist == ("v_0", None, "omega_0")


def test_a_trajectory_without_a_planar_pose_is_refused():
    t = np.linspace(0, 1, 3)
    tr = Trajectory(t, np.zeros((3, 1)), np.zeros((3, 0)), np.zeros((3, 0)), ("q",), ("m",),
                    (), (), model="mass")
    with pytest.raises(InputError, match="no pose columns"):
        layout_for(tr)
