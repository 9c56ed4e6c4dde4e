"""Reading what ``wmrsim run`` and ``wmrsim sweep`` wrote, and exporting it.

A run folder holds ``trajectory.csv`` (header ``t,<columns>``) and ``meta.json`` (model,
params, status, message, stats, ``columns``: name → unit, and ``column_groups``: which
columns are states, inputs and derived), and describes itself (docs/scenarios.md): ``meta.json``
keeps the robot's drawing, the pose and steering columns and a path scenario's requested path
as data, and ``scenario/`` holds copies of the scenario file and the files it names.
:func:`read_run_folder` is the one reader of a run folder — for ``wmrsim export`` here and
``wmrsim view`` (:mod:`wmrsim.scenario.viewer`) alike — with one set of column rules
(:func:`trajectory_of`); it reads nothing outside the folder. A sweep folder holds
``summary.json`` and ``trajectories.npz``; :func:`read_sweep` gives its kept robots as an
:class:`xarray.Dataset` (:func:`wmrsim.scenario.sweep_run.kept_dataset`'s layout) plus the
final values and sampled values of every robot along ``all_robots``.
"""

from __future__ import annotations

import csv
import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, shown
from ..sim.trajectory import Trajectory

__all__ = ["read_run", "read_run_folder", "RunFolder", "trajectory_of", "scenario_copy",
           "read_sweep", "sweep_robots", "folder_kind", "export_folder", "FORMATS",
           "read_sensor_streams"]

#: ``--to`` formats: name → (what it is, default file name in the folder).
FORMATS = {"mcap": ("MCAP for Foxglove", "trajectory.mcap"),
           "rosbag2": ("rosbag2 bag (a folder)", "rosbag2"),
           "netcdf": ("NetCDF-4", "trajectory.nc"),
           "zarr": ("Zarr store (a folder)", "trajectory.zarr")}
#: Default file names in a sweep folder.
SWEEP_FILES = {"mcap": "robots.mcap", "rosbag2": "rosbag2", "netcdf": "sweep.nc",
               "zarr": "sweep.zarr"}


#: The largest ``meta.json`` / ``summary.json`` read back [bytes] (a run's is a few kB).
MAX_JSON_BYTES = 64 << 20
#: The largest ``trajectory.csv`` / ``trajectories.npz`` read back [bytes].
MAX_TABLE_BYTES = 4 << 30


def _quote(v: str, limit: int = 20) -> str:
    """At most ``limit`` characters of a value read from a file, as a ``repr``: what a
    message may quote of a file's content (never a whole line: the file may be anything)."""
    v = str(v)
    return repr(v[:limit]) + ("…" if len(v) > limit else "")


def plain_file(p: Path, limit: int) -> None:
    """Check that ``p`` is a plain file of at most ``limit`` bytes, looked at with ``lstat``:
    :class:`InputError` naming it when it is missing, a symbolic link (an output folder's
    files are read as plain files only, never through a link), a FIFO, a device or a folder,
    or too large. Nothing is opened, so a FIFO cannot block the reader."""
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        raise InputError("not found", str(p)) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None
    if stat.S_ISLNK(st.st_mode):
        raise InputError("is a symbolic link; the files of an output folder are read only as "
                         "plain files, never through a link", str(p))
    if not stat.S_ISREG(st.st_mode):
        raise InputError("not a plain file (a folder, FIFO, socket or device); expected the "
                         "file wmrsim wrote", str(p))
    if st.st_size > limit:
        raise InputError(f"{st.st_size} bytes, over the {limit} bytes read back from an "
                         "output folder", str(p))


def read_json(p) -> dict:
    """An output folder's JSON file (``meta.json``, ``summary.json``) as a dict, checked as
    :func:`plain_file` (at most :data:`MAX_JSON_BYTES`); :class:`InputError` naming the file
    for a file that is not UTF-8, not JSON (the position, none of its text), nested too deep
    or not a JSON object."""
    p = Path(p)
    plain_file(p, MAX_JSON_BYTES)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte {e.start})", str(p)) from None
    try:
        d = json.loads(text)
    except RecursionError:
        raise InputError("nested too deeply to be a file wmrsim wrote", str(p)) from None
    except json.JSONDecodeError as e:
        raise InputError(f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}",
                         str(p)) from None
    except ValueError as e:   # e.g. an integer of more digits than Python converts
        raise InputError(f"not valid JSON: {str(e)[:80]}", str(p)) from None
    if not isinstance(d, dict):
        raise InputError(f"a JSON {type(d).__name__}; expected an object", str(p))
    return d


