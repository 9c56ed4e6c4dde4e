"""Friction laws (wmrsim.friction): the plug-in contract over every registered law, the exact
results of docs/physics.md §4 (LuGre steady-state map and relaxation rate, the invariant set
|z| ≤ Fs/σ0, the passivity condition), the regularisation bound of the Coulomb law, parameter
checks that name the key.

Nothing here integrates the robot: the laws are pure functions, checked pointwise (with
hypothesis over random velocities and states) and with jax derivatives.
"""

from __future__ import annotations

import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmrsim.errors import InputError
from wmrsim.friction import (
    FRICTION_LAWS,
    Coulomb,
    CoulombParams,
    FrictionLaw,
    FrictionWarning,
    LuGre,
    LuGreParams,
    Stribeck,
    TireLuGre,
    TireLuGreParams,
    Viscous,
    get_friction_law,
)
from wmrsim.friction.base import safe_pow
from wmrsim.friction.lugre import passivity_bound

LAWS = sorted(FRICTION_LAWS)
#: Velocities [m/s] (numpy: jax arrays are made inside the tests, after the session fixture
#: has switched jax to float64).
V_NP = np.array([-30.0, -2.5, -0.3, -1e-4, 0.0, 1e-4, 0.3, 2.5, 30.0])


@pytest.fixture(params=LAWS)
def law(request) -> FrictionLaw:
    return FRICTION_LAWS[request.param]()


# -- the contract --------------------------------------------------------------------------
def test_table_of_laws_names_each_class():
    assert set(LAWS) == {"viscous", "coulomb", "stribeck", "lugre", "tire_lugre"}
    for name, cls in FRICTION_LAWS.items():
        assert issubclass(cls, FrictionLaw) and cls.name == name and cls.description
    with pytest.raises(InputError, match="did you mean 'lugre'") as e:
        get_friction_law("lugr", "options.friction")
    assert e.value.where == "options.friction"


def test_contract_shapes_jit_and_float_leaves(law):
    p = law.default_params()
    assert all(np.asarray(leaf).dtype.kind == "f" for leaf in jax.tree_util.tree_leaves(p))
    V = jnp.asarray(V_NP)
    assert V.dtype == jnp.float64
    k = V.shape[0]
    z = jnp.linspace(-0.01, 0.01, k * law.n_states).reshape(k, law.n_states)
    F, zd = law.force(V, z, p), law.state_rate(V, z, p)
    assert F.shape == (k,) and zd.shape == (k, law.n_states)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(zd))
    assert len(law.state_names) == len(law.state_units) == law.n_states
    np.testing.assert_allclose(jax.jit(law.force)(V, z, p), F, rtol=1e-13, atol=1e-13)
    S, Sd = law.storage(z, p), law.storage_rate(V, z, p)
    assert S.shape == Sd.shape == (k,) and np.all(np.asarray(S) >= 0)
    # storage_rate is dS/dz · ż
    dS = jax.vmap(jax.grad(lambda zz: jnp.sum(law.storage(zz[None], p))))(z)
    np.testing.assert_allclose(Sd, jnp.sum(dS * zd, axis=-1), rtol=1e-12, atol=1e-12)
    # the law object is structure only: equal and hashable
    assert law == type(law)() and hash(law) == hash(type(law)())


