"""Closed-loop control: oracles for the controllers, the sampled hold and the gradient."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.control import (
    CONTROLLERS,
    Circle,
    ClosedLoop,
    ConstantSpeed,
    Line,
    Reference,
    get_controller,
)
from wmrsim.control.controllers.kanayama import Kanayama, KanayamaGains
from wmrsim.control.controllers.lqr import LQR, care, design
from wmrsim.errors import InputError
from wmrsim.models import Bicycle, Unicycle
from wmrsim.models.trailers import Trailers

CIRCLE = Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.5))
X0 = {"x": 0.3, "y": -2.3, "theta": 0.2}
U0 = {"v": 0.0, "omega": 0.0}


def loop_params(loop, ref=CIRCLE, gains=None):
    p = eqx.tree_at(lambda q: q.reference, loop.default_params(), ref)
    if gains is not None:
        p = eqx.tree_at(lambda q: q.controller, p, gains)
    return p


def kanayama_v(traj, gains):
    """Kanayama's Lyapunov function on the samples, recomputed in numpy from the columns."""
    x, y, th = traj["x"], traj["y"], traj["theta"]
    xr, yr, thr = traj["ref_x"], traj["ref_y"], traj["ref_theta"]
    ex = np.cos(th) * (xr - x) + np.sin(th) * (yr - y)
    ey = -np.sin(th) * (xr - x) + np.cos(th) * (yr - y)
    eth = np.angle(np.exp(1j * (thr - th)))
    return 0.5 * (ex**2 + ey**2) + (1 - np.cos(eth)) / gains.ky


@pytest.mark.parametrize("ref", [CIRCLE, Reference(Line(0.0, 0.0, 0.3), ConstantSpeed(0.8))])
def test_kanayama_lyapunov_is_non_increasing(ref):
    g = KanayamaGains(1.5, 6.0, 2.0)
    loop = ClosedLoop(Unicycle(), Kanayama())
    tr = simulate(loop, {"x": -0.4, "y": 0.5 - (2.0 if ref is CIRCLE else 0.0), "theta": 1.0},
                  U0, (0.0, 15.0), loop_params(loop, ref, g), rtol=1e-10, atol=1e-12,
                  dt_out=0.01)
    assert tr.ok
    V = kanayama_v(tr, g)
    assert V[0] > 0.1
    assert np.diff(V).max() <= 1e-9 * V[0]
    assert V[-1] < 1e-3 * V[0]          # and it converges


def test_lqr_eigenvalues_match_an_independent_riccati_solution():
    plant = Trailers(n=2)
    pp = plant.default_params()
    states = ["y_2", "theta_2", "theta_1", "theta_0"]
    Q, R = np.diag([1.0, 2.0, 3.0, 4.0]), np.diag([1.0, 50.0])
    idx, gains, info = design(plant, pp, states, {}, {"v_0": -0.3}, Q, R)
    A, B = info["A"], info["B"]
    # the independent solution: eigenvectors of the Hamiltonian's stable eigenvalues,
    # P = U₂ U₁⁻¹ (care itself uses an ordered Schur form)
    n = A.shape[0]
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    U = V[:, np.real(w) < 0]
    assert U.shape[1] == n
    P = np.real(U[n:] @ np.linalg.inv(U[:n]))
    K = np.linalg.solve(R, B.T @ P)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.abs(res).max() < 1e-9 * np.abs(Q).max()
    np.testing.assert_allclose(np.asarray(gains.K), K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(care(A, B, Q, R), P, rtol=1e-8, atol=1e-10)
    # the simulated closed loop's own linearisation (jacfwd of ClosedLoop.rhs)
    loop = ClosedLoop(plant, LQR(idx))
    p = eqx.tree_at(lambda q: q.controller, loop.default_params(), gains)
    x_op = jnp.zeros(len(loop.state_names))
    J = np.asarray(jax.jit(jax.jacfwd(lambda x: loop.rhs(0.0, x, jnp.zeros(2), p)))(x_op))
    Acl = J[np.ix_(idx, idx)]
    want = np.sort_complex(np.linalg.eigvals(A - B @ K))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)), want, rtol=1e-8,
                               atol=1e-10)
    assert np.all(want.real < 0)


def test_lqr_refuses_an_uncontrollable_design():
    plant = Trailers(n=1)
    with pytest.raises(InputError, match="stabilisable"):
        design(plant, plant.default_params(), ["theta_1", "theta_0"], {}, {"v_0": 0.0},
               None, None)


def test_sampled_loop_converges_to_the_continuous_one_at_first_order():
    cont = ClosedLoop(Unicycle(), Kanayama())
    ref = simulate(cont, X0, U0, (0.0, 4.0), loop_params(cont), rtol=1e-11, atol=1e-12)
    errs = []
    for hz in (20, 40, 80):
        loop = ClosedLoop(Unicycle(), Kanayama(), 1.0 / hz)
        tr = simulate(loop, X0, U0, (0.0, 4.0), loop_params(loop), rtol=1e-11, atol=1e-12)
        assert tr.ok
        # never a sample skipped: one at t0 and one at every k T < t1
        assert tr["samples"][-1] == 4 * hz
        errs.append(np.abs(tr.x[-1, :3] - ref.x[-1, :3]).max())
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.1), orders


