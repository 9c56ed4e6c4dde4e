"""The viewer page's data (wmrsim.viz.html) and its reading back of output folders
(wmrsim.scenario.viewer), without a browser: frames, robot layers as rigid transforms of the
drawing, the encoding, the size limits, the errors. The page in a real browser:
tests/viz/test_viewer_browser.py."""

from __future__ import annotations

import base64
import json
import re
import sys

import numpy as np
import pytest

from wmrsim import cli
from wmrsim.errors import InputError
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz import html as H
from wmrsim.viz.draw import bicycle_drawing, unicycle_drawing


def decode(a: dict) -> np.ndarray:
    """The page's own decoding, in numpy: base64 little-endian bytes of dtype, shape."""
    dt = {"f8": "<f8", "f4": "<f4", "i4": "<i4"}[a["dtype"]]
    return np.frombuffer(base64.b64decode(a["b64"]), dtype=dt).reshape(a["shape"])


def circle_traj(n=401, R=2.0, w=0.5, steer=False) -> Trajectory:
    """A closed-form circle x = R sin(wt), y = R (1 - cos(wt)), θ = wt (no simulation)."""
    t = np.linspace(0.0, 10.0, n)
    x = np.column_stack([R * np.sin(w * t), R * (1 - np.cos(w * t)), w * t])
    u = np.column_stack([np.full(n, R * w), np.full(n, 0.3 * np.sin(t))]) if steer else \
        np.column_stack([np.full(n, R * w), np.full(n, w)])
    names = ("v", "beta_s") if steer else ("v", "omega")
    return Trajectory(t=t, x=x, u=u, derived=np.column_stack([np.hypot(x[:, 0], x[:, 1])]),
                      state_names=("x", "y", "theta"), state_units=("m", "m", "rad"),
                      input_names=names, input_units=("m/s", "rad" if steer else "rad/s"),
                      derived_names=("r",), derived_units=("m",), model="unicycle")


def page_json(html: str) -> dict:
    m = re.search(r"<script type='application/json' id='wmrsim-data'>(.*?)</script>", html,
                  re.S)
    assert m, "no data block"
    return json.loads(m.group(1))


# -- frames ----------------------------------------------------------------------------------
@pytest.mark.parametrize("n,k", [(5, 600), (1000, 50), (10001, 600), (3, 2)])
def test_frames_are_stored_samples_evenly_spread_first_and_last_included(n, k):
    t = np.sort(np.random.default_rng(n).uniform(0, 7, n))
    idx = H.frame_indices(t, k)
    assert idx[0] == 0 and idx[-1] == n - 1
    assert np.all(np.diff(idx) > 0) and len(idx) <= k
    if n > k:  # no gap between shown frames much larger than the even spacing
        gap = np.diff(t[idx]).max()
        assert gap <= (t[-1] - t[0]) / (k - 1) + np.diff(t).max() + 1e-12


def test_frames_skip_non_finite_samples_and_reject_fewer_than_two():
    t = np.array([0.0, np.nan, 1.0, 2.0])
    assert H.frame_indices(t).tolist() == [0, 2, 3]
    with pytest.raises(InputError, match="max_frames"):
        H.frame_indices(t, 1)


# -- layers ----------------------------------------------------------------------------------
def _polygons(x_row, y_row):
    """Split a layer row at the NaN separators into closed polygons (m, 2)."""
    out, cur = [], []
    for a, b in zip(x_row, y_row):
        if np.isnan(a):
            out.append(np.array(cur))
            cur = []
        else:
            cur.append((a, b))
    return out


def test_body_layer_is_the_drawing_moved_to_each_pose():
    """Oracle: undo the pose (rotate by −θ about P) and the body outline of the drawing comes
    back, closed (first vertex repeated)."""
    tr = circle_traj()
    d = unicycle_drawing(0.3, 0.06)
    idx = H.frame_indices(tr.t, 40)
    body = H.drawing_layers(d, tr, idx)[0]
    assert body.name == "body"
    for f, i in enumerate(idx):
        (poly,) = _polygons(body.x[f], body.y[f])
        x, y, th = tr["x"][i], tr["y"][i], tr["theta"][i]
        c, s = np.cos(th), np.sin(th)
        dx, dy = poly[:, 0] - x, poly[:, 1] - y
        local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
        np.testing.assert_allclose(local[:-1], d.body, atol=1e-12)
        np.testing.assert_allclose(local[-1], local[0])


