"""The particle filter: a bootstrap filter on the robot's own discretised model.

Per epoch k (the contract of :mod:`wmrsim.estimation`, docs/estimation.md): predict from
``t_{k-1}`` (k > 0), then each measurement in order and each of its blocks in turn — gate,
update; then the summaries, and systematic resampling when the effective sample size is low.

* **Predict.** Each of the N particles goes through one interval of the motion model,
  ``x ← step(t_{k-1}, x, Δt, w) + e`` with its own input perturbation
  ``w ~ 𝒩(0, diag(input_sigma²))`` (held over the interval) and state noise
  ``e ~ 𝒩(0, diag(state_density)·Δt)``, ``Δt = t_k − t_{k-1}``.
* **Update**, block ``b`` of a measurement with ``h(t, x) → (B, d)`` and ``R = diag(σ²)``: with
  ``Dᵢ = h_b(xᵢ) − y_b`` (angle components wrapped to (−π, π]) and normalised weights ``wᵢ``,
  the innovation is ``ν = −Σ wᵢ Dᵢ`` (``y_b`` minus the particles' predicted mean), its
  covariance ``S = Σ wᵢ (Dᵢ + ν)(Dᵢ + ν)ᵀ + R`` (the spread of ``h`` over the weighted cloud plus
  the sensor's), ``NIS = νᵀ S⁻¹ ν``. A block whose NIS exceeds its gate's χ² threshold is
  rejected (counted, its ν and NIS kept, not used); otherwise each log-weight gains
  ``log 𝒩(Dᵢ; 0, R) = −½ Σ_c (D_ic/σ_c)² − Σ_c log σ_c − (d/2) log 2π``. A block with any NaN
  component has no sample (not used, NaN innovation and NIS).
* **Log-likelihood** (the particle estimate of ``log p(y_{0:K})``): the sum over used blocks of
  ``log Σᵢ wᵢ 𝒩(Dᵢ; 0, R)``, weights normalised before each block.
* **Summaries** at each epoch, after its updates: the weighted mean and covariance of the
  particles (angle states as deviations from the heaviest particle, wrapped), the effective
  sample size ``ESS = 1 / Σ wᵢ²``. Only these are kept — never the particles of every epoch.
* **Resampling**: systematic (one uniform ``U``, the positions ``(U + m)/N``, m = 0…N−1,
  through the inverse CDF of the weights) when ``ESS < ess_threshold · N``; the weights then
  become equal. A particle whose predicted state is not finite (the model failed on it) gets
  weight 0 and is counted.

:func:`pf_arrays` is the pure array core (``jax.jit`` / ``jax.vmap``-able over the data, the
prior and the key: 1,000 Monte-Carlo runs in one ``vmap``); :func:`pf` wraps it into an
:class:`~wmrsim.estimation.result.Estimate`.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._float64 import float64
from ..errors import InputError

__all__ = ["pf", "pf_arrays", "systematic_indices", "standard_normal"]

_RESAMPLERS = ("jax", "cuthbertlib")


def _wrap(a):
    """``π − ((π − a) mod 2π)``: angles to (−π, π] (JAX; :func:`wmrsim.angles.wrap_angle`)."""
    import jax.numpy as jnp

    return jnp.pi - jnp.mod(jnp.pi - a, 2 * jnp.pi)


def systematic_indices(key, logw, n: int):
    """The ancestors of systematic resampling: ``idx[m] = #{j : c_j < (U + m)/n}``, clipped to
    ``N − 1``, where ``c`` is the cumulative sum of the normalised weights ``exp(logw)`` (N,)
    and ``U ~ 𝒰[0, 1)`` is drawn from ``key`` (m = 0…n−1; returns (n,) int).

    The same indices as ``cuthbertlib.resampling.systematic`` (the same ``U`` from the same
    key), computed in O(N + n) by pure JAX operations: each weight's cumulative sum ``c_j``
    is passed by ``⌈n c_j − U⌉`` positions, a histogram of those counts summed up is the
    ancestor of each position (no host callback, so it fuses under ``jit`` and runs
    batched under ``vmap``).
    """
    import jax
    import jax.numpy as jnp

    w = jnp.exp(logw - jax.nn.logsumexp(logw))
    c = jnp.cumsum(w)
    u = jax.random.uniform(key, ())
    passed = jnp.clip(jnp.ceil(c * n - u), 0, n).astype(jnp.int32)
    hist = jnp.zeros(n + 1, jnp.int32).at[passed].add(1)
    return jnp.clip(jnp.cumsum(hist)[:n], 0, logw.shape[0] - 1)


def _cuthbert_indices(key, logw, n: int):
    """``cuthbertlib.resampling.systematic``'s ancestors (a numba host callback on CPU)."""
    from cuthbertlib.resampling import systematic

    return systematic.resampling(key, logw, logw, n)[0]


