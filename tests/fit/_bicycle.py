"""A small, fast fitting problem for the tests: the bicycle model (wheelbase d, half rear track
b, wheel radius r) driven by logged speed and steering, its pose and wheel speeds measured."""

from __future__ import annotations

import numpy as np

TRUE = {"d": 1.2, "b": 0.3, "r": 0.15}
CHANNELS = ("x", "y", "theta", "phi_dot_L", "phi_dot_R", "phi_dot_F")
SIGMA = np.array([0.01, 0.01, 0.005, 0.05, 0.05, 0.05])


def inputs(n: int = 121, T: float = 12.0):
    """``(t, v, beta_s)``: speed and steering held between samples (zero-order hold)."""
    t = np.linspace(0.0, T, n)
    v = 1.0 + 0.3 * np.sin(2 * np.pi * 0.1 * t)
    beta = 0.3 * np.sin(2 * np.pi * 0.07 * t + 0.5) + 0.1 * np.sin(2 * np.pi * 0.23 * t)
    return t, v, beta


def clean_log(n: int = 121):
    """``(t, signals, Y)``: the noise-free measurements at the true values."""
    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.models.bicycle import Bicycle, BicycleParams

    t, v, beta = inputs(n)
    sig = (Table(t, v, "previous"), Table(t, beta, "previous"))
    m = Bicycle()
    tr = simulate(m, {}, {"v": sig[0], "beta_s": sig[1]}, (t[0], t[-1]),
                  BicycleParams(**TRUE), ts=t, rtol=1e-12, atol=1e-14)
    assert tr.status == "success"
    return t, sig, np.column_stack([tr[c] for c in CHANNELS])


def free(scale: float = 1.3):
    from wmrsim.scenario.fit_params import FreeParam

    return [FreeParam(k, (k,), None, v * scale) for k, v in TRUE.items()]
