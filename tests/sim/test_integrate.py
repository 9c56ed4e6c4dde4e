"""The simulation core (wmrsim.sim.integrate): accuracy, inputs inside the solver, batching,
gradients, compilation reuse, failure handling, argument checks and trajectories.

Accuracy is measured against closed-form solutions and against ``scipy.integrate.solve_ivp``
with a right-hand side written here in numpy, in units of the tolerance (as scipy's own tests
do). Every new model structure costs a compile (seconds on a small machine), so the tests share
a few: the unicycle and the bicycle with three-row linear tables on the 21-point grid ``TS``
(a constant is then written as a flat three-row table, see :func:`flat`).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.errors import InputError
from wmrsim.inputs.signals import Table, kink_times
from wmrsim.models import Bicycle, BicycleParams, Model, Unicycle
from wmrsim.sim import integrate as sim

T = 2.0
TS = np.linspace(0.0, T, 21)


def lin(rows) -> Table:
    """A linear-interpolation table from rows [[t, value], ...]."""
    r = np.asarray(rows, dtype=float)
    return Table(r[:, 0], r[:, 1], "linear")


def flat(value: float) -> Table:
    """A constant as a three-row linear table (same shapes as the time-varying tables)."""
    return lin([[0.0, value], [T / 2, value], [T, value]])


def circle(v, w, t, x0=(0.0, 0.0, 0.0)):
    """Exact unicycle pose (n, 3) for constant v, ω ≠ 0 from pose x0."""
    x, y, th = x0
    th_t = th + w * t
    return np.column_stack([x + v / w * (np.sin(th_t) - np.sin(th)),
                            y - v / w * (np.cos(th_t) - np.cos(th)), th_t])


def tol_units(x, ref, rtol, atol):
    """|x − ref| in units of the tolerance ``atol + rtol |ref|`` (scipy's convention)."""
    return np.abs(x - ref) / (atol + rtol * np.abs(ref))


# -- convergence ----------------------------------------------------------------------------

@pytest.mark.parametrize(("solver", "order", "steps"),
                         [("euler", 1, [20, 40, 80, 160]), ("rk4", 4, [5, 10, 20, 40])])
def test_fixed_step_convergence_order(solver, order, steps):
    """Global error at T ∝ dt^order on the unicycle circle (v, ω constant)."""
    v, w = 1.0, 1.3
    exact = circle(v, w, np.array([T]))[-1]
    errs = []
    for n in steps:
        tr = simulate(Unicycle(), {}, {"v": v, "omega": w}, (0.0, T), solver=solver, dt=T / n,
                      ts=[T])
        assert tr.status == "success" and tr.stats["num_steps"] == n
        errs.append(np.abs(tr.x[-1] - exact).max())
    slope = np.polyfit(np.log(T / np.array(steps)), np.log(errs), 1)[0]
    assert abs(slope - order) <= 0.2, (slope, errs)


def test_dopri5_error_scales_with_tolerance():
    """Adaptive dopri5: the global error shrinks with rtol and stays within a few tens of
    tolerances. Error-per-step control gives error ∝ tol^q with q between p/(p+1) = 5/6 and 1
    (tolerance proportionality)."""
    v, w, x0 = 1.0, 1.3, (0.2, -0.1, 0.4)
    exact = circle(v, w, TS, x0)
    rtols = [1e-4, 1e-6, 1e-8, 1e-10]
    errs, units = [], []
    for rtol in rtols:
        tr = simulate(Unicycle(), dict(zip(("x", "y", "theta"), x0)),
                      {"v": flat(v), "omega": flat(w)}, (0.0, T), ts=TS, rtol=rtol, atol=rtol)
        assert tr.status == "success"
        errs.append(np.abs(tr.x - exact).max())
        units.append(tol_units(tr.x, exact, rtol, rtol).max())
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert max(units) < 50, units
    q = np.polyfit(np.log(rtols), np.log(errs), 1)[0]
    assert 5 / 6 - 0.1 <= q <= 1.1, (q, errs)


# -- agreement with scipy -------------------------------------------------------------------

# Tables that start after t0 and end before t1: the end values hold outside (np.interp too).
V_ROWS = [[0.3, 1.0], [1.0, 1.5], [1.6, 0.8]]
W_ROWS = [[0.2, 0.4], [0.9, -0.6], [1.5, 1.1]]
B_ROWS = [[0.1, 0.2], [1.0, -0.3], [1.8, 0.4]]
X0 = (0.1, -0.2, 0.3)
BPARAMS = BicycleParams(d=0.7, b=0.2, r=0.1)


def interp(rows, t):
    r = np.asarray(rows)
    return np.interp(t, r[:, 0], r[:, 1])


def unicycle_np(t, q):
    v, w = interp(V_ROWS, t), interp(W_ROWS, t)
    return [v * math.cos(q[2]), v * math.sin(q[2]), w]


def bicycle_np(t, q):
    v, b = interp(V_ROWS, t), interp(B_ROWS, t)
    return [v * math.cos(q[2]), v * math.sin(q[2]), v * math.tan(b) / BPARAMS.d]


CASES = {
    "unicycle": (Unicycle(), {"v": V_ROWS, "omega": W_ROWS}, None, unicycle_np),
    "bicycle": (Bicycle(), {"v": V_ROWS, "beta_s": B_ROWS}, BPARAMS, bicycle_np),
}


@pytest.mark.parametrize("case", CASES)
def test_agrees_with_scipy_solve_ivp(case):
    """Time-varying (linear table) inputs, compared with DOP853 at 1e-13.

    The kinks of the tables make each step's error estimate less sharp, and local errors add
    up over ~10² steps: the global error stays below 10³ tolerances at every tolerance and
    shrinks with it. (A wrong interpolation rule or a wrong input time gives errors of order 1,
    i.e. 10⁶–10¹⁰ tolerances.)"""
    from scipy.integrate import solve_ivp

    model, rows, params, f = CASES[case]
    ref = solve_ivp(f, (0.0, T), X0, method="DOP853", t_eval=TS, rtol=1e-13, atol=1e-13)
    assert ref.status == 0
    errs = []
    for tol in (1e-8, 1e-10):
        tr = simulate(model, dict(zip(("x", "y", "theta"), X0)),
                      {k: lin(r) for k, r in rows.items()}, (0.0, T), params, ts=TS,
                      rtol=tol, atol=tol)
        assert tr.status == "success", tr.message
        units = tol_units(tr.x, ref.y.T, tol, tol)
        assert units.max() < 1e3, (tol, units.max())
        errs.append(np.abs(tr.x - ref.y.T).max())
        for name, r in rows.items():  # input columns are the tables at the sample times
            np.testing.assert_allclose(tr[name], interp(r, TS), rtol=0, atol=1e-15)
    assert errs[1] < errs[0] / 10
    if case == "bicycle":  # derived columns are exact functions of the inputs
        v, b = interp(V_ROWS, TS), interp(B_ROWS, TS)
        w = v * np.tan(b) / BPARAMS.d
        np.testing.assert_allclose(tr["omega"], w, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(tr["phi_dot_F"], v / np.cos(b) / BPARAMS.r, rtol=1e-13)


# -- inputs inside the solver ---------------------------------------------------------------

def test_step_input_is_integrated_exactly():
    """An omega step ("previous" table): the adaptive solver steps onto the jump time, so θ is
    the exact piecewise integral (to rounding) and x, y the two exact circle arcs."""
    tj, w1, w2, v = 1.25, 0.5, -0.8, 1.0
    ts = np.arange(17) * 0.125  # dyadic: the jump time is a sample time exactly
    tr = simulate(Unicycle(), {}, {"v": v, "omega": {"table": [[0.0, w1], [tj, w2]]}},
                  (0.0, T), ts=ts)
    assert tr.status == "success"
    theta = np.where(ts < tj, w1 * ts, w1 * tj + w2 * (ts - tj))
    np.testing.assert_allclose(tr["theta"], theta, rtol=0, atol=1e-12)
    first = circle(v, w1, np.minimum(ts, tj))
    exact = np.where((ts < tj)[:, None], first, circle(v, w2, ts - tj, first[-1]))
    assert tol_units(tr.x, exact, 1e-6, 1e-9).max() < 50
    # the input column follows the zero-order hold: the new value applies at the jump time
    i = int(np.flatnonzero(ts == tj)[0])
    assert tr["omega"][i - 1] == w1 and tr["omega"][i] == w2 and tr["omega"][-1] == w2
    assert np.all(tr["v"] == v)


# -- vmap and grad through solve ------------------------------------------------------------

@pytest.fixture(scope="module")
def batched_bicycle():
    """``jit(vmap(value_and_grad))`` of the bicycle's final x over (d, x0), with the tables as
    a shared argument: one compiled program serves the vmap and the grad tests.

    Returns ``((x(T), x(t) (n, 3)), (∂x(T)/∂d, ∂x(T)/∂signals))`` batched over the first axis.
    """
    import jax
    import jax.numpy as jnp

    def final_x(d, x0, signals, kinks):
        # simulate() steps onto the rows of linear tables (step_ts): so does this solve.
        out = sim.solve(Bicycle(), x0, signals, (0.0, T), BicycleParams(d=d, b=0.2, r=0.1),
                        ts=jnp.asarray(TS), rtol=1e-10, atol=1e-10, step_ts=kinks)
        return out["x"][-1, 0], out["x"]

    return jax.jit(jax.vmap(jax.value_and_grad(final_x, argnums=(0, 2), has_aux=True),
                            in_axes=(0, 0, None, None)))


def test_vmap_over_states_and_params_equals_individual_runs(batched_bicycle):
    # Smooth (single-slope) ramps: with kinks, batched and single runs may round differently,
    # take different (equally valid) steps and then differ by up to the global error (~10²
    # tolerances, see the scipy comparison); with a smooth field they agree to rounding.
    sig = (lin([[0.0, 0.8], [1.0, 1.0], [2.0, 1.2]]), lin([[0.0, 0.3], [1.0, 0.2], [2.0, 0.1]]))
    x0s = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [1.0, 2.0, -1.0]])
    ds = np.array([0.5, 0.7, 1.3])
    (_, xs), _ = batched_bicycle(ds, x0s, sig, kink_times(sig, 0.0, T))
    assert xs.shape == (3, TS.size, 3)
    import jax
    import jax.numpy as jnp

    # the same solve (diffrax's loop) robot by robot: simulate() runs wmrsim's own
    # Dormand–Prince loop, which agrees to the tolerance, not to rounding (test_loop_one_robot.py)
    @jax.jit
    def one(d, x0):
        return sim.solve(Bicycle(), x0, sig, (0.0, T), BicycleParams(d=d, b=0.2, r=0.1),
                         ts=jnp.asarray(TS), rtol=1e-10, atol=1e-10,
                         step_ts=kink_times(sig, 0.0, T))["x"]

    for i in range(3):
        alone = np.asarray(one(ds[i], jnp.asarray(x0s[i])))
        assert tol_units(np.asarray(xs[i]), alone, 1e-10, 1e-10).max() < 10
        tr = simulate(Bicycle(), x0s[i], {"v": sig[0], "beta_s": sig[1]}, (0.0, T),
                      BicycleParams(d=ds[i], b=0.2, r=0.1), ts=TS, rtol=1e-10, atol=1e-10)
        assert tol_units(np.asarray(xs[i]), tr.x, 1e-10, 1e-10).max() < 100


