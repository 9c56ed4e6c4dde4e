"""Gain tuning of closed loops (:mod:`wmrsim.control`) by gradient descent on a tracking cost
over a batch of robots (optax). It runs the engine, so it sits beside the scenario layer.

The cost of gains ``k`` over robots ``j = 1…n`` with initial states ``x0_j`` (e.g. noisy),
on the output grid ``t_1…t_m``::

    J(k) = (1/n) Σ_j (1/m) Σ_i [ e_cross,ij² + w_θ e_heading,ij² + w_u |u_ij|² ]

is differentiated through the closed loop's solve on wmrsim's Dormand–Prince loop
(:func:`wmrsim.sim.integrate.solve_dopri5` with ``grad=True``: reverse mode computed from
forward sensitivities, one per tuned gain, ``jax.vmap`` over the robots), and the named
gains are moved by Adam on their logarithms (so they stay positive). Sampled controllers
(``rate``) are differentiated through their holds. Needs the ``tune`` extra (``pip install
'wmrsim[tune]'``).

Example (docs/control.md)::

    from wmrsim.tune import tune_gains
    params, history = tune_gains(loop, params, x0s, t_span=(0.0, 8.0), gains=("kx", "ky"),
                                 steps=30, learning_rate=0.1)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._float64 import with_float64
from ..errors import InputError

__all__ = ["tracking_cost", "tune_gains"]


def tracking_cost(loop, params, x0s, t_span, *, n_out: int = 41, w_heading: float = 1.0,
                  w_effort: float = 0.0, rtol: float = 1e-7, atol: float = 1e-9):
    """``J`` of the module docstring for ``params`` (a pure JAX function, differentiable in
    reverse mode: ``jax.grad``); ``x0s`` (n, n_x) initial states of the closed loop, or
    (n, n_plant) the plant's only (the controller's own states, holds and counters then
    start at 0); the closed loop's own inputs are 0."""
    import jax
    import jax.numpy as jnp

    from ..inputs.signals import Table
    from ..sim.integrate import solve_dopri5

    ts = jnp.linspace(t_span[0], t_span[1], n_out)
    zero = tuple(Table(jnp.zeros(1), jnp.zeros(1)) for _ in loop.input_names)
    names = loop.derived_names
    ic, ih = names.index("e_cross"), names.index("e_heading")
    ia = [names.index(f"{n}_applied") for n in loop.plant.input_names]

    def one(x0):
        d = solve_dopri5(loop, x0, zero, t_span, params, ts=ts, rtol=rtol, atol=atol,
                         batched=True, grad=True)["derived"]
        u = d[:, jnp.asarray(ia)]
        return jnp.mean(d[:, ic] ** 2 + w_heading * d[:, ih] ** 2
                        + w_effort * jnp.sum(u * u, axis=1))

    x0s = jnp.asarray(x0s)
    n_x = len(loop.state_names)
    if x0s.ndim == 2 and x0s.shape[1] == len(loop.plant.state_names) < n_x:
        x0s = jnp.pad(x0s, ((0, 0), (0, n_x - x0s.shape[1])))
    return jnp.mean(jax.vmap(one)(x0s))


@with_float64
def tune_gains(loop, params, x0s, t_span, *, gains: Sequence[str], steps: int = 20,
               learning_rate: float = 0.05, **cost_kw):
    """Adam on the logarithms of the named controller gains (module docstring). Returns
    ``(params, history)``: the tuned parameter pytree and the cost before each step and
    after the last, a list of floats."""
    try:
        import optax
    except ImportError:
        raise InputError("gain tuning needs optax: pip install 'wmrsim[tune]'",
                         "tune_gains") from None
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    fields = [f for f in vars(params.controller)]
    for g in gains:
        if g not in fields:
            raise InputError(f"unknown gain {g!r}; the controller's gains: "
                             f"{', '.join(fields)}", "tune_gains(gains=...)")

    def with_gains(logk):
        c = params.controller
        for i, g in enumerate(gains):
            c = eqx.tree_at(lambda m, g=g: getattr(m, g), c, jnp.exp(logk[i]))
        return eqx.tree_at(lambda p: p.controller, params, c)

    def cost(logk):
        return tracking_cost(loop, with_gains(logk), x0s, t_span, **cost_kw)

    vg = jax.jit(jax.value_and_grad(cost))
    logk = jnp.log(jnp.asarray([float(getattr(params.controller, g)) for g in gains]))
    opt = optax.adam(learning_rate)
    state = opt.init(logk)
    history = []
    for _ in range(int(steps)):
        J, g = vg(logk)
        history.append(float(J))
        upd, state = opt.update(g, state)
        logk = optax.apply_updates(logk, upd)
    history.append(float(vg(logk)[0]))
    out = with_gains(logk)
    return jax.tree_util.tree_map(lambda a: np.asarray(a) if hasattr(a, "shape") else a,
                                  out), history
