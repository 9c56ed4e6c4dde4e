"""Uncertainty of a least-squares fit: standard errors, intervals, correlations, identifiability.

At the optimum ``θ̂`` with weighted residuals ``r`` (N measurement rows) and Jacobian
``J = ∂r/∂(θ, s)`` (free parameters θ, p of them, and q nuisance quantities s: the free
initial states of every log and the multiple-shooting segment states)::

    dof = N − p − n₀ = N + N_cont − (p + q)         n₀ free initial states; each continuity
                                                   row pins one of the q − n₀ segment states
    s² = Σ r_meas² / dof                           residual variance (1 when σ is right)
    J_θ⊥ = (I − Q Qᵀ) J_θ,  Q an orthonormal basis of range(J_s) (the s eliminated), from a
         QR factorisation with column pivoting of the unit-norm s columns, rank by tolerance
    Cov(θ̂) = s² (J_θ⊥ᵀ J_θ⊥)⁻¹                    (the θ block of s² (JᵀJ)⁻¹)
    SE_j = √Cov_jj,  CI_j = θ̂_j ± t_{0.975, dof} SE_j,  corr_jk = Cov_jk / (SE_j SE_k)

The intervals are Wald intervals of the linearised model: right to first order in the noise
(``tests/fit/test_estimator.py`` measures their coverage). Scaling by ``s²`` makes them honest
when the stated noise levels are not. Pairs with ``|corr| >`` :data:`HIGH_CORRELATION` are
listed (``high_correlations``): each is then known mostly through the other.

**Identifiability** from the singular values ``σ_1 ≥ … ≥ σ_p`` of the scaled Jacobian
``J_θ⊥ D`` (``D = diag(|θ̂_j|)``, or the parameter's scale where θ̂_j = 0: each column is then
the sensitivity to a *relative* change). A direction ``v_i`` with ``σ_i < 10⁻⁸ σ_1`` (or
``σ_i = 0``) is one the data do not see at all (``null_directions``): the parameters with
``|v_ij| ≥ 0.3`` in it are **not determined** on their own (structurally, e.g. ``x_icr`` from a
log that never turns, ``r`` and ``l`` from a heading-only log, which sees only ``r/l``).
:func:`choose_held` picks one parameter per such direction to hold (the user's choice, else
the largest weight, by pivoted QR), so that a refit determines the rest, and
:func:`combinations` names what the data do determine (``r / l``) with its standard error. A
parameter whose relative standard error ``SE_j / |θ̂_j|`` exceeds :data:`MAX_REL_SE` is
**poorly determined**: its 95 % interval is wider than the value itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["summarise", "choose_held", "combinations", "t_quantile", "SV_RATIO", "MAX_REL_SE",
           "COMBINATION_WEIGHT", "HIGH_CORRELATION", "HOLD_MIN_WEIGHT", "NUISANCE_RANK_TOL"]

#: Singular-value ratio below which a direction is not seen by the data.
SV_RATIO = 1e-8
#: Relative standard error above which a parameter is reported as poorly determined.
MAX_REL_SE = 0.5
#: Weight of a parameter in a singular vector above which it is named in that direction.
COMBINATION_WEIGHT = 0.3
#: |correlation| above which a pair of parameters is listed in ``high_correlations``.
HIGH_CORRELATION = 0.95
#: Least weight a preferred parameter must keep in the unseen directions to be held for one.
HOLD_MIN_WEIGHT = 0.1
#: Rank tolerance of the nuisance columns, in units of max(R, q)·ε·|R_00| (the usual rank rule).
NUISANCE_RANK_TOL = 1.0


def t_quantile(q: float, dof: int) -> float:
    """Quantile of Student's t distribution with ``dof`` degrees of freedom, ``F⁻¹(q)``
    (``scipy.special.stdtrit``: the inverse of ``F(t) = 1 − ½ I_x(ν/2, ½)``, ``x = ν/(ν +
    t²)``); ``inf`` for ``dof ≤ 0``. ``q`` in (0.5, 1)."""
    if dof <= 0:
        return math.inf
    from scipy.special import stdtrit

    return float(stdtrit(float(dof), float(q)))


def _nuisance_basis(Jn: np.ndarray) -> np.ndarray:
    """An orthonormal basis (R, rank) of the range of the nuisance columns ``Jn`` (R, q): the
    columns scaled to unit norm (the range does not change; a state in metres beside one in
    radians no longer decides the rank), a QR factorisation with column pivoting
    (``scipy.linalg.qr(pivoting=True)``), and the rank ``#{i : |R_ii| > tol |R_00|}`` with
    ``tol = max(R, q) · ε`` (:data:`NUISANCE_RANK_TOL` × that): columns that are zero or
    combinations of others to rounding (an unmeasured state without effect) add nothing."""
    from scipy.linalg import qr

    norms = np.linalg.norm(Jn, axis=0)
    nz = norms > 0
    if not nz.any():
        return np.zeros((Jn.shape[0], 0))
    A = Jn[:, nz] / norms[nz]
    Q, R, _ = qr(A, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    tol = NUISANCE_RANK_TOL * max(A.shape) * np.finfo(float).eps * d[0]
    return Q[:, :int(np.sum(d > tol))]


def summarise(names: Sequence[str], theta: np.ndarray, jac: np.ndarray, residuals: np.ndarray,
              meas: np.ndarray, scales: Sequence[float], fixed: Sequence[bool] = (),
              level: float = 0.95, *, n_nuisance_free: int = 0) -> dict:
    """Standard errors, intervals, correlations and identifiability (module docstring).

    ``names`` (p,), ``theta`` (p,) the estimates, ``jac`` (R, p + q) with the p parameter
    columns first, ``residuals`` (R,), ``meas`` (R,) bool (measurement rows), ``scales`` (p,)
    the scale of each parameter where its value is 0, ``fixed`` (p,) parameters held (at a
    bound): excluded; ``n_nuisance_free`` the fitted nuisance quantities that no continuity
    row pins (the free initial states of every log), so that ``dof = N_meas − p_free −
    n_nuisance_free`` (= ``N_meas + N_cont − (p + q)``, each of the ``N_cont`` continuity rows
    pinning one of the q − n_nuisance_free segment states).

    Returns a plain dict: ``dof``, ``residual_variance``, ``se``, ``ci`` ((p, 2)), ``corr``,
    ``cov`` ((p, p), NaN for excluded ones), ``singular_values`` (relative),
    ``undetermined`` (names in an unseen direction, weight ≥ :data:`COMBINATION_WEIGHT`),
    ``poorly_determined`` (names), ``directions`` (for each unseen direction, the parameters in
    it and their weights), ``null_directions`` ((p, d) array: the d unseen directions in
    relative coordinates ``δθ_j / scale_j``, unit columns, 0 in the rows of fixed parameters,
    each column's largest entry positive), ``high_correlations`` (``[(a, b, ρ)]`` for the
    determined pairs with ``|ρ| >`` :data:`HIGH_CORRELATION`).
    """
    theta = np.asarray(theta, float)
    p = theta.size
    fixed = np.zeros(p, bool) if len(fixed) == 0 else np.asarray(fixed, bool)
    J = np.asarray(jac, float)
    Jt, Jn = J[:, :p], J[:, p:]
    if Jn.shape[1]:
        Q = _nuisance_basis(Jn)
        Jt = Jt - Q @ (Q.T @ Jt)
    r = np.asarray(residuals, float)[np.asarray(meas, bool)]
    n = r.size
    free = ~fixed
    pf = int(free.sum())
    dof = n - pf - int(n_nuisance_free)
    s2 = float(np.sum(r**2) / dof) if dof > 0 else math.nan
    scale = np.where(theta != 0, np.abs(theta), np.asarray(scales, float))
    se = np.full(p, math.nan)
    cov = np.full((p, p), math.nan)
    out = {"dof": int(dof), "residual_variance": s2, "level": level}
    und, poor, dirs, null = [], [], [], []
    svr = []
    if pf:
        A = Jt[:, free] * scale[free]
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        svr = (sv / sv[0]).tolist() if sv[0] > 0 else [0.0] * sv.size
        fn = [nm for nm, f in zip(names, free) if f]
        for i, ratio in enumerate(svr):
            if ratio < SV_RATIO:
                w = Vt[i] * np.sign(Vt[i][np.argmax(np.abs(Vt[i]))])
                col = np.zeros(p)
                col[free] = w
                null.append(col)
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
    high = [(names[a], names[b], float(corr[a, b])) for a in range(p) for b in range(a + 1, p)
            if np.isfinite(corr[a, b]) and abs(corr[a, b]) > HIGH_CORRELATION]
    out.update(se=se, ci=ci, corr=corr, cov=cov, t_quantile=tq,
               singular_values=svr, undetermined=und, poorly_determined=poor,
               directions=dirs, null_directions=np.array(null).reshape(-1, p).T,
               high_correlations=high)
    return out


def _null(names: Sequence[str], null_directions) -> np.ndarray:
    V = np.asarray(null_directions, float)
    if V.size == 0:
        return np.zeros((len(names), 0))
    if V.ndim != 2 or V.shape[0] != len(names):
        raise ValueError(f"null_directions: expected ({len(names)}, d), got {V.shape}")
    return V


def choose_held(names: Sequence[str], null_directions, preferred: Sequence[str] = ()) -> list:
    """The parameters to hold, one per direction the data cannot see, so that the others are
    determined.

    ``names`` (p,); ``null_directions`` (p, d) (:func:`summarise`); ``preferred`` names the
    user would rather hold. Holding a set ``H`` removes every unseen direction exactly when the
    d × d block ``V[H, :]`` is nonsingular; ``H`` is chosen by a QR factorisation of ``Vᵀ``
    with column pivoting, the preferred columns first: each step takes the parameter with the
    largest weight left in the unseen directions (after removing what those already held
    cover), a preferred one instead when its weight left is at least :data:`HOLD_MIN_WEIGHT`
    (a smaller one would give exponents above 1/0.1 = 10). Ties (to 10⁻⁶) go to the parameter
    named last: in ``r/l`` the half track is held, the radius fitted. Returns d names, in the
    order of choice. A preferred name that is not a parameter raises InputError."""
    from ..errors import InputError

    names = list(names)
    for nm in preferred:
        if nm not in names:
            raise InputError(f"{nm!r} is not a free parameter; expected one of "
                             f"{', '.join(names)}", "identifiability: hold")
    W = _null(names, null_directions).T.copy()          # (d, p)
    d = W.shape[0]
    held: list[str] = []
    pref = [names.index(nm) for nm in dict.fromkeys(preferred)]
    while len(held) < d:
        w = np.linalg.norm(W, axis=0)
        w[[names.index(h) for h in held]] = 0.0
        j = next((i for i in pref if names[i] not in held and w[i] >= HOLD_MIN_WEIGHT), None)
        if j is None:
            if w.max() <= 1e-12:
                break
            j = int(np.flatnonzero(w >= w.max() * (1 - 1e-6))[-1])
        u = W[:, j] / np.linalg.norm(W[:, j])
        W -= np.outer(u, u @ W)
        held.append(names[j])
    return held


def _exponent_text(e: float) -> tuple[float, str]:
    """``e`` as used and as shown: the nearest fraction of denominator ≤ 6 when ``e`` lies
    within 10⁻⁴ (relative) of it ("2", "(1/2)"), else ``e`` itself to 4 digits."""
    from fractions import Fraction

    f = Fraction(e).limit_denominator(6)
    if abs(e - float(f)) <= 1e-4 * max(1.0, abs(e)):
        txt = str(f.numerator) if f.denominator == 1 else f"({f.numerator}/{f.denominator})"
        return float(f), txt
    return e, f"{e:.4g}"


def combinations(names: Sequence[str], theta, se, held: Sequence[str],
                 null_directions) -> list[dict]:
    """The combinations of parameters the data determine, after :func:`choose_held`.

    In relative coordinates an unseen direction ``v`` moves ``ln θ`` by ``v c``: what the data
    see is invariant along it. With the parameters ``H`` held (one per direction), for every
    other parameter ``j`` in an unseen direction the exponents ``e_j = V[j, :] V[H, :]⁻¹``
    make ``θ_j / Π_h θ_h^{e_jh}`` invariant (d = 1: ``e = v_j / v_h``; ``r`` and ``l`` seen only
    as ``r/l``: ``e = 1``). Exponents within 10⁻⁴ of a fraction of denominator ≤ 6 are taken
    as that fraction (and shown so, ``b * a^(1/2)``); parameters with every ``|e| < 10⁻³`` are
    determined on their own and give no combination. With ``θ_h`` held fixed in the refit the
    delta method gives ``SE = SE(θ_j) / Π |θ_h|^{e}``.

    ``names`` (p,); ``theta`` (p,) the refit's values, the held ones at their held values;
    ``se`` (p,) the refit's standard errors (NaN for the held); ``held`` the held names;
    ``null_directions`` (p, d) of the fit before holding. Returns a list of dicts
    ``{"expression", "value", "se", "held" (", "-joined names), "parameters" {name:
    exponent in the product}}``. ``held`` must have one name per direction with ``V[H, :]``
    nonsingular (as :func:`choose_held` gives), else ValueError.
    """
    names = list(names)
    V = _null(names, null_directions)
    d = V.shape[1]
    held = list(held)
    if len(held) != d:
        raise ValueError(f"{len(held)} held parameters for {d} unseen directions")
    if d == 0:
        return []
    H = [names.index(h) for h in held]
    VH = V[H, :]
    if np.linalg.svd(VH, compute_uv=False).min() < 1e-6:
        raise ValueError(f"holding {', '.join(held)} leaves an unseen direction")
    theta = np.asarray(theta, float)
    se = np.asarray(se, float)
    E = np.linalg.solve(VH.T, V.T).T                    # (p, d): E[j] VH = V[j]
    out = []
    for j, nm in enumerate(names):
        if j in H or np.all(np.abs(E[j]) < 1e-3):
            continue
        expr, denom, pars, who = nm, 1.0, {nm: 1.0}, []
        for e, h in zip(E[j], H):
            if abs(e) < 1e-3:
                continue
            ev, txt = _exponent_text(float(e))
            hn = names[h] if theta[h] > 0 else f"|{names[h]}|"
            op = " / " if ev > 0 else " * "
            mag = txt.lstrip("-").replace("(-", "(")
            expr += op + hn + ("" if mag == "1" else f"^{mag}")
            denom *= abs(theta[h]) ** ev
            pars[names[h]] = -ev
            who.append(names[h])
        out.append({"expression": expr, "value": float(theta[j] / denom),
                    "se": float(se[j] / denom) if math.isfinite(se[j]) else None,
                    "held": ", ".join(who), "parameters": pars})
    return out
