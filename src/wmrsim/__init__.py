"""wmrsim: modelling and simulation of wheeled mobile robots.

Kinematics from a wheel table (:mod:`wmrsim.kinematics`, exact in :mod:`wmrsim.symbolic`),
models as pure jax functions (:mod:`wmrsim.models`), one compiled simulation core on diffrax
(:func:`simulate`), scenarios in TOML (:mod:`wmrsim.scenario`) and plots/animations
(:mod:`wmrsim.viz`). Heavy modules (jax, diffrax, matplotlib) are imported on first use.
"""

from __future__ import annotations

import os as _os

# Equinox/diffrax runtime checks default to a host callback, which stops JAX from caching the
# compiled executable across processes. With "nan" a failed check yields NaN instead, which the
# simulator detects and reports as a failed run. Must be set before equinox is imported; a
# user's own setting wins.
_os.environ.setdefault("EQX_ON_ERROR", "nan")

__version__ = "0.1.0"

_LAZY = {
    "simulate": ("wmrsim.sim.integrate", "simulate"),
    "Trajectory": ("wmrsim.sim.trajectory", "Trajectory"),
    "Robot": ("wmrsim.kinematics.robot", "Robot"),
    "load_robot": ("wmrsim.kinematics.robot", "load_robot"),
    "robot_from_dict": ("wmrsim.kinematics.robot", "robot_from_dict"),
    "InputError": ("wmrsim.errors", "InputError"),
    "LayoutError": ("wmrsim.errors", "LayoutError"),
    "SimulationError": ("wmrsim.errors", "SimulationError"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'wmrsim' has no attribute {name!r}")
