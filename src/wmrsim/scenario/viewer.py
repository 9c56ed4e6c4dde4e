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
           "read_trajectory_csv", "view_folder"]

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

    entry = get_model_entry(scn.model.name)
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


def write_run_viewer(scn, traj: Trajectory, folder: str | Path, **kw) -> Path:
    """Write ``folder/viewer.html`` (atomically) for a run of ``scn``; returns its path."""
    from ..viz.html import write_page

    return write_page(Path(folder) / VIEWER_FILE, run_page(scn, traj, **kw))


def _sweep_body(scn):
    """The nominal drawing a sweep page moves rigidly, or None for a model whose pose is not
    the plain ``x, y, theta`` (trailers: their chain is drawn from columns)."""
    if tuple(scn.model.pose_names) != ("x", "y", "theta"):
        return None
    entry = get_model_entry(scn.model.name)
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


def write_sweep_viewer(summary: dict, data, folder: str | Path, scn=None) -> Path:
    """Write ``folder/viewer.html`` (atomically) for a sweep; returns its path."""
    from ..viz.html import write_page

    return write_page(Path(folder) / VIEWER_FILE, sweep_page(summary, data, scn))


def read_trajectory_csv(path: str | Path, meta: dict, model=None) -> Trajectory:
    """A :class:`Trajectory` from a run's ``trajectory.csv`` and ``meta.json`` (dict):
    columns split into states and inputs by ``meta["column_groups"]`` where it has them,
    else by ``model`` (the rest derived; without a model, every column is "derived"),
    units from ``meta["columns"]``, status and message from meta. Raises
    :class:`InputError` naming the file for a malformed table."""
    from ..export.folder import column_units, read_table

    p = Path(path)
    head, table = read_table(p)
    units = column_units(meta, str(p.parent / "meta.json"), required=False)
    names = head[1:]
    col = {nm: table[:, j + 1] for j, nm in enumerate(names)}
    groups = meta.get("column_groups")
    if isinstance(groups, dict) and all(isinstance(groups.get(k), list)
                                        for k in ("states", "inputs")):
        # as the run wrote them (a closed loop's inputs as applied, its noise derived)
        for k in ("states", "inputs"):
            if not all(isinstance(n, str) for n in groups[k]):
                raise InputError(f"{groups[k]!r:.60}; expected a list of column names",
                                 f"{p.parent / 'meta.json'}: column_groups.{k}")
        sn = [n for n in groups["states"] if n in col]
        inn = [n for n in groups["inputs"] if n in col]
    else:
        sn = [n for n in (model.state_names if model is not None else ()) if n in col]
        inn = [n for n in (model.input_names if model is not None else ()) if n in col]
    dn = [n for n in names if n not in sn and n not in inn]

    def block(ns):
        return np.column_stack([col[n] for n in ns]) if ns else np.zeros((table.shape[0], 0))

    return Trajectory(
        t=table[:, 0], x=block(sn), u=block(inn), derived=block(dn), state_names=tuple(sn),
        state_units=tuple(units.get(n, "") for n in sn), input_names=tuple(inn),
        input_units=tuple(units.get(n, "") for n in inn), derived_names=tuple(dn),
        derived_units=tuple(units.get(n, "") for n in dn), model=str(meta.get("model", "")),
        params=meta["params"] if isinstance(meta.get("params"), dict) else {},
        stats=meta["stats"] if isinstance(meta.get("stats"), dict) else {},
        status=str(meta.get("status", "success")), message=str(meta.get("message", "")))


def _read_json(p: Path) -> dict:
    """An output folder's JSON file as a dict (:func:`wmrsim.export.folder.read_json`: a plain
    file, valid JSON, an object; :class:`InputError` naming it otherwise)."""
    from ..export.folder import read_json

    return read_json(p)


def _scenario_of(source: str | None, sweep: bool):
    """The scenario a folder was written from, if its file is still where it was; else
    ``(None, note)``."""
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


def view_folder(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write the viewer of an output folder that ``wmrsim run`` or ``wmrsim sweep`` wrote
    (``meta.json`` + ``trajectory.csv``, or ``summary.json`` + ``trajectories.npz``) to
    ``out`` (default ``folder/viewer.html``), atomically; returns its path. The scenario is
    read again from the file named in the folder (relative names: from the current folder);
    when it is gone, the page says so and draws a generic robot."""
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
        scn, note = _scenario_of(summary.get("source"), sweep=True)
        data = _npz(npz)
        with corrupt(f, "summary.json and trajectories.npz"):
            page = sweep_page(summary, data, scn)
        if note:
            page["notes"].append(note.replace("drawn as a generic disc and no planned path "
                                              "is shown", "not drawn"))
    elif os.path.lexists(f / "meta.json"):
        meta = _read_json(f / "meta.json")
        csv_path = f / "trajectory.csv"
        if not os.path.lexists(csv_path):
            raise InputError("missing trajectory.csv", str(f))
        sc = meta.get("scenario") if isinstance(meta.get("scenario"), dict) else {}
        scn, note = _scenario_of(sc.get("source"), sweep=False)
        traj = read_trajectory_csv(csv_path, meta, None if scn is None else scn.model)
        if scn is not None:
            with corrupt(f, "meta.json and trajectory.csv (for the scenario they name)"):
                page = run_page(scn, traj)
        else:
            from ..viz import html as H
            from ..viz.draw import unicycle_drawing

            idx = H.frame_indices(traj.t)
            d = unicycle_drawing()
            layers = H.drawing_layers(d, traj, idx) if {"x", "y", "theta"} <= set(
                traj.names) else []
            page = H.run_page_data(traj, layers, idx, title=str(sc.get("name", f.name)),
                                   csv_name="trajectory.csv", notes=[note])
    else:
        raise InputError("neither meta.json (a run) nor summary.json (a sweep) is here; "
                         "expected an output folder of wmrsim run or sweep", str(f))
    from ..viz.html import write_page

    return write_page(target, page)
