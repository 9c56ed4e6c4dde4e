"""Scenario files (TOML): schema, strict loading, running, and the output folder.

A scenario names a model, a robot (file or inline table), initial state, inputs, simulation
settings and the outputs wanted. See ``docs/scenarios.md`` for the format with one example per
model. Loading is strict: an unknown key, an unknown name or a value of the wrong type is an
:class:`~wmrsim.errors.InputError` naming the file, the key and what was expected (with a
suggestion for near misses). Nothing in a file is evaluated: numbers may be written as
arithmetic of numbers and ``pi`` (:mod:`wmrsim.expr`).

:func:`run_scenario` writes ``<out>/<name>/``: ``trajectory.csv``, ``meta.json``, PNG plots,
``animation.gif`` (or ``.mp4``), and for path scenarios ``wheel_speeds.csv``. Every file is
written whole or not at all. A failed simulation still writes what it computed, with
``status = "failed"`` in ``meta.json``.
"""

from __future__ import annotations

import platform
import shutil
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, suggest
from ..expr import parse_quantity
from ..kinematics.robot import Robot, load_robot, robot_from_dict
from ..registry import get_model_entry
from ..sim.solvers import get_solver
from ..sim.trajectory import Trajectory, write_json

if TYPE_CHECKING:
    from ..inputs.signals import Table

__all__ = ["Scenario", "RunResult", "load_scenario", "scenario_from_dict", "run_scenario",
           "check_animation", "find_scenarios"]

_TOP = {"name", "description", "model", "robot", "options", "params", "initial", "inputs",
        "path", "simulation", "output"}
_SIM = {"t_end", "t_span", "solver", "rtol", "atol", "dt", "dt_out", "max_steps"}
_OUT = {"plots", "animation", "fps", "max_frames", "format"}
PLOTS = ("path", "states", "inputs", "derived", "poses", "wheel_speeds")

#: Model-specific plots: model name → {plot name: "module:function"}; the function takes
#: ``(scenario, trajectory)`` and returns a matplotlib Figure. They are offered in
#: ``output.plots`` for that model and drawn by default.
MODEL_PLOTS: dict[str, dict[str, str]] = {
    "trailers": {"segment_paths": "wmrsim.viz.trailers:scenario_segment_paths",
                 "joint_angles": "wmrsim.viz.trailers:scenario_joint_angles",
                 "offtracking": "wmrsim.viz.trailers:scenario_offtracking"},
    **{m: {k: f"wmrsim.viz.skid_steer:plot_{k}" for k in
           ("trajectory", "velocities", "friction", "energy")}
       for m in ("skid_steer", "skid_steer_slip")},
}

#: Model-specific animations: model name → "module:function" with the signature
#: ``fn(scenario, trajectory, path, *, fmt, progress)``; the default animates one rigid body.
MODEL_ANIMATIONS: dict[str, str] = {
    "trailers": "wmrsim.viz.trailers:scenario_animation",
    "skid_steer": "wmrsim.viz.skid_steer:scenario_animation",
    "skid_steer_slip": "wmrsim.viz.skid_steer:scenario_animation",
}


def _resolve(ref: str):
    import importlib

    mod, fn = ref.split(":")
    return getattr(importlib.import_module(mod), fn)
_PATH_EXTRA = {"method", "file", "ts", "t0"}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, ready to run (see module docstring)."""

    name: str
    source: str
    model: object
    params: object
    x0: dict[str, float]
    inputs: dict[str, Table]
    t_span: tuple[float, float]
    solver: str = "dopri5"
    rtol: float = 1e-6
    atol: float = 1e-9
    dt: float | None = None
    dt_out: float | None = None
    max_steps: int = 100_000
    robot: Robot | None = None
    description: str = ""
    plots: tuple[str, ...] = ()
    animation: bool = True
    fps: float = 20.0
    max_frames: int = 200
    fmt: str = "gif"
    path: object = None  # paths.PosePath
    wheel_speeds: object = None  # paths.WheelSpeeds
    raw: dict = field(default_factory=dict)


def _keys(d: Mapping, allowed: set[str], where: str) -> None:
    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {type(d).__name__}", where)
    for k in d:
        if k not in allowed:
            raise InputError(f"unknown key {k!r}{suggest(k, allowed)}; allowed: "
                             f"{', '.join(sorted(allowed))}", where)


def _num(v, where: str, positive: bool = False) -> float:
    return parse_quantity(v, where, positive=positive).value


def read_toml(path: str | Path) -> dict:
    """Parse a scenario TOML file; :class:`InputError` naming the file when it is missing, a
    folder, not UTF-8 or not valid TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except IsADirectoryError:
        raise InputError("is a folder; expected a scenario .toml file", str(p)) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", str(p)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file. Errors name the file and the key."""
    p = Path(path)
    data = read_toml(p)
    try:
        return scenario_from_dict(data, base=p.parent, default_name=p.stem, source=str(p))
    except InputError as e:
        if e.where and e.where.startswith(str(p)):
            raise
        raise e.within(str(p)) from None


