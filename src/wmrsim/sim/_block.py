"""A block of robots as one system: the right-hand side of every robot of a ``(n_x, B)``
state in one evaluation, shared by the stacked solve (:mod:`wmrsim.sim.stacked`) and the
stiffness pilot (:mod:`wmrsim.sim.stiffness`)."""

from __future__ import annotations

import jax

from ..inputs.signals import evaluate
from ._lowering import lowered

__all__ = ["has_batch", "block_rhs"]


def has_batch(axes) -> bool:
    """Whether any leaf of the axes pytree ``axes`` (0 / None leaves) carries a robot axis."""
    return any(a == 0 for a in jax.tree_util.tree_leaves(axes))


def block_rhs(model, input_axes, param_axes):
    """``(inputs_at, rhs)`` of a block of robots as one system: ``inputs_at(u, t)`` the
    model's inputs at ``t`` (``(n_u,)`` when no input leaf has a robot axis, else
    ``(n_u, B)``), ``rhs(t, y, u_t, p) -> (n_x, B)`` the right-hand side of every robot of
    the state ``y`` ``(n_x, B)`` in one evaluation (``model.batch_rhs`` mapped over the
    robot axis; ``input_axes``/``param_axes``: 0 / None per leaf of the inputs/parameters)."""
    shared_u = not has_batch(input_axes)

    def inputs_at(u, t):
        if shared_u:
            return evaluate(u, t)
        return jax.vmap(lambda s: evaluate(s, t), in_axes=(input_axes,), out_axes=1)(u)

    rhs = jax.vmap(lowered(model.batch_rhs), in_axes=(None, 1, None if shared_u else 1,
                                                     param_axes), out_axes=1)
    return inputs_at, rhs