_json = read_json


def read_table(p) -> tuple[list[str], np.ndarray]:
    """A run's ``trajectory.csv``: its header (``t`` first, names unique) and its (n, m)
    values, checked as :func:`plain_file`. Every row must have a value per column, every value
    be a number, ``t`` finite and never decreasing; blank lines are skipped. Other values may
    be anything a float is (``nan``, ``inf``, ``1e308``: a failed run writes them).
    :class:`InputError` naming the file, line and column, quoting at most 20 characters of
    the offending value."""
    p = Path(p)
    plain_file(p, MAX_TABLE_BYTES)
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None
    except UnicodeDecodeError as e:
        raise InputError(f"cannot read: not UTF-8 text (byte {e.start})", str(p)) from None
    except csv.Error as e:
        raise InputError(f"not a CSV table: {str(e)[:80]}", str(p)) from None
    if not rows or not rows[0] or rows[0][0] != "t":
        first = _quote(rows[0][0]) if rows and rows[0] else "nothing"
        raise InputError(f"expected a header line starting with 't' (it starts with {first})",
                         str(p))
    header = rows[0]
    seen: set[str] = set()
    for c in header:
        if c in seen:
            raise InputError(f"column {_quote(c)} appears twice in the header", str(p))
        seen.add(c)
    out = []
    for line, r in enumerate(rows[1:], start=2):
        if not r:
            continue
        if len(r) != len(header):
            raise InputError(f"line {line}: {len(r)} values; the header has {len(header)} "
                             "columns", str(p))
        try:
            out.append([float(v) for v in r])
        except ValueError:
            j = next(j for j, v in enumerate(r) if not _is_float(v))
            raise InputError(f"line {line}, column {_quote(header[j])}: {_quote(r[j])} is not "
                             "a number (not a table of numbers)", str(p)) from None
    table = np.array(out, dtype=float).reshape(-1, len(header))
    t = table[:, 0]
    lines = [i for i, r in enumerate(rows[1:], start=2) if r]
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"line {lines[bad[0]]}: t = {float(t[bad[0]])!r}; expected finite times",
                         str(p))
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = back[0] + 1
        raise InputError(f"line {lines[k]}: t = {float(t[k])!r} after "
                         f"{float(t[k - 1])!r}; times must not decrease", str(p))
    return header, table


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def column_units(meta: dict, where: str, required: bool = True) -> dict[str, str]:
    """``meta["columns"]`` (column → unit) checked: an object of strings (:class:`InputError`
    naming ``where``'s key otherwise); ``{}`` when absent and not ``required``."""
    cols = meta.get("columns")
    if cols is None and not required:
        return {}
    if not isinstance(cols, dict) or (required and not cols):
        raise InputError(f"columns = {shown(cols)}; expected an object column → unit",
                         f"{where}: columns")
    for k, v in cols.items():
        if not isinstance(v, str):
            raise InputError(f"{shown(v)}; expected a unit (a string)", f"{where}: columns.{k}")
    return cols


def folder_kind(folder) -> str:
    """``"run"`` (``meta.json`` + ``trajectory.csv``) or ``"sweep"`` (``summary.json`` +
    ``trajectories.npz``); :class:`InputError` naming what is missing otherwise."""
    f = Path(folder)
    if not f.is_dir():
        raise InputError("not found or not a folder; expected an output folder of "
                         "`wmrsim run` or `wmrsim sweep`", str(f))
    there = os.path.lexists    # a link or FIFO is "there": its reader says what is wrong
    if there(f / "meta.json") and there(f / "trajectory.csv"):
        return "run"
    if there(f / "summary.json") and there(f / "trajectories.npz"):
        return "sweep"
    raise InputError("holds neither meta.json + trajectory.csv (a run) nor summary.json + "
                     "trajectories.npz (a sweep)", str(f))


