"""Stiffness estimates: ``solver = "auto"`` for a run, and the difficulty of each robot of a
batch.

An explicit Runge–Kutta method is stable only while ``h |λ| ≲ C`` for every eigenvalue λ of
the Jacobian ``∂f/∂x`` (``C ≈ 3.3`` for Dormand–Prince on the negative real axis), so a
problem with a large spectral radius ρ needs at least ``ρ (t1 − t0) / C`` steps however loose
the tolerance — LuGre friction with σ0 = 1e5 N/m has ``ρ ≈ σ0 |v| / g(v) ≈ 10⁶ s⁻¹``. The
implicit ``kvaerno5`` (L-stable ESDIRK) has no such limit but costs several times more per
step (Newton iterations, a linear solve).

* :func:`choose_solver` — the one place where ``"auto"`` is resolved (``simulate``,
  ``simulate_batch``, scenarios and sweeps all call it): ``ρ`` by ``jax.jacfwd`` of the model's
  right-hand side at the states of :meth:`~wmrsim.models.base.Model.stiffness_probes` (the
  initial state; the skid-steer models add the settled states at the largest torques, where
  the bristle dynamics are stiffest), ``kvaerno5`` when the explicit stability bound exceeds
  ``max_explicit_steps`` (default 10 000), else ``dopri5``. A few ms of work; its reasoning
  is returned for ``meta.json``.
* :func:`power_iteration` — ρ of every robot of a block by power iteration with
  Jacobian-vector products, with which the stacked batch groups robots of similar stiffness
  (:func:`wmrsim.sim.stacked.difficulty`).

Example::

    >>> from wmrsim.models.skid_steer import SkidSteer, SkidSteerParams
    >>> from wmrsim.friction.lugre import LuGreParams
    >>> from wmrsim.sim import prepare
    >>> m = SkidSteer()
    >>> torques = {"tau_left": 10.0, "tau_right": 10.0}
    >>> x, u, p = prepare(m, {}, torques, SkidSteerParams(friction=LuGreParams(sigma0=1e5)))
    >>> choose_solver(m, x, u, (0.0, 5.0), p)[0]
    'kvaerno5'
    >>> x, u, p = prepare(m, {}, torques)
    >>> choose_solver(m, x, u, (0.0, 5.0), p)[0]
    'dopri5'
"""

from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from .._float64 import with_float64
from ..inputs.signals import evaluate
from ._block import block_rhs
from ._lowering import SCALAR_MIN_SIZE, lowered

__all__ = ["choose_solver", "spectral_radius", "power_iteration", "power_iteration_fn",
           "DOPRI5_STABILITY",
           "MAX_EXPLICIT_STEPS"]

#: Dormand–Prince 5(4): the stability region reaches ≈ −3.3 on the real axis.
DOPRI5_STABILITY = 3.3
#: Above this many stability-limited explicit steps, ``auto`` picks the implicit solver.
MAX_EXPLICIT_STEPS = 10_000
_POWER_ITERATIONS = 12


def _jacobian_of(model, t, x, u, params):
    return jax.jacfwd(lambda y: lowered(model.rhs, SCALAR_MIN_SIZE)(t, y, u, params))(x)


#: ``∂f/∂x`` at one point, compiled once per model structure (JAX's ``jit`` cache).
_JACOBIAN = jax.jit(_jacobian_of, static_argnums=0)


@with_float64
def spectral_radius(model, t, x, u, params) -> float:
    """``max |λ(∂f/∂x)|`` [1/s] at one ``(t, x, u)``: ``x`` (n_x,), ``u`` (n_u,); inf when the
    Jacobian is not finite."""
    J = _JACOBIAN(model, jnp.asarray(t, dtype=float), jnp.asarray(x, dtype=float),
                  jnp.asarray(u, dtype=float), params)
    J = np.asarray(J, dtype=float)
    if not np.all(np.isfinite(J)):
        return float("inf")
    return float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0


