"""Four per-wheel values as four scalars with elementwise arithmetic (skid-steer models).

Under ``vmap`` over thousands of robots a ``(4,)`` per-wheel intermediate becomes a
``(robots, 4)`` array whose short minor axis defeats vectorisation (XLA keeps that layout),
while four scalars become four contiguous ``(robots,)`` vectors. :class:`Four` lets the same
arithmetic be written once for both forms (``SkidSteer._parts``).
"""

from __future__ import annotations

__all__ = ["Four"]


class Four(tuple):
    """Four per-wheel values as separate scalars with elementwise arithmetic (``+ − * /``,
    ``**``, unary ``−``, with numbers or another :class:`Four`) and :meth:`sum` — the
    stand-in for a (4,) array (module docstring)."""

    def _zip(self, other, f):
        if isinstance(other, Four):
            return Four(f(a, b) for a, b in zip(self, other))
        return Four(f(a, other) for a in self)

    def __add__(self, o):
        return self._zip(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._zip(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._zip(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._zip(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._zip(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._zip(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._zip(o, lambda a, b: a / b)

    def __pow__(self, o):
        return self._zip(o, lambda a, b: a**b)

    def __neg__(self):
        return Four(-a for a in self)

    def sum(self):
        return self[0] + self[1] + self[2] + self[3]