@dataclass(frozen=True)
class RunFolder:
    """A run folder as :func:`read_run_folder` reads it — everything its viewer and its
    exports need, from the folder alone.

    Attributes
    ----------
    path: the folder.
    meta: ``meta.json`` as read (a dict).
    trajectory: the :class:`~wmrsim.sim.Trajectory` of ``trajectory.csv`` (the column rules
        of :func:`trajectory_of`).
    drawing: the robot's :class:`~wmrsim.viz.draw.RobotDrawing` from ``meta.json``'s
        ``drawing.geometry`` (data), or None where the folder has none.
    drawing_source: ``"robot"`` (drawn from the scenario's robot table: its wheels are the
        exports' wheel frames), ``"model"`` (from the model's parameters) or None.
    pose_columns, steer_columns: the columns of the drawn pose ``(x, y, θ)`` and of the
        steering groups (empty when the folder does not say).
    planned_path: a path scenario's requested path ``(t (m,) [s], pose (m, 3) [m, m, rad])``,
        or None.
    scenario_copy: the copy of the scenario file as run, inside the folder, checked
        (:func:`scenario_copy`), or None.
    scenario_files: every copied file (the scenario first), inside the folder.
    missing: what the folder lacks or could not give (an earlier wmrsim's folder), in
        words, by what: ``"column_groups"``, ``"drawing"``, ``"scenario_copy"``.
    """

    path: Path
    meta: dict
    trajectory: Trajectory
    drawing: object | None
    drawing_source: str | None
    pose_columns: tuple[str, ...]
    steer_columns: tuple[str, ...]
    planned_path: tuple[np.ndarray, np.ndarray] | None
    scenario_copy: Path | None
    scenario_files: tuple[Path, ...]
    missing: dict

    @property
    def notes(self) -> tuple[str, ...]:
        """Every entry of ``missing``, in words."""
        return tuple(self.missing.values())

    @property
    def described(self) -> bool:
        """True for a folder that describes itself (written since ``meta.json`` holds
        ``drawing``); False for an earlier wmrsim's folder."""
        return "drawing" in self.meta


def read_run(folder) -> tuple[Trajectory, list[str]]:
    """The :class:`~wmrsim.sim.Trajectory` of a run folder, and notes on what could not be
    restored (:func:`read_run_folder`'s ``trajectory`` and the notes on its columns). The
    values are the CSV's (``repr`` of each float: exact). Raises :class:`InputError` naming
    the file and what is wrong (a column of ``meta.json`` missing from the CSV, a row of the
    wrong length, a value that is not a number)."""
    f = Path(folder)
    folder_kind(f)
    meta = read_json(f / "meta.json")
    notes: list[str] = []
    traj = trajectory_of(f / "trajectory.csv", meta, notes=notes)
    return traj, notes


