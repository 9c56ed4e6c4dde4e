"""Multiple shooting against single shooting, and ``wmrsim fit`` end to end on a bundled
example (both compile whole fits: marked slow)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

FIT = Path(__file__).resolve().parents[2] / "scenarios" / "fit"
TRUE = {"m": 50.0, "I": 2.0, "friction.sigma2": 20.0, "friction.Fc": 5.0, "x_icr": 0.05}


def _skid_log(T=10.0, hz=50):
    import equinox as eqx

    from wmrsim import simulate
    from wmrsim.inputs.signals import Table
    from wmrsim.models.skid_steer import SkidSteer

    m = SkidSteer()
    p = eqx.tree_at(lambda q: (q.m, q.I, q.friction.sigma2, q.friction.Fc, q.x_icr,
                               q.friction.Fs, q.friction.vs),
                    m.default_params(), (50.0, 2.0, 20.0, 5.0, 0.05, 7.0, 0.2))
    t = np.round(np.arange(0, T + 1e-9, 1 / hz), 6)
    tl = 8 + 4 * np.sin(2 * np.pi * 0.13 * t) + 3 * np.sin(2 * np.pi * 0.41 * t + 1)
    tr = 8 + 4 * np.sin(2 * np.pi * 0.17 * t + 2) + 3 * np.sin(2 * np.pi * 0.37 * t)
    u = (Table(t, tl, "previous"), Table(t, tr, "previous"))
    traj = simulate(m, {}, {"tau_left": u[0], "tau_right": u[1]}, (0.0, T), p, ts=t,
                    rtol=1e-12, atol=1e-14)
    assert traj.status == "success"
    return m, p, t, u, traj


@pytest.mark.slow
def test_multiple_shooting_fits_a_pose_log_where_single_shooting_does_not():
    """A skid-steer's pose integrates the heading error of wrong parameters into position
    errors of metres: single shooting from 30 % off ends far from the truth (a wrong local
    minimum, or no convergence), 5 shooting segments recover it to 1e-6 (noise-free log)."""
    import equinox as eqx

    from wmrsim.fit.estimator import Experiment, estimate
    from wmrsim.scenario.fit_params import FreeParam

    m, p, t, u, traj = _skid_log()
    ch = ("x", "y", "theta", "vx", "omega")
    y = np.column_stack([traj[c] for c in ch])
    sig = np.full(5, 0.01)
    free = [FreeParam(k, tuple(k.split(".")), None, v * 1.3) for k, v in TRUE.items()]
    base = eqx.tree_at(lambda q: (q.m, q.I, q.friction.sigma2, q.friction.Fc, q.x_icr), p,
                       tuple(v * 1.3 for v in TRUE.values()))
    true = np.array(list(TRUE.values()))
    x0 = np.zeros(len(m.state_names))
    single = estimate(m, base, free, [Experiment(x0, u, t, ch, y, sig, 1, "single")])
    multi = estimate(m, base, free, [Experiment(x0, u, t, ch, y, sig, 5, "multi")])
    assert multi.status == "converged", multi.message
    np.testing.assert_allclose(multi.theta, true, rtol=1e-6)
    err_single = np.max(np.abs(single.theta - true) / true)
    assert single.status != "converged" or err_single > 1e-2 or single.cost > 1e3, (
        single.theta, single.cost)


@pytest.mark.slow
def test_wmrsim_fit_writes_estimates_intervals_and_a_runnable_scenario(tmp_path, capsys):
    from wmrsim.cli import main
    from wmrsim.scenario.load import load_scenario

    for f in ("odometry.toml", "odometry_cw.csv", "odometry_ccw.csv"):
        shutil.copy(FIT / f, tmp_path / f)
    code = main(["fit", str(tmp_path / "odometry.toml"), "--out", str(tmp_path / "out")])
    out = capsys.readouterr()
    assert code == 0, out.err
    folder = tmp_path / "out" / "odometry_fit"
    rep = json.loads((folder / "fit.json").read_text())
    true = {"r[0]": 0.0805, "r[1]": 0.0795, "l[0,1]": 0.262}   # the logs' headers
    for k, v in true.items():
        lo, hi = rep["parameters"][k]["ci95"]
        assert lo < v < hi, (k, lo, hi)
    assert rep["status"] == "converged" and rep["identifiability"]["undetermined"] == []
    assert 0.5 < rep["residual_variance"] < 2.0
    for f in rep["files"]:
        assert (folder / f).is_file(), f
    scn = load_scenario(folder / "fitted.toml")
    np.testing.assert_allclose(np.asarray(scn.params.r), [rep["values"]["r[0]"],
                                                          rep["values"]["r[1]"]], rtol=1e-12)
    assert scn.simulate().status == "success"


@pytest.mark.slow
def test_undetermined_parameters_are_held_and_reported_without_an_estimate(tmp_path):
    """Bicycle, pose-only log: b and r enter only the wheel speeds. ``fit`` names them, gives
    them no estimate, holds them at their start values in fitted.toml, and fits d alone."""
    from _bicycle import clean_log

    import wmrsim

    t, sig, y = clean_log()
    v, beta = np.asarray(sig[0].values), np.asarray(sig[1].values)
    rows = "\n".join(", ".join(repr(float(x)) for x in row)
                     for row in zip(t, v, beta, y[:, 0], y[:, 1], y[:, 2]))
    (tmp_path / "bike.csv").write_text("t [s], v [m/s], beta_s [rad], x [m], y [m], "
                                       f"theta [rad]\n{rows}\n")
    (tmp_path / "bike.toml").write_text('''
name = "bike"
model = "bicycle"
[params]
d = 1.5
b = 0.4
r = 0.2
[inputs]
v = { log = "bike.csv" }
beta_s = { log = "bike.csv" }
[simulation]
t_end = 12
[fit]
data = ["bike.csv"]
params = ["d", "b", "r"]
[fit.sigma]
x = 0.01
y = 0.01
theta = 0.005
''')
    res = wmrsim.fit(tmp_path / "bike.toml", out=tmp_path / "out")
    rep = res.report
    assert res.status == "converged", rep["message"]
    assert sorted(rep["identifiability"]["undetermined"]) == ["b", "r"]
    for k in ("b", "r"):
        assert rep["parameters"][k]["estimate"] is None
        assert rep["parameters"][k]["determined"] is False
    assert rep["parameters"]["d"]["estimate"] == pytest.approx(1.2, rel=1e-6)
    assert "held at their start values" in rep["message"]
    from wmrsim.scenario.load import load_scenario

    scn = load_scenario(tmp_path / "out" / "bike_fit" / "fitted.toml")
    assert (scn.params.b, scn.params.r) == (0.4, 0.2)
    assert scn.params.d == pytest.approx(1.2, rel=1e-6)
    # nothing determined at all: every value stays the start value
    none = wmrsim.fit(tmp_path / "bike.toml", params="b,r")
    assert sorted(none.undetermined) == ["b", "r"]
    assert none.values == {"b": 0.4, "r": 0.2}
    assert all(p["estimate"] is None for p in none.report["parameters"].values())
