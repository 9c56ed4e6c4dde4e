"""wmrsim's Dormand–Prince loop with one robot's rules (wmrsim.sim._loop, what ``simulate``
runs for ``dopri5``) against diffrax's solve of the same method and against exact solutions.

The two loops use the same tableau, dense output, step-size rules and break-point handling,
so they take the same number of steps to within a few and agree to the integration tolerance
(not to rounding: the loops round differently). Accuracy is measured in units of the tolerance
against closed forms or a solve at rtol = atol = 1e-13.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wmrsim
from wmrsim import simulate
from wmrsim.models import Unicycle
from wmrsim.sim import integrate as sim

ROOT = Path(__file__).resolve().parents[2]


def diffrax_run(scn, rtol, atol, ts=None):
    """The scenario solved by diffrax's loop (``sim.solve``), as numpy arrays."""
    with jax.enable_x64(True):
        x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
        t0, t1 = scn.t_span
        grid = sim.output_grid(t0, t1, scn.dt_out or (t1 - t0) / 200, ts)
        jumps, kinks = sim.break_times(u, t0, t1, sim.get_solver("dopri5"))
        out = jax.jit(lambda x: sim.solve(scn.model, x, u, (t0, t1), p, ts=jnp.asarray(grid),
                                          rtol=rtol, atol=atol, jump_ts=jnp.asarray(jumps),
                                          step_ts=jnp.asarray(kinks),
                                          max_steps=scn.max_steps))(jnp.asarray(x))
        return grid, jax.device_get(out)


def test_tableau_is_diffrax_dopri5_bit_for_bit():
    import diffrax as dfx

    from wmrsim.sim import _dopri5 as ex

    tab = dfx.Dopri5.tableau
    assert [tuple(map(float, r)) for r in tab.a_lower] == list(ex.A_LOWER)
    assert tuple(map(float, tab.c)) == ex.C
    assert tuple(map(float, tab.b_error)) == ex.B_ERROR
    assert tuple(map(float, dfx.Dopri5.interpolation_cls.c_mid)) == ex.C_MID
    # first same as last: the last stage is the solution's weights
    assert tuple(map(float, tab.b_sol[:6])) == ex.A_LOWER[-1]


def units(x, ref, rtol, atol):
    return np.abs(x - ref) / (atol + rtol * np.abs(ref))


def test_circle_matches_the_closed_form_and_diffrax_steps():
    v, w = 1.3, 0.7
    ts = np.linspace(0.0, 6.0, 61)
    tr = simulate(Unicycle(), {}, {"v": v, "omega": w}, (0.0, 6.0), ts=ts, rtol=1e-8,
                  atol=1e-10)
    exact = np.column_stack([v / w * np.sin(w * ts), v / w * (1 - np.cos(w * ts)), w * ts])
    assert tr.status == "success"
    with jax.enable_x64(True):
        u = tuple(sim.parse_signal(c, "u") for c in (v, w))
        out = jax.jit(lambda: sim.solve(Unicycle(), jnp.zeros(3), u, (0.0, 6.0),
                                        Unicycle().default_params(), ts=jnp.asarray(ts),
                                        rtol=1e-8, atol=1e-10))()
    n_dfx = int(out["num_steps"])
    assert abs(tr.stats["num_steps"] - n_dfx) <= max(2, 0.05 * n_dfx), (tr.stats, n_dfx)
    # the global error of both is the same size (a few hundred local tolerances at t = 6 s)
    err_lean = units(tr.x, exact, 1e-8, 1e-10).max()
    err_dfx = units(np.asarray(out["x"]), exact, 1e-8, 1e-10).max()
    assert err_lean <= 1.5 * err_dfx + 10, (err_lean, err_dfx)


@pytest.mark.parametrize("name", ["p4_forward", "p3_reverse_jackknife", "p1_tricycle",
                                  "p4_tire_slip", "../examples/ackermann_body_inputs",
                                  "../examples/unicycle_slalom",
                                  "../control/unicycle_circle_kanayama"])
def test_agrees_with_diffrax_on_guide_scenarios(name):
    """Every model against diffrax's ``diffeqsolve``: skid-steer with LuGre friction (a
    stiff-ish, nonlinear robot), the reversing two-trailer chain that ends on its jackknife
    event, the bicycle (tricycle), the skid-steer with tyre slip, a wheel-table car
    (``wheeled``), the unicycle, and a closed loop (unicycle under Kanayama's controller)."""
    scn = wmrsim.load_scenario(ROOT / "scenarios" / "guide1" / f"{name}.toml")
    rtol, atol = 1e-8, 1e-10
    tr = scn.simulate(rtol=rtol, atol=atol, solver="dopri5")
    grid, ref = diffrax_run(scn, rtol, atol)
    # the same steps, to within a few percent
    n = int(ref["num_steps"])
    assert abs(tr.stats["num_steps"] - n) <= max(3, 0.05 * n), (tr.stats["num_steps"], n)
    code = int(ref["result"])
    if code == 1:                      # an event: same event, same time
        assert tr.status == "event"
        assert tr.events[0]["t"] == pytest.approx(float(ref["t_end"]), rel=1e-7, abs=1e-9)
        k = tr.t.size - 1              # the last sample is the event's
    else:
        assert tr.status == "success"
        k = tr.t.size
    np.testing.assert_array_equal(tr.t[:k], grid[:k])
    # both solves are within the tolerance of the truth: a tight solve
    _, tight = diffrax_run(scn, 1e-13, 1e-13)
    ok = np.all(np.isfinite(tight["x"][:k]), axis=1)
    err_lean = units(tr.x[:k][ok], tight["x"][:k][ok], rtol, atol).max()
    err_dfx = units(ref["x"][:k][ok], tight["x"][:k][ok], rtol, atol).max()
    assert err_lean <= 2 * err_dfx + 10, (err_lean, err_dfx)


