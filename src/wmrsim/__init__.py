"""wmrsim: modelling, simulation and analysis of wheeled mobile robots.

The package reads in the order the data flows: :mod:`wmrsim.kinematics` (wheel tables,
constraints, exact forms) → :mod:`wmrsim.models` and :mod:`wmrsim.friction` (pure JAX
physics) → :mod:`wmrsim.inputs` (signals, paths) → :mod:`wmrsim.sim` (the compiled engine) →
:mod:`wmrsim.viz` (figures from results) → :mod:`wmrsim.scenario` (TOML files, runs, sweeps)
and :mod:`wmrsim.fit` (parameters fitted to logs) → :mod:`wmrsim.cli`; :mod:`wmrsim.registry`
names everything a file or the command line can
choose.

The names below are the curated API, imported on first use: ``import wmrsim`` loads no
numerical library and changes nothing in the process (no environment variable, no JAX
setting).
"""

from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "simulate": ("wmrsim.sim.integrate", "simulate"),
    "simulate_batch": ("wmrsim.sim.batch", "simulate_batch"),
    "Trajectory": ("wmrsim.sim.trajectory", "Trajectory"),
    "BatchTrajectory": ("wmrsim.sim.batch", "BatchTrajectory"),
    "enable_cache": ("wmrsim.sim.cache", "enable_cache"),
    "Robot": ("wmrsim.kinematics.robot", "Robot"),
    "load_robot": ("wmrsim.kinematics.robot", "load_robot"),
    "robot_from_dict": ("wmrsim.kinematics.robot", "robot_from_dict"),
    "Scenario": ("wmrsim.scenario.load", "Scenario"),
    "load_scenario": ("wmrsim.scenario.load", "load_scenario"),
    "run_scenario": ("wmrsim.scenario.run", "run_scenario"),
    "view": ("wmrsim.viz.html", "view"),
    "fit": ("wmrsim.fit", None),  # the package, callable as wmrsim.fit.run.fit
    "WmrsimError": ("wmrsim.errors", "WmrsimError"),
    "InputError": ("wmrsim.errors", "InputError"),
    "LayoutError": ("wmrsim.errors", "LayoutError"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        m = importlib.import_module(mod)
        return m if attr is None else getattr(m, attr)
    raise AttributeError(f"module 'wmrsim' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
