"""The verdict on a fit: do the residuals at the optimum look like the noise the user stated?

Everything here works on **normalised residuals** ``z = (ŷ − y)/σ`` (NaN where a log has no
sample), a list over logs of ``(n_e, k)`` arrays for ``k`` channels. If the model is right and
the stated noise levels ``σ_c`` are right, ``z`` is white noise of unit variance and zero mean,
apart from the ``n_fitted`` degrees of freedom the fit itself took. Three tests per channel
``c`` (``N_c`` samples over all logs, ``N = Σ N_c``):

* **size** — ``χ²_c = Σ z²`` against χ² with ``ν_c = N_c (1 − n_fitted/N)`` degrees of
  freedom (the fitted quantities — parameters, free initial states — apportioned to the
  channels by their sample counts; ``Σ ν_c = N − n_fitted``, exact overall for a linear
  model, approximate per channel). ``s²_c = χ²_c/ν_c`` is the variance ratio, ``σ̂_c/σ_c =
  √s²_c`` the channel's noise estimate relative to the stated one. Upper tail p-value.
* **whiteness** — Ljung–Box, per log: ``Q_e = n(n+2) Σ_{k=1}^{h} ρ̂_k²/(n−k)`` with ``h =
  min(20, ⌊n/5⌋)`` lags (:data:`MAX_LAGS`, :data:`LAG_FRACTION`; a log of fewer than 5
  samples contributes nothing) and ``ρ̂_k = Σ z_t z_{t+k} / Σ z_t²`` over the pairs that are
  both present. The residuals are **not** demeaned: under the model their mean is 0, so a
  constant offset is a perfectly correlated component and counts as non-white. Logs are
  independent, so their statistics add: ``Q = Σ_e Q_e`` against χ² with ``Σ_e h_e`` degrees of
  freedom. That χ² law is asymptotic, and short logs' tails are heavier (measured here, white
  Gaussian noise, h = min(20, n/5): at n = 100, 0.75 % of the draws below p = 0.001, 2.5 %
  below 0.01): for a log of fewer than :data:`MC_SAMPLES` samples the null law of its
  ``Q_e`` is a Monte-Carlo sample instead (:data:`MC_DRAWS` white Gaussian series of its
  length, fixed seed, computed once per length; the same law whatever σ, since ``ρ̂`` is
  scale-free), the sum over logs drawn by adding independent draws, and the p-value is
  ``(1 + #{Q* ≥ Q}) / (1 + MC_DRAWS)``. The pooled autocorrelations (sums over every log's
  pairs) measure how large the correlation is; ``lag1_autocorrelation`` is the pooled ``ρ̂_1``.
* **bias** — the mean ``z̄_c`` against its standard error ``s/√N_c`` (``s`` the demeaned
  sample standard deviation), two-sided p-value of Student's t with N_c − 1 degrees of
  freedom.

A channel **fails** a test only when the departure is both *significant* (p-value below
``α/(3k)``: Bonferroni over the three tests of every channel, so a right model with right noise
levels fails at most a fraction ``α`` of fits, :data:`ALPHA`) and *material* (larger than
:data:`MAX_VARIANCE_RATIO`, :data:`MAX_AUTOCORRELATION`, :data:`MAX_BIAS`): with 30 000 samples
a 2 % error in σ or an integration error of a thousandth of the noise is significant, and
neither makes the fit wrong. A noise level stated too large (``σ̂_c ≪ σ_c``) is not a misfit
(the intervals, scaled by ``s²``, stay honest) but is reported in ``notes`` and ``advice``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

__all__ = ["goodness_of_fit", "information_criteria", "validation_metrics", "ALPHA",
           "MAX_VARIANCE_RATIO", "MAX_AUTOCORRELATION", "MAX_BIAS", "MAX_LAGS", "LAG_FRACTION",
           "LOCAL_MINIMUM_RATIO"]

#: Family-wise false-alarm rate of one verdict: a right model with right noise levels and white
#: noise fails at most this fraction of fits (Bonferroni over 3 tests × k channels; the
#: materiality thresholds below make the actual rate smaller still, ≈ 0 for long logs).
ALPHA = 0.01

#: Material excess of a channel's residual variance over the stated noise (s²_c = σ̂²/σ²):
#: 1.5, i.e. residuals 22 % larger than stated. Twice the stated variance (the model misses
#: something of the size of the noise itself) fails; a noise level stated 10 % low, or the
#: round-off of the integrator (< 10⁻⁶ of σ at the fit's tolerances), does not, however many
#: samples. Its reciprocal marks a noise level stated too large (reported, not a failure).
MAX_VARIANCE_RATIO = 1.5

#: Material correlation of a channel's residuals: the largest |ρ̂_k| over the Ljung–Box lags.
#: AR(1) noise with ρ = 0.3 makes a Wald interval √((1+ρ)/(1−ρ)) = 1.36× too narrow; slower
#: structure (a missing friction term, a drift) has ρ̂_1 near 1; a constant offset b (in σ)
#: has ρ̂_k ≈ b²/(1+b²), 0.3 at b = 0.65. The correlated part of the residuals, ≈ ρ̂ s² in
#: units of the stated variance, must exceed it too: residuals far below the stated noise
#: (a noise-free log fitted to the integrator's precision) are smooth, perfectly correlated
#: and immaterial.
MAX_AUTOCORRELATION = 0.3

#: Material mean of a channel's normalised residuals: half the stated noise level (a sensor
#: bias, a wrong offset the model lacks).
MAX_BIAS = 0.5

#: Ljung–Box lags per log: h = min(MAX_LAGS, ⌊n / LAG_FRACTION⌋) (the usual rule: enough lags
#: to see slow structure, few enough that each ρ̂_k rests on ≥ 4/5 of the samples).
MAX_LAGS = 20
LAG_FRACTION = 5

#: A residual variance ratio above which the advice is that of a wrong basin or wrong units
#: (the issue's local minimum had 5958, a log in ms read as s tens of thousands), not of a
#: noise level stated a little low.
LOCAL_MINIMUM_RATIO = 100.0

#: Logs shorter than this get a Monte-Carlo null law for their Ljung–Box statistic (module
#: docstring); longer ones the asymptotic χ² (at n = 1000: 0.15 % of white draws below 0.001).
MC_SAMPLES = 1000
#: Draws of that Monte-Carlo law (p-values resolved to 1/20001, below α/(3k) for k ≤ 100).
MC_DRAWS = 20_000


@functools.lru_cache(maxsize=64)
def _q_null(n: int, h: int) -> np.ndarray:
    """:data:`MC_DRAWS` Ljung–Box statistics of white Gaussian series of length ``n`` with
    ``h`` lags (autocorrelations by FFT, not demeaned; seeded by ``(n, h)``)."""
    rng = np.random.default_rng([n, h, 25])
    out = np.empty(MC_DRAWS)
    w = n * (n + 2) / (n - np.arange(1, h + 1))
    step = max(1, min(MC_DRAWS, 4_000_000 // max(n, 1)))
    for a in range(0, MC_DRAWS, step):
        x = rng.standard_normal((min(step, MC_DRAWS - a), n))
        f = np.fft.rfft(x, 2 * n, axis=1)
        ac = np.fft.irfft(f.real**2 + f.imag**2, 2 * n, axis=1)[:, :h + 1]
        rho = ac[:, 1:] / ac[:, :1]
        out[a:a + x.shape[0]] = (rho**2) @ w
    return out


@functools.lru_cache(maxsize=64)
def _sum_null(nulls: tuple) -> np.ndarray:
    """The sorted Monte-Carlo law of ``Σ_e Q_e`` for logs of ``(n_e, h_e)``: independent draws
    of each log's law (:func:`_q_null`, permuted; χ²(h_e) draws for logs of at least
    :data:`MC_SAMPLES` samples) added."""
    rng = np.random.default_rng([len(nulls), 25])
    tot = np.zeros(MC_DRAWS)
    for n, h in nulls:
        tot += (rng.permutation(_q_null(n, h)) if n < MC_SAMPLES else rng.chisquare(h, MC_DRAWS))
    return np.sort(tot)


class _Stats:
    """The few distribution functions needed, from scipy.special (scipy.stats' objects cost
    ~0.1 ms a call): χ² upper/lower tails, Student's t upper tail."""

    @staticmethod
    def chi2_sf(x, nu):
        from scipy.special import chdtrc

        return float(chdtrc(nu, x))

    @staticmethod
    def chi2_cdf(x, nu):
        from scipy.special import chdtr

        return float(chdtr(nu, x))

    @staticmethod
    def t_sf(x, nu):
        from scipy.special import stdtr

        return float(stdtr(nu, -x))


