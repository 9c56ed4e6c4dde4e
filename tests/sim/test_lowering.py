"""The fused polynomial sin/cos (wmrsim.sim._sincos) against NumPy, and its derivative."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim.sim import _jax
from wmrsim.sim._sincos import sincos


@pytest.mark.parametrize("limit", [1e-8, 0.78, 3.2, 100.0, 1e4, 1e6, 1e9])
def test_within_one_ulp_of_numpy(limit):
    jax = _jax.setup()
    rng = np.random.default_rng(int(np.log10(limit) + 20))
    th = rng.uniform(-limit, limit, 100_000)
    # quadrant boundaries and exact multiples of pi/2, where the reduction is most delicate
    edges = np.arange(-8, 9) * (np.pi / 4)
    th = np.concatenate([th, edges[np.abs(edges) <= limit], [0.0, -0.0]])
    s, c = (np.asarray(v) for v in jax.jit(sincos)(th))
    eps = np.spacing(1.0)
    assert np.max(np.abs(s - np.sin(th))) <= eps
    assert np.max(np.abs(c - np.cos(th))) <= eps
    # relative accuracy near zero (sin θ ≈ θ must not lose its digits)
    small = np.abs(th) < 1e-3
    if small.any():
        np.testing.assert_allclose(s[small], np.sin(th[small]), rtol=2 * eps, atol=0)


def test_derivatives_are_cos_and_minus_sin():
    jax = _jax.setup()
    th = np.linspace(-20, 20, 101)
    ds = jax.vmap(jax.grad(lambda t: sincos(t)[0]))(th)
    dc = jax.vmap(jax.grad(lambda t: sincos(t)[1]))(th)
    np.testing.assert_allclose(ds, np.cos(th), atol=4e-15)
    np.testing.assert_allclose(dc, -np.sin(th), atol=4e-15)