def scenario_from_dict(data: Mapping, base: Path | None = None, default_name: str = "scenario",
                       source: str = "<dict>") -> Scenario:
    """Validate a parsed scenario table (see :func:`load_scenario`)."""
    from ..inputs.signals import Table, parse_signal  # equinox (and so jax) only when building

    base = base or Path.cwd()
    _keys(data, _TOP, "scenario")
    name = data.get("name", default_name)
    if (not isinstance(name, str) or not name or name in (".", "..")
            or any(c in name for c in "/\\") or not name.isprintable()):
        raise InputError(f"name = {name!r}; expected a plain folder name (a string without "
                         "/, \\ or control characters)", "name")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise InputError(f"description = {desc!r}; expected a string", "description")
    if "model" not in data:
        raise InputError("missing key 'model'", "model")
    entry = get_model_entry(data["model"], "model")
    robot = None
    robot_where = "robot"
    if "robot" in data:
        rd = data["robot"]
        if isinstance(rd, str):
            rp = base / rd
            robot_where = f"robot = {rd!r}"
            try:
                robot = load_robot(rp)
            except InputError as e:  # name the key that pointed at the robot file
                raise e.within(robot_where) from None
            except (OSError, UnicodeDecodeError) as e:
                raise InputError(f"cannot read the robot file {str(rp)!r}: "
                                 f"{getattr(e, 'strerror', None) or e}", robot_where) from None
        else:
            robot = robot_from_dict(rd, "robot")
    elif entry.needs_robot:
        raise InputError(f"the {entry.name} model needs a robot (a file name or an inline "
                         "table)", "robot")
    model, params = _build_model(entry, robot, data, robot_where)

    sim = data.get("simulation", {})
    _keys(sim, _SIM, "simulation")
    solver = str(sim.get("solver", "dopri5"))
    # "auto": explicit or implicit from a stiffness estimate (wmrsim.solver_choice)
    info = get_solver("dopri5" if solver == "auto" else solver, "simulation.solver")
    rtol = _num(sim.get("rtol", 1e-6), "simulation.rtol", True)
    atol = _num(sim.get("atol", 1e-9), "simulation.atol", True)
    dt = _num(sim["dt"], "simulation.dt", True) if "dt" in sim else None
    if not info.adaptive and dt is None:
        raise InputError(f"solver {solver!r} has a fixed step: give dt [s]", "simulation.dt")
    dt_out = _num(sim["dt_out"], "simulation.dt_out", True) if "dt_out" in sim else None
    max_steps = sim.get("max_steps", 100_000)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InputError(f"max_steps = {max_steps!r}; expected a positive integer",
                         "simulation.max_steps")

    path_obj = speeds = None
    inputs_data = data.get("inputs", {})
    if not isinstance(inputs_data, Mapping):
        raise InputError("expected a table of input name = signal", "inputs")
    inputs: dict[str, Table] = {}
    if "path" in data:
        if entry.name != "wheeled":
            raise InputError("path following needs the 'wheeled' model (wheel speeds from the "
                             "path by inverse kinematics)", "path")
        path_obj, speeds = _path_inputs(data["path"], robot, base)
        t_rows, values = speeds.table()
        for j, n in enumerate(speeds.names):
            inputs[n] = Table(np.asarray(t_rows, float), np.asarray(values[:, j], float),
                              "previous" if speeds.hold == "previous" else "linear")
    for k, v in inputs_data.items():
        if k not in model.input_names:
            raise InputError(f"unknown input {k!r}{suggest(k, model.input_names)}; the "
                             f"{entry.name} model's inputs are: {', '.join(model.input_names)}",
                             f"inputs.{k}")
        if k in inputs:
            raise InputError("this input is computed from [path]; do not also give it",
                             f"inputs.{k}")
        inputs[k] = parse_signal(v, f"inputs.{k}")
    missing = [n for n in model.input_names if n not in inputs]
    if missing:
        raise InputError(f"missing input(s) {', '.join(missing)} (the {entry.name} model's "
                         f"inputs are: {', '.join(model.input_names)})", "inputs")

    init = data.get("initial", {})
    if not isinstance(init, Mapping):
        raise InputError("expected a table of state name = value", "initial")
    x0 = {}
    for k, v in init.items():
        if k not in model.state_names:
            raise InputError(f"unknown state {k!r}{suggest(k, model.state_names)}; states: "
                             f"{', '.join(model.state_names)}", f"initial.{k}")
        x0[k] = _num(v, f"initial.{k}")
    if path_obj is not None:
        for k, v in zip(("x", "y", "theta"), path_obj.pose[0]):
            x0.setdefault(k, float(v))

    if "t_span" in sim and "t_end" in sim:
        raise InputError("give t_end or t_span, not both", "simulation")
    if "t_span" in sim:
        ts_ = sim["t_span"]
        if not isinstance(ts_, list) or len(ts_) != 2:
            raise InputError(f"t_span = {ts_!r}; expected [t0, t1]", "simulation.t_span")
        t_span = (_num(ts_[0], "simulation.t_span[0]"), _num(ts_[1], "simulation.t_span[1]"))
    elif "t_end" in sim:
        t_span = (0.0, _num(sim["t_end"], "simulation.t_end", True))
    elif path_obj is not None:
        t_span = (float(path_obj.t[0]), float(path_obj.t[-1]))
    else:
        raise InputError("missing t_end (s) or t_span", "simulation")
    if not t_span[1] > t_span[0]:
        raise InputError(f"t_span = {list(t_span)}; expected t0 < t1", "simulation.t_span")

    out = data.get("output", {})
    _keys(out, _OUT, "output")
    extra = MODEL_PLOTS.get(model.name, {})
    default_plots = [k for k in model.default_plots
                     if k != "derived" or model.derived_names] + list(extra)
    if path_obj is not None:
        default_plots += ["poses", "wheel_speeds"]
    plots = out.get("plots", default_plots)
    if not isinstance(plots, list):
        raise InputError(f"plots = {plots!r}; expected a list of {', '.join(PLOTS)}",
                         "output.plots")
    for pl in plots:
        if pl not in PLOTS and pl not in extra:
            known = PLOTS + tuple(extra)
            raise InputError(f"unknown plot {pl!r}{suggest(str(pl), known)}; expected some of "
                             f"{', '.join(known)}", "output.plots")
        if pl in ("poses", "wheel_speeds") and path_obj is None:
            raise InputError(f"plot {pl!r} needs a [path]", "output.plots")
    anim = out.get("animation", True)
    if not isinstance(anim, bool):
        raise InputError(f"animation = {anim!r}; expected true or false", "output.animation")
    fps = _num(out.get("fps", 20), "output.fps", True)
    max_frames = out.get("max_frames", 200)
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
        raise InputError(f"max_frames = {max_frames!r}; expected an integer ≥ 2",
                         "output.max_frames")
    fmt = out.get("format", "gif")
    if fmt not in ("gif", "mp4"):
        raise InputError(f"format = {fmt!r}; expected 'gif' or 'mp4'", "output.format")

    return Scenario(
        name=name, source=source, model=model, params=params, x0=x0, inputs=inputs,
        t_span=t_span, solver=solver, rtol=rtol, atol=atol, dt=dt, dt_out=dt_out,
        max_steps=max_steps, robot=robot, description=desc,
        plots=tuple(plots), animation=anim, fps=fps, max_frames=max_frames, fmt=fmt,
        path=path_obj, wheel_speeds=speeds, raw=dict(data),
    )


