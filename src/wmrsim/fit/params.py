"""Free parameters and their bounds: :mod:`wmrsim.scenario.fit_params`, by its old path.

The fit's inputs are read in the scenario layer, below the fit's run (:mod:`wmrsim.fit.run`), so
that loading a scenario checks its ``[fit]`` table without importing the fit.
"""

from __future__ import annotations

from ..scenario.fit_params import (
    FreeParam,
    SymbolMap,
    dtheta_dphi,
    eval_expression,
    from_phi,
    get_value,
    hold_symbols,
    jacobian_phi,
    param_names,
    parse_name,
    set_values,
    to_phi,
)

__all__ = ["FreeParam", "SymbolMap", "parse_name", "get_value", "set_values", "param_names",
           "to_phi", "from_phi", "jacobian_phi", "dtheta_dphi", "hold_symbols", "eval_expression"]
