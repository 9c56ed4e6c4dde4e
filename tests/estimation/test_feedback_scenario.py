"""``[estimator] feedback = true``: a scenario's sampled loop on an EKF's estimate, as
``wmrsim run`` runs it (wmrsim.scenario.estimator_table.feedback_loop)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.estimation.feedback import EstimatedLoop
from wmrsim.scenario.load import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCN = ROOT / "scenarios" / "control" / "unicycle_circle_estimated.toml"

pytest.importorskip("cuthbertlib")


def _base():
    import tomllib

    return tomllib.loads(SCN.read_text())


def test_the_scenario_loads_the_loop_with_its_full_initial_state():
    scn = load_scenario(SCN)
    assert isinstance(scn.model, EstimatedLoop)
    assert [s.name for s in scn.model.sensors] == ["gnss", "gyro"]
    x0 = scn.x0
    assert (x0["x"], x0["est_x"], x0["est_theta"]) == (0.3, 0.4, 0.35)
    assert x0["chol_0_0"] == pytest.approx(0.1) and x0["chol_2_2"] == pytest.approx(0.05)
    assert x0["chol_0_1"] == 0.0 and x0["noise_seed"] == 1.0
    assert set(x0) == set(scn.model.state_names)


@pytest.mark.parametrize("change, key, match", [
    (lambda d: d["controller"].pop("rate"), "estimator.feedback", "rate"),
    (lambda d: d["estimator"].update(smoother="rts"), "estimator.smoother", "in the loop"),
    (lambda d: d["estimator"].update(method="ukf"), "estimator.method", "EKF"),
    (lambda d: d["estimator"].update(feedback="yes"), "estimator.feedback", "true"),
    (lambda d: d["sensors"]["gnss"].update(rate_hz=3), "sensors.gnss.rate_hz", "whole number"),
    (lambda d: d["estimator"]["P0"].pop("theta"), "estimator.P0", "theta"),
])
def test_what_the_loop_cannot_run_is_refused_by_key(change, key, match):
    d = _base()
    change(d)
    with pytest.raises(InputError, match=match) as e:
        scenario_from_dict(d, SCN.parent)
    assert e.value.where.endswith(key), e.value.where


def test_wmrsim_run_reports_the_estimate(tmp_path):
    from wmrsim.scenario.run import run_scenario

    d = _base()
    d["simulation"]["t_end"] = 6
    d["output"] = {"animation": False, "plots": []}
    scn = scenario_from_dict(d, SCN.parent)
    run_scenario(scn, tmp_path)
    meta = json.loads((tmp_path / scn.name / "meta.json").read_text())
    assert meta["status"] == "success"
    assert meta["sensors"]["in_loop"] == ["gnss", "gyro"]
    est = meta["report"]["estimator"]
    assert est["instants"] == 6 * 20 and est["dof"] == 3
    # a consistent filter: the errors are of the size it reports
    for s in ("x", "y"):
        assert 0.3 < est["rms_error"][s] / est["mean_std"][s] < 2.0
    assert not (tmp_path / scn.name / "sensors").exists()
    import csv

    with open(tmp_path / scn.name / "trajectory.csv") as f:
        head = next(csv.reader(f))
    assert {"est_x", "std_x", "chol_0_0"} <= set(head)
    assert np.isfinite(est["mean_nees"])


def test_a_sweep_says_it_does_not_simulate_the_sensors():
    """A sweep of a scenario with [sensors] but no estimator in the loop warns (never a
    silently ignored table)."""
    from wmrsim.scenario.sweep import parse_sweep
    from wmrsim.scenario.sweep_run import run_sweep

    d = _base()
    d.pop("estimator")
    d["controller"].pop("rate")
    d["simulation"]["t_end"] = 1
    scn = scenario_from_dict(d, SCN.parent)
    spec = parse_sweep({"samples": 2, "initial": {"x": {"dist": "normal", "mean": 0.3,
                                                       "std": 0.01}}}, scn)
    res = run_sweep(scn, spec, None, warn=False)
    kinds = [w["kind"] for w in res.summary["warnings"]]
    assert "SensorsNotSimulated" in kinds
