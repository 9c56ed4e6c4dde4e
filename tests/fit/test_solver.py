"""The estimator's own parts: the Levenberg–Marquardt loop and its stopping rule, the bounds
read from a model's rules, the ordering transformation, automatic segments, held-out
validation.

Oracles: closed-form minima of small least-squares problems, the rules the models document,
an exact inverse, independent logs (tests/fit/_oracle.py).
"""

from __future__ import annotations

import math

import _oracle as orc
import numpy as np
import pytest

from wmrsim._float64 import float64


def _lm(rj, z0, **kw):
    import jax

    from wmrsim.fit.estimator import Settings, _marquardt

    with float64():
        import jax.numpy as jnp

        out = jax.jit(lambda z: _marquardt(rj, z, Settings(**kw)))(jnp.asarray(z0, float))
        return [np.asarray(v) if not isinstance(v, dict) else
                {k: np.asarray(x) for k, x in v.items()} for v in out]


def _rosenbrock(z):
    """``r = (10 (z1 − z0²), 1 − z0)``: minimum 0 at (1, 1), a curved valley where
    Levenberg–Marquardt rejects steps."""
    import jax.numpy as jnp

    r = jnp.stack([10.0 * (z[1] - z[0] ** 2), 1.0 - z[0]])
    J = jnp.array([[-20.0 * z[0], 10.0], [-1.0, 0.0]])
    return r, J, J, r


def test_marquardt_reaches_the_minimum_through_rejected_steps():
    """From (−1.2, 1) the valley forces rejections (the damping grows, the steps shrink): the
    stopping rule looks at the undamped Gauss–Newton prediction at the current point, so the
    fit does not stop on a short damped step, and ends at (1, 1)."""
    z, conv, it, r, J, info = _lm(_rosenbrock, [-1.2, 1.0], max_iter=500)
    assert conv, info
    assert info["rejected"] > 0                      # the test exercises rejections
    np.testing.assert_allclose(z, [1.0, 1.0], atol=1e-8)


def test_marquardt_does_not_call_a_stopped_point_converged():
    """With an evaluation budget too small to get down the valley the loop says it did not
    converge (a verdict that can fail)."""
    z, conv, it, r, J, info = _lm(_rosenbrock, [-1.2, 1.0], max_iter=4)
    assert not conv and int(it) == 4
    assert abs(z[0] - 1.0) > 1e-3


