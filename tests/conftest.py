"""Shared test set-up: the test process's own settings, a headless plotting backend, robots.

The test process owns its settings, as the command line owns its own: JAX works in float64
here (``jax_enable_x64``) so that the pure JAX functions (a model's ``rhs``, ``solve``, the
friction laws) can be tested directly in float64. wmrsim's host functions run in float64 by
themselves, whatever the process does — ``tests/test_api.py`` checks that in a fresh process
without this setting. Command-line subprocesses get a per-session cache folder
(``WMRSIM_CACHE_DIR``), so tests never read or pollute the user's cache.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import jax
import pytest

# Before anything can import matplotlib (collection imports test modules).
os.environ["MPLBACKEND"] = "Agg"
jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "scenarios" / "robots"


@pytest.fixture(scope="session", autouse=True)
def wmrsim_cache_dir(tmp_path_factory):
    """Per-session ``WMRSIM_CACHE_DIR`` for the command-line subprocesses (yields its path)."""
    folder = tmp_path_factory.mktemp("wmrsim-cache")
    saved = os.environ.get("WMRSIM_CACHE_DIR")
    os.environ["WMRSIM_CACHE_DIR"] = str(folder)
    yield folder
    if saved is None:
        os.environ.pop("WMRSIM_CACHE_DIR", None)
    else:
        os.environ["WMRSIM_CACHE_DIR"] = saved


@pytest.fixture(scope="session")
def omni5():
    """Guide 1's 5-wheel omni robot: Swedish wheels (γ = 0) at R = 0.2 m, r = 0.04 m."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "omni5.toml")


@pytest.fixture(scope="session")
def tricycle():
    """Rear-drive tricycle, consistent table: b = 0.2 m, d = 0.5 m, r = 0.1 m (class (1, 1))."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "tricycle.toml")


@pytest.fixture(scope="session")
def tricycle_guide1():
    """Guide 1's Table I as written: degenerate (only rotation about the front contact)."""
    from wmrsim.kinematics.robot import load_robot

    return load_robot(ROBOTS / "tricycle_guide1_table1.toml")


@pytest.fixture(scope="session")
def diff_drive():
    """Differential drive (docs/physics.md §1.4): half axle l = 0.25 m, r = 0.1 m, plus a castor."""
    from wmrsim.kinematics.robot import robot_from_dict

    return robot_from_dict({"name": "diffdrive", "wheels": [
        {"name": "R", "type": "fixed", "alpha": -math.pi / 2, "beta": "pi", "l": 0.25,
         "r": 0.1},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.1},
        {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.05, "d": 0.05,
         "driven": False},
    ]})