def test_grad_of_final_x_matches_finite_difference_and_closed_form(batched_bicycle):
    """x(T) = (d / tan β) sin(v T tan β / d) for constant v, β from rest at the origin:
    jax.grad w.r.t. the wheelbase d = central finite difference = analytic derivative."""
    v, beta, d, h = 1.0, 0.3, 0.7, 1e-4
    ds = np.array([d - h, d, d + h])
    # Constant tables have no kinks; one forced step at T/2 keeps the compiled program shared.
    ((xT, _), (dxdd, dsig)) = batched_bicycle(ds, np.zeros((3, 3)), (flat(v), flat(beta)),
                                              np.array([T / 2]))
    tb = math.tan(beta)
    w = v * tb / d
    np.testing.assert_allclose(np.asarray(xT), ds / tb * np.sin(v * T * tb / ds), rtol=1e-9)
    fd = (float(xT[2]) - float(xT[0])) / (2 * h)
    analytic = (math.sin(w * T) - w * T * math.cos(w * T)) / tb
    assert float(dxdd[1]) == pytest.approx(analytic, rel=1e-7)
    assert float(dxdd[1]) == pytest.approx(fd, rel=1e-5)
    # the gradient also reaches the input tables: a uniform change of the v table is ∂/∂v
    dxdv = float(np.sum(np.asarray(dsig[0].values[1])))
    assert dxdv == pytest.approx(T * math.cos(w * T), rel=1e-7)


