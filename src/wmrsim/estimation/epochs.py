"""The filter's time grid and the measurements on it.

A filter steps from epoch to epoch: ``t_0`` is the prior's time, and each later epoch is a
stamp of some stream or a point of a regular grid that keeps every interval ``t_k − t_{k−1}``
at most ``dt_max`` (the motion model's RK4 step is accurate only over short intervals). At each
epoch a measurement has, for each of its blocks, either a sample or NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Epochs", "epochs_from_streams"]

#: Stamps closer than this [s] are one epoch.
MERGE_TOL = 1e-9


@dataclass(frozen=True)
class Epochs:
    """``t`` (K,) [s], increasing, ``t[0]`` the prior's time; ``y``: measurement name →
    (K, B, d) samples at the epochs, NaN where that block has no sample."""

    t: np.ndarray
    y: dict[str, np.ndarray]

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float).reshape(-1)
        object.__setattr__(self, "t", t)
        if t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("expected at least one finite, strictly increasing time",
                             "epochs.t")
        ys = {}
        for k, v in self.y.items():
            a = np.asarray(v, dtype=float)
            if a.ndim != 3 or a.shape[0] != t.size:
                raise InputError(f"expected an array ({t.size}, blocks, components), got "
                                 f"shape {a.shape}", f"epochs.y[{k!r}]")
            ys[k] = a
        object.__setattr__(self, "y", ys)

    @property
    def dt(self) -> np.ndarray:
        """(K,) the interval into each epoch [s] (``dt[0] = 0``)."""
        return np.concatenate([[0.0], np.diff(self.t)])


def _grid(t0: float, t1: float, dt_max: float) -> np.ndarray:
    n = max(1, int(math.ceil((t1 - t0) / dt_max * (1 - 1e-12))))
    return t0 + (t1 - t0) * np.arange(n + 1) / n


def _merge(times: np.ndarray) -> np.ndarray:
    """Sorted ``times`` with those within :data:`MERGE_TOL` of the previous kept one
    dropped."""
    times = np.sort(times)
    keep = [times[0]]
    for v in times[1:]:
        if v - keep[-1] > MERGE_TOL:
            keep.append(v)
    return np.asarray(keep)


def epochs_from_streams(streams: Mapping, measurements: Sequence, t0: float, t1: float, *,
                        dt_max: float) -> Epochs:
    """The :class:`Epochs` of ``streams`` (name → :class:`wmrsim.sensors.Stream`) as
    ``measurements`` read them, over ``[t0, t1]`` [s].

    The epochs are ``t0``, every stream row's instant measured — its stamp less the stream's
    known latency (``info["latency"]``, 0 if absent): the fix is applied at the instant it
    describes — and a regular grid from ``t0`` to ``t1`` of spacing at most ``dt_max`` [s],
    so that no interval is longer; instants within 1e-9 s are one epoch. Rows outside
    ``[t0, t1]`` are left out. A row fills its block (the measurement's ``block_column``, or
    block 0) at its epoch with the measurement's ``columns``; two rows of one block at one
    epoch are refused."""
    t0, t1 = float(t0), float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
        raise InputError(f"expected t0 ≤ t1, finite, got ({t0}, {t1})", "t_span")
    if not (isinstance(dt_max, (int, float)) and math.isfinite(dt_max) and dt_max > 0):
        raise InputError(f"expected a positive interval [s], got {dt_max!r}", "dt_max")
    rows = {}
    for m in measurements:
        if m.name not in streams:
            raise InputError(f"no stream named {m.name!r}; streams: "
                             f"{', '.join(streams) or 'none'}", f"measurements.{m.name}")
        s = streams[m.name]
        missing = [c for c in (*m.columns, *([m.block_column] if m.block_column else []))
                   if c not in s.columns]
        if missing:
            raise InputError(f"the stream has no column {missing[0]!r}; its columns: "
                             f"{', '.join(s.columns)}", f"streams.{m.name}")
        lat = float(s.info.get("latency", 0.0)) if s.info else 0.0
        ti = np.asarray(s.t, dtype=float) - lat
        inside = (ti >= t0 - MERGE_TOL) & (ti <= t1 + MERGE_TOL)
        vals = np.asarray(s.values, dtype=float)[inside]
        y = vals[:, [s.columns.index(c) for c in m.columns]]
        if m.block_column:
            b = vals[:, s.columns.index(m.block_column)]
            if np.any((b != np.round(b)) | (b < 0) | (b >= m.blocks)):
                raise InputError(f"expected block indices 0..{m.blocks - 1} in column "
                                 f"{m.block_column!r}", f"streams.{m.name}")
            b = b.astype(int)
        else:
            b = np.zeros(y.shape[0], dtype=int)
        rows[m.name] = (np.clip(ti[inside], t0, t1), b, y)
    stamps = [r[0] for r in rows.values()]
    t = _merge(np.concatenate([_grid(t0, t1, float(dt_max)), *stamps]))
    ys = {}
    for m in measurements:
        ti, b, y = rows[m.name]
        k = np.clip(np.searchsorted(t, ti - MERGE_TOL), 0, t.size - 1)
        flat = k * m.blocks + b
        uniq, counts = np.unique(flat, return_counts=True)
        if np.any(counts > 1):
            kk, bb = divmod(int(uniq[np.argmax(counts > 1)]), m.blocks)
            raise InputError(f"two samples of block {bb} at t = {t[kk]:.9g} s",
                             f"streams.{m.name}")
        out = np.full((t.size * m.blocks, m.dof), np.nan)
        out[flat] = y
        out = out.reshape(t.size, m.blocks, m.dof)
        ys[m.name] = out
    return Epochs(t, ys)