def standard_normal(key, shape):
    """Standard normal draws of ``shape`` by the Box–Muller transform: from uniforms
    ``u₁ ∈ (0, 1]``, ``u₂ ∈ [0, 1)``, the pair ``√(−2 ln u₁) (cos 2πu₂, sin 2πu₂)`` is two
    independent 𝒩(0, 1) draws (exact in distribution). Why not ``jax.random.normal``: its
    float64 inverse error function costs ≈ 22 ns a draw on XLA's CPU backend, this ≈ 12 ns
    (``sincos`` as fused polynomials, :mod:`wmrsim.sim._sincos`) — a particle filter draws
    (n + n_w)·N of them at every epoch."""
    import jax
    import jax.numpy as jnp

    from ..sim._sincos import sincos

    n = int(np.prod(shape))
    m = (n + 1) // 2
    u = jax.random.uniform(key, (2, m))
    r = jnp.sqrt(-2.0 * jnp.log1p(-u[0]))          # 1 − u₁ ∈ (0, 1]: no log 0
    s, c = sincos(2.0 * jnp.pi * u[1])
    return jnp.concatenate([r * c, r * s])[:n].reshape(shape)


def _sqrt_psd(P):
    """``L`` with ``L Lᵀ = P`` for a symmetric positive semi-definite P (eigen-decomposition,
    so that a singular prior — a state known exactly — is allowed)."""
    import jax.numpy as jnp

    lam, V = jnp.linalg.eigh(P)
    return V * jnp.sqrt(jnp.clip(lam, 0.0, None))


#: Up to this many components, sums over the components are written out one by one: XLA's
#: CPU backend reduces a short axis, or contracts one in an einsum, several times slower than
#: it adds a few whole rows (a 20-landmark update measured 2× faster so).
_SMALL = 8


def _weighted_moments(w, rows):
    """``md_i = Σ_n w_n r_in`` and ``S_ij = Σ_n w_n (r_in − md_i)(r_jn − md_j)`` of the rows
    ``rows`` (d arrays (..., N)) with weights w (..., N): ((d, ...), (..., d, d))."""
    import jax.numpy as jnp

    md = [jnp.sum(w * r, axis=-1) for r in rows]
    C = [r - m[..., None] for r, m in zip(rows, md)]
    d = len(rows)
    if d <= _SMALL:
        S = [[None] * d for _ in range(d)]
        for i in range(d):
            for j in range(i + 1):
                S[i][j] = S[j][i] = jnp.sum(w * C[i] * C[j], axis=-1)
        S = jnp.stack([jnp.stack(row, axis=-1) for row in S], axis=-2)
    else:
        Cs = jnp.stack(C)
        S = jnp.einsum("i...n,j...n->...ij", Cs * w[None], Cs)
    return jnp.stack(md), S


def _state_moments(X, w, angles):
    """Weighted mean (n,) and covariance (n, n) of the particles X (n, N) with weights w (N,)
    summing to 1, the angle states as wrapped deviations from the heaviest particle."""
    import jax.numpy as jnp

    ref = X[:, jnp.argmax(w)]
    rows = [X[i] - ref[i] for i in range(X.shape[0])]
    for i in angles:
        rows[i] = _wrap(rows[i])
    md, S = _weighted_moments(w, rows)
    return ref + md, S


