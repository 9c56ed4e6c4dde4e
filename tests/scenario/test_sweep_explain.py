"""Sweeps that explain themselves: the sampled values saved for every robot (and re-simulated
alone), array parameters, event-time statistics, warnings counted per kind, honest fan
charts, readable x–y panels, titled and labelled figures."""

from __future__ import annotations

import importlib.util
import json
import warnings

import equinox as eqx
import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.sweep import load_sweep, sample_batch, sample_names
from wmrsim.scenario.sweep_run import kept_dataset, run_sweep, sweep_figures

TRAILERS = """
name = "chain"
model = "trailers"
[params]
L = [0.66, 0.66]
Lh = [0.2, 0.2]
[options]
jackknife_limit = "pi/2"
[inputs]
omega_0 = 0.2
v_0 = 0.4
[simulation]
t_end = 3
dt_out = 0.25
rtol = 1e-9
atol = 1e-11
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _params_with(scn, row: dict):
    """The scenario's parameters with robot values ``row`` ({"params.L[1]": v, ...})."""
    L = np.array(scn.params.L, float)
    Lh = np.array(scn.params.Lh, float)
    for k, v in row.items():
        if k.startswith("params.L["):
            L[int(k[9])] = v
        elif k.startswith("params.Lh["):
            Lh[int(k[10])] = v
    p = eqx.tree_at(lambda q: q.L, scn.params, L)
    return eqx.tree_at(lambda q: q.Lh, p, Lh)


def test_saved_samples_re_simulate_each_robot_alone(tmp_path):
    """Every robot's drawn values are in trajectories.npz (all n, not only the kept ones);
    robots re-simulated alone with ``Scenario.simulate`` and those values end where the sweep
    said — and a robot given another robot's values does not."""
    n = 12
    p = _write(tmp_path, TRAILERS + f"""
[sweep]
samples = {n}
seed = 11
block = 4
sort_blocks = 1
keep = 2
[sweep.params]
L = {{ dist = "uniform", low = 0.5, high = 0.8 }}
"Lh[1]" = {{ dist = "normal", std = 0.03 }}
[sweep.initial]
theta_0 = {{ dist = "normal", mean = 0, std = 0.2 }}
[sweep.inputs]
omega_0 = {{ dist = "uniform", low = -0.3, high = 0.3, noise = {{ std = 0.05 }} }}
""")
    scn, spec = load_sweep(p)
    res = run_sweep(scn, spec, tmp_path / "o", plots=False)
    with np.load(tmp_path / "o" / "chain_sweep" / "trajectories.npz") as z:
        names = [str(v) for v in z["sample_names"]]
        samples, finals, cols = z["samples"], z["finals"], [str(c) for c in z["final_columns"]]
        assert z["x"].shape[0] == 2
        if importlib.util.find_spec("xarray") is not None:
            ds = kept_dataset(z)                  # the kept robots, samples as coordinates
            assert ds["x_2"].shape == (2, z["t"].size)
            np.testing.assert_array_equal(ds["params.L[1]"].values, z["samples"][:2, 1])
            np.testing.assert_array_equal(ds["x_2"].values, z["x"][:, :, list(
                z["state_names"]).index("x_2")])
    assert names == ["params.L[0]", "params.L[1]", "params.Lh[1]", "initial.theta_0",
                     "inputs.omega_0", "inputs.omega_0.noise"]
    assert samples.shape == (n, 6) and finals.shape[0] == n
    np.testing.assert_array_equal(samples, res.samples)
    assert np.all((samples[:, :2] >= 0.5) & (samples[:, :2] <= 0.8))
    assert not np.array_equal(samples[:, 0], samples[:, 1])     # elements drawn independently
    summ = json.loads((tmp_path / "o" / "chain_sweep" / "summary.json").read_text())
    for j, nm in enumerate(names):
        s = summ["sampled"][nm]
        assert s["n"] == n and s["min"] == samples[:, j].min() and s["max"] == samples[:, j].max()
        assert s["mean"] == pytest.approx(samples[:, j].mean(), rel=1e-12)
    assert summ["sampled"]["initial.theta_0"]["unit"] == "rad"

    def alone(row):
        tr = scn.simulate(params=_params_with(scn, row),
                          x0={"theta_0": row["initial.theta_0"]},
                          inputs={"omega_0": row["inputs.omega_0"] + row["inputs.omega_0.noise"]})
        assert tr.status == "success"
        return np.array([tr[c][-1] for c in cols])

    # the stacked engine holds each robot to rtol/atol in its own norm, as a lone solve is: the
    # two global errors are each a small multiple of rtol |x| (measured: 7e-11 m, rtol 1e-9,
    # |x| ≤ 1.2 m), far below 100 rtol (1 + |x|); another robot's values move it by ≥ 4 cm
    tol = 100 * scn.rtol * (1 + np.max(np.abs(finals)))
    rows = [dict(zip(names, samples[i])) for i in range(n)]
    for i in (0, 5, 11):
        np.testing.assert_allclose(alone(rows[i]), finals[i], rtol=0, atol=tol)
    # a saved value put on the wrong robot would be caught: robot 5 with robot 6's values
    assert np.max(np.abs(alone(rows[6]) - finals[5])) > 100 * tol


