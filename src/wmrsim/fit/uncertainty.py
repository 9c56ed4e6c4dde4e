"""Uncertainty of a least-squares fit: standard errors, intervals, correlations, identifiability.

At the optimum ``θ̂`` with weighted residuals ``r`` (N measurement rows) and Jacobian
``J = ∂r/∂(θ, s)`` (free parameters θ, p of them, and the multiple-shooting states s, whose
continuity rows remove their own degrees of freedom)::

    s² = Σ r_meas² / (N − p)                       residual variance (1 when σ is right)
    J_θ⊥ = (I − Q Qᵀ) J_θ,  Q an orthonormal basis of the s columns (the s eliminated)
    Cov(θ̂) = s² (J_θ⊥ᵀ J_θ⊥)⁻¹                    (the θ block of s² (JᵀJ)⁻¹)
    SE_j = √Cov_jj,  CI_j = θ̂_j ± t_{0.975, N−p} SE_j,  corr_jk = Cov_jk / (SE_j SE_k)

The intervals are Wald intervals of the linearised model: right to first order in the noise
(``tests/fit/test_coverage.py`` measures their coverage). Scaling by ``s²`` makes them honest
when the stated noise levels are not.

**Identifiability** from the singular values ``σ_1 ≥ … ≥ σ_p`` of the scaled Jacobian
``J_θ⊥ D`` (``D = diag(|θ̂_j|)``, or the parameter's scale where θ̂_j = 0: each column is then
the sensitivity to a *relative* change). A direction ``v_i`` with ``σ_i < 10⁻⁸ σ_1`` (or
``σ_i = 0``) is one the data do not see at all: the parameters with ``|v_ij| ≥ 0.3`` in it are
**not determined** (structurally, e.g. ``x_icr`` from a log that never turns). A parameter whose
relative standard error ``SE_j / |θ̂_j|`` exceeds :data:`MAX_REL_SE` is **poorly determined**:
its 95 % interval is wider than the value itself. Either way the parameter is named in the
report and its value is not presented as an estimate; the caller holds it at its start value
and fits the rest (:func:`wmrsim.fit.run.fit`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from .._float64 import float64

__all__ = ["summarise", "t_quantile", "SV_RATIO", "MAX_REL_SE", "COMBINATION_WEIGHT"]

#: Singular-value ratio below which a direction is not seen by the data.
SV_RATIO = 1e-8
#: Relative standard error above which a parameter is reported as poorly determined.
MAX_REL_SE = 0.5
#: Weight of a parameter in a singular vector above which it is named in that direction.
COMBINATION_WEIGHT = 0.3


def t_quantile(q: float, dof: int) -> float:
    """Quantile of Student's t distribution with ``dof`` degrees of freedom: the root of
    ``F(t) = q``, ``F(t) = 1 − ½ I_x(ν/2, ½)`` with ``x = ν/(ν + t²)`` (the regularised
    incomplete beta of ``jax.scipy.special.betainc``), by bisection to rounding in float64;
    the normal quantile (``jax.scipy.special.ndtri``) for ν ≥ 10⁷. ``q`` in (0.5, 1)."""
    if dof <= 0:
        return math.inf
    with float64():
        import jax.numpy as jnp

        if dof >= 10**7:
            from jax.scipy.special import ndtri

            return float(ndtri(jnp.float64(q)))
        return float(_t_ppf()(jnp.float64(q), jnp.float64(dof)))


@functools.cache
def _t_ppf():
    """The compiled bisection of :func:`t_quantile`: ``ppf(q, ν)``."""
    import jax
    import jax.numpy as jnp
    from jax.scipy.special import betainc

    def ppf(q, nu):
        def below(t):  # F(t) < q
            return 1.0 - 0.5 * betainc(nu / 2, 0.5, nu / (nu + t * t)) < q

        hi = jax.lax.while_loop(lambda h: below(h) & (h < 1e12), lambda h: 2.0 * h,
                                jnp.asarray(1.0, q.dtype))

        def halve(_, lh):
            lo, hi = lh
            mid = 0.5 * (lo + hi)
            b = below(mid)
            return jnp.where(b, mid, lo), jnp.where(b, hi, mid)

        lo, hi = jax.lax.fori_loop(0, 200, halve, (jnp.zeros_like(hi), hi))
        return jnp.where(hi >= 1e12, jnp.inf, 0.5 * (lo + hi))

    return jax.jit(ppf)


def summarise(names: Sequence[str], theta: np.ndarray, jac: np.ndarray, residuals: np.ndarray,
              meas: np.ndarray, scales: Sequence[float], fixed: Sequence[bool] = (),
              level: float = 0.95) -> dict:
    """Standard errors, intervals, correlations and identifiability (module docstring).

    ``names`` (p,), ``theta`` (p,) the estimates, ``jac`` (R, p + q) with the p parameter
    columns first, ``residuals`` (R,), ``meas`` (R,) bool (measurement rows), ``scales`` (p,)
    the scale of each parameter where its value is 0, ``fixed`` (p,) parameters held (at a
    bound): excluded. Returns a plain dict: ``dof``, ``residual_variance``, ``se``, ``ci``
    ((p, 2)), ``corr`` ((p, p), NaN for excluded ones), ``singular_values`` (relative),
    ``undetermined`` (names, structural), ``poorly_determined`` (names), ``directions``
    (for each unseen direction, the parameters in it and their weights).
    """
    theta = np.asarray(theta, float)
    p = theta.size
    fixed = np.zeros(p, bool) if len(fixed) == 0 else np.asarray(fixed, bool)
    J = np.asarray(jac, float)
    Jt, Jn = J[:, :p], J[:, p:]
    if Jn.shape[1]:
        Q, R = np.linalg.qr(Jn)
        keep = np.abs(np.diag(R)) > 1e-12 * max(np.abs(np.diag(R)).max(), 1e-300)
        Q = Q[:, keep]
        Jt = Jt - Q @ (Q.T @ Jt)
    r = np.asarray(residuals, float)[np.asarray(meas, bool)]
    n = r.size
    free = ~fixed
    pf = int(free.sum())
    dof = n - pf
    s2 = float(np.sum(r**2) / dof) if dof > 0 else math.nan
    scale = np.where(theta != 0, np.abs(theta), np.asarray(scales, float))
    se = np.full(p, math.nan)
    cov = np.full((p, p), math.nan)
    out = {"dof": int(dof), "residual_variance": s2, "level": level}
    und, poor, dirs = [], [], []
    svr = []
    if pf:
        A = Jt[:, free] * scale[free]
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        svr = (sv / sv[0]).tolist() if sv[0] > 0 else [0.0] * sv.size
        fn = [nm for nm, f in zip(names, free) if f]
        for i, ratio in enumerate(svr):
            if ratio < SV_RATIO:
                w = Vt[i]
                who = [(fn[j], float(w[j])) for j in np.argsort(-np.abs(w))
                       if abs(w[j]) >= COMBINATION_WEIGHT]
                dirs.append({"relative_singular_value": ratio,
                             "parameters": {k: v for k, v in who}})
                und += [k for k, _ in who if k not in und]
        # covariance of the determined ones (the undetermined held where they are)
        det = np.array([f and nm not in und for nm, f in zip(names, free)])
        if det.any():
            B = Jt[:, det] * scale[det]
            Ub, svb, Vbt = np.linalg.svd(B, full_matrices=False)
            inv = (Vbt.T / svb**2) @ Vbt
            cd = s2 * inv * np.outer(scale[det], scale[det])
            ix = np.flatnonzero(det)
            cov[np.ix_(ix, ix)] = cd
            se[ix] = np.sqrt(np.diag(cd))
        for j, nm in enumerate(names):
            if det[j] and se[j] / scale[j] > MAX_REL_SE:
                poor.append(nm)
    tq = t_quantile(0.5 + level / 2, max(dof, 1))
    ci = np.column_stack([theta - tq * se, theta + tq * se])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    out.update(se=se, ci=ci, corr=corr, cov=cov, t_quantile=tq,
               singular_values=svr, undetermined=und, poorly_determined=poor,
               directions=dirs)
    return out