def _block_update(lw, w, H, y, sigma, angles, const, thr):
    """One block's update: ``lw`` the normalised log-weights and ``w = exp(lw)`` (N,), ``H``
    (d rows (N,)) the particles' predicted ``h``, ``y`` (d,) (NaN: no sample). Returns the
    new lw and w, the log-likelihood increment and (ν (d,), NIS, used, gated, S (d, d))."""
    import jax
    import jax.numpy as jnp

    d = len(H)
    have = jnp.all(jnp.isfinite(y))
    ys = jnp.where(have, y, 0.0)
    D = [H[i] - ys[i] for i in range(d)]
    for i in angles:
        D[i] = _wrap(D[i])
    md, S = _weighted_moments(w, D)
    S = S + jnp.diag(sigma ** 2)
    z = jax.scipy.linalg.solve_triangular(jnp.linalg.cholesky(S), -md, lower=True)
    nis = z @ z
    gated = have & (nis > thr)
    used = have & ~gated
    lp = const - 0.5 * sum((D[i] * (1.0 / sigma[i]) ** 2) * D[i] for i in range(d))
    lwn = lw + lp
    top = jnp.max(lwn)
    e = jnp.exp(lwn - top)                # one exp per particle: the weights and their sum
    total = jnp.sum(e)
    lse = top + jnp.log(total)
    lw = jnp.where(used, lwn - lse, lw)
    w = jnp.where(used, e / total, w)
    return lw, w, jnp.where(used, lse, 0.0), (jnp.where(have, -md, jnp.nan),
                                           jnp.where(have, nis, jnp.nan), used, gated,
                                           jnp.where(have, S, jnp.nan))