def trajectory_of(csv_path, meta: dict, model=None, notes: list | None = None) -> Trajectory:
    """The :class:`~wmrsim.sim.Trajectory` of a run's ``trajectory.csv`` (:func:`read_table`)
    and its ``meta.json`` (``meta``, a dict) — the one set of column rules of a run folder:

    * ``meta["columns"]`` (column → unit) names columns that must all be in the CSV;
    * with ``meta["column_groups"]`` (``states``, ``inputs``, ``derived``: lists of columns,
      each in the CSV), the columns are split as the run wrote them (a closed loop's inputs
      as applied, its noise derived); columns in no group are left out;
    * without it (a folder of an earlier wmrsim): by ``model``'s ``state_names`` and
      ``input_names`` where a model is given (the other columns derived), else every column
      is a state; a note (appended to ``notes``) says so.

    Units from ``meta["columns"]`` ("" where absent); model, params, stats, status, message
    and events from ``meta``. :class:`InputError` naming the file and key otherwise."""
    csv_path = Path(csv_path)
    where = str(csv_path.parent / "meta.json")
    header, table = read_table(csv_path)
    cols = column_units(meta, where)
    missing = [c for c in cols if c not in header]
    if missing:
        raise InputError(f"columns {shown(missing)} of meta.json are not in the header",
                         str(csv_path))
    at = {c: i for i, c in enumerate(header)}
    notes = [] if notes is None else notes
    groups = meta.get("column_groups")
    if isinstance(groups, dict) and all(isinstance(groups.get(k), list)
                                        for k in ("states", "inputs", "derived")):
        g = {k: [c for c in groups[k]] for k in ("states", "inputs", "derived")}
        for k, names in g.items():
            if not all(isinstance(c, str) for c in names):
                raise InputError(f"{shown(names)}; expected a list of column names",
                                 f"{where}: column_groups.{k}")
    elif model is not None:
        sn = [c for c in model.state_names if c in at]
        inn = [c for c in model.input_names if c in at]
        g = {"states": sn, "inputs": inn,
             "derived": [c for c in header[1:] if c not in sn and c not in inn]}
        notes.append("meta.json has no column_groups (an earlier wmrsim wrote it): the "
                     "columns are split by the model's state and input names")
    else:
        g = {"states": [c for c in header[1:]], "inputs": [], "derived": []}
        notes.append("meta.json has no column_groups (an earlier wmrsim wrote it): every "
                     "column is taken as a state")
    for k, names in g.items():
        bad = [c for c in names if c not in at]
        if bad:
            raise InputError(f"columns {shown(bad)} are not in {csv_path.name}",
                             f"{where}: column_groups.{k}")

    def block(names):
        return table[:, [at[c] for c in names]] if names else np.zeros((table.shape[0], 0))

    def units(names):
        return tuple(str(cols.get(c, "")) for c in names)

    params = meta.get("params") if isinstance(meta.get("params"), dict) else {}
    stats = meta.get("stats") if isinstance(meta.get("stats"), dict) else {}
    traj = Trajectory(
        t=table[:, 0].copy(), x=block(g["states"]), u=block(g["inputs"]),
        derived=block(g["derived"]), state_names=tuple(g["states"]),
        state_units=units(g["states"]), input_names=tuple(g["inputs"]),
        input_units=units(g["inputs"]), derived_names=tuple(g["derived"]),
        derived_units=units(g["derived"]), model=str(meta.get("model", "")), params=params,
        stats=stats, status=str(meta.get("status", "success")),
        message=str(meta.get("message", "")),
        events=tuple(meta["events"]) if isinstance(meta.get("events"), list) else ())
    return traj


#: The largest copied scenario or robot file read back [bytes] (the scenario reader's limit).
MAX_COPY_BYTES = 16 << 20


def scenario_copy(folder, meta: dict) -> tuple[Path | None, tuple[Path, ...], str | None]:
    """The copy of the scenario file a run folder holds (``meta["scenario"]["copy"]``) and
    every copied file (``meta["scenario"]["files"]``, the scenario first), checked: each a
    relative name inside ``folder/scenario/`` (no ``..``, not absolute), every folder on the
    way and the file itself no symbolic link, a plain file of at most
    :data:`MAX_COPY_BYTES`. Returns ``(copy, files, None)``, or ``(None, (), why)`` for a
    folder without a copy (an earlier wmrsim's, or a scenario not read from a file) or whose
    copy fails a check (``why`` in words)."""
    f = Path(folder)
    sc = meta.get("scenario") if isinstance(meta.get("scenario"), dict) else {}
    copy, files = sc.get("copy"), sc.get("files")
    if copy is None:
        return None, (), ("meta.json names no copy of the scenario file" if "copy" in sc
                          else "meta.json has no copy of the scenario file (a folder of an "
                          "earlier wmrsim)")
    if not isinstance(files, list) or not files or files[0] != copy:
        return None, (), (f"meta.json: scenario.files = {_quote(files, 60)} does not list the "
                          f"copy {_quote(copy, 60)} first")
    out = []
    for name in files:
        if not isinstance(name, str) or not name or "\0" in name:
            return None, (), f"meta.json: scenario.files holds {_quote(name)}; expected names"
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or rel.parts[0] != "scenario":
            return None, (), (f"meta.json: scenario.files holds {_quote(name, 60)}; expected "
                              "a name inside the folder's scenario/")
        p = f
        for part in rel.parts:
            p = p / part
            try:
                if stat.S_ISLNK(os.lstat(p).st_mode):
                    return None, (), f"{p} is a symbolic link; the copies are read as plain " \
                        "files only"
            except OSError:
                return None, (), f"the copied file {p} is missing"
        try:
            plain_file(p, MAX_COPY_BYTES)
        except InputError as e:
            return None, (), str(e)
        out.append(p)
    return out[0], tuple(out), None