def test_array_parameter_syntax_and_bad_specs(tmp_path):
    head = TRAILERS + "[sweep]\nsamples = 4\n[sweep.params]\n"
    scn, spec = load_sweep(_write(tmp_path, head + 'L = [{}, { dist = "grid", values = [1, 2] }]'
                                  '\n"Lh[0]" = { dist = "uniform", low = 0.1, high = 0.3 }\n'))
    assert [".".join(p) for p, _ in spec.params] == ["L[1]", "Lh[0]"]
    assert sample_names(spec) == ("params.L[1]", "params.Lh[0]")
    x0, u, p = sample_batch(scn, spec, 0, 4)
    L = np.asarray(p.L)
    assert L.shape == (4, 2)
    np.testing.assert_array_equal(L[:, 0], 0.66)                 # {} keeps the element
    np.testing.assert_array_equal(L[:, 1], [1, 2, 1, 2])
    assert np.all((np.asarray(p.Lh)[:, 0] >= 0.1) & (np.asarray(p.Lh)[:, 1] == 0.2))
    # the same element's numbers whatever else is swept (keys from the element's name)
    _, spec2 = load_sweep(_write(tmp_path, head + '"Lh[0]" = { dist = "uniform", low = 0.1, '
                                 'high = 0.3 }\n', "b.toml"))
    np.testing.assert_array_equal(np.asarray(sample_batch(scn, spec2, 0, 4)[2].Lh)[:, 0],
                                  np.asarray(p.Lh)[:, 0])
    bad = [('"L[2]" = { dist = "normal", std = 0.1 }', "sweep.params.L[2]", "2 elements"),
           ('L = [{ dist = "normal", std = 0.1 }, {}, {}]', "sweep.params.L[2]", "2 elements"),
           ('L = [{ dist = "normal", std = 0.1 }]', "sweep.params.L", "2 elements"),
           ('"x_icr[0]" = { dist = "normal", std = 0.1 }', "sweep.params.x_icr", "scalar"),
           ('L = { dist = "normal", std = 0.1 }\n"L[0]" = { dist = "normal", std = 0.1 }',
            "sweep.params.L[0]", "twice"),
           ('L = [{ dist = "normal", std = -1 }, {}]', "sweep.params.L[0].std", "≥ 0")]
    for i, (line, where, what) in enumerate(bad):
        with pytest.raises(InputError) as e:
            load_sweep(_write(tmp_path, head + line + "\n", f"bad{i}.toml"))
        assert where in str(e.value) and what in str(e.value), (line, str(e.value))


