"""The viewer page of a run or a sweep (``viewer.html``; docs/viewer.md).

The figures layer (:mod:`wmrsim.viz.html`) builds pages from plain data; this module gives it
what only the scenario knows: the robot's drawing and the model's own layers from
:mod:`wmrsim.registry` (trailers drawn from their columns, the skid-steer with its friction
arrows), the planned ``[path]``, and, for ``wmrsim view OUT_DIR``, the trajectory read back
from ``trajectory.csv`` (or a sweep's ``trajectories.npz`` and ``summary.json``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..registry import get_model_entry
from ..sim.trajectory import Trajectory
from .load import plant_of

__all__ = ["VIEWER_FILE", "run_page", "write_run_viewer", "sweep_page", "write_sweep_viewer",
           "read_trajectory_csv", "scenario_of_folder", "run_folder_page", "view_folder"]

#: The viewer's file name in an output folder.
VIEWER_FILE = "viewer.html"


def run_page(scn, traj: Trajectory, *, csv_name: str | None = "trajectory.csv",
             notes=(), max_frames: int | None = None) -> dict:
    """The page data (:func:`wmrsim.viz.html.run_page_data`) of a run of ``scn``: the robot
    as its registry entry draws it, the planned path when the scenario has one. A closed
    loop's page shows its inputs as applied
    (:func:`~wmrsim.control.closed_loop.output_trajectory`) and leads with its tracking
    errors, its controller's own states last."""
    from ..viz import html as H

    entry = get_model_entry(scn.model.plant.name)
    model, params = plant_of(scn)       # a closed loop draws its plant, at the applied inputs
    robot = traj if model is scn.model else scn.model.plant_trajectory(traj)
    pose_cols = ("x_0", "y_0", "theta_0") if entry.viewer is not None and \
        "theta_0" in traj.names else tuple(model.pose_names)
    idx = H.frame_indices(traj.t, max_frames or H.MAX_FRAMES, H.finite_rows(traj, pose_cols))
    trails, pose = None, None
    if entry.viewer is not None:
        layers, trails, pose = entry.viewer(robot, model, params, scn.look, idx)
    else:
        d = entry.drawing(model, params, scn.robot)
        layers = H.reference_layers(d, traj, idx) + H.drawing_layers(
            d, robot, idx, tuple(model.steer_columns) or None)
    planned = None if scn.path is None else scn.path.pose
    internal = ()
    if model is not scn.model:  # a closed loop: its own states (held inputs, integrators)
        internal = tuple(scn.model.state_names[len(model.state_names):])
        traj = scn.model.output_trajectory(traj)
    return H.run_page_data(traj, layers, idx, title=scn.name, trails=trails, planned=planned,
                           csv_name=csv_name, notes=notes, pose=pose,
                           controller_states=internal)


def write_run_viewer(scn, traj: Trajectory, folder: str | Path, *,
                     plotly_src: str | None = None, **kw) -> Path:
    """Write ``folder/viewer.html`` (atomically) for a run of ``scn``; returns its path.
    ``plotly_src``: load plotly from that URL (a copy shared by a folder of pages,
    :func:`wmrsim.viz.html.shared_plotly`) instead of embedding it."""
    from ..viz.html import write_page

    return write_page(Path(folder) / VIEWER_FILE, run_page(scn, traj, **kw), plotly_src)


def _sweep_body(scn):
    """The nominal drawing a sweep page moves rigidly, or None for a model whose pose is not
    the plain ``x, y, theta`` (trailers: their chain is drawn from columns)."""
    if tuple(scn.model.pose_names) != ("x", "y", "theta"):
        return None
    entry = get_model_entry(scn.model.plant.name)
    return entry.drawing(*plant_of(scn), scn.robot)