# -- compile once per structure -------------------------------------------------------------

def test_new_params_and_input_values_do_not_retrace(monkeypatch):
    """A second bicycle run with other parameters, inputs and x0 (same shapes) traces, lowers
    and compiles nothing: no jax compile event, no rhs trace."""
    import jax
    import jax.numpy as jnp

    traces, events = [], []
    rhs = Bicycle.rhs

    def counting(self, t, x, u, p):
        traces.append(1)
        return rhs(self, t, x, u, p)

    def listener(event, duration, **kw):
        if event.startswith("/jax/core/compile/"):
            events.append(event)

    monkeypatch.setattr(Bicycle, "rhs", counting)
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        # the probes see what they should: a new function is traced and compiled
        jax.jit(lambda x: Bicycle().rhs(0.0, x, jnp.ones(2), BPARAMS) * 3.7)(jnp.zeros(3))
        assert traces and events

        def run(x0, v_rows, b_rows, params):
            return simulate(Bicycle(), x0, {"v": lin(v_rows), "beta_s": lin(b_rows)}, (0.0, T),
                            params, ts=TS, rtol=1e-8, atol=1e-8)

        tr1 = run({"theta": 0.1}, V_ROWS, B_ROWS, BPARAMS)
        n = len(traces)
        events.clear()
        tr2 = run({"x": 1.0}, [[0.0, 2.0], [0.5, 0.1], [1.9, 1.0]],
                  [[0.0, 0.1], [1.0, 0.2], [2.0, -0.4]], BicycleParams(d=1.1, b=0.3, r=0.05))
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert events == [], "new parameter or input values recompiled the simulation"
    assert len(traces) == n
    assert tr1.status == tr2.status == "success"
    assert tr2.params["d"] == 1.1 and not np.allclose(tr1.x, tr2.x)


