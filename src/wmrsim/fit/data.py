"""The data of a fit (free parameters, logs): :mod:`wmrsim.scenario.fit_data`, by its old path.

The fit's inputs are read in the scenario layer, below the fit's run (:mod:`wmrsim.fit.run`), so
that loading a scenario checks its ``[fit]`` table without importing the fit.
"""

from __future__ import annotations

from ..scenario.fit_data import (
    DEG_MAX,
    DEG_STEP,
    MAX_FIT_VALUE,
    MM_RATE,
    MM_SPEED,
    MS_SPAN,
    MS_STEP,
    Experiment,
    experiment,
    free_params,
    time_unit,
    unit_of,
    unit_warnings,
)

__all__ = ["Experiment", "free_params", "experiment", "unit_warnings", "unit_of", "time_unit",
           "MS_STEP", "MS_SPAN", "DEG_MAX", "DEG_STEP", "MM_RATE", "MM_SPEED", "MAX_FIT_VALUE"]