def test_per_sample_noise_saves_the_mean_of_each_robots_draws(tmp_path):
    p = _write(tmp_path, TRAILERS + "[sweep]\nsamples = 6\n[sweep.inputs]\nomega_0 = { noise "
                                    "= { std = 0.1, per = \"sample\", dt = 0.5 } }\n")
    scn, spec = load_sweep(p)
    from wmrsim.scenario.sweep import sample_values

    assert sample_names(spec) == ("inputs.omega_0.noise_mean",)
    _, u, _ = sample_batch(scn, spec, 0, 6)
    drawn = np.asarray(u["omega_0"].values) - 0.2          # (6, 6 draws) on a constant base
    assert drawn.shape == (6, 6)
    np.testing.assert_allclose(sample_values(scn, spec, 0, 6)[:, 0], drawn.mean(axis=1),
                               rtol=0, atol=1e-15)


def _labelled(fig):
    """Every visible axes has x and y labels; the figure a suptitle or every axes a title."""
    axes = [a for a in fig.axes if a.get_visible()]
    assert axes
    for a in axes:
        assert a.get_xlabel().strip() and a.get_ylabel().strip(), a
    sup = fig._suptitle.get_text().strip() if fig._suptitle is not None else ""
    assert sup or all(a.get_title().strip() for a in axes)
    return sup


@pytest.mark.slow
def test_event_times_and_every_figure_of_a_jackknifing_sweep(tmp_path):
    """Reversing chains jackknife: summary.json has the event times per kind (the robots
    without an event said, not counted in), events.png is written, every figure is titled
    with the scenario and labelled, and the fan chart's mean stops where robots start
    stopping."""
    text = (TRAILERS.replace("omega_0 = 0.2", "omega_0 = 0").replace("v_0 = 0.4", "v_0 = -0.3")
            .replace("t_end = 3", "t_end = 6").replace("dt_out = 0.25", "dt_out = 0.1")
            .replace("rtol = 1e-9", "rtol = 1e-7").replace("atol = 1e-11", "atol = 1e-9"))
    p = _write(tmp_path, text + """
[sweep]
samples = 24
seed = 3
block = 12
sort_blocks = 1
keep = 24
[sweep.initial]
theta_0 = { dist = "uniform", low = -0.05, high = 0.05 }
[sweep.inputs]
omega_0 = { noise = { std = 0.05, per = "robot" } }
""")
    scn, spec = load_sweep(p)
    res = run_sweep(scn, spec, tmp_path / "o")
    folder = tmp_path / "o" / "chain_sweep"
    s = json.loads((folder / "summary.json").read_text())
    z = dict(np.load(folder / "trajectories.npz"))
    n_ev = s["counts"]["event"]
    assert 0 < n_ev < 24, "the sweep should mix jackknifes and robots that made it"
    ev = s["event_times"]
    assert ev["robots_with_event"] == n_ev and ev["robots_without_event"] == 24 - n_ev
    tj = z["t_end"][z["final_event"] == "jackknife"]
    st = ev["kinds"]["jackknife"]
    assert st["n"] == n_ev == tj.size and st["min"] == tj.min() and st["max"] == tj.max()
    assert st["mean"] == pytest.approx(tj.mean(), rel=1e-12) and 0 < st["min"] < 6
    assert set(st) >= {"p5", "p50", "p95", "std"}
    assert s["first_stop_t"] == tj.min()
    assert (folder / "events.png").stat().st_size > 1000
    assert set(s["files"]) >= {"events.png", "samples.png", "fan.png", "final_poses.png",
                               "histograms.png"}
    figs = sweep_figures(s, z)
    assert set(figs) == {"fan.png", "final_poses.png", "histograms.png", "samples.png",
                         "events.png"}
    for name, fig in figs.items():
        assert _labelled(fig).startswith("chain sweep: "), name
    # the mean of all robots is drawn only while all run
    fan = figs["fan.png"]
    mean = [ln for ln in fan.axes[0].get_lines() if ln.get_label().startswith("mean of all")]
    assert len(mean) == 1
    tx, mx = mean[0].get_data()
    assert np.all(np.isfinite(np.asarray(mx)[np.asarray(tx) < s["first_stop_t"] - 0.1]))
    assert np.all(np.isnan(np.asarray(mx)[np.asarray(tx) > s["first_stop_t"] + 0.1]))
    running = fan.axes[2].get_lines()[0].get_ydata()
    assert running[0] == 24 and running[-1] == 24 - n_ev
    import matplotlib.pyplot as plt

    for fig in figs.values():
        plt.close(fig)
    assert res.summary["warnings"] == []


