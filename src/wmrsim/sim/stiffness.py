"""``solver = "auto"``: pick the explicit or the implicit solver from a stiffness estimate.

An explicit Runge–Kutta method is stable only while ``h |λ| ≲ C`` for every eigenvalue λ of
the Jacobian ``∂f/∂x`` (``C ≈ 3.3`` for Dormand–Prince on the negative real axis), so a
problem with a large spectral radius ρ needs at least ``ρ (t1 − t0) / C`` steps however loose
the tolerance — LuGre friction with σ0 = 1e5 N/m has ``ρ ≈ σ0 |v| / g(v) ≈ 10⁶ s⁻¹``. The
implicit ``kvaerno5`` (L-stable ESDIRK) has no such limit but costs several times more per
step (Newton iterations, a linear solve).

:func:`choose_solver` evaluates ``ρ`` with ``jax.jacfwd`` of the model's right-hand side at a
few representative states — the initial state, plus the states a model returns from an
optional ``stiffness_probes(x0, signals, t_span, params) -> [(t, x), ...]`` hook (the
skid-steer models return the settled states at the largest torques, where the bristle
dynamics are stiffest; at rest they are not stiff at all) — and picks ``kvaerno5`` when the
explicit stability bound exceeds ``max_explicit_steps`` (default 10 000), ``dopri5``
otherwise. It is an estimate, a few ms of work, and its reasoning is returned for
``meta.json``.

Example::

    >>> from wmrsim.models.skid_steer import SkidSteer, SkidSteerParams
    >>> from wmrsim.friction.lugre import LuGreParams
    >>> m = SkidSteer()
    >>> stiff = SkidSteerParams(friction=LuGreParams(sigma0=1e5))
    >>> choose_solver(m, {}, {"tau_left": 10.0, "tau_right": 10.0}, (0.0, 5.0), stiff)[0]
    'kvaerno5'
    >>> choose_solver(m, {}, {"tau_left": 10.0, "tau_right": 10.0}, (0.0, 5.0))[0]
    'dopri5'
"""

from __future__ import annotations

from functools import cache

import numpy as np

__all__ = ["choose_solver", "spectral_radius", "DOPRI5_STABILITY", "MAX_EXPLICIT_STEPS"]

#: Dormand–Prince 5(4): the stability region reaches ≈ −3.3 on the real axis.
DOPRI5_STABILITY = 3.3
#: Above this many stability-limited explicit steps, ``auto`` picks the implicit solver.
MAX_EXPLICIT_STEPS = 10_000


@cache
def _jacobian(model):
    """``(t, x, u, params) -> ∂f/∂x``, jit-compiled once per model structure."""
    from . import _jax

    jax = _jax.setup()
    return jax.jit(jax.jacfwd(lambda t, x, u, p: model.rhs(t, x, u, p), argnums=1))


def spectral_radius(model, t, x, u, params) -> float:
    """``max |λ(∂f/∂x)|`` [1/s] at one ``(t, x, u)``: ``x`` (n_x,), ``u`` (n_u,)."""
    import jax.numpy as jnp

    J = _jacobian(model)(jnp.asarray(t, dtype=float), jnp.asarray(x, dtype=float),
                         jnp.asarray(u, dtype=float), params)
    J = np.asarray(J, dtype=float)
    if not np.all(np.isfinite(J)):
        return float("inf")
    return float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0


def choose_solver(model, x0, inputs, t_span, params=None, *,
                  max_explicit_steps: int = MAX_EXPLICIT_STEPS) -> tuple[str, dict]:
    """``("dopri5" | "kvaerno5", reasons)`` for one run (arguments as :func:`wmrsim.simulate`).

    ``reasons``: ``spectral_radius`` [1/s] (largest over the probes), ``explicit_steps``
    (``ρ (t1 − t0) / 3.3``), ``threshold`` and the number of probe states.
    """
    import jax.numpy as jnp

    from ..inputs.signals import evaluate
    from .integrate import prepare

    x, sig, p = prepare(model, x0, inputs, params)
    t0, t1 = float(t_span[0]), float(t_span[1])
    probes = [(t0, x)]
    hook = getattr(model, "stiffness_probes", None)
    if callable(hook):
        probes = list(hook(x, sig, (t0, t1), p))
    rho = 0.0
    for t, xp in probes:
        u = np.asarray(evaluate(sig, jnp.asarray(t)))
        rho = max(rho, spectral_radius(model, t, xp, u, p))
    steps = rho * (t1 - t0) / DOPRI5_STABILITY
    solver = "kvaerno5" if steps > max_explicit_steps else "dopri5"
    return solver, {"chosen": solver, "spectral_radius_per_s": rho,
                    "explicit_steps_estimate": steps, "threshold_steps": max_explicit_steps,
                    "probes": len(probes),
                    "rule": "kvaerno5 when rho*(t1 - t0)/3.3 > threshold, else dopri5"}
