"""Plots of batches and sweeps: fan charts, final poses with a covariance ellipse, histograms,
event times.

They take arrays (never run physics) and return a matplotlib Figure (or draw on ``ax``).
Every figure has a title (``title``, or a default naming the quantity), axis labels with the
quantity and its unit, and legends outside the data (right of the axes).

Conventions (docs/batch.md, "Figures"):

* Fan chart: percentile bands and the median at time t are over the kept robots *still
  running* at t, drawn only while at least :data:`MIN_BAND_ROBOTS` of them run (all of them
  when fewer were kept); the streamed mean over all robots is drawn only while every robot
  that did not fail is still running (after that it would be a mean of survivors); the time
  the first robot stopped is marked, and a panel shows the number of robots running.
* x–y panels keep equal scales unless the narrow direction's spread is under
  :data:`MIN_ASPECT_RATIO` of the wide one; then each axis is scaled to its own data and the
  panel's title says "not to scale" with both spans.
"""

from __future__ import annotations

import warnings

import numpy as np

from .plots import legend_outside

__all__ = ["plot_fan", "plot_final_poses", "plot_histograms", "plot_event_times",
           "covariance_ellipse", "plane_limits", "BANDS", "MIN_BAND_ROBOTS",
           "MIN_ASPECT_RATIO"]

BANDS = ((5, 95), (25, 75))
#: Fewest running kept robots at a time for the percentile bands and median to be drawn.
MIN_BAND_ROBOTS = 10
#: Narrow/wide spread ratio under which an x–y panel drops equal scales.
MIN_ASPECT_RATIO = 0.1


def _fig(ax, size=(6.4, 4.8)):
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax.figure, ax, False
    fig, ax = plt.subplots(figsize=size, layout="constrained")
    return fig, ax, True


def _bins(n: int, most: int) -> int:
    """Histogram bins for n values: 2√n, at least 5, at most ``most``."""
    return int(min(most, max(5, round(2 * np.sqrt(n)))))


def plane_limits(ax, xs, ys, names=("x", "y"), unit: str = "m",
                 min_ratio: float = MIN_ASPECT_RATIO) -> str | None:
    """Scale an x–y panel for points ``xs``, ``ys`` (any shape, NaN ignored) [``unit``].

    Equal aspect (``adjustable="datalim"``) when the narrow spread (max − min) is at least
    ``min_ratio`` × the wide spread; otherwise each axis gets its own data range (padded 5 %
    each side; a zero spread gets ± ``min_ratio``/2 × the wide spread) and the returned note
    ("not to scale: ...") says so — the caller puts it in the title. Returns None when equal.
    """
    x = np.asarray(xs, float).ravel()
    y = np.asarray(ys, float).ravel()
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size == 0:
        ax.set_aspect("equal", adjustable="datalim")
        return None
    spans = np.array([np.ptp(x), np.ptp(y)])
    wide = float(spans.max())
    if wide == 0.0 or spans.min() >= min_ratio * wide:
        ax.set_aspect("equal", adjustable="datalim")
        return None
    for v, span, setter in ((x, spans[0], ax.set_xlim), (y, spans[1], ax.set_ylim)):
        c = 0.5 * (float(v.min()) + float(v.max()))
        half = 0.55 * span if span > 0 else 0.5 * min_ratio * wide
        setter(c - half, c + half)
    ax.set_aspect("auto")
    j = int(np.argmin(spans))
    return (f"not to scale: {names[j]} spans {spans[j]:.3g} {unit}, "
            f"{names[1 - j]} {spans[1 - j]:.3g} {unit}")


