"""The ``[fit]`` table of a scenario: :mod:`wmrsim.scenario.fit_table`, by its old path.

The fit's inputs are read in the scenario layer, below the fit's run (:mod:`wmrsim.fit.run`), so
that loading a scenario checks its ``[fit]`` table without importing the fit.
"""

from __future__ import annotations

from ..scenario.fit_table import (
    FIT_KEYS,
    MAX_FIT_LOGS,
    MAX_FIT_VALUE,
    SIGMA_RANGE,
    FitSpec,
    check_fit,
    read_fit_table,
)

__all__ = ["FitSpec", "read_fit_table", "check_fit", "FIT_KEYS", "MAX_FIT_VALUE", "MAX_FIT_LOGS",
           "SIGMA_RANGE"]
