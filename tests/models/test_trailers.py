"""The tractor with N trailers (wmrsim.models.trailers): docs/physics.md §2 checked exactly.

* the right-hand side is Guide 1's eq. 14 (S(q) built from G, J_2, J_1 as Guide 1 writes it);
* hitch velocities agree from both sides and every axle moves along its heading (autodiff of
  the chain formula against the right-hand side), and the chain formula holds along
  simulated trajectories (an augmented model integrates every P_i independently);
* steady turns: R_i² = R_{i−1}² + Lh_i² − L_i², v_i/v_{i−1} = R_i/R_{i−1}, ω_i = ω0, stability
  forward vs reverse with the eigenvalues −v_i/L_i; the straight-line decay of β_1, spin in
  place on and off the axle, the non-minimum-phase step response; for N = 0, 1, 2 and 12 and
  negative, zero and positive hitch offsets, with and without a skid-steer ICR offset
  (simulated laws of the first joint use N = 2: joints act only downstream);
* the ``euler`` solver at dt = 0.01 reproduces a hand-written explicit-Euler loop of eq. 14;
* the jackknife event is located at the closed-form time and reported; bad input is an
  InputError naming the key; an infeasible turn is a clear report.

Simulations share compiled programs: constant inputs and the 501-point grid of the bundled
p3 scenarios (``grid``), one structure per N.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.errors import InputError
from wmrsim.inputs.signals import Table
from wmrsim.models.trailer_turns import (
    chain_positions,
    chain_speeds,
    min_turn_radius,
    offtracking,
    state_from_tractor,
    steady_turn,
)
from wmrsim.models.trailers import TrailerParams, Trailers
from wmrsim.scenario.load import load_scenario
from wmrsim.scenario.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
GUIDE = ROOT / "scenarios" / "guide1"
TOL = {"rtol": 1e-10, "atol": 1e-12}

# (L, Lh) chains: positive, zero and negative hitch offsets, mixed, long.
CHAINS = {
    "seed": ([0.66, 0.66], [0.2, 0.2]),
    "on_axle": ([0.8, 0.5], [0.0, 0.0]),
    "front": ([0.7, 0.6], [-0.25, -0.1]),
    "mixed3": ([0.5, 1.1, 0.7], [0.3, -0.2, 0.0]),
    "one": ([0.9], [0.35]),
    "none": ([], []),
    "long12": ([0.6 + 0.05 * i for i in range(12)], [0.3 * math.sin(i) for i in range(12)]),
}


@cache
def fns(n: int):
    """Jitted ``rhs(x, u, p)`` and ``derived(x, u, p)`` of ``Trailers(n)`` (compiled once per
    N and reused by the tests that evaluate them many times)."""
    m = Trailers(n)
    return (jax.jit(lambda x, u, p: m.rhs(0.0, x, u, p)),
            jax.jit(lambda x, u, p: m.derived(0.0, x, u, p)))


#: A second trailer behind the one a test is about (the N = 2 program is then shared):
#: joints act only downstream, so the first joint's laws do not depend on it.
TAIL = (0.5, 0.1)


def grid(T: float) -> np.ndarray:
    return np.linspace(0.0, T, 501)


def params(L, Lh, x_icr=0.0) -> TrailerParams:
    return TrailerParams(np.asarray(L, float), np.asarray(Lh, float), float(x_icr))


def t_(a):
    return np.array([np.cos(a), np.sin(a)])


def n_(a):
    return np.array([-np.sin(a), np.cos(a)])


def J(beta, L, Lh):
    """Guide 1's J_i(β_i)."""
    return np.array([[-Lh / L * np.cos(beta), np.sin(beta) / L],
                     [Lh * np.sin(beta), np.cos(beta)]])


def guide1_S(q, L, Lh):
    """Guide 1's S(q) of eq. 14 for N = 2, written as Guide 1 writes it."""
    x2, y2, th2, th1, th0 = q
    b1, b2 = th0 - th1, th1 - th2
    G = np.array([[0.0, np.cos(th2)], [0.0, np.sin(th2)], [1.0, 0.0]])
    J1, J2 = J(b1, L[0], Lh[0]), J(b2, L[1], Lh[1])
    return np.vstack([G @ J2 @ J1, np.array([[1.0, 0.0]]) @ J1, np.array([[1.0, 0.0]])])


def general_S(q, L, Lh):
    """S(q) for any N ≥ 1: [G(q_N) J_N ⋯ J_1; [1 0] J_{N−1} ⋯ J_1; …; [1 0]]."""
    n = len(L)
    th = q[2:][::-1]
    prods = [np.eye(2)]
    for i in range(n):
        prods.append(J(th[i] - th[i + 1], L[i], Lh[i]) @ prods[-1])
    G = np.array([[0.0, np.cos(th[n])], [0.0, np.sin(th[n])], [1.0, 0.0]])
    rows = [G @ prods[n]] + [prods[i][:1] for i in range(n - 1, -1, -1)]
    return np.vstack(rows)


def random_state(rng, n):
    th = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.uniform(-1.2, 1.2, n + 1))
    return np.concatenate([rng.normal(size=2), th[::-1]])


# -- structure and names --------------------------------------------------------------------