def test_kinks_and_jumps_are_stepped_onto():
    """A ramp then a step in v: θ is exact where ω is constant, x follows the piecewise
    closed form; the break points are steps' ends (the step count stays small)."""
    ts = np.linspace(0.0, 3.0, 31)
    v = {"table": [[0.0, 0.0], [1.0, 1.0], [2.0, 1.0]], "interp": "linear"}
    tr = simulate(Unicycle(), {}, {"v": v, "omega": {"table": [[0.0, 0.0], [1.5, 0.0]]}},
                  (0.0, 3.0), ts=ts, rtol=1e-9, atol=1e-12)
    # v(t) = t on [0, 1], 1 afterwards (linear tables hold their end values): x = t²/2, then
    x = np.where(ts <= 1.0, ts**2 / 2, 0.5 + (ts - 1.0))
    np.testing.assert_allclose(tr["x"], x, rtol=0, atol=1e-11)
    assert tr.stats["num_steps"] < 20


def test_max_steps_stops_the_run_and_names_the_limit():
    tr = simulate(Unicycle(), {}, {"v": 1.0, "omega": {"sine": {"amplitude": 1.0,
                                                                "frequency": 5.0}}},
                  (0.0, 10.0), max_steps=4)
    assert tr.status == "failed" and "max_steps = 4" in tr.message
    assert tr.stats["num_steps"] == 4 and tr.t.size > 0


@pytest.mark.parametrize("name,n_ts", [("p3_reverse_jackknife", 2001), ("p4_forward", 7),
                                        ("p2_omni5_line_arc", 401)])
def test_one_loop_and_two_loops_give_the_same_run(name, n_ts):
    """The single-robot loop (steps in an inner loop, samples written by an outer one) and
    the form used under vmap (one loop) are the same method: the same steps, event and
    result, and samples and end point to rounding (XLA fuses the two programs' arithmetic
    differently) — with many samples per step, few, and an event."""
    scn = wmrsim.load_scenario(ROOT / "scenarios" / "guide1" / f"{name}.toml")
    with jax.enable_x64(True):
        x, u, p = sim.prepare(scn.model, scn.x0, scn.inputs, scn.params)
        t0, t1 = scn.t_span
        grid = jnp.linspace(t0, t1, n_ts)
        jumps, kinks = sim.break_times(u, t0, t1, sim.get_solver("dopri5"))

        def run(batched):
            return jax.device_get(jax.jit(lambda x: sim.solve_dopri5(
                scn.model, x, u, (t0, t1), p, ts=grid, rtol=1e-6, atol=1e-9,
                jump_ts=jnp.asarray(jumps), step_ts=jnp.asarray(kinks),
                max_steps=scn.max_steps, batched=batched))(jnp.asarray(x)))

        two, one = run(False), run(True)
    assert two["num_steps"] >= 10
    for key in ("event", "result", "num_steps", "num_rejected_steps"):
        np.testing.assert_array_equal(two[key], one[key], err_msg=key)
    for key in ("x", "x_end", "t_end"):
        np.testing.assert_allclose(two[key], one[key], rtol=1e-12, atol=1e-12, err_msg=key)
    if name == "p3_reverse_jackknife":
        assert np.any(two["event"]) and np.isinf(two["x"][-1]).all()


def test_dense_output_is_the_quartic_through_the_steps_values_and_slopes():
    """y(θ) = (((aθ + b)θ + c)θ + f0)θ + y0 takes the step's end value at θ = 1, its middle
    point at θ = ½ and the stage slopes f0, f1 at the ends (the conditions that define
    Dormand–Prince's dense output); a component that does not move in the step stays
    constant to the bit (a sampled controller's hold between its samples)."""
    from wmrsim.sim._dopri5 import dense_at, dense_terms

    rng = np.random.default_rng(5)
    y0, d1, dm, f0, f1 = rng.normal(size=(5, 50))
    a, b, c = dense_terms(d1, dm, f0, f1)
    np.testing.assert_allclose(a + b + c + f0, d1, rtol=0, atol=1e-13)
    np.testing.assert_allclose(4 * a + 3 * b + 2 * c + f0, f1, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a / 16 + b / 8 + c / 4 + f0 / 2, dm, rtol=0, atol=1e-13)
    hold = rng.normal(size=50) * 10.0 ** rng.integers(-3, 4, 50)
    z = np.zeros(50)
    coef = (*dense_terms(z, z, z, z), z, hold)
    for th in np.linspace(0.0, 1.0, 17):
        assert np.array_equal(dense_at(coef, th), hold)


def test_the_loops_rules_refuse_what_they_do_not_know():
    """A misspelt rule is an error, never another rule silently."""
    from wmrsim.sim._loop import ROBOT, Rules, block_rules

    for bad in ({"output": "once"}, {"sums": "exact"}, {"end_ulps": -1}, {"first_step": 0.0}):
        with pytest.raises(ValueError, match="Rules"):
            Rules(**bad)
    assert ROBOT.output == "split" and block_rules(np.max, 0.4, 0.3, True).output == "ends"
