"""float64 for wmrsim's own computations, without touching the process's JAX settings.

wmrsim's numbers are float64 (tolerances of 1e-9, LuGre bristle deflections of 1e-5 m). JAX's
default is float32, and ``jax.config.update("jax_enable_x64", True)`` would switch every
computation in the process, the user's included. Instead, every wmrsim function that runs JAX
on the host (``simulate``, ``simulate_batch``, a sweep, a steady-state solve) runs inside
``jax.enable_x64(True)`` — JAX's public, thread-local context manager — so its arrays and
compiled programs are float64 and nothing outside it changes.

The pure functions meant to be used *inside* a user's JAX code (``wmrsim.sim.solve``, a
model's ``rhs``) follow the caller's setting instead: trace them in float64 by calling them
inside ``jax.enable_x64(True)`` or with ``jax_enable_x64`` on (docs/simulation.md).
"""

from __future__ import annotations

import functools

__all__ = ["float64", "with_float64"]


def float64():
    """A context manager in which JAX works in float64 (``jax.enable_x64(True)``)."""
    import jax

    enable = getattr(jax, "enable_x64", None)
    if enable is None:                    # JAX before the top-level context manager
        from jax.experimental import enable_x64 as enable
    return enable(True)


def with_float64(fn):
    """Decorator: run ``fn`` inside :func:`float64`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with float64():
            return fn(*args, **kwargs)

    return wrapper
