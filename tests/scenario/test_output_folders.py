"""Self-describing run folders (issue 27): a folder holds what its viewer and its exports need,
so that `view` and `export` of the folder moved elsewhere, its scenario file deleted and the
current folder changed, give what they gave beside the scenario.

The oracle of each export is the export of the same folder with the robot's drawing, steering
columns and requested path handed in from the live scenario (what `wmrsim export` took from the
scenario file before the folders described themselves); the oracle of the page is
:func:`~wmrsim.scenario.viewer.run_page` of the live scenario. Two bundled scenarios with
wheels: a closed loop on a wheel table (its reference in the columns) and a path scenario of an
omni robot (its requested path).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from wmrsim import cli
from wmrsim.errors import InputError

pytest.importorskip("mcap")
pytest.importorskip("rosbags")
pytest.importorskip("h5netcdf")

ROOT = Path(__file__).resolve().parents[2]
CASES = {"agv_wheel_table_kanayama": ("control/agv_wheel_table_kanayama.toml",
                                      "robots/agv_diffdrive.toml"),
         "p2_omni5_line": ("guide1/p2_omni5_line.toml", "robots/omni5.toml")}
FORMATS = {"mcap": "x.mcap", "rosbag2": "bag", "netcdf": "x.nc"}


def files_of(p: Path) -> dict:
    """A file's bytes, or a folder's files' bytes by relative name."""
    if p.is_file():
        return {"": p.read_bytes()}
    return {str(q.relative_to(p)): q.read_bytes() for q in sorted(p.rglob("*")) if q.is_file()}


def same(a, b) -> bool:
    """Page data equal: dicts, lists, arrays element for element."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    return a == b


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each case run from a copy of its scenario and robot files, exported with the live
    scenario's extras, viewed from the live scenario; then the folder moved away, the copy of
    the scenario deleted. Returns name → (moved folder, exports before, page before, work)."""
    from wmrsim.export import export_folder
    from wmrsim.export.folder import read_run
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import drawing, run_scenario
    from wmrsim.scenario.viewer import run_page

    base = tmp_path_factory.mktemp("folders")
    out = {}
    for name, (scn_file, robot_file) in CASES.items():
        src = base / "src" / name
        for rel in (scn_file, robot_file):
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / "scenarios" / rel, src / rel)
        scn = load_scenario(src / scn_file)
        res = run_scenario(dataclasses.replace(scn, plots=()), base / "out" / name,
                           animation=False)
        assert res.ok, res.trajectory.message
        extras = {"drawing": drawing(scn), "steer_columns": tuple(scn.model.steer_columns)
                  or None}
        if scn.path is not None:
            extras["reference"] = (scn.path.t, scn.path.pose)
        before = {}
        for to, fname in FORMATS.items():
            target = base / "before" / name / fname
            target.parent.mkdir(parents=True, exist_ok=True)
            export_folder(res.folder, to, target, **(extras if to != "netcdf" else {}))
            before[to] = files_of(target)
        page = run_page(scn, read_run(res.folder)[0])
        moved = base / "shared-drive" / "moved" / name
        moved.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(res.folder), str(moved))
        out[name] = (moved, before, page, base)
    shutil.rmtree(base / "src")                   # the scenario and robot files are gone
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_moved_folder_exports_what_it_did_beside_its_scenario(runs, name, tmp_path,
                                                                 monkeypatch, capsys):
    """Moved, the scenario deleted, run from another folder: every format's file is the one
    the live scenario's drawing and path gave, byte for byte; the MCAP has the robot's wheel
    frames (and the requested path of a path scenario), and no note says anything is
    missing."""
    from wmrsim.export import export_folder

    moved, before, _, _ = runs[name]
    monkeypatch.chdir(tmp_path)
    for to, fname in FORMATS.items():
        target = tmp_path / "after" / name / fname
        target.parent.mkdir(parents=True, exist_ok=True)
        rep = export_folder(moved, to, target)
        assert rep["notes"] == [], rep["notes"]
        assert files_of(target) == before[to], to
        if to == "mcap":
            meta = json.loads((moved / "meta.json").read_text())
            wheels = {f"wheel_{w['name']}" for w in meta["drawing"]["geometry"]["wheels"]}
            assert wheels and wheels <= set(rep["frames"])
            assert "/reference" in rep["messages"]           # requested path or reference
            assert ("/reference_pose" in rep["messages"]) == (name != "p2_omni5_line")
    # the command line: the same file
    out = tmp_path / "cli.mcap"
    assert cli.main(["export", str(moved), "--to", "mcap", "--out", str(out), "-q"]) == 0
    assert files_of(out) == before["mcap"]


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_moved_folder_views_as_the_run_drew_it(runs, name, tmp_path, monkeypatch):
    """The page of the moved folder is the live scenario's page (the robot's own body and
    wheels, the planned path), from the folder's copy of the scenario; `view` writes it."""
    from wmrsim.scenario.viewer import run_folder_page, view_folder

    moved, _, page, _ = runs[name]
    monkeypatch.chdir(tmp_path)
    got = run_folder_page(moved)
    assert same(got, page)
    assert not any("disc" in n for n in got["notes"])
    kinds = {ly["name"] for ly in got["layers"]}
    assert ("swedish wheels" in kinds) == (name == "p2_omni5_line")
    assert (got["planned"] is not None) == (name == "p2_omni5_line")
    assert view_folder(moved, tmp_path / "v.html").stat().st_size > 0