def test_steered_wheel_turns_with_the_steering_column():
    """The front wheel of the bicycle drawing: its long side points along θ + β_s."""
    tr = circle_traj(steer=True)
    from types import SimpleNamespace

    d = bicycle_drawing(SimpleNamespace(d=0.5, b=0.2, r=0.05))
    idx = H.frame_indices(tr.t, 30)
    layers = {ly.name: ly for ly in H.drawing_layers(d, tr, idx, ("beta_s",))}
    steered = layers["steered wheels"]
    for f, i in enumerate(idx):
        (poly,) = _polygons(steered.x[f], steered.y[f])
        along = poly[1] - poly[0]                   # the wheel's 2r-long side
        ang = np.arctan2(along[1], along[0])
        want = tr["theta"][i] + tr["beta_s"][i]
        assert abs(np.angle(np.exp(1j * (ang - want)))) < 1e-9 or \
            abs(np.angle(np.exp(1j * (ang - want - np.pi)))) < 1e-9
        assert np.hypot(*along) == pytest.approx(0.1)


def test_layer_shapes_are_checked():
    with pytest.raises(InputError, match="layer 'x'"):
        H.Layer("x", np.zeros((3, 4)), np.zeros((3, 5)), None, "#000")


# -- page data -------------------------------------------------------------------------------
def test_run_page_data_holds_every_column_in_float64_and_frames_index_them():
    tr = circle_traj()
    idx = H.frame_indices(tr.t, 50)
    data = H.run_page_data(tr, H.drawing_layers(unicycle_drawing(), tr, idx), idx)
    assert data["full"] and data["n"] == tr.t.size
    rows = decode(data["rows"])
    np.testing.assert_array_equal(rows, np.arange(tr.t.size))
    for nm in tr.names:
        np.testing.assert_array_equal(decode(data["cols"][nm]), tr[nm])   # bit for bit
    np.testing.assert_array_equal(decode(data["frames"]), idx)
    assert data["pose"] == ["x", "y", "theta"] and data["ref"] is None
    assert [g["title"] for g in data["groups"]] == ["states [m]", "states [rad]",
                                                    "inputs [m/s]", "inputs [rad/s]",
                                                    "derived [m]"]
    json.dumps(data, allow_nan=False)


def test_a_large_run_is_decimated_and_links_the_csv():
    tr = circle_traj(n=5001)
    idx = H.frame_indices(tr.t, 100)
    data = H.run_page_data(tr, [], idx, max_values=1000, max_points=500, csv_name="trajectory.csv")
    assert not data["full"] and data["csv"] == "trajectory.csv"
    rows = decode(data["rows"])
    assert set(idx) <= set(rows) and rows[-1] == tr.t.size - 1 and rows.size < 700
    frames = decode(data["frames"])
    np.testing.assert_array_equal(rows[frames], idx)     # frames still show stored poses
    np.testing.assert_array_equal(decode(data["cols"]["x"]), tr["x"][rows])


def test_reference_columns_and_planned_path_are_drawn_when_present():
    tr = circle_traj()
    ref = Trajectory(t=tr.t, x=tr.x, u=tr.u, derived=np.column_stack([tr.x, tr.derived]),
                     state_names=tr.state_names, state_units=tr.state_units,
                     input_names=tr.input_names, input_units=tr.input_units,
                     derived_names=("ref_x", "ref_y", "ref_theta", "r"),
                     derived_units=("m", "m", "rad", "m"))
    plan = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.5]])
    data = H.run_page_data(ref, [], H.frame_indices(ref.t), planned=plan)
    assert data["ref"] == {"x": "ref_x", "y": "ref_y", "theta": "ref_theta"}
    assert data["planned"] == {"x": [0.0, 1.0], "y": [0.0, 1.0]}


