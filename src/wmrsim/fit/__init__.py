"""Calibration: fitting a model's parameters to a robot's logs, with honest uncertainty.

* :mod:`wmrsim.scenario.fit_params` — free parameters: names into the parameter pytree,
  bounds, transformations (with the ``[fit]`` table, :mod:`wmrsim.scenario.fit_table`, and the
  logs, :mod:`wmrsim.scenario.fit_data`, in the scenario layer, which checks them on loading)
* :mod:`.estimator` — weighted nonlinear least squares (Levenberg–Marquardt, forward-mode
  Jacobians, multiple shooting, several logs)
* :mod:`.uncertainty` — standard errors, confidence intervals, correlations, identifiability
* :mod:`.run` — :func:`~.run.fit`, the whole job, and its output files; :mod:`.plots`

``wmrsim.fit(scenario, data, ...)`` is :func:`wmrsim.fit.run.fit` (see docs/calibration.md).
The package itself is callable, so that ``wmrsim.fit`` is the same function whether or not this
package has been imported (importing it makes ``wmrsim.fit`` this module: a module object whose
class adds ``__call__``, the one documented way to give a module behaviour, Python ≥ 3.5).
Importing it loads no numerical library.
"""

from __future__ import annotations

import sys
import types

__all__ = ["fit", "FitResult"]


def fit(scenario, data=None, params=None, out=None, **kwargs):
    """:func:`wmrsim.fit.run.fit` (imported on first use)."""
    from .run import fit as _fit

    return _fit(scenario, data, params, out, **kwargs)


def __getattr__(name: str):
    if name == "FitResult":
        from .run import FitResult

        return FitResult
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _CallableModule(types.ModuleType):
    """This package, callable as :func:`fit`."""

    def __call__(self, scenario, data=None, params=None, out=None, **kwargs):
        return fit(scenario, data, params, out, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