def read_run_folder(folder, model=None) -> RunFolder:
    """Read a run folder (``meta.json`` + ``trajectory.csv``) into a :class:`RunFolder`: its
    trajectory (:func:`trajectory_of`; ``model`` splits the columns of an earlier wmrsim's
    folder without ``column_groups``), the robot's drawing, pose and steering columns and
    planned path (data in ``meta.json``), and the checked copy of the scenario file
    (:func:`scenario_copy`). What the folder lacks is in ``notes``; nothing here reads a file
    outside the folder. :class:`InputError` naming the file and key for a malformed
    ``meta.json`` or ``trajectory.csv`` (as :func:`read_json`, :func:`read_table`)."""
    f = Path(folder)
    if folder_kind(f) != "run":
        raise InputError("is a sweep folder, not a run; expected meta.json + trajectory.csv",
                         str(f))
    mpath = f / "meta.json"
    meta = read_json(mpath)
    notes: list[str] = []
    traj = trajectory_of(f / "trajectory.csv", meta, model, notes)
    missing = {"column_groups": notes[0]} if notes else {}
    drawing = source = None
    dd = meta.get("drawing")
    if dd is None:
        missing["drawing"] = ("meta.json has no drawing (a folder of an earlier wmrsim): the "
                              "robot's geometry is not in the folder")
    elif not isinstance(dd, dict):
        raise InputError(f"{_quote(dd, 60)}; expected an object", f"{mpath}: drawing")
    elif dd.get("geometry") is None:
        missing["drawing"] = f"the run recorded no drawing ({_quote(dd.get('why', ''), 200)})"
    else:
        from ..viz.draw import drawing_from_dict

        drawing = drawing_from_dict(dd["geometry"], f"{mpath}: drawing.geometry")
        source = dd.get("source")
        if source not in ("robot", "model"):
            raise InputError(f"{_quote(source)}; expected 'robot' or 'model'",
                             f"{mpath}: drawing.source")

    def names(key):
        v = meta.get(key, [])
        if not isinstance(v, list) or not all(isinstance(c, str) for c in v):
            raise InputError(f"{_quote(v, 60)}; expected a list of column names",
                             f"{mpath}: {key}")
        return tuple(v)

    planned = None
    pp = meta.get("planned_path")
    if pp is not None:
        try:
            t = np.asarray(pp["t"], dtype=float)
            pose = np.asarray(pp["pose"], dtype=float)
        except (TypeError, KeyError, ValueError):
            raise InputError("expected {t: [...], pose: [[x, y, theta], ...]} of numbers",
                             f"{mpath}: planned_path") from None
        if t.ndim != 1 or pose.shape != (t.size, 3) or not np.all(np.isfinite(pose)) \
                or not np.all(np.isfinite(t)):
            raise InputError(f"t of shape {t.shape}, pose of shape {pose.shape}; expected "
                             "(m,) and (m, 3), finite", f"{mpath}: planned_path")
        planned = (t, pose)
    copy, files, why = scenario_copy(f, meta)
    if why:
        missing["scenario_copy"] = why
    return RunFolder(path=f, meta=meta, trajectory=traj, drawing=drawing, drawing_source=source,
                     pose_columns=names("pose_columns"), steer_columns=names("steer_columns"),
                     planned_path=planned, scenario_copy=copy, scenario_files=files,
                     missing=missing)


