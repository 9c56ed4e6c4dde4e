"""A sensor's output: its messages at its own times."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Stream"]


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
