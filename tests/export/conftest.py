"""Trajectories for the exporters' tests, built from closed forms (no simulation): a bicycle
on a circle (wheels, steering, body twist from its columns) and a two-trailer chain."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim.sim.trajectory import Trajectory


def bicycle_on_circle(n: int = 121, t1: float = 3.0) -> Trajectory:
    """v = 0.8 m/s, β = 0.25 rad, wheelbase d = 1.2 m, half track b = 0.4 m, r = 0.2 m:
    ω = v tan β / d; x = R sin ωt, y = R(1 − cos ωt), θ = ωt; wheel rates as in
    models/bicycle.py (r φ̇_L = v − bω, r φ̇_R = v + bω, r φ̇_F = v / cos β)."""
    v, beta, d, b, r = 0.8, 0.25, 1.2, 0.4, 0.2
    w = v * np.tan(beta) / d
    t = np.linspace(0.0, t1, n)
    R = v / w
    x = np.column_stack([R * np.sin(w * t), R * (1 - np.cos(w * t)), w * t])
    u = np.column_stack([np.full(n, v), np.full(n, beta)])
    der = np.column_stack([np.full(n, w), np.full(n, (v - b * w) / r),
                           np.full(n, (v + b * w) / r), np.full(n, v / np.cos(beta) / r)])
    return Trajectory(t, x, u, der, ("x", "y", "theta"), ("m", "m", "rad"), ("v", "beta_s"),
                      ("m/s", "rad"), ("omega", "phi_dot_L", "phi_dot_R", "phi_dot_F"),
                      ("rad/s",) * 4, model="bicycle", params={"d": d, "b": b, "r": r},
                      stats={"solver": "closed form"}, message="closed form")


def two_trailers(n: int = 50) -> Trajectory:
    """A chain whose poses are arbitrary smooth curves (the exporters only copy them)."""
    t = np.linspace(0.0, 4.9, n)
    th0, th1, th2 = 0.3 * t, 0.3 * t - 0.2, 0.3 * t - 0.35
    x2, y2 = np.cos(t), np.sin(0.5 * t)
    x = np.column_stack([x2, y2, th2, th1, th0])
    x0, x1, y0, y1 = x2 + 2.0, x2 + 1.0, y2 + 0.1, y2 + 0.05
    der = np.column_stack([x0, x1, y0, y1, th0 - th1, th1 - th2])
    u = np.column_stack([np.full(n, 0.3), np.full(n, 1.0)])
    return Trajectory(t, x, u, der, ("x_2", "y_2", "theta_2", "theta_1", "theta_0"),
                      ("m", "m", "rad", "rad", "rad"), ("omega_0", "v_0"), ("rad/s", "m/s"),
                      ("x_0", "x_1", "y_0", "y_1", "beta_1", "beta_2"),
                      ("m",) * 4 + ("rad",) * 2, model="trailers",
                      params={"L": [1.0, 1.0], "Lh": [0.0, 0.0], "x_icr": 0.0, "N": 2})


@pytest.fixture
def bicycle() -> Trajectory:
    return bicycle_on_circle()


@pytest.fixture
def trailers() -> Trajectory:
    return two_trailers()


@pytest.fixture
def make_bicycle():
    """:func:`bicycle_on_circle` itself, for tests that need another length."""
    return bicycle_on_circle