def test_the_reference_pose_is_the_body_outline_at_ref_x_ref_y_ref_theta():
    tr = circle_traj()
    lag = np.column_stack([tr["x"] - 0.1, tr["y"] + 0.2, tr["theta"] + 0.3])
    ref = Trajectory(t=tr.t, x=tr.x, u=tr.u, derived=lag, state_names=tr.state_names,
                     state_units=tr.state_units, input_names=tr.input_names,
                     input_units=tr.input_units, derived_names=H.REF_COLUMNS,
                     derived_units=("m", "m", "rad"))
    d = unicycle_drawing()
    idx = H.frame_indices(ref.t, 20)
    (ly,) = H.reference_layers(d, ref, idx)
    assert ly.fill is None and ly.name == "reference pose"
    for f, i in enumerate(idx):
        (poly,) = _polygons(ly.x[f], ly.y[f])
        c, s = np.cos(lag[i, 2]), np.sin(lag[i, 2])
        dx, dy = poly[:-1, 0] - lag[i, 0], poly[:-1, 1] - lag[i, 1]
        np.testing.assert_allclose(np.column_stack([c * dx + s * dy, -s * dx + c * dy]),
                                   d.body, atol=1e-12)
    assert H.reference_layers(d, tr, idx) == []
    names = [x["name"] for x in H.view(ref, drawing=d).data["layers"]]
    assert names[0] == "reference pose" and "body" in names


def test_the_page_is_self_contained_and_the_data_cannot_close_its_script():
    tr = circle_traj(n=50)
    v = H.view(tr, title="</script><script>alert(1)</script>")
    html = v.html
    assert "<script src=" not in html                  # nothing loaded from elsewhere
    assert html.count("</script>") == 4               # data, viewer, preview, plotly
    assert "<script type='text/plain' id='wmrsim-plotly'>" in html     # plotly inline
    assert page_json(html)["title"] == "</script><script>alert(1)</script>"
    assert len(html) < 5.5e6


def test_pages_can_share_one_copy_of_plotly(tmp_path):
    """With shared_plotly, the library is written once beside the run folders and each page
    names it (no copy inside): a page of kilobytes instead of ≈ 5 MB."""
    import plotly

    tr = circle_traj(n=50)
    name = H.shared_plotly(tmp_path)
    assert name == f"plotly-{plotly.__version__}.min.js"
    lib = tmp_path / name
    assert lib.stat().st_size > 1e6
    mtime = lib.stat().st_mtime_ns
    assert H.shared_plotly(tmp_path) == name and lib.stat().st_mtime_ns == mtime  # kept
    (tmp_path / "run").mkdir()
    page = H.write_page(tmp_path / "run" / "viewer.html", H.view(tr).data, "../" + name)
    html = page.read_text()
    assert f"data-src='../{name}'" in html and len(html) < 2e5
    assert page_json(html)["kind"] == "run"
    lib.write_text("truncated")                        # a broken copy is written again
    H.shared_plotly(tmp_path)
    assert lib.stat().st_size > 1e6


def test_viewer_repr_is_an_isolated_iframe():
    v = H.view(circle_traj(n=20))
    r = v._repr_html_()
    assert r.startswith("<iframe srcdoc=\"") and "sandbox='allow-scripts" in r
    assert "<script" not in r                          # escaped inside srcdoc
    assert repr(v) == "<Viewer run 'unicycle'>"


def test_without_plotly_the_error_names_the_extra_and_the_repr_still_works(monkeypatch):
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.offline", None)
    tr = circle_traj(n=20)
    with pytest.raises(ImportError, match=r"wmrsim\[viewer\]"):
        H.view(tr)
    assert "<table>" in tr._repr_html_()


def test_view_rejects_other_objects():
    with pytest.raises(InputError, match="expected a Trajectory or a BatchTrajectory"):
        H.view(np.zeros(3))


