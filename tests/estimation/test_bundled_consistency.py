"""Consistency of the bundled estimation scenarios (scenarios/estimation/*.toml) over 100
Monte-Carlo runs each, through ``wmrsim.scenario.estimate.estimate`` (the issue's oracle).

The runs of one scenario differ only in their seeds: every sensor's ``seed`` and the
estimator's ``seed`` (its initial draw of 𝒩(0, P0) and the simulated input noise) are offset
by the run index r = 0 … 99 in the scenario's dict. Each run simulates the robot and its
sensors, filters the streams and knows the truth. Over the R = 100 independent runs, for a
consistent filter:

* **NEES** — at each epoch the filter's ``e_kᵀ P_k⁻¹ e_k`` (e = x − x̂, angles wrapped) is
  χ²_n, independent between runs, so its run average at epoch k lies in
  ``[χ²_{nR}⁻¹(α'/2), χ²_{nR}⁻¹(1 − α'/2)] / R`` with probability 1 − α'. It is checked at
  ``EPOCHS`` = 10 instants ``t_0 + j (t_1 − t_0) / 10``, j = 1 … 10 (the epoch nearest each):
  every tenth of the run, from the first second's transient to the end, and far enough apart
  (1.2 s to 2.5 s, 60 to 125 filter steps) that they sample different stretches of the run.
  (The filter's NEES, not the RTS pass's: the NIS is the filter's, and both test one
  filter.) Where a scenario's states include some whose errors are not random
  (:data:`NEES_STATES`), the NEES is that of the others' marginal, ``e_sᵀ P_ss⁻¹ e_s`` with
  ``P_ss`` their block of P (``Estimate.nees`` of the leading states): χ²_{n_s} for a
  consistent filter.
* **NIS** — each sensor's ``νᵀ S⁻¹ ν`` of a consistent filter is χ²_d and white in time, so
  the mean of all its N innovations over all runs lies in ``[χ²_{Nd}⁻¹(α'/2),
  χ²_{Nd}⁻¹(1 − α'/2)] / N``. The mean is over every innovation the filter evaluated, those
  its χ² gate (0.999) rejected included: the gate truncates the distribution, and at this
  precision the truncated mean is biased (for a χ²_1 gyro, E[χ² | χ² ≤ χ²_1⁻¹(0.999)] =
  0.988, 1.2 % low, against a band of ±1.1 % over 60 000 updates); before the gate decides,
  each innovation is 𝒩(0, S).

The family-wise level is the verdict's (:func:`wmrsim.estimation.run.check_level`): 95 % for
the ``m = EPOCHS + sensors`` checks of one scenario together, each at ``1 − 0.05 / m`` (the
union bound), so a consistent filter fails a scenario with probability at most 5 % (at 95 %
each, twelve checks would fail one up to 46 % of the time). The plain 95 % band of each check
is reported beside it.

Cost: each run compiles its filter anew (``gaussian.ekf``/``ukf`` jit a fresh closure whose
constants are the run's inputs: ~6 of a warm run's 5.5–7 s of CPU), so the three scenarios
take ~33 min of CPU (``make test-all``; 24 min wall for the trailer chain's 100 runs on the
shared 2-core machine).
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wmrsim.estimation.consistency import chi2_band

ROOT = Path(__file__).resolve().parents[2]
FOLDER = ROOT / "scenarios" / "estimation"
SCENARIOS = ("diffdrive_encoders_gnss", "skid_steer_gyro_gnss", "trailers_gnss_gyro")
#: The states whose NEES is checked, where not all of them (module docstring): the
#: skid-steer's bristle deflections z_1 … z_4 are saturated in full sliding (z = F_s/σ0 =
#: 0.017 all run long), so their errors are the integrators' (~1e-8), not random, and their
#: variance is the floor state_density sets (σ ≈ 2e-5): e²/P ≈ 0.03 each (also with a
#: state_density 10⁴ times smaller). The test still fails them if e²/P exceeds 1.
NEES_STATES = {"skid_steer_gyro_gnss": ("x", "y", "theta", "vx", "omega")}
RUNS = 100
EPOCHS = 10
LEVEL = 0.95


def mc_checks(t, nees, nis: dict, dof: dict, n: int, level: float = LEVEL,
              epochs: int = EPOCHS) -> dict:
    """The Monte-Carlo checks (module docstring) of R runs: ``t`` (R, K) the epochs [s] and
    ``nees`` (R, K) the filter's NEES of n states, each run its own row; ``nis`` sensor →
    a 1-D array of every NIS of that sensor over all runs, ``dof`` sensor → d. Returns
    ``level``, ``each`` (one check's level), ``nees``: a list of {``t``, ``mean``, ``band``,
    ``band95``, ``inside``} at the ``epochs`` instants, ``nis``: sensor → {``N``, ``mean``,
    ``band``, ``band95``, ``inside``}, ``ok``: every check inside."""
    t, nees = np.asarray(t, float), np.asarray(nees, float)
    R = nees.shape[0]
    each = 1.0 - (1.0 - level) / (epochs + len(nis))
    t0, t1 = float(t[0, 0]), float(t[0, -1])
    rows = []
    lo, hi = chi2_band(R, n, each)
    band95 = list(chi2_band(R, n, 0.95))
    for j in range(1, epochs + 1):
        tj = t0 + (t1 - t0) * j / epochs
        k = np.argmin(np.abs(t - tj), axis=1)                 # each run's nearest epoch
        mean = float(np.mean(nees[np.arange(R), k]))
        rows.append({"t": tj, "mean": mean, "band": [lo, hi], "band95": band95,
                     "inside": bool(lo <= mean <= hi)})
    sens = {}
    for name, v in nis.items():
        v = np.asarray(v, float)
        N, d = int(v.size), int(dof[name])
        slo, shi = chi2_band(N, d, each)
        mean = float(np.mean(v))
        sens[name] = {"N": N, "dof": d, "mean": mean, "band": [slo, shi],
                      "band95": list(chi2_band(N, d, 0.95)), "inside": bool(slo <= mean <= shi)}
    ok = all(r["inside"] for r in rows) and all(s["inside"] for s in sens.values())
    return {"level": level, "each": each, "n": n, "nees": rows, "nis": sens, "ok": ok}


def test_the_monte_carlo_checks_hold_their_level_and_fail_inflated_or_deflated_draws():
    """The checks on draws of the law they test: over 200 families of χ² NEES and NIS the
    checks fail at most at their family rate (5 %, with 3 binomial σ = 4.6 % of slack); the
    NEES scaled by 1.3 (a filter 30 % overconfident) or 0.7 (cautious), or one sensor's NIS by
    1.05 or 0.95, fail (100 runs resolve the NEES of n = 5 to ±19 %, 60 000 χ²_1 NIS to
    ±1.6 %)."""
    rng = np.random.default_rng(11)
    R, K, n = RUNS, 101, 5
    t = np.broadcast_to(np.linspace(0.0, 20.0, K), (R, K))
    dof = {"gnss": 2, "gyro": 1}

    def draw():
        return rng.chisquare(n, (R, K)), {"gnss": rng.chisquare(2, 9000),
                                          "gyro": rng.chisquare(1, 60000)}

    fails = sum(not mc_checks(t, *draw(), dof, n)["ok"] for _ in range(200))
    assert fails <= 0.05 * 200 + 3 * np.sqrt(0.05 * 0.95 * 200)
    nees, nis = draw()
    c = mc_checks(t, nees, nis, dof, n)
    assert c["each"] == pytest.approx(1 - 0.05 / 12)
    assert [r["t"] for r in c["nees"]] == pytest.approx(np.arange(1, 11) * 2.0)
    for s in (1.3, 0.7):
        assert not mc_checks(t, s * nees, nis, dof, n)["ok"]
    for s in (1.05, 0.95):
        bad = mc_checks(t, nees, {**nis, "gyro": s * nis["gyro"]}, dof, n)
        assert not bad["ok"] and not bad["nis"]["gyro"]["inside"]


def _runs(name: str, runs: int = RUNS) -> dict:
    """``runs`` simulated estimation runs of the bundled scenario ``name``, the r-th with
    every sensor's and the estimator's seed offset by r: the filter's epochs ``t`` (R, K),
    its NEES ``nees`` (R, K) (of the :data:`NEES_STATES`, the leading ones), and for each
    sensor every NIS it evaluated (used or gated) ``nis`` and its ``dof``; ``n`` the states
    checked (:data:`NEES_STATES`), ``rest`` each other state's mean ``e_i² / P_ii`` over all
    epochs and runs."""
    from wmrsim.scenario.estimate import estimate
    from wmrsim.scenario.load import scenario_from_dict

    path = FOLDER / f"{name}.toml"
    raw = tomllib.loads(path.read_text())
    t, nees, rest, nis, dof, m = [], [], [], {}, {}, None
    for r in range(runs):
        d = copy.deepcopy(raw)
        for s in d["sensors"].values():
            s["seed"] = int(s["seed"]) + r
        d["estimator"]["seed"] = int(d["estimator"]["seed"]) + r
        scn = scenario_from_dict(d, path.parent, default_name=path.stem, source=str(path))
        run = estimate(scn, plots=False).run
        if m is None:
            keep = NEES_STATES.get(name, run.names)
            m = len(keep)
            assert tuple(run.names[:m]) == tuple(keep), (run.names, keep)
        t.append(np.asarray(run.filtered.t, float))
        nees.append(run.filtered.nees(run.truth[:, :m]))     # the first m states' block
        e = run.truth[:, m:] - run.filtered.mean[:, m:]      # the others: no angles
        rest.append(e**2 / np.diagonal(run.filtered.cov, axis1=1, axis2=2)[:, m:])
        for k, inn in run.filtered.innovations.items():
            seen = np.asarray(inn.used, bool) | np.asarray(inn.gated, bool)
            nis.setdefault(k, []).append(np.asarray(inn.nis, float)[seen])
            dof[k] = inn.dof
    return {"t": np.array(t), "nees": np.array(nees),
            "nis": {k: np.concatenate(v) for k, v in nis.items()}, "dof": dof,
            "n": m, "rest": dict(zip(run.names[m:], np.mean(rest, axis=(0, 1))))}


def _report(c: dict) -> str:
    lines = [f"each check at {100 * c['each']:.4g} % (family {100 * c['level']:.3g} %), "
             f"n = {c['n']}"]
    for r in c["nees"]:
        lines.append(f"  NEES t = {r['t']:.3g} s: {r['mean']:.4g} in [{r['band'][0]:.4g}, "
                     f"{r['band'][1]:.4g}] {'ok' if r['inside'] else 'OUTSIDE'}")
    for k, s in c["nis"].items():
        lines.append(f"  NIS {k} (N = {s['N']}, d = {s['dof']}): {s['mean']:.4g} in "
                     f"[{s['band'][0]:.4g}, {s['band'][1]:.4g}] "
                     f"{'ok' if s['inside'] else 'OUTSIDE'}")
    return "\n".join(lines)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_bundled_scenario_is_consistent_over_100_runs(name):
    mc = _runs(name)
    c = mc_checks(mc["t"], mc["nees"], mc["nis"], mc["dof"], mc["n"])
    assert mc["nees"].shape[0] == RUNS and np.all(np.isfinite(mc["nees"]))
    assert c["ok"], f"{name} is not consistent over {RUNS} runs:\n{_report(c)}"
    # the states left out of the NEES: cautious (their variance a floor), never overconfident
    assert all(v <= 1.0 for v in mc["rest"].values()), mc["rest"]
