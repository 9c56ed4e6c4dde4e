"""Robot parameters named as the robot file writes them: :mod:`wmrsim.scenario.fit_names`.

The fit's inputs are read in the scenario layer, below the fit's run (:mod:`wmrsim.fit.run`), so
that loading a scenario checks its ``[fit]`` table without importing the fit.
"""

from __future__ import annotations

from ..scenario.fit_names import WHEEL_COLUMNS, raw_robot, split_names, symbol_unit, wheeled_targets

__all__ = ["split_names", "wheeled_targets", "symbol_unit", "WHEEL_COLUMNS", "raw_robot"]
