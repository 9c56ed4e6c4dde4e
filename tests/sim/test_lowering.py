"""The fused polynomial sin/cos (wmrsim.sim._sincos) against NumPy and its derivative, and the
engine's lowering of every model's sin and cos to it (wmrsim.sim._lowering)."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim.sim._sincos import sincos


@pytest.mark.parametrize("limit", [1e-8, 0.78, 3.2, 100.0, 1e4, 1e6, 1e9])
def test_within_one_ulp_of_numpy(limit):
    import jax
    rng = np.random.default_rng(int(np.log10(limit) + 20))
    th = rng.uniform(-limit, limit, 100_000)
    # quadrant boundaries and exact multiples of pi/2, where the reduction is most delicate
    edges = np.arange(-8, 9) * (np.pi / 4)
    th = np.concatenate([th, edges[np.abs(edges) <= limit], [0.0, -0.0]])
    s, c = (np.asarray(v) for v in jax.jit(sincos)(th))
    eps = np.spacing(1.0)
    assert np.max(np.abs(s - np.sin(th))) <= eps
    assert np.max(np.abs(c - np.cos(th))) <= eps
    # relative accuracy near zero (sin θ ≈ θ must not lose its digits)
    small = np.abs(th) < 1e-3
    if small.any():
        np.testing.assert_allclose(s[small], np.sin(th[small]), rtol=2 * eps, atol=0)


def test_derivatives_are_cos_and_minus_sin():
    import jax
    th = np.linspace(-20, 20, 101)
    ds = jax.vmap(jax.grad(lambda t: sincos(t)[0]))(th)
    dc = jax.vmap(jax.grad(lambda t: sincos(t)[1]))(th)
    np.testing.assert_allclose(ds, np.cos(th), atol=4e-15)
    np.testing.assert_allclose(dc, -np.sin(th), atol=4e-15)


# -- the engine's lowering of sin/cos (wmrsim.sim._lowering) -----------------------------------
def test_lowered_functions_equal_explicit_sincos_bit_for_bit():
    """A function written with jnp.sin/jnp.cos, lowered, computes exactly what the same
    function written with sincos computes — also inside nested jit calls (jnp.where), under
    vmap — and its derivatives agree with those of sin and cos to rounding."""
    import jax
    import jax.numpy as jnp

    from wmrsim.sim._lowering import lowered

    def plain(x, p):
        s, c = jnp.sin(x), jnp.cos(x)
        return jnp.stack([jnp.where(x[0] > 0, s[0] * p["a"], c[1]), (s * c).sum(),
                          jnp.tan(x[2])])

    def explicit(x, p):
        s, c = sincos(x)
        return jnp.stack([jnp.where(x[0] > 0, s[0] * p["a"], c[1]), (s * c).sum(),
                          jnp.tan(x[2])])

    p = {"a": 2.0}
    X = np.random.default_rng(0).normal(size=(256, 3)) * 5
    a = jax.jit(jax.vmap(lowered(plain), in_axes=(0, None)))(X, p)
    b = jax.jit(jax.vmap(explicit, in_axes=(0, None)))(X, p)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # no sin or cos primitive is left in the lowered program
    text = str(jax.make_jaxpr(lowered(plain))(X[0], p))
    assert " sin " not in text and " cos " not in text and " tan " in text
    ga = jax.jacfwd(lambda x: lowered(plain)(x, p))(X[1])
    gb = jax.jacfwd(lambda x: plain(x, p))(X[1])
    np.testing.assert_allclose(np.asarray(ga), np.asarray(gb), rtol=1e-14, atol=1e-14)


def test_min_size_keeps_xla_sin_for_small_operands_only():
    """With ``min_size`` only sin/cos of operands of at least that many elements are
    replaced; a lowered function called again with other values (also inside an enclosing
    trace, whose values its cached jaxpr must not keep) computes with those values."""
    import jax
    import jax.numpy as jnp

    from wmrsim.sim._lowering import SCALAR_MIN_SIZE, lowered

    def f(a, th):
        return jnp.sin(a) * 2.0, jnp.cos(th)

    g = lowered(f, SCALAR_MIN_SIZE)
    th = jnp.linspace(-3.0, 3.0, SCALAR_MIN_SIZE)
    text = str(jax.make_jaxpr(g)(jnp.asarray(0.4), th))
    assert text.count(" sin ") == 1 and " cos " not in text
    for a in (0.4, -1.3):
        s, c = jax.jit(g)(jnp.asarray(a), th + a)
        assert float(s) == 2.0 * float(jnp.sin(a))
        np.testing.assert_array_equal(np.asarray(c), np.asarray(jax.jit(sincos)(th + a)[1]))

    cell = {}
    h = lowered(lambda x: jnp.sin(x * cell["k"]), 1)

    def outer(k):        # h then reads a tracer of the enclosing jit: one per trace
        cell["k"] = k
        return h(jnp.asarray(0.5))

    for k in (1.0, jnp.asarray(3.0), jnp.asarray([2.0])):      # three traces of outer
        y = np.ravel(jax.jit(outer)(k))
        np.testing.assert_allclose(y, np.sin(0.5 * np.ravel(k)), rtol=1e-15)


def test_every_registered_model_is_lowered_without_changing_its_values(tricycle):
    """Each model's rhs and derived, lowered, agree with the plain functions to rounding."""
    import jax.numpy as jnp

    from wmrsim.registry import MODELS
    from wmrsim.sim._lowering import lowered

    rng = np.random.default_rng(3)
    for name, entry in MODELS.items():
        setup = entry.read(entry.model, tricycle if entry.needs_robot else None, {}, {},
                           "robot")
        m, p = setup.model, setup.params
        x = jnp.asarray(rng.normal(size=len(m.state_names)) * 0.3)
        u = jnp.asarray(rng.normal(size=len(m.input_names)) * 0.3)
        for f in (m.rhs, m.derived):
            np.testing.assert_allclose(np.asarray(lowered(f)(0.0, x, u, p)),
                                       np.asarray(f(0.0, x, u, p)), rtol=1e-13, atol=1e-13,
                                       err_msg=name)


