"""Scenario files: TOML in, an output folder out.

* :mod:`.load` — the schema and strict loading: :func:`~.load.load_scenario` →
  :class:`~.load.Scenario`
* :mod:`.run` — :func:`~.run.run_scenario`: simulate and write ``<out>/<name>/``
* :mod:`.sweep` — ``[sweep]`` tables: distributions and per-robot draws
* :mod:`.sweep_run` — running a sweep: chunks, statistics, figures, files
* :mod:`.fit_table`, :mod:`.fit_data`, :mod:`.fit_params`, :mod:`.fit_names` — the ``[fit]``
  table, its logs and free parameters, read and checked on loading as ``wmrsim fit``
  (:mod:`wmrsim.fit`, the layer above) reads them

The submodules are imported on first use. A model's ``[params]``/``[options]`` become the
model through its reader, which the registry holds (:mod:`wmrsim.registry.readers`).
"""

from __future__ import annotations

_LAZY = {
    "Scenario": ("load", "Scenario"),
    "load_scenario": ("load", "load_scenario"),
    "scenario_from_dict": ("load", "scenario_from_dict"),
    "find_scenarios": ("load", "find_scenarios"),
    "run_scenario": ("run", "run_scenario"),
    "RunResult": ("run", "RunResult"),
    "load_sweep": ("sweep", "load_sweep"),
    "run_sweep": ("sweep_run", "run_sweep"),
}

__all__ = list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(f"{__name__}.{mod}"), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