# -- failures are results, not exceptions ---------------------------------------------------

class GrowthParams(eqx.Module):
    k: float = 1.0


@dataclass(frozen=True)
class Growth(Model):
    """ẋ = k x² + u. With k = 1, u = 0, x(0) = 1: x = 1/(1 − t), which blows up at t = 1."""

    name: ClassVar[str] = "growth"
    state_names = ("x",)
    state_units = ("1",)
    input_names = ("u",)
    input_units = ("1/s",)

    def default_params(self):
        return GrowthParams()

    def rhs(self, t, x, u, p):
        return p.k * x**2 + u


def blow_up_time(message: str) -> float:
    m = re.search(r"at t = (\S+) s", message)
    assert m, message
    return float(m.group(1))


def test_blow_up_gives_a_failed_trajectory():
    tr = simulate(Growth(), {"x": 1.0}, {"u": 0.0}, (0.0, 2.0), dt_out=0.03)
    assert tr.status == "failed" and not tr.ok
    assert "non-finite" in tr.message and "exceeded" in tr.message
    assert 1.0 <= blow_up_time(tr.message) < 1.001
    assert np.all(np.isfinite(tr.x)) and np.all(np.isfinite(tr.derived))
    assert 0.97 <= tr.t[-1] < 1.0 and tr.t.size == tr.x.shape[0] == tr.u.shape[0]
    # up to there, the kept samples are the solution; the relative error grows like the
    # sensitivity 1/(1 − t) of the blow-up (rtol = 1e-6)
    rel = np.abs(tr["x"] * (1 - tr.t) - 1)
    assert np.all(rel <= 2e-6 / (1 - tr.t)), rel.max()


