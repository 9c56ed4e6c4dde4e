"""Simulation results: :class:`Trajectory` with labelled columns, and its data files.

A trajectory holds samples at times ``t`` (n,) of the states ``x`` (n, n_x), inputs ``u``
(n, n_u) and derived quantities ``derived`` (n, n_d), with one name and unit per column,
solver statistics, a status (``"success"``, ``"event"`` or ``"failed"``) and a message.
Plotting and animation take a Trajectory and never run physics.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Trajectory", "atomic_write_text", "atomic_write_bytes", "write_csv"]

STATUSES = ("success", "event", "failed")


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


def write_csv(path: str | Path, header, rows: np.ndarray) -> None:
    """Write a CSV with a header line, all or nothing (temporary file + rename)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in np.asarray(rows, dtype=float):
        w.writerow([repr(float(v)) if np.isfinite(v) else str(v) for v in row])
    atomic_write_text(path, buf.getvalue())


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (temporary file in the same folder)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        # mkstemp creates the file 0600; give it the permissions a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> None:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj) -> None:
    """Write JSON atomically, indented, with numpy values converted."""

    def conv(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, (np.floating, np.integer, np.bool_)):
            return o.item()
        raise TypeError(type(o).__name__)

    atomic_write_text(path, json.dumps(obj, indent=2, default=conv) + "\n")
