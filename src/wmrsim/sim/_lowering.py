"""How the engine evaluates a model's functions: ``sin`` and ``cos`` as fused polynomials.

Models are written in plain ``jax.numpy``. Before the engine calls a model function
(``rhs``, ``batch_rhs``, ``derived``, ``events``) inside a compiled solve, :func:`lowered`
traces it to a jaxpr and evaluates that jaxpr again with its ``sin`` and ``cos`` (in a batch
every one; in a single robot's solve those of arrays, :data:`SCALAR_MIN_SIZE`) replaced by
:func:`~wmrsim.sim._sincos.sincos` — plain multiply-adds that XLA fuses and vectorises —
and every other primitive bound unchanged (the calls of nested ``jit`` functions, e.g.
``jnp.where``, are entered so that their ``sin``/``cos`` are replaced too; the bodies of
``scan``, ``while``, ``cond`` and custom-derivative rules are left as they are).

Why: XLA's float64 ``sin`` and ``cos`` on the CPU cost ≈ 10 ns per element each, and XLA copies
them into every fusion that uses them; in the stacked skid-steer batch they were half of the
step. The polynomials cost ≈ 1.3 ns for both, and are within 1 ulp of NumPy (tests). The
replacement is the same arithmetic a model would get by calling ``sincos`` itself, so a model
author never needs to know about it: it is a detail of the engine, like the choice of
integrator. It reads jaxprs through :mod:`jax.extend.core`; should a JAX version change that
interface, the functions run as written (a one-time warning says so).

Where: the figures above are XLA's CPU backend, so the lowering applies where the computation
runs on the CPU (``jax.default_backend() == "cpu"``) and functions run as written elsewhere
(no measurement says it helps a GPU's ``sin``). The environment variable ``WMRSIM_SINCOS``
(:data:`SINCOS_ENV`) overrides that: ``off`` never lowers, ``on`` always does, ``auto`` (or
unset) is the CPU rule (it is part of the key of the saved programs, :mod:`wmrsim.sim.cache`).
"""

from __future__ import annotations

import functools
import math
import warnings

import jax
from jax import lax
from jax.extend import core as jcore

from ._sincos import sincos

__all__ = ["lowered", "lowering_enabled", "SCALAR_MIN_SIZE", "SINCOS_ENV"]

#: Environment variable that turns the lowering on, off or to the CPU rule (module docstring).
SINCOS_ENV = "WMRSIM_SINCOS"

#: In a single robot's solve only ``sin``/``cos`` of arrays of at least this many elements are
#: lowered (e.g. the joint angles of a chain of trailers). A scalar's polynomial has ≈ 40
#: operations where XLA's ``sin`` has one: it adds to the tracing and compile time of every
#: program (1.4 s more to compile a 5-wheel robot's solve, whose rows take 22 scalar
#: ``sin``/``cos``) and gains nothing measurable at run time. Batches (stacked blocks and
#: vmapped solves) lower everything: there every ``sin`` runs over thousands of robots.
SCALAR_MIN_SIZE = 8

_CALLS = ("jit", "pjit", "closed_call", "core_call")


def lowering_enabled() -> bool:
    """Whether :func:`lowered` replaces ``sin``/``cos`` now: :data:`SINCOS_ENV` ``on``/``off``,
    else (``auto``, unset) when JAX's default backend is the CPU, where it was measured.
    :class:`~wmrsim.errors.InputError` for another value."""
    import os

    v = os.environ.get(SINCOS_ENV, "auto").strip().lower() or "auto"
    if v not in ("auto", "on", "off"):
        from ..errors import InputError

        raise InputError(f"{SINCOS_ENV} = {v!r}; expected auto, on or off", SINCOS_ENV)
    return v == "on" or (v == "auto" and jax.default_backend() == "cpu")