def test_plane_panels_stay_readable_for_a_straight_run():
    """Robots that all go along x with a y spread of a millimetre: the final-pose and fan
    panels scale y to its spread (and say "not to scale"); a round cloud keeps equal scales."""
    import matplotlib.pyplot as plt

    from wmrsim.viz.batch import plot_fan, plot_final_poses

    rng = np.random.default_rng(0)
    xy = np.stack([10 + rng.normal(0, 0.5, 200), rng.normal(0, 1e-3, 200)], axis=1)
    fig = plot_final_poses(xy, title="straight")
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    spread = np.ptp(xy[:, 1])
    assert spread <= hi - lo <= 1.2 * spread
    assert ax.get_aspect() == "auto" and "not to scale" in ax.get_title()
    t = np.linspace(0, 10, 11)
    paths = np.stack([np.outer(xy[:30, 0] / 10, t), np.outer(xy[:30, 1] / 10, t)], axis=2)
    fan = plot_fan(t, paths)
    plane = fan.axes[3]
    lo, hi = plane.get_ylim()
    assert hi - lo <= 1.2 * np.ptp(paths[:, :, 1]) and "not to scale" in plane.get_title()
    fig2 = plot_final_poses(rng.normal(0, 1, (200, 2)))
    assert fig2.axes[0].get_aspect() == 1.0 and "not to scale" not in fig2.axes[0].get_title()
    for f in (fig, fan, fig2):
        _labelled(f)
        plt.close(f)


def test_fan_chart_marks_when_robots_stop():
    import matplotlib.pyplot as plt

    from wmrsim.viz.batch import MIN_BAND_ROBOTS, plot_fan

    t = np.linspace(0, 10, 101)
    n = 2 * MIN_BAND_ROBOTS
    paths = np.stack([np.tile(t, (n, 1)), np.zeros((n, t.size))], axis=2)
    stop = np.linspace(4, 9.5, n)            # robot i stops at stop[i]
    paths[t[None, :] > stop[:, None]] = np.inf
    running = np.sum(t[None, :] <= stop[:, None], axis=0)
    mean = np.where(running[:, None] == n, t[:, None] * [1.0, 0.0], np.nan)
    fig = plot_fan(t, paths, mean=mean, mean_count=running, n_mean=n, running=running, n_robots=n,
                   t_first_stop=4.0)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "first robot stopped (t = 4 s)" in labels
    assert "median of running robots" in labels
    med = next(ln for ln in ax.get_lines() if ln.get_label() == "median of running robots")
    md = np.asarray(med.get_ydata())
    # bands and median only while ≥ MIN_BAND_ROBOTS kept robots run
    assert np.all(np.isfinite(md[running >= MIN_BAND_ROBOTS]))
    assert np.all(np.isnan(md[running < MIN_BAND_ROBOTS]))
    mean = next(ln for ln in ax.get_lines() if ln.get_label().startswith("mean of all"))
    assert np.all(np.isnan(np.asarray(mean.get_ydata())[t > 4.0]))
    for a in fig.axes:
        leg = a.get_legend()
        if leg is not None:                    # legends right of the axes, not over the data
            assert leg.get_bbox_to_anchor().x0 >= a.get_window_extent().x1 - 1
    plt.close(fig)


LUGRE = """
name = "lugre"
model = "skid_steer"
[options]
friction = "lugre"
[params]
m = 50
I = 2
r = 0.1
c = 0.215
[params.friction]
sigma0 = 20
sigma1 = 1
sigma2 = 1
Fc = 0.28
Fs = 0.34
vs = 12.5
[inputs]
tau_left = 0
tau_right = 10
[simulation]
t_end = 0.2
rtol = 1e-6
atol = 1e-8
dt_out = 0.1
[sweep]
samples = 16
block = 8
sort_blocks = 1
[sweep.params]
friction = { sigma1 = { dist = "uniform", low = 1, high = 10 } }
"""


