"""Reverse mode through wmrsim's Dormand–Prince loop by forward sensitivities
(``solve_dopri5(grad=True)``, wmrsim.sim._sensitivity): ``jax.grad`` against diffrax's
reverse-mode loop, against forward mode through the same loop, and against finite
differences where diffrax cannot go (a sampled controller's holds)."""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wmrsim
from wmrsim.sim import integrate as sim

ROOT = Path(__file__).resolve().parents[2]


def _setup(rel):
    scn = wmrsim.load_scenario(ROOT / "scenarios" / rel)
    x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
    return scn, jnp.asarray(x), u, p


def test_grad_is_forward_mode_through_the_same_loop():
    """d x(T) / d (m, I, x0[3]) of the skid-steer robot driven by one side (Guide 1
    problem 4): the reverse-mode result is the forward-mode derivative of the same loop."""
    with jax.enable_x64(True):
        scn, x, u, p = _setup("guide1/p4_one_wheel.toml")
        t0, t1 = scn.t_span
        ts = jnp.asarray([0.5 * t1, t1])

        def final(theta, **kw):
            q = eqx.tree_at(lambda q: (q.m, q.I), p, (theta[0], theta[1]))
            out = sim.solve_dopri5(scn.model, x.at[3].add(theta[2]), u, (t0, t1), q, ts=ts,
                                   rtol=1e-8, atol=1e-10, max_steps=20_000, **kw)
            return out["x"][-1, 0] + 0.3 * out["x"][0, 1]

        theta = jnp.asarray([float(p.m), float(p.I), 0.05])
        g = jax.jit(jax.grad(lambda th: final(th, grad=True)))(theta)
        g_fwd = jax.jit(jax.jacfwd(final))(theta)
    assert np.all(np.abs(g) > 1e-4)
    np.testing.assert_allclose(g, g_fwd, rtol=1e-12, atol=0)


def test_grad_matches_diffrax_reverse_mode_on_a_smooth_chain():
    """d (x, y)(T) / d (L, Lh, θ0) of the 2-trailer circle (smooth, so the two loops'
    derivatives converge together): wmrsim's loop by forward sensitivities against diffrax's
    reverse mode, both at rtol 1e-10."""
    with jax.enable_x64(True):
        scn, x, u, p = _setup("guide1/p3_circle.toml")
        t0, t1 = scn.t_span
        ts = jnp.asarray([t1])

        def final(theta, solve, **kw):
            q = eqx.tree_at(lambda q: (q.L, q.Lh), p, (theta[:2], theta[2:4]))
            out = solve(scn.model, x.at[2].add(theta[4]), u, (t0, t1), q, ts=ts,
                        rtol=1e-10, atol=1e-12, max_steps=20_000, **kw)
            return out["x_end"][0] - 2.0 * out["x_end"][1]

        theta = jnp.concatenate([jnp.asarray(p.L), jnp.asarray(p.Lh), jnp.asarray([0.1])])
        g = jax.jit(jax.grad(lambda th: final(th, sim.solve_dopri5, grad=True)))(theta)
        g_dfx = jax.jit(jax.grad(lambda th: final(th, sim.solve, solver="dopri5")))(theta)
    assert np.all(np.abs(g) > 1e-3)
    np.testing.assert_allclose(g, g_dfx, rtol=1e-7, atol=1e-9)


def test_grad_through_a_sampled_controller_matches_finite_differences():
    """Pure pursuit sampled at 20 Hz with limits (diffrax's loop refuses the holds): the
    derivative of the final cross-track error with respect to the look-ahead distance."""
    with jax.enable_x64(True):
        scn, x, u, p = _setup("control/bicycle_pure_pursuit_sampled.toml")
        assert scn.model.has_reset
        t0, t1 = 0.0, 6.0
        ts = jnp.asarray([t1])
        i_y = scn.model.state_names.index("y")

        def final(la, grad):
            q = eqx.tree_at(lambda q: q.controller.lookahead, p, la)
            out = sim.solve_dopri5(scn.model, x, u, (t0, t1), q, ts=ts, rtol=1e-11,
                                   atol=1e-12, max_steps=50_000, grad=grad)
            return out["x"][-1, i_y]

        la = 1.2
        g = float(jax.jit(jax.grad(lambda a: final(a, True)))(la))
        f = jax.jit(lambda a: final(a, False))
        h = 1e-4
        fd = (float(f(la + h)) - float(f(la - h))) / (2 * h)
    assert abs(g) > 1e-4
    assert g == pytest.approx(fd, rel=1e-4, abs=1e-7)


def test_differentiating_the_end_time_is_refused_not_silently_zero():
    with jax.enable_x64(True):
        scn, x, u, p = _setup("guide1/p4_forward.toml")

        def final(t1):
            return sim.solve_dopri5(scn.model, x, u, (0.0, t1), p, ts=jnp.stack([t1]),
                                    grad=True)["x"][-1, 0]

        # JAX's own error for a closed-over value under differentiation: loud, not zero
        with pytest.raises(jax.errors.UnexpectedTracerError):
            jax.grad(final)(1.0)
