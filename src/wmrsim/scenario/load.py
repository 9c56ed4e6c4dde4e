"""Scenario files (TOML): the schema and strict loading into a :class:`Scenario`.

A scenario names a model, a robot (file or inline table), initial state, inputs, simulation
settings and the outputs wanted. See ``docs/scenarios.md`` for the format with one example per
model. Loading is strict: an unknown key, an unknown name or a value of the wrong type is an
:class:`~wmrsim.errors.InputError` naming the file, the key and what was expected (with a
suggestion for near misses). Nothing in a file is evaluated: numbers may be written as
arithmetic of numbers and ``pi`` (:mod:`wmrsim.expr`). The model's own tables (``[params]``,
``[options]``) are read by its reader (:mod:`wmrsim.scenario.readers`, named in
:mod:`wmrsim.registry`). Running a scenario is :func:`wmrsim.scenario.run.run_scenario`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, suggest
from ..expr import parse_quantity
from ..kinematics.robot import Robot, load_robot, robot_from_dict
from ..registry import GENERIC_PLOTS, get_model_entry
from ..sim.solvers import get_solver
from .files import read_toml

if TYPE_CHECKING:
    from ..inputs.paths import PosePath
    from ..inputs.signals import Signal
    from ..inputs.wheel_speeds import WheelSpeeds
    from ..models.base import Model

__all__ = ["Scenario", "load_scenario", "scenario_from_dict"]

_TOP = {"name", "description", "model", "robot", "options", "params", "initial", "inputs",
        "path", "simulation", "output"}
_SIM = {"t_end", "t_span", "solver", "rtol", "atol", "dt", "dt_out", "max_steps"}
_OUT = {"plots", "animation", "fps", "max_frames", "format"}

_PATH_EXTRA = {"method", "ik", "file", "ts", "t0"}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, ready to run (see module docstring).

    ``model``, ``params``: the model and its parameter pytree; ``look``: its drawing options
    (:class:`~wmrsim.scenario.readers.ModelSetup`); ``x0``: initial state by name; ``inputs``:
    signals by input name; ``plots``: the figures to draw; ``raw``: the file's table as read.
    """

    name: str
    source: str
    model: Model
    params: object  # the model's parameter pytree
    x0: dict[str, float]
    inputs: dict[str, Signal]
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
    path: PosePath | None = None
    wheel_speeds: WheelSpeeds | None = None
    raw: dict = field(default_factory=dict)
    look: object = None  # drawing options of the model (e.g. trailer sizes), for viz


def _keys(d: Mapping, allowed: set[str], where: str) -> None:
    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {type(d).__name__}", where)
    for k in d:
        if k not in allowed:
            raise InputError(f"unknown key {k!r}{suggest(k, allowed)}; allowed: "
                             f"{', '.join(sorted(allowed))}", where)


def _num(v, where: str, positive: bool = False) -> float:
    return parse_quantity(v, where, positive=positive).value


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
    setup = _read_model(entry, robot, data, robot_where)
    model, params = setup.model, setup.params

    sim = data.get("simulation", {})
    _keys(sim, _SIM, "simulation")
    solver = str(sim.get("solver", "dopri5"))
    # "auto": explicit or implicit from a stiffness estimate (wmrsim.sim.stiffness)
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
    inputs: dict[str, Signal] = {}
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
    extra = entry.plots
    default_plots = [k for k in entry.generic_plots(model)
                     if k != "derived" or model.derived_names] + list(extra)
    if path_obj is not None:
        default_plots += ["poses", "wheel_speeds"]
    plots = out.get("plots", default_plots)
    if not isinstance(plots, list):
        raise InputError(f"plots = {plots!r}; expected a list of {', '.join(GENERIC_PLOTS)}",
                         "output.plots")
    for pl in plots:
        if pl not in GENERIC_PLOTS and pl not in extra:
            known = GENERIC_PLOTS + tuple(extra)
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
        path=path_obj, wheel_speeds=speeds, raw=dict(data), look=setup.look,
    )


def _read_model(entry, robot: Robot | None, data: Mapping, robot_where: str = "robot"):
    """The model, its parameters and look, by the model's reader (:mod:`.readers`)."""
    pdata, odata = data.get("params", {}), data.get("options", {})
    if not isinstance(pdata, Mapping):
        raise InputError("expected a table of parameter = value", "params")
    if not isinstance(odata, Mapping):
        raise InputError("expected a table of option = value", "options")
    return entry.read(entry.model, robot, pdata, odata, robot_where)


def _path_inputs(pd, robot: Robot, base: Path):
    from ..inputs import paths
    from ..inputs.wheel_speeds import IKS, METHODS, wheel_speeds

    if not isinstance(pd, Mapping):
        raise InputError("expected a table", "path")
    method = pd.get("method", "difference")
    if method not in METHODS:
        raise InputError(f"method = {method!r}{suggest(str(method), METHODS)}; expected "
                         f"one of {', '.join(METHODS)}", "path.method")
    ik = pd.get("ik", "rolling")
    if ik not in IKS:
        raise InputError(f"ik = {ik!r}{suggest(str(ik), IKS)}; expected one of "
                         f"{', '.join(IKS)}", "path.ik")
    if "file" in pd:
        extra = set(pd) - _PATH_EXTRA
        if extra:
            raise InputError(f"unknown key {sorted(extra)[0]!r} (a path from a file takes "
                             "file, ts, t0, method, ik)", "path")
        ts = _num(pd["ts"], "path.ts", True) if "ts" in pd else None
        t0 = _num(pd.get("t0", 0), "path.t0")
        if not isinstance(pd["file"], str):
            raise InputError(f"file = {pd['file']!r}; expected a CSV file name", "path.file")
        try:
            pp = paths.load_path_csv(base / pd["file"], ts=ts, t0=t0)
        except InputError as e:  # name the key that pointed at the file
            raise e.within(f"path.file = {pd['file']!r}") from None
    else:
        pp = paths.path_from_dict({k: v for k, v in pd.items() if k not in ("method", "ik")},
                                  "path")
    steer = [0.0] * len(robot.groups) if robot.groups else None
    return pp, wheel_speeds(robot, pp, method, steer=steer, ik=ik)