def strip_to_old(folder: Path, dest: Path, groups: bool = True) -> Path:
    """A copy of ``folder`` as an earlier wmrsim wrote it: no drawing, no copies, no pose,
    steering or planned path in meta.json (and no column_groups unless ``groups``)."""
    shutil.copytree(folder, dest)
    shutil.rmtree(dest / "scenario")
    meta = json.loads((dest / "meta.json").read_text())
    for k in ("drawing", "planned_path", "pose_columns", "steer_columns") + (
            () if groups else ("column_groups",)):
        meta.pop(k, None)
    for k in ("copy", "files"):
        meta["scenario"].pop(k, None)
    meta["files"].remove("scenario")
    (dest / "meta.json").write_text(json.dumps(meta))
    return dest


@pytest.mark.parametrize("groups", [True, False])
def test_an_earlier_wmrsims_folder_works_and_says_what_is_missing(runs, tmp_path, monkeypatch,
                                                                  capsys, groups):
    """Without the new data and without its scenario file: the page shows the data with the
    robot as a generic disc and says so; the export has the robot's pose but no wheel frames
    and says why; without column_groups, every column is a state, said too."""
    from wmrsim.export import export_folder
    from wmrsim.scenario.viewer import run_folder_page

    moved = runs["agv_wheel_table_kanayama"][0]
    old = strip_to_old(moved, tmp_path / "old", groups)
    monkeypatch.chdir(tmp_path)
    page = run_folder_page(old)
    words = " ".join(page["notes"])
    assert "earlier wmrsim" in words and "was not found" in words and "generic disc" in words
    assert {"body", "heading"} <= {ly["name"] for ly in page["layers"]}
    rep = export_folder(old, "mcap", tmp_path / "old.mcap")
    assert not any(f.startswith("wheel_") for f in rep["frames"]) and "base_link" in rep["frames"]
    notes = " ".join(rep["notes"])
    assert "no wheel frames" in notes and "earlier wmrsim" in notes
    assert ("every column is taken as a state" in notes) == (not groups)
    assert cli.main(["export", str(old), "--to", "mcap", "--out", str(tmp_path / "c.mcap")]) == 0
    assert "no wheel frames" in capsys.readouterr().out