def pf_arrays(ss, measurements, t, ys, x0, P0, key, *, particles: int,
              ess_threshold: float = 0.5, resampler: str = "jax"):
    """The particle filter's pure array core (the module's docstring gives the algorithm).

    Parameters
    ----------
    ss:
        The motion model, a :class:`~wmrsim.estimation.model.StateSpace` (its ``step``,
        ``state_density``, ``input_sigma``, ``angles``): static, closed over.
    measurements:
        The :class:`~wmrsim.estimation.measurements.Measurement` s, in update order: static.
    t:
        (K,) epoch times [s], increasing; ``t[0]`` is the prior's time (no predict before it).
    ys:
        One (K, B_j, d_j) array per measurement, NaN where a block has no sample.
    x0, P0:
        (n,) prior mean and (n, n) covariance at ``t[0]`` (positive semi-definite).
    key:
        A ``jax.random`` key: the same key, the same particles, to the bit.
    particles:
        N, the number of particles (static).
    ess_threshold:
        Resample when ``ESS < ess_threshold · N`` (0: never; 1: whenever the weights are
        not all equal).
    resampler:
        ``"jax"`` (:func:`systematic_indices`, the default) or ``"cuthbertlib"``
        (``cuthbertlib.resampling.systematic``): the same indices. cuthbertlib's calls numba
        on the host, and only under the process-wide ``jax_enable_x64`` (inside wmrsim's
        thread-local :func:`~wmrsim._float64.float64` its callback's int64 output is refused);
        bench/estimation.py measures both.

    Returns
    -------
    dict of arrays (as :func:`~wmrsim.estimation.gaussian.ekf_arrays`): ``mean`` (K, n),
    ``cov`` (K, n, n), ``ess`` (K,), ``resampled`` (K,) bool, ``lost`` (K,) the particles
    whose predicted state was not finite (given weight 0), ``loglik`` (), and per
    measurement name a dict of ``nu`` (K, B, d), ``nis`` (K, B) and ``S`` (K, B, d, d), NaN
    where no sample, and ``used``, ``gated`` (K, B) bool.

    The particles are held as (n, N) — a row per state — and a measurement's predicted
    values as one (B, N) row per component: the layout XLA's CPU backend runs fastest.
    """
    import jax
    import jax.numpy as jnp

    N = int(particles)
    n = int(np.shape(x0)[-1])
    state_angles = tuple(int(i) for i in ss.angles)
    density = jnp.asarray(ss.state_density, dtype=float)
    input_sigma = jnp.asarray(ss.input_sigma, dtype=float).reshape(-1)
    n_w = int(input_sigma.shape[0])
    if resampler not in _RESAMPLERS:
        raise InputError(f"expected one of {', '.join(_RESAMPLERS)}, got {resampler!r}",
                         "argument resampler")
    resample = {"jax": systematic_indices, "cuthbertlib": _cuthbert_indices}[resampler]
    specs = []
    for m in measurements:
        sigma = np.asarray(m.sigma, dtype=float).reshape(-1)
        d = sigma.size
        thr = math.inf if m.threshold is None else float(m.threshold)
        const = -float(np.sum(np.log(sigma))) - 0.5 * d * math.log(2 * math.pi)
        specs.append((m.h, jnp.asarray(sigma), tuple(int(i) for i in m.angles), thr, const))
    vstep = jax.vmap(ss.step, in_axes=(None, 1, None, 1), out_axes=1)

    t = jnp.asarray(t, dtype=float)
    K = t.shape[0]
    k_init, k_run = jax.random.split(key)
    X = jnp.asarray(x0, dtype=float)[:, None] + _sqrt_psd(jnp.asarray(P0, dtype=float)) @ \
        jax.random.normal(k_init, (n, N))
    lw = jnp.full(N, -math.log(N))

    def update(lw, tk, X, y, spec):
        """A measurement's blocks in turn (a scan: each block's arrays stay in cache); an
        epoch where it has no sample skips ``h`` and the scan (``lax.cond``)."""
        h, sigma, angles, thr, const = spec
        B, d = y.shape

        def run(lw):
            Hx = jax.vmap(lambda x: h(tk, x), in_axes=1, out_axes=-1)(X)   # (B, d, N)

            def body(carry, xs):
                lw, w, ll = carry
                Hb, yb = xs
                lw, w, dll, o = _block_update(lw, w, [Hb[i] for i in range(d)], yb, sigma,
                                              angles, const, thr)
                return (lw, w, ll + dll), o

            (lw, _, ll), o = jax.lax.scan(body, (lw, jnp.exp(lw), jnp.zeros(())), (Hx, y))
            return lw, ll, o

        def skip(lw):
            nan = jnp.full((B,), jnp.nan)
            no = jnp.zeros((B,), bool)
            return lw, jnp.zeros(()), (jnp.full((B, d), jnp.nan), nan, no, no,
                                       jnp.full((B, d, d), jnp.nan))

        return jax.lax.cond(jnp.any(jnp.isfinite(y)), run, skip, lw)

    def epoch(carry, inp):
        X, lw = carry
        k, tk, tprev, yk, kk = inp
        kz, kr = jax.random.split(kk)
        dt = tk - tprev
        Z = standard_normal(kz, (n_w + n, N))
        W = Z[:n_w] * input_sigma[:, None]
        E = Z[n_w:] * jnp.sqrt(density * dt)[:, None]
        Xp = jnp.where(k > 0, vstep(tprev, X, dt, W) + E, X)
        # a particle the model could not step (a non-finite state) gets weight 0 and keeps
        # its last state as a finite placeholder until resampling drops it
        lost = ~jnp.all(jnp.isfinite(Xp), axis=0)
        X = jnp.where(lost[None, :], X, Xp)
        lw_kept = jnp.where(lost, -jnp.inf, lw)
        lw = jnp.where(jnp.any(lost), lw_kept - jax.nn.logsumexp(lw_kept), lw)
        ll = jnp.zeros(())
        outs = []
        for spec, y in zip(specs, yk):
            lw, dll, o = update(lw, tk, X, y, spec)
            ll = ll + dll
            outs.append(o)
        w = jnp.exp(lw)
        ess = 1.0 / jnp.sum(w ** 2)
        mean, cov = _state_moments(X, w, state_angles)
        do = ess < ess_threshold * N
        idx = jax.lax.cond(do, lambda: resample(kr, lw, N).astype(jnp.int32),
                           lambda: jnp.arange(N, dtype=jnp.int32))
        X = X[:, idx]
        lw = jnp.where(do, jnp.full(N, -math.log(N)), lw)
        return (X, lw), (mean, cov, ess, do, jnp.sum(lost), ll, tuple(outs))

    tprev = jnp.concatenate([t[:1], t[:-1]])
    ys = tuple(jnp.asarray(y, dtype=float) for y in ys)
    _, (mean, cov, ess, do, lost, ll, outs) = jax.lax.scan(
        epoch, (X, lw), (jnp.arange(K), t, tprev, ys, jax.random.split(k_run, K)))
    result = {"mean": mean, "cov": cov, "ess": ess, "resampled": do, "lost": lost,
              "loglik": jnp.sum(ll)}
    for m, o in zip(measurements, outs):
        result[m.name] = dict(zip(("nu", "nis", "used", "gated", "S"), o))
    return result


