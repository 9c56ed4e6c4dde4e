"""Simulation results: :class:`Trajectory` with labelled columns, and its data files.

A trajectory holds samples at times ``t`` (n,) of the states ``x`` (n, n_x), inputs ``u``
(n, n_u) and derived quantities ``derived`` (n, n_d), with one name and unit per column,
solver statistics, a status (``"success"``, ``"event"`` or ``"failed"``) and a message.
Plotting and animation take a Trajectory and never run physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import write_csv
from .outcome import STATUSES

__all__ = ["Trajectory", "STATUSES"]


@dataclass(frozen=True)
class Trajectory:
    """Sampled result of :func:`wmrsim.simulate`.

    Attributes
    ----------
    t: (n,) times [s].
    x: (n, n_x) states; columns named by ``state_names`` with ``state_units``.
    u: (n, n_u) inputs evaluated at ``t``.
    derived: (n, n_d) derived quantities (e.g. twist, wheel speeds).
    model: the registry name of the robot's model (``model.plant.name``: a closed loop's is its
        plant's); ``params``: its parameter values (plain floats/lists).
    stats: solver statistics (``num_steps``, ``num_accepted_steps``, ``num_rejected_steps``,
        ``num_rhs_evals``, ``solver``, ``rtol``, ``atol``).
    status: ``"success"``, ``"event"`` (stopped by an event, a valid outcome) or ``"failed"``.
    message: human-readable outcome.
    events: model events that ended the run, each ``{"name", "t", "state"}``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    derived: np.ndarray
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    derived_names: tuple[str, ...] = ()
    derived_units: tuple[str, ...] = ()
    model: str = ""
    params: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    status: str = "success"
    message: str = ""
    events: tuple = ()

    def _lines(self) -> list[tuple[str, str]]:
        n = int(self.t.shape[0])
        rng = f"[{self.t[0]:.6g}, {self.t[-1]:.6g}] s" if n else "(no samples)"
        steps = self.stats.get("num_steps")
        return [("model", self.model or "?"), ("status", self.status),
                ("samples", f"{n} samples, t in {rng}"),
                ("states", ", ".join(self.state_names)),
                ("inputs", ", ".join(self.input_names) or "(none)"),
                ("derived", f"{len(self.derived_names)} columns"),
                ("steps", f"{steps} steps ({self.stats.get('solver', '?')})"
                 if steps is not None else "? steps")]

    def __repr__(self) -> str:
        """A few lines: model, status, samples and time range, names, solver steps (never
        the arrays; they are :attr:`t`, :attr:`x`, :attr:`u`, :attr:`derived`)."""
        d = dict(self._lines())
        head = f"<Trajectory {d['model']}: {d['status']}, {d['samples']}, {d['steps']}>"
        return (f"{head}\n  states: {d['states']}\n  inputs: {d['inputs']}"
                + (f"\n  message: {_cut(self.message)}" if self.status != "success" else ""))

    def _repr_html_(self) -> str:
        """Jupyter's view: a small summary table and, when the state has ``x`` and ``y``
        and matplotlib is installed, a PNG of the path."""
        rows = self._lines()
        if self.status != "success":
            rows.append(("message", _cut(self.message, 200)))
        img = ""
        if "x" in self.state_names and "y" in self.state_names:
            img = _path_png(self["x"], self["y"])
        return _html_table("Trajectory", rows, img)

    @property
    def ok(self) -> bool:
        """True unless the simulation failed."""
        return self.status != "failed"

    @property
    def names(self) -> tuple[str, ...]:
        """All column names after ``t``: states, inputs, derived."""
        return self.state_names + self.input_names + self.derived_names

    @property
    def units(self) -> tuple[str, ...]:
        return self.state_units + self.input_units + self.derived_units

    def unit(self, name: str) -> str:
        """Unit of a column by name."""
        if name == "t":
            return "s"
        return dict(zip(self.names, self.units))[name]

    def __getitem__(self, name: str) -> np.ndarray:
        """Column by name, e.g. ``traj["x"]``, ``traj["t"]``, ``traj["omega"]``."""
        if name == "t":
            return self.t
        for names, arr in ((self.state_names, self.x), (self.input_names, self.u),
                           (self.derived_names, self.derived)):
            if name in names:
                return arr[..., names.index(name)]
        raise KeyError(f"no column {name!r}; columns: t, {', '.join(self.names)}")

    def table(self) -> np.ndarray:
        """(n, 1 + n_x + n_u + n_d) array: ``t`` then every column of :attr:`names`."""
        return np.column_stack([self.t, self.x, self.u, self.derived])

    def to_csv(self, path: str | Path) -> None:
        """Write ``trajectory.csv`` atomically: header ``t,<names>``, one row per sample."""
        write_csv(path, ("t",) + self.names, self.table())

    def to_pandas(self):
        """The samples as a :class:`pandas.DataFrame` indexed by ``t`` [s] (n rows), one
        column per state, input and derived quantity (:attr:`names`, in that order); the unit
        of every column (and of ``t``) is in ``df.attrs["units"]``, and model, status,
        message and params in ``df.attrs``. The values are copies of :attr:`x`, :attr:`u`,
        :attr:`derived`.

        Needs pandas (``pip install wmrsim[tables]``); raises ImportError naming that extra
        when it is missing.
        """
        pd = _need("pandas")
        df = pd.DataFrame(np.column_stack([self.x, self.u, self.derived]),
                          index=pd.Index(np.asarray(self.t, float), name="t"),
                          columns=list(self.names))
        df.attrs["units"] = {"t": "s"} | dict(zip(self.names, self.units))
        df.attrs.update(model=self.model, status=self.status, message=self.message,
                        params=dict(self.params))
        return df

    def summary(self) -> dict:
        """JSON-ready description: model, status, message, stats, columns and units, and which
        columns are states, inputs and derived (``column_groups``)."""
        return {
            "model": self.model,
            "status": self.status,
            "message": self.message,
            "samples": int(self.t.shape[0]),
            "t_final": float(self.t[-1]) if self.t.size else None,
            "stats": self.stats,
            "events": list(self.events),
            "columns": {n: u for n, u in zip(("t",) + self.names, ("s",) + self.units)},
            "column_groups": {"states": list(self.state_names), "inputs": list(self.input_names),
                              "derived": list(self.derived_names)},
            "params": self.params,
        }


