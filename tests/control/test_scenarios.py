"""The [controller] table: strict reading, and the bundled closed-loop scenarios' figures."""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.load import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
CONTROL = ROOT / "scenarios" / "control"


def base(**controller):
    return {"model": "unicycle", "simulation": {"t_end": 2},
            "controller": {"type": "kanayama", **controller}}


@pytest.mark.parametrize("ctl, match", [
    ({"type": "kanayma"}, "did you mean 'kanayama'"),
    ({"gains": {"kk": 1}}, r"controller\.gains\.kk.*unknown gain"),
    ({"rate_limits": {"omega": 1}}, "give rate"),
    ({"limits": {"omgea": 1}}, "did you mean 'omega'"),
    ({"noise": {"theta": 0.01}}, "noise_dt"),
    ({"reference": {"type": "circle"}}, "radius"),
    ({"reference": {"type": "line", "speed": 1, "profile": {"v": 1, "a": 1, "length": 1}}},
     "not both"),
    ({"rate": 10, "refrence": {}}, "did you mean 'reference'"),
])
def test_controller_table_errors_name_the_key(ctl, match):
    d = base()
    d["controller"].update(ctl)
    with pytest.raises(InputError, match=match):
        scenario_from_dict(d)


def test_controller_on_the_wrong_model_is_refused():
    d = base()
    d["model"] = "bicycle"
    with pytest.raises(InputError, match="drives the unicycle"):
        scenario_from_dict(d)


def test_noise_inputs_are_seeded_draws_held_per_sample():
    d = base(rate=10, noise={"theta": 0.1}, seed=5)
    a, b = scenario_from_dict(d), scenario_from_dict(d)
    sa = a.inputs["noise_theta"]
    assert sa.ts.shape == (21,) and np.array_equal(sa.values, b.inputs["noise_theta"].values)
    assert 0.03 < np.std(np.asarray(sa.values)) < 0.3
    d["controller"]["seed"] = 6
    assert not np.array_equal(scenario_from_dict(d).inputs["noise_theta"].values, sa.values)


@pytest.mark.slow
def test_skid_steer_circle_final_cross_track_below_a_centimetre():
    scn = load_scenario(CONTROL / "skid_steer_circle_lugre.toml")
    tr = scn.simulate()
    assert tr.ok
    assert abs(tr["e_cross"][-1]) < 0.01
    for side in ("tau_left", "tau_right"):
        assert np.abs(tr[f"{side}_applied"]).max() <= 20.0 + 1e-12
    # the plant's radius: the robot is on the circle R = 2 m at the end
    assert abs(np.hypot(tr["x"][-1], tr["y"][-1]) - 2.0) < 0.01


@pytest.mark.slow
def test_reversing_chain_jackknifes_open_loop_not_stabilised():
    """The noisy-steering sweep (σ = 0.05 rad/s per 0.5 s, 1000 robots): open loop a large
    share jackknifes (398), under the LQR stabiliser none."""
    from wmrsim.scenario.sweep import load_sweep
    from wmrsim.scenario.sweep_run import run_sweep

    counts = {}
    for f in (ROOT / "scenarios" / "sweeps" / "p3_reverse_noisy_steering.toml",
              CONTROL / "p3_reverse_stabilised.toml"):
        scn, spec = load_sweep(f)
        res = run_sweep(scn, spec, out=None)
        counts[f.stem] = res.summary["counts"]
    assert counts["p3_reverse_noisy_steering"]["event"] == 398
    assert counts["p3_reverse_stabilised"]["event"] == 0
    assert counts["p3_reverse_stabilised"]["success"] == 1000


def test_csv_reference_passes_through_the_logged_points(tmp_path):
    import jax

    t = np.arange(0.0, 4.01, 0.25)
    x, y = 0.5 * t, 0.3 * np.sin(t)
    f = tmp_path / "log.csv"
    f.write_text("t [s],x [cm],y [m]\n" + "".join(
        f"{a},{100 * b},{c}\n" for a, b, c in zip(t, x, y)))
    d = base(reference={"type": "csv", "file": str(f)})
    scn = scenario_from_dict(d)
    ref = scn.params.reference
    with jax.enable_x64(True):
        got = np.array([[float(v) for v in ref(tk)[:2]] for tk in t])
    np.testing.assert_allclose(got, np.column_stack([x, y]), atol=1e-12)
    d["controller"]["reference"]["x"] = "X"
    with pytest.raises(InputError, match="X"):
        scenario_from_dict(d)


@pytest.mark.slow
def test_trailers_follow_a_tracked_tractor_onto_their_steady_turn_radii():
    from wmrsim.models.trailer_turns import steady_turn

    tr = load_scenario(CONTROL / "p3_circle_closed_loop.toml").simulate()
    assert tr.ok and abs(tr["e_cross"][-1]) < 1e-5
    st = steady_turn([0.66, 0.66], [0.2, 0.2], omega0=0.25, v0=0.5)
    got = [np.hypot(tr[f"x_{i}"][-1], tr[f"y_{i}"][-1]) for i in (0, 1, 2)]
    np.testing.assert_allclose(got, st.R, atol=1e-4)


@pytest.mark.slow
def test_a_sweep_over_a_gain_runs_as_any_parameter_sweep(tmp_path):
    from wmrsim.scenario.sweep import load_sweep
    from wmrsim.scenario.sweep_run import run_sweep

    f = tmp_path / "gains.toml"
    f.write_text('''
model = "unicycle"
[initial]
x = 0.3
y = -2.3
[controller]
type = "kanayama"
[controller.reference]
type = "circle"
radius = 2
speed = 0.5
[simulation]
t_end = 10
rtol = 1e-10
atol = 1e-12
[sweep]
samples = 8
seed = 1
quantities = ["e_cross"]
[sweep.params]
controller.kx = { dist = "uniform", low = 0.5, high = 2.0 }
''')
    scn, spec = load_sweep(f)
    res = run_sweep(scn, spec, out=None)
    assert res.summary["counts"]["success"] == 8
    i = res.sample_names.index("params.controller.kx")
    kx = res.samples[:, i]
    assert 0.5 <= kx.min() < kx.max() <= 2.0
    # each robot's final error is that of a single simulation with its own gain
    from wmrsim.control.controllers.kanayama import KanayamaGains

    j = res.columns.index("e_cross")
    for r in (0, 5):
        p = eqx.tree_at(lambda q: q.controller, scn.params,
                        KanayamaGains(float(kx[r]), 4.0, 3.0))
        tr = scn.simulate(params=p)
        assert tr["e_cross"][-1] == pytest.approx(res.finals[r, j], abs=1e-7)


@pytest.mark.parametrize("ctl, match", [
    ({"type": "off_axle", "gains": {"b": 0}}, r"controller\.gains\.b"),
    ({"type": "kanayama", "gains": {"ky": -1}}, r"controller\.gains\.ky"),
])
def test_gains_that_would_divide_by_zero_are_refused_before_running(ctl, match):
    from wmrsim import simulate

    d = base()
    d["controller"] = ctl
    with pytest.raises(InputError, match=match):
        scenario_from_dict(d)
    d["controller"] = {"type": ctl["type"]}
    scn = scenario_from_dict(d)                    # and from Python, by simulate
    bad = eqx.tree_at(lambda q: getattr(q.controller, next(iter(ctl["gains"]))), scn.params,
                      float(next(iter(ctl["gains"].values()))))
    with pytest.raises(InputError, match=match):
        simulate(scn.model, scn.x0, scn.inputs, scn.t_span, bad)