def _check_args(ss, measurements, epochs, x0, P0, particles, seed, ess_threshold):
    """Validate :func:`pf`'s arguments; return x0 (n,), P0 (n, n) and the y arrays."""
    n = len(ss.names)
    if isinstance(particles, bool) or not isinstance(particles, numbers.Integral) \
            or particles < 1:
        raise InputError(f"expected a whole number ≥ 1, got {particles!r}", "argument particles")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"expected a whole number ≥ 0, got {seed!r}", "argument seed")
    if isinstance(ess_threshold, bool) or not isinstance(ess_threshold, numbers.Real) \
            or not 0.0 <= ess_threshold <= 1.0:
        raise InputError(f"expected a number in [0, 1], got {ess_threshold!r}",
                         "argument ess_threshold")
    x0 = np.asarray(x0, dtype=float)
    P0 = np.asarray(P0, dtype=float)
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise InputError(f"expected {n} finite numbers (one per state {', '.join(ss.names)}), "
                         f"got an array of shape {x0.shape}", "argument x0")
    if P0.shape != (n, n) or not np.all(np.isfinite(P0)) or not np.allclose(P0, P0.T) \
            or np.linalg.eigvalsh(0.5 * (P0 + P0.T)).min() < -1e-12 * max(1.0, np.abs(P0).max()):
        raise InputError(f"expected a symmetric positive semi-definite {n}×{n} matrix, got "
                         f"{P0.tolist() if P0.size <= 36 else f'shape {P0.shape}'}",
                         "argument P0")
    names = [m.name for m in measurements]
    if len(set(names)) != len(names):
        raise InputError(f"two measurements share a name in {names}", "measurements")
    clash = sorted(set(names) & {"mean", "cov", "ess", "resampled", "lost", "loglik"})
    if clash:
        raise InputError(f"a measurement may not be named {clash[0]!r} (a result's own "
                         "field)", "measurements")
    t = np.asarray(epochs.t, dtype=float)
    ys = []
    for m in measurements:
        if m.name not in epochs.y:
            raise InputError(f"no epochs for the measurement {m.name!r}; the epochs have "
                             f"{sorted(epochs.y)}", "argument epochs")
        y = np.asarray(epochs.y[m.name], dtype=float)
        d = np.asarray(m.sigma).size
        if y.ndim != 3 or y.shape[0] != t.size or y.shape[2] != d:
            raise InputError(f"expected an array of shape ({t.size}, B, {d}), got {y.shape}",
                             f"argument epochs.y[{m.name!r}]")
        ys.append(y)
    return x0, P0, t, ys


#: The last few compiled filters: (StateSpace, measurements, N, ess_threshold, function),
#: matched by identity (the same objects, so another seed or log reuses the program).
_CACHE: list = []


