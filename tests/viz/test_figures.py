"""Every figure of a run reads without guessing: a title naming the scenario and the quantity,
axis labels naming quantity and unit, legends outside the data, coinciding series told apart,
zero-order-hold inputs drawn as steps, undefined figures skipped with a reason.

The fast tests draw synthetic trajectories (no physics); the slow ones simulate one bundled
scenario per model over a short span and check every figure the run would write.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz import trailers as T
from wmrsim.viz.plots import (
    Skipped,
    generic_figure,
    generic_skip_reason,
    plot_columns,
    plot_lines,
    quantity_label,
)

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
UNIT_ONLY = re.compile(r"^\s*\[[^\]]*\]\s*$")


def figure_problems(fig) -> list[str]:
    """What a reader would have to guess in ``fig`` (empty: nothing). Draws the figure."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    axes = [a for a in fig.axes if a.get_visible()]
    sup = fig._suptitle.get_text() if fig._suptitle is not None else ""
    if not sup.strip() and not any(a.get_title(loc).strip() for a in axes
                                   for loc in ("left", "center", "right")):
        out.append("no title")
    fbox = fig.bbox
    if fig._suptitle is not None:
        tb = fig._suptitle.get_window_extent(r)
        if tb.x0 < fbox.x0 - 1 or tb.x1 > fbox.x1 + 1 or tb.y1 > fbox.y1 + 1:
            out.append("title runs off the figure")
    for i, a in enumerate(axes):
        xl = a.get_xlabel().strip() or next(
            (b.get_xlabel() for b in axes if b is not a and b.get_xlabel().strip()
             and a.get_shared_x_axes().joined(a, b)), "")
        if not xl:
            out.append(f"axes {i}: no x label")
        yl = a.get_ylabel().strip()
        if not yl:
            out.append(f"axes {i}: no y label")
        elif UNIT_ONLY.match(yl):
            out.append(f"axes {i}: y label {yl!r} is only a unit")
        ylab = a.yaxis.label.get_window_extent(r)
        if ylab.x0 < fbox.x0 - 1:
            out.append(f"axes {i}: y label clipped at the left edge")
        leg = a.get_legend()
        if leg is None:
            continue
        lb = leg.get_window_extent(r)
        if lb.x0 < fbox.x0 - 1 or lb.x1 > fbox.x1 + 1 or lb.y0 < fbox.y0 - 1 \
                or lb.y1 > fbox.y1 + 1:
            out.append(f"axes {i}: legend runs off the figure")
        for j, b in enumerate(axes):
            if lb.overlaps(b.bbox):
                out.append(f"axes {i}: legend covers the data area of axes {j}")
    return out


def traj_of(t, states: dict, units: dict, inputs: dict | None = None, derived=None,
            model="test", status="success") -> Trajectory:
    inputs, derived = inputs or {}, derived or {}
    n = len(t)

    def block(d):
        if not d:
            return np.zeros((n, 0))
        return np.column_stack([np.broadcast_to(np.asarray(v, float), (n,)) for v in d.values()])

    return Trajectory(
        t=np.asarray(t, float), x=block(states), u=block(inputs), derived=block(derived),
        state_names=tuple(states), state_units=tuple(units[k] for k in states),
        input_names=tuple(inputs), input_units=tuple(units[k] for k in inputs),
        derived_names=tuple(derived), derived_units=tuple(units[k] for k in derived),
        model=model, status=status)


@pytest.fixture(scope="module")
def run_traj():
    """A unicycle-like run: x, y, theta; inputs v (constant) and omega (a zero-order hold
    switching at t = 1 and 2.5 — between the samples); derived copies, one identical to x."""
    t = np.linspace(0.0, 4.0, 9)          # samples every 0.5 s: the switches fall between
    om = np.where(t < 1.0, 0.8, np.where(t < 2.5, -0.8, 0.8))
    return traj_of(t, {"x": 0.5 * t, "y": 0.1 * t**2, "theta": 0.2 * t},
                   {"x": "m", "y": "m", "theta": "rad", "v": "m/s", "omega": "rad/s",
                    "x_copy": "m", "speed": "m/s"},
                   inputs={"v": 0.5 + 0 * t, "omega": om},
                   derived={"x_copy": 0.5 * t, "speed": np.hypot(0.5, 0.2 * t)})


OMEGA_TABLE = (np.array([0.0, 1.0, 2.5]), np.array([0.8, -0.8, 0.8]))


def generic_figures(traj):
    t = traj.t
    pose = np.column_stack([traj["x"], traj["y"], traj["theta"]])
    speeds = (t, np.column_stack([np.ones(t.size), np.ones(t.size), 2 + np.sin(t)])[:-1],
              ["L", "R", "F"])
    out = {}
    for kind in ("path", "states", "inputs", "derived", "poses", "wheel_speeds"):
        out[kind] = generic_figure(kind, traj, None, None, pose, speeds, title="demo",
                                   steps={"omega": OMEGA_TABLE})
    return out