def test_friction_warnings_once_per_kind_with_the_count_of_robots(tmp_path):
    """LuGre passivity (σ1 < σ2 Fc/(Fs − Fc) = 4.67 here) broken by some sampled robots: one
    warning for the sweep and one for a direct simulate_batch, each with the number of robots
    that break it (counted from the saved samples), recorded in summary.json."""
    from wmrsim.friction import FrictionWarning
    from wmrsim.sim.batch import simulate_batch

    scn, spec = load_sweep(_write(tmp_path, LUGRE))
    bound = 1 * 0.28 / (0.34 - 0.28)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        res = run_sweep(scn, spec, None)
    sigma1 = res.samples[:, sample_names(spec).index("params.friction.sigma1")]
    bad = np.flatnonzero(sigma1 >= bound)
    assert 0 < bad.size < 16
    fw = [w for w in got if issubclass(w.category, FrictionWarning)]
    assert len(fw) == 1, [str(w.message) for w in fw]
    assert f"FrictionWarning ×{bad.size} of 16 robots (first: robot {bad[0]})" in str(fw[0].message)
    (rec,) = res.summary["warnings"]
    assert rec["kind"] == "FrictionWarning" and rec["robots"] == bad.size
    assert rec["first_robots"] == bad[:10].tolist() and "passivity" in rec["message"]
    x0, u, p = sample_batch(scn, spec, 0, 16)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        b = simulate_batch(scn.model, x0, u, scn.t_span, p, block=8, sort_blocks=1,
                           dt_out=0.1)
    fw = [w for w in got if issubclass(w.category, FrictionWarning)]
    assert len(fw) == 1 and str(fw[0].message).startswith(f"{bad.size} of 16 robots")
    assert b.stats["warnings"][0]["robots"] == bad.size


def test_to_xarray_has_array_parameters_per_element():
    pytest.importorskip("xarray")
    from wmrsim.models.trailers import Trailers
    from wmrsim.sim.batch import simulate_batch

    m = Trailers(n=2)
    p = m.default_params()
    L = np.array([[0.5, 0.7], [0.6, 0.7], [0.7, 0.7]])
    p = eqx.tree_at(lambda q: q.L, p, L)
    b = simulate_batch(m, np.zeros((3, len(m.state_names))), {"v_0": 0.3, "omega_0": 0.0},
                       (0.0, 0.2), p, dt_out=0.1)
    ds = b.to_xarray()
    np.testing.assert_array_equal(ds["param.L[0]"].values, [0.5, 0.6, 0.7])
    assert ds["param.L[0]"].dims == ("robot",)
    assert "param.L[1]" not in ds.coords               # the same for every robot


def test_a_drawn_robot_the_model_refuses_is_bad_input_before_any_robot_runs(tmp_path, capsys):
    """Fc drawn above Fs for some robots: ``wmrsim validate`` exits 2 naming the first such
    robot (counted from the saved draws), and the sweep refuses before anything runs or is
    written — what validate accepts runs to exit 0 or 1."""
    from wmrsim.cli import main
    from wmrsim.scenario.sweep_run import check_robots

    text = LUGRE.replace('sigma1 = { dist = "uniform", low = 1, high = 10 }',
                         'Fc = { dist = "uniform", low = 0.2, high = 0.4 }')
    f = _write(tmp_path, text)
    scn, spec = load_sweep(f)
    fc = sample_batch(scn, spec, 0, 16)[2].friction.Fc
    bad = np.flatnonzero(fc > 0.34)
    assert 0 < bad.size < 16
    with pytest.raises(InputError, match=f"robot {bad[0]}: Fs = 0.34 < Fc") as e:
        check_robots(scn, spec)
    assert e.value.where == "params.friction.Fs"
    assert main(["validate", str(f)]) == 2
    assert f"robot {bad[0]}" in capsys.readouterr().err
    with pytest.raises(InputError, match=f"robot {bad[0]}"):
        run_sweep(scn, spec, tmp_path / "out")
    assert not (tmp_path / "out" / "lugre_sweep").exists()
    ok = _write(tmp_path, text.replace("high = 0.4 }", "high = 0.33 }"), "ok.toml")
    assert main(["validate", str(ok)]) == 0