def test_state_input_and_column_names_follow_guide1():
    m = Trailers(2)
    assert m.state_names == ("x_2", "y_2", "theta_2", "theta_1", "theta_0")
    assert m.input_names == ("omega_0", "v_0")
    cols = m.state_names + m.input_names + m.derived_names
    for i in range(3):
        assert {f"x_{i}", f"y_{i}", f"theta_{i}"} <= set(cols)
    for i in (1, 2):
        assert {f"beta_{i}", f"v_{i}", f"omega_{i}", f"xh_{i}", f"yh_{i}"} <= set(cols)
    assert len(cols) == len(set(cols))
    m0 = Trailers(0)
    assert m0.state_names == ("x_0", "y_0", "theta_0") and m0.derived_names == ()
    assert m0.event_names == ()
    # structure: N and the jackknife settings; the numbers are parameters
    assert Trailers(2) != Trailers(3) and Trailers(2) != Trailers(2, jackknife=False)
    assert Trailers(2) != Trailers(2, jackknife_limit=1.0)


def test_trace_size_does_not_grow_with_n():
    """The joint recurrence is a lax.scan: the traced right-hand side of N = 1000 has as many
    equations as that of N = 10 (compile time independent of N)."""
    sizes = []
    for n in (10, 1000):
        m = Trailers(n)
        x, u = jnp.zeros(n + 3), jnp.array([0.1, 0.5])
        jx = jax.make_jaxpr(lambda x, u, p, m=m: m.rhs(0.0, x, u, p))(x, u, m.default_params())
        jd = jax.make_jaxpr(lambda x, u, p, m=m: m.derived(0.0, x, u, p))(x, u,
                                                                         m.default_params())
        sizes.append((len(jx.jaxpr.eqns), len(jd.jaxpr.eqns)))
    assert sizes[0] == sizes[1]


# -- the right-hand side --------------------------------------------------------------------