def test_sampled_hold_is_constant_between_samples_and_rate_limited():
    loop = ClosedLoop(Unicycle(), Kanayama(), 0.1)
    p = loop_params(loop)
    p = eqx.tree_at(lambda q: (q.u_min, q.u_max, q.rate_max), p,
                    (np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([np.inf, 2.0])))
    tr = simulate(loop, {**X0, "theta": 2.0}, U0, (0.0, 3.0), p, dt_out=0.025)
    w = tr["omega_applied"]
    k = np.floor(tr.t / 0.1 + 1e-9)
    for j in np.unique(k)[:-1]:
        assert np.ptp(w[k == j]) == 0.0
    steps = np.abs(np.diff(w))
    assert steps.max() <= 2.0 * 0.1 + 1e-12 and np.abs(w).max() <= 1.0
    assert (np.abs(tr["omega_cmd"] - w) > 1e-9).any()       # the limits did bind


def test_sampled_loop_is_refused_where_resets_are_not_applied():
    loop = ClosedLoop(Unicycle(), Kanayama(), 0.1)
    with pytest.raises(InputError, match="dopri5"):
        simulate(loop, X0, U0, (0.0, 1.0), loop_params(loop), solver="tsit5")


def test_gradient_of_tracking_cost_matches_finite_differences():
    from wmrsim.inputs import Table
    from wmrsim.sim import solve

    loop = ClosedLoop(Unicycle(), Kanayama())
    ts = jnp.linspace(0.0, 6.0, 61)
    zero = Table(jnp.zeros(1), jnp.zeros(1))
    x0 = jnp.array([0.3, -2.3, 0.2])
    base = loop_params(loop)
    col = loop.derived_names.index("e_cross")

    def cost(k):
        p = eqx.tree_at(lambda q: q.controller, base, KanayamaGains(k[0], k[1], k[2]))
        out = solve(loop, x0, (zero, zero), (0.0, 6.0), p, ts=ts, rtol=1e-10, atol=1e-12)
        return jnp.mean(out["derived"][:, col] ** 2)

    k = jnp.array([1.0, 4.0, 3.0])
    with jax.enable_x64(True):
        g = np.asarray(jax.jit(jax.grad(cost))(k))
        c = jax.jit(cost)
        fd = []
        for i in range(3):
            h = 1e-5 * np.eye(3)[i]
            fd.append((float(c(k + h)) - float(c(k - h))) / 2e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-9)


def test_registry_and_bad_names():
    assert {"kanayama", "pure_pursuit", "lqr"} <= set(CONTROLLERS)
    with pytest.raises(InputError, match="did you mean 'kanayama'"):
        get_controller("kanayma")


@pytest.mark.slow
def test_a_batch_of_sampled_loops_holds_like_single_runs():
    from wmrsim import simulate_batch

    p = loop_params(ClosedLoop(Unicycle(), Kanayama(), 0.05))
    loop = ClosedLoop(Unicycle(), Kanayama(), 0.05, defaults=p)   # the batch's structure
    x0s = np.array([[0.3, -2.3, 0.2, 0, 0, 0, 0, 0], [-0.2, -1.8, -0.4, 0, 0, 0, 0, 0]])
    b = simulate_batch(loop, x0s, U0, (0.0, 3.0), p, dt_out=0.1, method="vmap")
    tight = simulate_batch(loop, x0s, U0, (0.0, 3.0), p, dt_out=0.1, rtol=1e-10, atol=1e-12)
    assert tight.stats["method"] == "stacked"      # the stacked block applies the holds too
    for i in range(2):
        tr = simulate(loop, x0s[i], U0, (0.0, 3.0), p, dt_out=0.1)
        np.testing.assert_allclose(b.robot(i).x, tr.x, rtol=1e-12, atol=1e-12)
        ref = simulate(loop, x0s[i], U0, (0.0, 3.0), p, dt_out=0.1, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(tight.robot(i).x, ref.x, rtol=0, atol=1e-8)
    assert np.all(b.final("samples") == 60) and np.all(tight.final("samples") == 60)
    with pytest.raises(InputError, match="dopri5"):
        simulate_batch(loop, x0s, U0, (0.0, 3.0), p, method="stacked", solver="tsit5")


@pytest.mark.parametrize("name,plant,gain,bad", [
    ("kanayama", Unicycle(), "ky", 0.0), ("off_axle", Unicycle(), "b", 0.0),
    ("off_axle", Unicycle(), "k", -1.0), ("pure_pursuit", Unicycle(), "lookahead", 0.0),
    ("stanley", Bicycle(), "k", 0.0), ("stanley", Bicycle(), "k_soft", -0.1),
    ("rear_wheel", Bicycle(), "k_theta", 0.0)])
def test_gains_outside_their_range_are_refused_by_name(name, plant, gain, bad):
    from wmrsim.control import CONTROLLERS

    ctrl = CONTROLLERS[name]()
    p = ctrl.default_params(plant)
    ctrl.validate_params(p)                       # the defaults pass
    with pytest.raises(InputError, match=f"controller.gains.{gain}"):
        ctrl.validate_params(eqx.tree_at(lambda q: getattr(q, gain), p, bad))