def _compiled(ss, measurements, particles, ess_threshold):
    """``jax.jit`` of :func:`pf_arrays` for these (identical) objects, from :data:`_CACHE`."""
    import jax

    for c in _CACHE:
        if c[0] is ss and len(c[1]) == len(measurements) \
                and all(a is b for a, b in zip(c[1], measurements)) \
                and c[2:4] == (particles, ess_threshold):
            return c[4]
    run = jax.jit(lambda t, ys, x0, P0, key: pf_arrays(
        ss, measurements, t, ys, x0, P0, key, particles=particles,
        ess_threshold=ess_threshold))
    _CACHE.insert(0, (ss, measurements, particles, ess_threshold, run))
    del _CACHE[4:]
    return run


def pf(ss, measurements, epochs, x0, P0, *, particles: int = 1000, seed: int = 0,
       ess_threshold: float = 0.5):
    """The bootstrap particle filter over ``epochs`` (the module's docstring gives the
    algorithm): an :class:`~wmrsim.estimation.result.Estimate` with ``method = "pf"``.

    Parameters
    ----------
    ss:
        The motion model (:class:`~wmrsim.estimation.model.StateSpace`, n states).
    measurements:
        :class:`~wmrsim.estimation.measurements.Measurement` s, applied in this order.
    epochs:
        :class:`~wmrsim.estimation.epochs.Epochs`: ``t`` (K,) [s] and ``y[name]`` (K, B, d),
        NaN where a block has no sample.
    x0, P0:
        Prior mean (n,) and covariance (n, n) at ``epochs.t[0]`` [state units].
    particles:
        N, the number of particles.
    seed:
        The random seed (``jax.random.PRNGKey(seed)``): the same seed, the same estimate.
    ess_threshold:
        Systematic resampling when the effective sample size falls below
        ``ess_threshold · N``.

    Returns
    -------
    Estimate: ``mean`` (K, n) and ``cov`` (K, n, n) of the weighted particles after each
    epoch's updates; per measurement its :class:`~wmrsim.estimation.result.Innovations`
    (innovation against the particles' predicted mean, NIS with ``S`` the predicted cloud's
    spread of ``h`` plus ``R``, and that ``S``; the innovation and NIS of a gated block too);
    ``loglik`` the particle estimate of the log-likelihood;
    ``info``: ``angles`` (the angle states), ``ess`` (K,), ``resampled`` (K,) bool,
    ``resampled_count``, ``lost`` (K,) the particles the model could not step at each epoch
    (a non-finite state: weight 0, dropped at the next resampling; all of them lost makes the
    estimate NaN), ``particles``, ``seed``, ``ess_threshold``.
    """
    import jax

    from .result import Estimate, Innovations

    measurements = tuple(measurements)
    x0, P0, t, ys = _check_args(ss, measurements, epochs, x0, P0, particles, seed,
                                ess_threshold)
    with float64():
        run = _compiled(ss, measurements, int(particles), float(ess_threshold))
        out = jax.device_get(run(t, tuple(ys), x0, P0, jax.random.PRNGKey(int(seed))))
    innovations = {}
    for m in measurements:
        o = out[m.name]
        innovations[m.name] = Innovations(
            nu=np.asarray(o["nu"]), nis=np.asarray(o["nis"]), used=np.asarray(o["used"]),
            gated=np.asarray(o["gated"]), dof=int(np.asarray(m.sigma).size),
            threshold=m.threshold, S=np.asarray(o["S"]))
    resampled = np.asarray(out["resampled"])
    return Estimate(method="pf", names=tuple(ss.names), t=t, mean=np.asarray(out["mean"]),
                    cov=np.asarray(out["cov"]), innovations=innovations,
                    loglik=float(out["loglik"]),
                    info={"angles": tuple(ss.angles), "ess": np.asarray(out["ess"]),
                          "resampled": resampled, "resampled_count": int(resampled.sum()),
                          "lost": np.asarray(out["lost"]),
                          "particles": int(particles), "seed": int(seed),
                          "ess_threshold": float(ess_threshold)})