def test_friction_opposes_the_contact_velocity_at_steady_state(law):
    """F_ss(v) v > 0 for v ≠ 0 and F_ss odd: a resistive force, never a push (Guide 1's
    MATLAB code had the opposite sign)."""
    p = law.default_params()
    v = jnp.concatenate([-jnp.logspace(-5, 2, 60), jnp.logspace(-5, 2, 60)])
    f = np.asarray(law.steady_force(v, p))
    assert np.all(f * np.asarray(v) > 0)
    np.testing.assert_allclose(np.asarray(law.steady_force(-v, p)), -f, rtol=1e-14)
    # settled internal states reproduce the steady force and do not move
    zs = law.steady_states(v, p)
    np.testing.assert_allclose(law.force(v, zs, p), f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(law.state_rate(v, zs, p), 0.0, atol=1e-12)


@pytest.mark.parametrize("law_", [Viscous(), Coulomb(), Stribeck()], ids=lambda x: x.name)
def test_static_laws_are_their_steady_state(law_):
    p = law_.default_params()
    V = jnp.asarray(V_NP)
    np.testing.assert_array_equal(law_.force(V, None, p), law_.steady_force(V, p))
    assert law_.n_states == 0


def test_viscous_and_coulomb_formulas():
    v = np.array([-2.0, -0.01, 0.0, 0.003, 1.5])
    np.testing.assert_allclose(Viscous().force(jnp.asarray(v), None,
                                               Viscous.params_class(mu=7.0)), 7.0 * v)
    p = CoulombParams(Fc=3.0, v_eps=0.01)
    f = np.asarray(Coulomb().force(jnp.asarray(v), None, p))
    # the stated regularisation bound: |F − Fc sgn v| ≤ 2 Fc exp(−2|v|/v_eps)
    assert np.all(np.abs(f - 3.0 * np.sign(v)) <= 2 * 3.0 * np.exp(-2 * np.abs(v) / 0.01)
                  + 1e-15)
    # slope at zero: Fc / v_eps
    slope = jax.grad(lambda x: Coulomb().force(x[None], None, p)[0])(0.0)
    assert float(slope) == pytest.approx(300.0, rel=1e-12)


# -- LuGre: exact results of docs/physics.md §4 --------------------------------------------------
def test_lugre_steady_state_map_is_g_sgn_plus_viscous():
    p = LuGreParams()
    v = np.linspace(-20, 20, 81)
    g = p.Fc + (p.Fs - p.Fc) * np.exp(-np.abs(v / p.vs) ** 2)
    np.testing.assert_allclose(LuGre().steady_force(jnp.asarray(v), p),
                               g * np.sign(v) + p.sigma2 * v, rtol=1e-14, atol=1e-14)
    # Guide 1's numbers: 2 F_ss(v) = τ/r = 100 N at v ≈ 2.48 m/s (σ2 dominates, g ≈ Fs)
    assert 2 * float(LuGre().steady_force(jnp.array([2.4831160792]), p)[0]) == pytest.approx(
        100.0, abs=1e-7)


@pytest.mark.parametrize("v", [-3.0, -0.2, 0.05, 1.0, 12.5])
def test_lugre_relaxes_exponentially_with_time_constant_g_over_sigma0_v(v):
    """ż is linear in z with slope −σ0|v|/g(v): z(t) − z_ss ∝ exp(−t σ0|v|/g(v)); checked by
    the derivative and against the exact solution integrated by hand over one step."""
    p = LuGreParams()
    g = p.Fc + (p.Fs - p.Fc) * math.exp(-((v / p.vs) ** 2))
    rate = lambda z: LuGre().state_rate(jnp.array([v]), jnp.array([[z]]), p)[0, 0]  # noqa: E731
    assert float(jax.grad(rate)(0.001)) == pytest.approx(-p.sigma0 * abs(v) / g, rel=1e-13)
    z_ss = g * math.copysign(1, v) / p.sigma0
    assert float(rate(z_ss)) == pytest.approx(0.0, abs=1e-15)
    # exact: z(t) = z_ss + (z0 − z_ss) e^{−t/T}; RK4 with small steps on the law alone agrees
    T, z0 = g / (p.sigma0 * abs(v)), -0.004
    h, n = T / 200, 400

    def step(_, z):
        k1 = rate(z)
        k2 = rate(z + h / 2 * k1)
        k3 = rate(z + h / 2 * k2)
        k4 = rate(z + h * k3)
        return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    z = jax.jit(lambda z: jax.lax.fori_loop(0, n, step, z))(jnp.asarray(z0))
    assert float(z) == pytest.approx(z_ss + (z0 - z_ss) * math.exp(-n * h / T), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-50, 50), sign=st.sampled_from([-1.0, 1.0]),
       fc=st.floats(0.05, 2.0), extra=st.floats(0.0, 2.0), s0=st.floats(1.0, 1e6))
