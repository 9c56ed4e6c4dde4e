"""The simulation engine: one robot, a batch of robots, their results.

* :mod:`.integrate` — :func:`simulate` (host API) and :func:`solve` (pure JAX)
* :mod:`.batch` — :func:`simulate_batch` and :class:`BatchTrajectory`
* :mod:`.trajectory` — :class:`Trajectory`, one robot's labelled result
* :mod:`.outcome` — result codes, the status rules and their messages
* :mod:`.solvers` — integrators by name (``dopri5`` on wmrsim's loop, the rest diffrax)
* :mod:`.capabilities` — what each integration path supports, and the one check
* :mod:`.stiffness` — ``solver = "auto"`` and the spectral radius of a robot
* :mod:`.stacked` — a block of robots as one system
* :mod:`.cache` — the opt-in on-disk caches (:func:`enable_cache`)

The engine's private machinery (``_loop``, the one Dormand–Prince loop, for one robot and
for a block, and ``_dopri5``, its method; ``_sensitivity``,
``_rk4``, ``_blockdiag``, ``_block``, ``_lowering``, ``_sincos``) lives here too and is
nobody else's business: models are plain ``jax.numpy``.

The names below are imported on first use: a warm ``wmrsim run``, which calls a saved program,
never imports diffrax.
"""

from __future__ import annotations

_LAZY = {
    "simulate": ("integrate", "simulate"),
    "solve": ("integrate", "solve"),
    "prepare": ("integrate", "prepare"),
    "simulate_batch": ("batch", "simulate_batch"),
    "stack_params": ("batch", "stack_params"),
    "BatchTrajectory": ("batch", "BatchTrajectory"),
    "Trajectory": ("trajectory", "Trajectory"),
    "choose_solver": ("stiffness", "choose_solver"),
    "enable_cache": ("cache", "enable_cache"),
    "SOLVERS": ("solvers", "SOLVERS"),
    "get_solver": ("solvers", "get_solver"),
}

__all__ = list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(f"{__name__}.{mod}"), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