def plot_fan(t, paths, names=("x", "y"), mean=None, ax=None, n_lines: int = 20, *,
             mean_count=None, n_mean: int | None = None, running=None,
             n_robots: int | None = None, t_first_stop: float | None = None,
             title: str | None = None, reference=None, reference_label: str = "reference"):
    """Fan chart of a batch's paths (module docstring: what is drawn while robots stop).

    ``t`` (n_t,) [s]; ``paths`` (n_kept, n_t, 2) positions [m], NaN or inf after a robot stopped;
    ``mean`` optional (n_t, 2) streamed mean over the robots that did not fail, with
    ``mean_count`` (n_t,) the number of robots averaged at each sample and ``n_mean`` their
    total (the mean is drawn where ``mean_count == n_mean``; without them, everywhere);
    ``running`` (n_t,) robots still running at each sample out of ``n_robots`` (default: the
    kept ones); ``t_first_stop`` [s]: when the first robot stopped (event or failure);
    ``reference`` (n_t, 2) optional: a closed loop's reference position at the times ``t``
    [m], drawn dashed in every panel (``reference_label`` its legend).

    Panels: x(t) and y(t) with 5–95 %, 25–75 % bands and median; robots running over t; the
    first ``n_lines`` paths in the plane with the median path (:func:`plane_limits`).
    """
    import matplotlib.pyplot as plt

    paths = np.asarray(paths, float)
    paths = np.where(np.isfinite(paths), paths, np.nan)     # a stopped robot's inf samples
    t = np.asarray(t, float)
    kept = paths.shape[0]
    ref = None
    if reference is not None:
        ref = np.asarray(reference, float).reshape(-1, 2)
        ref = np.where(np.isfinite(ref), ref, np.nan)
    fig, axs = plt.subplots(2, 2, figsize=(13, 8), layout="constrained")
    alive = np.sum(np.all(np.isfinite(paths), axis=2), axis=0) if kept else np.zeros(t.size)
    band_ok = (alive >= min(MIN_BAND_ROBOTS, kept)) & (alive > 0)
    some_stopped = bool(kept) and bool(np.any(alive < kept))
    of = " of running robots" if some_stopped else ""
    if running is None:
        running, n_robots = alive, kept
    n_robots = int(n_robots if n_robots is not None else kept)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # samples where no kept robot runs any more: NaN on purpose, not a warning
        warnings.filterwarnings("ignore", "All-NaN", RuntimeWarning)
        for j in range(2):
            a = axs[0, j]
            if kept:
                for (lo, hi), alpha in zip(BANDS, (0.25, 0.45)):
                    plo, phi = np.nanpercentile(paths[:, :, j], [lo, hi], axis=0)
                    a.fill_between(t, np.where(band_ok, plo, np.nan),
                                   np.where(band_ok, phi, np.nan), alpha=alpha, color="C0",
                                   lw=0, label=f"{lo}–{hi} %{of}")
                med = np.where(band_ok, np.nanmedian(paths[:, :, j], axis=0), np.nan)
                a.plot(t, med, color="C0", label=f"median{of}")
            if mean is not None:
                m = np.asarray(mean, float)[:, j]
                if mean_count is not None and n_mean:
                    whole = np.asarray(mean_count) == n_mean
                    lbl = (f"mean of all {n_mean} robots"
                           + (" (while all run)" if not np.all(whole) else ""))
                    m = np.where(whole, m, np.nan)
                else:
                    lbl = "mean"
                a.plot(t, m, "k--", lw=1, label=lbl)
            if ref is not None:
                a.plot(t, ref[:, j], "--", color="C2", lw=1.2, label=reference_label)
            a.set_xlabel("t [s]")
            a.set_ylabel(f"{names[j]} [m]")
            a.set_title(f"{names[j]}(t)", fontsize=10)
        a = axs[1, 0]
        a.step(t, np.asarray(running), where="post", color="C2", label="robots running")
        a.set_ylim(0, max(n_robots, 1) * 1.05)
        a.set_xlabel("t [s]")
        a.set_ylabel("robots running")
        a.set_title(f"robots still running (of {n_robots})" if t_first_stop is not None
                    else f"all {n_robots} robots ran to the end", fontsize=10)
        if t_first_stop is not None:
            for a in (axs[0, 0], axs[0, 1], axs[1, 0]):
                a.axvline(t_first_stop, color="0.4", ls=":", lw=1,
                          label=f"first robot stopped (t = {t_first_stop:.3g} s)")
        for a in (axs[0, 0], axs[0, 1], axs[1, 0]):
            legend_outside(a, fontsize=8)
        a = axs[1, 1]
        for i, p in enumerate(paths[:n_lines]):
            a.plot(p[:, 0], p[:, 1], lw=0.5, alpha=0.5, color="C1",
                   label=f"{min(n_lines, kept)} sample paths" if i == 0 else None)
        if kept:
            a.plot(np.nanmedian(paths[:, :, 0], axis=0), np.nanmedian(paths[:, :, 1], axis=0),
                   color="C0", label=f"median path{of}")
        if ref is not None:
            a.plot(ref[:, 0], ref[:, 1], "--", color="C2", lw=1.2, label=reference_label)
    a.set_xlabel(f"{names[0]} [m]")
    a.set_ylabel(f"{names[1]} [m]")
    px_, py_ = paths[:, :, 0], paths[:, :, 1]
    if ref is not None:         # the limits take the reference in too
        px_ = np.concatenate([px_, ref[None, :, 0]]) if px_.size else ref[None, :, 0]
        py_ = np.concatenate([py_, ref[None, :, 1]]) if py_.size else ref[None, :, 1]
    note = plane_limits(a, px_, py_, names)
    a.set_title("paths in the plane" + (f"\n({note})" if note else ""), fontsize=10)
    legend_outside(a, fontsize=8)
    fig.suptitle(title or f"paths of {kept} robots (percentile bands)")
    return fig