def test_lugre_invariant_set_boundary_points_inward(v, sign, fc, extra, s0):
    """On |z| = Fs/σ0 the vector field points into the set (ż·sgn z ≤ 0) for every v, so
    |z(0)| ≤ Fs/σ0 ⇒ |z(t)| ≤ Fs/σ0 (not g(v)/σ0, which is smaller)."""
    p = LuGreParams(sigma0=s0, Fc=fc, Fs=fc + extra)
    zb = sign * p.Fs / p.sigma0
    zd = float(LuGre().state_rate(jnp.array([v]), jnp.array([[zb]]), p)[0, 0])
    assert zd * sign <= 1e-12 * max(1.0, abs(v))


def test_lugre_bristles_stay_in_the_invariant_set_along_a_random_velocity():
    """Integrate ż alone for a rough velocity history from the boundary: |z| ≤ Fs/σ0."""
    p = LuGreParams(sigma0=1e3)
    rng = np.random.default_rng(4)
    vs = jnp.asarray(np.repeat(rng.normal(0, 2, 200), 50))
    h = 1e-4

    def step(z, v):                           # explicit midpoint: h σ0|v|/g ≪ 1 here
        f = lambda z: LuGre().state_rate(v[None], z[None, None], p)[0, 0]  # noqa: E731
        z = z + h * f(z + h / 2 * f(z))
        return z, z

    _, zs = jax.jit(lambda z0: jax.lax.scan(step, z0, vs))(jnp.asarray(p.Fs / p.sigma0))
    assert float(jnp.max(jnp.abs(zs))) <= p.Fs / p.sigma0 * (1 + 1e-9)
    assert float(jnp.min(zs)) < 0 < float(jnp.max(zs))      # it visited both sides


