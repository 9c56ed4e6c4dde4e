"""wmrsim.inputs.paths: path generators, headings, validation and CSV files."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from wmrsim.angles import wrap_angle
from wmrsim.errors import InputError
from wmrsim.inputs.paths import (
    Heading,
    PosePath,
    circle,
    line,
    load_path_csv,
    path_from_dict,
    polyline,
)
from wmrsim.kinematics.robot import robot_from_dict

R_BODY, R_WHEEL, N_WHEELS = 0.2, 0.04, 5
ALPHAS = 2 * np.pi * np.arange(N_WHEELS) / N_WHEELS


@pytest.fixture(scope="module")
def omni():
    """Guide 1's 5-wheel omni robot: Swedish wheels γ = 0, α_i = 2π(i−1)/5, l = R = 0.2 m."""
    return robot_from_dict({"name": "omni5", "parameters": {"R": R_BODY, "r": R_WHEEL},
                            "wheels": [{"name": str(i + 1), "type": "swedish",
                                        "alpha": f"2*pi*{i}/5", "beta": 0, "l": "R", "r": "r",
                                        "gamma": 0} for i in range(N_WHEELS)]})


@pytest.fixture(scope="module")
def diff():
    """Differential drive (docs/physics.md §1.4), half axle 0.25 m, r = 0.1 m, plus a castor."""
    return robot_from_dict({"wheels": [
        {"name": "R", "type": "fixed", "alpha": "-pi/2", "beta": "pi", "l": 0.25, "r": 0.1},
        {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": 0.25, "r": 0.1},
        {"name": "c", "type": "castor", "alpha": "pi", "l": 0.3, "r": 0.05, "d": 0.05}]})


def guide1_path() -> PosePath:
    """Guide 1 problem 2: line (0,0) → (2,0) in 20 points, θ: 0 → 2π, t_s = 0.5 s."""
    return line((0, 0), (2, 0), n=20, ts=0.5, heading={"spin": [0, "2*pi"]})


def closed_form_J() -> np.ndarray:
    """docs/physics.md §1.4: J = r (2/N) [sin α_i; −cos α_i; −1/(2R)] (3 × 5)."""
    return R_WHEEL * (2 / N_WHEELS) * np.vstack(
        [np.sin(ALPHAS), -np.cos(ALPHAS), -np.ones(N_WHEELS) / (2 * R_BODY)])


def R_T(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- generators ------------------------------------------------------------------------------
def test_guide1_line_endpoints_counts_and_spin():
    p = guide1_path()
    assert p.n == 20 and p.pose.shape == (20, 3)
    np.testing.assert_allclose(p.t, 0.5 * np.arange(20), rtol=0, atol=0)
    np.testing.assert_allclose(p.pose[0], [0, 0, 0], atol=0)
    np.testing.assert_allclose(p.pose[-1], [2, 0, 2 * np.pi], atol=1e-15)
    np.testing.assert_allclose(np.diff(p.x), 2 / 19, atol=1e-15)
    np.testing.assert_allclose(np.diff(p.theta), 2 * np.pi / 19, atol=1e-15)
    assert np.all(p.y == 0)


def test_line_spacing_and_headings():
    p = line((1, 1), (4, 5), spacing=1.0, ts=0.1, heading="tangent", t0=2.0)
    assert p.n == 6  # L = 5 m
    np.testing.assert_allclose(np.hypot(np.diff(p.x), np.diff(p.y)), 1.0, atol=1e-14)
    np.testing.assert_allclose(p.theta, math.atan2(4, 3), atol=0)
    np.testing.assert_allclose(p.t, 2.0 + 0.1 * np.arange(6), atol=1e-15)
    q = line((0, 0), (1, 0), spacing=0.3, ts=1.0, heading="pi/3")
    assert q.n == 5 and np.all(np.diff(q.x) <= 0.3)
    np.testing.assert_allclose(q.theta, np.pi / 3, atol=0)
    s = line((0, 0), (0, 1), 3, 1.0, heading={"tangent": "pi/2"})
    np.testing.assert_allclose(s.theta, np.pi, atol=1e-15)
    with pytest.raises(InputError, match="heading"):
        line((0, 0), (0, 0), 3, 1.0, heading="tangent")
    with pytest.raises(InputError, match="exactly one of n"):
        line((0, 0), (1, 0), 3, 1.0, spacing=0.1)


def test_circle_points_and_unwrapped_tangent():
    c = circle((1.0, -2.0), 0.5, n=41, ts=0.25, start_angle=0.3, sweep=4 * np.pi)
    phi = 0.3 + 4 * np.pi * np.linspace(0, 1, 41)
    np.testing.assert_allclose(np.hypot(c.x - 1.0, c.y + 2.0), 0.5, atol=1e-15)
    np.testing.assert_allclose(c.pose[0, :2], [1 + 0.5 * np.cos(0.3), -2 + 0.5 * np.sin(0.3)])
    # tangent heading: continuous (no 2π jumps), growing through 2 turns
    np.testing.assert_allclose(c.theta, phi + np.pi / 2, atol=1e-13)
    np.testing.assert_allclose(np.diff(c.theta), 4 * np.pi / 40, atol=1e-13)
    # it is the direction of motion: chord direction at the midpoint heading
    chord = np.arctan2(np.diff(c.y), np.diff(c.x))
    np.testing.assert_allclose(wrap_angle(chord - (c.theta[:-1] + c.theta[1:]) / 2), 0,
                               atol=1e-12)
    cw = circle((0, 0), 1.0, n=5, ts=1.0, sweep=-np.pi)
    np.testing.assert_allclose(cw.theta, -np.linspace(0, np.pi, 5) - np.pi / 2, atol=1e-15)
    np.testing.assert_allclose(cw.pose[-1, :2], [-1, 0], atol=1e-15)
    sp = circle((0, 0), 2.0, spacing=0.1, ts=1.0, sweep=np.pi / 2)
    assert sp.n == math.ceil(np.pi / 0.1) + 1
    with pytest.raises(InputError, match="radius"):
        circle((0, 0), -1.0, 5, 1.0)
    with pytest.raises(InputError, match="sweep"):
        circle((0, 0), 1.0, 5, 1.0, sweep=0)


def test_polyline_arc_length_spacing_and_corner_heading():
    p = polyline([(0, 0), (1, 0), (1, 0), (1, 2)], n=7, ts=0.5)  # repeated point dropped
    np.testing.assert_allclose(p.pose[:, :2], [[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1],
                                               [1, 1.5], [1, 2]], atol=1e-15)
    np.testing.assert_allclose(p.theta, [0, 0, np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2,
                                         np.pi / 2], atol=1e-15)
    # arc-length spacing across a corner: the path length between samples is constant
    q = polyline([(0, 0), (0.7, 0), (0.7, 0.9)], n=9, ts=1.0, heading=0.0)
    s = np.where(q.y == 0, q.x, 0.7 + q.y)
    np.testing.assert_allclose(np.diff(s), 1.6 / 8, atol=1e-15)
    # tangent is unwrapped around a square traversed twice
    sq = [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0), (1, 0), (1, 1), (0, 1), (0, 0)]
    r = polyline(sq, spacing=0.5, ts=1.0)
    assert r.n == 17 and np.all(np.diff(r.theta) >= 0) and r.theta[-1] == pytest.approx(
        3 * np.pi / 2 + 2 * np.pi)
    t = polyline([(0, 0), (1, 1)], n=3, ts=1.0, heading=("spin", 0, "pi"))
    np.testing.assert_allclose(t.theta, [0, np.pi / 2, np.pi])
    with pytest.raises(InputError, match="points"):
        polyline([(0, 0), (0, 0)], n=3, ts=1.0)
    with pytest.raises(InputError, match=r"points\[1\]"):
        polyline([(0, 0), (1, "x")], n=3, ts=1.0)


def test_heading_specs():
    assert Heading.parse(0.3) == Heading("fixed", 0.3)
    assert Heading.parse({"fixed": "pi/2"}) == Heading("fixed", np.pi / 2)
    assert Heading.parse("tangent") == Heading("tangent")
    assert Heading.parse(("tangent", 0.1)) == Heading("tangent", 0.1)
    assert Heading.parse({"spin": [0, "2*pi"]}) == Heading("spin", 0.0, 2 * np.pi)
    assert Heading.parse(("spin", 1, 2)) == Heading("spin", 1.0, 2.0)
    with pytest.raises(InputError, match=r"heading.*did you mean 'tangent'"):
        Heading.parse("tangnet")
    with pytest.raises(InputError, match=r"scenario: path.heading.*unknown heading 'spinn'"):
        Heading.parse({"spinn": [0, 1]}, "scenario: path.heading")
    with pytest.raises(InputError, match=r"heading.spin"):
        Heading.parse({"spin": 3.0})
    with pytest.raises(InputError, match=r"heading.fixed"):
        Heading.parse({"fixed": "two"})
    with pytest.raises(InputError, match="heading"):
        Heading.parse({"fixed": 1, "spin": [0, 1]})
    with pytest.raises(InputError, match="heading"):
        Heading.parse(None)
    with pytest.raises(InputError, match="heading"):
        line((0, 0), (1, 0), 3, 1.0, heading=float("nan"))


def test_path_from_dict():
    p = path_from_dict({"type": "line", "start": [0, 0], "end": [2, 0], "n": 20, "ts": 0.5,
                        "heading": {"spin": [0, "2*pi"]}})
    np.testing.assert_array_equal(p.pose, guide1_path().pose)
    c = path_from_dict({"type": "circle", "center": [0, 0], "radius": 1, "n": 9, "ts": 1,
                        "sweep": "pi"})
    np.testing.assert_allclose(c.pose[-1, :2], [-1, 0], atol=1e-15)
    with pytest.raises(InputError, match=r"s.toml: path: unknown key 'radus'.*'radius'"):
        path_from_dict({"type": "circle", "center": [0, 0], "radus": 1, "n": 9, "ts": 1},
                       "s.toml: path")
    with pytest.raises(InputError, match=r"path: missing key 'ts'"):
        path_from_dict({"type": "line", "start": [0, 0], "end": [1, 0], "n": 3})
    with pytest.raises(InputError, match=r"path.type.*'circle'"):
        path_from_dict({"type": "circel", "ts": 1})
    with pytest.raises(InputError, match=r"path.n:"):
        path_from_dict({"type": "line", "start": [0, 0], "end": [1, 0], "n": 1, "ts": 1})
    with pytest.raises(InputError, match=r"path.heading"):
        path_from_dict({"type": "line", "start": [0, 0], "end": [1, 0], "n": 3, "ts": 1,
                        "heading": "sideways"})


# -- PosePath validation ---------------------------------------------------------------------
def test_posepath_validation_names_the_argument():
    with pytest.raises(InputError, match=r"^t: .*strictly increasing"):
        PosePath([0.0, 1.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(InputError, match=r"^t: .*finite"):
        PosePath([0.0, np.nan], np.zeros((2, 3)))
    with pytest.raises(InputError, match=r"^pose: pose\[1\].*finite"):
        PosePath([0.0, 1.0], [[0, 0, 0], [0, np.nan, 0]])
    with pytest.raises(InputError, match=r"^t: .*at least 2"):
        PosePath([0.0], np.zeros((1, 3)))
    with pytest.raises(InputError, match=r"^pose: .*shape"):
        PosePath([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(InputError, match=r"^n: .*at least 2"):
        line((0, 0), (1, 0), 1, 1.0)
    with pytest.raises(InputError, match=r"^ts: "):
        line((0, 0), (1, 0), 3, 0.0)
    p = PosePath([0.0, 1.0], np.zeros((2, 3)))
    with pytest.raises(ValueError):
        p.pose[0, 0] = 1.0  # read-only


# -- CSV -------------------------------------------------------------------------------------
def test_csv_round_trip(tmp_path):
    p = circle((0.1, 0.2), 0.7, n=13, ts=0.3, sweep=5.0, t0=1.0)
    f = tmp_path / "path.csv"
    p.to_csv(f)
    assert f.read_text().splitlines()[0] == "t,x,y,theta"
    q = load_path_csv(f)
    np.testing.assert_array_equal(q.t, p.t)
    np.testing.assert_array_equal(q.pose, p.pose)
    g = tmp_path / "xyz.csv"
    g.write_text("# a comment\nx, y, theta\n0,0,0\n\n1,0,0.5\n2,1,1\n")
    r = load_path_csv(g, ts=0.5, t0=2.0)
    np.testing.assert_allclose(r.t, [2.0, 2.5, 3.0])
    np.testing.assert_allclose(r.pose, [[0, 0, 0], [1, 0, 0.5], [2, 1, 1]])


@pytest.mark.parametrize("text, kw, pattern", [
    ("t,x,y,theta\n0,0,0,0\n1,0,abc,0\n", {}, r"line 3, column 3 \(y\).*'abc'"),
    ("t,x,y,theta\n0,0,0,0\n1,0,0,nan\n", {}, r"line 3, column 4 \(theta\)"),
    ("t,x,y,theta\n0,0,0,0\n1,0,0,0\n1,1,0,0\n", {}, r"line 4, column 1 \(t\).*increasing"),
    ("t,x,y,heading\n0,0,0,0\n", {}, r"line 1, column 4.*unknown column 'heading'"),
    ("t,x,x,theta\n0,0,0,0\n", {}, r"line 1, column 3.*repeated column"),
    ("t,x,y\n0,0,0\n1,1,1\n", {}, r"line 1: missing column\(s\) theta"),
    ("t,x,y,theta\n0,0,0,0\n1,0,0\n", {}, r"line 3: 3 values; expected 4"),
    ("x,y,theta\n0,0,0\n1,0,0\n", {}, r"no t column; give the sample interval ts"),
    ("t,x,y,theta\n0,0,0,0\n1,0,0,0\n", {"ts": 0.5}, r"has a t column; do not also give ts"),
    ("t,x,y,theta\n0,0,0,0\n", {}, r"1 data row\(s\)"),
    ("", {}, r"empty file"),
])
def test_csv_errors_name_file_line_column(tmp_path, text, kw, pattern):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=pattern) as e:
        load_path_csv(f, **kw)
    assert str(f) in str(e.value)


def test_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_path_csv(tmp_path / "nope.csv")


def test_import_is_light():
    code = ("import sys, wmrsim.inputs.paths; "
            "print('interpax' in sys.modules, 'scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]


# -- limits (docs/scenarios.md, "Limits"): checked before anything is allocated ---------------
@pytest.mark.parametrize(("data", "where", "fragment"), [
    ({"n": 9223372036854775808}, "path.n", "at most 100000 points"),
    ({"n": 100_001}, "path.n", "at most 100000 points"),
    ({"n": 3e6}, "path.n", "integer number of points"),
    ({"spacing": 1e-9}, "path.spacing", "2e+09 points"),
    ({"spacing": 1e-300}, "path.spacing", "at most 100000 points"),
    ({"n": 20, "ts": 1e-300}, "path.ts", "at least 1e-06 s"),
    ({"n": 20, "type": {"a": 1}}, "path.type", "expected one of line, circle, polyline"),
    ({"n": 20, "type": [1]}, "path.type", "expected one of"),
])
def test_path_sizes_are_bounded(data, where, fragment):
    d = {"type": "line", "start": [0, 0], "end": [2, 0], "ts": 0.5, **data}
    with pytest.raises(InputError) as e:
        path_from_dict(d)
    assert e.value.where == where and fragment in str(e.value)


def test_a_polyline_of_too_many_points_is_refused_before_reading_them():
    with pytest.raises(InputError, match=r"^points: got 100001 points; at most 100000"):
        polyline([[0, 0]] * 100_001, n=2)


def test_csv_cell_over_the_csv_field_limit_and_special_files(tmp_path):
    f = tmp_path / "big.csv"
    f.write_text("x,y,theta\n" + "1" * 200_000 + ",0,0\n1,0,0\n")
    with pytest.raises(InputError, match=r"big\.csv: line 2: not a CSV row"):
        load_path_csv(f, ts=1.0)
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    for p in (fifo, "/dev/zero", tmp_path):
        with pytest.raises(InputError, match=r"is (not a regular file|a folder)"):
            load_path_csv(p, ts=1.0)