def test_fixed_step_divergence_is_caught():
    tr = simulate(Growth(), {"x": 1.0}, {"u": 0.0}, (0.0, 2.0), solver="euler", dt=0.01)
    assert tr.status == "failed" and "exceeded" in tr.message
    # explicit Euler lags the true solution: it passes 1e12 shortly after t = 1
    t_bad = blow_up_time(tr.message)
    assert 1.0 < t_bad < 1.2 and tr.t[-1] < t_bad
    assert np.all(np.isfinite(tr.x)) and np.all(np.abs(tr.x) < sim.BLOW_UP)


def test_max_steps_too_small_names_max_steps():
    tr = simulate(Growth(), {"x": 1.0}, {"u": 0.0}, (0.0, 0.5), rtol=1e-10, atol=1e-10,
                  max_steps=3)
    assert tr.status == "failed"
    assert "max_steps = 3" in tr.message and "non-finite" not in tr.message
    assert 0 < tr.t.size < 101 and np.all(np.isfinite(tr.x))
    np.testing.assert_allclose(tr["x"], 1 / (1 - tr.t), rtol=1e-8)


# -- argument checks ------------------------------------------------------------------------

OK = {"model": Unicycle(), "x0": {}, "inputs": {"v": 1.0, "omega": 0.5}, "t_span": (0.0, 1.0)}


@pytest.mark.parametrize(
    ("change", "where", "fragment"),
    [
        ({"x0": {"z": 1.0}}, "x0", "unknown state 'z'"),
        ({"x0": {"theta": float("nan")}}, "x0", "not finite"),
        ({"x0": [0.0, 1.0]}, "x0", "expected 3 values"),
        ({"inputs": {"v": 1.0}}, "inputs", "missing input(s) omega"),
        ({"inputs": {"v": 1.0, "omega": 1.0, "omegq": 1.0}}, "inputs",
         "unknown input 'omegq' (did you mean 'omega'?)"),
        ({"inputs": [1.0, 0.5]}, "inputs", "mapping"),
        ({"inputs": {"v": 1.0, "omega": {"table": [[0.0, 1.0], [0.0, 2.0]]}}},
         "inputs.omega.table", "strictly increasing"),
        ({"inputs": {"v": 1.0, "omega": {"table": [[0.0, 1.0]], "interp": "cubic"}}},
         "inputs.omega.table", "interp = 'cubic'"),
        ({"inputs": {"v": "fast", "omega": 0.5}}, "inputs.v", "fast"),
        ({"t_span": (1.0, 0.0)}, "t_span", "t0 < t1"),
        ({"t_span": (0.0, float("inf"))}, "t_span", "finite"),
        ({"t_span": (float("nan"), 1.0)}, "t_span", "finite"),
        ({"t_span": 1.0}, "t_span", "(t0, t1)"),
        ({"rtol": 0.0}, "rtol", "in (0, 1)"),
        ({"rtol": -1e-6}, "rtol", "in (0, 1)"),
        ({"rtol": 10.0}, "rtol", "turns the error control off"),
        ({"atol": float("nan")}, "atol", "in (0, 1)"),
        ({"solver": "euler"}, "dt", "give dt > 0"),
        ({"solver": "rk4", "dt": -0.1}, "dt", "give dt > 0"),
        ({"solver": "dopri"}, "solver", "did you mean 'dopri5'?"),
        ({"dt_out": 0.0}, "dt_out", "> 0"),
        ({"max_steps": 0}, "max_steps", "from 1 to 10000000"),
        ({"max_steps": 2**64}, "max_steps", "from 1 to 10000000"),
        ({"solver": "euler", "dt": 1e-9}, "dt", "needs 1000000000 steps, more than max_steps"),
        ({"t_span": (0.0, 1e300)}, "t_span", "within ±1e+09 s"),
        ({"dt_out": 1e-12}, "dt_out", "at most 20000000"),
        ({"ts": [0.5, 0.2]}, "ts", "strictly increasing"),
        ({"ts": [0.5, 2.0]}, "ts", "within t_span"),
        ({"model": Bicycle(), "inputs": {"v": 1.0, "beta_s": 0.0},
          "params": BicycleParams(d=-1.0)}, "params.d", "wheelbase"),
    ],
)
def test_bad_arguments_raise_input_error_naming_the_argument(change, where, fragment):
    kw = {**OK, **change}
    args = [kw.pop(k) for k in ("model", "x0", "inputs", "t_span")]
    with pytest.raises(InputError) as e:
        simulate(*args, **kw)
    assert e.value.where == where
    assert fragment in str(e.value)