def test_sweep_page_data_finals_ellipses_and_labels():
    rng = np.random.default_rng(0)
    n, k, nt = 300, 40, 25
    t = np.linspace(0, 1, nt)
    kept = rng.normal(size=(k, nt, 3))
    kept[5, 10:] = np.nan                              # a robot that stopped
    finals = rng.normal(size=(n, 2)) @ np.array([[2.0, 0.0], [0.5, 0.3]])
    status = np.array(["success"] * (n - 3) + ["failed"] * 3)
    samples = rng.uniform(size=(n, 1))
    d = H.sweep_page_data(title="s", t=t, names=["x", "y", "theta"], units=["m", "m", "rad"],
                          kept=kept, kept_status=status[:k], pose=["x", "y", "theta"],
                          final_columns=["x", "y"], final_units=["m", "m"], finals=finals,
                          status=status, event=[""] * n, t_end=np.ones(n),
                          sample_names=["params.m"], sample_units=["kg"], samples=samples,
                          body=unicycle_drawing())
    ok = finals[:-3]
    np.testing.assert_allclose(np.array(d["cov"]), np.cov(ok.T), rtol=1e-12)
    e2 = np.column_stack([d["ellipses"][1]["x"], d["ellipses"][1]["y"]])
    # every point of the 2σ ellipse is at Mahalanobis distance 2 from the mean
    diff = e2 - ok.mean(axis=0)
    md = np.sqrt(np.einsum("ij,jk,ik->i", diff, np.linalg.inv(np.cov(ok.T)), diff))
    np.testing.assert_allclose(md, 2.0, rtol=1e-6)
    assert f"params.m = {samples[7, 0]:.6g} kg" in d["labels"][7]
    np.testing.assert_allclose(decode(d["samples"]), samples.astype(np.float32))
    px = decode(d["px"])
    assert px.shape == (k, nt) and np.isnan(px[5, 10:]).all()
    band = decode(d["bands"]["x"]["v"])               # 5, 25, 50, 75, 95 % of running robots
    np.testing.assert_allclose(band[2], np.nanmedian(kept[:, :, 0], axis=0), rtol=1e-6)
    assert d["body"][0]["name"] == "body"
    json.dumps(d, allow_nan=False)


def test_sweep_paths_are_decimated_to_the_point_budget():
    k, nt = 100, 1001
    kept = np.zeros((k, nt, 2))
    d = H.sweep_page_data(title="s", t=np.arange(nt, dtype=float), names=["x", "y"],
                          units=["m", "m"], kept=kept, kept_status=["success"] * k,
                          pose=["x", "y"], final_columns=["x", "y"], final_units=["m", "m"],
                          finals=np.zeros((k, 2)), status=["success"] * k, event=[""] * k,
                          t_end=np.ones(k), sample_names=[], sample_units=[],
                          samples=np.zeros((k, 0)), path_points=10_000, series_values=20_000)
    assert decode(d["px"]).size <= 10_000 + k and decode(d["series"]).size <= 20_000 + 2 * k
    assert decode(d["tp"])[-1] == nt - 1               # the last sample is kept


# -- output folders --------------------------------------------------------------------------
def test_trajectory_csv_reads_back_bit_for_bit(tmp_path):
    tr = circle_traj(n=30)
    tr.to_csv(tmp_path / "trajectory.csv")
    meta = {"model": "unicycle", "columns": {"t": "s", **dict(zip(tr.names, tr.units))},
            "status": "success", "message": "ok"}
    from wmrsim.models import Unicycle
    from wmrsim.scenario.viewer import read_trajectory_csv

    back = read_trajectory_csv(tmp_path / "trajectory.csv", meta, Unicycle())
    assert back.state_names == ("x", "y", "theta") and back.input_names == ("v", "omega")
    assert back.derived_names == ("r",) and back.unit("x") == "m"
    for nm in tr.names:
        np.testing.assert_array_equal(back[nm], tr[nm])


@pytest.mark.parametrize("text,match", [("", "header"), ("t,x\n1,2,3\n", "header has 2"),
                                        ("t,x\n1,abc\n", "not a table of numbers"),
                                        ("x,t\n1,2\n", "header")])
