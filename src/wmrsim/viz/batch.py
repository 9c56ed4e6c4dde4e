"""Plots of batches and sweeps: fan charts, final poses with a covariance ellipse, histograms.

They take arrays (never run physics) and return a matplotlib Figure (or draw on ``ax``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_fan", "plot_final_poses", "plot_histograms", "covariance_ellipse"]

BANDS = ((5, 95), (25, 75))


def _fig(ax, size=(6.4, 4.8)):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(figsize=size, layout="constrained")
    return fig, ax


def plot_fan(t, paths, names=("x", "y"), mean=None, ax=None, n_lines: int = 20):
    """Fan chart: percentile bands (5–95 %, 25–75 %, median) of the path over time.

    ``t`` (n_t,) [s]; ``paths`` (n_robots, n_t, 2) positions [m] (NaN after a robot stopped);
    ``mean`` optional (n_t, 2) mean over all robots of the sweep (streamed). Left: x(t) and
    y(t) bands; right: a few sample paths in the plane with the median path.
    """
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    paths = np.asarray(paths, float)
    with np.errstate(all="ignore"):
        for j in range(2):
            a = axs[j]
            for (lo, hi), alpha in zip(BANDS, (0.25, 0.45)):
                if paths.shape[0]:
                    plo, phi = np.nanpercentile(paths[:, :, j], [lo, hi], axis=0)
                    a.fill_between(t, plo, phi, alpha=alpha, color="C0", lw=0,
                                   label=f"{lo}–{hi} %")
            if paths.shape[0]:
                a.plot(t, np.nanmedian(paths[:, :, j], axis=0), color="C0", label="median")
            if mean is not None:
                a.plot(t, mean[:, j], "k--", lw=1, label="mean (all robots)")
            a.set_xlabel("t [s]")
            a.set_ylabel(f"{names[j]} [m]")
            a.legend(loc="upper left", fontsize=8)
        a = axs[2]
        for p in paths[:n_lines]:
            a.plot(p[:, 0], p[:, 1], lw=0.5, alpha=0.5, color="C1")
        if paths.shape[0]:
            a.plot(np.nanmedian(paths[:, :, 0], axis=0), np.nanmedian(paths[:, :, 1], axis=0),
                   color="C0", label="median path")
            a.legend(loc="upper left", fontsize=8)
    a.set_xlabel(f"{names[0]} [m]")
    a.set_ylabel(f"{names[1]} [m]")
    a.set_aspect("equal", adjustable="datalim")
    fig.suptitle(f"paths of {paths.shape[0]} robots (percentile bands)")
    return fig


def covariance_ellipse(mean, cov, k: float = 2.0, n: int = 100) -> np.ndarray:
    """(n, 2) points of the ``k``-sigma ellipse of a 2-D Gaussian (mean (2,), cov (2, 2))."""
    w, v = np.linalg.eigh(np.asarray(cov, float))
    a = np.linspace(0, 2 * np.pi, n)
    circle = np.stack([np.cos(a), np.sin(a)], axis=1)
    return np.asarray(mean) + k * (circle * np.sqrt(np.maximum(w, 0))) @ v.T


def plot_final_poses(xy, names=("x", "y"), ax=None, max_points: int = 20000):
    """Final positions ``xy`` (n, 2) [m] with the mean and the 1σ, 2σ, 3σ covariance
    ellipses."""
    fig, ax = _fig(ax)
    xy = np.asarray(xy, float)
    ax.scatter(xy[:max_points, 0], xy[:max_points, 1], s=3, alpha=0.3, color="C0",
               label=f"final positions (n = {xy.shape[0]})")
    if xy.shape[0] > 2:
        m, c = xy.mean(axis=0), np.cov(xy.T)
        for k, ls in ((1, "-"), (2, "--"), (3, ":")):
            e = covariance_ellipse(m, c, k)
            ax.plot(e[:, 0], e[:, 1], "k", ls=ls, lw=1, label=f"{k}σ")
        ax.plot(*m, "r+", ms=12, label="mean")
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_histograms(values, names, units=None, bins: int = 40):
    """One histogram per column of ``values`` (n, k), titled by ``names`` with ``units``."""
    import matplotlib.pyplot as plt

    values = np.asarray(values, float)
    k = values.shape[1]
    cols = min(k, 3)
    rows = -(-k // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), layout="constrained",
                            squeeze=False)
    for j in range(rows * cols):
        a = axs.flat[j]
        if j >= k:
            a.set_visible(False)
            continue
        v = values[:, j]
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = float(v.min()), float(v.max())
            if hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi)):
                # every robot ends at the same value (to rounding): one bar, centred on it
                pad = 0.5 * max(1e-9, 1e-6 * abs(lo))
                a.hist(v, bins=1, range=(lo - pad, hi + pad), color="C0", alpha=0.8)
                a.set_title(f"all {v.size} robots: {lo:.6g}", fontsize=8)
            else:
                a.hist(v, bins=bins, color="C0", alpha=0.8)
        u = f" [{units[j]}]" if units and units[j] else ""
        a.set_xlabel(f"final {names[j]}{u}")
        a.set_ylabel("robots")
    return fig
