"""Reverse-mode derivatives by forward sensitivities: :func:`forward_vjp`.

wmrsim's Dormand–Prince loop (:mod:`wmrsim.sim._loop`) is a ``lax.while_loop``, which JAX
differentiates in forward mode only. :func:`forward_vjp` gives such a function a custom VJP
(``jax.custom_vjp``) computed from forward-mode sensitivities: the forward pass pushes one
tangent per scalar of the differentiated arguments through the solve — all of them in one
vectorised pass (``jax.vmap`` of ``jax.jvp``), next to the primal run — and the backward pass
contracts the cotangent with them, ``x̄ = Σ_o ȳ_oᵀ ∂y_o/∂x``. So ``jax.grad`` and
``jax.vjp`` work, at the cost of one sensitivity per parameter scalar (cheap for a few
parameters; ``jax.grad`` through diffrax's reverse-mode loop, :func:`wmrsim.sim.solve`, is
the choice for many). Such a function is not differentiable in forward mode any more
(``jax.jvp`` of a ``custom_vjp`` function raises), and it differentiates only with respect
to its explicit arguments: differentiating a closed-over value (the time span, the sample
times) raises JAX's ``UnexpectedTracerError`` rather than giving a zero.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero
from jax.flatten_util import ravel_pytree

__all__ = ["forward_vjp"]


def _is_inexact(v) -> bool:
    return isinstance(v, jax.Array | float) and jnp.issubdtype(jnp.result_type(v), jnp.inexact)


def forward_vjp(core, args):
    """``core(*args)`` with a custom VJP by forward sensitivities (module docstring).

    ``core(*args) -> (y, aux)``: ``y`` a pytree of floating arrays (what is differentiated),
    ``aux`` one of anything else (integer counts, flags: no derivative). The floating leaves
    of ``args`` (float arrays and Python floats) can be differentiated; those a derivative
    is actually taken with respect to (JAX tells the rule: ``symbolic_zeros``) get tangents,
    ``N`` scalars in all; the other leaves pass through unchanged. Returns ``(y, aux)``. Cost
    of ``jax.grad``: the primal solve plus ``N`` tangents in one vectorised pass; memory
    ``N × size(y)``.
    """
    leaves, tdef = jax.tree_util.tree_flatten(args)
    mask = [_is_inexact(v) for v in leaves]
    diff = [v for v, m in zip(leaves, mask) if m]

    def rebuild(d):
        it = iter(d)
        return jax.tree_util.tree_unflatten(tdef, [next(it) if m else v
                                                  for v, m in zip(leaves, mask)])

    if not diff:
        return core(*args)

    def run(d):
        return core(*rebuild(d))

    @jax.custom_vjp
    def f(d):
        return run(d)

    def fwd(d):
        # only the leaves being differentiated get tangents (JAX says which: symbolic_zeros)
        vals = [x.value for x in d]
        moving = [i for i, x in enumerate(d) if x.perturbed]
        flat, unravel = ravel_pytree([vals[i] for i in moving])

        def run_moving(dm):
            full = list(vals)
            for i, v in zip(moving, dm):
                full[i] = v
            return run(full)

        def push(v):
            y, dy, aux = jax.jvp(run_moving, ([vals[i] for i in moving],), (unravel(v),),
                                 has_aux=True)
            return (y, aux), dy

        (y, aux), sens = jax.vmap(push, out_axes=(None, 0))(jnp.eye(flat.size,
                                                                     dtype=flat.dtype))
        # the moving leaves' shapes, for the backward pass (tiny arrays; None: not moving)
        like = [jnp.zeros_like(v) if x.perturbed else None for v, x in zip(vals, d)]
        return (y, aux), (sens, like)

    def bwd(res, ct):
        sens, like = res
        ct_y, _ = ct
        flat, unravel = ravel_pytree([v for v in like if v is not None])
        cts = jax.tree_util.tree_leaves(ct_y, is_leaf=lambda c: isinstance(c, SymbolicZero))
        g = sum((jnp.tensordot(s, c, axes=c.ndim) for s, c in
                 zip(jax.tree_util.tree_leaves(sens), cts) if not isinstance(c, SymbolicZero)),
                jnp.zeros_like(flat))
        parts = iter(unravel(g))
        return ([None if v is None else next(parts) for v in like],)

    f.defvjp(fwd, bwd, symbolic_zeros=True)
    return f(diff)
