"""simulate_batch: agreement with simulate (both methods), failure isolation, events, errors."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import equinox as eqx
import numpy as np
import pytest

from wmrsim import simulate
from wmrsim.errors import InputError
from wmrsim.models.base import Model
from wmrsim.models.unicycle import Unicycle
from wmrsim.sim.batch import simulate_batch


class GrowthParams(eqx.Module):
    a: float = 0.0


@dataclass(frozen=True)
class Growth(Model):
    """ẋ = a x² (finite-time blow-up at t = 1/(a x0) for a x0 > 0): x = x0 / (1 − a x0 t)."""

    name: ClassVar[str] = "growth"
    state_names = ("x",)
    state_units = ("m",)
    input_names = ()
    input_units = ()

    def default_params(self):
        return GrowthParams()

    def rhs(self, t, x, u, p):
        return p.a * x**2


V = np.array([0.5, 1.0, 1.5, 2.0, -1.0])
OMEGA = 0.7


def _closed_form(v, t, w=OMEGA):
    return np.stack([v[:, None] * np.sin(w * t)[None] / w,
                     v[:, None] * (1 - np.cos(w * t))[None] / w], axis=2)


def test_batch_of_one_equals_simulate():
    m = Unicycle()
    inputs = {"v": 1.2, "omega": {"table": [[0, 0.3], [1, -0.4]], "interp": "previous"}}
    tr = simulate(m, {"theta": 0.1}, inputs, (0.0, 2.0))
    b = simulate_batch(m, {"theta": 0.1}, inputs, (0.0, 2.0))
    assert len(b) == 1 and b.stats["method"] == "vmap"
    r = b.robot(0)
    np.testing.assert_array_equal(r.t, tr.t)
    np.testing.assert_allclose(r.x, tr.x, rtol=0, atol=1e-13)
    assert (r.status, r.message) == (tr.status, tr.message)
    np.testing.assert_allclose(b.final("x"), tr["x"][-1], atol=1e-13)


@pytest.mark.parametrize("method", ["stacked", "vmap"])
def test_each_robot_equals_its_own_simulate(method):
    m = Unicycle()
    rtol, atol = 1e-8, 1e-10
    b = simulate_batch(m, np.zeros((V.size, 3)), {"v": V, "omega": OMEGA}, (0.0, 3.0),
                       method=method, rtol=rtol, atol=atol)
    assert b.stats["method"] == method
    assert list(b.status) == ["success"] * V.size
    assert b.x.shape == (V.size, b.t.size, 3) and b["theta"].shape == (V.size, b.t.size)
    exact = _closed_form(V, b.t)
    for i, v in enumerate(V):
        tr = simulate(m, {}, {"v": float(v), "omega": OMEGA}, (0.0, 3.0), rtol=rtol, atol=atol)
        np.testing.assert_allclose(b.x[i], tr.x, rtol=0, atol=1e-6)
        # each robot is held to its own tolerance (max over robots of each robot's RMS)
        err = np.max(np.abs(b.x[i, :, :2] - exact[i]))
        assert err < 1e3 * (atol + rtol * abs(v) * 3), (i, err)


@pytest.mark.parametrize("solver", ["dopri5", "tsit5"])
def test_failing_robot_is_frozen_and_marked_others_go_on(solver):
    m = Growth()
    a = np.array([0.0, 0.2, 1.0, 0.3])          # robot 2 blows up at t = 1 s
    b = simulate_batch(m, np.ones((4, 1)), {}, (0.0, 2.0), GrowthParams(a=a), method="stacked",
                       solver=solver, rtol=1e-8, atol=1e-10)
    assert list(b.status) == ["success", "success", "failed", "success"]
    assert b.stats["n_rerun"] == 1
    ok = [0, 1, 3]
    exact = 1.0 / (1.0 - a[ok, None] * b.t[None])
    np.testing.assert_allclose(b.x[ok, :, 0], exact, rtol=1e-6)
    tr = simulate(m, [1.0], {}, (0.0, 2.0), GrowthParams(a=1.0), solver=solver, rtol=1e-8,
                  atol=1e-10)
    assert b.robot(2).message == tr.message and "non-finite or exceeded" in tr.message
    assert 0.99 < b.t_end[2] < 1.001
    assert b.counts()["failed"] == 1
    # grouped by difficulty (the failing robot re-sorted among the others): same outcome
    g = simulate_batch(m, np.ones((4, 1)), {}, (0.0, 2.0), GrowthParams(a=a), method="stacked",
                       solver=solver, rtol=1e-8, atol=1e-10, block=2, sort_blocks=2)
    assert list(g.status) == list(b.status) and g.robot(2).message == tr.message
    np.testing.assert_allclose(g.x[ok, :, 0], exact, rtol=1e-6)


@pytest.mark.slow
def test_jackknife_robots_marked_like_simulate():
    from wmrsim.models.trailers import Trailers

    m = Trailers(n=2)
    v = np.array([1.0, -1.0, 0.5])               # reversing jackknifes
    x0 = np.zeros((3, 5))
    x0[:, 3] = 0.2                               # theta_1: a bent first joint
    b = simulate_batch(m, x0, {"omega_0": 0.0, "v_0": v}, (0.0, 10.0), method="stacked")
    assert list(b.status) == ["success", "event", "success"]
    assert b.event[1] == "jackknife"
    tr = simulate(m, x0[1], {"omega_0": 0.0, "v_0": -1.0}, (0.0, 10.0))
    assert tr.status == "event"
    assert b.t_end[1] == pytest.approx(tr.events[0]["t"], abs=1e-12)
    assert b.robot(1).message == tr.message


def test_bad_specs_name_the_key():
    m = Unicycle()
    with pytest.raises(InputError, match="x0"):
        simulate_batch(m, np.zeros((3, 2)), {"v": 1.0, "omega": 0.0}, (0, 1))
    with pytest.raises(InputError, match="inputs.v"):
        simulate_batch(m, np.zeros((3, 3)), {"v": np.ones(4), "omega": 0.0}, (0, 1))
    with pytest.raises(InputError, match="inputs"):
        simulate_batch(m, np.zeros((3, 3)), {"v": 1.0, "omegaa": 0.0}, (0, 1))
    with pytest.raises(InputError, match="params.a"):
        simulate_batch(Growth(), np.ones((3, 1)), {}, (0, 1), GrowthParams(a=np.ones((3, 2))))
    with pytest.raises(InputError, match="method"):
        simulate_batch(m, np.zeros((3, 3)), {"v": 1.0, "omega": 0.0}, (0, 1), method="x")
    with pytest.raises(InputError, match="x0"):
        simulate_batch(m, np.full((2, 3), np.nan), {"v": 1.0, "omega": 0.0}, (0, 1))


class DecayParams(eqx.Module):
    k: float = 1.0


@dataclass(frozen=True)
class Decay(Model):
    """ẋ = −k x, ẏ = −y: stiff for large k (explicit steps bounded by h ≲ 3.3 / k)."""

    name: ClassVar[str] = "decay"
    state_names = ("x", "y")
    state_units = ("m", "m")
    input_names = ()
    input_units = ()

    def default_params(self):
        return DecayParams()

    def rhs(self, t, x, u, p):
        import jax.numpy as jnp

        return jnp.stack([-p.k * x[0], -x[1]])


def test_stiff_robots_are_grouped_and_keep_their_accuracy():
    from wmrsim.sim.stacked import group_order

    k = np.array([1.0, 800.0, 3.0, 600.0, 2.0, 900.0, 5.0, 700.0] * 2)     # interleaved
    kw = dict(method="stacked", rtol=1e-6, atol=1e-9, block=4, ts=[0.0, 0.5, 1.0])
    plain = simulate_batch(Decay(), np.ones((16, 2)), {}, (0.0, 1.0), DecayParams(k=k),
                           sort_blocks=1, **kw)
    grouped = simulate_batch(Decay(), np.ones((16, 2)), {}, (0.0, 1.0), DecayParams(k=k),
                             sort_blocks=4, **kw)
    assert plain.stats["sort_blocks"] == 1 and grouped.stats["sort_blocks"] == 4
    # index blocks all hold a stiff robot; grouped blocks hold robots of similar stiffness
    assert len(set(plain.num_steps[:8])) == 2
    soft, stiff = k < 10, k > 10
    assert grouped.num_steps[soft].max() < 0.2 * grouped.num_steps[stiff].min()
    assert grouped.stats["mean_steps"] < 0.7 * plain.stats["mean_steps"]
    # results come back in the caller's order, each robot to its own tolerance
    exact = np.exp(-np.outer(k, grouped.t))
    for b in (plain, grouped):
        np.testing.assert_allclose(b.x[:, :, 0], exact, rtol=1e-4, atol=1e-8)
        np.testing.assert_allclose(b.x[:, :, 1], np.exp(-b.t)[None].repeat(16, 0), rtol=1e-5)
    # sorting stays inside its index group
    order = group_order(np.array([3.0, 1.0, 2.0, 0.0, 9.0, 8.0]), 4)
    assert order.tolist() == [3, 1, 2, 0, 5, 4]


class RotParams(eqx.Module):
    lam: float = 1e4
    mu: float = 3.0


@dataclass(frozen=True)
class StiffRotation(Model):
    """ẋ = A (x − c), A = [[−λ, μ], [−μ, −λ]], c = (1, 0): the deviation decays as
    ``e^{−λt}`` while it turns at rate μ; a coupled 2 × 2 block, stiff for large λ."""

    name: ClassVar[str] = "stiff_rotation"
    state_names = ("x1", "x2")
    state_units = ("m", "m")
    input_names = ()
    input_units = ()

    def default_params(self):
        return RotParams()

    def rhs(self, t, x, u, p):
        import jax.numpy as jnp

        e1, e2 = x[0] - 1.0, x[1]
        return jnp.stack([-p.lam * e1 + p.mu * e2, -p.mu * e1 - p.lam * e2])


def _rotation_exact(lam, mu, e0, t):
    d = np.exp(-np.outer(lam, t))
    c, s = np.cos(np.outer(mu, t)), np.sin(np.outer(mu, t))
    return np.stack([1.0 + d * (c * e0[0] + s * e0[1]), d * (-s * e0[0] + c * e0[1])], axis=2)


def test_stacked_implicit_batch_keeps_each_robots_accuracy():
    """kvaerno5 on a stacked block (Newton systems solved robot by robot): stiff robots at
    λ = 1e6 /s, where an explicit solver would need ≈ 6e5 steps, each to its own tolerance."""
    lam = np.array([1.0, 1e2, 1e4, 1e6, 3.0, 1e5])
    mu = np.array([2.0, -5.0, 30.0, 1e3, 0.0, -1e4])
    e0 = np.array([0.5, -0.2])
    x0 = np.tile([1.0 + e0[0], e0[1]], (6, 1))
    kw = dict(solver="kvaerno5", rtol=1e-8, atol=1e-10, ts=np.linspace(0.0, 2.0, 41))
    b = simulate_batch(StiffRotation(), x0, {}, (0.0, 2.0), RotParams(lam=lam, mu=mu), **kw)
    assert b.stats["method"] == "stacked" and b.stats["n_rerun"] == 0     # auto → stacked
    assert list(b.status) == ["success"] * 6
    assert b.num_steps.max() < 2000
    exact = _rotation_exact(lam, mu, e0, b.t)
    np.testing.assert_allclose(b.x, exact, rtol=0, atol=1e-7)
    # alone, a robot takes its own (larger) steps: the same answer, to its own global error
    for i in (0, 3):
        tr = simulate(StiffRotation(), x0[i], {}, (0.0, 2.0), RotParams(lam=lam[i], mu=mu[i]),
                      **kw)
        np.testing.assert_allclose(tr.x, exact[i], rtol=0, atol=1e-6)


def test_stacked_implicit_batch_isolates_a_failing_robot():
    """A robot that blows up in a stacked implicit block: marked failed exactly as
    ``simulate`` says, the others integrated to their tolerance."""
    a = np.array([0.0, 0.2, 1.0, 0.3])          # robot 2 blows up at t = 1 s
    kw = dict(solver="kvaerno5", rtol=1e-8, atol=1e-10)
    b = simulate_batch(Growth(), np.ones((4, 1)), {}, (0.0, 2.0), GrowthParams(a=a),
                       method="stacked", **kw)
    assert list(b.status) == ["success", "success", "failed", "success"]
    tr = simulate(Growth(), [1.0], {}, (0.0, 2.0), GrowthParams(a=1.0), **kw)
    assert b.robot(2).message == tr.message
    ok = [0, 1, 3]
    np.testing.assert_allclose(b.x[ok, :, 0], 1.0 / (1.0 - a[ok, None] * b.t[None]),
                               rtol=1e-6)


def test_difficulty_is_the_spectral_radius():
    from wmrsim.sim.stacked import difficulty

    k = np.array([2.0, 50.0, 1000.0])
    s = difficulty(Decay(), np.ones((3, 2)), (), (), DecayParams(k=k), DecayParams(k=0),
                   (0.0, 1.0))
    np.testing.assert_allclose(s, k, rtol=1e-3)


def test_staged_dopri5_takes_diffrax_dopri5_steps():
    """The stacked path's Dopri5 with unrolled stages is diffrax's Dopri5 to rounding."""
    import diffrax as dfx
    import jax
    import jax.numpy as jnp

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _staged_dopri5 import StagedDopri5
    lam = jnp.array([[3.0], [40.0]])

    def f(t, y, a):
        return jnp.stack([-lam[0] * y[0] + jnp.sin(3 * t) * y[1], -lam[1] * (y[1] - jnp.cos(t))])

    def run(solver):
        ctrl = dfx.PIDController(rtol=1e-7, atol=1e-9, pcoeff=0.4, icoeff=0.3,
                                 jump_ts=jnp.array([0.7]))
        sol = dfx.diffeqsolve(dfx.ODETerm(f), solver, 0.0, 2.0, None, jnp.ones((2, 3)),
                              saveat=dfx.SaveAt(ts=jnp.linspace(0, 2, 9)),
                              stepsize_controller=ctrl, max_steps=10_000, throw=False)
        return sol.ys, sol.stats["num_steps"], sol.stats["num_rejected_steps"]

    ys_ref, n_ref, rej_ref = jax.jit(lambda: run(dfx.Dopri5()))()
    ys, n, rej = jax.jit(lambda: run(StagedDopri5()))()
    assert (int(n), int(rej)) == (int(n_ref), int(rej_ref)) and int(n) > 20
    np.testing.assert_allclose(ys, ys_ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("law", ["lugre", "stribeck", "coulomb", "viscous"])
def test_a_batch_checked_in_one_call_fails_exactly_when_a_robot_would(law):
    """The skid-steer's checks in one call on a batch's parameters (a leading robot axis):
    they raise or warn exactly when checking robot by robot would, on random batches where
    a few robots break a rule (a negative mass, a static level below the Coulomb level,
    LuGre's passivity bound with each robot's own bound)."""
    import warnings

    from wmrsim.friction import FRICTION_LAWS
    from wmrsim.models.skid_steer import SkidSteer
    from wmrsim.sim.batch import _batch_params
    from wmrsim.sim.stacked import index_tree

    m = SkidSteer(friction=FRICTION_LAWS[law]())
    assert m.validates_batches
    base = m.default_params()
    rng = np.random.default_rng(1)

    def verdict(p):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                m.validate_params(p)
            except InputError:
                return "error"
        return "warning" if caught else "clean"

    seen = set()
    for trial in range(40):
        n = 6
        vals = {"m": rng.uniform(10, 60, n) * np.where(rng.random(n) < 0.05, -1, 1)}
        fr = {}
        for k in base.friction.values():
            v0 = float(getattr(base.friction, k))
            fr[k] = v0 * rng.uniform(0.2, 2.0, n) if v0 > 0 else np.full(n, v0)
        p = eqx.tree_at(lambda q: q.m, base, vals["m"])
        f = eqx.tree_at(lambda q, fr=fr: tuple(getattr(q, k) for k in fr), base.friction,
                        tuple(fr.values()))
        p = eqx.tree_at(lambda q: q.friction, p, f)
        p, axes, _ = _batch_params(m, p, n)           # the per-robot leaves' axes
        alone = [verdict(index_tree(p, axes, i)) for i in range(n)]
        together = verdict(p)
        assert (together == "clean") == all(a == "clean" for a in alone), (trial, alone)
        seen.update(alone)
    assert {"clean", "error"} <= seen