def sweep_page(summary: dict, data, scn=None) -> dict:
    """The page data of a saved sweep: its ``summary.json`` (dict) and the arrays of its
    ``trajectories.npz`` (a mapping); ``scn`` (optional) gives the robot's drawing."""
    from ..viz.html import sweep_page_data

    names = [str(v) for v in data["state_names"]] + [str(v) for v in data["input_names"]] \
        + [str(v) for v in data["derived_names"]]
    kept = np.concatenate([np.asarray(data["x"]), np.asarray(data["u"]),
                           np.asarray(data["derived"])], axis=2)
    cols = [str(c) for c in data["final_columns"]]
    fin = summary["final"]
    units = {c: fin[c]["unit"] for c in cols}
    if scn is not None:
        m = scn.model
        units |= dict(zip(m.state_names, m.state_units)) | dict(zip(m.input_names,
                                                                    m.input_units))
    pose = list(summary["position_columns"])
    theta = {"x": "theta"}.get(pose[0]) or (f"theta_{pose[0][2:]}" if pose[0].startswith("x_")
                                            else None)
    if theta in names:
        pose.append(theta)
    snames = [str(s) for s in data["sample_names"]]
    k = kept.shape[0]
    n = int(summary["samples"])
    dec = (len(data["t_full"]) // max(len(data["t"]), 1)) if "t_full" in data else 1
    notes = [f"{k} of {n} robots kept (sweep.keep)" + (f", every {dec}-th output sample"
                                                       if dec > 1 else "")] if k < n else []
    return sweep_page_data(
        title=f"{summary['scenario']} sweep", t=np.asarray(data["t"], float), names=names,
        units=[units.get(nm, "") for nm in names], kept=kept, kept_status=data["status"],
        pose=pose, final_columns=cols, final_units=[units[c] for c in cols],
        finals=data["finals"], status=data["final_status"], event=data["final_event"],
        t_end=data["t_end"], sample_names=snames,
        sample_units=[summary["sampled"][s]["unit"] for s in snames],
        samples=data["samples"], body=None if scn is None else _sweep_body(scn), notes=notes)


def write_sweep_viewer(summary: dict, data, folder: str | Path, scn=None,
                       plotly_src: str | None = None) -> Path:
    """Write ``folder/viewer.html`` (atomically) for a sweep; returns its path
    (``plotly_src``: as for :func:`write_run_viewer`)."""
    from ..viz.html import write_page

    return write_page(Path(folder) / VIEWER_FILE, sweep_page(summary, data, scn), plotly_src)


def read_trajectory_csv(path: str | Path, meta: dict, model=None) -> Trajectory:
    """A :class:`Trajectory` from a run's ``trajectory.csv`` and ``meta.json`` (dict), by the
    one set of column rules of a run folder (:func:`wmrsim.export.folder.trajectory_of`):
    split into states, inputs and derived by ``meta["column_groups"]``, else (an earlier
    wmrsim's folder) by ``model``'s names, else every column a state; units, status, message
    and events from meta. Raises :class:`InputError` naming the file for a malformed table."""
    from ..export.folder import trajectory_of

    return trajectory_of(path, meta, model)


def _read_json(p: Path) -> dict:
    """An output folder's JSON file as a dict (:func:`wmrsim.export.folder.read_json`: a plain
    file, valid JSON, an object; :class:`InputError` naming it otherwise)."""
    from ..export.folder import read_json

    return read_json(p)


def _scenario_of(source: str | None, sweep: bool):
    """The scenario an earlier wmrsim's folder was written from, if its file is still where
    it was (relative names: from the current folder); else ``(None, note)``."""
    if not isinstance(source, str) or not source or not Path(source).is_file():
        return None, (f"the scenario file {source!r} was not found: the robot is drawn as a "
                      "generic disc and no planned path is shown")
    try:
        if sweep:
            from .sweep import load_sweep

            return load_sweep(source)[0], None
        from .load import load_scenario

        return load_scenario(source), None
    except InputError as e:      # changed since the run: show the data all the same
        return None, (f"the scenario file no longer loads ({e}): the robot is drawn as a "
                      "generic disc and no planned path is shown")


def scenario_of_folder(run):
    """The scenario of a run folder (a :class:`wmrsim.export.folder.RunFolder`) loaded from
    the folder's own copy of its scenario file, as run: ``(scenario, None)``, or ``(None,
    why)`` when the folder has no copy, the copy names a file that is not among the folder's
    copies (a file outside the folder, a link), no longer loads, or differs from the table
    the run recorded (``meta.json`` → ``scenario.file``). Reads nothing outside the folder."""
    import json
    import os

    from ._outdir import named_files
    from .files import read_toml
    from .load import load_scenario

    if run.scenario_copy is None:
        return None, run.missing.get("scenario_copy", "the folder holds no scenario copy")
    copy = run.scenario_copy
    try:
        raw = read_toml(copy)
    except InputError as e:
        return None, f"the folder's copy of the scenario does not read ({e})"
    ours = {Path(os.path.normpath(os.path.abspath(p))) for p in run.scenario_files}
    outside = [p for p in named_files(raw, copy.parent) if p not in ours]
    if outside:
        return None, (f"the folder's copy of the scenario names {str(outside[0])[:80]!r}, "
                      "which is not one of the folder's copies; it is not loaded")
    try:
        scn = load_scenario(copy)
    except InputError as e:
        return None, f"the folder's copy of the scenario no longer loads ({e})"
    recorded = (run.meta.get("scenario") or {}).get("file")
    if json.loads(json.dumps(scn.raw, default=str)) != recorded:
        return None, "the folder's copy of the scenario differs from the table the run recorded"
    return scn, None


def _sweep_of_folder(folder: Path, summary: dict):
    """The scenario of a sweep folder: loaded from the folder's own copy
    (``summary.json`` → ``inputs``, checked as a run folder's copy is:
    :func:`wmrsim.export.folder.scenario_copy`; every file it names among the copies);
    for a folder of an earlier wmrsim, from the file named in ``source`` while it is still
    there. ``(scenario, None)`` or ``(None, why)``."""
    import os

    from ..export.folder import scenario_copy
    from ._outdir import named_files
    from .files import read_toml
    from .sweep import load_sweep

    inputs = summary.get("inputs")
    if not isinstance(inputs, dict):       # an earlier wmrsim's folder
        return _scenario_of(summary.get("source"), sweep=True)
    copy, files, why = scenario_copy(folder, {"scenario": inputs})
    if copy is None:
        return None, f"{why.replace('meta.json', 'summary.json')}: the robot is not drawn"
    try:
        raw = read_toml(copy)
        ours = {Path(os.path.normpath(os.path.abspath(p))) for p in files}
        outside = [p for p in named_files(raw, copy.parent) if p not in ours]
        if outside:
            return None, (f"the folder's copy of the scenario names {str(outside[0])[:80]!r}, "
                          "which is not one of the folder's copies; the robot is not drawn")
        return load_sweep(copy)[0], None
    except InputError as e:
        return None, f"the folder's copy of the scenario no longer loads ({e}): the robot " \
            "is not drawn"


def _data_page(run, title: str, why: str):
    """The page of a run folder drawn from its data alone (no scenario): the robot as the
    drawing in ``meta.json`` at the pose columns, the planned path, the reference outline of
    a closed loop; a generic disc, said in the notes, for a folder without a drawing."""
    from ..viz import html as H
    from ..viz.draw import unicycle_drawing

    traj = run.trajectory
    pose = run.pose_columns or ("x", "y", "theta")
    notes = [why]
    d = run.drawing
    if d is None:
        d = unicycle_drawing()
        notes.append(f"{run.missing.get('drawing', 'the folder holds no drawing')}: the robot "
                     "is drawn as a generic disc")
    elif tuple(pose) != ("x", "y", "theta"):
        notes.append("drawn from the folder's data: the model's own layers (its trailers, its "
                     "forces) need the scenario")
    have = set(pose) <= set(traj.names)
    idx = H.frame_indices(traj.t, H.MAX_FRAMES, H.finite_rows(traj, pose) if have else None)
    layers = []
    if have:
        layers = H.reference_layers(d, traj, idx) + H.drawing_layers(
            d, traj, idx, run.steer_columns or None, pose_names=tuple(pose))
    else:
        notes.append(f"no pose columns {', '.join(pose)} in trajectory.csv: no robot drawn")
    planned = None if run.planned_path is None else run.planned_path[1]
    return H.run_page_data(traj, layers, idx, title=title, planned=planned,
                           csv_name="trajectory.csv", notes=notes)


def run_folder_page(folder) -> dict:
    """The page data of a run folder (``meta.json`` + ``trajectory.csv``), from the folder
    alone: the scenario loaded from the folder's copy (:func:`scenario_of_folder`) draws
    the page as the run did (:func:`run_page`); without a usable copy, the drawing and
    planned path kept in ``meta.json`` (:func:`_data_page`); a folder of an earlier wmrsim
    (no ``drawing`` in ``meta.json``) is drawn from the scenario file it names while that is
    still there, else as a generic disc — the notes say which."""
    import os

    from ..export.folder import corrupt, read_json, read_run_folder

    f = Path(folder)
    meta = read_json(f / "meta.json")
    if not os.path.lexists(f / "trajectory.csv"):
        raise InputError("missing trajectory.csv", str(f))
    sc = meta.get("scenario") if isinstance(meta.get("scenario"), dict) else {}
    title = str(sc.get("name", f.name))
    if "drawing" in meta:
        run = read_run_folder(f)
        scn, why = scenario_of_folder(run)
    else:   # an earlier wmrsim's folder: its scenario file, if it is still where it was
        scn, why = _scenario_of(sc.get("source"), sweep=False)
        run = read_run_folder(f, None if scn is None else scn.model)
        if scn is None:
            why = f"a folder of an earlier wmrsim, without the robot's drawing: {why}"
            return _data_page(run, title, why)
    if scn is None:
        return _data_page(run, title, f"drawn from the folder's data ({why})")
    notes = [] if run.described else [
        f"a folder of an earlier wmrsim: the robot is drawn from the scenario file "
        f"{sc.get('source')} as it reads now"]
    with corrupt(f, "meta.json and trajectory.csv (for the scenario they name)"):
        return run_page(scn, run.trajectory, notes=notes)


def view_folder(folder: str | Path, out: str | Path | None = None, *,
                shared_plotly: bool = False) -> Path:
    """Write the viewer of an output folder that ``wmrsim run`` or ``wmrsim sweep`` wrote
    (``meta.json`` + ``trajectory.csv``, or ``summary.json`` + ``trajectories.npz``) to
    ``out`` (default ``folder/viewer.html``), atomically; returns its path. A run folder is
    read from the folder alone, from any current folder (:func:`run_folder_page`); a sweep's
    scenario is read again from the file named in ``summary.json`` (relative names: from the
    current folder), and when it is gone the page says so and draws no robot.
    ``shared_plotly``: the page loads plotly from one copy written beside ``folder``
    (:func:`wmrsim.viz.html.shared_plotly` in its parent) instead of embedding it."""
    f = Path(folder)
    if not f.is_dir():
        raise InputError("not a folder; expected an output folder of wmrsim run or sweep",
                         str(f))
    target = Path(out) if out is not None else f / VIEWER_FILE
    import os

    from ..export.folder import _npz, corrupt

    if os.path.lexists(f / "summary.json"):
        summary = _read_json(f / "summary.json")
        npz = f / "trajectories.npz"
        if not os.path.lexists(npz):
            raise InputError("missing trajectories.npz (a sweep folder holds summary.json "
                             "and trajectories.npz)", str(f))
        scn, note = _sweep_of_folder(f, summary)
        data = _npz(npz)
        with corrupt(f, "summary.json and trajectories.npz"):
            page = sweep_page(summary, data, scn)
        if note:
            page["notes"].append(note.replace("drawn as a generic disc and no planned path "
                                              "is shown", "not drawn"))
    elif os.path.lexists(f / "meta.json"):
        page = run_folder_page(f)
    else:
        raise InputError("neither meta.json (a run) nor summary.json (a sweep) is here; "
                         "expected an output folder of wmrsim run or sweep", str(f))
    from ..viz.html import shared_plotly as shared
    from ..viz.html import write_page

    src = None
    if shared_plotly:
        lib = f.resolve().parent
        name = shared(lib)
        src = Path(os.path.relpath(lib / name, target.resolve().parent)).as_posix()
    return write_page(target, page, src)
