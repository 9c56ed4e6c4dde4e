"""Acceptance tests of issue 25 against independent oracles (tests/fit/_oracle.py: numpy/scipy
models, not wmrsim's): global convergence from rough starts, misfit verdicts for wrong model
structures, combinations of parameters seen only together, physical values only.

Each log is made in the test by the oracle, written as a CSV with units and a scenario with a
``[fit]`` table, and fitted through the public ``wmrsim.fit`` / ``wmrsim fit``.
"""

from __future__ import annotations

import json
import math

import _oracle as orc
import numpy as np
import pytest

import wmrsim
from wmrsim.cli import main


def _fit(scenario, **kw):
    return wmrsim.fit(scenario, plots=False, **kw)


# -- the oracles agree with wmrsim's models ---------------------------------------------------
@pytest.mark.parametrize("kind", ["diffdrive", "bicycle", "skid"])
def test_oracle_agrees_with_wmrsim_at_the_true_values(kind, tmp_path):
    """The oracle's noise-free channels against wmrsim's simulation of the same scenario at the
    true values (both integrate to 1e-11): equal to 1e-6 — so a fit that misses the truth is
    the estimator's doing, not a difference of equations."""
    from wmrsim import simulate
    from wmrsim.scenario.load import load_scenario

    make = {"diffdrive": orc.diffdrive_log, "bicycle": orc.bicycle_log,
            "skid": orc.skid_log}[kind]
    log = make(tmp_path)
    scn = load_scenario(log.with_start(log.truth, "truth"))
    tr = simulate(scn.model, {}, scn.inputs, (0.0, float(log.t[-1])), scn.params, ts=log.t,
                  rtol=1e-12, atol=1e-14)
    assert tr.status == "success", tr.message
    got = np.column_stack([tr[c] for c in log.channels])
    np.testing.assert_allclose(got, log.clean, rtol=0, atol=1e-6)


# -- global convergence -----------------------------------------------------------------------
def _valid(kind):
    return orc.skid_valid if kind == "skid" else None


GLOBAL = {
    "diffdrive": lambda d: orc.diffdrive_log(d, T=16.0, hz=10.0, seed=11, cmd_seed=3),
    "bicycle": lambda d: orc.bicycle_log(d, T=15.0, hz=10.0, seed=12, cmd_seed=4),
    "skid": lambda d: orc.skid_log(d, T=20.0, hz=20.0, seed=13, cmd_seed=5),
}


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(GLOBAL))
def test_twenty_rough_starts_reach_the_truths_cost(kind, tmp_path):
    """From 20 seeded starts within ±50 % of the truth (valid for the model), the fit ends
    ``converged`` at the cost of a fit started at the truth (to 1e-6 relative) in ≥ 19 of 20.
    The log, its manoeuvre and its noise are the oracle's (not tuned to the estimator); no
    segment count is given (the estimator must choose)."""
    log = GLOBAL[kind](tmp_path)
    ref = _fit(log.with_start(log.truth, "at_truth"))
    assert ref.status == "converged", ref.report["message"]
    best = ref.report["cost"]
    outcomes = []
    for i, start in enumerate(orc.random_starts(log.truth, 20, 0.5, seed=100,
                                                valid=_valid(kind))):
        r = _fit(log.with_start(start, f"start{i}"))
        ok = r.status == "converged" and r.report["cost"] <= best * (1 + 1e-6)
        outcomes.append((ok, r.status, r.report["cost"], start))
    good = sum(o[0] for o in outcomes)
    assert good >= 19, (f"{good}/20 reached the truth's cost {best:.6g}; failures: "
                        + "; ".join(f"{s} cost {c:.6g} from {st}" for ok, s, c, st in outcomes
                                    if not ok))


# -- verdicts for a wrong model structure -----------------------------------------------------
def _cli(scenario, out):
    code = main(["fit", str(scenario), "--out", str(out)])
    return code, json.loads((out / f"{scenario.stem}_fit" / "fit.json").read_text())


