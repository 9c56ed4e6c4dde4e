"""A sensor's output: its messages at its own times."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Stream", "write_stream_csv", "read_stream_csv"]


@dataclass(frozen=True)
class Stream:
    """The messages of one sensor: ``t`` (k,) their stamps [s] (increasing; a latency
    shifts them after the instant measured), ``values`` (k, m) with ``columns`` and ``units``
    (m,); ``kind`` the sensor's kind (``"gyro"``, ``"accelerometer"``, ``"gnss"``,
    ``"range_bearing"``); ``truth`` (k, m) the same columns without noise, bias or
    quantisation (NaN where not defined); ``info``: what the sensor did that a reader must
    know (dropped messages, the bias it drifted to)."""

    name: str
    kind: str
    t: np.ndarray
    values: np.ndarray
    columns: tuple[str, ...]
    units: tuple[str, ...]
    truth: np.ndarray
    info: dict = field(default_factory=dict)

    def __getitem__(self, column: str) -> np.ndarray:
        """One column of ``values`` by name."""
        return self.values[:, self.columns.index(column)]


def write_stream_csv(path, stream: Stream) -> None:
    """Write ``stream`` as a CSV, all or nothing (:func:`wmrsim._files.write_csv`): header
    ``t,<columns>,true_<columns>``, one row per message (k rows): its stamp [s], its values,
    and the same columns without noise (NaN where not defined)."""
    from .._files import write_csv

    cols = ("t",) + tuple(stream.columns) + tuple(f"true_{c}" for c in stream.columns)
    k, m = stream.t.size, len(stream.columns)
    rows = np.column_stack([np.asarray(stream.t, float).reshape(k, 1),
                            np.asarray(stream.values, float).reshape(k, m),
                            np.asarray(stream.truth, float).reshape(k, m)])
    write_csv(path, cols, rows)


def read_stream_csv(path) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, np.ndarray]:
    """Read a file of :func:`write_stream_csv`: ``(t (k,), columns (m,), values (k, m),
    truth (k, m))``."""
    import csv

    with open(path, encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    m = (len(head) - 1) // 2
    data = np.array([[float(v) for v in r] for r in rows[1:]], float).reshape(-1, len(head))
    return data[:, 0], tuple(head[1:1 + m]), data[:, 1:1 + m], data[:, 1 + m:]