def _build_model(entry, robot: Robot | None, data: Mapping, robot_where: str = "robot"):
    from ..models.base import Model

    cls = entry.load()
    pdata, odata = data.get("params", {}), data.get("options", {})
    if not isinstance(pdata, Mapping):
        raise InputError("expected a table of parameter = value", "params")
    if not isinstance(odata, Mapping):
        raise InputError("expected a table of option = value", "options")
    if robot is not None and not getattr(cls, "needs_robot", False) and \
            cls.from_scenario.__func__ is Model.from_scenario.__func__:
        raise InputError(f"the {entry.name} model takes no robot table", "robot")
    return cls.from_scenario(robot, pdata, odata, robot_where)


def _path_inputs(pd, robot: Robot, base: Path):
    from ..inputs import paths

    if not isinstance(pd, Mapping):
        raise InputError("expected a table", "path")
    method = pd.get("method", "difference")
    if method not in paths.METHODS:
        raise InputError(f"method = {method!r}{suggest(str(method), paths.METHODS)}; expected "
                         f"one of {', '.join(paths.METHODS)}", "path.method")
    if "file" in pd:
        extra = set(pd) - _PATH_EXTRA
        if extra:
            raise InputError(f"unknown key {sorted(extra)[0]!r} (a path from a file takes "
                             "file, ts, t0, method)", "path")
        ts = _num(pd["ts"], "path.ts", True) if "ts" in pd else None
        t0 = _num(pd.get("t0", 0), "path.t0")
        if not isinstance(pd["file"], str):
            raise InputError(f"file = {pd['file']!r}; expected a CSV file name", "path.file")
        try:
            pp = paths.load_path_csv(base / pd["file"], ts=ts, t0=t0)
        except InputError as e:  # name the key that pointed at the file
            raise e.within(f"path.file = {pd['file']!r}") from None
    else:
        pp = paths.path_from_dict({k: v for k, v in pd.items() if k != "method"}, "path")
    steer = [0.0] * len(robot.groups) if robot.groups else None
    return pp, paths.wheel_speeds(robot, pp, method, steer=steer)