def _assert_misfit(code, rep, channels, must_name):
    assert code == 1, (code, rep["status"], rep["message"])
    assert rep["status"] == "misfit", rep["message"]
    gof = rep["goodness_of_fit"]
    failed = gof["failed_channels"]
    assert failed and set(failed) <= set(channels), failed
    assert must_name in failed, failed
    assert gof["advice"], gof
    for name, entry in rep["parameters"].items():    # no intervals for a fit that did not pass
        assert entry.get("ci95") is None and entry.get("se") is None, (name, entry)


@pytest.mark.slow
def test_coulomb_law_fitted_to_a_lugre_log_is_a_misfit(tmp_path):
    """A LuGre log (viscous σ2 = 20 N s/m per wheel dominates) fitted with the Coulomb-only
    law ``Fc tanh(v/v_eps)`` (no viscous term): the speeds cannot match, so the fit is a
    misfit, exit 1, naming vx; the same log fitted with the right law (LuGre) converges,
    exit 0 — the verdict separates the two."""
    ch = ("vx", "omega")
    wrong = orc.skid_log(tmp_path / "c", T=10.0, hz=20.0, seed=21, channels=ch,
                         free=["m", "I", "friction.Fc"], fit_law="coulomb", name="coulomb")
    code, rep = _cli(wrong.scenario, tmp_path / "out")
    _assert_misfit(code, rep, ch, "vx")
    right = orc.skid_log(tmp_path / "l", T=10.0, hz=20.0, seed=21, channels=ch,
                         free=["m", "I", "friction.Fc"], name="lugre")
    code, rep = _cli(right.scenario, tmp_path / "out")
    assert code == 0 and rep["status"] == "converged", rep["message"]
    assert rep["goodness_of_fit"]["passed"], rep["goodness_of_fit"]


def test_a_sensor_bias_the_model_lacks_is_a_misfit_naming_the_channel(tmp_path):
    """A constant offset of 0.3 rad/s (6 σ) on the bicycle's front wheel speed: no value of
    d, b, r produces it (φ̇_F = v/(r cos β) is proportional to v, which varies 0.6–1.6 m/s),
    so the fit is a misfit naming phi_dot_F, exit 1; the unbiased log converges, exit 0."""
    biased = orc.bicycle_log(tmp_path / "b", seed=22, bias={"phi_dot_F": 0.3}, name="biased")
    code, rep = _cli(biased.scenario, tmp_path / "out")
    _assert_misfit(code, rep, orc.BICYCLE_CHANNELS, "phi_dot_F")
    clean = orc.bicycle_log(tmp_path / "c", seed=22, name="unbiased")
    code, rep = _cli(clean.scenario, tmp_path / "out")
    assert code == 0 and rep["status"] == "converged", rep["message"]
    assert rep["goodness_of_fit"]["passed"], rep["goodness_of_fit"]


# -- combinations -----------------------------------------------------------------------------
def _combination(entry, values):
    return math.prod(values[k] ** e for k, e in entry["parameters"].items())


