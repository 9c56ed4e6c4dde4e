"""The viewer in a real browser: Debian's chromium, headless, driven by selenium against the
local file (``make browser`` installs it where it can; these tests skip with a message
otherwise). One browser for the module.

Checked: no JavaScript error on the console; the page draws the robot (the screenshot is not
blank, the robot's pixels move the way its pose does when the slider moves); the slider at
time t shows the pose of ``trajectory.csv`` at t (read back from the page's plotted traces);
play moves the robot; in a sweep page a click on a robot shows that robot's run, with its
sampled values as ``trajectories.npz`` holds them.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("WMRSIM_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("WMRSIM_CHROMEDRIVER", "/usr/bin/chromedriver")
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,1000")

pytestmark = pytest.mark.slow


def _missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install 'wmrsim[test]')"
    try:
        import plotly  # noqa: F401
    except ImportError:
        return "plotly is not installed (pip install 'wmrsim[viewer]')"
    for p, what in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromedriver")):
        if not (Path(p).is_file() or shutil.which(p)):
            return f"{what} not found at {p} (make browser installs Debian's chromium)"
    return None


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    why = _missing()
    if why:
        pytest.skip(f"no browser test: {why}")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def open_page(driver, path: Path, timeout: float = 30.0) -> list:
    """Load the file, wait for ``wmrsim.ready``; returns the console entries."""
    driver.get(path.resolve().as_uri())
    t0 = time.monotonic()
    while not driver.execute_script("return !!(window.wmrsim && window.wmrsim.ready)"):
        assert time.monotonic() - t0 < timeout, "the page never became ready"
        time.sleep(0.05)
    return driver.get_log("browser")


def errors(log) -> list:
    return [e for e in log if e.get("level") == "SEVERE"]


def screenshot(driver, elem_id: str) -> np.ndarray:
    from PIL import Image

    png = driver.find_element("id", elem_id).screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def colour_centroid(img: np.ndarray, rgb, tol: int = 6) -> np.ndarray:
    """(column, row) mean of the pixels of colour ``rgb`` (± tol per channel)."""
    m = np.all(np.abs(img - np.array(rgb)) <= tol, axis=2)
    assert m.sum() > 30, f"no pixels of colour {rgb}"
    r, c = np.nonzero(m)
    return np.array([c.mean(), r.mean()])


def read_csv(path: Path) -> dict:
    with path.open() as f:
        rows = list(csv.reader(f))
    table = np.array(rows[1:], dtype=float)
    return {nm: table[:, j] for j, nm in enumerate(rows[0])}


def trace(driver, div: str, name: str) -> dict:
    return driver.execute_script(
        "const d = document.getElementById(arguments[0]);"
        "const tr = d.data.find(t => t.name === arguments[1] || t.uid === arguments[1]);"
        "return {x: Array.from(tr.x), y: Array.from(tr.y)};", div, name)


@pytest.fixture(scope="module")
def slalom_run(tmp_path_factory):
    if _missing():
        pytest.skip(f"no browser test: {_missing()}")
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    out = tmp_path_factory.mktemp("out")
    scn = load_scenario(ROOT / "scenarios" / "examples" / "unicycle_slalom.toml")
    res = run_scenario(scn, out, animation=False, html=True)
    assert (res.folder / "viewer.html") in res.files
    return res


def test_run_page_has_no_console_errors_and_is_not_blank(browser, slalom_run):
    log = open_page(browser, slalom_run.folder / "viewer.html")
    assert not errors(log), errors(log)
    img = screenshot(browser, "plane")
    assert img.std() > 10                                  # not one flat colour
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_the_slider_shows_the_pose_of_trajectory_csv_at_its_time(browser, slalom_run):
    """For frames along the run: the pose marker (float64 in the page) is the CSV's row at
    the page's time, and the body outline undone by that pose is the drawing's outline."""
    from wmrsim.scenario.run import drawing

    open_page(browser, slalom_run.folder / "viewer.html")
    csvd = read_csv(slalom_run.folder / "trajectory.csv")
    body = drawing(slalom_run.scenario).body
    nf = browser.execute_script("return wmrsim.frames")
    assert nf >= 2
    for i in sorted({0, 1, nf // 3, nf // 2, nf - 1}):
        browser.execute_script("wmrsim.setFrame(arguments[0])", i)
        t = browser.execute_script("return wmrsim.time()")
        (row,) = np.flatnonzero(csvd["t"] == t)            # the page's time is a CSV time
        p = trace(browser, "plane", "pose")
        assert (p["x"][0], p["y"][0]) == (csvd["x"][row], csvd["y"][row])
        b = trace(browser, "plane", "body")
        xy = np.array([(x, y) for x, y in zip(b["x"], b["y"]) if x is not None])[:-1]
        th = csvd["theta"][row]
        c, s = np.cos(th), np.sin(th)
        dx, dy = xy[:, 0] - csvd["x"][row], xy[:, 1] - csvd["y"][row]
        local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
        np.testing.assert_allclose(local, body, atol=2e-6)   # float32 coordinates


def test_moving_the_slider_moves_the_robots_pixels_as_its_pose_moves(browser, slalom_run):
    from selenium.webdriver.common.keys import Keys

    open_page(browser, slalom_run.folder / "viewer.html")
    csvd = read_csv(slalom_run.folder / "trajectory.csv")
    face = (0xAE, 0xCD, 0xE8)                              # COLORS["body_face"]
    c0 = colour_centroid(screenshot(browser, "plane"), face)
    slider = browser.find_element("id", "slider")
    slider.click()
    slider.send_keys(Keys.END)                             # as a user would: to the end
    nf = browser.execute_script("return wmrsim.frames")
    assert browser.execute_script("return wmrsim.frame") == nf - 1
    c1 = colour_centroid(screenshot(browser, "plane"), face)
    dx, dy = csvd["x"][-1] - csvd["x"][0], csvd["y"][-1] - csvd["y"][0]
    moved = c1 - c0
    assert np.hypot(*moved) > 50                           # pixels
    # screen rows grow downwards: the robot's pixels move along (dx, −dy)
    cos = (moved[0] * dx - moved[1] * dy) / (np.hypot(*moved) * np.hypot(dx, dy))
    assert cos > 0.98
    label = browser.find_element("id", "time").text
    assert label.startswith(f"t = {csvd['t'][-1]:.3f} s")


def test_play_advances_the_frames_and_pause_stops_them(browser, slalom_run):
    open_page(browser, slalom_run.folder / "viewer.html")
    browser.execute_script("document.getElementById('speed').value = '1'")  # 10 s run
    browser.find_element("id", "play").click()
    time.sleep(0.6)
    f1 = browser.execute_script("return wmrsim.frame")
    assert f1 > 0
    browser.find_element("id", "play").click()            # pause
    f2 = browser.execute_script("return wmrsim.frame")
    time.sleep(0.4)
    assert browser.execute_script("return wmrsim.frame") == f2
    assert not errors(browser.get_log("browser"))


def test_a_click_on_the_time_plots_moves_the_cursor_and_the_robot(browser, slalom_run):
    open_page(browser, slalom_run.folder / "viewer.html")
    browser.execute_script("document.getElementById('plots').emit('plotly_click', "
                           "{points: [{x: 5.0}]})")
    t = browser.execute_script("return wmrsim.time()")
    assert abs(t - 5.0) < 0.05 + 1e-9
    x0 = browser.execute_script("return document.getElementById('plots').layout.shapes[0].x0")
    assert x0 == t


@pytest.mark.parametrize("name", ["guide1/p3_circle", "guide1/p4_forward"])
def test_trailers_and_skid_steer_pages_open_without_errors(browser, tmp_path, name):
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    scn = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    res = run_scenario(scn, tmp_path, animation=False, html=True)
    log = open_page(browser, res.folder / "viewer.html")
    assert not errors(log), errors(log)
    names = browser.execute_script("return document.getElementById('plane').data"
                                   ".map(t => t.name)")
    if "p3" in name:
        assert {"tractor body", "trailer 1 body", "drawbars"} <= set(names)
    if "p4" in name:
        assert any(n.startswith("friction force") for n in names)


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    if _missing():
        pytest.skip(f"no browser test: {_missing()}")
    import warnings

    from wmrsim.scenario.sweep import load_sweep
    from wmrsim.scenario.sweep_run import run_sweep

    out = tmp_path_factory.mktemp("sweep")
    scn, spec = load_sweep(ROOT / "scenarios" / "sweeps" / "unicycle_motion_model.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_sweep(scn, spec, out, samples=64, chunk=64, html=True)
    return out / f"{scn.name}_sweep"


def test_sweep_page_click_shows_that_robots_run(browser, small_sweep):
    log = open_page(browser, small_sweep / "viewer.html")
    assert not errors(log), errors(log)
    with np.load(small_sweep / "trajectories.npz") as d:
        samples, names = d["samples"], [str(s) for s in d["sample_names"]]
        finals = d["finals"]
        px, py = d["x"][:, :, 0], d["x"][:, :, 1]
    for div in ("finals", "paths"):
        browser.execute_script(f"document.getElementById('{div}').emit('plotly_click', "
                               "{points: [{customdata: 7}]})")
        t0 = time.monotonic()
        while browser.execute_script("return wmrsim.selected") != 7:
            assert time.monotonic() - t0 < 10
            time.sleep(0.05)
        cells = dict(browser.execute_script(
            "return Array.from(document.querySelectorAll('#robot-info tr'))"
            ".map(r => [r.cells[0].textContent, r.cells[1].textContent])"))
        assert names
        for j, nm in enumerate(names):
            shown = float(cells[f"sampled {nm}"].split()[0])
            assert shown == pytest.approx(samples[7, j], rel=1e-5, abs=1e-12)
        sel = trace(browser, "finals", "selected robot")
        np.testing.assert_allclose([sel["x"][0], sel["y"][0]], finals[7, :2], rtol=1e-6)
        path = trace(browser, "paths", "selected robot")
        xs = np.array([v for v in path["x"] if v is not None])
        np.testing.assert_allclose(xs, px[7][np.isfinite(px[7])], rtol=1e-6, atol=1e-6)
        # its drawing moves along its own path with the slider: at the last frame, at its
        # last kept position
        browser.execute_script("wmrsim.setFrame(1e9)")
        last = np.flatnonzero(np.isfinite(px[7]))[-1]
        p = trace(browser, "robot-plane", "P")
        np.testing.assert_allclose([p["x"][0], p["y"][0]], [px[7, last], py[7, last]],
                                   rtol=1e-6, atol=1e-6)
        browser.execute_script("wmrsim.select(0)")
    assert not errors(browser.get_log("browser"))
    # the histogram menu offers every final and sampled quantity; choosing one redraws it
    opts = browser.execute_script("return Array.from(document.querySelectorAll("
                                  "'#hist-choice option')).map(o => o.textContent)")
    assert len(opts) == finals.shape[1] + len(names)
    assert opts[-1].startswith(f"sampled {names[-1]}")
    browser.execute_script("const s = document.getElementById('hist-choice');"
                           "s.value = String(s.options.length - 1);"
                           "s.dispatchEvent(new Event('change'))")
    time.sleep(0.3)
    xs = browser.execute_script("return document.getElementById('hist-plot').data[0].x")
    np.testing.assert_allclose(sorted(xs), np.sort(samples[:, -1]), rtol=1e-6)
    img = screenshot(browser, "finals")
    assert img.std() > 10


def test_a_failed_run_with_nan_samples_opens_and_stops_at_its_last_finite_pose(browser,
                                                                             tmp_path):
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import view

    t = np.linspace(0, 4, 81)
    x = np.column_stack([t, np.sin(t), np.cos(t)])
    x[60:] = np.nan
    tr = Trajectory(t=t, x=x, u=np.ones((81, 1)), derived=np.zeros((81, 0)),
                    state_names=("x", "y", "theta"), state_units=("m", "m", "rad"),
                    input_names=("v",), input_units=("m/s",), model="unicycle",
                    status="failed", message="step size too small at t = 3")
    page = view(tr).save(tmp_path / "failed.html")
    log = open_page(browser, page)
    assert not errors(log), errors(log)
    assert "failed" in browser.find_element("css selector", ".status").text
    browser.execute_script("wmrsim.setFrame(wmrsim.frames - 1)")
    assert browser.execute_script("return wmrsim.time()") == t[59]
    p = trace(browser, "plane", "pose")
    assert (p["x"][0], p["y"][0]) == (x[59, 0], x[59, 1])


def test_the_jupyter_view_runs_inside_its_sandboxed_iframe(browser, tmp_path):
    """What a notebook shows: the ``_repr_html_`` of ``wmrsim.view(traj)`` inside another
    page — the viewer runs in its iframe, with no error."""
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import view

    t = np.linspace(0, 2, 41)
    tr = Trajectory(t=t, x=np.column_stack([t, 0 * t, 0 * t]), u=np.ones((41, 1)),
                    derived=np.zeros((41, 0)), state_names=("x", "y", "theta"),
                    state_units=("m", "m", "rad"), input_names=("v",), input_units=("m/s",))
    nb = tmp_path / "notebook.html"
    nb.write_text("<!DOCTYPE html><html><body><h1>a notebook</h1>"
                  f"{view(tr)._repr_html_()}</body></html>")
    browser.get(nb.resolve().as_uri())
    browser.switch_to.frame(browser.find_element("tag name", "iframe"))
    try:
        t0 = time.monotonic()
        while not browser.execute_script("return !!(window.wmrsim && window.wmrsim.ready)"):
            assert time.monotonic() - t0 < 30, "the viewer in the iframe never became ready"
            time.sleep(0.05)
        browser.execute_script("wmrsim.setFrame(wmrsim.frames - 1)")
        assert browser.execute_script("return wmrsim.time()") == 2.0
    finally:
        browser.switch_to.default_content()
    assert not errors(browser.get_log("browser"))


def test_a_closed_loop_page_shows_the_reference_where_the_data_says(browser, tmp_path):
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import view

    t = np.linspace(0, 4, 81)
    x = np.column_stack([t, 0.2 * np.sin(t), 0.2 * np.cos(t)])
    ref = np.column_stack([t + 0.1, 0 * t, 0 * t])
    tr = Trajectory(t=t, x=x, u=np.ones((81, 1)), derived=ref,
                    state_names=("x", "y", "theta"), state_units=("m", "m", "rad"),
                    input_names=("v",), input_units=("m/s",),
                    derived_names=("ref_x", "ref_y", "ref_theta"),
                    derived_units=("m", "m", "rad"))
    log = open_page(browser, view(tr).save(tmp_path / "ref.html"))
    assert not errors(log), errors(log)
    browser.execute_script("wmrsim.setFrame(40)")
    r = trace(browser, "plane", "reference now")
    assert (r["x"][0], r["y"][0]) == (ref[40, 0], ref[40, 1])
    outline = trace(browser, "plane", "reference pose")
    assert len([v for v in outline["x"] if v is not None]) > 10
    assert "ref_theta" in browser.find_element("id", "readout").text


def test_a_page_without_a_pose_shows_its_time_plots_without_errors(browser, tmp_path):
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import view

    t = np.linspace(0, 1, 11)
    tr = Trajectory(t=t, x=np.column_stack([t, t ** 2]), u=np.zeros((11, 0)),
                    derived=np.zeros((11, 0)), state_names=("q", "p"), state_units=("m", "N"),
                    input_names=(), input_units=())
    log = open_page(browser, view(tr).save(tmp_path / "nopose.html"))
    assert not errors(log), errors(log)
    browser.execute_script("wmrsim.setFrame(5)")
    assert browser.execute_script("return wmrsim.time()") == t[5]
    ys = browser.execute_script("return document.getElementById('plots').data[1].y")
    np.testing.assert_array_equal(ys, t ** 2)


def test_full_resolution_draws_every_sample(browser, tmp_path):
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import MAX_POINTS, view

    n = 3 * MAX_POINTS + 1
    t = np.linspace(0, 10, n)
    x = np.column_stack([t, np.sin(t), 0 * t])
    tr = Trajectory(t=t, x=x, u=np.zeros((n, 0)), derived=np.zeros((n, 0)),
                    state_names=("x", "y", "theta"), state_units=("m", "m", "rad"),
                    input_names=(), input_units=())
    open_page(browser, view(tr).save(tmp_path / "long.html"))
    count = "return document.getElementById('plots').data[0].x.length"
    assert browser.execute_script(count) <= MAX_POINTS
    browser.find_element("id", "full").click()
    assert browser.execute_script(count) == n
    assert not errors(browser.get_log("browser"))


def test_the_paths_are_painted_before_plotly_and_the_preview_leaves_when_ready(browser,
                                                                                slalom_run):
    """The preview draws the run's path on a canvas before plotly's JavaScript is compiled
    (its time stamp precedes the viewer script's start) and is gone once the page is ready;
    its canvas is not blank while it is there."""
    path = slalom_run.folder / "viewer.html"
    log = open_page(browser, path)
    assert not errors(log), errors(log)
    tm = browser.execute_script("return [window.wmrsimPreview, wmrsim.timing]")
    pv, timing = tm
    assert pv["drawn_ms"] < pv["painted_ms"] <= timing["script_start_ms"] < timing["ready_ms"]
    assert timing["preview_ms"] == pv["drawn_ms"]
    assert browser.execute_script("return document.getElementById('preview')") is None
    # the preview alone: the same page with plotly's block emptied never leaves it
    html = path.read_text()
    i = html.index("<script type='text/plain' id='wmrsim-plotly'>")
    j = html.index("</script>", i)
    only = path.with_name("preview_only.html")
    only.write_text(html[:i] + "<script type='text/plain' id='wmrsim-plotly' "
                    "data-src='missing-plotly.js'>" + html[j:])
    browser.get(only.resolve().as_uri())
    t0 = time.monotonic()
    note = "return (document.getElementById('preview-note') || {}).textContent || ''"
    while "not found" not in browser.execute_script(note):
        assert time.monotonic() - t0 < 20, browser.execute_script(note)
        time.sleep(0.05)
    img = screenshot(browser, "preview-canvas")
    assert img.std() > 5                                   # the path is drawn
    assert not browser.execute_script("return !!(window.wmrsim && window.wmrsim.ready)")
    # the one error on the console: the missing file (read here, so the next test starts clean)
    assert all("missing-plotly.js" in e["message"] for e in errors(browser.get_log("browser")))


def test_a_page_with_a_shared_plotly_opens_beside_it(browser, tmp_path):
    """write_page with shared_plotly's file: the page loads the library from beside its
    folder and becomes ready without errors."""
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.viz.html import shared_plotly, view, write_page

    t = np.linspace(0, 5, 200)
    x = np.column_stack([np.cos(t), np.sin(t), t + np.pi / 2])
    tr = Trajectory(t=t, x=x, u=np.zeros((200, 0)), derived=np.zeros((200, 0)),
                    state_names=("x", "y", "theta"), state_units=("m", "m", "rad"),
                    input_names=(), input_units=())
    name = shared_plotly(tmp_path)
    (tmp_path / "run").mkdir()
    page = write_page(tmp_path / "run" / "viewer.html", view(tr).data, "../" + name)
    log = open_page(browser, page)
    assert not errors(log), errors(log)
    inline = write_page(tmp_path / "alone.html", view(tr).data)
    lib = (tmp_path / name).stat().st_size
    assert abs(page.stat().st_size + lib - inline.stat().st_size) < 1000   # no copy inside