@pytest.mark.parametrize("chain", ["seed", "on_axle", "front"])
def test_rhs_is_guide1_eq14(chain):
    L, Lh = CHAINS[chain]
    p = params(L, Lh)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, u = random_state(rng, 2), rng.normal(size=2)
        np.testing.assert_allclose(fns(2)[0](jnp.asarray(q), jnp.asarray(u), p),
                                   guide1_S(q, L, Lh) @ u, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("chain", ["mixed3", "one", "long12"])
def test_rhs_is_the_product_of_joint_jacobians(chain):
    L, Lh = CHAINS[chain]
    n = len(L)
    m, p = Trailers(n), params(L, Lh)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, u = random_state(rng, n), rng.normal(size=2)
        np.testing.assert_allclose(fns(n)[0](jnp.asarray(q), jnp.asarray(u), p),
                                   general_S(q, L, Lh) @ u, rtol=1e-12, atol=1e-13)
        w, v = chain_speeds(q, u[0], u[1], L, Lh)
        d = dict(zip(m.derived_names, np.asarray(fns(n)[1](jnp.asarray(q), jnp.asarray(u),
                                                            p))))
        np.testing.assert_allclose([d[f"v_{i}"] for i in range(1, n + 1)], v[1:], rtol=1e-12,
                                   atol=1e-13)
        np.testing.assert_allclose([d[f"omega_{i}"] for i in range(1, n + 1)], w[1:],
                                   rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize(("chain", "x_icr"), [("seed", 0.0), ("front", 0.0), ("mixed3", 0.12),
                                              ("long12", -0.08), ("none", 0.1)])
def test_hitch_velocity_is_continuous_and_axles_do_not_slip(chain, x_icr):
    """d/dt of the chain formula (autodiff, along ẋ = rhs) gives, for every hitch H_i, the
    same velocity computed from segment i−1 and from segment i (docs/physics.md §2.2); every axle
    midpoint moves along its heading at v_i; the skid-steer tractor's also sideways at
    −x_icr ω0."""
    L, Lh = CHAINS[chain]
    n = len(L)
    m, p = Trailers(n), params(L, Lh, x_icr)
    names = m.derived_names
    rng = np.random.default_rng(7)

    def positions(x):
        d = fns(n)[1](x, jnp.zeros(2), p)
        px = [x[0] if i == n else d[names.index(f"x_{i}")] for i in range(n + 1)]
        py = [x[1] if i == n else d[names.index(f"y_{i}")] for i in range(n + 1)]
        hx = [d[names.index(f"xh_{i}")] for i in range(1, n + 1)]
        hy = [d[names.index(f"yh_{i}")] for i in range(1, n + 1)]
        return jnp.stack([jnp.stack(px), jnp.stack(py)], -1), (
            jnp.stack([jnp.stack(hx), jnp.stack(hy)], -1) if n else jnp.zeros((0, 2)))

    for _ in range(5):
        q, u = random_state(rng, n), rng.normal(size=2)
        xd = fns(n)[0](jnp.asarray(q), jnp.asarray(u), p)
        (P, H), (Pd, Hd) = jax.jvp(positions, (jnp.asarray(q),), (xd,))
        P, H, Pd, Hd = (np.asarray(a) for a in (P, H, Pd, Hd))
        w, v = chain_speeds(q, u[0], u[1], L, Lh, x_icr)
        th = q[2:][::-1]
        np.testing.assert_allclose(P, chain_positions(q, L, Lh)[0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(Pd[0], v[0] * t_(th[0]) - x_icr * u[0] * n_(th[0]),
                                   rtol=1e-12, atol=1e-12)
        for i in range(1, n + 1):
            np.testing.assert_allclose(Pd[i], v[i] * t_(th[i]), rtol=1e-12, atol=1e-12)
            lat = -x_icr * u[0] * n_(th[0]) if i == 1 else 0.0
            from_front = v[i - 1] * t_(th[i - 1]) - Lh[i - 1] * w[i - 1] * n_(th[i - 1]) + lat
            from_back = v[i] * t_(th[i]) + L[i - 1] * w[i] * n_(th[i])
            np.testing.assert_allclose(Hd[i - 1], from_front, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(Hd[i - 1], from_back, rtol=1e-12, atol=1e-12)
            # the hitch is Lh behind the axle in front and L ahead of its own axle
            np.testing.assert_allclose(H[i - 1], P[i - 1] - Lh[i - 1] * t_(th[i - 1]),
                                       atol=1e-13)
            np.testing.assert_allclose(H[i - 1], P[i] + L[i - 1] * t_(th[i]), atol=1e-13)


# -- steady turning -------------------------------------------------------------------------

@pytest.mark.parametrize(("chain", "x_icr"), [("seed", 0.0), ("on_axle", 0.0), ("front", 0.0),
                                              ("mixed3", 0.0), ("one", 0.15), ("long12", 0.0),
                                              ("none", 0.2), ("seed", -0.1)])
@pytest.mark.parametrize(("w0", "v0"), [(0.1, 0.5), (-0.2, 1.3), (0.15, -0.9)])
def test_steady_turn_is_an_equilibrium_of_the_model(chain, x_icr, w0, v0):
    """R_i² = R_{i−1}² + Lh_i² − L_i² (with Lh_1 + x_icr), v_i/v_{i−1} = R_i/R_{i−1}; at the
    steady joint angles every θ̇_i = ω0 (β̇ = 0), v_i = ω0 R_i, and every axle midpoint lies
    |R_i| from one centre C = Q + R_0 n(θ0) on its own axle line (Q = P_0 + x_icr t(θ0))."""
    L, Lh = CHAINS[chain]
    n = len(L)
    st = steady_turn(L, Lh, w0, v0, x_icr)
    assert st.kind == "turn" and st.exists and st.first_infeasible is None
    R = np.array(st.R)
    lh = np.array(Lh, float)
    if n:
        lh[0] += x_icr
    assert R[0] == pytest.approx(v0 / w0, rel=1e-15)
    for i in range(1, n + 1):
        assert R[i] ** 2 == pytest.approx(R[i - 1] ** 2 + lh[i - 1] ** 2 - L[i - 1] ** 2,
                                          rel=1e-12)
        assert np.sign(R[i]) == np.sign(R[i - 1])  # v_i has the sign of v_{i−1}
        assert st.v[i] / st.v[i - 1] == pytest.approx(R[i] / R[i - 1], rel=1e-12)
    np.testing.assert_allclose(st.eigenvalues, [-st.v[i + 1] / L[i] for i in range(n)])
    assert st.stable is ((v0 > 0) if n else None)

    m, p = Trailers(n), params(L, Lh, x_icr)
    x0 = state_from_tractor(0.3, -0.2, 0.7, st.beta, L, Lh)
    q = np.array([x0[k] for k in m.state_names])
    u = jnp.array([w0, v0])
    xd = np.asarray(fns(n)[0](jnp.asarray(q), u, p))
    np.testing.assert_allclose(xd[2:], w0, rtol=1e-12)
    d = dict(zip(m.derived_names, np.asarray(fns(n)[1](jnp.asarray(q), u, p))))
    for i in range(1, n + 1):
        assert d[f"v_{i}"] == pytest.approx(w0 * R[i], rel=1e-12)
    P, _ = chain_positions(q, L, Lh)
    th = q[2:][::-1]
    C = P[0] + x_icr * t_(th[0]) + R[0] * n_(th[0])
    for i in range(n + 1):
        Q = P[i] + (x_icr * t_(th[0]) if i == 0 else 0.0)
        np.testing.assert_allclose(C - Q, R[i] * n_(th[i]), atol=1e-12)


def test_steady_turn_stability_eigenvalues_are_the_jacobian_of_the_joint_dynamics():
    """λ_i = −v_i/L_i are the eigenvalues of ∂β̇/∂β at the equilibrium (forward: all < 0,
    reversing: all > 0)."""
    L, Lh = CHAINS["mixed3"]
    m, p = Trailers(3), params(L, Lh)
    for w0, v0 in ((0.3, 0.8), (-0.3, -0.8)):
        st = steady_turn(L, Lh, w0, v0)

        def beta_dot(beta, w0=w0, v0=v0):
            th = jnp.concatenate([jnp.zeros(1), -jnp.cumsum(beta)])  # θ_0 = 0, θ_i = θ_{i−1} − β_i
            q = jnp.concatenate([jnp.zeros(2), th[::-1]])
            thd = m.rhs(0.0, q, jnp.array([w0, v0]), p)[2:][::-1]
            return thd[:-1] - thd[1:]

        b = jnp.asarray(st.beta)
        np.testing.assert_allclose(jax.jit(beta_dot)(b), 0.0, atol=1e-13)
        eig = np.sort(np.linalg.eigvals(np.asarray(jax.jit(jax.jacfwd(beta_dot))(b))).real)
        np.testing.assert_allclose(eig, np.sort(st.eigenvalues), rtol=1e-10)
        assert st.stable is (v0 > 0)


def test_steady_turn_without_equilibrium_is_reported():
    L, Lh = CHAINS["seed"]
    r_min = min_turn_radius(L, Lh)
    assert r_min == pytest.approx(math.sqrt(max(0.66**2 - 0.04, 2 * (0.66**2 - 0.04))))
    ok = steady_turn(L, Lh, 0.5 / (r_min * 1.001), 0.5)
    assert ok.exists
    bad = steady_turn(L, Lh, 0.5 / (r_min * 0.999), 0.5)
    assert not bad.exists and bad.first_infeasible == 2 and bad.stable is None
    assert "trailer 2" in bad.message and f"{r_min:.4g}" in bad.message
    assert math.isnan(bad.R[2]) and math.isnan(bad.beta[1])
    d = bad.as_dict()
    assert d["R"][2] is None and json.dumps(d)
    # spin in place: an equilibrium exists only for |Lh| > L, with the trailer pulled forward
    assert not steady_turn([0.66], [0.2], 0.5, 0.0).exists
    sp = steady_turn([0.3], [0.5], 0.5, 0.0)
    assert sp.kind == "spin" and sp.exists and sp.R[1] == pytest.approx(0.4) and sp.stable
    # straight line and rest
    st = steady_turn(L, Lh, 0.0, -0.4)
    assert st.kind == "straight" and st.beta == (0.0, 0.0) and st.stable is False
    assert steady_turn(L, Lh, 0.0, 0.0).kind == "rest"
    with pytest.raises(InputError):
        steady_turn(L, Lh, math.nan, 1.0)
    with pytest.raises(InputError, match="L"):
        steady_turn([0.5, -0.1], [0.0, 0.0], 0.1, 1.0)


@pytest.mark.parametrize("Lh", [-0.3, 0.0, 0.3])
def test_forward_turn_settles_on_the_steady_state(Lh):
    """From straight on R_0 = 2 m: after 25 s the joint angles and the trailers' radii
    v_i/ω_i are the predicted ones; the first joint's deviation decays at λ_1 = −v_1/L_1."""
    L = 0.66
    w0, v0 = 0.25, 0.5
    st = steady_turn([L, TAIL[0]], [Lh, TAIL[1]], w0, v0)
    tr = simulate(Trailers(2), {}, {"omega_0": w0, "v_0": v0}, (0.0, 25.0),
                  params([L, TAIL[0]], [Lh, TAIL[1]]), ts=grid(25.0), **TOL)
    assert tr.status == "success", tr.message
    for i, tol in ((1, 1e-8), (2, 1e-6)):  # joint 2 settles after joint 1 (a cascade)
        assert tr[f"beta_{i}"][-1] == pytest.approx(st.beta[i - 1], abs=tol)
        assert tr[f"v_{i}"][-1] / tr[f"omega_{i}"][-1] == pytest.approx(st.R[i], abs=10 * tol)
    dev = np.abs(tr["beta_1"] - st.beta[0])
    win = (dev < 1e-3) & (dev > 1e-6)
    rate = np.polyfit(tr.t[win], np.log(dev[win]), 1)[0]
    assert rate == pytest.approx(st.eigenvalues[0], rel=1e-2)


def test_reversing_on_the_circle_is_unstable():
    """Reversing along the same circle from the steady angle + 1e-6 rad: the deviation grows
    at +v_1/L_1 > 0 (the eigenvalue of the reversed equilibrium)."""
    L, Lh, w0, v0 = [0.66, TAIL[0]], [0.2, TAIL[1]], -0.25, -0.5
    st = steady_turn(L, Lh, w0, v0)
    assert st.stable is False and min(st.eigenvalues) > 0
    x0 = state_from_tractor(0.0, 0.0, 0.0, [st.beta[0] + 1e-6, st.beta[1]], L, Lh)
    tr = simulate(Trailers(2), x0, {"omega_0": w0, "v_0": v0}, (0.0, 25.0), params(L, Lh),
                  ts=grid(25.0), **TOL)
    dev = np.abs(tr["beta_1"] - st.beta[0])
    assert dev.max() > 1e-2
    win = (dev < 1e-3) & (dev > 3e-6)
    rate = np.polyfit(tr.t[win], np.log(dev[win]), 1)[0]
    assert rate == pytest.approx(st.eigenvalues[0], rel=1e-2)


@pytest.mark.parametrize("chain", ["seed", "long12"])
def test_a_chain_started_at_the_steady_turn_stays_there(chain):
    L, Lh = CHAINS[chain]
    n = len(L)
    w0, v0 = 0.2, 0.9
    st = steady_turn(L, Lh, w0, v0)
    x0 = state_from_tractor(0.0, 0.0, 0.0, st.beta, L, Lh)
    tr = simulate(Trailers(n), x0, {"omega_0": w0, "v_0": v0}, (0.0, 10.0), params(L, Lh),
                  ts=grid(10.0), **TOL)
    assert tr.status == "success", tr.message
    B = np.column_stack([tr[f"beta_{i}"] for i in range(1, n + 1)])
    np.testing.assert_allclose(B, np.tile(st.beta, (tr.t.size, 1)), atol=1e-8)
    for i in range(n + 1):  # every axle midpoint on its circle about the common centre
        c = (0.0, st.R[0])
        r = np.hypot(tr[f"x_{i}"] - c[0], tr[f"y_{i}"] - c[1])
        np.testing.assert_allclose(r, abs(st.R[i]), atol=1e-8)
        np.testing.assert_allclose(tr[f"theta_{i}"], tr[f"theta_{i}"][0] + w0 * tr.t,
                                   atol=1e-8)


# -- straight lines, spin in place, non-minimum phase ---------------------------------------

@pytest.mark.parametrize("Lh", [-0.2, 0.0, 0.4])
def test_straight_line_decay_of_beta_1(Lh):
    """ω0 = 0: tan(β_1/2) = tan(β_1(0)/2) exp(−v0 t / L_1) for any Lh_1, whatever trails
    behind (downstream trailers do not act upstream)."""
    L, v0, b0 = 0.7, 0.6, 1.2
    exact = 2 * np.arctan(np.tan(b0 / 2) * np.exp(-v0 * grid(8.0) / L))
    for tail in (TAIL, (1.5, -0.3)):
        tr = simulate(Trailers(2), {"theta_0": b0}, {"omega_0": 0.0, "v_0": v0}, (0.0, 8.0),
                      params([L, tail[0]], [Lh, tail[1]]), ts=grid(8.0), **TOL)
        np.testing.assert_allclose(tr["beta_1"], exact, atol=1e-8)


def test_reversing_straight_jackknifes_at_the_closed_form_time():
    """v0 < 0, ω0 = 0: β_1 grows as tan(β/2) = tan(β0/2) exp(|v0| t / L) and reaches the limit
    π/2 at t* = (L/|v0|) ln(1 / tan(β0/2)): the run stops there, status "event". (A 100 m second
    trailer barely turns, so |β_2| ≈ β_1 − β0 stays below the limit: joint 1 jackknifes.)"""
    L, Lh, v0, b0 = [0.66, 100.0], [0.2, 0.0], -0.3, 0.05
    t_star = L[0] / abs(v0) * math.log(1 / math.tan(b0 / 2))
    m = Trailers(2)
    tr = simulate(m, {"theta_0": b0}, {"omega_0": 0.0, "v_0": v0}, (0.0, 25.0),
                  params(L, Lh), ts=grid(25.0), **TOL)
    assert tr.status == "event" and tr.ok
    ev = tr.events[0]
    assert ev["name"] == "jackknife"
    assert ev["t"] == pytest.approx(t_star, abs=1e-7)
    assert tr.t[-1] == ev["t"] and tr["beta_1"][-1] == pytest.approx(math.pi / 2, abs=1e-8)
    assert "joint 1" in tr.message and "tractor" in tr.message and "theta_0" in tr.message
    rep = m.report(tr, params(L, Lh))
    assert rep["jackknife"]["joint"] == 1 and rep["jackknife"]["t"] == ev["t"]
    assert rep["steady_turn"]["kind"] == "straight" and rep["steady_turn"]["stable"] is False
    P, _ = chain_positions(tr.x[-1], L, Lh)
    assert [rep["jackknife"]["poses"][i]["x"] for i in range(3)] == pytest.approx(P[:, 0])


@pytest.mark.parametrize("x_icr", [0.0, 0.1])
def test_spin_in_place(x_icr):
    """v0 = 0: on-axle trailers (Lh = 0) do not move (x_icr = 0) while β_1 = ω0 t; with a
    skid-steer's x_icr ≠ 0 the hitch moves sideways and drags them (ω_1 = −(x_icr/L_1) ω0 at
    β = 0); off-axle trailers are dragged (ω_1 = −(Lh/L) ω0)."""
    L = CHAINS["long12"][0]
    n = len(L)
    w0 = 0.5
    m = Trailers(n)
    tr = simulate(m, {}, {"omega_0": w0, "v_0": 0.0}, (0.0, 2.0), params(L, [0.0] * n, x_icr),
                  ts=grid(2.0), **TOL)
    assert tr.status == "success", tr.message
    np.testing.assert_allclose(tr["theta_0"], w0 * tr.t, atol=1e-10)
    moved = max(np.ptp(tr[f"{c}_{i}"]) for i in range(1, n + 1) for c in ("x", "y", "theta"))
    if x_icr == 0:
        assert moved == 0.0
        np.testing.assert_allclose(tr["beta_1"], w0 * tr.t, atol=1e-10)
    else:
        assert moved > 1e-3
        assert tr["omega_1"][0] == pytest.approx(-x_icr / L[0] * w0, rel=1e-12)
    off = simulate(m, {}, {"omega_0": w0, "v_0": 0.0}, (0.0, 2.0),
                   params(L, [0.2] * n, x_icr), ts=grid(2.0), **TOL)
    assert off["omega_1"][0] == pytest.approx(-(0.2 + x_icr) / L[0] * w0, rel=1e-12)
    assert np.ptp(off["x_1"]) > 1e-3 and np.ptp(off[f"theta_{n}"]) > 0


@pytest.mark.parametrize("Lh", [-0.3, 0.0, 0.25])
def test_non_minimum_phase_step_response(Lh):
    """A small step in ω0 from straight motion: ω_1(t) = ω0 [1 − (1 + Lh/L) e^{−v0 t/L}], the
    step response of (v0 − Lh s)/(L s + v0); with Lh > 0 trailer 1 first turns the other way."""
    L, v0, w0 = 0.66, 0.5, 1e-4
    tr = simulate(Trailers(2), {}, {"omega_0": w0, "v_0": v0}, (0.0, 8.0),
                  params([L, TAIL[0]], [Lh, TAIL[1]]), ts=grid(8.0), **TOL)
    lin = w0 * (1 - (1 + Lh / L) * np.exp(-v0 * tr.t / L))
    np.testing.assert_allclose(tr["omega_1"], lin, atol=1e-4 * w0)
    assert tr["omega_1"][0] == pytest.approx(-Lh / L * w0, rel=1e-12, abs=1e-20)
    assert (tr["omega_1"][0] < 0) == (Lh > 0)


# -- the chain formula along trajectories ---------------------------------------------------

@dataclass(frozen=True, eq=False)
class Augmented(Trailers):
    """The trailers model plus every axle midpoint P_0…P_{N−1} integrated on its own,
    ``Ṗ_i = v_i t(θ_i)`` (``Ṗ_0`` with the skid-steer's lateral term): a reference for the
    chain formula that the model evaluates in ``derived``."""

    def structure_key(self):
        return ("augmented",) + super().structure_key()

    @property
    def state_names(self):
        n = self.n
        return (super().state_names + tuple(f"px_{i}" for i in range(n))
                + tuple(f"py_{i}" for i in range(n)))

    @property
    def state_units(self):
        return super().state_units + ("m",) * (2 * self.n)

    def rhs(self, t, x, u, p):
        n = self.n
        base = x[: n + 3]
        th, _, ws, vs = self._chain(base, u, p)
        c, s = jnp.cos(th[:n]), jnp.sin(th[:n])
        lat = p.x_icr * u[0]
        pxd = (vs[:n] * c).at[0].add(lat * s[0])
        pyd = (vs[:n] * s).at[0].add(-lat * c[0])
        return jnp.concatenate([super().rhs(t, base, u, p), pxd, pyd])

    def derived(self, t, x, u, p):
        return super().derived(t, x[: self.n + 3], u, p)

    def events(self, t, x, u, p):
        return super().events(t, x[: self.n + 3], u, p)


def test_chain_formula_holds_along_trajectories():
    """Time-varying inputs (an S-bend, then reversing), N = 3 with mixed hitch offsets and a
    skid-steer tractor: the positions from the chain formula (the derived x_i, y_i) equal the
    independently integrated P_i to solver tolerance."""
    L, Lh = CHAINS["mixed3"]
    m = Augmented(3, jackknife=False)
    x0 = state_from_tractor(0.0, 0.0, 0.3, [0.2, -0.1, 0.05], L, Lh)
    P, _ = chain_positions([x0[k] for k in m.state_names[:6]], L, Lh)
    for i in range(3):
        x0[f"px_{i}"], x0[f"py_{i}"] = P[i]
    w = Table(np.array([0.0, 2.0, 4.0, 6.0, 8.0]), np.array([0.0, 0.5, -0.4, 0.0, 0.2]),
              "linear")
    v = Table(np.array([0.0, 5.0, 6.0]), np.array([0.8, 0.8, -0.3]), "linear")
    tr = simulate(m, x0, {"omega_0": w, "v_0": v}, (0.0, 8.0), params(L, Lh, 0.07),
                  ts=np.linspace(0.0, 8.0, 161), rtol=1e-10, atol=1e-10)
    assert tr.status == "success", tr.message
    for i in range(3):
        err = max(np.abs(tr[f"x_{i}"] - tr[f"px_{i}"]).max(),
                  np.abs(tr[f"y_{i}"] - tr[f"py_{i}"]).max())
        assert err < 1e-7, (i, err)
    assert np.ptp(tr["x_0"]) > 3  # it really went somewhere


# -- explicit Euler vs Guide 1's loop ------------------------------------------------------

def test_euler_reproduces_a_hand_written_loop_of_eq14():
    """solver = "euler", dt = 0.01: q_{k+1} = q_k + dt S(q_k) u0(t_k), step for step."""
    L, Lh = CHAINS["seed"]
    dt, T = 0.01, 5.0
    wt = [[0.0, 0.0], [1.0, 0.4], [3.0, -0.3], [5.0, 0.1]]
    q0 = np.array([-1.72, 0.0, 0.0, 0.1, 0.2])
    m = Trailers(2)
    tr = simulate(m, q0, {"omega_0": {"table": wt, "interp": "linear"}, "v_0": 0.5},
                  (0.0, T), params(L, Lh), solver="euler", dt=dt)
    assert tr.status == "success" and tr.stats["num_steps"] == 500
    q = q0.copy()
    ref = [q.copy()]
    r = np.asarray(wt)
    for k in range(500):
        u0 = np.array([np.interp(k * dt, r[:, 0], r[:, 1]), 0.5])
        q = q + dt * guide1_S(q, L, Lh) @ u0
        ref.append(q.copy())
    np.testing.assert_allclose(tr.t, dt * np.arange(501), atol=1e-12)
    np.testing.assert_allclose(tr.x, np.array(ref), rtol=0, atol=1e-12)


# -- the tractor alone (N = 0) --------------------------------------------------------------

def test_no_trailers_is_a_unicycle_or_skid_steer():
    """N = 0: the point Q = P_0 + x_icr t(θ0) moves like a unicycle, Q̇ = v0 t(θ0), and P_0
    slips sideways at −x_icr ω0; the steady turn is the tractor's circle of radius v0/ω0."""
    w0, v0, xi = 0.4, 0.6, 0.12
    m, p = Trailers(0), params([], [], xi)
    assert m.state_names == ("x_0", "y_0", "theta_0")
    for th in (0.0, 0.7, -2.5):
        xd = np.asarray(fns(0)[0](jnp.array([1.0, -2.0, th]), jnp.array([w0, v0]), p))
        qd = xd[:2] + xi * w0 * n_(th)                     # d/dt (P_0 + x_icr t(θ0))
        np.testing.assert_allclose(qd, v0 * t_(th), atol=1e-15)
        np.testing.assert_allclose(xd[2], w0)
    st = steady_turn([], [], w0, v0, xi)
    assert st.exists and st.R == (v0 / w0,) and st.stable is None


# -- off-tracking ---------------------------------------------------------------------------

def test_offtracking_on_a_circle():
    a = np.linspace(0.0, 1.5 * np.pi, 400)
    path = (2 * np.sin(a), 2 - 2 * np.cos(a))                  # left turn about (0, 2)
    b = np.array([0.5, 1.0, 3.0])
    inside = (1.7 * np.sin(b), 2 - 1.7 * np.cos(b))            # radius 1.7: 0.3 m to the left
    outside = (2.4 * np.sin(b), 2 - 2.4 * np.cos(b))
    np.testing.assert_allclose(offtracking(*path, *inside), 0.3, atol=1e-4)
    np.testing.assert_allclose(offtracking(*path, *outside), -0.4, atol=1e-4)
    assert np.isnan(offtracking(*path, np.array([-1.0]), np.array([0.0])))[0]  # behind the start
    # upto: only the path driven so far; a point near its later part is beyond its end
    late = (np.array([2.0 * np.sin(4.0)]), np.array([2 - 2.0 * np.cos(4.0)]))
    assert offtracking(*path, *late)[0] == pytest.approx(0.0, abs=1e-4)
    assert np.isnan(offtracking(*path, *late, upto=[100])[0])


# -- bad parameters -------------------------------------------------------------------------

def test_validate_params_names_the_key():
    m = Trailers(2)
    for bad, where in ((params([0.66], [0.2]), "params.L"),
                       (params([0.66, -0.1], [0.2, 0.2]), "params.L"),
                       (params([0.66, 0.66], [0.2, np.nan]), "params.Lh"),
                       (params([0.66, 0.66], [0.2, 0.2], np.inf), "params.x_icr")):
        with pytest.raises(InputError) as e:
            m.validate_params(bad)
        assert e.value.where == where
    with pytest.raises(InputError) as e:  # simulate checks them before compiling
        simulate(m, {}, {"omega_0": 0.1, "v_0": 0.5}, (0.0, 1.0), params([0.66, 0.0], [0, 0]))
    assert e.value.where == "params.L"


# -- the bundled scenarios ------------------------------------------------------------------

def test_p3_circle_reproduces_guide1_and_reports_feasibility(tmp_path):
    """Guide 1's circle (Table III, R = 2 m): every file; the report's steady radii 2,
    1.8985, 1.7913 m and joint angles beside the ones measured at the end (settled); the
    off-tracking of each trailer tends to R_0 − R_i."""
    from PIL import Image

    s = load_scenario(GUIDE / "p3_circle.toml")
    res = run_scenario(s, tmp_path)
    assert res.trajectory.status == "success"
    files = {f.name for f in res.files}
    assert {"segment_paths.png", "joint_angles.png", "offtracking.png", "animation.gif",
            "trajectory.csv", "meta.json"} <= files
    meta = json.loads((res.folder / "meta.json").read_text())
    st = meta["report"]["steady_turn"]
    r1, r2 = math.sqrt(4 + 0.04 - 0.66**2), math.sqrt(4 + 2 * (0.04 - 0.66**2))
    assert st["R"] == pytest.approx([2.0, r1, r2], rel=1e-12) and st["stable"] is True
    meas = meta["report"]["measured_at_end"]
    assert meas["settled"] and meas["beta"] == pytest.approx(st["beta"], abs=1e-6)
    assert meas["radius_v_over_omega"][1:] == pytest.approx([r1, r2], abs=1e-5)
    header = (res.folder / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["t", "x_2", "y_2", "theta_2", "theta_1", "theta_0"]
    assert {"x_0", "y_0", "x_1", "beta_1", "beta_2", "v_2", "omega_1", "xh_1", "yh_2"} <= \
        set(header)
    tr = res.trajectory
    for i, r in ((1, r1), (2, r2)):
        d = offtracking(tr["x_0"], tr["y_0"], tr[f"x_{i}"], tr[f"y_{i}"],
                        upto=np.arange(1, tr.t.size + 1))
        assert np.isnan(d[0])  # behind the tractor's start: not on its path yet
        assert d[-1] == pytest.approx(2.0 - r, abs=2e-3)
    with Image.open(res.folder / "animation.gif") as im:
        assert im.size == (640, 480) and im.n_frames == s.max_frames


def test_every_bundled_p3_scenario_loads_and_says_what_it_shows():
    files = sorted(GUIDE.glob("p3_*.toml"))
    assert {f.stem for f in files} >= {"p3_line", "p3_circle", "p3_road_train",
                                        "p3_reverse_jackknife", "p3_spin_on_axle",
                                        "p3_spin_off_axle"}
    for f in files:
        s = load_scenario(f)
        assert s.model.name == "trailers" and s.description
        assert s.t_span[1] - s.t_span[0] <= 60
    rt = load_scenario(GUIDE / "p3_road_train.toml")
    assert rt.model.n == 10
    assert min_turn_radius(rt.params.L, rt.params.Lh) == pytest.approx(math.sqrt(10 * 0.91))


# -- the steady turn against the jackknife limit ----------------------------------------------

def _limit_radius_closed_form(L, Lh):
    """Two equal trailers: cos β_2 = 0 ⇔ R_1 R_2 = Lh L with R_1² = R_0² + a, R_2² = R_1² + a,
    a = Lh² − L² (docs/physics.md §2.2)
    ⇒ R_1² = (−a + sqrt(a² + 4 (Lh L)²)) / 2, R_0² = R_1² − a."""
    a = Lh**2 - L**2
    r1sq = (-a + math.sqrt(a * a + 4 * (Lh * L) ** 2)) / 2
    return math.sqrt(r1sq - a)


def test_steady_turn_beyond_the_jackknife_limit_is_not_reachable():
    L, Lh = [0.66, 0.66], [0.2, 0.2]
    r_lim = _limit_radius_closed_form(0.66, 0.2)
    assert min_turn_radius(L, Lh) < 0.90 < r_lim == pytest.approx(0.9117, abs=1e-4)
    st = steady_turn(L, Lh, 0.5 / 0.90, 0.5, limit=math.pi / 2)
    assert st.exists and st.beta[1] == pytest.approx(1.6672, abs=1e-4)
    assert st.beyond_limit == (2,) and st.reachable is False and st.limit == math.pi / 2
    assert "not reachable" in st.message and "stable" not in st.message.split(";")[0]
    assert st.R0_limit == pytest.approx(r_lim, rel=1e-12)
    # just outside the limit radius the steady state is admissible, just inside it is not
    ok = steady_turn(L, Lh, 0.5 / (r_lim * 1.0001), 0.5, limit=math.pi / 2)
    assert ok.reachable is True and ok.beyond_limit == ()
    assert steady_turn(L, Lh, 0.5 / (r_lim * 0.9999), 0.5, limit=math.pi / 2).beyond_limit
    # a mirrored (right) turn mirrors the angles: same verdict and limit radius
    right = steady_turn(L, Lh, -0.5 / 0.90, 0.5, limit=math.pi / 2)
    assert right.beyond_limit == (2,) and right.R0_limit == pytest.approx(r_lim, rel=1e-12)
    # without a limit nothing changes; a bad limit is refused
    assert steady_turn(L, Lh, 0.5 / 0.90, 0.5).beyond_limit == ()
    with pytest.raises(InputError, match="limit"):
        steady_turn(L, Lh, 0.5, 0.5, limit=4.0)


def test_run_at_r0_090_jackknifes_and_the_report_agrees():
    """Guide 1's chain on R_0 = 0.90 m from straight: the run stops with a jackknife at joint
    2, and the report's steady turn says the steady state is not reachable (it said "stable")."""
    L, Lh = [0.66, 0.66], [0.2, 0.2]
    m, p = Trailers(2), params(L, Lh)
    u = {"omega_0": 0.5 / 0.90, "v_0": 0.5}
    x0 = {"x_2": -2 * (0.2 + 0.66)}
    tr = simulate(m, x0, u, (0.0, 30.0), p, ts=grid(30.0), **TOL)
    assert tr.status == "event" and tr.events[0]["name"] == "jackknife"
    rep = m.report(tr, p)
    assert rep["jackknife"]["joint"] == 2
    st = rep["steady_turn"]
    assert st["reachable"] is False and st["beyond_limit"] == [2]
    assert "not reachable" in st["message"] and "note" not in rep
    # a run too short to reach the limit says so in a note (shown on the summary line)
    short = simulate(m, x0, u, (0.0, 5.0), p, ts=grid(5.0), **TOL)
    assert short.status == "success"
    rs = m.report(short, p)
    assert "not reachable" in rs["note"] and "before reaching the limit" in rs["note"]
    # on Guide 1's circle (R = 2 m) the steady turn is reachable and no note is written
    good = m.report(simulate(m, x0, {"omega_0": 0.25, "v_0": 0.5}, (0.0, 5.0), p,
                             ts=grid(5.0), **TOL), p)
    assert good["steady_turn"]["reachable"] is True and "note" not in good
