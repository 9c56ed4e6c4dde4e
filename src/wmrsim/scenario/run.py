"""Running a scenario: simulate it and write its output folder.

:func:`run_scenario` writes ``<out>/<name>/``: ``trajectory.csv``, ``meta.json``, PNG plots,
``animation.gif`` (or ``.mp4``), and for path scenarios ``wheel_speeds.csv``. Every file is
written whole or not at all, and so is the folder: a run builds it beside the previous one and
swaps it in when complete (:mod:`wmrsim.scenario._outdir`). A failed simulation still writes
what it computed, with ``status = "failed"`` in ``meta.json``. A scenario with ``[sensors]``
also writes ``sensors/<name>.csv``, one stream per sensor (:func:`write_sensor_streams`).
The figures are the model's entry in :mod:`wmrsim.registry` plus the generic ones of
:mod:`wmrsim.viz`; the model's ``report`` and, for a robot table, its mobility and the
path-following checks go into ``meta.json``. Every figure is titled ``"<scenario> —
<quantity>"``; one that would be empty
or undefined is not written, and ``meta.json`` says why (``plots_skipped``: plot → reason).

A closed loop's outputs (CSV, figures, viewer, and so its exports) carry the plant's inputs
as applied (:func:`wmrsim.control.closed_loop.output_trajectory`); its report's checks
(:func:`~wmrsim.control.closed_loop.control_metrics`) go on the summary line and into
``meta.json`` (``verdict``, ``flags``), and a flagged run fails under ``[options] strict =
true``.
"""

from __future__ import annotations

import dataclasses
import platform
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import write_json
from .._signals import checkpoint
from ..errors import InputError
from ..registry import get_model_entry
from ..sim.trajectory import Trajectory
from ..viz.plots import Skipped, generic_figure, generic_skip_reason, render_generic
from ._outdir import INPUTS_DIR, OutputFolder, copy_inputs
from .load import Scenario, plant_of

__all__ = ["RunResult", "run_scenario", "check_animation", "drawing", "drawing_data", "figures",
           "INPUTS_DIR", "SENSORS_DIR", "write_sensor_streams"]