def test_a_malformed_trajectory_csv_names_the_file(tmp_path, text, match):
    from wmrsim.scenario.viewer import read_trajectory_csv

    p = tmp_path / "trajectory.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        read_trajectory_csv(p, {})
    assert str(p) in str(e.value)


def test_view_of_a_folder_that_is_not_an_output_folder_exits_2(tmp_path, capsys):
    assert cli.main(["view", str(tmp_path / "nope")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert cli.main(["view", str(tmp_path)]) == 2
    assert "neither meta.json" in capsys.readouterr().err
    (tmp_path / "meta.json").write_text("{not json")
    assert cli.main(["view", str(tmp_path)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_view_of_a_run_whose_scenario_is_gone_draws_a_generic_robot_and_says_so(tmp_path):
    tr = circle_traj(n=30)
    tr.to_csv(tmp_path / "trajectory.csv")
    meta = {"model": "unicycle", "scenario": {"name": "gone", "source": str(tmp_path / "x.toml")},
            "columns": {"t": "s", **dict(zip(tr.names, tr.units))}, "status": "success"}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert cli.main(["view", str(tmp_path), "-q"]) == 0
    d = page_json((tmp_path / "viewer.html").read_text())
    assert "was not found" in d["notes"][0] and d["layers"][0]["name"] == "body"
    np.testing.assert_array_equal(decode(d["cols"]["x"]), tr["x"])


@pytest.mark.slow
def test_a_batch_views_as_a_sweep_with_its_differing_initial_states():
    import wmrsim
    from wmrsim.models import Unicycle

    th0 = np.linspace(-0.3, 0.3, 12)
    b = wmrsim.simulate_batch(Unicycle(), {"theta": th0}, {"v": 0.5, "omega": 0.2}, (0.0, 2.0))
    v = wmrsim.view(b, drawing=unicycle_drawing())
    d = v.data
    assert d["kind"] == "sweep" and d["n_robots"] == 12 and d["sample_names"] == [
        "initial.theta"]
    np.testing.assert_allclose(decode(d["samples"])[:, 0], th0, rtol=1e-6)
    np.testing.assert_allclose(decode(d["finals"]), np.column_stack(
                                   [b.final("x"), b.final("y"), b.final("theta")]),
                               rtol=1e-6, atol=1e-6)
    series = decode(d["series"])                       # (robot, time, column)
    np.testing.assert_allclose(series[:, :, d["names"].index("theta")], b["theta"], rtol=1e-6,
                               atol=1e-6)
    assert "initial.theta = " in d["labels"][3]
    assert page_json(v.html)["n_robots"] == 12


def test_a_1000_robot_sweep_page_with_every_robot_kept_stays_under_10_mb():
    rng = np.random.default_rng(1)
    n, nt, nc = 1000, 201, 21
    t = np.linspace(0, 10, nt)
    kept = np.cumsum(rng.normal(size=(n, nt, nc)), axis=1)
    names = ["x", "y", "theta"] + [f"c{j}" for j in range(nc - 3)]
    d = H.sweep_page_data(title="big", t=t, names=names, units=["m"] * nc, kept=kept,
                          kept_status=["success"] * n, pose=["x", "y", "theta"],
                          final_columns=["x", "y", "theta", "c0", "c1"],
                          final_units=["m"] * 5, finals=kept[:, -1, :5],
                          status=["success"] * n, event=[""] * n, t_end=np.full(n, 10.0),
                          sample_names=["params.a", "params.b", "initial.theta"],
                          sample_units=["m", "kg", "rad"], samples=rng.normal(size=(n, 3)),
                          body=unicycle_drawing())
    size = len(H.page_html(d).encode("utf-8"))
    assert size < 10e6, f"{size / 1e6:.2f} MB"


ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def test_run_html_and_view_of_the_folder_write_the_same_page(tmp_path, capsys):
    """``wmrsim run --html`` (from the trajectory in memory) and ``wmrsim view`` (from
    trajectory.csv and meta.json read back) give the same page data, bit for bit."""
    scn = ROOT / "scenarios" / "guide1" / "p2_omni5_line.toml"      # has a planned [path]
    assert cli.main(["run", str(scn), "--out", str(tmp_path), "--no-animation", "--html",
                     "-q"]) == 0
    folder = tmp_path / "p2_omni5_line"
    meta = json.loads((folder / "meta.json").read_text())
    assert "viewer.html" in meta["files"] and "viewer_s" in meta["timings"]
    first = page_json((folder / "viewer.html").read_text())
    assert first["planned"] is not None and len(first["planned"]["x"]) == 20
    assert {"body", "swedish wheels", "heading"} <= {ly["name"] for ly in first["layers"]}
    assert cli.main(["view", str(folder), "-o", str(tmp_path / "again.html"), "-q"]) == 0
    assert page_json((tmp_path / "again.html").read_text()) == first


@pytest.mark.slow
def test_sweep_html_and_view_of_the_folder_write_the_same_page(tmp_path):
    scn = ROOT / "scenarios" / "sweeps" / "p3_reverse_noisy_steering.toml"
    assert cli.main(["sweep", str(scn), "--samples", "40", "--out", str(tmp_path), "--html",
                     "-q"]) == 0
    folder = tmp_path / "p3_reverse_noisy_steering_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    assert "viewer.html" in summary["files"]
    first = page_json((folder / "viewer.html").read_text())
    assert first["n_robots"] == 40 and "initial.theta_0" in first["sample_names"]
    assert cli.main(["view", str(folder), "-o", str(tmp_path / "again.html"), "-q"]) == 0
    assert page_json((tmp_path / "again.html").read_text()) == first


def test_html_without_plotly_is_bad_input_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "plotly", None)
    monkeypatch.setitem(sys.modules, "plotly.offline", None)
    scn = ROOT / "scenarios" / "examples" / "unicycle_slalom.toml"
    assert cli.main(["run", str(scn), "--out", str(tmp_path), "--html"]) == 2
    err = capsys.readouterr().err
    assert "--html" in err and "pip install 'wmrsim[viewer]'" in err
    assert not any(tmp_path.iterdir())
    assert cli.main(["view", str(tmp_path)]) == 2
    assert "wmrsim[viewer]" in capsys.readouterr().err


def test_a_failed_runs_frames_are_its_samples_with_a_finite_pose():
    tr = circle_traj(n=101)
    x = tr.x.copy()
    x[80:] = np.nan                                    # where the solver gave up
    bad = Trajectory(t=tr.t, x=x, u=tr.u, derived=tr.derived, state_names=tr.state_names,
                     state_units=tr.state_units, input_names=tr.input_names,
                     input_units=tr.input_units, derived_names=tr.derived_names,
                     derived_units=tr.derived_units, status="failed", message="gave up")
    d = H.view(bad).data
    frames = decode(d["frames"])
    assert frames.max() == 79 and np.isfinite(decode(d["cols"]["x"])[frames]).all()
    assert np.isnan(decode(d["cols"]["x"])[80:]).all()         # kept as they are, not hidden
    assert d["status"] == "failed" and d["message"] == "gave up"
    json.dumps(d, allow_nan=False)


def test_a_sweep_page_holds_per_robot_values_of_at_most_max_robots_and_says_so():
    n = 500
    rng = np.random.default_rng(2)
    finals = rng.normal(size=(n, 2))
    d = H.sweep_page_data(title="s", t=np.arange(3.0), names=["x", "y"], units=["m", "m"],
                          kept=np.zeros((4, 3, 2)), kept_status=["success"] * 4,
                          pose=["x", "y"], final_columns=["x", "y"], final_units=["m", "m"],
                          finals=finals, status=["success"] * n, event=[""] * n,
                          t_end=np.ones(n), sample_names=["params.a"], sample_units=[""],
                          samples=rng.normal(size=(n, 1)), max_robots=100)
    assert d["n_robots"] == 100 and d["n_all"] == n and len(d["labels"]) == 100
    assert decode(d["finals"]).shape == (100, 2) and "first 100 of 500" in d["notes"][-1]
    np.testing.assert_allclose(np.array(d["cov"]), np.cov(finals.T), rtol=1e-12)   # all N


def test_view_of_a_run_whose_scenario_no_longer_loads_still_shows_the_data(tmp_path):
    tr = circle_traj(n=30)
    tr.to_csv(tmp_path / "trajectory.csv")
    bad = tmp_path / "s.toml"
    bad.write_text('model = "unicycle"\nnot_a_key = 1\n')
    meta = {"model": "unicycle", "scenario": {"name": "s", "source": str(bad)},
            "columns": {"t": "s", **dict(zip(tr.names, tr.units))}, "status": "success"}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert cli.main(["view", str(tmp_path), "-q"]) == 0
    d = page_json((tmp_path / "viewer.html").read_text())
    assert "no longer loads" in d["notes"][0] and "not_a_key" in d["notes"][0]


def test_a_trajectory_without_a_pose_views_as_time_plots_only():
    t = np.linspace(0, 1, 11)
    tr = Trajectory(t=t, x=np.column_stack([t, t ** 2]), u=np.zeros((11, 0)),
                    derived=np.zeros((11, 0)), state_names=("q", "p"), state_units=("m", "N"),
                    input_names=(), input_units=())
    d = H.view(tr).data
    assert d["layers"] == [] and d["pose"] is None and d["trails"] == []
    assert [g["title"] for g in d["groups"]] == ["states [m]", "states [N]"]


@pytest.mark.parametrize("name", ["unicycle", "bicycle", "wheeled", "trailers", "skid_steer",
                                  "skid_steer_slip"])
def test_every_registered_model_draws_in_the_viewer(name, tricycle):
    """The registry's drawing or viewer of each model, on a trajectory with its columns (a
    straight drive along x, every other column zero), gives a robot moving with the pose."""
    from types import SimpleNamespace

    from wmrsim.registry import MODELS
    from wmrsim.scenario.viewer import run_page

    entry = MODELS[name]
    robot = tricycle if entry.needs_robot else None
    setup = entry.read(entry.model, robot, {}, {}, "robot")
    m = setup.model
    n = 21
    t = np.linspace(0.0, 2.0, n)

    def block(names):
        a = np.zeros((n, len(names)))
        for j, nm in enumerate(names):
            if nm == "x":
                a[:, j] = t
            elif nm.startswith("x_") and nm[2:].isdigit():   # segment i, 0.5 m behind
                a[:, j] = t - 0.5 * int(nm[2:])
        return a

    tr = Trajectory(t=t, x=block(m.state_names), u=block(m.input_names),
                    derived=block(m.derived_names), state_names=tuple(m.state_names),
                    state_units=tuple(m.state_units), input_names=tuple(m.input_names),
                    input_units=tuple(m.input_units), derived_names=tuple(m.derived_names),
                    derived_units=tuple(m.derived_units), model=name)
    scn = SimpleNamespace(name=name, model=m, params=setup.params, look=setup.look,
                          robot=robot, path=None)
    d = run_page(scn, tr)
    assert d["layers"] and d["pose"]
    body = next(ly for ly in d["layers"] if "body" in ly["name"])
    xs = decode(body["x"]).reshape(len(decode(d["frames"])), -1)
    moved = np.nanmean(xs[-1]) - np.nanmean(xs[0])
    assert moved == pytest.approx(2.0, abs=1e-5)          # the body moves with x: 2 m
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize("name", ["bicycle_pure_pursuit_sampled", "skid_steer_circle_lugre"])
def test_a_closed_loop_run_draws_its_plant_and_the_reference(name):
    """A closed loop's page draws the plant as its registry entry does (a bicycle's steered
    wheel, the skid-steer's own viewer) at the applied inputs, and the reference pose; the
    closed loop's own columns (errors, commands) are on the page."""
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.viewer import run_page

    scn = load_scenario(ROOT / "scenarios" / "control" / f"{name}.toml")
    traj = scn.simulate(t_end=1.0)
    d = run_page(scn, traj)
    layers = [ly["name"] for ly in d["layers"]]
    assert "e_cross" in d["cols"] and d["ref"] is not None
    if name.startswith("bicycle"):
        assert "reference pose" in layers and len(layers) >= 3, layers
    else:
        assert layers, layers
