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
    model: name of the model; ``params``: its parameter values (plain floats/lists).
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

    def summary(self) -> dict:
        """JSON-ready description: model, status, message, stats, columns and units."""
        return {
            "model": self.model,
            "status": self.status,
            "message": self.message,
            "samples": int(self.t.shape[0]),
            "t_final": float(self.t[-1]) if self.t.size else None,
            "stats": self.stats,
            "events": list(self.events),
            "columns": {n: u for n, u in zip(("t",) + self.names, ("s",) + self.units)},
            "params": self.params,
        }
