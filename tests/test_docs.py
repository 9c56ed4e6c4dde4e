"""The examples in the docstrings run and print what they say (every module of the package)."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "wmrsim"
MODULES = sorted(
    ".".join(p.relative_to(SRC.parent).with_suffix("").parts).removesuffix(".__init__")
    for p in SRC.rglob("*.py"))


def _has_examples(name: str) -> bool:
    return ">>>" in (SRC.parent / (name.replace(".", "/") + ".py")).read_text(encoding="utf-8") \
        if (SRC.parent / (name.replace(".", "/") + ".py")).exists() else False


@pytest.mark.slow
@pytest.mark.parametrize("name", [m for m in MODULES if _has_examples(m)])
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False)
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples failed in {name}"


# -- every scenario key is documented -------------------------------------------------------
DOCS = Path(__file__).resolve().parents[1] / "docs"


def _section_keys(text: str, heading: str) -> set[str]:
    """Backticked names in the first cell of the table rows under the heading whose text
    contains ``heading``, down to the next heading of the same or a higher level; a name
    written ``[key]`` or ``[[key]]`` counts as ``key``, and ``a.b`` as ``b``."""
    import re
    lines = text.splitlines()
    starts = [i for i, ln in enumerate(lines) if ln.startswith("#") and heading in ln]
    assert starts, f"docs/scenarios.md has no heading containing {heading!r}"
    i = starts[0]
    level = len(lines[i]) - len(lines[i].lstrip("#"))
    keys: set[str] = set()
    for ln in lines[i + 1:]:
        if ln.startswith("#") and len(ln) - len(ln.lstrip("#")) <= level:
            break
        if ln.startswith("|"):
            cell = ln.split("|")[1]
            for name in re.findall(r"`([^`]+)`", cell):
                keys.add(name.strip("[]").split(".")[-1].split(" ")[0])
    return keys


def _accepted_keys() -> dict[str, set[str]]:
    """The keys the loaders accept, from the loaders' own key sets, by docs section."""
    import dataclasses

    from wmrsim.inputs import logs, paths, signals
    from wmrsim.kinematics import robot
    from wmrsim.registry import MODELS, readers
    from wmrsim.scenario import load, sensors_table, sweep

    generic: set[str] = set()
    for entry in MODELS.values():
        if entry.read is readers.read_generic:
            model = entry.model()
            generic |= {f.name for f in dataclasses.fields(model) if f.init}
            p = model.default_params()
            if dataclasses.is_dataclass(p):
                generic |= {f.name for f in dataclasses.fields(p)}
    return {
        "Top-level keys": set(load._TOP),
        "Simulation": set(load._SIM),
        "Output": set(load._OUT),
        "Inputs": set(signals.TABLE_KEYS) | set(signals.KINDS) | set(logs.LOG_KEYS)
        | {k for ks in signals.KINDS.values() for k in ks},
        "Robot file keys": set(robot._ROBOT_KEYS),
        "Wheel keys": set(robot._WHEEL_KEYS),
        "Steering group keys": set(robot._GROUP_KEYS),
        "Path keys": set(paths._PATH_KEYS) | {k for ks in paths._PATH_KEYS.values() for k in ks}
        | set(load._PATH_EXTRA) | set(paths.HEADING_KINDS),
        "Model options and parameters": set(readers.BICYCLE_PARAMS)
        | set(readers.WHEELED_OPTIONS) | set(readers.TRAILER_PARAMS)
        | set(readers.TRAILER_OPTIONS) | set(readers.SKID_STEER_OPTIONS)
        | set(readers.SKID_STEER_PARAMS) | set(readers.SLIP_PARAMS)
        | set(readers.FRICTION_TABLES) | generic,
        "Sensors": set(sensors_table.COMMON) | {k for ks in sensors_table.KEYS.values()
                                                for k in ks},
        "Sweep keys": set(sweep._SWEEP_KEYS) | set(sweep.DISTS) | set(sweep.NOISE_KEYS)
        | {"dist", "noise"} | {k for ks in sweep.DIST_KEYS.values() for k in ks},
    }


def test_every_scenario_key_is_documented():
    text = (DOCS / "scenarios.md").read_text(encoding="utf-8")
    missing = {section: sorted(keys - _section_keys(text, section))
               for section, keys in _accepted_keys().items()}
    missing = {s: k for s, k in missing.items() if k}
    assert not missing, f"keys the loader accepts but docs/scenarios.md does not list: {missing}"