@pytest.mark.slow
def test_product_only_pair_is_held_and_its_ratio_reported_with_an_honest_se(tmp_path):
    """A differential drive (one radius r for both wheels, half track l) with only its
    heading logged: θ̇ = r (φ̇_R − φ̇_L)/(2 l) sees r/l alone. The fit holds one of r, l,
    reports the combination r/l (exponents ±1) with a standard error that matches the spread
    of the estimates over 40 noise seeds (ratio 0.75–1.3: the sample SD of 40 normal draws is
    within ±25 % with probability ≈ 99.8 %), the truth within 4 SE, and ``fitted.toml`` (run
    by wmrsim) reproduces the noise-free heading to a fraction of the noise. The start has the
    wrong ratio (r +20 %, l −10 %), so holding both at their starts would be 33 % off."""
    from wmrsim import simulate
    from wmrsim.scenario.load import load_scenario

    truth = {"r_R": 0.08, "r_L": 0.08, "l": 0.26}
    start = {"r[0,1]": 0.08 * 1.2, "l[0,1]": 0.26 * 0.9}
    kw = dict(truth=truth, start=start, product_only=True, channels=("theta",), T=16.0,
              hz=10.0, sigma={"theta": 0.005})
    log = orc.diffdrive_log(tmp_path / "s0", seed=0, **kw)
    res = wmrsim.fit(log.scenario, out=tmp_path / "out", plots=False)
    assert res.status == "converged", res.report["message"]
    combos = res.report["combinations"]
    assert len(combos) == 1, combos
    c = combos[0]
    assert c["held"] in ("r[0,1]", "l[0,1]") and c["held"] in res.report["identifiability"][
        "held"]
    assert sorted(abs(e) for e in c["parameters"].values()) == [1, 1], c
    want = _combination(c, {"r[0,1]": 0.08, "l[0,1]": 0.26})
    assert abs(c["value"] - want) < 4 * c["se"], (c, want)
    # the combination's SE against a Monte-Carlo spread
    vals, ses = [], []
    for s in range(1, 41):
        lg = orc.diffdrive_log(tmp_path / f"s{s}", seed=s, **kw)
        r = _fit(lg.scenario)
        assert r.status == "converged", r.report["message"]
        (cs,) = r.report["combinations"]
        vals.append(cs["value"])
        ses.append(cs["se"])
    ratio = np.std(vals, ddof=1) / np.mean(ses)
    assert 0.75 <= ratio <= 1.3, (ratio, np.std(vals, ddof=1), np.mean(ses))
    # fitted.toml reproduces the log
    scn = load_scenario(res.folder / "fitted.toml")
    tr = simulate(scn.model, {}, scn.inputs, (0.0, float(log.t[-1])), scn.params, ts=log.t,
                  rtol=1e-10, atol=1e-12)
    theta = np.asarray(tr["theta"]) - float(tr["theta"][0])
    err = theta - (log.clean[:, 0] - log.clean[0, 0])
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * log.sigma[0], np.abs(err).max()


# -- physical values only ---------------------------------------------------------------------
def _check_physical(res, model):
    if res.status == "failed":
        return
    model.validate_params(res.params)         # raises InputError for a refused value


@pytest.mark.parametrize("seed", range(6))
def test_no_fit_returns_a_value_the_bicycle_refuses(seed, tmp_path):
    """Random bicycle logs with a half track close to its bound (b = 0.005 m ≥ 0) seen
    through noisy wheel speeds (σ 0.3 rad/s): unbounded, b̂ would be negative in about half
    of them. From a random start within ±50 % every fit either fails or returns values the
    model accepts (``validate_params``)."""
    rng = np.random.default_rng(seed)
    truth = {"d": float(rng.uniform(0.8, 1.5)), "b": 0.005, "r": float(rng.uniform(0.1, 0.2))}
    log = orc.bicycle_log(tmp_path, truth=truth, seed=seed, cmd_seed=seed,
                          sigma={"phi_dot_L": 0.3, "phi_dot_R": 0.3, "phi_dot_F": 0.3},
                          start=orc.random_starts(truth, 1, 0.5, seed=seed)[0])
    res = _fit(log.scenario)
    _check_physical(res, res.scenario.model)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_no_fit_returns_a_value_the_skid_steer_refuses(seed, tmp_path):
    """Random skid-steer logs whose static level is barely above the Coulomb level (Fs = Fc
    (1 + U(0, 0.05)), Fc ∈ [0.05, 0.3] N) under large speed noise: unbounded, the fit would
    often return Fs < Fc or Fc < 0 (the issue's Fc = −13.5 N). Every fit fails or returns
    values the model accepts."""
    rng = np.random.default_rng(50 + seed)
    fc = float(rng.uniform(0.05, 0.3))
    truth = {"m": float(rng.uniform(30, 70)), "I": float(rng.uniform(1, 3)),
             "friction.sigma2": float(rng.uniform(5, 25)), "friction.Fc": fc,
             "friction.Fs": fc * (1 + float(rng.uniform(0, 0.05)))}
    ch = ("vx", "omega")
    start = orc.random_starts(truth, 1, 0.5, seed=seed, valid=orc.skid_valid)[0]
    log = orc.skid_log(tmp_path, truth=truth, start=start, T=10.0, hz=20.0, seed=seed,
                       channels=ch, cmd_seed=seed, sigma={"vx": 0.1, "omega": 0.1})
    res = _fit(log.scenario)
    _check_physical(res, res.scenario.model)
