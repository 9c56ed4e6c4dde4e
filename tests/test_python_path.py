"""The Python path as a user writes it: load a scenario, simulate, look at and tabulate it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wmrsim
from wmrsim.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
SLALOM = ROOT / "scenarios" / "examples" / "unicycle_slalom.toml"


@pytest.fixture(scope="module")
def scn():
    return wmrsim.load_scenario(SLALOM)


@pytest.fixture(scope="module")
def traj(scn):
    return scn.simulate()


def test_simulate_is_what_the_run_computes(scn, traj, tmp_path):
    from wmrsim.scenario.run import run_scenario

    res = run_scenario(scn, tmp_path, animation=False)
    assert traj.ok and traj.model == scn.model.name
    np.testing.assert_array_equal(traj.t, res.trajectory.t)
    np.testing.assert_array_equal(traj.x, res.trajectory.x)


def test_simulate_overrides(scn, traj):
    short = scn.simulate(t_end=scn.t_span[0] + 1.0, x0={"theta": 0.5})
    assert short.t[-1] == pytest.approx(scn.t_span[0] + 1.0)
    assert short["theta"][0] == 0.5
    assert traj["theta"][0] == scn.x0.get("theta", 0.0)  # the scenario itself is unchanged


@pytest.mark.parametrize("kw, word", [({"t_ned": 1.0}, "t_end"), ({"x0": {"thta": 1.0}}, "theta"),
                                      ({"inputs": {"vv": 1.0}}, "vv")])
def test_simulate_bad_overrides(scn, kw, word):
    with pytest.raises(InputError, match=word):
        scn.simulate(**kw)
