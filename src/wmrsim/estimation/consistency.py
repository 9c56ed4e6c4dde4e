"""Is a filter consistent? Its NIS, NEES and innovation whiteness against their χ² bands.

For a filter whose model is right, each used block's normalised innovation squared ``NIS =
νᵀ S⁻¹ ν`` is χ²_d-distributed, and the innovations are white (independent in time), so the
mean of N of them lies in the two-sided band

    [χ²_{Nd}⁻¹((1 − level)/2) / N,  χ²_{Nd}⁻¹((1 + level)/2) / N]

with probability ``level``. With the truth known, the normalised estimation error squared
``NEES = eᵀ P⁻¹ e`` (e = x − x̂, angles wrapped) is χ²_n at each epoch; over K epochs of one run
its mean gets the same band with ``N = K``, ``d = n`` — a looser check, as a run's errors are
correlated in time (a Monte-Carlo average over independent runs at each epoch is the strict
one: :func:`chi2_band` with N = runs). Whiteness: the normalised innovations ``z = ν_i /
√S_ii`` of each component, in time order, have autocorrelations ``ρ_l`` (lags 1..10) within
``±z_{(1+level)/2} / √N`` each with probability ``level``, and their Ljung–Box statistic ``Q =
N (N + 2) Σ_l ρ_l² / (N − l)`` is below ``χ²_L⁻¹(level')`` (``level' = 1 − (1 − level)/d``,
one test per component) — the verdict on whiteness.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .result import Estimate

__all__ = ["consistency", "chi2_band", "whiteness"]

#: The lags of the whiteness test.
LAGS = 10


def chi2_band(n: int, dof: int, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean of ``n`` independent χ²_dof variables:
    ``(χ²_{n·dof}⁻¹((1 − level)/2) / n, χ²_{n·dof}⁻¹((1 + level)/2) / n)``."""
    from scipy.stats import chi2

    return (float(chi2.ppf((1 - level) / 2, n * dof) / n),
            float(chi2.ppf((1 + level) / 2, n * dof) / n))


def whiteness(z: np.ndarray, level: float = 0.95, lags: int = LAGS) -> dict:
    """The whiteness test of normalised innovations ``z`` (N, d) in time order (module
    docstring): ``rho`` (d, lags), ``bound`` the ±bound of each ρ, ``outside`` how many ρ are
    beyond it, ``ljung_box`` (d,), ``limit`` its χ² limit, ``white``: every component's Q
    below the limit. Fewer than ``2 lags`` samples: ``white`` None (no test)."""
    from scipy.stats import chi2, norm

    z = np.asarray(z, dtype=float)
    N, d = z.shape
    if N < 2 * lags:
        return {"samples": N, "white": None}
    zc = z - z.mean(axis=0)
    den = np.sum(zc**2, axis=0)
    rho = np.array([[np.sum(zc[:-lag, i] * zc[lag:, i]) / den[i] for lag in range(1, lags + 1)]
                    for i in range(d)])
    bound = float(norm.ppf((1 + level) / 2) / math.sqrt(N))
    q = N * (N + 2) * np.sum(rho**2 / (N - np.arange(1, lags + 1)), axis=1)
    limit = float(chi2.ppf(1 - (1 - level) / d, lags))
    return {"samples": N, "lags": list(range(1, lags + 1)), "rho": rho.tolist(),
            "bound": bound, "outside": int(np.sum(np.abs(rho) > bound)),
            "ljung_box": q.tolist(), "limit": limit, "white": bool(np.all(q <= limit))}


def consistency(est: Estimate, truth=None, level: float = 0.95) -> dict:
    """The consistency checks of ``est`` (module docstring): per measurement ``updates``,
    ``mean_nis``, its ``band``, ``inside``, ``gated`` (count), ``threshold`` and
    ``whiteness``; with ``truth`` (K, n) the true states at the epochs, ``nees``: its
    ``mean``, ``band``, ``inside``. ``consistent``: every check made was passed, and at least
    one was made (a measurement with no update makes none and is reported so)."""
    if not (isinstance(level, float) and 0 < level < 1):
        raise InputError(f"expected a confidence level in (0, 1), got {level!r}", "level")
    out: dict = {"level": level, "sensors": {}}
    verdicts = []
    for name, inn in est.innovations.items():
        used = np.asarray(inn.used, dtype=bool)
        N = int(used.sum())
        rep = {"updates": N, "dof": inn.dof, "gated": int(np.sum(inn.gated)),
               "threshold": inn.threshold}
        if N == 0:
            rep.update(mean_nis=None, band=None, inside=None, whiteness={"white": None})
        else:
            mean = float(np.mean(inn.nis[used]))
            lo, hi = chi2_band(N, inn.dof, level)
            rep.update(mean_nis=mean, band=[lo, hi], inside=bool(lo <= mean <= hi))
            verdicts.append(rep["inside"])
            if inn.S is not None:
                sd = np.sqrt(np.diagonal(inn.S, axis1=-2, axis2=-1))
                z = (inn.nu / sd)[used]                       # (N, d), time order
                rep["whiteness"] = whiteness(z, level)
                if rep["whiteness"]["white"] is not None:
                    verdicts.append(rep["whiteness"]["white"])
        out["sensors"][name] = rep
    if truth is not None:
        nees = est.nees(truth)
        ok = np.isfinite(nees)
        K, n = int(ok.sum()), int(np.asarray(truth).shape[1])
        lo, hi = chi2_band(K, n, level)
        mean = float(np.mean(nees[ok]))
        out["nees"] = {"epochs": K, "dof": n, "mean": mean, "band": [lo, hi],
                       "inside": bool(lo <= mean <= hi)}
        verdicts.append(out["nees"]["inside"])
    out["consistent"] = bool(verdicts) and all(verdicts)
    return out