def test_passivity_warning_says_so_and_velocity_damping_silences_it():
    bound = passivity_bound(LuGreParams())
    assert bound == pytest.approx(20 * 0.28 / (0.34 - 0.28))
    assert LuGre().caveats(LuGreParams()) == []               # Table V is passive
    (msg,) = LuGre().caveats(LuGreParams(sigma1=100.0))
    assert "passivity" in msg and "sigma1 < sigma2*Fc/(Fs - Fc)" in msg and "93.33" in msg
    assert LuGre(velocity_damping=True).caveats(LuGreParams(sigma1=100.0)) == []
    # the published tire set violates it (σ1 = 4.95 vs 0.00225)
    assert "passivity" in TireLuGre().caveats(TireLuGreParams())[0]
    # through the model's parameter check: a FrictionWarning naming the key
    from wmrsim.models.skid_steer import SkidSteer, SkidSteerParams

    with pytest.warns(FrictionWarning, match=r"params\.friction: .*passivity"):
        SkidSteer().validate_params(SkidSteerParams(friction=LuGreParams(sigma1=100.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        SkidSteer(friction=LuGre(velocity_damping=True)).validate_params(
            SkidSteerParams(friction=LuGreParams(sigma1=100.0, vd=0.05)))


def test_velocity_damping_formula():
    p = LuGreParams(vd=0.1)
    v, z = jnp.array([0.05, 0.3]), jnp.array([[0.001], [0.002]])
    zd = np.asarray(LuGre().state_rate(v, z, p))[:, 0]
    s1 = p.sigma1 * np.exp(-(np.asarray(v) / 0.1) ** 2)
    np.testing.assert_allclose(LuGre(velocity_damping=True).force(v, z, p),
                               p.sigma0 * z[:, 0] + s1 * zd + p.sigma2 * v, rtol=1e-14)


def test_tire_lugre_is_normalised_and_needs_wheel_spin():
    law = TireLuGre()
    assert law.normalised and law.needs_wheel_spin and law.n_states == 1
    p = TireLuGreParams()
    v = jnp.array([-1.0, 0.5])
    g = 0.5 + 0.4 * np.exp(-np.sqrt(np.abs(np.asarray(v)) / 12.5))         # δ = 1/2
    np.testing.assert_allclose(law.steady_force(v, p), g * np.sign(v) + 0.0018 * v,
                               rtol=1e-14)
    assert not any(L.needs_wheel_spin for L in (Viscous(), Coulomb(), Stribeck(), LuGre()))


def test_safe_pow_has_a_finite_derivative_at_zero():
    for d in (0.5, 1.0, 2.0):
        assert float(safe_pow(jnp.asarray(0.0), d)) == 0.0
        assert float(jax.grad(lambda a, d=d: safe_pow(a, d))(0.0)) == 0.0
        assert float(safe_pow(jnp.asarray(0.25), d)) == pytest.approx(0.25**d)
    # the tire law's Jacobian at zero slip is finite (the implicit solver needs it)
    J = jax.jacfwd(lambda v: TireLuGre().force(v, jnp.zeros((1, 1)), TireLuGreParams()))(
        jnp.zeros(1))
    assert np.all(np.isfinite(J))


# -- parameter checks name the key ---------------------------------------------------------
@pytest.mark.parametrize(("law_cls", "values", "key", "fragment"), [
    (LuGre, {"Fs": 0.2}, "Fs", "must be ≥ the Coulomb level Fc"),
    (LuGre, {"sigma0": -20}, "sigma0", "> 0"),
    (LuGre, {"sigma1": -1}, "sigma1", "≥ 0"),
    (LuGre, {"sigma2": -0.5}, "sigma2", "≥ 0"),
    (LuGre, {"Fc": 0}, "Fc", "> 0"),
    (LuGre, {"vs": 0}, "vs", "> 0"),
    (TireLuGre, {"mu_s": 0.1}, "mu_s", "Coulomb level mu_c"),
    (Stribeck, {"Fs": 0.1}, "Fs", "Fs"),
    (Coulomb, {"v_eps": 0}, "v_eps", "> 0"),
    (Viscous, {"mu": -1}, "mu", "≥ 0"),
    (LuGre, {"sigma0": "2*x"}, "sigma0", "arithmetic"),
])
def test_bad_parameters_raise_input_error_naming_the_key(law_cls, values, key, fragment):
    with pytest.raises(InputError) as e:
        law_cls.from_mapping(values, "params.friction")
    assert e.value.where == f"params.friction.{key}"
    assert fragment in str(e.value)


def test_unknown_parameter_key_is_named_with_a_suggestion():
    with pytest.raises(InputError, match="did you mean 'sigma0'") as e:
        LuGre.from_mapping({"sigma_0": 3}, "params.friction")
    assert e.value.where == "params.friction"


def test_params_check_on_construction():
    with pytest.raises(InputError, match="LuGreParams.Fs"):
        LuGreParams(Fc=0.5, Fs=0.4)
    with pytest.raises(InputError, match="sigma0"):
        LuGreParams(sigma0=-1.0)


def test_delta_is_structure_read_from_the_table():
    """δ is a field of the law (it changes the compiled function), read from ``delta``."""
    law, p = LuGre.from_mapping({"delta": 1.5}, "params.friction")
    assert law.delta == 1.5 and law != LuGre() and LuGre().delta == 2.0
    assert TireLuGre().delta == 0.5 and Stribeck.from_mapping({}, "f")[0].delta == 2.0
    v = np.array([-3.0, 0.5, 4.0])
    g = p.Fc + (p.Fs - p.Fc) * np.exp(-np.abs(v / p.vs) ** 1.5)
    np.testing.assert_allclose(law.steady_force(jnp.asarray(v), p),
                               g * np.sign(v) + p.sigma2 * v, rtol=1e-14)
    for bad in (0, -1):
        with pytest.raises(InputError) as e:
            Stribeck.from_mapping({"delta": bad}, "params.lateral")
        assert e.value.where == "params.lateral.delta"
