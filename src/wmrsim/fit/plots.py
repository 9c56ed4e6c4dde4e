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

__all__ = ["write_plots", "autocorrelation"]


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


def write_plots(res, folder: Path, failed: list | None = None) -> list[str]:
    """Write the figures of a :class:`~.run.FitResult` into ``folder``; returns the names of
    those written.

    Each figure is drawn and saved on its own (:func:`~wmrsim.viz.plots.save_figure` writes a
    file whole or not at all). With a list ``failed``, a figure that cannot be drawn — a log
    of magnitudes the axes cannot scale (x = 1e308), a fit whose predictions are not finite —
    is skipped and ``"<file>: <error>"`` appended to ``failed``, the other figures still
    written: the figures never cost the fit's result. Without it, the first error is
    raised."""
    from ..viz.plots import finish_figure, new_figure, save_figure

    model = res.scenario.model
    units = dict(zip(model.state_names, model.state_units))
    units.update(zip(model.derived_names, model.derived_units))
    files = []

    def channel_axes(k: int, height: float):
        """A figure of ``k`` stacked axes, ``height`` inches each, as a list."""
        fig, axes = new_figure(figsize=(7.0, height * k + 1.0), nrows=k)
        return fig, (axes if isinstance(axes, list) else [axes])

    def draw(fname: str, make) -> None:
        try:
            with np.errstate(all="ignore"):
                fig = make()
                save_figure(fig, folder / fname)
        except Exception as e:                  # matplotlib's own errors, an overflow …
            if failed is None:
                raise
            text = (str(e).strip().splitlines() or [""])[0][:200]
            failed.append(f"{fname}: {type(e).__name__}" + (f": {text}" if text else ""))
            return
        files.append(fname)

    for e, pred in zip(res.experiments, res.estimate.predictions):
        k = len(e.channels)
        with np.errstate(all="ignore"):
            res_n = (np.asarray(pred, float) - e.y) / e.sigma

        def fit_fig(e=e, pred=pred, k=k):
            fig, axes = channel_axes(k, 1.6)
            for j, (ax, ch) in enumerate(zip(axes, e.channels)):
                ax.plot(e.t, e.y[:, j], ".", ms=2, color="0.5", label="measured")
                ax.plot(e.t, pred[:, j], "-", lw=1.2, color="C0", label="fitted")
                ax.set_ylabel(f"{ch} [{units.get(ch, '')}]")
            axes[0].legend(loc="best", fontsize="small")
            axes[-1].set_xlabel("t [s]")
            return finish_figure(fig, f"{e.name} — measured and fitted")

        def residual_fig(e=e, res_n=res_n, k=k):
            fig, axes = channel_axes(k, 1.4)
            for j, (ax, ch) in enumerate(zip(axes, e.channels)):
                ax.plot(e.t, res_n[:, j], ".", ms=2, color="C3")
                ax.axhline(0, color="0.3", lw=0.8)
                ax.set_ylabel(f"{ch} / σ")
            axes[-1].set_xlabel("t [s]")
            return finish_figure(fig, f"{e.name} — normalised residuals (ŷ − y)/σ")

        def acf_fig(e=e, res_n=res_n, k=k):
            fig, axes = channel_axes(k, 1.4)
            for j, (ax, ch) in enumerate(zip(axes, e.channels)):
                rho = autocorrelation(res_n[:, j], 50)
                band = 1.96 / np.sqrt(max(np.isfinite(res_n[:, j]).sum(), 1))
                ax.bar(np.arange(rho.size), rho, width=0.6, color="C2")
                ax.axhspan(-band, band, color="0.85", zorder=0)
                ax.set_ylabel(f"ρ({ch})")
            axes[-1].set_xlabel("lag [samples]")
            return finish_figure(fig, f"{e.name} — residual autocorrelation (band: white "
                                 "noise, 95 %)")

        def path_fig(e=e, pred=pred):
            ix, iy = e.channels.index("x"), e.channels.index("y")
            fig, ax = new_figure(figsize=(6.0, 6.0))
            ax = ax[0] if isinstance(ax, list) else ax
            ax.plot(e.y[:, ix], e.y[:, iy], ".", ms=2, color="0.5", label="measured")
            ax.plot(pred[:, ix], pred[:, iy], "-", lw=1.2, color="C0", label="fitted")
            ax.plot(e.y[:1, ix], e.y[:1, iy], "o", color="C3", ms=5, label="start")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"x [{units.get('x', '')}]")
            ax.set_ylabel(f"y [{units.get('y', '')}]")
            ax.legend(loc="best", fontsize="small")
            return finish_figure(fig, f"{e.name} — measured and fitted path")

        draw(f"{e.name}_fit.png", fit_fig)
        draw(f"{e.name}_residuals.png", residual_fig)
        draw(f"{e.name}_residual_acf.png", acf_fig)
        if "x" in e.channels and "y" in e.channels:
            draw(f"{e.name}_path.png", path_fig)
    return files
