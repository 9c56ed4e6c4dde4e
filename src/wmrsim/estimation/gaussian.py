"""Gaussian filters on the robot's own model: the square-root EKF and UKF, and the RTS smoother.

Both filters carry the estimate as a mean ``m`` and a square root ``L`` of its covariance
(``P = L Lᵀ``), and both reduce each step to a linear-Gaussian one handed to cuthbertlib's
square-root Kalman steps (``cuthbertlib.kalman.filtering.predict/update``, QR-based, so ``P``
stays symmetric positive semi-definite by construction, with no Joseph form needed):

* **predict** over ``[t_{k−1}, t_k]`` (:class:`~wmrsim.estimation.model.StateSpace`):
  EKF: ``F = ∂step/∂x`` at ``m`` (``jax.jacfwd`` of the discretised step: its exact
  Jacobian), ``m⁻ = step(m)``, ``L⁻ = tria([F L, L_Q])`` with ``L_Q`` the process noise's root
  (:func:`~wmrsim.estimation.model.noise_sqrt`). UKF: the unscented sigma points
  (``cuthbertlib.quadrature.unscented``) of the state and the input perturbation ``[x; w]``
  pushed through the step, ``m⁻`` their weighted mean, ``L⁻ = tria([√w_c (χ − m⁻),
  diag(√(q Δt))])``.
* **update**, for each measurement and each of its blocks ``b`` in turn: the block's ``h_b``
  is linearised at the current estimate as ``y ≈ H x + d + 𝒩(0, R̃)`` — EKF: ``H = ∂h_b/∂x``
  at ``m``, ``d = h_b(m) − H m``, ``R̃ = R``; UKF: the statistical linear regression of
  ``h_b`` over the sigma points (``cuthbertlib.quadrature.conditional_moments``, which adds
  the regression's residual to ``R``). The innovation ``ν = y − (H m + d)`` (angle components
  wrapped to (−π, π]; so are ``h_b``'s angle outputs about ``h_b(m)`` before the regression),
  ``S = H P Hᵀ + R̃`` with root ``L_S = tria([H L, L_R̃])``, and the normalised innovation
  squared ``NIS = νᵀ S⁻¹ ν = |L_S⁻¹ ν|²``. With a gate, a block with ``NIS > χ²_d⁻¹(gate)``
  is rejected (and counted); otherwise the update is applied to ``y' = H m + d + ν``, and
  its ``log 𝒩(ν; 0, S)`` is added to the log-likelihood.

A block with no sample (NaN) is skipped. The update of a linear ``h`` is the Kalman filter's,
so on a linear-Gaussian model both filters are the Kalman filter (tests/estimation).

The smoother (:func:`rts`) runs the square-root Rauch–Tung–Striebel recursion
(``cuthbertlib.kalman.smoothing.update``) backwards over the filter's linearisation of each
interval (the EKF's Jacobian ``F``; for a UKF the sigma points' regression ``F = Cᵀ P⁻¹``):
``G_k = P_k Fᵀ (P⁻_{k+1})⁻¹``, ``m^s_k = m_k + G_k (m^s_{k+1} − m⁻_{k+1})``, ``P^s_k = P_k +
G_k (P^s_{k+1} − P⁻_{k+1}) G_kᵀ`` (in square-root form).

Each filter has a pure array core (:func:`ekf_arrays`, :func:`ukf_arrays`,
:func:`rts_arrays`), which ``jax.jit``, ``jax.vmap`` (Monte-Carlo runs) and ``jax.grad`` (the
log-likelihood with respect to the noise, :func:`ekf_arrays`'s ``noise``) go through.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._float64 import with_float64
from ..errors import InputError
from .epochs import Epochs
from .measurements import Measurement
from .model import StateSpace, noise_sqrt
from .result import Estimate, Innovations

__all__ = ["ekf", "ukf", "rts", "ekf_arrays", "ukf_arrays", "rts_arrays"]


def _wrap(a):
    import jax.numpy as jnp

    return jnp.pi - jnp.mod(jnp.pi - a, 2 * jnp.pi)


def _wrapped_about(v, centre, angles):
    """``v`` with its angle components moved by whole turns to within π of ``centre``."""
    if not angles:
        return v
    idx = np.asarray(angles, dtype=int)
    return v.at[idx].set(centre[idx] + _wrap(v[idx] - centre[idx]))


# == linearisations ==========================================================================
def _ekf_predict(ss: StateSpace, q, s):
    import jax
    import jax.numpy as jnp
    from cuthbertlib.kalman.filtering import predict

    def run(t, dt, m, L):
        w0 = jnp.zeros(ss.input_sigma.shape[0], m.dtype)
        f = lambda x: ss.step(t, x, dt, w0)  # noqa: E731
        mp, F = f(m), jax.jacfwd(f)(m)
        return predict(m, L, F, mp - F @ m, noise_sqrt(ss, t, m, dt, q, s))

    return run


def _ekf_linearise(h, m, L, chol_R):
    import jax

    H = jax.jacfwd(h)(m)
    return H, h(m) - H @ m, chol_R


def _unscented_step(ss: StateSpace, s, active, alpha, beta, kappa):
    """``run(t, dt, m, L) -> (points, propagated)``: the unscented sigma points of the state
    and the ``active`` input perturbations ``[x; w]`` (mean ``[m; 0]``, root
    ``blockdiag(L, diag σ_w)``) and the same points pushed through ``ss.step``."""
    import jax
    import jax.numpy as jnp
    from cuthbertlib.quadrature import unscented
    from cuthbertlib.quadrature.common import SigmaPoints

    n, n_w, na = ss.n, ss.input_sigma.shape[0], len(active)
    quad = unscented.weights(n + na, alpha, beta, kappa)
    act = jnp.asarray(active, dtype=int)

    def run(t, dt, m, L):
        mz = jnp.concatenate([m, jnp.zeros(na, m.dtype)])
        Lz = jax.scipy.linalg.block_diag(L, jnp.diag(jnp.asarray(s)[act])) if na else L
        pts = quad.get_sigma_points(mz, Lz)

        def f(z):
            w = jnp.zeros(n_w, m.dtype).at[act].set(z[n:]) if na else jnp.zeros(n_w, m.dtype)
            return ss.step(t, z[:n], dt, w)

        return pts, SigmaPoints(jax.vmap(f)(pts.points), pts.wm, pts.wc)

    return run


def _ukf_predict(ss: StateSpace, q, s, active, alpha, beta, kappa):
    import jax.numpy as jnp
    from cuthbertlib.linalg import tria

    points = _unscented_step(ss, s, active, alpha, beta, kappa)

    def run(t, dt, m, L):
        _pts, fp = points(t, dt, m, L)
        return fp.mean, tria(jnp.concatenate([fp.sqrt, jnp.diag(jnp.sqrt(q * dt))], axis=1))

    return run


def _ukf_interval(ss: StateSpace, q, s, active, alpha, beta, kappa):
    """The unscented linearisation of one interval for the smoother: ``(A, c, L_Q)`` with
    ``A = C_{x,x⁻}ᵀ P⁻¹`` (C the sigma points' cross-covariance of the state and the
    prediction), ``c = m⁻ − A m`` and ``L_Q`` a root of ``P⁻ − A P Aᵀ`` (symmetric
    eigen-decomposition, negative rounding clipped to 0): so that ``A P Aᵀ + Q = P⁻`` and
    ``P Aᵀ = C``, the unscented RTS gain ``C (P⁻)⁻¹``."""
    import jax
    import jax.numpy as jnp
    from cuthbertlib.quadrature.common import SigmaPoints

    n = ss.n
    points = _unscented_step(ss, s, active, alpha, beta, kappa)

    def run(t, dt, m, L):
        pts, fp = points(t, dt, m, L)
        xp = SigmaPoints(pts.points[:, :n], pts.wm, pts.wc)
        C = xp.covariance(fp)                                    # (n, n)
        A = jax.scipy.linalg.cho_solve((L, True), C).T
        Pp = fp.covariance() + jnp.diag(q * dt)
        Qe = Pp - A @ (L @ L.T) @ A.T
        lam, V = jnp.linalg.eigh(0.5 * (Qe + Qe.T))
        return A, fp.mean - A @ m, V * jnp.sqrt(jnp.maximum(lam, 0.0))[None, :]

    return run


def _ukf_linearise(quad):
    def run(h, m, L, chol_R):
        from cuthbertlib.quadrature import conditional_moments

        return conditional_moments(h, lambda x: chol_R, m, L, quad, mode="cholesky")

    return run


# == the scan ================================================================================
def _noise(ss, measurements, noise):
    import jax.numpy as jnp

    noise = noise or {}
    q = jnp.asarray(noise.get("state_density", ss.state_density))
    s = jnp.asarray(noise.get("input_sigma", ss.input_sigma))
    sig = noise.get("sigma", tuple(m.sigma for m in measurements))
    return q, s, tuple(jnp.asarray(v) for v in sig)


def _block_updates(meas: Measurement, threshold, linearise, tk, m, L, y, sigma):
    """All blocks of one measurement at one epoch, in turn (module docstring)."""
    import jax
    import jax.numpy as jnp
    from cuthbertlib.kalman.filtering import update
    from cuthbertlib.linalg import tria
    from jax.scipy.linalg import solve_triangular

    chol_R = jnp.diag(sigma)
    ang = meas.angles

    def one(carry, inp):
        m, L = carry
        yb, b = inp
        hb = lambda x: meas.h(tk, x)[b]  # noqa: E731
        centre = jax.lax.stop_gradient(hb(m))
        ht = lambda x: _wrapped_about(hb(x), centre, ang)  # noqa: E731
        H, d, cR = linearise(ht, m, L, chol_R)
        yhat = H @ m + d
        present = jnp.all(jnp.isfinite(yb))
        ysafe = jnp.where(present, yb, yhat)
        nu = ysafe - yhat
        if ang:
            ia = np.asarray(ang, dtype=int)
            nu = nu.at[ia].set(_wrap(nu[ia]))
        cS = tria(jnp.concatenate([H @ L, cR], axis=1))
        r = solve_triangular(cS, nu, lower=True)
        nis = r @ r
        gated = present & (nis > threshold) if threshold is not None else jnp.asarray(False)
        use = present & ~gated
        (m2, L2), ell = update(m, L, H, d, cR, jnp.where(use, yhat + nu, jnp.nan))
        nan = jnp.nan
        out = (jnp.where(present, nu, nan), jnp.where(present, nis, nan), use, gated,
               jnp.where(present, cS @ cS.T, nan), jnp.where(use, ell, 0.0))
        return (m2, L2), out

    def run(m, L):
        (m, L), out = jax.lax.scan(one, (m, L), (y, jnp.arange(meas.blocks)))
        return m, L, out

    def skip(m, L):                                  # no sample at this epoch: no work
        B, d = meas.blocks, meas.dof
        no = jnp.zeros(B, bool)
        return m, L, (jnp.full((B, d), jnp.nan, m.dtype), jnp.full(B, jnp.nan, m.dtype), no,
                      no, jnp.full((B, d, d), jnp.nan, m.dtype), jnp.zeros(B, m.dtype))

    return jax.lax.cond(jnp.any(jnp.all(jnp.isfinite(y), axis=1)), run, skip, m, L)


def _run(ss, measurements, thresholds, make, t, ys, x0, P0, noise):
    import jax
    import jax.numpy as jnp

    q, s, sig = _noise(ss, measurements, noise)
    predict_fn, linearise = make(q, s)
    t = jnp.asarray(t)
    ys = tuple(jnp.asarray(y) for y in ys)
    m0 = jnp.asarray(x0)
    L0 = jnp.linalg.cholesky(jnp.asarray(P0))

    def updates(tk, m, L, yk):
        outs = []
        for meas, thr, y, sg in zip(measurements, thresholds, yk, sig, strict=True):
            m, L, o = _block_updates(meas, thr, linearise, tk, m, L, y, sg)
            outs.append(o)
        return m, L, tuple(outs)

    m, L, out0 = updates(t[0], m0, L0, tuple(y[0] for y in ys))

    def body(carry, inp):
        m, L = carry
        tp, tk, yk = inp
        m, L = predict_fn(tp, tk - tp, m, L)
        m, L, outs = updates(tk, m, L, yk)
        return (m, L), (m, L, outs)

    _, (ms, Ls, outs) = jax.lax.scan(body, (m, L), (t[:-1], t[1:], tuple(y[1:] for y in ys)))
    cat = lambda a, b: jnp.concatenate([a[None], b])  # noqa: E731
    mean, chol = cat(m, ms), cat(L, Ls)
    per = jax.tree_util.tree_map(cat, out0, outs)
    result = {"mean": mean, "chol": chol, "cov": jnp.einsum("kij,klj->kil", chol, chol)}
    loglik = 0.0
    for meas, o in zip(measurements, per, strict=True):
        nu, nis, used, gated, S, ell = o
        result[meas.name] = {"nu": nu, "nis": nis, "used": used, "gated": gated, "S": S}
        loglik = loglik + jnp.sum(ell)
    result["loglik"] = loglik
    return result


def _thresholds(measurements):
    return tuple(m.threshold for m in measurements)


def ekf_arrays(ss: StateSpace, measurements: Sequence[Measurement], t, ys, x0, P0,
               noise: dict | None = None) -> dict:
    """The square-root EKF (module docstring) as a pure array function: ``t`` (K,) the
    epochs [s], ``ys`` one (K, B, d) array per measurement (NaN: no sample), ``x0`` (n,),
    ``P0`` (n, n) the prior at ``t[0]``; ``noise``: optional arrays in place of the
    StateSpace's ``state_density`` (n,) and ``input_sigma`` (n_w,) and the measurements'
    ``sigma`` (a tuple of (d,)) — to tune or differentiate them. Returns a dict: ``mean``
    (K, n), ``chol`` (K, n, n) and ``cov`` (K, n, n) after the updates at each epoch,
    ``loglik`` (), and per measurement name a dict of ``nu`` (K, B, d), ``nis`` (K, B),
    ``used``, ``gated`` (K, B) and ``S`` (K, B, d, d). Traceable: wrap in ``jax.jit``,
    ``jax.vmap``, ``jax.grad`` (in float64)."""
    ms = tuple(measurements)
    return _run(ss, ms, _thresholds(ms),
                lambda q, s: (_ekf_predict(ss, q, s), _ekf_linearise), t, ys, x0, P0, noise)


def _ukf_checks(ss, alpha, beta, kappa):
    for v, key in ((alpha, "alpha"), (beta, "beta"), (kappa, "kappa")):
        if v is None and key == "kappa":
            continue
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InputError(f"expected a finite number, got {v!r}", key)
    na = int(np.sum(np.asarray(ss.input_sigma) > 0))
    for dim in {ss.n, ss.n + na}:
        k = 3.0 + dim if kappa is None else kappa
        lam = alpha**2 * (dim + k) - dim
        if not alpha > 0 or dim + lam <= 0 or lam / (dim + lam) + 1 - alpha**2 + beta < 0:
            raise InputError(f"the unscented weights for alpha={alpha}, beta={beta}, "
                             f"kappa={k} in {dim} dimensions have n + λ ≤ 0 or a negative "
                             "covariance weight; expected alpha > 0 and kappa > −n (e.g. "
                             "the default)", "kappa")


def ukf_arrays(ss: StateSpace, measurements: Sequence[Measurement], t, ys, x0, P0,
               noise: dict | None = None, *, alpha: float = 1.0, beta: float = 0.0,
               kappa: float | None = None) -> dict:
    """The square-root UKF (module docstring) as a pure array function: the arguments and
    the result of :func:`ekf_arrays`, with the unscented transform's ``alpha``, ``beta`` and
    ``kappa`` (default ``3 + dim``, dim = n plus the number of perturbed inputs, those with
    ``input_sigma > 0`` in the StateSpace: a ``noise`` override changes their σ, it does not
    perturb another input). The prior's ``P0`` and every ``P`` must be positive definite (the
    regression solves with ``L``)."""
    from cuthbertlib.quadrature import unscented

    ms = tuple(measurements)
    active = tuple(int(i) for i in np.nonzero(np.asarray(ss.input_sigma) > 0)[0])
    quad = unscented.weights(ss.n, alpha, beta, kappa)

    def make(q, s):
        return _ukf_predict(ss, q, s, active, alpha, beta, kappa), _ukf_linearise(quad)

    return _run(ss, ms, _thresholds(ms), make, t, ys, x0, P0, noise)


def rts_arrays(ss: StateSpace, t, mean, chol, noise: dict | None = None, *,
               unscented: tuple | None = None) -> dict:
    """The square-root RTS smoother (module docstring) over a filter's ``mean`` (K, n) and
    ``chol`` (K, n, n) at the epochs ``t`` (K,), each interval linearised as the EKF does
    (``F = ∂step/∂x`` at the filtered mean, the process noise's root there) or, with
    ``unscented = (alpha, beta, kappa)``, as the UKF predicts (the unscented RTS: the sigma
    points' regression of the step). Returns a dict: ``mean`` (K, n), ``chol`` and ``cov``
    (K, n, n) smoothed. Pure and traceable."""
    import jax
    import jax.numpy as jnp
    from cuthbertlib.kalman.smoothing import update
    from cuthbertlib.linalg import tria

    noise = noise or {}
    q = jnp.asarray(noise.get("state_density", ss.state_density))
    s = jnp.asarray(noise.get("input_sigma", ss.input_sigma))
    t, mean, chol = jnp.asarray(t), jnp.asarray(mean), jnp.asarray(chol)
    if unscented is not None:
        active = tuple(int(i) for i in np.nonzero(np.asarray(ss.input_sigma) > 0)[0])
        interval = _ukf_interval(ss, q, s, active, *unscented)

    def body(carry, inp):
        ms, Ls = carry
        tk, tn, m, L = inp
        dt = tn - tk
        if unscented is None:
            w0 = jnp.zeros(ss.input_sigma.shape[0], m.dtype)
            f = lambda x: ss.step(tk, x, dt, w0)  # noqa: E731
            mp, F = f(m), jax.jacfwd(f)(m)
            F, c, cQ = F, mp - F @ m, tria(noise_sqrt(ss, tk, m, dt, q, s))   # cQ: (n, n)
        else:
            F, c, cQ = interval(tk, dt, m, L)
        (ms, Ls), _ = update(m, L, ms, Ls, F, c, cQ)
        return (ms, Ls), (ms, Ls)

    _, (mss, Lss) = jax.lax.scan(body, (mean[-1], chol[-1]),
                                 (t[:-1], t[1:], mean[:-1], chol[:-1]), reverse=True)
    mean_s = jnp.concatenate([mss, mean[-1][None]])
    chol_s = jnp.concatenate([Lss, chol[-1][None]])
    return {"mean": mean_s, "chol": chol_s,
            "cov": jnp.einsum("kij,klj->kil", chol_s, chol_s)}


# == the public filters ======================================================================
def _check(ss: StateSpace, measurements, epochs: Epochs, x0, P0):
    if not isinstance(ss, StateSpace):
        raise InputError(f"expected a StateSpace (wmrsim.estimation.state_space), got "
                         f"{type(ss).__name__}", "ss")
    names = [m.name for m in measurements]
    if len(set(names)) != len(names):
        raise InputError(f"two measurements share a name in {names}", "measurements")
    for m in measurements:
        if not isinstance(m, Measurement):
            raise InputError(f"expected Measurements, got {type(m).__name__}", "measurements")
        if m.name not in epochs.y:
            raise InputError(f"the epochs have no samples of {m.name!r}; they have "
                             f"{', '.join(epochs.y) or 'none'}", "epochs")
        if epochs.y[m.name].shape[1:] != (m.blocks, m.dof):
            raise InputError(f"expected samples of shape (K, {m.blocks}, {m.dof}), got "
                             f"{epochs.y[m.name].shape}", f"epochs.y[{m.name!r}]")
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    P0 = np.asarray(P0, dtype=float)
    if x0.shape != (ss.n,) or not np.all(np.isfinite(x0)):
        raise InputError(f"expected {ss.n} finite values ({', '.join(ss.names)}), got "
                         f"{x0.tolist()}", "x0")
    if P0.shape != (ss.n, ss.n) or not np.all(np.isfinite(P0)) \
            or not np.allclose(P0, P0.T, rtol=1e-12, atol=0):
        raise InputError(f"expected a symmetric ({ss.n}, {ss.n}) covariance, got shape "
                         f"{P0.shape}", "P0")
    if np.min(np.linalg.eigvalsh(P0)) <= 0:
        raise InputError("expected a positive definite prior covariance (every variance "
                         "> 0)", "P0")
    return x0, P0


def _estimate(method, ss, measurements, epochs, out) -> Estimate:
    inn = {}
    for m in measurements:
        o = out[m.name]
        inn[m.name] = Innovations(np.asarray(o["nu"]), np.asarray(o["nis"]),
                                  np.asarray(o["used"]), np.asarray(o["gated"]), m.dof,
                                  m.threshold, np.asarray(o["S"]))
    return Estimate(method, ss.names, epochs.t.copy(), np.asarray(out["mean"]),
                    np.asarray(out["cov"]), inn, float(out["loglik"]),
                    {"angles": ss.angles, "chol": np.asarray(out["chol"])})


@with_float64
def ekf(ss: StateSpace, measurements: Sequence[Measurement], epochs: Epochs, x0,
        P0) -> Estimate:
    """The square-root extended Kalman filter (module docstring) of ``ss`` reading
    ``measurements`` at ``epochs`` from the prior ``x0`` (n,), ``P0`` (n, n) at
    ``epochs.t[0]``. Returns an :class:`~wmrsim.estimation.result.Estimate` (method
    ``"ekf"``; ``info["chol"]`` the covariances' roots)."""
    import jax

    measurements = tuple(measurements)
    x0, P0 = _check(ss, measurements, epochs, x0, P0)
    ys = tuple(epochs.y[m.name] for m in measurements)
    out = jax.jit(lambda t, ys, x0, P0: ekf_arrays(ss, measurements, t, ys, x0, P0))(
        epochs.t, ys, x0, P0)
    return _estimate("ekf", ss, measurements, epochs, out)


@with_float64
def ukf(ss: StateSpace, measurements: Sequence[Measurement], epochs: Epochs, x0, P0, *,
        alpha: float = 1.0, beta: float = 0.0, kappa: float | None = None) -> Estimate:
    """The square-root unscented Kalman filter (module docstring); arguments and result as
    :func:`ekf`, with the unscented transform's ``alpha``, ``beta``, ``kappa``
    (:func:`ukf_arrays`). Method ``"ukf"``."""
    import jax

    measurements = tuple(measurements)
    x0, P0 = _check(ss, measurements, epochs, x0, P0)
    _ukf_checks(ss, alpha, beta, kappa)
    ys = tuple(epochs.y[m.name] for m in measurements)
    out = jax.jit(lambda t, ys, x0, P0: ukf_arrays(ss, measurements, t, ys, x0, P0,
                                                   alpha=alpha, beta=beta, kappa=kappa))(
        epochs.t, ys, x0, P0)
    est = _estimate("ukf", ss, measurements, epochs, out)
    est.info["unscented"] = (alpha, beta, kappa)
    return est


@with_float64
def rts(ss: StateSpace, estimate: Estimate, epochs: Epochs) -> Estimate:
    """The RTS-smoothed :class:`~wmrsim.estimation.result.Estimate` of a filter's
    ``estimate`` on ``ss`` at ``epochs`` (module docstring): method ``"<filter>+rts"``, the
    filter's innovations and log-likelihood kept. A UKF's estimate (``info["unscented"]``,
    its weights) is smoothed with the unscented linearisation, any other with the EKF's."""
    import jax

    if not isinstance(estimate, Estimate) or estimate.t.shape != epochs.t.shape \
            or not np.array_equal(estimate.t, epochs.t):
        raise InputError("expected the Estimate of a filter over these epochs", "estimate")
    chol = estimate.info.get("chol")
    if chol is None:
        P = 0.5 * (estimate.cov + np.swapaxes(estimate.cov, 1, 2))
        chol = np.linalg.cholesky(P)
    uns = estimate.info.get("unscented")
    out = jax.jit(lambda t, m, L: rts_arrays(ss, t, m, L, unscented=uns))(
        epochs.t, estimate.mean, chol)
    return Estimate(f"{estimate.method}+rts", estimate.names, estimate.t, np.asarray(out["mean"]),
                    np.asarray(out["cov"]), estimate.innovations, estimate.loglik,
                    {**estimate.info, "chol": np.asarray(out["chol"])})
