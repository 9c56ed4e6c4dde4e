"""wmrsim's Dormand–Prince loop with a block's rules (wmrsim.sim._loop, what a stacked batch
runs for ``dopri5``) against diffrax's loop on the same block: the same steps and the same
states (bit for bit at the end points, to rounding in between), frozen robots included."""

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
from _staged_dopri5 import StagedDopri5  # noqa: E402
from test_batch import Growth, GrowthParams  # noqa: E402

from wmrsim.sim.outcome import BLOW_UP  # noqa: E402


def _method(dl):
    """The reference: diffrax's loop with the unrolled Dopri5 (tests/sim/_staged_dopri5.py)."""
    return StagedDopri5(freeze_above=BLOW_UP) if dl else None


@with_float64
def _both(model, x0, inputs, params, t1, ts, endpoints, max_steps=100_000):
    u, uax, n = _batch_inputs(model, inputs, x0.shape[0])
    p, pax, n = _batch_params(model, params, n)
    out = {}
    for dl in (True, False):
        def run(x0, u, p, dl=dl):
            return S.solve_stacked(model, x0.T, u, uax, (0.0, t1), p, pax, ts=jnp.asarray(ts),
                                   rtol=1e-8, atol=1e-10, endpoints=endpoints,
                                   diffrax_method=_method(dl),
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
    for k in ("num_steps", "num_accepted_steps", "num_rejected_steps", "result", "t_end"):
        np.testing.assert_array_equal(own[k], ref[k], err_msg=k)
    assert own["num_rejected_steps"][0] >= 0 and own["num_steps"][0] > 5
    # the state at t1 is diffrax's last state bit for bit; a sample at t1 is that state
    # itself (diffrax's SaveAt(ts) evaluates its dense output there, a few ulp off it)
    ref_end, _ = _both(Unicycle(), x0, {"v": v, "omega": 0.7}, None, 4.0, [0.0, 4.0], True)
    np.testing.assert_array_equal(own["x_end"], ref_end["x_end"])
    # samples inside steps: the same quartic as diffrax's dense output, in increments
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


@pytest.mark.parametrize("interp", ["previous", "linear"])
def test_own_loop_steps_onto_break_points_like_diffrax(interp):
    """Inputs with jumps (a step table) or kinks (a linear one): both loops end steps on the
    break points; the same accuracy against tight single-robot solves, and no more steps (+5 %)
    (after a clipped step wmrsim's loop takes back the step proposed before the clip, for a
    block as for one robot; it took fewer steps than diffrax's here)."""
    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.sim.integrate import break_times
    from wmrsim.sim.solvers import get_solver

    m = Unicycle()
    n, tk = 4, np.array([0.0, 0.7, 1.9, 2.6])
    w = np.array([[0.5, -0.4, 0.9, 0.0], [0.2, 0.6, -0.3, 0.4], [-0.5, 0.1, 0.3, 0.8],
                  [0.0, 0.9, -0.9, 0.2]])
    v = np.array([1.0, 1.5, 0.7, 2.0])
    inputs = {"v": v, "omega": Table(tk, w, interp)}
    u, uax, _ = _batch_inputs(m, inputs, n)
    p, pax, _ = _batch_params(m, None, n)
    jumps, kinks = break_times(u, 0.0, 3.0, get_solver("dopri5"))
    ts = jnp.linspace(0.0, 3.0, 7)
    out = {}
    for dl in (True, False):
        def run(x0, u, p, dl=dl):
            return S.solve_stacked(m, x0.T, u, uax, (0.0, 3.0), p, pax, ts=ts, rtol=1e-8,
                                   atol=1e-10, jump_ts=jumps, step_ts=kinks,
                                   diffrax_method=_method(dl))
        out[dl] = {k: np.asarray(v) for k, v in
                   with_float64(jax.jit(run))(np.zeros((n, 3)), u, p).items()}
    ref, own = out[True], out[False]
    assert int(own["num_steps"][0]) <= 1.05 * int(ref["num_steps"][0])
    for i in range(n):
        tr = simulate(m, {}, {"v": float(v[i]), "omega": {"table": np.c_[tk, w[i]].tolist(),
                                                         "interp": interp}},
                      (0.0, 3.0), ts=np.asarray(ts), rtol=1e-12, atol=1e-14)
        scale = 1e-10 + 1e-8 * np.abs(tr.x)
        for o in (own, ref):
            assert np.max(np.abs(o["x"][i] - tr.x) / scale) < 50, (interp, i)


def test_ulps_below_is_prevbefore_k_times():
    """The end-of-span floor in a few integer operations against equinox's rule written out
    (``nextafter`` towards −inf, −tiny after 0), on normal numbers of every scale and sign."""
    from wmrsim.sim._loop import ulps_below

    def written_out(t):
        for _ in range(100):
            t = jnp.where(t == 0, -jnp.finfo(t.dtype).tiny, jnp.nextafter(t, -jnp.inf))
        return t

    rng = np.random.default_rng(0)
    t = rng.standard_normal(5000) * 10.0 ** rng.integers(-300, 300, 5000)
    t = np.concatenate([t, [0.0, -0.0, 1.0, 20.0, -1.0, 1e308, -1e308, np.inf,
                            np.finfo(float).tiny * 2**60]])
    got = with_float64(jax.jit(jax.vmap(lambda v: ulps_below(v, 100))))(t)
    want = with_float64(jax.jit(jax.vmap(written_out)))(t)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    assert np.asarray(got)[-6] == 20.0 - 100 * np.spacing(16.0)       # t = 20