# -- every figure is readable -------------------------------------------------------------------
def test_generic_figures_are_titled_labelled_and_uncovered(run_traj):
    figs = generic_figures(run_traj)
    quantity = {"path": "path", "states": "states", "inputs": "inputs",
                "derived": "derived quantities", "poses": "requested poses",
                "wheel_speeds": "wheel speeds"}
    for kind, fig in figs.items():
        assert fig._suptitle.get_text() == f"demo — {quantity[kind]}"
        assert figure_problems(fig) == [], kind


def chain_traj(v: float, n_t: int = 41, t_end: float = 4.0) -> Trajectory:
    """A straight tractor + 2 trailers chain along x at speed v (L = 0.66, Lh = 0.2 m):
    forward, the trailers follow the tractor's path; reversing, they lead it."""
    t = np.linspace(0.0, t_end, n_t)
    x0 = v * t
    st, units = {}, {}
    for i in range(3):
        st[f"x_{i}"], st[f"y_{i}"], st[f"theta_{i}"] = x0 - 0.86 * i, 0 * t, 0 * t
        units.update({f"x_{i}": "m", f"y_{i}": "m", f"theta_{i}": "rad"})
    for i in (1, 2):
        st[f"beta_{i}"], st[f"xh_{i}"], st[f"yh_{i}"] = 0 * t, x0 - 0.86 * (i - 1) - 0.2, 0 * t
        units.update({f"beta_{i}": "rad", f"xh_{i}": "m", f"yh_{i}": "m"})
    units.update(omega_0="rad/s", v_0="m/s")
    return traj_of(t, st, units, inputs={"omega_0": 0 * t, "v_0": v + 0 * t}, model="trailers")


@pytest.fixture(scope="module")
def trailers_setup():
    """The trailers model and parameters of p3_reverse_jackknife (loaded, not simulated)."""
    from wmrsim.scenario.load import load_scenario

    return load_scenario(SCENARIOS / "guide1" / "p3_reverse_jackknife.toml")


def test_trailer_figures_are_titled_labelled_and_uncovered(trailers_setup):
    scn = trailers_setup
    traj = chain_traj(0.3)
    for name, fn in (("axle-midpoint paths", T.figure_segment_paths),
                     ("joint angles", T.figure_joint_angles),
                     ("off-tracking", T.figure_offtracking)):
        fig = fn(traj, scn.model, scn.params, title="chain", look=scn.look)
        assert fig._suptitle.get_text() == f"chain — {name}"
        assert figure_problems(fig) == [], name


def test_the_checker_catches_a_legend_on_the_data_and_a_unit_only_label(run_traj):
    fig = plot_columns(run_traj, ["x", "y"], title="demo")
    ax = fig.axes[0]
    assert figure_problems(fig) == []
    ax.legend(loc="upper left")                 # inside the axes, over the curves
    ax.set_ylabel("[m]")
    problems = figure_problems(fig)
    assert any("legend covers" in p for p in problems)
    assert any("only a unit" in p for p in problems)


def test_y_labels_name_the_quantity():
    assert quantity_label(["x", "y"], "m") == "x, y [m]"
    assert quantity_label(["a"], "") == "a [–]"
    assert quantity_label([f"phi_dot_{i}" for i in range(5)], "rad/s") == \
        "angular rate (5) [rad/s]"
    assert quantity_label(["q1", "q2", "q3", "q4"], "furlong") == "value (4) [furlong]"
    assert quantity_label(["F_x_1"], "N", "longitudinal force") == "longitudinal force [N]"


# -- coinciding series, steps -------------------------------------------------------------------
def test_identical_series_get_distinct_styles_and_say_so(run_traj):
    fig = generic_figure("derived", run_traj, title="demo")
    ax = fig.axes[0]        # [m]: x_copy alone (the x it copies is in the states figure)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["x_copy"]
    from wmrsim.viz.plots import new_figure

    _, ax = new_figure()
    t = np.linspace(0, 1, 5)
    labels = plot_lines(ax, t, [("a", t), ("b", t.copy()), ("c", t + 1e-13), ("d", 2 * t)])
    assert labels == ["a", "b (identical to a)", "c (within 1e-9 of a)", "d"]
    styles = [ln.get_linestyle() for ln in ax.lines]
    assert styles[0] == "-" and styles[3] == "-"
    assert len({styles[0], styles[1], styles[2]}) == 3   # each copy visible over the first


