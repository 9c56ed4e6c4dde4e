"""Shared test set-up: an isolated cache folder, a headless plotting backend, robot fixtures.

The traced-program and compilation caches (``wmrsim.sim._jax``) go to a fresh folder per test
session, so tests never read or pollute the user's cache. ``wmrsim.sim._jax.setup()`` reads
``WMRSIM_CACHE_DIR`` once, on first use; the session fixture below sets it and then runs the
set-up itself (which also switches jax to float64 before any test builds an array).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import pytest

# Before anything can import matplotlib (collection imports test modules).
os.environ["MPLBACKEND"] = "Agg"

ROBOTS = Path(__file__).resolve().parent.parent / "scenarios" / "robots"


@pytest.fixture(scope="session", autouse=True)
def wmrsim_cache_dir(tmp_path_factory):
    """Per-session ``WMRSIM_CACHE_DIR`` (yields its path), set before wmrsim's jax set-up."""
    from wmrsim.sim import _jax

    folder = tmp_path_factory.mktemp("wmrsim-cache")
    if _jax._DONE:  # only the traced programs (read per call) then go to the session folder
        warnings.warn("wmrsim.sim._jax.setup() ran before the test session set WMRSIM_CACHE_DIR; "
                      "compiled executables go to the previous cache folder", stacklevel=1)
    saved = {k: os.environ.get(k) for k in ("WMRSIM_CACHE_DIR", "MPLBACKEND")}
    os.environ["WMRSIM_CACHE_DIR"] = str(folder)
    os.environ["MPLBACKEND"] = "Agg"
    _jax.setup()
    yield folder
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def omni5():
    """The seed's 5-wheel omni robot: Swedish wheels (γ = 0) at R = 0.2 m, r = 0.04 m."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "omni5.toml")


@pytest.fixture(scope="session")
def tricycle():
    """Rear-drive tricycle, consistent table: b = 0.2 m, d = 0.5 m, r = 0.1 m (class (1, 1))."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "tricycle.toml")


@pytest.fixture(scope="session")
def tricycle_seed():
    """The seed's Table I as written: degenerate (only rotation about the front contact)."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "tricycle_seed_table1.toml")


@pytest.fixture(scope="session")
def diff_drive():
    """Differential drive (physics.md §1.4): half axle l = 0.25 m, r = 0.1 m, plus a castor."""
    from wmrsim.kinematics.robot import robot_from_dict

    return robot_from_dict({"name": "diffdrive", "wheels": [
        {"name": "R", "type": "fixed", "alpha": -math.pi / 2, "beta": "pi", "l": 0.25,
         "r": 0.1},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.1},
        {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.05, "d": 0.05,
         "driven": False},
    ]})