@dataclass
class RunResult:
    """What :func:`run_scenario` produced: the trajectory, files written, meta, timings."""

    scenario: Scenario
    trajectory: Trajectory
    folder: Path
    files: list[Path]
    meta: dict

    @property
    def ok(self) -> bool:
        return self.trajectory.ok


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("wmrsim", "jax", "jaxlib", "diffrax", "numpy", "sympy", "matplotlib"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


def _steer_columns(scn: Scenario) -> tuple[str, ...]:
    return tuple(scn.model.steer_columns)


def drawing(scn: Scenario):
    """The robot drawn in the scenario's generic ``path`` plot and animation (the model's
    entry in :mod:`wmrsim.registry`)."""
    return get_model_entry(scn.model.plant.name).drawing(*plant_of(scn), scn.robot)


def check_animation(scn: Scenario, animation: bool | None = None,
                    fmt: str | None = None) -> str | None:
    """The animation format a run will write (``None``: no animation).

    Raises :class:`InputError` before any work when ``fmt`` is not ``gif``/``mp4`` or an MP4
    is wanted and the ``ffmpeg`` program is not on ``PATH``.
    """
    want = scn.animation if animation is None else animation
    if not want:
        return None
    f = fmt or scn.fmt
    if f not in ("gif", "mp4"):
        raise InputError(f"format = {f!r}; expected 'gif' or 'mp4'", "argument fmt")
    if f == "mp4" and shutil.which("ffmpeg") is None:
        raise InputError("an MP4 animation needs the ffmpeg program on PATH, and none was "
                         "found; install ffmpeg, write a GIF (format = \"gif\") or skip the "
                         "animation", f"{scn.source}: output.format" if fmt is None
                         else "argument fmt")
    return f


def run_scenario(scn: Scenario, out_root: str | Path = "out", *, animation: bool | None = None,
                 fmt: str | None = None,
                 progress: Callable[[int, int], object] | None = None,
                 executor=None, html: bool = False,
                 plotly_src: str | None = None) -> RunResult:
    """Simulate a scenario and write its output folder ``out_root/<name>/``.

    The files are written into a hidden staging folder beside it, which replaces the previous
    ``<name>/`` only once complete (:mod:`wmrsim.scenario._outdir`): a run that raises, or is
    interrupted, leaves the previous results as they were.

    ``executor`` (optional, a ``concurrent.futures`` executor of worker processes, e.g. the
    command line's plot pool) renders the generic plots in parallel; the run waits for them
    before writing ``meta.json``.

    ``html``: also write ``viewer.html``, the interactive viewer (:mod:`.viewer`; needs
    plotly, ``pip install 'wmrsim[viewer]'``, checked before simulating); ``plotly_src``: the
    page loads plotly from that URL (relative to the page; a copy shared by the folders of
    ``out_root``, :func:`wmrsim.viz.html.shared_plotly`) instead of embedding it.

    Returns a :class:`RunResult`; ``result.ok`` is False when the simulation failed (the
    files then hold what was computed, and ``meta.json`` says why). An animation that cannot
    be written (MP4 without ``ffmpeg``) is an :class:`InputError` raised before simulating.
    """
    anim_fmt = check_animation(scn, animation, fmt)
    if html:
        from ..viz.html import _need_plotly

        _need_plotly()
    out = OutputFolder(out_root, scn.name, "meta.json")
    pending: list = []  # plot jobs in the worker processes, writing into the staging folder
    with out as staging:
        try:
            res = _run_into(scn, staging, anim_fmt, progress, executor, pending, html,
                            plotly_src)
            checkpoint()  # a signal whose raise was dropped: the folder is not swapped in
        except BaseException:
            # before the staging folder goes: no worker may still write into it (a cancelled
            # job never starts; a running one is waited for)
            for fu in pending:
                fu.cancel()
            if pending:
                from concurrent.futures import wait

                wait(pending)
            raise
    final = out.target
    res.folder, res.files = final, [final / f.name for f in res.files]
    return res


def _run_into(scn: Scenario, folder: Path, anim_fmt, progress, executor,
              pending: list, html: bool = False,
              plotly_src: str | None = None) -> RunResult:
    """The run proper, every file written into ``folder`` (the staging folder)."""
    timings: dict[str, float] = {}
    skipped: dict[str, str] = {}
    tic = time.perf_counter()
    if executor is not None:  # plots of the requested path need no simulation: start them now
        _write_plots(scn, None, folder, [], None, executor, only=_PATH_PLOTS, futures=pending,
                     skipped=skipped)
    early = list(pending)
    loader = _preload_drawing(scn, executor, anim_fmt)
    try:
        traj = scn.simulate()
    finally:
        if loader is not None:
            loader.join()
    timings["simulate_s"] = time.perf_counter() - tic
    checkpoint()
    raw = traj
    if _is_loop(scn):  # what the plant was driven with is what every output carries
        traj = scn.model.output_trajectory(traj)
    files: list[Path] = []
    traj.to_csv(folder / "trajectory.csv")
    files.append(folder / "trajectory.csv")

    meta: dict = {
        "scenario": {"name": scn.name, "source": scn.source, "description": scn.description,
                     "file": scn.raw},
        "model": traj.model,
        "params": traj.params,
        "solver": traj.stats.get("solver"),
        "stats": {k: v for k, v in traj.stats.items() if k != "solver_choice"},
        "status": traj.status,
        "message": traj.message,
        "t_span": list(scn.t_span),
        "columns": traj.summary()["columns"],
        "column_groups": traj.summary()["column_groups"],
    }
    if "solver_choice" in traj.stats:
        meta["solver_choice"] = traj.stats["solver_choice"]
    # the folder describes itself: what its viewer and exporters need, as data and copies
    copy, copied, not_copied = copy_inputs(scn.source, scn.raw, folder)
    meta["scenario"].update(copy=copy, files=copied)
    if copy is not None:
        files.append(folder / INPUTS_DIR)
    if not_copied:
        meta["scenario"]["not_copied"] = not_copied
    meta["pose_columns"] = list(plant_of(scn)[0].pose_names)
    meta["steer_columns"] = list(_steer_columns(scn))
    if scn.path is not None:
        meta["planned_path"] = {"t": np.asarray(scn.path.t, dtype=float).tolist(),
                                "pose": np.asarray(scn.path.pose, dtype=float).tolist()}
    # From here on the simulation's result is on disk: a report or a figure that fails is
    # recorded (meta.json: status "failed", report_failures) and costs only itself.
    failures: list[dict] = []
    guard = _Guard(failures)
    if scn.sensors and getattr(scn.model, "estimates_in_loop", False):
        # the loop drew its own measurements at its samples; a second draw would not be them
        meta["sensors"] = {"in_loop": sorted(scn.sensors), "note": (
            "the sensors measure inside the closed loop (estimator feedback = true): their "
            "samples are not written; the estimate is in trajectory.csv (est_*, std_*)")}
    elif scn.sensors:  # [sensors]: their streams in sensors/<name>.csv (docs/sensors.md)
        tic = time.perf_counter()
        with guard("the sensor streams (sensors/)"):
            meta["sensors"] = write_sensor_streams(scn, folder)
            files.append(folder / SENSORS_DIR)
            first = next(iter(meta["sensors"].values()))
            if first["status"] == "failed" and traj.status != "failed":
                # their own simulation failed where the run's did not: never a success
                failures.append({"stage": "the sensor streams (sensors/)", "error":
                                 f"their simulation failed: {first['message']}; the streams "
                                 f"end at t = {first['info']['until']:g} s"})
        timings["sensors_s"] = time.perf_counter() - tic
    if scn.robot is not None:
        with guard("the robot's mobility"):
            from ..kinematics.constraints import mobility

            meta["robot"] = {"name": scn.robot.name, "mobility": mobility(scn.robot).as_dict()}
    if scn.path is not None:
        with guard("the path report"):
            meta["path"] = _path_report(scn, traj, folder, files)
    checks = _loop_options(scn) if _is_loop(scn) else None
    report = None
    with guard("the model's report"):
        report = scn.model.report(raw, scn.params, **{k: v for k, v in checks.items()
                                                     if k != "strict"}) \
            if checks is not None else scn.model.report(traj, scn.params)
    if report and report.get("control") and traj.t.size:
        with guard("the reference warnings"):
            # what the reference asks beyond the plant's limits (warned before the run, too)
            from ..control.table import reference_warnings

            p = scn.params
            report["control"]["reference_warnings"] = reference_warnings(
                scn.model.plant, p.plant, p.reference, p.u_min, p.u_max,
                (float(traj.t[0]), float(traj.t[-1])))
    if report:
        meta["report"] = report
    violation = (report or {}).get("violation")
    if violation:  # e.g. wheels slipping: in the summary line; a failure under strict
        from ..sim.outcome import with_violation

        status, message = with_violation(traj.status, traj.message, violation["message"],
                                         violation["strict"])
        traj = dataclasses.replace(traj, status=status, message=message)
        meta.update(status=status, message=message)
    if traj.events:
        meta["events"] = list(traj.events)
    ctl = (report or {}).get("control")
    if ctl:  # closed loop: its tracking figures and flags in the summary line
        from ..control.closed_loop import summary_words

        traj = dataclasses.replace(traj, message=f"{traj.message}; {summary_words(ctl)}")
        meta["message"] = traj.message
        meta["verdict"] = ctl.get("verdict", "ok")
        if ctl.get("flags"):
            meta["flags"] = [f["message"] for f in ctl["flags"]]
            if checks["strict"]:  # a flagged run fails under [options] strict = true
                from ..sim.outcome import with_violation

                status, message = with_violation(traj.status, traj.message, "flagged: " + "; "
                                                 .join(meta["flags"]), True)
                traj = dataclasses.replace(traj, status=status, message=message)
                meta.update(status=status, message=message)

    tic = time.perf_counter()
    robot_drawing = None
    if "path" in scn.plots or anim_fmt is not None:
        with guard("the robot's drawing"):
            robot_drawing = drawing(scn)
    try:    # for the viewer and the exports; a model without one is drawn from its columns
        meta["drawing"] = drawing_data(scn, robot_drawing)
    except Exception as e:  # noqa: BLE001 - the folder says why it has no drawing
        meta["drawing"] = {"geometry": None, "why": f"{type(e).__name__}: {str(e)[:200]}"}
    _write_plots(scn, traj, folder, files, robot_drawing, executor,
                 skip=_PATH_PLOTS if early else (), futures=pending, skipped=skipped,
                 guard=guard)
    if skipped:
        meta["plots_skipped"] = dict(sorted(skipped.items()))
    timings["plots_s"] = time.perf_counter() - tic
    if anim_fmt is not None and traj.t.size >= 2:
        from ..viz import animate

        tic = time.perf_counter()
        f = folder / f"animation.{anim_fmt}"
        with guard(f"the animation ({f.name})", f):
            own = get_model_entry(scn.model.plant.name).animation
            if own is not None:
                own(scn.model.plant_trajectory(traj) if scn.model.is_closed_loop
                    else traj, *plant_of(scn), f, title=scn.name, look=scn.look, fps=scn.fps,
                    max_frames=scn.max_frames, fmt=anim_fmt, progress=progress)
            else:
                animate(traj, robot_drawing, f, fps=scn.fps, max_frames=scn.max_frames,
                        steer_columns=_steer_columns(scn) or None, fmt=anim_fmt,
                        progress=progress, title=scn.name)
            files.append(f)
        timings["animation_s"] = time.perf_counter() - tic
    if html:
        from .viewer import write_run_viewer

        tic = time.perf_counter()
        with guard("the viewer (viewer.html)", folder / "viewer.html"):
            files.append(write_run_viewer(scn, traj, folder, plotly_src=plotly_src))
        timings["viewer_s"] = time.perf_counter() - tic
    if pending:
        tic = time.perf_counter()
        for fu in pending:
            name = getattr(fu, "wmrsim_file", None)
            with guard(f"the plot {name.name}" if name else "a plot", name):
                fu.result()  # a plotting error in a worker is raised here
        timings["plots_wait_s"] = time.perf_counter() - tic
    # a failed figure is not among the files (nor on disk: the guard removed what it left)
    gone = {f.get("file") for f in failures}
    files[:] = [f for f in files if f.name not in gone]
    if failures:
        status = "failed"
        words = "; ".join(f"{f['stage']} failed: {f['error']}" for f in failures)
        message = (f"{traj.message}; {words} (the simulation's files are kept)")
        traj = dataclasses.replace(traj, status=status, message=message)
        meta.update(status=status, message=message, report_failures=failures)
    meta["timings"] = timings
    meta["versions"] = _versions()
    meta["files"] = [f.name for f in files] + ["meta.json"]
    write_json(folder / "meta.json", meta)
    files.append(folder / "meta.json")
    return RunResult(scn, traj, folder, files, meta)


#: The folder of a run's sensor streams (``<run>/sensors/<name>.csv``).
SENSORS_DIR = "sensors"


def write_sensor_streams(scn: Scenario, folder: Path) -> dict:
    """Simulate ``scn`` with its sensors (:func:`wmrsim.sensors.simulate_sensors`, the
    scenario's solver and tolerances, on the sensors' own instants) and write each stream to
    ``folder/sensors/<name>.csv`` (:func:`wmrsim.sensors.stream.write_stream_csv`). Returns
    what ``meta.json`` keeps under ``sensors``: name → ``{"kind", "file", "rows", "rate_hz",
    "columns"`` (column → unit), ``"settings"`` (the device's, as in the file),
    ``"info"`` (what the sensor did: fixes dropped, the bias it ended at, where the run
    ended — ``until`` [s]), and ``"status"`` and ``"message"`` of that simulation}.
    ``trajectory.csv`` is not this simulation's: it is the scenario's own run, on its own
    output grid (the run fails when the sensors' simulation fails and its own did not)."""
    from ..sensors import simulate_sensors
    from ..sensors.stream import write_stream_csv

    kw = {"solver": scn.solver, "rtol": scn.rtol, "atol": scn.atol, "dt": scn.dt,
          "max_steps": scn.max_steps}
    tr, streams = simulate_sensors(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params,
                                   sensors=scn.sensors, **kw)
    out_dir = folder / SENSORS_DIR
    out_dir.mkdir(exist_ok=True)
    meta = {}
    for name, s in streams.items():
        write_stream_csv(out_dir / f"{name}.csv", s)
        dev = scn.sensors[name]
        meta[name] = {"kind": s.kind, "file": f"{SENSORS_DIR}/{name}.csv",
                      "rows": int(s.t.size), "rate_hz": float(dev.rate_hz),
                      "columns": {"t": "s", **dict(zip(s.columns, s.units))},
                      "settings": _plain(dataclasses.asdict(dev)), "info": _plain(s.info),
                      "status": tr.status, "message": tr.message}
    return meta


def _plain(obj):
    """Tuples as lists, numpy numbers as floats: JSON-ready."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def drawing_data(scn: Scenario, robot_drawing=None) -> dict:
    """What ``meta.json`` keeps of the robot's drawing (``drawing``): ``geometry``, the
    drawing (default :func:`drawing`) as data (:func:`wmrsim.viz.draw.drawing_as_dict`, with
    the robot's wheel table where the wheels steer through it), and ``source``: ``"robot"``
    when it is drawn from the scenario's robot table (its wheels are then the exports' wheel
    frames), ``"model"`` when from the model's parameters."""
    from ..viz.draw import drawing_as_dict

    d = drawing(scn) if robot_drawing is None else robot_drawing
    table = _robot_table(scn) if d.coupling is not None else None
    return {"geometry": drawing_as_dict(d, table),
            "source": "robot" if scn.robot is not None else "model"}


def _robot_table(scn: Scenario) -> dict | None:
    """The scenario's robot table as read (an inline ``[robot]`` table, or the robot file's
    table with its default name), or None without a robot."""
    rd = (scn.raw or {}).get("robot")
    if isinstance(rd, dict):
        return dict(rd)
    if isinstance(rd, str) and scn.source not in ("", "<dict>"):
        from .files import read_toml

        p = Path(scn.source).parent / rd
        data = dict(read_toml(p))
        data.setdefault("name", p.stem)
        return data
    return None


def _is_loop(scn: Scenario) -> bool:
    return scn.model.is_closed_loop


def _loop_options(scn: Scenario) -> dict:
    """A closed loop's ``[options]`` (strict, goal tolerances;
    :func:`wmrsim.control.closed_loop.report_options`), from the scenario file."""
    from ..control.closed_loop import report_options

    opts = (scn.raw or {}).get("options")
    return report_options(opts if isinstance(opts, dict) else {})


def _preload_drawing(scn: Scenario, executor, anim_fmt):
    """A started thread importing matplotlib (:func:`~wmrsim.viz.plots.preload`) while the
    scenario simulates, when this process will draw — the model's own figures, the
    animation, or every plot without an ``executor`` — and matplotlib is not loaded yet;
    else None. The simulation's XLA compile and the loading of a saved program release the
    interpreter, so the import runs beside them on another core; the caller joins the thread
    once the simulation is done."""
    import sys
    import threading

    if "matplotlib.figure" in sys.modules:
        return None
    own = set(_own_plots(scn)) & set(scn.plots)
    if not (own or anim_fmt is not None or (executor is None and scn.plots)):
        return None
    from ..viz.plots import preload

    t = threading.Thread(target=preload, name="wmrsim-preload-matplotlib")
    t.start()
    return t


def _path_report(scn: Scenario, traj: Trajectory, folder: Path, files: list[Path]) -> dict:
    from ..inputs.wheel_speeds import path_error, reconstruct, write_wheel_speeds_csv

    ws = scn.wheel_speeds
    t_rows, values = ws.table()
    write_wheel_speeds_csv(folder / "wheel_speeds.csv", t_rows, values, ws.names)
    files.append(folder / "wheel_speeds.csv")
    pp = scn.path
    rep: dict = {"samples": int(pp.t.size), "method": ws.method, "hold": ws.hold,
                 "max_unrealisable_twist": float(np.abs(ws.residual).max())
                 if ws.residual.size else 0.0,
                 "ik": ws.ik, "max_rolling_violation": ws.max_rolling_violation,
                 "ik_difference": ws.ik_difference}
    note = ws.ik_note()
    if note:
        rep["note"] = note
    # Reconstruction 1: the compiled ODE simulation, sampled at the path's times.
    if traj.ok:
        pose = np.column_stack([np.interp(pp.t, traj.t, traj[n]) for n in ("x", "y", "theta")])
        rep["reconstruction_ode"] = path_error(pp, pose)
    # Reconstruction 2: exact arc integration of the same speeds (independent check).
    steer = [0.0] * len(scn.robot.groups) if scn.robot.groups else None
    rec = reconstruct(scn.robot, ws.t, ws.phi_dot, pp.pose[0], steer=steer, hold=ws.hold)
    rep["reconstruction_exact"] = path_error(pp, rec)
    return rep


_PATH_PLOTS = ("poses", "wheel_speeds")


def _step_inputs(scn: Scenario) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The scenario's zero-order-hold inputs (tables with ``interp = "previous"``, the
    wheel-speed tables of a path scenario held so, constants): name → ``(ts, values)`` as
    plain arrays, for the inputs plot to draw as steps on those breakpoints. None for a
    closed loop: its inputs plot shows the inputs as applied, not its feedforward tables."""
    out = {}
    if _is_loop(scn):
        return out
    for name, sig in scn.inputs.items():
        if getattr(sig, "interp", None) != "previous":
            continue
        ts = np.atleast_1d(np.asarray(sig.ts, dtype=float))
        vs = np.atleast_1d(np.asarray(sig.values, dtype=float))
        if ts.ndim == 1 and vs.shape == ts.shape:  # not a batch of robots
            out[name] = (ts, vs)
    return out


def _generic_job(scn: Scenario, traj: Trajectory | None, kind: str, robot_drawing):
    """The plain-data arguments of :func:`~wmrsim.viz.plots.render_generic` (after the path)
    and its keywords, for the generic plot ``kind``."""
    args = (traj, robot_drawing, _steer_columns(scn) or None,
            None if scn.path is None else scn.path.pose,
            None if scn.wheel_speeds is None else
            (*scn.wheel_speeds.table(), list(scn.wheel_speeds.names)))
    return args, {"title": scn.name, "steps": _step_inputs(scn) if kind == "inputs" else None}


def _own_plots(scn: Scenario) -> dict:
    """The model's own figures by name (a closed loop adds ``control``)."""
    own = dict(get_model_entry(scn.model.plant.name).plots)
    if scn.model.is_closed_loop:
        from ..viz.control import figure_control

        own["control"] = figure_control
    return own