def test_nan_tails_do_not_hide_an_overlap():
    from wmrsim.viz.plots import new_figure

    _, ax = new_figure()
    t = np.arange(4.0)
    a = np.array([np.nan, 0.0, 0.0, 0.0])
    b = np.array([np.nan, np.nan, 0.0, 0.0])
    assert plot_lines(ax, t, [("trailer 1", a), ("trailer 2", b)])[1] == \
        "trailer 2 (identical to trailer 1)"


def test_zero_order_hold_input_is_drawn_on_its_breakpoints(run_traj):
    fig = generic_figure("inputs", run_traj, title="demo", steps={"omega": OMEGA_TABLE})
    line = next(ln for a in fig.axes for ln in a.lines if ln.get_label() == "omega")
    assert line.get_drawstyle() == "steps-post"
    x, y = line.get_data()
    # the switches at 1 s and 2.5 s, not at the samples around them (0.5/1.5, 2/3 s)
    np.testing.assert_array_equal(x, [0.0, 1.0, 2.5, 4.0])
    np.testing.assert_array_equal(y, [0.8, -0.8, 0.8, 0.8])
    # without the table, the same input joins its samples (ramps)
    fig2 = generic_figure("inputs", run_traj, title="demo")
    line2 = next(ln for a in fig2.axes for ln in a.lines if ln.get_label() == "omega")
    assert line2.get_drawstyle() == "default" and line2.get_data()[0].size == run_traj.t.size


def test_a_table_starting_after_the_run_holds_its_first_value():
    from wmrsim.viz.plots import new_figure

    _, ax = new_figure()
    t = np.linspace(0.0, 2.0, 5)
    plot_lines(ax, t, [("u", np.ones(5))], steps={"u": (np.array([0.5, 3.0]),
                                                        np.array([1.0, 7.0]))})
    x, y = ax.lines[0].get_data()
    np.testing.assert_array_equal(x, [0.0, 0.5, 2.0])   # the row at 3 s is after the run
    np.testing.assert_array_equal(y, [1.0, 1.0, 1.0])


# -- undefined figures ----------------------------------------------------------------------------
def test_reversing_offtracking_is_skipped_with_the_reason(trailers_setup):
    scn = trailers_setup
    out = T.figure_offtracking(chain_traj(-0.3), scn.model, scn.params, title="rev",
                               look=scn.look)
    assert isinstance(out, Skipped)
    assert "reversing" in out.reason and "v_0 < 0" in out.reason
    fwd = T.figure_offtracking(chain_traj(0.3), scn.model, scn.params, title="fwd",
                               look=scn.look)
    assert not isinstance(fwd, Skipped)
    # undefined at the start (trailers not yet on the tractor's path): said in the figure
    assert "not drawn where undefined" in fwd.axes[0].get_title(loc="left")


def test_run_writes_no_offtracking_png_and_says_why(trailers_setup, tmp_path):
    from wmrsim.scenario.run import _write_plots

    files, skipped = [], {}
    _write_plots(trailers_setup, chain_traj(-0.3), tmp_path, files, None, skipped=skipped)
    assert set(skipped) == {"offtracking"} and "reversing" in skipped["offtracking"]
    assert not (tmp_path / "offtracking.png").exists()
    assert sorted(f.name for f in files) == sorted(p.name for p in tmp_path.glob("*.png"))
    assert {f.stem for f in files} == set(trailers_setup.plots) - {"offtracking"}


def test_empty_generic_plots_have_a_reason(run_traj):
    bare = traj_of(run_traj.t, {"x": run_traj["x"]}, {"x": "m"})
    assert "no derived quantities" in generic_skip_reason("derived", bare)
    assert "no inputs" in generic_skip_reason("inputs", bare)
    assert generic_skip_reason("states", bare) is None
    assert "[path]" in generic_skip_reason("wheel_speeds", bare)
    with pytest.raises(InputError, match="not drawn"):
        generic_figure("derived", bare, title="bare")


# -- every figure of a real run, one scenario per model --------------------------------------------
PER_MODEL = ("examples/unicycle_slalom", "guide1/p1_tricycle", "guide1/p2_omni5_line",
             "guide1/p3_reverse_jackknife", "guide1/p4_forward", "guide1/p4_tire_slip")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("name", PER_MODEL)
def test_every_figure_of_a_run_needs_no_guessing(name):
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import figures

    scn = load_scenario(SCENARIOS / f"{name}.toml")
    traj = scn.simulate(t_end=scn.t_span[0] + 1.0)
    figs = figures(scn, traj)
    assert set(figs) == set(scn.plots)
    for kind, fig in figs.items():
        if isinstance(fig, Skipped):
            assert kind == "offtracking" and "reversing" in fig.reason
            continue
        sup = fig._suptitle.get_text()
        assert sup.startswith(f"{scn.name} — "), kind
        assert figure_problems(fig) == [], kind
    if name.endswith("reverse_jackknife"):
        assert isinstance(figs["offtracking"], Skipped)