def test_marquardt_noisy_linear_problem_stops_at_the_least_squares_solution():
    """A linear problem with residual noise (cost far from 0): the minimum is the normal
    equations' solution; the rule ``pred_GN ≤ FTOL·cost`` ends there."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(200, 3)) * np.array([1.0, 100.0, 0.01])    # badly scaled columns
    y = A @ np.array([1.0, -2.0, 3.0]) + rng.normal(size=200)
    import jax.numpy as jnp

    Aj, yj = jnp.asarray(A), jnp.asarray(y)

    def rj(z):
        r = Aj @ z - yj
        return r, Aj, Aj, r

    z, conv, it, r, J, info = _lm(rj, [0.0, 0.0, 0.0])
    best = np.linalg.lstsq(A, y, rcond=None)[0]
    assert conv
    np.testing.assert_allclose(z, best, rtol=1e-6)


# -- bounds from the model's rules ----------------------------------------------------------------
def _skid_free(names):
    from wmrsim.models.param_names import parse_name
    from wmrsim.models.skid_steer import SkidSteer
    from wmrsim.scenario.fit_params import FreeParam, get_value

    m = SkidSteer()
    p = m.default_params()
    out = []
    for n in names:
        path, idx = parse_name(n, "t")
        out.append(FreeParam(n, path, idx, get_value(p, path, idx, n, "t")))
    return m, p, out


def test_model_bounds_are_the_documented_rules_of_the_skid_steer():
    """m > 0, I > 0, σ2 ≥ 0, Fc in (0, Fs] with Fs at its start, Fs ≥ Fc, x_icr free (the
    rules of SkidSteer.validate_params and the LuGre law)."""
    from wmrsim.fit.bounds import model_bounds

    m, p, free = _skid_free(["m", "I", "friction.sigma2", "friction.Fc", "friction.Fs",
                             "x_icr"])
    b = dict(zip([f.name for f in free], model_bounds(m, p, free)))
    Fc, Fs = float(p.friction.Fc), float(p.friction.Fs)
    assert b["m"] == (0.0, math.inf) and b["I"] == (0.0, math.inf)
    assert b["friction.sigma2"] == (0.0, math.inf)
    # the probe brackets a boundary to bounds._RESOLUTION of its size and keeps the inner end
    from wmrsim.fit.bounds import _RESOLUTION

    assert b["friction.Fc"][0] == 0.0 and b["friction.Fc"][1] == pytest.approx(
        Fs, rel=2 * _RESOLUTION) and b["friction.Fc"][1] <= Fs
    assert b["friction.Fs"][0] == pytest.approx(Fc, rel=2 * _RESOLUTION) and \
        b["friction.Fs"][0] >= Fc
    assert b["friction.Fs"][1] == math.inf
    assert b["x_icr"] == (-math.inf, math.inf)


def test_ordered_pair_transformation_round_trips_and_keeps_the_order():
    """Fs fitted above Fc (``Fs = Fc + exp(φ)``): to_phi inverts from_phi, and every φ gives
    Fs > Fc."""
    from wmrsim.scenario.fit_params import FreeParam, from_phi, to_phi

    fc = FreeParam("friction.Fc", ("friction", "Fc"), None, 0.3, 0.0, math.inf)
    fs = FreeParam("friction.Fs", ("friction", "Fs"), None, 0.5, above="friction.Fc")
    free = [fc, fs]
    with float64():
        phi = to_phi(free, [0.3, 0.5])
        np.testing.assert_allclose(np.asarray(from_phi(free, phi)), [0.3, 0.5], rtol=1e-14)
        for f in np.random.default_rng(1).normal(scale=5.0, size=(50, 2)):
            th = np.asarray(from_phi(free, f))
            assert th[1] > th[0] > 0


def test_numpy_transformation_and_its_jacobian_equal_the_traced_ones():
    """Outside the compiled fit, from_phi runs on numpy (no program compiled) and
    jacobian_phi gives ∂θ/∂φ exactly: both equal the jax versions (jax.jacfwd), for every
    kind of bound and a parameter kept above another."""
    import jax
    import jax.numpy as jnp

    from wmrsim.scenario.fit_params import FreeParam, from_phi, jacobian_phi

    free = [FreeParam("a", ("a",), None, 2.0),
            FreeParam("b", ("b",), None, 2.0, 0.0),
            FreeParam("c", ("c",), None, -1.0, -math.inf, 0.0),
            FreeParam("d", ("d",), None, 0.5, 0.0, 1.0),
            FreeParam("e", ("e",), None, 3.0, above="b")]
    with float64():
        for f in np.random.default_rng(2).normal(scale=2.0, size=(20, 5)):
            th = from_phi(free, f)
            assert isinstance(th, np.ndarray)
            np.testing.assert_allclose(th, np.asarray(from_phi(free, jnp.asarray(f))),
                                       rtol=1e-14)
            want = np.asarray(jax.jacfwd(lambda g: from_phi(free, g))(jnp.asarray(f)))
            np.testing.assert_allclose(jacobian_phi(free, f), want, rtol=1e-12, atol=1e-300)


# -- automatic segments ---------------------------------------------------------------------------
def test_auto_segments_single_shooting_at_the_truth_more_segments_from_a_rough_start(tmp_path):
    """The drift rule: at the true values the simulation stays with the log (S = 1); radii and
    track 40 % off turn the heading away within seconds (S > 1, a power of two)."""
    from wmrsim.fit.estimator import auto_segments
    from wmrsim.fit.run import prepare_fit

    log = orc.diffdrive_log(tmp_path, T=16.0, hz=10.0, seed=11, cmd_seed=3)
    at_truth = prepare_fit(log.with_start(log.truth, "truth"))
    S, info = auto_segments(at_truth[0].model, at_truth[0].params, at_truth[3][0])
    assert S == 1 and info["drift_time_s"] is None
    rough = {k: v * (1.4 if k.startswith("r") else 0.6) for k, v in log.truth.items()}
    off = prepare_fit(log.with_start(rough, "rough"))
    S, info = auto_segments(off[0].model, off[0].params, off[3][0])
    assert S > 1 and S & (S - 1) == 0, info
    assert 0 < info["drift_time_s"] < 16.0


# -- held-out validation -------------------------------------------------------------------------
def test_held_out_validation_passes_the_same_robot_and_fails_another(tmp_path):
    """Fitted on one log of a robot: a second log of the same robot (other commands, other
    noise) is predicted within its noise (passed, status converged, exit 0); a log of a robot
    whose right wheel is 3 % larger is not (the validation names it, status misfit)."""
    import wmrsim

    fit_log = orc.diffdrive_log(tmp_path / "a", T=16.0, hz=10.0, seed=11, cmd_seed=3)
    same = orc.diffdrive_log(tmp_path / "b", T=16.0, hz=10.0, seed=12, cmd_seed=4)
    other = orc.diffdrive_log(tmp_path / "c", truth=dict(r_R=0.0805 * 1.03, r_L=0.0795,
                                                         l=0.262),
                              T=16.0, hz=10.0, seed=13, cmd_seed=4)
    res = wmrsim.fit(fit_log.scenario, plots=False, validate=[same.csv])
    assert res.status == "converged", res.report["message"]
    (v,) = res.report["validation"]
    assert v["passed"] and 0.5 < v["chi2_per_sample"] < 1.5, v
    res = wmrsim.fit(fit_log.scenario, plots=False, validate=[other.csv])
    assert res.status == "misfit", res.report["message"]
    (v,) = res.report["validation"]
    assert not v["passed"] and v["chi2_per_sample"] > 1.5, v
    assert other.csv.stem in res.report["message"]