def read_sweep(folder):
    """A sweep folder as an :class:`xarray.Dataset`: the kept robots (dims ``robot`` ×
    ``time``, the decimated samples; every sampled variable as a coordinate along ``robot``),
    with the units of every column where the sweep recorded them, plus along ``all_robots``
    (every robot of the sweep) ``final.<column>``, ``final_status``, ``final_event``,
    ``t_end`` [s] and ``sampled.<name>``; global attributes from ``summary.json`` (scenario,
    model, samples, seed, solver, counts as JSON text). Needs xarray."""
    from .mcap_file import need

    xr = need("xarray", "tables")
    f = Path(folder)
    if folder_kind(f) != "sweep":
        raise InputError("is a run folder, not a sweep; expected summary.json + "
                         "trajectories.npz", str(f))
    with corrupt(f, "summary.json and trajectories.npz"):
        return _read_sweep(f, xr)


def _read_sweep(f: Path, xr):
    summary = _json(f / "summary.json")
    data = _npz(f / "trajectories.npz")
    try:
        x, u, d = (np.asarray(data[k], dtype=float) for k in ("x", "u", "derived"))
        t = np.asarray(data["t"], dtype=float)
        names = [[str(v) for v in np.asarray(data[k]).tolist()]
                 for k in ("state_names", "input_names", "derived_names")]
        snames = [str(v) for v in np.asarray(data["sample_names"]).tolist()]
        samples = np.asarray(data["samples"], dtype=float).reshape(-1, len(snames))
        status = np.asarray(data["status"]).astype(str)
        f_status = np.asarray(data["final_status"]).astype(str)
        f_event = np.asarray(data["final_event"]).astype(str)
        t_end = np.asarray(data["t_end"], dtype=float)
        fcols = [str(v) for v in np.asarray(data["final_columns"]).tolist()]
        finals = np.asarray(data["finals"], dtype=float)
    except KeyError as e:
        raise InputError(f"no array {e}; expected a trajectories.npz written by `wmrsim "
                         "sweep`", str(f / "trajectories.npz")) from None
    unit = {c: str(v.get("unit", "")) for c, v in (summary.get("final") or {}).items()
            if isinstance(v, dict)}
    for key, nm in (("state_units", names[0]), ("input_units", names[1]),
                    ("derived_units", names[2])):
        if key in data:
            unit.update(zip(nm, (str(v) for v in np.asarray(data[key]).tolist())))
    sunit = {s: str(v.get("unit", "")) for s, v in (summary.get("sampled") or {}).items()
             if isinstance(v, dict)}
    k = x.shape[0]
    dims = ("robot", "time")
    out = {}
    for arr, nm in ((x, names[0]), (u, names[1]), (d, names[2])):
        for j, c in enumerate(nm):
            out[c] = xr.Variable(dims, arr[..., j], attrs={"units": unit.get(c, "")})
    for j, c in enumerate(fcols):
        out[f"final.{c}"] = xr.Variable("all_robots", finals[:, j],
                                        attrs={"units": unit.get(c, "")})
    out["final_status"] = xr.Variable("all_robots", f_status)
    out["final_event"] = xr.Variable("all_robots", f_event)
    out["t_end"] = xr.Variable("all_robots", t_end, attrs={"units": "s"})
    for j, s in enumerate(snames):
        out[f"sampled.{s}"] = xr.Variable("all_robots", samples[:, j],
                                          attrs={"units": sunit.get(s, "")})
    coords = {"time": xr.Variable("time", t, attrs={"units": "s"}), "robot": np.arange(k),
              "all_robots": np.arange(f_status.shape[0]),
              "status": ("robot", status), "event": ("robot", f_event[:k])}
    for j, s in enumerate(snames):
        coords[s] = xr.Variable("robot", samples[:k, j], attrs={"units": sunit.get(s, "")})
    attrs = {key: summary[key] for key in ("scenario", "model", "samples", "seed", "solver",
                                           "method") if key in summary}
    attrs["counts"] = json.dumps(summary.get("counts", {}))
    return xr.Dataset(out, coords=coords, attrs=attrs)