def test_an_earlier_wmrsims_folder_beside_its_scenario_still_gets_it(tmp_path, monkeypatch,
                                                                   capsys):
    """An earlier folder whose scenario file is where the run was started from (relative
    name): the viewer and the export still take the robot from it, and the page says so."""
    from wmrsim.scenario.viewer import run_folder_page

    monkeypatch.chdir(ROOT)
    rel = "scenarios/control/agv_wheel_table_kanayama.toml"
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    scn = load_scenario(rel)
    res = run_scenario(dataclasses.replace(scn, plots=()), tmp_path / "o", animation=False)
    old = strip_to_old(res.folder, tmp_path / "old")
    page = run_folder_page(old)
    assert any("as it reads now" in n for n in page["notes"])
    assert "castor wheels" in {ly["name"] for ly in page["layers"]}
    assert cli.main(["export", str(old), "--to", "mcap", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert any(f.startswith("wheel_") for f in rep["frames"]) and rep["notes"] == []


def test_a_copy_turned_into_a_link_or_pointing_outside_is_not_loaded(runs, tmp_path,
                                                                    monkeypatch):
    """The scenario copy a symbolic link, or edited to name a robot file outside the folder:
    neither is read; the page is drawn from meta.json's data (the robot's own geometry, not a
    disc) and says why."""
    from wmrsim.scenario.viewer import run_folder_page

    moved, _, page, _ = runs["agv_wheel_table_kanayama"]
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "linked"
    shutil.copytree(moved, f)
    copy = f / json.loads((f / "meta.json").read_text())["scenario"]["copy"]
    outside = tmp_path / "outside.toml"
    shutil.copy(copy, outside)
    copy.unlink()
    os.symlink(outside, copy)
    got = run_folder_page(f)
    assert any("symbolic link" in n for n in got["notes"])
    assert not any("disc" in n for n in got["notes"])
    assert [ly["name"] for ly in got["layers"]] == [ly["name"] for ly in page["layers"]]
    assert same(got["layers"], page["layers"])       # the same robot, from the data

    g = tmp_path / "pointing"
    shutil.copytree(moved, g)
    copy = g / json.loads((g / "meta.json").read_text())["scenario"]["copy"]
    robot = tmp_path / "robot.toml"
    shutil.copy(ROOT / "scenarios/robots/agv_diffdrive.toml", robot)
    copy.write_text(copy.read_text().replace('"../robots/agv_diffdrive.toml"', f'"{robot}"'))
    got = run_folder_page(g)
    assert any("not one of the folder's copies" in n for n in got["notes"])
    assert same(got["layers"], page["layers"])


@pytest.mark.parametrize("edit, where", [
    (lambda m: m["drawing"]["geometry"].update(body="square"), "drawing.geometry: body"),
    (lambda m: m["drawing"]["geometry"]["wheels"][0].update(x=None), "wheels[0].x"),
    (lambda m: m.update(planned_path={"t": [0, 1], "pose": [[0, 0]]}), "planned_path"),
    (lambda m: m.update(steer_columns=[1]), "steer_columns"),
])
def test_corrupt_folder_data_is_exit_2_naming_the_key(runs, tmp_path, capsys, edit, where):
    """meta.json's new data corrupted: `view` and `export` exit 2 naming the file and key,
    never a traceback."""
    moved = runs["agv_wheel_table_kanayama"][0]
    f = tmp_path / "bad"
    shutil.copytree(moved, f)
    meta = json.loads((f / "meta.json").read_text())
    edit(meta)
    (f / "meta.json").write_text(json.dumps(meta))
    for argv in (["view", str(f), "-q"], ["export", str(f), "--to", "mcap", "-q"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert where in err and "Traceback" not in err


def test_a_drawing_goes_through_its_data_unchanged():
    """drawing_as_dict → JSON → drawing_from_dict: every field equal, and a coupled
    (Ackermann) drawing turns its wheels as the original at any steering."""
    from wmrsim.kinematics.robot import load_robot
    from wmrsim.scenario.files import read_toml
    from wmrsim.viz.draw import drawing_as_dict, drawing_from_dict, drawing_from_robot

    p = ROOT / "scenarios/robots/ackermann_car.toml"
    d = drawing_from_robot(load_robot(p))
    assert d.coupling is not None
    with pytest.raises(InputError, match="coupling"):
        drawing_as_dict(d)
    table = dict(read_toml(p))
    table.setdefault("name", p.stem)
    back = drawing_from_dict(json.loads(json.dumps(drawing_as_dict(d, table))))
    np.testing.assert_array_equal(back.body, d.body)
    assert back.wheels == d.wheels and back.arrow == d.arrow and back.name == d.name
    assert back.steering_names == d.steering_names
    steer = np.linspace(-0.5, 0.5, 7)[:, None] * np.ones((1, d.n_groups))
    np.testing.assert_array_equal(back.wheel_headings(steer), d.wheel_headings(steer))


def _page_of(html_path: Path) -> dict:
    import re

    m = re.search(r"<script type='application/json' id='wmrsim-data'>(.*?)</script>",
                  html_path.read_text(), re.S)
    return json.loads(m.group(1))


def test_a_sweep_folder_moved_without_its_scenario_views_as_beside_it(tmp_path, monkeypatch):
    """A sweep folder holds its scenario's copy too (summary.json → inputs): moved elsewhere,
    the file deleted and the current folder changed, its page draws the same robot as the
    page made beside the scenario; a copy turned into a link is not read (said, no robot)."""
    pytest.importorskip("plotly")
    src = tmp_path / "work" / "motion.toml"
    src.parent.mkdir()
    shutil.copy(ROOT / "scenarios" / "sweeps" / "unicycle_motion_model.toml", src)
    monkeypatch.chdir(src.parent)
    assert cli.main(["sweep", "motion.toml", "--samples", "12", "--out", "out", "-q"]) == 0
    folder = src.parent / "out" / "unicycle_motion_model_sweep"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["inputs"]["copy"] == "scenario/motion.toml" and "scenario" in summary["files"]
    assert cli.main(["view", str(folder), "-q"]) == 0
    before = _page_of(folder / "viewer.html")
    assert before["body"] is not None
    moved = tmp_path / "elsewhere" / folder.name
    moved.parent.mkdir()
    shutil.move(str(folder), moved)
    src.unlink()
    monkeypatch.chdir(tmp_path)
    assert cli.main(["view", str(moved), "-q"]) == 0
    after = _page_of(moved / "viewer.html")
    assert same(after["body"], before["body"]) and after["notes"] == before["notes"]
    copy = moved / "scenario" / "motion.toml"
    real = tmp_path / "real.toml"
    shutil.move(str(copy), real)
    copy.symlink_to(real)
    assert cli.main(["view", str(moved), "-q"]) == 0
    linked = _page_of(moved / "viewer.html")
    assert linked["body"] is None
    assert any("symbolic link" in n for n in linked["notes"]), linked["notes"]
