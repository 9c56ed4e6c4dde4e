"""Gain tuning by gradient: the tracking cost falls over a batch of noisy robots."""

from __future__ import annotations

import equinox as eqx
import numpy as np
import pytest

from wmrsim.control import Circle, ClosedLoop, ConstantSpeed, Reference
from wmrsim.control.controllers.kanayama import Kanayama, KanayamaGains
from wmrsim.errors import InputError
from wmrsim.models import Unicycle


def setup():
    loop = ClosedLoop(Unicycle(), Kanayama())
    p = eqx.tree_at(lambda q: q.reference, loop.default_params(),
                    Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.5)))
    p = eqx.tree_at(lambda q: q.controller, p, KanayamaGains(0.3, 1.0, 0.5))
    rng = np.random.default_rng(0)
    x0s = np.column_stack([rng.normal(0, 0.2, 4), -2 + rng.normal(0, 0.2, 4),
                           rng.normal(0, 0.3, 4)])
    return loop, p, x0s


@pytest.mark.slow
def test_tuning_lowers_the_tracking_cost():
    pytest.importorskip("optax")
    from wmrsim.tune import tune_gains

    loop, p, x0s = setup()
    tuned, hist = tune_gains(loop, p, x0s, (0.0, 6.0), gains=("kx", "ky", "ktheta"), steps=4,
                             learning_rate=0.2, n_out=21)
    assert all(b < a for a, b in zip(hist, hist[1:]))
    assert hist[-1] < 0.9 * hist[0]
    # the reported cost is that of the tuned gains, recomputed from ordinary simulations
    from wmrsim import simulate

    costs = []
    for x0 in x0s:
        tr = simulate(loop, x0, {"v": 0.0, "omega": 0.0}, (0.0, 6.0), tuned,
                      ts=np.linspace(0.0, 6.0, 21), rtol=1e-7, atol=1e-9)
        costs.append(np.mean(tr["e_cross"] ** 2 + tr["e_heading"] ** 2))
    assert np.mean(costs) == pytest.approx(hist[-1], rel=1e-4)


def test_tuning_refuses_unknown_gains():
    pytest.importorskip("optax")
    from wmrsim.tune import tune_gains

    loop, p, x0s = setup()
    with pytest.raises(InputError, match="unknown gain"):
        tune_gains(loop, p, x0s, (0.0, 1.0), gains=("kz",), steps=1)


def test_the_gradient_of_a_sampled_loop_matches_finite_differences():
    """A controller sampled at 10 Hz (zero-order hold): the tracking cost's gradient with
    respect to a gain goes through the holds (forward sensitivities of wmrsim's loop)."""
    import jax
    import jax.numpy as jnp

    from wmrsim.tune import tracking_cost

    _, p0, x0s = setup()
    sampled = ClosedLoop(Unicycle(), Kanayama(), 0.1)
    p = eqx.tree_at(lambda q: (q.reference, q.controller), sampled.default_params(),
                    (p0.reference, p0.controller))
    with jax.enable_x64(True):
        def cost(kx):
            q = eqx.tree_at(lambda q: q.controller.kx, p, kx)
            return tracking_cost(sampled, q, x0s[:2], (0.0, 3.0), n_out=11, rtol=1e-10,
                                 atol=1e-12)

        g = float(jax.jit(jax.grad(cost))(jnp.asarray(0.3)))
        f = jax.jit(cost)
        h = 1e-4
        fd = (float(f(0.3 + h)) - float(f(0.3 - h))) / (2 * h)
    assert abs(g) > 1e-5
    assert g == pytest.approx(fd, rel=1e-4)