def _own_figure(scn: Scenario, traj: Trajectory, kind: str):
    if kind == "control":
        return _own_plots(scn)[kind](traj, scn.model, scn.params, title=scn.name)
    if scn.model.is_closed_loop:  # the plant's figures of the plant's columns
        traj = scn.model.plant_trajectory(traj, reference=True)   # and the reference
    return get_model_entry(scn.model.plant.name).plots[kind](traj, *plant_of(scn),
                                                       title=scn.name, look=scn.look)


def figures(scn: Scenario, traj: Trajectory, robot_drawing=None) -> dict:
    """Every figure a run of ``scn`` writes, drawn from ``traj`` but not saved: plot name →
    matplotlib ``Figure``, or :class:`~wmrsim.viz.plots.Skipped` (with its reason) for one
    that the run leaves out. ``robot_drawing``: the robot in the ``path`` plot (default:
    :func:`drawing`)."""
    own = _own_plots(scn)
    if robot_drawing is None and "path" in scn.plots:
        robot_drawing = drawing(scn)
    out: dict = {}
    for kind in scn.plots:
        if kind in own:
            out[kind] = _own_figure(scn, traj, kind)
            continue
        args, kw = _generic_job(scn, traj, kind, robot_drawing)
        why = generic_skip_reason(kind, traj, args[3], args[4])
        out[kind] = Skipped(why) if why else generic_figure(kind, *args, **kw)
    return out


