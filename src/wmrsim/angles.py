"""Angles: one wrapping convention for the whole package."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle"]


def wrap_angle(a):
    """Wrap angles to (−π, π]: ``π − ((π − a) mod 2π)`` [rad] (numpy; shape preserved).

    >>> import math
    >>> float(wrap_angle(-math.pi)), round(float(wrap_angle(3 * math.pi / 2)), 6)
    (3.141592653589793, -1.570796)
    """
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)