def sweep_robots(folder) -> list[Trajectory]:
    """The kept robots of a sweep folder as one :class:`~wmrsim.sim.Trajectory` each, at the
    saved (decimated) samples; samples after a robot stopped are ``inf``/NaN as saved (the
    exporters leave them out of the frames). Units from the sweep where it recorded them."""
    ds = read_sweep(folder)
    with corrupt(folder, "summary.json and trajectories.npz"):
        return _sweep_robots(folder, ds)


def _sweep_robots(folder, ds) -> list[Trajectory]:
    summary = _json(Path(folder) / "summary.json")
    data = _npz(Path(folder) / "trajectories.npz")
    names = [[str(v) for v in np.asarray(data[k]).tolist()]
             for k in ("state_names", "input_names", "derived_names")]
    t = np.asarray(ds["time"].values, dtype=float)
    out = []
    for i in range(ds.sizes["robot"]):
        blocks = [np.column_stack([ds[c].values[i] for c in nm]) if nm
                  else np.zeros((t.size, 0)) for nm in names]
        units = [tuple(str(ds[c].attrs.get("units", "")) for c in nm) for nm in names]
        out.append(Trajectory(t, blocks[0], blocks[1], blocks[2], tuple(names[0]), units[0],
                              tuple(names[1]), units[1], tuple(names[2]), units[2],
                              model=str(summary.get("model", "")),
                              status=str(ds["status"].values[i]),
                              message=f"robot {i} of sweep {summary.get('scenario', '?')}"))
    return out


def _npz(p: Path):
    plain_file(p, MAX_TABLE_BYTES)
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as e:  # noqa: BLE001 (zipfile, numpy and OS errors of a corrupt file)
        raise InputError(f"cannot read: not an .npz wmrsim wrote ({type(e).__name__}: "
                         f"{str(e)[:80]})", str(p)) from None


def corrupt(folder, files: str):
    """A context manager turning the errors of a sweep folder's contents that do not hold
    what ``wmrsim sweep`` writes (a missing key, a value of the wrong type or shape) into an
    :class:`InputError` naming the folder and ``files``; an InputError passes as it is."""
    import contextlib

    @contextlib.contextmanager
    def guard():
        try:
            yield
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise InputError(f"{files} do not hold what `wmrsim sweep` writes "
                             f"({type(e).__name__}: {str(e)[:80]})", str(folder)) from None

    return guard()


def read_sensor_streams(folder, meta: dict) -> list:
    """The :class:`~wmrsim.export.sensor_streams.SensorRecord` of each stream ``meta["sensors"]``
    lists, read from ``folder`` (each file checked as
    :func:`~wmrsim.export.folder.read_table`: a header, numbers, times that never decrease).
    ``[]`` for a run without sensors. :class:`InputError` naming ``meta.json``'s key or the
    file for a listing that does not match the folder."""
    from .sensor_streams import KINDS, SensorRecord

    f = Path(folder)
    listed = meta.get("sensors") or {}
    where = f"{f / 'meta.json'}: sensors"
    if not isinstance(listed, dict):
        raise InputError("expected an object name → stream", where)
    out = []
    for name, m in listed.items():
        if not isinstance(m, dict) or m.get("kind") not in KINDS \
                or not isinstance(m.get("file"), str):
            raise InputError(f"expected {{kind: one of {', '.join(KINDS)}, file, ...}}",
                             f"{where}.{name}")
        p = (f / m["file"]).resolve()
        if f.resolve() not in p.parents:
            raise InputError(f"file {m['file']!r} is outside the folder", f"{where}.{name}")
        header, table = read_table(p)
        cols = header[1:]
        m_ = len(cols) // 2
        if len(cols) != 2 * m_ or cols[m_:] != [f"true_{c}" for c in cols[:m_]]:
            raise InputError("expected the columns t, <values>, true_<values>", str(p))
        out.append(SensorRecord(name, m["kind"], table[:, 0], tuple(cols[:m_]),
                                table[:, 1:1 + m_], dict(m.get("settings") or {}),
                                dict(m.get("info") or {}), dict(m.get("columns") or {})))
    return out


