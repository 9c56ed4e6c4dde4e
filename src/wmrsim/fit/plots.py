"""Figures of a fit: measured against fitted, residuals, residual autocorrelation.

For each log ``e`` (files named ``<log>_...png``):

* ``<log>_fit.png`` — every measured channel against time, the measurement as dots and the
  fitted model as a line;
* ``<log>_residuals.png`` — the normalised residuals ``(ŷ − y)/σ`` per channel against time
  (white noise of unit variance when the model and σ are right);
* ``<log>_residual_acf.png`` — their sample autocorrelation ``ρ(k) = Σ_i r_i r_{i+k} /
  Σ_i r_i²`` for lags up to 50 samples, with the ``±1.96/√n`` band of white noise: bars far
  outside it mean structure the model does not explain (or correlated noise, which makes the
  intervals too narrow);
* ``<log>_path.png`` — when the log measures both ``x`` and ``y``: the measured x–y path
  (dots) against the fitted model's (line), equal axes, the start marked.

A figure that cannot be drawn is skipped and reported (:func:`write_plots`): ``fit`` keeps
``fit.json`` and ``fitted.toml``, lists the figure under ``figures_failed`` in ``fit.json``
with a warning, and the command exits 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._figures import draw_figures

__all__ = ["write_plots", "render", "autocorrelation"]


def autocorrelation(r: np.ndarray, max_lag: int) -> np.ndarray:
    """Sample autocorrelation ``ρ(0…max_lag)`` of a (n,) series (mean removed); ρ(0) = 1."""
    r = np.asarray(r, float)
    r = r[np.isfinite(r)]
    r = r - r.mean() if r.size else r
    den = float(np.sum(r * r))
    lags = min(max_lag, max(r.size - 1, 0))
    if den == 0:
        return np.zeros(lags + 1)
    return np.array([float(np.sum(r[: r.size - k] * r[k:])) / den for k in range(lags + 1)])


def _figures(channels) -> list[tuple[str, str]]:
    """The figures of one log, in the order they are written: ``(file suffix, kind of
    :func:`render`)``; the path figure only where the log measures both ``x`` and ``y``."""
    out = [("fit", "fit"), ("residuals", "residuals"), ("residual_acf", "acf")]
    if "x" in channels and "y" in channels:
        out.append(("path", "path"))
    return out


def write_plots(res, folder: Path, failed: list | None = None, executor=None) -> list[str]:
    """Write the figures of a :class:`~.run.FitResult` into ``folder``; returns the names of
    those written.

    Each figure is drawn and saved on its own (:func:`~wmrsim.viz.plots.save_figure` writes a
    file whole or not at all) by :func:`render` from plain data (times, measurements,
    predictions, σ, names and units): with an ``executor`` (the command line's plot workers,
    forked before JAX is imported) the figures are drawn there, in parallel, and this waits
    for them. With a list ``failed``, a figure that cannot be drawn — a log of magnitudes the
    axes cannot scale (x = 1e308), a fit whose predictions are not finite, a worker that
    died — is skipped and ``"<file>: <error>"`` appended to ``failed``, the other figures
    still written: the figures never cost the fit's result. Without it, the first error is
    raised."""
    model = res.scenario.model
    units = dict(zip(model.state_names, model.state_units))
    units.update(zip(model.derived_names, model.derived_units))
    jobs = []
    for e, pred in zip(res.experiments, res.estimate.predictions):
        data = {"name": e.name, "t": np.asarray(e.t, float), "y": np.asarray(e.y, float),
                "pred": np.asarray(pred, float), "sigma": np.asarray(e.sigma, float),
                "channels": list(e.channels), "units": units}
        for suffix, kind in _figures(e.channels):
            jobs.append((f"{e.name}_{suffix}.png", kind, data))
    return draw_figures(jobs, folder, render, failed=failed, executor=executor)


def render(kind: str, path: Path, data: dict) -> None:
    """Draw the fit figure ``kind`` (``fit``, ``residuals``, ``acf``, ``path``: module
    docstring) of one log and save it to ``path`` (a PNG, atomically). ``data``: ``name``,
    ``t`` (n,) [s], ``y`` and ``pred`` (n, k), ``sigma`` (k,), ``channels`` (k names),
    ``units`` (name → unit). Plain data only: the command line's plot workers draw these
    (this module imports neither JAX nor the models)."""
    from ..viz.plots import save_figure

    draw = {"fit": _fit_figure, "residuals": _residual_figure, "acf": _acf_figure,
            "path": _path_figure}[kind]
    with np.errstate(all="ignore"):
        save_figure(draw(data), path)


def _channel_axes(k: int, height: float):
    """A figure of ``k`` stacked axes, ``height`` inches each, as a list."""
    from ..viz.plots import new_figure

    fig, axes = new_figure(figsize=(7.0, height * k + 1.0), nrows=k)
    return fig, (axes if isinstance(axes, list) else [axes])


def _normalised(d: dict) -> np.ndarray:
    return (d["pred"] - d["y"]) / d["sigma"]


def _fit_figure(d: dict):
    from ..viz.plots import finish_figure

    fig, axes = _channel_axes(len(d["channels"]), 1.6)
    for j, (ax, ch) in enumerate(zip(axes, d["channels"])):
        ax.plot(d["t"], d["y"][:, j], ".", ms=2, color="0.5", label="measured")
        ax.plot(d["t"], d["pred"][:, j], "-", lw=1.2, color="C0", label="fitted")
        ax.set_ylabel(f"{ch} [{d['units'].get(ch, '')}]")
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    return finish_figure(fig, f"{d['name']} — measured and fitted")


def _residual_figure(d: dict):
    from ..viz.plots import finish_figure

    res_n = _normalised(d)
    fig, axes = _channel_axes(len(d["channels"]), 1.4)
    for j, (ax, ch) in enumerate(zip(axes, d["channels"])):
        ax.plot(d["t"], res_n[:, j], ".", ms=2, color="C3")
        ax.axhline(0, color="0.3", lw=0.8)
        ax.set_ylabel(f"{ch} / σ")
    axes[-1].set_xlabel("t [s]")
    return finish_figure(fig, f"{d['name']} — normalised residuals (ŷ − y)/σ")


def _acf_figure(d: dict):
    from ..viz.plots import finish_figure

    res_n = _normalised(d)
    fig, axes = _channel_axes(len(d["channels"]), 1.4)
    for j, (ax, ch) in enumerate(zip(axes, d["channels"])):
        rho = autocorrelation(res_n[:, j], 50)
        band = 1.96 / np.sqrt(max(np.isfinite(res_n[:, j]).sum(), 1))
        ax.bar(np.arange(rho.size), rho, width=0.6, color="C2")
        ax.axhspan(-band, band, color="0.85", zorder=0)
        ax.set_ylabel(f"ρ({ch})")
    axes[-1].set_xlabel("lag [samples]")
    return finish_figure(fig, f"{d['name']} — residual autocorrelation (band: white noise, "
                         "95 %)")


def _path_figure(d: dict):
    from ..viz.plots import finish_figure, new_figure

    ix, iy = d["channels"].index("x"), d["channels"].index("y")
    y, pred, units = d["y"], d["pred"], d["units"]
    fig, ax = new_figure(figsize=(6.0, 6.0))
    ax = ax[0] if isinstance(ax, list) else ax
    ax.plot(y[:, ix], y[:, iy], ".", ms=2, color="0.5", label="measured")
    ax.plot(pred[:, ix], pred[:, iy], "-", lw=1.2, color="C0", label="fitted")
    ax.plot(y[:1, ix], y[:1, iy], "o", color="C3", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x [{units.get('x', '')}]")
    ax.set_ylabel(f"y [{units.get('y', '')}]")
    ax.legend(loc="best", fontsize="small")
    return finish_figure(fig, f"{d['name']} — measured and fitted path")
