"""Skid-steer dynamics (wmrsim.models.skid_steer; docs/physics.md §3–4): exact results, the energy
balance, agreement with scipy on an independent numpy right-hand side, Guide 1's four runs
(friction opposes motion — a regression test for Guide 1's sign error — and speeds stay
bounded), the stiff LuGre set with the implicit solver and ``solver = "auto"``, the bundled
scenarios and bad input.

Compilations are the cost here (≈ 3 s per model structure, ≈ 10 s for the implicit solver on
a 2-core machine), so the tests share a few: every run samples the 501-point grid of the
bundled scenarios (``grid``), and inputs are constants or 12-row linear tables.
"""

from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.errors import InputError
from wmrsim.friction import Coulomb, CoulombParams, LuGre, LuGreParams, TireLuGre, Viscous
from wmrsim.friction.lugre import lugre_force, lugre_rate
from wmrsim.inputs.signals import Table
from wmrsim.models.skid_steer import SkidSteer, SkidSteerParams, SkidSteerSlip, SkidSteerSlipParams
from wmrsim.models.skid_steer_analysis import (
    energy_balance,
    normal_loads,
    settled_state,
    steady_side_speeds,
)
from wmrsim.sim import choose_solver, prepare

ROOT = Path(__file__).resolve().parents[2]
GUIDE = ROOT / "scenarios" / "guide1"
N_OUT = 501
GUIDE1_RUNS = {"forward": (10.0, 10.0), "backward": (-10.0, -10.0), "one_wheel": (0.0, 10.0),
             "opposed": (-10.0, 10.0)}
C = 0.215
Y = np.array([C, C, -C, -C])


def grid(t1: float) -> np.ndarray:
    return np.linspace(0.0, t1, N_OUT)


def tol_units(x, ref, rtol, atol):
    return np.abs(x - ref) / (atol + rtol * np.abs(ref))


def lin_table(ts, values) -> Table:
    return Table(np.asarray(ts, float), np.asarray(values, float), "linear")


def flat12(value: float, t1: float) -> Table:
    """A constant as a 12-row linear table (the same shapes as the random profiles)."""
    return lin_table(np.linspace(0, t1, 12), np.full(12, value))


def random_torques(seed: int, t1: float, scale: float = 12.0):
    rng = np.random.default_rng(seed)
    ts = np.linspace(0, t1, 12)
    return {"tau_left": lin_table(ts, rng.uniform(-scale, scale, 12)),
            "tau_right": lin_table(ts, rng.uniform(-scale, scale, 12))}


@pytest.fixture(scope="module")
def guide1_runs():
    """Guide 1's four torque pairs over 5 s with Table IV/V (one compiled program)."""
    m = SkidSteer()
    return {k: simulate(m, {}, {"tau_left": tl, "tau_right": tr}, (0.0, 5.0), ts=grid(5.0),
                        rtol=1e-8, atol=1e-10) for k, (tl, tr) in GUIDE1_RUNS.items()}


