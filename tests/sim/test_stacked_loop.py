"""The stacked block's own Dormand–Prince loop against diffrax's loop on the same block: the
same steps and the same states (bit for bit at the end points, to rounding in between), frozen
robots included."""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim._float64 import with_float64
from wmrsim.models.unicycle import Unicycle
from wmrsim.sim import stacked as S
from wmrsim.sim.batch import _batch_inputs, _batch_params

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_batch import Growth, GrowthParams  # noqa: E402


@with_float64
def _both(model, x0, inputs, params, t1, ts, endpoints, max_steps=100_000):
    u, uax, n = _batch_inputs(model, inputs, x0.shape[0])
    p, pax, n = _batch_params(model, params, n)
    out = {}
    for dl in (True, False):
        def run(x0, u, p, dl=dl):
            return S.solve_stacked(model, x0.T, u, uax, (0.0, t1), p, pax, ts=jnp.asarray(ts),
                                   rtol=1e-8, atol=1e-10, endpoints=endpoints, diffrax_loop=dl,
                                   max_steps=max_steps)
        out[dl] = {k: np.asarray(v) for k, v in jax.jit(run)(x0, u, p).items()}
    return out[True], out[False]


@pytest.mark.parametrize("endpoints", [True, False])
def test_own_loop_takes_diffrax_steps_to_the_bit(endpoints):
    v = np.linspace(0.5, 2.0, 6)
    x0 = np.zeros((6, 3))
    x0[:, 2] = np.linspace(-1.0, 1.0, 6)
    ts = [0.0, 4.0] if endpoints else np.linspace(0.0, 4.0, 9)
    ref, own = _both(Unicycle(), x0, {"v": v, "omega": 0.7}, None, 4.0, ts, endpoints)
    for k in ("num_steps", "num_accepted_steps", "num_rejected_steps", "result", "x_end",
              "t_end"):
        np.testing.assert_array_equal(own[k], ref[k], err_msg=k)
    assert own["num_rejected_steps"][0] >= 0 and own["num_steps"][0] > 5
    # samples inside steps: diffrax's dense output, its middle point summed in another order
    np.testing.assert_allclose(own["x"], ref["x"], rtol=1e-13, atol=1e-14)


def test_own_loop_freezes_like_diffrax():
    a = np.array([0.0, 1.0, 0.3, 2.0])          # robots 1 and 3 blow up before t = 2
    ref, own = _both(Growth(), np.ones((4, 1)), {}, GrowthParams(a=a), 2.0,
                     np.linspace(0.0, 2.0, 5), False)
    for k in ("num_steps", "result", "event", "t_end"):
        np.testing.assert_array_equal(own[k], ref[k], err_msg=k)
    np.testing.assert_array_equal(own["event"][:, 0], [False, True, False, True])
    np.testing.assert_allclose(own["x"], ref["x"], rtol=1e-13)


def test_own_loop_reports_max_steps():
    from wmrsim.sim.outcome import RESULTS

    ref, own = _both(Unicycle(), np.zeros((2, 3)), {"v": np.array([1.0, 2.0]), "omega": 0.7},
                     None, 10.0, [0.0, 10.0], True, max_steps=5)
    np.testing.assert_array_equal(own["result"], ref["result"])
    assert list(own["result"]) == [RESULTS.index("max_steps_reached")] * 2
    np.testing.assert_array_equal(own["num_steps"], [5, 5])