def test_an_unreadable_jaxpr_falls_back_to_the_function_as_written(monkeypatch):
    """Should a JAX version change the jaxpr interface, the function runs as written (same
    values to rounding), with one warning."""
    import jax.numpy as jnp

    from wmrsim.sim import _lowering

    def broken(*a):
        raise AttributeError("no such field")

    monkeypatch.setattr(_lowering, "_evaluate", broken)
    monkeypatch.setattr(_lowering, "_WARNED", [])
    f = _lowering.lowered(lambda x: jnp.sin(x) * 2.0)
    with pytest.warns(RuntimeWarning, match="lowering is not available"):
        y = f(jnp.asarray(0.3))
    assert float(y) == pytest.approx(2 * np.sin(0.3), rel=1e-15)


def test_the_lowering_follows_the_cpu_rule_and_can_be_turned_off(monkeypatch):
    """``WMRSIM_SINCOS``: ``off`` leaves XLA's sin in the program, ``on`` replaces it, unset
    (``auto``) replaces it on the CPU backend only; another value is refused by name."""
    import jax
    import jax.numpy as jnp

    from wmrsim.errors import InputError
    from wmrsim.sim._lowering import SINCOS_ENV, lowered, lowering_enabled

    def f(x):
        return jnp.sin(x) * 2.0

    x = jnp.linspace(0.0, 1.0, 16)

    def has_sin():
        return " sin " in f" {jax.make_jaxpr(lowered(f))(x)} "

    monkeypatch.setenv(SINCOS_ENV, "off")
    assert not lowering_enabled() and has_sin()
    monkeypatch.setenv(SINCOS_ENV, "on")
    assert lowering_enabled() and not has_sin()
    monkeypatch.delenv(SINCOS_ENV)
    assert lowering_enabled() == (jax.default_backend() == "cpu")
    assert has_sin() != (jax.default_backend() == "cpu")
    monkeypatch.setenv(SINCOS_ENV, "maybe")
    with pytest.raises(InputError, match="WMRSIM_SINCOS = 'maybe'; expected auto, on or off"):
        lowering_enabled()