def _cut(s: str, limit: int = 120) -> str:
    s = " ".join(str(s).split())
    return s if len(s) <= limit else s[:limit - 1] + "…"


def _html_table(title: str, rows, img: str = "") -> str:
    """An HTML summary table (``rows``: (label, text) pairs), with an optional ``<img>``."""
    from html import escape

    body = "".join(f"<tr><th style='text-align:left'>{escape(k)}</th>"
                   f"<td style='text-align:left'>{escape(str(v))}</td></tr>" for k, v in rows)
    table = f"<table><caption>{escape(title)}</caption>{body}</table>"
    if not img:
        return table
    return f"<div style='display:flex;gap:1em;align-items:flex-start'>{table}{img}</div>"


def _path_png(x: np.ndarray, y: np.ndarray) -> str:
    """An ``<img>`` of the path y(x) as an inline base64 PNG (``""`` without matplotlib).

    Uses a bare :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot, no change
    to the process's matplotlib state."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return ""
    import base64
    import io

    fig = Figure(figsize=(2.6, 2.6), dpi=72)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ok = np.isfinite(x) & np.isfinite(y)
    ax.plot(x[ok], y[ok], lw=1.2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f"<img alt='path' src='data:image/png;base64,{data}'/>"


def _need(module: str):
    """Import an optional table library (pandas, xarray) or say which extra installs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this needs {module}, which is not installed; install wmrsim's "
                          f"'tables' extra: pip install 'wmrsim[tables]'") from e
