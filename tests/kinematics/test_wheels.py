"""wmrsim.kinematics.wheels: the wheel types and their constraint rows, against the velocity of
the contact point computed from first principles (rigid-body kinematics, not the rows)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmrsim.kinematics.wheels import WHEEL_TYPES, Wheel, rolling_row, sliding_row

ANGLE = st.floats(-math.pi, math.pi)


def contact_velocity(alpha, beta, l, twist):
    """Velocity of the wheel centre in the wheel frame (along the wheel plane, across it) for a
    robot-frame twist (vx, vy, ω): v = (vx, vy) + ω × (l cos α, l sin α)."""
    vx, vy, w = twist
    px, py = l * math.cos(alpha), l * math.sin(alpha)
    v = np.array([vx - w * py, vy + w * px])
    heading = alpha + beta - math.pi / 2            # direction in which the wheel rolls
    along = np.array([math.cos(heading), math.sin(heading)])
    across = np.array([-math.sin(heading), math.cos(heading)])
    return float(v @ along), float(v @ across)


def test_the_registry_of_wheel_types():
    assert set(WHEEL_TYPES) == {"fixed", "steered", "castor", "swedish", "spherical"}
    for kind, cls in WHEEL_TYPES.items():
        assert issubclass(cls, Wheel) and cls.kind == kind and cls.description
    assert {k for k, c in WHEEL_TYPES.items() if c.constrains_sliding} == {"fixed", "steered"}
    assert {k for k, c in WHEEL_TYPES.items() if c.steerable} == {"steered"}


@settings(max_examples=200, deadline=None)
@given(ANGLE, ANGLE, st.floats(0.05, 2.0), st.tuples(*(st.floats(-2, 2),) * 3))
def test_standard_rows_are_rolling_and_no_slip(alpha, beta, l, twist):
    """Rolling: the row gives the speed of the wheel centre along the wheel's rolling direction
    (α + β − π/2 in the robot frame, Siegwart's convention), which is the rim speed r φ̇;
    sliding: the speed across it, which must vanish."""
    along, across = contact_velocity(alpha, beta, l, twist)
    row, r_eff = rolling_row(np, "fixed", alpha, beta, l, 0.1)
    assert r_eff == pytest.approx(0.1)
    assert float(np.dot(row, twist)) == pytest.approx(along, abs=1e-12)
    assert float(np.dot(sliding_row(np, alpha, beta, l), twist)) == pytest.approx(
        across, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(ANGLE, ANGLE, st.floats(0.05, 2.0), st.floats(-1.4, 1.4),
       st.tuples(*(st.floats(-2, 2),) * 3))
def test_swedish_row_is_the_speed_along_the_rollers(alpha, beta, l, gamma, twist):
    """A Swedish wheel constrains the speed along the direction turned by γ from the wheel
    plane; its effective radius is r cos γ."""
    along, across = contact_velocity(alpha, beta, l, twist)
    row, r_eff = rolling_row(np, "swedish", alpha, beta, l, 0.1, gamma)
    assert r_eff == pytest.approx(0.1 * math.cos(gamma))
    expected = along * math.cos(gamma) + across * math.sin(gamma)
    assert float(np.dot(row, twist)) == pytest.approx(expected, abs=1e-12)


def test_omni_wheel_is_the_swedish_wheel_at_gamma_zero():
    a, b, l = 0.7, -0.2, 0.3
    assert rolling_row(np, "swedish", a, b, l, 0.05, 0.0)[0] == \
        rolling_row(np, "fixed", a, b, l, 0.05)[0]