def _stats():
    return _Stats


def _as_logs(residuals, k: int | None = None) -> list[np.ndarray]:
    if isinstance(residuals, np.ndarray) and residuals.ndim == 2:
        residuals = [residuals]
    logs = [np.asarray(r, float) for r in residuals]
    for r in logs:
        if r.ndim != 2 or (k is not None and r.shape[1] != k):
            raise ValueError(f"residuals: expected (n, {k}) arrays per log, got {r.shape}")
    return logs


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _acf_sums(x: np.ndarray, h: int) -> tuple[np.ndarray, float]:
    """``(Σ_t x_t x_{t+k} for k = 1..h, Σ x_t²)`` over the pairs where both are present."""
    ok = np.isfinite(x)
    xz = np.where(ok, x, 0.0)
    c0 = float(xz @ xz)
    ck = np.array([float(xz[:-k] @ xz[k:]) for k in range(1, h + 1)]) if h else np.zeros(0)
    return ck, c0


def ljung_box(logs: Sequence[np.ndarray]) -> dict:
    """Ljung–Box test of one channel's residuals over several logs (module docstring):
    ``logs`` a list of (n_e,) arrays (NaN = no sample). Returns ``statistic`` (Σ Q_e),
    ``lags`` (Σ h_e, the χ² degrees of freedom), ``lags_per_log``, ``p_value``, ``null``
    (``"chi2"`` or ``"monte_carlo"``: the law the p-value comes from), and the pooled
    autocorrelations ``rho`` (lags 1..max h_e)."""
    stats = _stats()
    Q, lags, per, nulls = 0.0, 0, [], []
    H = 0
    hs = []
    for x in logs:
        n = int(np.isfinite(x).sum())
        h = min(MAX_LAGS, n // LAG_FRACTION)
        hs.append(h)
        H = max(H, h)
    num, den = np.zeros(H), 0.0
    for x, h in zip(logs, hs):
        per.append(h)
        n = int(np.isfinite(x).sum())
        ck, c0 = _acf_sums(x, H if x.size > H else max(x.size - 1, 0))
        num[:ck.size] += ck
        den += c0
        if h < 1 or c0 <= 0:
            continue
        rho = ck[:h] / c0
        Q += n * (n + 2) * float(np.sum(rho**2 / (n - np.arange(1, h + 1))))
        lags += h
        nulls.append((n, h))
    rho = num / den if den > 0 else np.full(H, math.nan)
    if not lags:
        p, how = math.nan, None
    elif all(n >= MC_SAMPLES for n, _ in nulls):
        p, how = float(stats.chi2_sf(Q, lags)), "chi2"
    else:
        null = _sum_null(tuple(nulls))
        p = float((1 + null.size - np.searchsorted(null, Q, side="left")) / (1 + null.size))
        how = "monte_carlo"
    return {"statistic": Q, "lags": lags, "lags_per_log": per, "p_value": p, "null": how,
            "rho": rho}


def goodness_of_fit(residuals, channels: Sequence[str], n_fitted: int, *,
                    alpha: float = ALPHA) -> dict:
    """χ² goodness of fit, noise estimates and whiteness per channel, and the verdict.

    ``residuals``: a list over logs of (n_e, k) arrays of normalised residuals ``(ŷ − y)/σ``
    (NaN = no sample), or one (n, k) array; ``channels``: the k names; ``n_fitted``: the number
    of fitted quantities charged to the measurement rows (free parameters plus free initial
    states: ``N_meas + N_cont − (p + q)`` = ``N − n_fitted`` degrees of freedom, each
    continuity row pinning one segment state). Tests and thresholds: module docstring.

    Returns a JSON-able dict: ``chi2``, ``dof`` (N − n_fitted), ``p_value`` (upper tail),
    ``residual_variance`` (χ²/dof), ``samples`` (N); ``channels``: per channel ``chi2``,
    ``dof`` (float, apportioned), ``p_value``, ``variance_ratio`` s²_c,
    ``noise_estimate_ratio`` σ̂_c/σ_c, ``mean`` (of z), ``bias_p_value``, ``ljung_box``
    {statistic, lags, lags_per_log, p_value}, ``lag1_autocorrelation``,
    ``max_autocorrelation``, ``passed``, ``problems`` (why it failed), ``notes`` (departures
    that do not fail it); ``passed``, ``failed_channels``, ``advice`` (what to try, by kind of
    failure), ``criteria`` (the thresholds in words).
    """
    stats = _stats()
    channels = list(channels)
    k = len(channels)
    logs = _as_logs(residuals, k)
    n_c = np.array([sum(int(np.isfinite(r[:, c]).sum()) for r in logs) for c in range(k)])
    N = int(n_c.sum())
    chi2_c = np.array([sum(float(np.nansum(r[:, c] ** 2)) for r in logs) for c in range(k)])
    chi2 = float(chi2_c.sum())
    dof = N - int(n_fitted)
    a_test = alpha / (3 * max(k, 1))
    out = {"chi2": chi2, "dof": int(dof), "samples": N,
           "p_value": _f(stats.chi2_sf(chi2, dof)) if dof > 0 else None,
           "residual_variance": _f(chi2 / dof) if dof > 0 else None}
    chans, failed, advice = {}, [], []
    kinds = set()
    for c, name in enumerate(channels):
        nu = n_c[c] * (1.0 - n_fitted / N) if N else 0.0
        col = [r[:, c] for r in logs]
        ent = {"samples": int(n_c[c]), "chi2": float(chi2_c[c]), "dof": float(nu)}
        problems, notes = [], []
        if nu > 0:
            s2 = chi2_c[c] / nu
            p_hi = float(stats.chi2_sf(chi2_c[c], nu))
            p_lo = float(stats.chi2_cdf(chi2_c[c], nu))
        else:
            s2, p_hi, p_lo = math.nan, math.nan, math.nan
        ent.update(p_value=_f(p_hi), variance_ratio=_f(s2),
                   noise_estimate_ratio=_f(math.sqrt(s2)) if s2 == s2 else None)
        allz = np.concatenate([x[np.isfinite(x)] for x in col]) if N else np.zeros(0)
        mean = float(allz.mean()) if allz.size else math.nan
        sd = float(allz.std(ddof=1)) if allz.size > 1 else math.nan
        if allz.size > 1 and sd > 0:
            p_bias = float(2 * stats.t_sf(abs(mean) / (sd / math.sqrt(allz.size)),
                                          allz.size - 1))
        else:
            p_bias = math.nan
        lb = ljung_box(col)
        rho = lb.pop("rho")
        rmax = float(np.max(np.abs(rho))) if rho.size and np.all(np.isfinite(rho)) else math.nan
        ent.update(mean=_f(mean), bias_p_value=_f(p_bias),
                   ljung_box={kk: (_f(v) if isinstance(v, float) else v)
                              for kk, v in lb.items()},
                   lag1_autocorrelation=_f(rho[0]) if rho.size else None,
                   max_autocorrelation=_f(rmax))
        if not (nu > 0):
            problems.append(f"{n_c[c]} samples, not more than its share of the "
                            f"{n_fitted} fitted quantities: the fit cannot be checked")
            kinds.add("samples")
        else:
            if p_hi < a_test and s2 > MAX_VARIANCE_RATIO:
                problems.append(f"residuals {math.sqrt(s2):.3g}× the stated noise level "
                                f"(variance ratio {s2:.4g}, p = {p_hi:.2g})")
                kinds.add("huge" if s2 > LOCAL_MINIMUM_RATIO else "size")
            elif p_lo < a_test and s2 < 1.0 / MAX_VARIANCE_RATIO:
                notes.append(f"residuals only {math.sqrt(s2):.3g}× the stated noise level: "
                             "the noise is smaller than stated")
                advice.append(f"{name}: the noise is smaller than stated (σ̂/σ = "
                              f"{math.sqrt(s2):.3g}); state σ ≈ {math.sqrt(s2):.3g}× the "
                              "present value (the intervals are scaled by the residual "
                              "variance, so they are honest either way)")
        # material: the correlated part of the residuals, ≈ ρ s² in units of σ², is not far
        # below the stated noise (a noise-free log's tiny, smooth integration residuals are
        # perfectly correlated and immaterial)
        if lb["lags"] and lb["p_value"] < a_test and rmax > MAX_AUTOCORRELATION \
                and rmax * s2 > MAX_AUTOCORRELATION:
            problems.append(f"residuals not white (Ljung–Box Q = {lb['statistic']:.4g} over "
                            f"{lb['lags']} lags, p = {lb['p_value']:.2g}; largest "
                            f"autocorrelation {rmax:.2f}, lag 1 {rho[0]:.2f})")
            kinds.add("correlated" if s2 <= MAX_VARIANCE_RATIO else "structure")
        elif lb["lags"] and lb["p_value"] < a_test:
            notes.append(f"residuals slightly correlated (largest autocorrelation {rmax:.2f}, "
                         f"at most {MAX_AUTOCORRELATION} is not a misfit)")
        if p_bias < a_test and abs(mean) > MAX_BIAS:
            problems.append(f"mean residual {mean:+.3g} σ (p = {p_bias:.2g}): an offset")
            kinds.add("bias")
            advice.append(f"{name}: a constant offset of {mean:+.3g} σ: a sensor bias or "
                          "offset the model lacks (remove it from the log or add it to the "
                          "model), or a wrong initial or mounting value")
        ent.update(passed=not problems, problems=problems, notes=notes)
        if problems:
            failed.append(name)
        chans[name] = ent
    names = ", ".join(failed)
    if "samples" in kinds:
        advice.append("more samples are needed than fitted quantities (parameters and free "
                      "initial states): a longer log, or fewer free parameters")
    if "huge" in kinds:
        advice.append(f"{names}: residuals hundreds of noise levels and more: the fit is in a "
                      "wrong basin (a local minimum) — try more shooting segments and start "
                      "values closer to the truth — or a column is in another unit than "
                      "assumed (time in ms read as s, degrees as radians): check the units "
                      "listed in assumed_units")
    if "size" in kinds:
        advice.append(f"{names}: residuals larger than the stated noise: check the noise "
                      "levels (σ) of these channels; if they are right, the model misses an "
                      "effect (look at the residual figure), or the fit is in a local "
                      "minimum (more segments, better start values)")
    if "structure" in kinds:
        advice.append(f"{names}: large and structured residuals: a model effect is missing "
                      "(another friction law, a delay, a bias, a slip) or the fit is in a "
                      "local minimum (more segments, better start values); look at the "
                      "residual figure")
    if "correlated" in kinds:
        advice.append(f"{names}: the residuals are of the noise's size but correlated: "
                      "correlated sensor noise (filtered, or sampled faster than it changes) "
                      "or a small model effect; subsample the log, or state a larger σ "
                      "(× √((1+ρ)/(1−ρ)) for lag-1 correlation ρ), else the intervals are "
                      "too narrow")
    crit = (f"a channel fails when a departure is significant (p < α/(3k) = {a_test:.3g}, "
            f"α = {alpha}) and material: residual variance ratio > {MAX_VARIANCE_RATIO} "
            f"(χ² with N_c(1 − n_fitted/N) degrees of freedom), largest residual "
            f"autocorrelation over the Ljung–Box lags (h = min({MAX_LAGS}, n/{LAG_FRACTION}) "
            f"per log, statistics added over logs) > {MAX_AUTOCORRELATION}, or |mean| > "
            f"{MAX_BIAS} σ; a variance ratio < 1/{MAX_VARIANCE_RATIO} is reported, not failed")
    out.update(channels=chans, passed=not failed, failed_channels=failed, advice=advice,
               criteria=crit, alpha=alpha)
    return out


def information_criteria(chi2: float, n: int, n_fitted: int) -> dict:
    """Akaike's and Schwarz's criteria with known noise levels: ``−2 ln L = χ² + const``
    (the constant ``N ln 2π + 2 Σ ln σ`` is the same for every model fitted to the same log
    with the same σ, and dropped), so ``AIC = χ² + 2k``, ``BIC = χ² + k ln N`` with ``k =
    n_fitted`` (parameters and free initial states) and ``N = n`` samples. Compare only fits of
    the same logs and noise levels; the lower is preferred (a difference above ~10 is strong).
    """
    k = int(n_fitted)
    return {"aic": float(chi2) + 2.0 * k,
            "bic": float(chi2) + k * math.log(n) if n > 0 else math.nan}


def validation_metrics(y, y_hat, sigma, channels: Sequence[str], *,
                       angles: Sequence[bool] | None = None, alpha: float = ALPHA) -> dict:
    """How well a fitted model predicts a held-out log.

    ``y`` (n, k) measured, ``y_hat`` (n, k) simulated (NaN = no sample, skipped), ``sigma``
    (k,) the noise levels, ``channels`` the k names; ``angles`` (k,) which channels are angles
    (their difference is wrapped to (−π, π]). Per channel, with ``e = y − ŷ``:
    ``nrmse = ‖e‖ / ‖y − ȳ‖``, ``fit_percent = 100 (1 − nrmse)`` (MATLAB's ``compare``: 100 a
    perfect prediction, 0 no better than the mean, negative worse; None for a constant
    channel), ``chi2_per_sample = mean((e/σ)²)`` (1 for a prediction within the noise),
    ``rms = √mean(e²)`` (the channel's unit), ``samples``; overall ``chi2_per_sample``.

    Verdict: a channel fails when its χ²/N is both significant (χ² with N_c degrees of freedom,
    p < α/k; nothing was fitted to this log) and material (> :data:`MAX_VARIANCE_RATIO`), the
    size test of :func:`goodness_of_fit`. Its prediction error then exceeds the log's noise.
    """
    stats = _stats()
    channels = list(channels)
    k = len(channels)
    y = np.asarray(y, float).reshape(-1, k)
    yh = np.asarray(y_hat, float).reshape(-1, k)
    sig = np.broadcast_to(np.asarray(sigma, float), (k,))
    if y.shape != yh.shape:
        raise ValueError(f"y {y.shape} and y_hat {yh.shape} differ")
    ang = np.zeros(k, bool) if angles is None else np.asarray(angles, bool)
    e = y - yh
    e = np.where(ang, np.arctan2(np.sin(e), np.cos(e)), e)
    chans, failed = {}, []
    tot, n_tot = 0.0, 0
    a_test = alpha / max(k, 1)
    for c, name in enumerate(channels):
        ok = np.isfinite(e[:, c]) & np.isfinite(y[:, c])
        ec, yc = e[ok, c], y[ok, c]
        n = int(ok.sum())
        den = float(np.linalg.norm(yc - yc.mean())) if n else 0.0
        const = den <= 1e-12 * max(float(np.linalg.norm(yc)), 1e-300)
        nrmse = math.nan if const else float(np.linalg.norm(ec)) / den
        chi2 = float(np.sum((ec / sig[c]) ** 2))
        cpn = chi2 / n if n else math.nan
        p = float(stats.chi2_sf(chi2, n)) if n else math.nan
        passed = bool(n) and not (p < a_test and cpn > MAX_VARIANCE_RATIO)
        chans[name] = {"samples": n, "nrmse": _f(nrmse),
                       "fit_percent": _f(100.0 * (1.0 - nrmse)),
                       "chi2_per_sample": _f(cpn), "p_value": _f(p),
                       "rms": _f(math.sqrt(float(np.mean(ec**2)))) if n else None,
                       "passed": passed}
        if not passed:
            failed.append(name)
        tot += chi2
        n_tot += n
    return {"channels": chans, "chi2_per_sample": _f(tot / n_tot) if n_tot else None,
            "samples": n_tot, "passed": not failed, "failed_channels": failed,
            "criteria": f"a channel fails when χ²/N > {MAX_VARIANCE_RATIO} with p < α/k = "
                        f"{a_test:.3g} (χ² with N degrees of freedom): the prediction error "
                        "exceeds the noise"}