def covariance_ellipse(mean, cov, k: float = 2.0, n: int = 100) -> np.ndarray:
    """(n, 2) points of the ``k``-sigma ellipse of a 2-D Gaussian (mean (2,), cov (2, 2))."""
    w, v = np.linalg.eigh(np.asarray(cov, float))
    a = np.linspace(0, 2 * np.pi, n)
    circle = np.stack([np.cos(a), np.sin(a)], axis=1)
    return np.asarray(mean) + k * (circle * np.sqrt(np.maximum(w, 0))) @ v.T


def plot_final_poses(xy, names=("x", "y"), ax=None, max_points: int = 20000,
                     title: str | None = None, stopped=None):
    """Final positions ``xy`` (n, 2) [m] with the mean and the 1σ, 2σ, 3σ covariance
    ellipses (of all n); scaled by :func:`plane_limits` (the note, if any, goes in the title).
    ``stopped`` optional (n,) bool: robots an event stopped, whose position is where they
    stopped — drawn in another colour."""
    fig, ax, own = _fig(ax, (7.5, 5.2))
    xy = np.asarray(xy, float).reshape(-1, 2)
    ev = np.zeros(xy.shape[0], bool) if stopped is None else np.asarray(stopped, bool)
    shown = np.arange(xy.shape[0]) < max_points
    for mask, color, what in ((~ev, "C0", "final positions"),
                              (ev, "C3", "where an event stopped them")):
        if mask.any() or what == "final positions":
            if ev.any() and what == "final positions":
                what = "ran to the end"
            ax.scatter(xy[mask & shown, 0], xy[mask & shown, 1], s=3, alpha=0.3, color=color,
                       label=f"{what} (n = {int(mask.sum())})")
    if xy.shape[0] > 2:
        m, c = xy.mean(axis=0), np.cov(xy.T)
        for k, ls in ((1, "-"), (2, "--"), (3, ":")):
            e = covariance_ellipse(m, c, k)
            ax.plot(e[:, 0], e[:, 1], "k", ls=ls, lw=1, label=f"{k}σ")
        ax.plot(*m, "r+", ms=12, label="mean")
    ax.set_xlabel(f"final {names[0]} [m]")
    ax.set_ylabel(f"final {names[1]} [m]")
    note = plane_limits(ax, xy[:, 0], xy[:, 1], names)
    head = title or f"final positions of {xy.shape[0]} robots"
    if own:
        fig.suptitle(head)
        if note:
            ax.set_title(note, fontsize=9)
    else:
        ax.set_title(head + (f"\n({note})" if note else ""), fontsize=10)
    legend_outside(ax, fontsize=8)
    return fig


def plot_histograms(values, names, units=None, bins: int = 40, *, what: str = "final",
                    title: str | None = None):
    """One histogram per column of ``values`` (n, k): x label ``"<what> <name> [unit]"``,
    y label "robots"; the figure titled ``title`` (default: "<what> values of n robots")."""
    import matplotlib.pyplot as plt

    values = np.asarray(values, float)
    k = values.shape[1]
    cols = max(1, min(k, 3))
    rows = max(1, -(-k // cols))
    fig, axs = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows + 0.4),
                            layout="constrained", squeeze=False)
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
                a.hist(v, bins=_bins(v.size, bins), color="C0", alpha=0.8)
        u = f" [{units[j]}]" if units and units[j] else ""
        a.set_xlabel(f"{what} {names[j]}{u}")
        a.set_ylabel("robots")
    fig.suptitle(title or f"{what} values of {values.shape[0]} robots")
    return fig


def plot_event_times(times: dict, n_robots: int, bins: int = 40, title: str | None = None):
    """Histograms of event times: ``times`` maps an event name to the (m,) times [s] of the
    robots that event stopped, out of ``n_robots``; one panel per event, titled with its
    count."""
    import matplotlib.pyplot as plt

    kinds = list(times)
    k = max(1, len(kinds))
    fig, axs = plt.subplots(1, k, figsize=(max(8.0, 5.2 * k), 4.0), layout="constrained",
                            squeeze=False)
    for a, name in zip(axs.flat, kinds):
        v = np.asarray(times[name], float)
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = float(v.min()), float(v.max())
            rng = (lo - 0.5, hi + 0.5) if hi - lo <= 1e-12 * max(1.0, abs(lo)) else None
            a.hist(v, bins=_bins(v.size, bins) if rng is None else 1, range=rng, color="C3",
                   alpha=0.8)
        a.set_title(f"{name}: {v.size} of {n_robots} robots", fontsize=10)
        a.set_xlabel(f"time of the {name} event [s]")
        a.set_ylabel("robots")
    if not kinds:
        a = axs.flat[0]
        a.set_title("no event", fontsize=10)
        a.set_xlabel("time of the event [s]")
        a.set_ylabel("robots")
    fig.suptitle(title or f"event times of {n_robots} robots")
    return fig
