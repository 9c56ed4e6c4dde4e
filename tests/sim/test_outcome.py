"""wmrsim.sim.outcome: the status rules, the result codes read from diffrax (public API), and the
words for solver failures — one set of rules for single runs and batches."""

from __future__ import annotations

import diffrax as dfx
import jax
import numpy as np
import pytest

from wmrsim.sim.outcome import EVENT, OTHER, RESULTS, SUCCESS, classify, result_code, solver_message

MAX = RESULTS.index("max_steps_reached")


@pytest.mark.parametrize(("code", "mask", "finite", "status", "reason", "first"), [
    (SUCCESS, [False], True, "success", "success", -1),
    (SUCCESS, [False, False], True, "success", "success", -1),
    (EVENT, [False, True], True, "event", "event", 0),          # a model event stopped it
    (EVENT, [False, False, True], True, "event", "event", 1),   # the second of two events
    (EVENT, [True, True], False, "event", "event", 0),          # event before the blow-up
    (EVENT, [True], False, "failed", "blow_up", -1),            # the blow-up guard fired
    (SUCCESS, [False], False, "failed", "blow_up", -1),         # non-finite samples
    (MAX, [False], False, "failed", "solver", -1),              # unreached samples are inf
    (MAX, [False, True], True, "failed", "solver", 0),          # an event needs a clean stop
    (OTHER, [False], True, "failed", "solver", -1),
])
def test_the_rules(code, mask, finite, status, reason, first):
    s, r, f = classify(code, mask, finite)
    assert (s.item(), r.item(), f.item()) == (status, reason, first)


def test_the_rules_are_vectorised_over_robots():
    codes = np.array([SUCCESS, EVENT, EVENT, MAX])
    mask = np.array([[False, False], [False, True], [True, False], [False, False]])
    finite = np.array([True, True, False, False])
    status, reason, first = classify(codes, mask, finite)
    assert status.tolist() == ["success", "event", "failed", "failed"]
    assert reason.tolist() == ["success", "event", "blow_up", "solver"]
    assert first.tolist() == [-1, 0, -1, -1]


def test_result_codes_follow_diffrax_results_by_name():
    for i, name in enumerate(RESULTS):
        member = getattr(dfx.RESULTS, name, None)
        if member is not None:
            assert int(jax.jit(result_code)(member)) == i, name


def test_solver_messages():
    assert "max_steps = 50" in solver_message(MAX, 50) and "kvaerno5" in solver_message(MAX)
    assert solver_message(RESULTS.index("dt_min_reached")) == "step size underflow"
    assert solver_message(RESULTS.index("singular")) == "singular"
    assert solver_message(OTHER) == "an unrecognised solver result"