# -- an independent numpy right-hand side (LuGre longitudinal, Coulomb lateral) -------------
def numpy_rhs(params: SkidSteerParams, lateral: bool, tau):
    m, I, r, c, a, b, xi = (float(getattr(params, k)) for k in
                            ("m", "I", "r", "c", "a", "b", "x_icr"))
    f = params.friction
    s0, s1, s2, Fc, Fs, vs = (float(getattr(f, k)) for k in
                              ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs"))
    lc = params.lateral if lateral else None
    wheels = [(a, c), (-b, c), (-b, -c), (a, -c)]

    def rhs(t, q):
        th, vx, w = q[2], q[3], q[4]
        z = q[5:9]
        vy = -xi * w
        Frx = Fry = Mr = 0.0
        dz = []
        for i, (xw, yw) in enumerate(wheels):
            v = vx - yw * w
            g = Fc + (Fs - Fc) * math.exp(-((v / vs) ** 2))
            zd = v - s0 * abs(v) * z[i] / g
            F = s0 * z[i] + s1 * zd + s2 * v
            Fl = float(lc.Fc) * math.tanh((vy + xw * w) / float(lc.v_eps)) if lc else 0.0
            Frx += F
            Fry += Fl
            Mr += xw * Fl - yw * F
            dz.append(zd)
        tl, tr = tau(t)
        vxd = ((tl + tr) / r - m * xi * w * w - Frx) / m
        wd = (c * (tr - tl) / r + m * xi * w * vx + xi * Fry - Mr) / (I + m * xi * xi)
        return [math.cos(th) * vx + xi * math.sin(th) * w,
                math.sin(th) * vx - xi * math.cos(th) * w, w, vxd, wd, *dz]

    return rhs


# -- exact results --------------------------------------------------------------------------
def test_viscous_closed_form():
    """Equal torques τ, F = μ v on four wheels: v_x(t) = τ/(2μr)(1 − e^{−4μt/m}), ω ≡ 0,
    x(t) its integral (docs/physics.md §3)."""
    mu, tau, m, r = 12.0, 7.0, 50.0, 0.1
    model = SkidSteer(friction=Viscous())
    p = SkidSteerParams(friction=Viscous.params_class(mu=mu))
    t = grid(6.0)
    tr = simulate(model, {}, {"tau_left": tau, "tau_right": tau}, (0.0, 6.0), p, ts=t,
                  rtol=1e-10, atol=1e-12)
    assert tr.status == "success"
    vinf, k = tau / (2 * mu * r), 4 * mu / m
    v = vinf * (1 - np.exp(-k * t))
    assert tol_units(tr["vx"], v, 1e-10, 1e-12).max() < 100
    np.testing.assert_allclose(tr["x"], vinf * (t - (1 - np.exp(-k * t)) / k), rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(tr["omega"], 0.0, atol=1e-15)
    # y ≡ 0 to rounding: θ is the integral of ω's round-off (≈ 1e-17 rad/s), so y stays within a
    # few units of rounding of the distance driven (|y| reached 2.9 ε·max|x| = 1.3e-15 m)
    np.testing.assert_allclose(tr["y"], 0.0, atol=8 * np.finfo(float).eps * np.abs(tr["x"]).max())
    assert steady_side_speeds(model, p, tau, tau) == pytest.approx((vinf, vinf), rel=1e-12)


def test_guide1_runs_reach_the_steady_state_two_F_ss_equals_tau_over_r(guide1_runs):
    """x_ICR = 0: the sides decouple at steady state, 2 F_ss(v_side) = τ_side / r. The
    prediction solves that equation; the runs end on it (slowest mode e^{−1.08 t} at 5 s)."""
    model, p = SkidSteer(), SkidSteerParams()
    for name, (tl, tr_) in GUIDE1_RUNS.items():
        run = guide1_runs[name]
        vl, vr = steady_side_speeds(model, p, tl, tr_)
        for v, tau in ((vl, tl), (vr, tr_)):
            F = float(LuGre().steady_force(jnp.array([v]), p.friction)[0])
            assert 2 * F == pytest.approx(tau / p.r, abs=1e-9)
        assert run["v_L"][-1] == pytest.approx(vl, abs=3e-3)
        assert run["v_R"][-1] == pytest.approx(vr, abs=3e-3)
        rep = model.report(run, p)["steady_state"]
        assert rep["reached"] and rep["relative_deviation"] < 1e-3
    # Guide 1's numbers: 2.48 m/s at 10 N m (σ2 = 20 dominates; Stribeck term ≈ Fs)
    assert steady_side_speeds(model, p, 10, 10)[0] == pytest.approx(2.4831, abs=1e-4)


def test_steady_state_over_20_s_to_tolerance():
    model, p = SkidSteer(), SkidSteerParams()
    tr = simulate(model, {}, {"tau_left": 0.0, "tau_right": 10.0}, (0.0, 20.0), ts=grid(20.0),
                  rtol=1e-10, atol=1e-12)
    vl, vr = steady_side_speeds(model, p, 0.0, 10.0)
    assert abs(tr["v_L"][-1] - vl) < 1e-7 and abs(tr["v_R"][-1] - vr) < 1e-7
    assert tr["omega"][-1] == pytest.approx((vr - vl) / (2 * C), rel=1e-7)
    # one side held: the robot circles about the held side's wheels, radius c
    assert tr["vx"][-1] / tr["omega"][-1] == pytest.approx(C, rel=1e-6)


def test_opposite_torques_spin_in_place(guide1_runs):
    run = guide1_runs["opposed"]
    np.testing.assert_allclose(run["vx"], 0.0, atol=1e-12)
    np.testing.assert_allclose(run["x"], 0.0, atol=1e-12)
    np.testing.assert_allclose(run["y"], 0.0, atol=1e-12)
    np.testing.assert_allclose(run["v_L"], -run["v_R"], atol=1e-12)
    assert run["omega"][-1] > 11.5


def test_forward_and_backward_are_mirror_images(guide1_runs):
    f, b = guide1_runs["forward"], guide1_runs["backward"]
    np.testing.assert_allclose(b.x, -f.x, atol=1e-12)
    np.testing.assert_allclose(f["omega"], 0.0, atol=1e-14)


# -- friction opposes motion: the regression test for Guide 1's sign error ----------------
def test_friction_opposes_the_contact_velocity_and_speeds_stay_bounded(guide1_runs):
    """Guide 1 fed LuGre the negated wheel velocity: friction pushed and v_x grew like
    e^{4σ2 t/m} (×3000 in 5 s). Here F_x_i · v_ix ≤ 0 (force on the robot against the contact
    velocity) at every sample of the monotone runs; in the one-wheel run the held side's
    presliding reversal returns a little bristle energy (≤ 1e-5 of the friction power, and
    the dissipated power stays ≥ 0); no speed exceeds its steady value."""
    vmax = steady_side_speeds(SkidSteer(), SkidSteerParams(), 10.0, 10.0)[0]
    for name, run in guide1_runs.items():
        vix = run["vx"][:, None] - Y[None, :] * run["omega"][:, None]
        F = np.column_stack([run[f"F_x_{i}"] for i in range(1, 5)])
        prod = F * vix
        scale = np.abs(prod).max()
        assert scale > 100
        if name == "one_wheel":
            assert prod.max() <= 1e-5 * scale
        else:
            assert prod.max() <= 1e-12 * scale
        assert run["power_dissipated"].min() >= -1e-9 * scale
        for col in ("v_L", "v_R"):
            assert np.abs(run[col]).max() <= vmax * (1 + 1e-9), (name, col)
        assert np.abs(run["vx"]).max() < 2.5


def test_friction_makes_the_linearisation_stable_and_guide1s_sign_does_not():
    """At rest with the robot coasting, the Jacobian of (v_x, ω, z) has eigenvalues with
    negative real parts; feeding LuGre −v (Guide 1's code) gives +4σ2/m-like growth."""
    model, p = SkidSteer(), SkidSteerParams()
    x = jnp.asarray(settled_state(model, p, 1.0, 1.0))
    J = np.asarray(jax.jit(jax.jacfwd(lambda y: model.rhs(0.0, y, jnp.zeros(2), p)))(x))
    lam = np.linalg.eigvals(J[3:, 3:])
    assert lam.real.max() < 0
    # ∂v̇x/∂vx = −4 dF_ss/dv / m to leading order (σ2 + σ1-coupling through ż)
    assert J[3, 3] < -4 * p.friction.sigma2 / p.m * 0.99

    class SeedSign(LuGre):  # Guide 1's error: the law sees the negated velocity
        def force(self, v, z, pl):
            return lugre_force(-v, z[..., 0], pl)

        def state_rate(self, v, z, pl):
            return lugre_rate(-v, z[..., 0], pl)[..., None]

    bad = SkidSteer(friction=SeedSign())
    Jb = np.asarray(jax.jit(jax.jacfwd(lambda y: bad.rhs(0.0, y, jnp.zeros(2), p)))(x))
    assert np.linalg.eigvals(Jb[3:, 3:]).real.max() > 4 * p.friction.sigma2 / p.m * 0.9


# -- energy balance -------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_energy_balance_along_random_torques_to_solver_tolerance(seed):
    """With lateral Coulomb friction and x_ICR = 0.1 m (Coriolis terms on), along random
    piecewise-linear torques: E(t) − E(0) = ∫ (P_in − P_diss) dt, measured with the ``work``
    state, to a few tolerances of the energy exchanged; the pointwise power residual is
    round-off."""
    model = SkidSteer(lateral=Coulomb(), work=True)
    p = SkidSteerParams(x_icr=0.1, lateral=CoulombParams(Fc=15.0, v_eps=0.05))
    tr = simulate(model, {"vx": 0.3, "omega": -0.5}, random_torques(seed, 6.0), (0.0, 6.0),
                  p, ts=grid(6.0), rtol=1e-9, atol=1e-11)
    assert tr.status == "success"
    eb = energy_balance(tr)
    assert eb["method"].startswith("work state")
    assert eb["relative"] < 1e-8, eb
    assert eb["max_power_residual_W"] < 1e-9
    assert np.ptp(tr["omega"]) > 0.5 and np.abs(tr["F_y_1"]).max() > 10  # it did turn
    # and the model's report says the same
    assert model.report(tr, p)["energy_balance"]["relative"] == pytest.approx(eb["relative"])


@pytest.mark.filterwarnings("ignore::wmrsim.friction.base.FrictionWarning")  # published set
def test_energy_balance_of_the_wheel_slip_model_and_its_steady_state():
    """Slip variant with tire LuGre (normalised by the static loads) and lateral Coulomb:
    energy to tolerance along random torques; constant torques settle at zero slip with
    b_w φ̇ = τ_side/2, v_side = r φ̇ (x_ICR = 0)."""
    model = SkidSteerSlip(lateral=Coulomb(), work=True)
    assert model.friction == TireLuGre()
    p = SkidSteerSlipParams(lateral=CoulombParams(Fc=5.0, v_eps=0.05))
    tr = simulate(model, {}, random_torques(7, 4.0, scale=6.0), (0.0, 4.0), p, ts=grid(4.0),
                  rtol=1e-9, atol=1e-11)
    assert tr.status == "success", tr.message
    eb = energy_balance(tr)
    assert eb["relative"] < 1e-8, eb
    assert np.abs(tr["slip_1"]).max() > 1e-3                     # it did slip
    tl, trq = 4.0, 6.0
    st = simulate(model, {}, {"tau_left": flat12(tl, 30.0), "tau_right": flat12(trq, 30.0)},
                  (0.0, 30.0), SkidSteerSlipParams(lateral=CoulombParams(Fc=1e-9)),
                  ts=grid(30.0), rtol=1e-9, atol=1e-11)
    vl, vr = steady_side_speeds(model, p, tl, trq, any_geometry=True)
    assert (vl, vr) == pytest.approx((0.1 * 2 / 0.2, 0.1 * 3 / 0.2))
    assert st["v_L"][-1] == pytest.approx(vl, rel=1e-5)
    assert st["v_R"][-1] == pytest.approx(vr, rel=1e-5)
    np.testing.assert_allclose([st[f"slip_{i}"][-1] for i in range(1, 5)], 0.0, atol=1e-5)
    # the normal loads are static and sum to m g
    assert float(jnp.sum(normal_loads(p))) == pytest.approx(p.m * p.g)


# -- agreement with scipy -------------------------------------------------------------------
@pytest.mark.parametrize("case", ["one_wheel", "lateral_xicr"])
def test_agrees_with_scipy_solve_ivp(case):
    from scipy.integrate import solve_ivp

    t1 = 5.0
    t = grid(t1)
    if case == "one_wheel":
        model, p, lateral = SkidSteer(), SkidSteerParams(), False
        inputs = {"tau_left": 0.0, "tau_right": 10.0}

        def tau(s):
            return 0.0, 10.0
    else:
        model = SkidSteer(lateral=Coulomb(), work=True)
        p = SkidSteerParams(x_icr=0.1, lateral=CoulombParams(Fc=15.0, v_eps=0.05))
        lateral = True
        inputs = random_torques(3, t1)

        def tau(s):
            return (np.interp(s, inputs["tau_left"].ts, inputs["tau_left"].values),
                    np.interp(s, inputs["tau_right"].ts, inputs["tau_right"].values))
    x0 = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    f = numpy_rhs(p, lateral, tau)
    kinks = np.asarray(inputs["tau_left"].ts) if lateral else np.array([0.0, t1])
    ys = [np.array(x0)]                      # integrate piece by piece between the kinks
    ref_t, ref_y = [0.0], [np.array(x0)]
    for a, b in zip(kinks[:-1], kinks[1:]):
        sel = t[(t > a) & (t < b)]
        sol = solve_ivp(f, (a, b), ys[-1], method="DOP853", t_eval=np.append(sel, b),
                        rtol=1e-13, atol=1e-14)
        assert sol.status == 0
        ys.append(sol.y[:, -1])
        keep = slice(None) if np.any(np.isclose(t, b, rtol=0, atol=1e-12)) else slice(0, -1)
        ref_t += list(sol.t[keep])
        ref_y += list(sol.y.T[keep])
    ref = np.array(ref_y)
    assert np.allclose(ref_t, t)
    names = dict(zip(("x", "y", "theta", "vx", "omega"), x0[:5]))
    tr = simulate(model, names, inputs, (0.0, t1), p, ts=t, rtol=1e-10, atol=1e-12)
    assert tr.status == "success"
    units = tol_units(tr.x[:, :9], ref, 1e-10, 1e-12)
    assert units.max() < 1e3, units.max()
    # and the states are not trivially small: the robot moved and turned
    assert np.abs(tr["theta"]).max() > 1.0


# -- stiff friction -------------------------------------------------------------------------
STIFF = SkidSteerParams(friction=LuGreParams(sigma0=1e5))


def test_stiff_lugre_with_the_implicit_solver_in_a_bounded_number_of_steps():
    """σ0 = 1e5 N/m: the bristles relax in ≈ 1 µs at speed; dopri5 would need ~10⁶ steps
    for stability alone, kvaerno5 needs a few hundred. Same steady state as the soft set
    (σ0 does not enter F_ss), and the bristles stay within Fs/σ0."""
    tr = simulate(SkidSteer(), {}, {"tau_left": 10.0, "tau_right": 10.0}, (0.0, 5.0), STIFF,
                  solver="kvaerno5", ts=grid(5.0), rtol=1e-6, atol=1e-8)
    assert tr.status == "success", tr.message
    assert tr.stats["num_steps"] <= 1000
    vl, _ = steady_side_speeds(SkidSteer(), STIFF, 10.0, 10.0)
    assert tr["vx"][-1] == pytest.approx(vl, rel=1e-3)
    bound = STIFF.friction.Fs / STIFF.friction.sigma0
    assert np.abs(tr["z_1"]).max() <= bound * (1 + 1e-6)
    rep = SkidSteer().report(tr, STIFF)["friction"]["friction"]["bristle_bound"]
    assert rep["holds"] and rep["bound_m"] == pytest.approx(3.4e-6)


def test_auto_picks_the_implicit_solver_for_stiff_friction_only():
    torques = {"tau_left": 10.0, "tau_right": 10.0}
    x, u, p = prepare(SkidSteer(), {}, torques, STIFF)
    solver, why = choose_solver(SkidSteer(), x, u, (0.0, 5.0), p)
    assert solver == "kvaerno5" and why["explicit_steps_estimate"] > 1e5
    # ρ ≈ σ0 |v| / g(v) at the settled speed (2.48 m/s, g ≈ Fs)
    assert why["spectral_radius_per_s"] == pytest.approx(1e5 * 2.48 / 0.34, rel=0.1)
    x, u, p = prepare(SkidSteer(), {}, torques)
    solver, why = choose_solver(SkidSteer(), x, u, (0.0, 5.0), p)
    assert solver == "dopri5" and why["explicit_steps_estimate"] < 1e3


# -- scenarios --------------------------------------------------------------------------------
P4 = sorted(p.stem for p in GUIDE.glob("p4_*.toml"))


@pytest.mark.filterwarnings("ignore::wmrsim.friction.base.FrictionWarning")  # p4_tire_slip
def test_bundled_p4_scenarios_load():
    from wmrsim.scenario.load import load_scenario

    assert {"p4_forward", "p4_backward", "p4_one_wheel", "p4_opposed", "p4_one_wheel_20s",
            "p4_lateral_xicr", "p4_stiff_lugre", "p4_stiff_auto", "p4_tire_slip"} <= set(P4)
    for name in P4:
        scn = load_scenario(GUIDE / f"{name}.toml")
        assert scn.model.name in ("skid_steer", "skid_steer_slip")
        if name in ("p4_forward", "p4_backward", "p4_one_wheel", "p4_opposed"):
            assert scn.t_span == (0.0, 5.0)
            p = scn.params
            assert (p.m, p.I, p.r, p.c) == (50.0, 2.0, 0.1, 0.215)
            f = p.friction
            assert (f.sigma0, f.sigma1, f.sigma2, f.Fc, f.Fs, f.vs) == (20, 5, 20, 0.28, 0.34,
                                                                        12.5)
            u = {k: float(v.values[0]) for k, v in scn.inputs.items()}
            assert (u["tau_left"], u["tau_right"]) == GUIDE1_RUNS[name[3:]]


def test_stiff_auto_scenario_runs_and_reports(tmp_path):
    import json

    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    res = run_scenario(load_scenario(GUIDE / "p4_stiff_auto.toml"), tmp_path, animation=False)
    assert res.ok
    meta = json.loads((res.folder / "meta.json").read_text())
    assert meta["solver"] == "kvaerno5" and meta["solver_choice"]["chosen"] == "kvaerno5"
    rep = meta["report"]
    assert rep["friction"]["friction"]["passivity"]["passive"]
    assert rep["steady_state"]["predicted"]["v_R"] == pytest.approx(2.4831, abs=1e-4)
    assert rep["energy_balance"]["relative"] < 1e-3
    assert {"trajectory.png", "velocities.png", "friction.png", "energy.png"} <= set(
        meta["files"])


# -- bad input ------------------------------------------------------------------------------
def test_bad_direct_params_and_structure():
    with pytest.raises(InputError, match="skid_steer_slip"):
        SkidSteer(friction=TireLuGre())
    with pytest.raises(InputError) as e:         # simulate() checks parameters too
        simulate(SkidSteer(), {}, {"tau_left": 1.0, "tau_right": 1.0}, (0.0, 1.0),
                 SkidSteerParams(m=-1.0))
    assert e.value.where == "params.m"
    with pytest.raises(InputError) as e:
        simulate(SkidSteerSlip(), {}, {"tau_left": 1.0, "tau_right": 1.0}, (0.0, 1.0),
                 SkidSteerSlipParams(J_w=0.0))
    assert e.value.where == "params.J_w"


def test_structure_is_the_laws_and_flags_not_the_numbers():
    assert SkidSteer() == SkidSteer(friction=LuGre())
    assert SkidSteer() != SkidSteer(friction=LuGre(velocity_damping=True))
    assert SkidSteer() != SkidSteer(work=True) != SkidSteerSlip()
    assert SkidSteer(lateral=Coulomb()).state_names == SkidSteer().state_names
    m = SkidSteer(lateral=LuGre(), work=True)
    assert m.state_names[5:] == ("z_1", "z_2", "z_3", "z_4", "z_lat_1", "z_lat_2", "z_lat_3",
                                 "z_lat_4", "work")
    assert SkidSteer().state_names == ("x", "y", "theta", "vx", "omega", "z_1", "z_2", "z_3",
                                       "z_4")                                  # Guide 1 eq. 15
    assert SkidSteerSlip().state_names[5:9] == tuple(f"phi_dot_{i}" for i in range(1, 5))


@pytest.mark.filterwarnings("ignore::wmrsim.friction.base.FrictionWarning")  # tire_lugre set
@pytest.mark.parametrize("model", [SkidSteer(), SkidSteer(lateral=Coulomb(), work=True),
                                   SkidSteer(friction=Viscous()), SkidSteerSlip()],
                         ids=["lugre", "lateral_work", "viscous", "slip"])
def test_batch_rhs_equals_rhs(model):
    """The stacked batch's per-wheel-scalar form gives the single robot's values."""
    rng = np.random.default_rng(4)
    p = model.default_params()
    n_x = len(model.state_names)
    for _ in range(5):
        x = jnp.asarray(rng.normal(size=n_x) * np.r_[1, 1, 3, 2, 2, [0.01] * (n_x - 5)])
        u = jnp.asarray(rng.uniform(-10, 10, 2))
        a = np.asarray(model.rhs(0.0, x, u, p))
        b = np.asarray(model.batch_rhs(0.0, x, u, p))
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13)
