"""Figures of an estimation run (:mod:`.run`), drawn from plain data.

* ``estimate.png`` — each estimated state against time: the estimate (line) with its ±2σ band
  (σ from the covariance's diagonal) and, when known, the truth (dashed): a consistent filter
  keeps the truth inside the band about 95 % of the time;
* ``error.png`` — with the truth, each state's error ``x̂ − x`` (angles wrapped) against its
  ±2σ band: the same check where the states' scales would hide the band;
* ``nis.png`` — per sensor, the normalised innovation squared ``νᵀ S⁻¹ ν`` of every update
  (dots; gated blocks as crosses) with the two-sided χ²(d) bounds of one sample at the run's
  level of each check (:func:`~.run.check_level`), and the mean NIS (line) with its band for
  that many updates
  (``χ²((1∓level)/2, N d) / N``): the consistency check on the innovations;
* ``nees.png`` — with the truth, the normalised estimation error squared
  ``(x̂ − x)ᵀ P⁻¹ (x̂ − x)`` per epoch, its χ²(n) bounds and the mean NEES with its band.

A figure that cannot be drawn is skipped and reported (:func:`write_plots`), never costing
the run's results. This module imports neither JAX nor the models: the command line's plot
workers draw these.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .._figures import draw_figures

__all__ = ["write_plots", "render", "figure_data"]


def figure_data(run) -> list[tuple[str, str, dict]]:
    """The figures of an :class:`~.run.EstimationRun`: ``(file, kind, data)`` with plain data
    (arrays, names, numbers) for :func:`render`."""
    from scipy.stats import chi2

    est = run.estimate
    level = float(run.checks.get("check_level", run.spec.level))
    lo_q, hi_q = (1 - level) / 2, (1 + level) / 2
    t = np.asarray(est.t, float)
    cov = np.asarray(est.cov, float)
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    out = [("estimate.png", "estimate",
            {"t": t, "mean": np.asarray(est.mean, float), "std": std,
             "truth": None if run.truth is None else np.asarray(run.truth, float),
             "names": list(run.names), "units": list(run.units), "method": run.spec.label})]
    if run.truth is not None:
        err = np.asarray(est.mean, float) - np.asarray(run.truth, float)
        for i in run.angles:
            err[:, i] = np.pi - np.mod(np.pi - err[:, i], 2 * np.pi)
        out.append(("error.png", "error",
                    {"t": t, "err": err, "std": std, "names": list(run.names),
                     "units": list(run.units), "method": run.spec.label}))
    sensors = []
    checks = run.checks.get("sensors") or {}
    for m in run.measurements:
        inn = est.innovations[m.name]
        nis = np.asarray(inn.nis, float)
        gated = np.asarray(inn.gated, bool)
        k, b = np.nonzero(np.isfinite(nis))
        d = int(inn.dof)
        c = checks.get(m.name) or {}
        sensors.append({"name": m.name, "t": t[k], "nis": nis[k, b], "gated": gated[k, b],
                        "dof": d, "bounds": [float(chi2.ppf(lo_q, d)), float(chi2.ppf(hi_q, d))],
                        "mean": c.get("mean_nis"), "band": c.get("band"),
                        "threshold": inn.threshold})
    out.append(("nis.png", "nis", {"sensors": sensors, "level": level}))
    nees = run.checks.get("nees")
    if run.truth is not None and nees is not None and nees.get("mean") is not None:
        n = len(run.names)
        out.append(("nees.png", "nees",
                    {"t": t, "nees": np.asarray(est.nees(run.truth), float), "dof": n,
                     "bounds": [float(chi2.ppf(lo_q, n)), float(chi2.ppf(hi_q, n))],
                     "mean": nees.get("mean"), "band": nees.get("band"), "level": level,
                     "effective": nees.get("effective")}))
    return out


def write_plots(run, folder: Path, failed: list | None = None, executor=None) -> list[str]:
    """Write the figures of ``run`` into ``folder``; returns the names of those written. With
    an ``executor`` (the command line's plot workers) they are drawn there. With a list
    ``failed``, a figure that cannot be drawn is skipped and ``"<file>: <error>"`` appended;
    without it, the first error is raised."""
    jobs = figure_data(run)
    return draw_figures(jobs, folder, render, failed=failed, executor=executor)


def render(kind: str, path: Path, data: dict) -> None:
    """Draw the figure ``kind`` (``estimate``, ``error``, ``nis``, ``nees``: module docstring) from
    :func:`figure_data`'s ``data`` and save it to ``path`` (a PNG, whole or not at all)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from .._files import atomic_write_bytes

    draw = {"estimate": _estimate, "error": _error, "nis": _nis, "nees": _nees}[kind]
    with np.errstate(all="ignore"):
        fig = draw(Figure, data)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _state_axes(Figure, n: int):
    """A figure with one axis per state (one column up to four states, else two), the
    axes in column order; those past ``n`` hidden."""
    cols = 1 if n <= 4 else 2
    rows = -(-n // cols)
    fig = Figure(figsize=(6.4 * cols, 1.9 * rows + 0.8), layout="constrained")
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel(order="F")
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes


def _estimate(Figure, d: dict):
    n = len(d["names"])
    fig, axes = _state_axes(Figure, n)
    t = d["t"]
    for i, ax in enumerate(axes[:n]):
        m, s = d["mean"][:, i], d["std"][:, i]
        ax.fill_between(t, m - 2 * s, m + 2 * s, color="C0", alpha=0.25, lw=0, label="±2σ")
        ax.plot(t, m, color="C0", lw=1.2, label="estimate")
        if d["truth"] is not None:
            ax.plot(t, d["truth"][:, i], color="k", lw=1.0, ls="--", label="truth")
        ax.set_ylabel(_label(d["names"][i], d["units"][i]), fontsize="small")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small", loc="best")
    for ax in axes:
        if ax.get_visible():
            ax.set_xlabel("t [s]")
    fig.suptitle(f"{d['method']}: estimate with ±2σ" + (" against the truth"
                                                         if d["truth"] is not None else ""))
    return fig


def _error(Figure, d: dict):
    n = len(d["names"])
    fig, axes = _state_axes(Figure, n)
    t = d["t"]
    for i, ax in enumerate(axes[:n]):
        e, s = d["err"][:, i], d["std"][:, i]
        ax.fill_between(t, -2 * s, 2 * s, color="C0", alpha=0.25, lw=0, label="±2σ")
        ax.plot(t, e, color="C3", lw=1.0, label="error")
        ax.axhline(0, color="0.5", lw=0.6)
        inside = float(np.mean(np.abs(e) <= 2 * s)) if t.size else float("nan")
        ax.set_ylabel(_label(d["names"][i], d["units"][i]), fontsize="small")
        ax.set_title(f"{100 * inside:.0f} % inside ±2σ", fontsize="small", loc="right")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small", loc="best")
    for ax in axes:
        if ax.get_visible():
            ax.set_xlabel("t [s]")
    fig.suptitle(f"{d['method']}: error (estimate − truth) and its ±2σ band")
    return fig


def _bands(ax, t0, t1, mean, band, color):
    if band is not None and all(b is not None for b in band):
        ax.axhspan(band[0], band[1], color=color, alpha=0.15, lw=0, label="band of the mean")
    if mean is not None:
        ax.plot([t0, t1], [mean, mean], color=color, lw=1.5, label=f"mean {mean:.3g}")


def _nis(Figure, d: dict):
    ss = d["sensors"]
    fig = Figure(figsize=(7.2, 2.3 * max(len(ss), 1) + 0.6), layout="constrained")
    axes = fig.subplots(max(len(ss), 1), 1, squeeze=False).ravel()
    pct = f"{100 * d['level']:.4g} %"
    for ax, s in zip(axes, ss):
        t, nis, g = s["t"], s["nis"], s["gated"]
        ax.plot(t[~g], nis[~g], ".", ms=3, color="C0", label="NIS")
        if g.any():
            ax.plot(t[g], nis[g], "x", ms=4, color="C3", label="gated")
        for b in s["bounds"]:
            ax.axhline(b, color="0.4", ls=":", lw=1)
        if s["threshold"] is not None:
            ax.axhline(s["threshold"], color="C3", ls="--", lw=1, label="gate")
        if t.size:
            _bands(ax, float(t[0]), float(t[-1]), s["mean"], s["band"], "C1")
        ax.set_yscale("log")
        ax.set_ylabel(f"{s['name']}: NIS (d = {s['dof']})", fontsize="small")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper right", ncol=2)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"normalised innovations squared; dotted: one sample's {pct} bounds")
    return fig


def _nees(Figure, d: dict):
    fig = Figure(figsize=(7.2, 3.2), layout="constrained")
    ax = fig.subplots()
    t, e = d["t"], d["nees"]
    ax.plot(t, e, lw=0.8, color="C0", label="NEES")
    for b in d["bounds"]:
        ax.axhline(b, color="0.4", ls=":", lw=1)
    if t.size:
        _bands(ax, float(t[0]), float(t[-1]), d["mean"], d["band"], "C1")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"NEES (n = {d['dof']})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="upper right")
    fig.suptitle(f"normalised estimation error squared; dotted: one epoch's "
                 f"{100 * d['level']:.4g} % bounds")
    return fig