# -- Trajectory -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bicycle_traj():
    return simulate(Bicycle(), dict(zip(("x", "y", "theta"), X0)),
                    {"v": lin(V_ROWS), "beta_s": lin(B_ROWS)}, (0.0, T), BPARAMS, ts=TS,
                    rtol=1e-8, atol=1e-8)


def test_trajectory_columns_and_units(bicycle_traj):
    tr = bicycle_traj
    assert tr.names == ("x", "y", "theta", "v", "beta_s", "omega", "phi_dot_L", "phi_dot_R",
                        "phi_dot_F")
    assert tr.units == ("m", "m", "rad", "m/s", "rad", "rad/s", "rad/s", "rad/s", "rad/s")
    assert tr.unit("t") == "s" and tr.unit("theta") == "rad" and tr.unit("v") == "m/s"
    np.testing.assert_array_equal(tr["t"], TS)
    np.testing.assert_array_equal(tr["theta"], tr.x[:, 2])
    np.testing.assert_array_equal(tr["beta_s"], tr.u[:, 1])
    np.testing.assert_array_equal(tr["phi_dot_R"], tr.derived[:, 2])
    with pytest.raises(KeyError, match="no column 'z'"):
        tr["z"]
    assert tr.stats["solver"] == "dopri5" and tr.stats["num_steps"] > 0
    assert tr.params == {"d": 0.7, "b": 0.2, "r": 0.1} and tr.model == "bicycle"
    s = tr.summary()
    assert s["status"] == "success" and s["samples"] == TS.size and s["columns"]["t"] == "s"


def test_to_csv_round_trips(bicycle_traj, tmp_path):
    tr = bicycle_traj
    path = tmp_path / "trajectory.csv"
    tr.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == "t,x,y,theta,v,beta_s,omega,phi_dot_L,phi_dot_R,phi_dot_F"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data, tr.table())  # repr(float) round-trips exactly
    assert data.shape == (TS.size, 10)


def test_to_csv_is_atomic(bicycle_traj, tmp_path, monkeypatch):
    path = tmp_path / "trajectory.csv"

    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        bicycle_traj.to_csv(path)
    assert list(tmp_path.iterdir()) == []  # no target, no temporary file left
    path.write_text("old\n")
    with pytest.raises(OSError):
        bicycle_traj.to_csv(path)
    assert path.read_text() == "old\n" and list(tmp_path.iterdir()) == [path]
