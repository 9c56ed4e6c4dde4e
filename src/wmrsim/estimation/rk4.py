"""The discretisation the filters run: classic fourth-order Runge–Kutta steps."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["rk4"]


def rk4(f: Callable, t, x, dt, substeps: int = 1):
    """``substeps`` classic RK4 steps of ``ẋ = f(t, x)`` from ``(t, x)`` over ``dt``, each
    of ``h = dt / substeps``: ``x + h/6 (k₁ + 2k₂ + 2k₃ + k₄)`` with ``k₁ = f(t, x)``, ``k₂ =
    f(t + h/2, x + h/2 k₁)``, ``k₃ = f(t + h/2, x + h/2 k₂)``, ``k₄ = f(t + h, x + h k₃)``.
    Pure JAX (``t``, ``dt`` may be traced)."""
    h = dt / substeps
    for i in range(substeps):
        s = t + i * h
        k1 = f(s, x)
        k2 = f(s + h / 2, x + h / 2 * k1)
        k3 = f(s + h / 2, x + h / 2 * k2)
        k4 = f(s + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