def export_folder(folder, to: str, out=None, **options) -> dict:
    """Export a run or sweep folder (:func:`folder_kind`) to ``to`` (a key of
    :data:`FORMATS`), into ``out`` (default: the format's file name inside ``folder``).
    A sweep's kept robots go into one MCAP file or bag
    (:func:`~wmrsim.export.mcap_file.to_mcap_robots`,
    :func:`~wmrsim.export.rosbag.to_rosbag2_robots`). ``options`` go to the writer
    (:func:`~wmrsim.export.to_mcap` etc.). Returns the writer's report with ``notes``
    extended by what :func:`read_run` could not restore."""
    from .mcap_file import to_mcap
    from .netcdf import to_netcdf, to_zarr
    from .rosbag import to_rosbag2

    if to not in FORMATS:
        from ..errors import suggest

        raise InputError(f"{to!r}{suggest(str(to), FORMATS)}; expected one of "
                         f"{', '.join(FORMATS)}", "--to")
    f = Path(folder)
    kind = folder_kind(f)
    target = Path(out) if out is not None else f / (
        SWEEP_FILES.get(to, FORMATS[to][1]) if kind == "sweep" else FORMATS[to][1])
    if kind == "sweep":
        if to in ("mcap", "rosbag2"):
            from .mcap_file import to_mcap_robots
            from .rosbag import to_rosbag2_robots

            bad = sorted(set(options) - {"start", "world_frame", "base_frame", "storage"})
            if bad:
                raise InputError("a sweep's robots are named robot_<i> in the file; frame "
                                 "and topic prefixes apply to runs only",
                                 "--" + bad[0].replace("_", "-"))
            robots = sweep_robots(f)
            if not robots:
                raise InputError("the sweep kept no trajectories (keep = 0): nothing to put "
                                 f"in {'an MCAP file' if to == 'mcap' else 'a bag'}; export "
                                 "it to netcdf", str(f))
            rep = (to_mcap_robots if to == "mcap" else to_rosbag2_robots)(robots, target,
                                                                           **options)
            rep["notes"] = list(rep["notes"]) + [
                f"the {len(robots)} kept robots at the saved samples, as robot_<i>/ frames "
                "and /robot_<i> topics"]
            return rep
        if options:
            raise InputError(f"{', '.join(sorted(options))}: options of mcap and rosbag2, not "
                             f"of {to}", "argument options")
        ds = read_sweep(f)
        return (to_netcdf if to == "netcdf" else to_zarr)(ds, target)
    run = read_run_folder(f)
    traj = run.trajectory
    notes = [run.missing["column_groups"]] if "column_groups" in run.missing else []
    if to in ("mcap", "rosbag2") and run.meta.get("model") == "wheeled":
        # a wheel table's wheels (and a path scenario's request) are in the folder's data;
        # the other models' wheel frames come from their parameters (layout_for)
        if "drawing" not in options and run.drawing is not None:
            options = dict(options, drawing=run.drawing,
                           steer_columns=run.steer_columns or None)
            if run.planned_path is not None and "reference" not in options:
                options["reference"] = run.planned_path
        elif "drawing" not in options:
            notes.append(f"no wheel frames or requested path: {run.missing['drawing']}; "
                         "rerun the scenario with this wmrsim to have them")
    if traj.status == "failed":
        notes.append(f"the run failed ({traj.message}); the file holds the samples it computed")
    if to in ("mcap", "rosbag2") and run.meta.get("sensors") and "streams" not in options:
        options = dict(options, streams=read_sensor_streams(f, run.meta))
    if to == "mcap":
        rep = to_mcap(traj, target, **options)
    elif to == "rosbag2":
        rep = to_rosbag2(traj, target, **options)
    else:
        if options:
            raise InputError(f"{', '.join(sorted(options))}: options of mcap and rosbag2, not "
                             f"of {to}", "argument options")
        rep = (to_netcdf if to == "netcdf" else to_zarr)(traj, target)
    rep["notes"] = list(rep.get("notes", [])) + notes
    return rep