@with_float64
def choose_solver(model, x0, inputs, t_span, params, *,
                  max_explicit_steps: int = MAX_EXPLICIT_STEPS) -> tuple[str, dict]:
    """``("dopri5" | "kvaerno5", reasons)`` for one run of a prepared problem: ``x0`` (n_x,),
    ``inputs`` the model's signals in its input order, ``params`` its parameter pytree (as
    :func:`wmrsim.sim.prepare` returns them), ``t_span`` ``(t0, t1)`` [s].

    ``reasons``: ``spectral_radius_per_s`` (largest over the probes),
    ``explicit_steps_estimate`` (``ρ (t1 − t0) / 3.3``), ``threshold_steps``, the number of
    probe states and the rule.
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    probes = list(model.stiffness_probes(np.asarray(x0, dtype=float), inputs, (t0, t1),
                                         params))
    rho = 0.0
    for t, xp in probes:
        u = np.asarray(evaluate(inputs, jnp.asarray(t)))
        rho = max(rho, spectral_radius(model, t, xp, u, params))
    steps = rho * (t1 - t0) / DOPRI5_STABILITY
    solver = "kvaerno5" if steps > max_explicit_steps else "dopri5"
    return solver, {"chosen": solver, "spectral_radius_per_s": rho,
                    "explicit_steps_estimate": steps, "threshold_steps": max_explicit_steps,
                    "probes": len(probes),
                    "rule": "kvaerno5 when rho*(t1 - t0)/3.3 > threshold, else dopri5"}


@lru_cache(maxsize=32)
def power_iteration(model, axes):
    """Jitted :func:`power_iteration_fn` (one device; the compiler options of the stacked
    programs, :data:`wmrsim.sim.solvers.COMPILER_OPTIONS`)."""
    from .solvers import COMPILER_OPTIONS

    return jax.jit(power_iteration_fn(model, axes), compiler_options=COMPILER_OPTIONS)


def power_iteration_fn(model, axes):
    """``(xs (2, B, n_x), ts (2,), inputs, params) -> (B,)``: for each robot of a block
    the spectral radius [1/s] of ``∂f/∂x`` (of ``model.batch_rhs``) by 12 power iterations with
    Jacobian-vector products, the larger of its two states. ``axes``: the block's
    :class:`wmrsim.sim.stacked.Axes`. Not jitted (:func:`power_iteration` jits it; the
    stacked batch's pilot compiles it once over all devices).

    The iterations run on the block as one system, as the stacked solver integrates it: the
    state ``(n_x, B)``, the right-hand side of all robots in one evaluation. The robots do not
    interact, so its Jacobian is block-diagonal and one product ``J V`` is every robot's
    ``J_r v_r`` (column ``r``); each column is normalised by its own norm. Both states run
    in one rolled loop (``2 × 12`` iterations): one copy of the product in the program."""
    inputs_at, rhs_b = block_rhs(model, axes.inputs, axes.params)

    def run(xs, ts, u, q):
        xs = jnp.swapaxes(xs, 1, 2)                          # (2, n_x, B)
        n_x = xs.shape[1]
        v0 = jnp.linspace(1.0, 2.0, n_x, dtype=xs.dtype)     # fixed start: deterministic
        v0 = jnp.broadcast_to((v0 / jnp.linalg.norm(v0))[:, None], xs.shape[1:])

        def it(i, c):
            v, lam = c
            k = i // _POWER_ITERATIONS
            v = jnp.where(i % _POWER_ITERATIONS == 0, v0, v)    # each state starts afresh
            x, t = xs[k], ts[k]
            jv = jax.jvp(lambda y: rhs_b(t, y, inputs_at(u, t), q), (x,), (v,))[1]
            nrm = jnp.linalg.norm(jv, axis=0)                # (B,)
            return jv / jnp.where(nrm > 0, nrm, 1.0), lam.at[k].set(nrm)

        lam = jnp.zeros((2, xs.shape[2]), xs.dtype)
        lam = jax.lax.fori_loop(0, 2 * _POWER_ITERATIONS, it, (v0, lam))[1]
        return jnp.maximum(lam[0], lam[1])

    return run
