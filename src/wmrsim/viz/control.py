"""The closed-loop figure: tracking errors, and each input as commanded and applied with its
limits (draws from a trajectory; never runs physics)."""

from __future__ import annotations

import numpy as np

from .plots import finish_figure, legend_outside, new_figure

__all__ = ["figure_control"]


def figure_control(traj, model, params, *, title: str | None = None, look=None):
    """Rows: the cross-track and along-track errors [m]; the heading error [rad]; one row
    per plant input with ``<input>_cmd`` (dashed), the input as applied (solid) and the limits
    ``params.u_min`` / ``u_max`` (dotted, where finite). ``traj``: the loop's trajectory, raw
    or as a run writes it (:func:`~wmrsim.control.closed_loop.output_trajectory`);
    ``model``: the :class:`~wmrsim.control.ClosedLoop`; returns a matplotlib ``Figure``."""
    from ..control.closed_loop import output_trajectory

    traj = output_trajectory(traj)
    ins = tuple(model.plant.input_names)
    units = tuple(model.plant.input_units)
    fig, axes = new_figure(figsize=(7.0, 2.0 * (2 + len(ins)) + 0.6), nrows=2 + len(ins))
    t = np.asarray(traj.t, float)
    ax = axes[0]
    ax.plot(t, traj["e_cross"], label="e_cross")
    ax.plot(t, traj["e_along"], label="e_along")
    ax.set_ylabel("error [m]")
    legend_outside(ax)
    axes[1].plot(t, traj["e_heading"], label="e_heading", color="C2")
    axes[1].set_ylabel("heading error [rad]")
    legend_outside(axes[1])
    lo = np.broadcast_to(np.asarray(params.u_min, float), (len(ins),))
    hi = np.broadcast_to(np.asarray(params.u_max, float), (len(ins),))
    for i, (n, u) in enumerate(zip(ins, units)):
        a = axes[2 + i]
        a.plot(t, traj[f"{n}_cmd"], "--", color="C0", lw=1, label=f"{n} commanded")
        a.plot(t, traj[n], color="C1", lw=1.5, label=f"{n} applied")
        finite = [b for b in (lo[i], hi[i]) if np.isfinite(b)]
        for j, b in enumerate(finite):
            a.axhline(b, color="k", ls=":", lw=1, label="limits" if j == 0 else None)
        a.set_ylabel(f"{n} [{u}]")
        legend_outside(a)
    for a in axes:
        a.grid(True, alpha=0.4)
    axes[-1].set_xlabel("t [s]")
    finish_figure(fig, None if title is None else f"{title} — tracking errors and inputs")
    return fig