def _write_plots(scn: Scenario, traj: Trajectory | None, folder: Path, files: list[Path],
                 robot_drawing, executor=None, only=None, skip=(), futures=None,
                 skipped=None, guard=None) -> list:
    """Write the scenario's plots; returns futures when ``executor`` renders the generic ones
    (appended to ``futures`` when given, as each is submitted). A plot that would be empty
    or undefined is not written; its reason goes into ``skipped`` (plot → reason).

    Generic plots need only plain data (the trajectory, the drawing, the path, the step
    inputs), so with an ``executor`` (worker processes) they are rendered in parallel with
    the rest of the run; the model's own figures (:mod:`wmrsim.registry`) take the model and
    are drawn here. ``guard`` (a :class:`_Guard`): a figure that fails to be drawn here is
    recorded there and left out, the others are drawn; without one, the error is raised. Each
    future has the plot's path as ``wmrsim_file``.
    """
    if not scn.plots:
        return []
    own = _own_plots(scn)
    futures = [] if futures is None else futures
    skipped = {} if skipped is None else skipped
    for kind in scn.plots:
        f = folder / f"{kind}.png"
        if (only is not None and kind not in only) or kind in skip:
            if kind in skip and kind not in skipped:
                files.append(f)
            continue
        with (guard(f"the plot {f.name}", f) if guard is not None else _no_guard()):
            if kind in own:
                from ..viz import plots as P

                fig = _own_figure(scn, traj, kind)
                if isinstance(fig, Skipped):
                    skipped[kind] = fig.reason
                    continue
                P.save_figure(fig, f)
            else:
                args, kw = _generic_job(scn, traj, kind, robot_drawing)
                why = generic_skip_reason(kind, traj, args[3], args[4])
                if why is not None:
                    skipped[kind] = why
                    continue
                if executor is None:
                    render_generic(kind, f, *args, **kw)
                else:
                    fu = executor.submit(render_generic, kind, f, *args, **kw)
                    fu.wmrsim_file = f
                    futures.append(fu)
            files.append(f)
    return futures


def _no_guard():
    import contextlib

    return contextlib.nullcontext()


class _Guard:
    """``with guard(stage, file=None):`` — an :class:`Exception` inside (not a signal's
    :class:`KeyboardInterrupt`, which unwinds the run) is recorded in ``failures`` as
    ``{"stage", "error"[, "file"]}`` and swallowed; ``file`` (the path the stage writes), if
    given, is removed should the stage have left it. For the stages after a simulation (its
    report, figures, animation, viewer): their failure keeps the simulation's result."""

    def __init__(self, failures: list[dict]):
        self.failures = failures

    def __call__(self, stage: str, file: Path | None = None):
        import contextlib

        @contextlib.contextmanager
        def ctx():
            try:
                yield
            except Exception as e:  # noqa: BLE001 - recorded; the result is kept
                text = str(e).strip().splitlines()
                rec = {"stage": stage, "error": f"{type(e).__name__}: "
                       f"{text[0][:300] if text else ''}".rstrip(": ")}
                if file is not None:
                    rec["file"] = Path(file).name
                    Path(file).unlink(missing_ok=True)
                self.failures.append(rec)

        return ctx()