def lowered(fn, min_size: int = 1):
    """``fn`` (a function of arrays and pytrees of arrays, returning the same) with its
    ``sin``/``cos`` of operands of at least ``min_size`` elements evaluated by
    :func:`~wmrsim.sim._sincos.sincos` (module docstring; :data:`SCALAR_MIN_SIZE`).
    Same values up to the last bit of each ``sin``/``cos``; works under ``jit``, ``vmap`` and
    automatic differentiation like ``fn`` itself; ``fn`` itself where
    :func:`lowering_enabled` says no (decided at each call, i.e. when a solve is traced).
    ``fn`` is traced once per argument
    structure and abstract values (diffrax calls a right-hand side several times while it
    traces a solve); every call then evaluates that jaxpr on its own arguments."""

    traced: dict = {}       # (argument structure, avals) → (closed jaxpr, output structure)

    @functools.wraps(fn)
    def wrapper(*args):
        if not lowering_enabled():
            return fn(*args)
        leaves, tree = jax.tree_util.tree_flatten(args)
        key = (tree, tuple(jax.typeof(x) for x in leaves))
        hit = traced.get(key)
        if hit is None:
            def flat(*lv):
                return fn(*jax.tree_util.tree_unflatten(tree, lv))

            hit = jax.make_jaxpr(flat, return_shape=True)(*leaves)
            # a jaxpr that captured a value of an enclosing trace must not outlive the call
            if not any(isinstance(c, jax.core.Tracer) for c in hit[0].consts):
                traced[key] = hit
        closed, shape = hit
        try:
            out = _evaluate(closed.jaxpr, closed.consts, leaves, min_size)
        except (AttributeError, TypeError, ValueError, NotImplementedError) as e:
            # jax.extend carries no compatibility promise: should a future JAX change the
            # jaxpr interface, evaluate the function as written (same values, XLA's sin/cos;
            # an error of the function itself is raised again by this plain call)
            _warn_once(e)
            return fn(*args)
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(shape), out)

    return wrapper


_WARNED: list[bool] = []


def _warn_once(error: Exception) -> None:
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn(f"wmrsim: the sin/cos lowering is not available with this JAX version "
                      f"({type(error).__name__}: {error}); model functions run as written",
                      RuntimeWarning, stacklevel=3)


def _evaluate(jaxpr, consts, args, min_size: int = 1) -> list:
    env: dict = {}

    def read(v):
        return v.val if isinstance(v, jcore.Literal) else env[v]

    pairs: dict = {}               # operand variable → (sin, cos): one polynomial for both

    def sin_cos(var, x):
        if isinstance(var, jcore.Literal):
            return sincos(x)
        if var not in pairs:
            pairs[var] = sincos(x)
        return pairs[var]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = c
    for v, a in zip(jaxpr.invars, args):
        env[v] = a
    for eqn in jaxpr.eqns:
        ins = [read(v) for v in eqn.invars]
        prim = eqn.primitive
        # (only sin and cos have the one operand this reads; an equation may have none)
        plain = prim in (lax.sin_p, lax.cos_p) and eqn.params.get("accuracy") is None and \
            math.prod(getattr(eqn.invars[0].aval, "shape", ())) >= min_size
        if prim is lax.sin_p and plain:
            outs = [sin_cos(eqn.invars[0], ins[0])[0]]
        elif prim is lax.cos_p and plain:
            outs = [sin_cos(eqn.invars[0], ins[0])[1]]
        elif prim.name in _CALLS and isinstance(eqn.params.get("jaxpr"), jcore.ClosedJaxpr):
            sub = eqn.params["jaxpr"]
            outs = _evaluate(sub.jaxpr, sub.consts, ins, min_size)
        else:
            # as jax's own ``eval_jaxpr`` binds an equation (older jax versions return
            # ``(subfuns, params)`` from ``get_bind_params``, newer ones the params only)
            bind = prim.get_bind_params(eqn.params)
            subfuns, params = bind if isinstance(bind, tuple) else ((), bind)
            ctx = getattr(eqn, "ctx", None)
            if ctx is not None:
                with ctx.manager:
                    outs = prim.bind(*subfuns, *ins, **params)
            else:
                outs = prim.bind(*subfuns, *ins, **params)
            if not prim.multiple_results:
                outs = [outs]
        for v, o in zip(eqn.outvars, outs):
            env[v] = o
    return [read(v) for v in jaxpr.outvars]