def is_sweep_file(path) -> bool:
    """True when the TOML file at ``path`` has a top-level ``[sweep]`` table (run it with
    :func:`wmrsim.sweep.run_sweep`). Unreadable files are False: the loader reports them."""
    try:
        return "sweep" in tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False


def find_scenarios(targets) -> list[Path]:
    """Scenario files from files and folders (folders: every ``*.toml`` below them that has a
    top-level ``model`` key — robot files are skipped), sorted, without duplicates."""
    out: list[Path] = []
    for t in targets:
        p = Path(t)
        if p.is_dir():
            for f in sorted(p.rglob("*.toml")):
                try:
                    if "model" in tomllib.loads(f.read_text(encoding="utf-8")):
                        out.append(f)
                except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                    out.append(f)  # reported as bad input when loaded
        elif p.exists():
            out.append(p)
        else:
            raise InputError("no such file or folder", str(p))
    seen, uniq = set(), []
    for f in out:
        if f.resolve() not in seen:
            seen.add(f.resolve())
            uniq.append(f)
    return uniq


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


def _drawing(scn: Scenario):
    from ..viz import draw

    if scn.robot is not None:
        return draw.drawing_from_robot(scn.robot)
    if getattr(scn.model, "name", "") == "bicycle":
        p = scn.params
        d, b, r = float(p.d), float(p.b) or 0.3 * float(p.d), float(p.r)
        tric = robot_from_dict({"name": "tricycle", "wheels": [
            {"name": "L", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": b, "r": r},
            {"name": "R", "type": "fixed", "alpha": "pi/2", "beta": 0, "l": -b, "r": r},
            {"name": "F", "type": "steered", "alpha": 0, "beta": "pi/2", "l": d, "r": r,
             "driven": False}]})
        return draw.drawing_from_robot(tric)
    return draw.unicycle_drawing()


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
                 executor=None) -> RunResult:
    """Simulate a scenario and write its output folder ``out_root/<name>/``.

    ``executor`` (optional, e.g. :func:`plot_pool`) renders the generic plots in parallel; the
    run waits for them before writing ``meta.json``.

    Returns a :class:`RunResult`; ``result.ok`` is False when the simulation failed (the
    files then hold what was computed, and ``meta.json`` says why). An animation that cannot
    be written (MP4 without ``ffmpeg``) is an :class:`InputError` raised before simulating.
    """
    from ..sim.integrate import simulate

    anim_fmt = check_animation(scn, animation, fmt)
    folder = Path(out_root) / scn.name
    folder.mkdir(parents=True, exist_ok=True)
    _remove_previous_outputs(folder)
    timings: dict[str, float] = {}
    tic = time.perf_counter()
    solver, choice = scn.solver, None
    if solver == "auto":
        from ..sim.stiffness import choose_solver

        solver, choice = choose_solver(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params)
    early: list = []
    if executor is not None:  # plots of the requested path need no simulation: start them now
        early = _write_plots(scn, None, folder, [], None, executor, only=_PATH_PLOTS)
    traj = simulate(scn.model, scn.x0, scn.inputs, scn.t_span, scn.params, solver=solver,
                    rtol=scn.rtol, atol=scn.atol, dt=scn.dt, dt_out=scn.dt_out,
                    max_steps=scn.max_steps)
    timings["simulate_s"] = time.perf_counter() - tic
    files: list[Path] = []
    traj.to_csv(folder / "trajectory.csv")
    files.append(folder / "trajectory.csv")

    meta: dict = {
        "scenario": {"name": scn.name, "source": scn.source, "description": scn.description,
                     "file": scn.raw},
        "model": traj.model,
        "params": traj.params,
        "solver": traj.stats.get("solver"),
        "stats": traj.stats,
        "status": traj.status,
        "message": traj.message,
        "t_span": list(scn.t_span),
        "columns": traj.summary()["columns"],
    }
    if choice is not None:
        meta["solver_choice"] = choice
    if scn.robot is not None:
        from ..kinematics import constraints as kinematics

        meta["robot"] = {"name": scn.robot.name, "mobility": kinematics.mobility(
            scn.robot).as_dict()}
    if scn.path is not None:
        meta["path"] = _path_report(scn, traj, folder, files)
    report = scn.model.report(traj, scn.params)
    if report:
        meta["report"] = report
    if traj.events:
        meta["events"] = list(traj.events)

    tic = time.perf_counter()
    drawing = _drawing(scn) if ("path" in scn.plots or anim_fmt is not None) else None
    futures = early + _write_plots(scn, traj, folder, files, drawing, executor,
                                   skip=_PATH_PLOTS if early else ())
    timings["plots_s"] = time.perf_counter() - tic
    if anim_fmt is not None and traj.t.size >= 2:
        from ..viz import animate

        tic = time.perf_counter()
        f = folder / f"animation.{anim_fmt}"
        if scn.model.name in MODEL_ANIMATIONS:
            _resolve(MODEL_ANIMATIONS[scn.model.name])(scn, traj, f, fmt=anim_fmt,
                                                      progress=progress)
        else:
            animate(traj, drawing, f, fps=scn.fps, max_frames=scn.max_frames,
                    steer_columns=_steer_columns(scn) or None, fmt=anim_fmt,
                    progress=progress, title=scn.name)
        files.append(f)
        timings["animation_s"] = time.perf_counter() - tic
    if futures:
        tic = time.perf_counter()
        for fu in futures:
            fu.result()  # re-raises a plotting error here
        timings["plots_wait_s"] = time.perf_counter() - tic
    meta["timings"] = timings
    meta["versions"] = _versions()
    meta["files"] = [f.name for f in files] + ["meta.json"]
    write_json(folder / "meta.json", meta)
    files.append(folder / "meta.json")
    return RunResult(scn, traj, folder, files, meta)


