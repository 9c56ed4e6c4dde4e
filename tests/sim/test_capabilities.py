"""The capability table (wmrsim.sim.capabilities): every path × capability either runs or
refuses with the one message.

The cells a path honours are exercised end to end here for the capability that differs
between paths (a sampled controller's resets, on the loop, the stacked block and diffrax);
the cells every path honours are run by the tests named in ``_RUN_BY`` (the events, dense
output and break points of each path against diffrax or closed forms).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from wmrsim import simulate, simulate_batch
from wmrsim.control import ClosedLoop
from wmrsim.control.controllers.kanayama import Kanayama
from wmrsim.errors import InputError
from wmrsim.models import Unicycle
from wmrsim.sim.capabilities import CAPABILITIES, PATHS, path_of, refusal, require

#: Where the honoured cells other than resets are run (path, capability) → test.
_RUN_BY = {
    ("loop", "events"): "test_loop_one_robot.py::test_agrees_with_diffrax_on_guide_scenarios",
    ("loop", "dense"):
        "test_loop_one_robot.py::test_circle_matches_the_closed_form_and_diffrax_steps",
    ("loop", "jumps"): "test_loop_one_robot.py::test_kinks_and_jumps_are_stepped_onto",
    ("loop", "gradients"): "test_sensitivity.py",
    ("stacked", "events"): "test_batch.py (events re-run alone)",
    ("stacked", "dense"): "test_loop_block.py::test_own_loop_takes_diffrax_steps_to_the_bit",
    ("stacked", "jumps"): "test_loop_block.py::test_own_loop_steps_onto_break_points_like_...",
    ("diffrax", "events"): "test_loop_one_robot.py (diffrax_run on the jackknife)",
    ("diffrax", "dense"): "test_integrate.py",
    ("diffrax", "jumps"): "test_loop_one_robot.py (diffrax_run with jump_ts, step_ts)",
    ("diffrax", "gradients"): "tests/control/test_control.py::test_gradient_of_tracking_cost_...",
}


def test_the_table_has_every_cell_and_each_refusal_names_what_runs_it():
    caps = {"events", "resets", "dense", "jumps", "gradients"}
    assert set(CAPABILITIES) == set(PATHS)
    for path in PATHS:
        assert set(CAPABILITIES[path]) == caps
        for cap, how in CAPABILITIES[path].items():
            if how is None:
                with pytest.raises(InputError, match=re.escape(refusal(path, cap, "x"))):
                    require(path, cap, "x")
            else:
                assert require(path, cap, "x") == how
                assert (path, cap) in _RUN_BY or cap == "resets", (path, cap)
    assert [path_of("dopri5"), path_of("dopri5", "vmap"), path_of("dopri5", "stacked"),
            path_of("tsit5", "stacked"), path_of("kvaerno5")] == [
        "loop", "loop", "stacked", "diffrax", "diffrax"]


_LOOP = ClosedLoop(Unicycle(), Kanayama(), 0.1)
_X0 = {"x": 0.3, "y": -2.3, "theta": 0.2}
_U0 = {"v": 0.0, "omega": 0.0}


@pytest.mark.parametrize("solver,method", [("dopri5", None), ("tsit5", None),
                                           ("dopri5", "stacked"), ("kvaerno5", "stacked"),
                                           ("euler", "vmap")])
def test_resets_run_or_are_refused_with_the_one_message(solver, method):
    """A sampled controller (resets every 0.1 s): the loop and the stacked block apply the
    holds (the samples counter counts them: 10 per second), diffrax refuses with the table's
    message."""
    path = path_of(solver, method or "loop")
    kw = {"dt": 0.01} if solver == "euler" else {}
    if method is None:
        def run():
            return simulate(_LOOP, _X0, _U0, (0.0, 1.0), solver=solver, dt_out=0.1, **kw)
    else:
        x0s = np.zeros((3, len(_LOOP.state_names)))
        x0s[:, :3] = [[0.3, -2.3, 0.2], [-0.2, -1.8, -0.4], [0.1, -2.0, 0.0]]

        def run():
            return simulate_batch(_LOOP, x0s, _U0, (0.0, 1.0), solver=solver, method=method,
                                  dt_out=0.1, **kw)
    if CAPABILITIES[path]["resets"] is None:
        with pytest.raises(InputError, match=re.escape(refusal(path, "resets", solver))):
            run()
        return
    out = run()
    if method is not None:
        assert out.stats["method"] == method
    samples = out["samples"] if method is None else out.final("samples")
    np.testing.assert_array_equal(np.asarray(samples).ravel()[-1:], [10.0])