def _remove_previous_outputs(folder: Path) -> None:
    """Delete the files a previous run listed in its ``meta.json`` (and nothing else), so a
    rerun with fewer outputs (e.g. ``--no-animation``) leaves no stale files behind."""
    import json

    meta = folder / "meta.json"
    try:
        names = json.loads(meta.read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        return
    for n in names:
        if isinstance(n, str) and n == Path(n).name and not n.startswith("."):
            try:
                (folder / n).unlink()
            except (FileNotFoundError, IsADirectoryError, PermissionError):
                pass


def _path_report(scn: Scenario, traj: Trajectory, folder: Path, files: list[Path]) -> dict:
    from ..inputs import paths

    ws = scn.wheel_speeds
    t_rows, values = ws.table()
    paths.write_wheel_speeds_csv(folder / "wheel_speeds.csv", t_rows, values, ws.names)
    files.append(folder / "wheel_speeds.csv")
    pp = scn.path
    rep: dict = {"samples": int(pp.t.size), "method": ws.method, "hold": ws.hold,
                 "max_unrealisable_twist": float(np.abs(ws.residual).max())
                 if ws.residual.size else 0.0}
    # Reconstruction 1: the compiled ODE simulation, sampled at the path's times.
    if traj.ok:
        pose = np.column_stack([np.interp(pp.t, traj.t, traj[n]) for n in ("x", "y", "theta")])
        rep["reconstruction_ode"] = paths.path_error(pp, pose)
    # Reconstruction 2: exact arc integration of the same speeds (independent check).
    steer = [0.0] * len(scn.robot.groups) if scn.robot.groups else None
    rec = paths.reconstruct(scn.robot, ws.t, ws.phi_dot, pp.pose[0], steer=steer, hold=ws.hold)
    rep["reconstruction_exact"] = paths.path_error(pp, rec)
    return rep


_PATH_PLOTS = ("poses", "wheel_speeds")


def _write_plots(scn: Scenario, traj: Trajectory | None, folder: Path, files: list[Path],
                 drawing, executor=None, only=None, skip=()) -> list:
    """Write the scenario's plots; returns futures when ``executor`` renders the generic ones.

    Generic plots need only plain data (the trajectory, the drawing, the path), so with an
    ``executor`` (a process pool, see :func:`plot_pool`) they are rendered in parallel with the
    rest of the run; model-specific plots take the scenario itself and are drawn here.
    """
    if not scn.plots:
        return []
    model = scn.model
    futures = []
    for kind in scn.plots:
        f = folder / f"{kind}.png"
        if (only is not None and kind not in only) or kind in skip:
            if kind in skip:
                files.append(f)
            continue
        if kind in MODEL_PLOTS.get(model.name, {}):
            from ..viz import plots as P

            P.save_figure(_resolve(MODEL_PLOTS[model.name][kind])(scn, traj), f)
        else:
            job = (kind, f, traj, drawing, _steer_columns(scn) or None,
                   None if scn.path is None else scn.path.pose,
                   None if scn.wheel_speeds is None else
                   (*scn.wheel_speeds.table(), list(scn.wheel_speeds.names)))
            if executor is None:
                _plot_job(*job)
            else:
                futures.append(executor.submit(_plot_job, *job))
        files.append(f)
    return futures


def _plot_job(kind, f, traj, drawing, steer_columns, pose, speeds) -> None:
    """Render one generic plot to ``f`` (module-level: runs in a plot worker process too)."""
    from ..viz import plots as P

    if kind == "path":
        fig = P.plot_path(traj, drawing=drawing, steer_columns=steer_columns)
        if pose is not None:
            ax = fig.axes[0]
            ax.plot(pose[:, 0], pose[:, 1], "k.", ms=4, label="requested poses")
            ax.legend(loc="upper right", fontsize="small")
    elif kind in ("states", "inputs", "derived"):
        names = {"states": traj.state_names, "inputs": traj.input_names,
                 "derived": traj.derived_names}[kind]
        fig = P.plot_columns(traj, list(names))
    elif kind == "poses":
        fig = P.plot_poses(pose[:, 0], pose[:, 1], pose[:, 2])
    elif kind == "wheel_speeds":
        t_rows, values, names = speeds
        fig = P.plot_wheel_speeds(t_rows, values, names)
    else:
        raise InputError(f"unknown plot {kind!r}", "output.plots")
    P.save_figure(fig, f)


def _warm_plot_worker() -> None:
    from ..viz import plots as P

    P.new_figure()


def plot_pool():
    """A two-process pool that renders plots in parallel with simulation and animation.

    Made with ``fork`` *before* JAX is imported in this process (forking after would be
    unsafe), and warmed up at once (matplotlib imported in the worker while the main process
    imports JAX). Returns None where ``fork`` is unavailable; callers then plot in-process.
    """
    import multiprocessing as mp
    import sys
    from concurrent.futures import ProcessPoolExecutor

    if "jax" in sys.modules or "fork" not in mp.get_all_start_methods():
        return None
    ex = ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("fork"),
                             initializer=_warm_plot_worker)
    ex.submit(int)  # start the workers now (they import matplotlib while JAX loads here)
    ex.submit(int)
    return ex


def _accepts(fn, name: str) -> bool:
    import inspect

    return name in inspect.signature(fn).parameters

