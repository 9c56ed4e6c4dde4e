"""Scenario files (TOML): the schema and strict loading into a :class:`Scenario`.

A scenario names a model, a robot (file or inline table), initial state, inputs, simulation
settings and the outputs wanted. See ``docs/scenarios.md`` for the format with one example per
model. Loading is strict: an unknown key, an unknown name or a value of the wrong type is an
:class:`~wmrsim.errors.InputError` naming the file, the key and what was expected (with a
suggestion for near misses). Nothing in a file is evaluated: numbers may be written as
arithmetic of numbers and ``pi`` (:mod:`wmrsim.expr`). The model's own tables (``[params]``,
``[options]``) are read by its reader (:mod:`wmrsim.registry.readers`, named in
:mod:`wmrsim.registry`). Running a scenario is :func:`wmrsim.scenario.run.run_scenario`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, check_keys, shown, suggest
from ..expr import parse_quantity
from ..kinematics.robot import Robot, load_robot, robot_from_dict
from ..registry import GENERIC_PLOTS, get_model_entry
from ..sim.outcome import BLOW_UP
from ..sim.solvers import (
    MAX_OUTPUT_VALUES,
    MAX_STEPS,
    MAX_TIME,
    check_tolerance,
    fixed_steps,
    get_solver,
)
from .files import read_toml

if TYPE_CHECKING:
    from ..inputs.paths import PosePath
    from ..inputs.signals import Signal
    from ..inputs.wheel_speeds import WheelSpeeds
    from ..models.base import Model
    from ..sim.trajectory import Trajectory

__all__ = ["Scenario", "load_scenario", "plant_of", "scenario_from_dict", "MAX_NAME_BYTES",
           "FPS_RANGE", "MAX_FRAMES"]

#: Longest scenario ``name`` [bytes of UTF-8]: the output folder's name (a file system allows
#: 255, and sweeps append ``_sweep``).
MAX_NAME_BYTES = 200
#: Allowed ``output.fps`` [frames per second].
FPS_RANGE = (0.1, 100.0)
#: Largest ``output.max_frames`` (a GIF's frames are kept in memory until it is written).
MAX_FRAMES = 2000

_TOP = {"name", "description", "model", "robot", "options", "params", "initial", "inputs",
        "path", "simulation", "output", "controller", "sensors",
        "fit",  # read by wmrsim fit (scenario/fit_table.py), checked here; a run ignores it
        "estimator"}  # read by wmrsim estimate (scenario/estimator_table.py), checked here
_SIM = {"t_end", "t_span", "solver", "rtol", "atol", "dt", "dt_out", "max_steps"}
_OUT = {"plots", "animation", "fps", "max_frames", "format"}

_PATH_EXTRA = {"method", "ik", "file", "ts", "t0"}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, ready to run (see module docstring).

    ``model``, ``params``: the model and its parameter pytree; ``look``: its drawing options
    (:class:`~wmrsim.registry.readers.ModelSetup`); ``x0``: initial state by name; ``inputs``:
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
    #: ``[sensors]``: name → device of :mod:`wmrsim.sensors` (scenario/sensors_table.py)
    sensors: dict = field(default_factory=dict)

    def simulate(self, **overrides) -> Trajectory:
        """Simulate this scenario and return its :class:`~wmrsim.sim.trajectory.Trajectory`.

        The same computation as ``wmrsim run`` (:func:`~wmrsim.scenario.run.run_scenario`
        calls this method), without writing any file. Keyword overrides replace the file's
        values for this call only:

        ``t_span`` (t0, t1) [s] or ``t_end`` [s] (t0 kept); ``solver``, ``rtol``, ``atol``,
        ``dt`` [s], ``dt_out`` [s], ``max_steps`` (as ``[simulation]``); ``x0``: mapping
        state name → value, merged over the file's initial state; ``inputs``: mapping input
        name → number | :class:`~wmrsim.inputs.signals.Signal` | plain data, merged over the
        file's inputs; ``params``: the model's whole parameter pytree.

        Returns a Trajectory with ``t`` (n,), ``x`` (n, n_x), ``u`` (n, n_u), ``derived``
        (n, n_d). A failed run is not an exception (``status == "failed"``); an unknown
        override, or a bad value, is an :class:`~wmrsim.errors.InputError`.
        """
        from ..sim.integrate import simulate

        allowed = ("t_span", "t_end", "solver", "rtol", "atol", "dt", "dt_out", "max_steps",
                   "x0", "inputs", "params")
        for k in overrides:
            if k not in allowed:
                raise InputError(f"unknown override {k!r}{suggest(k, allowed)}; expected one "
                                 f"of {', '.join(allowed)}", "Scenario.simulate")
        o = dict(overrides)
        if "t_span" in o and "t_end" in o:
            raise InputError("give t_span or t_end, not both", "Scenario.simulate")
        t_span = o.pop("t_span", self.t_span)
        if "t_end" in o:
            t_span = (self.t_span[0], o.pop("t_end"))
        x0, inputs = dict(self.x0), dict(self.inputs)
        for key, base, names in (("x0", x0, self.model.state_names),
                                 ("inputs", inputs, self.model.input_names)):
            extra = o.pop(key, None)
            if extra is None:
                continue
            if not isinstance(extra, Mapping):
                raise InputError(f"{key} = {shown(extra)}; expected a mapping of names "
                                 "to values", f"Scenario.simulate({key}=...)")
            for n in extra:
                if n not in names:
                    raise InputError(f"unknown name {n!r}{suggest(str(n), names)}; expected "
                                     f"one of {', '.join(names)}", f"Scenario.simulate({key}=...)")
            base.update(extra)
        params = o.pop("params", self.params)
        s = {k: o.get(k, getattr(self, k)) for k in ("solver", "rtol", "atol", "dt", "dt_out",
                                                      "max_steps")}
        return simulate(self.model, x0, inputs, t_span, params, **s)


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
    check_keys(data, _TOP, "scenario")
    name = data.get("name", default_name)
    if (not isinstance(name, str) or not name or name in (".", "..")
            or any(c in name for c in "/\\") or not name.isprintable()):
        raise InputError(f"name = {shown(name)}; expected a plain folder name (a string without "
                         "/, \\ or control characters)", "name")
    if len(name.encode("utf-8", "replace")) > MAX_NAME_BYTES:
        raise InputError(f"name = {shown(name)} is {len(name.encode('utf-8', 'replace'))} bytes "
                         f"long; a folder name of at most {MAX_NAME_BYTES} bytes is expected",
                         "name")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise InputError(f"description = {shown(desc)}; expected a string", "description")
    if "model" not in data:
        raise InputError("missing key 'model'", "model")
    entry = get_model_entry(data["model"], "model")
    robot = None
    robot_where = "robot"
    if "robot" in data:
        rd = data["robot"]
        if isinstance(rd, str):
            rp = base / rd
            robot_where = f"robot = {shown(rd)}"
            try:
                read_toml(rp)  # a regular, readable, bounded file before the robot reader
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
    check_keys(sim, _SIM, "simulation")
    solver = sim.get("solver", "dopri5")
    if not isinstance(solver, str):
        raise InputError(f"solver = {shown(solver)}; expected a solver name (a string)",
                         "simulation.solver")
    # "auto": explicit or implicit from a stiffness estimate (wmrsim.sim.stiffness)
    info = get_solver("dopri5" if solver == "auto" else solver, "simulation.solver")
    rtol = check_tolerance(_num(sim.get("rtol", 1e-6), "simulation.rtol", True),
                           "simulation.rtol")
    atol = check_tolerance(_num(sim.get("atol", 1e-9), "simulation.atol", True),
                           "simulation.atol")
    dt = _num(sim["dt"], "simulation.dt", True) if "dt" in sim else None
    if not info.adaptive and dt is None:
        raise InputError(f"solver {solver!r} has a fixed step: give dt [s]", "simulation.dt")
    dt_out = _num(sim["dt_out"], "simulation.dt_out", True) if "dt_out" in sim else None
    max_steps = sim.get("max_steps", 100_000)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or not (
            1 <= max_steps <= MAX_STEPS):
        raise InputError(f"max_steps = {shown(max_steps)}; expected an integer from 1 to "
                         f"{MAX_STEPS}", "simulation.max_steps")

    path_obj = speeds = None
    inputs_data = data.get("inputs", {})
    if not isinstance(inputs_data, Mapping):
        raise InputError("expected a table of input name = signal", "inputs")
    inputs: dict[str, Signal] = {}
    if "controller" in data:  # the closed loop (docs/control.md); its own inputs default to 0
        model, params, inputs = _closed_loop(model, params, data, sim, base)
        inputs.update({n: Table(np.zeros(1), np.zeros(1), "previous")
                       for n in model.input_names if n not in inputs_data and n not in inputs})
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
            raise InputError(f"unknown input {shown(k)}{suggest(k, model.input_names)}; the "
                             f"{entry.name} model's inputs are: {', '.join(model.input_names)}",
                             f"inputs.{k}")
        if k in inputs:
            raise InputError("this input is computed from [path]; do not also give it",
                             f"inputs.{k}")
        if isinstance(v, Mapping) and "log" in v:  # a column of a CSV log (inputs/logs.py)
            from ..inputs.logs import log_signal

            unit = model.input_units[model.input_names.index(k)]
            inputs[k] = log_signal(v, base, unit, k, f"inputs.{k}")
            continue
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
            raise InputError(f"unknown state {shown(k)}{suggest(k, model.state_names)}; states: "
                             f"{', '.join(model.state_names)}", f"initial.{k}")
        x0[k] = _num(v, f"initial.{k}")
        if not abs(x0[k]) < BLOW_UP:
            raise InputError(f"{k} = {x0[k]:g}; expected |{k}| < {BLOW_UP:g} (the engine stops "
                             "a run whose state grows past that)", f"initial.{k}")
    if path_obj is not None:
        for k, v in zip(("x", "y", "theta"), path_obj.pose[0]):
            x0.setdefault(k, float(v))

    if "t_span" in sim and "t_end" in sim:
        raise InputError("give t_end or t_span, not both", "simulation")
    if "t_span" in sim:
        ts_ = sim["t_span"]
        if not isinstance(ts_, list) or len(ts_) != 2:
            raise InputError(f"t_span = {shown(ts_)}; expected [t0, t1]", "simulation.t_span")
        t_span = (_num(ts_[0], "simulation.t_span[0]"), _num(ts_[1], "simulation.t_span[1]"))
    elif "t_end" in sim:
        t_span = (0.0, _num(sim["t_end"], "simulation.t_end", True))
    elif path_obj is not None:
        t_span = (float(path_obj.t[0]), float(path_obj.t[-1]))
    else:
        raise InputError("missing t_end (s) or t_span", "simulation")
    if not t_span[1] > t_span[0]:
        raise InputError(f"t_span = {list(t_span)}; expected t0 < t1", "simulation.t_span")
    t_key = "simulation.t_end" if "t_end" in sim else "simulation.t_span" if "t_span" in sim \
        else "path"
    if max(abs(t_span[0]), abs(t_span[1])) > MAX_TIME:
        raise InputError(f"t = {t_span[0]:g}…{t_span[1]:g} s; expected times within "
                         f"±{MAX_TIME:g} s", t_key)
    if not info.adaptive:
        fixed_steps(*t_span, dt, max_steps, "simulation.dt")
    n_out = (t_span[1] - t_span[0]) / (dt_out or (dt if dt is not None
                                                  else (t_span[1] - t_span[0]) / 200)) + 2
    cols = len(model.state_names) + len(model.input_names) + len(model.derived_names)
    if n_out * max(cols, 1) > MAX_OUTPUT_VALUES:
        raise InputError(f"{n_out:.4g} output samples × {cols} columns exceed "
                         f"{MAX_OUTPUT_VALUES} numbers ({MAX_OUTPUT_VALUES * 8 // 10**6} MB "
                         "per array); give a larger dt_out",
                         "simulation.dt_out" if dt_out else "simulation.dt")
    _check_limits(model, params, x0, inputs, t_span[0])

    out = data.get("output", {})
    check_keys(out, _OUT, "output")
    extra = dict(entry.plots)
    if "controller" in data:  # the closed loop's errors and inputs (viz.control)
        extra["control"] = None
    default_plots = [k for k in entry.generic_plots(model.plant)   # the entry's own model
                     if k != "derived" or model.derived_names] + list(extra)
    if path_obj is not None:
        default_plots += ["poses", "wheel_speeds"]
    plots = out.get("plots", default_plots)
    if not isinstance(plots, list):
        raise InputError(f"plots = {shown(plots)}; expected a list of "
                         f"{', '.join(GENERIC_PLOTS)}", "output.plots")
    for pl in plots:
        if not isinstance(pl, str):
            raise InputError(f"plot {shown(pl)}; expected plot names (strings), some of "
                             f"{', '.join(GENERIC_PLOTS + tuple(extra))}", "output.plots")
        if pl not in GENERIC_PLOTS and pl not in extra:
            known = GENERIC_PLOTS + tuple(extra)
            raise InputError(f"unknown plot {shown(pl)}{suggest(str(pl), known)}; expected some of "
                             f"{', '.join(known)}", "output.plots")
        if pl in ("poses", "wheel_speeds") and path_obj is None:
            raise InputError(f"plot {pl!r} needs a [path]", "output.plots")
    anim = out.get("animation", True)
    if not isinstance(anim, bool):
        raise InputError(f"animation = {shown(anim)}; expected true or false",
                         "output.animation")
    fps = _num(out.get("fps", 20), "output.fps", True)
    if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
        raise InputError(f"fps = {fps:g}; expected {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g} frames "
                         "per second", "output.fps")
    max_frames = out.get("max_frames", 200)
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or not (
            2 <= max_frames <= MAX_FRAMES):
        raise InputError(f"max_frames = {shown(max_frames)}; expected an integer from 2 to "
                         f"{MAX_FRAMES}", "output.max_frames")
    fmt = out.get("format", "gif")
    if not isinstance(fmt, str) or fmt not in ("gif", "mp4"):
        raise InputError(f"format = {shown(fmt)}; expected 'gif' or 'mp4'", "output.format")

    sensors = {}
    if "sensors" in data:  # the sensors a run measures the robot with (sensors_table.py)
        from .sensors_table import sensors_from_table

        sensors = sensors_from_table(data["sensors"], model, t_span)
    scn = Scenario(
        name=name, source=source, model=model, params=params, x0=x0, inputs=inputs,
        t_span=t_span, solver=solver, rtol=rtol, atol=atol, dt=dt, dt_out=dt_out,
        max_steps=max_steps, robot=robot, description=desc,
        plots=tuple(plots), animation=anim, fps=fps, max_frames=max_frames, fmt=fmt,
        path=path_obj, wheel_speeds=speeds, raw=dict(data), look=setup.look,
        sensors=sensors,
    )
    if "fit" in data:  # checked whole, its logs read as `wmrsim fit` reads them
        from .fit_table import check_fit

        check_fit(scn, base)
    if "estimator" in data:  # checked against the model and [sensors]; a run ignores it
        from .estimator_table import check_estimator

        spec = check_estimator(scn)
        if spec.feedback:  # the controller on the estimate: the loop and its full x0
            from .estimator_table import feedback_loop

            model, x0 = feedback_loop(scn, spec)
            scn = dataclasses.replace(scn, model=model, x0=x0)
    return scn


@lru_cache(maxsize=1)
def _events_program():
    import jax

    from ..inputs.signals import evaluate

    def events(model, t0, x, sig, p):
        return model.events(t0, x, evaluate(sig, t0), p)

    return jax.jit(events, static_argnums=0)


def _events_at(model, t0: float, x, sig, params):
    """``model.events`` at ``(t0, x, u(t0))`` as one compiled call (one program per model
    structure; evaluated op by op, each jax operation would be compiled on its own, ≈ 20 ms
    each, a dozen for a trailer chain's jackknife test)."""
    return _events_program()(model, t0, x, sig, params)


def _check_limits(model, params, x0: dict, inputs: dict, t0: float) -> None:
    """:class:`InputError` naming ``initial`` when the initial state is already outside the
    model's limits (an event function ≤ 0 at ``t0``: the event fires only on a crossing, so
    such a run would never stop at it — e.g. a trailer chain past its jackknife limit)."""
    if not model.event_names:
        return
    from .._float64 import with_float64

    @with_float64
    def values():
        x = np.array([float(x0.get(n, 0.0)) for n in model.state_names])
        sig = tuple(inputs[n] for n in model.input_names)
        return np.asarray(_events_at(model, float(t0), x, sig, params), dtype=float), x

    vals, x = values()
    for name, v in zip(model.event_names, np.atleast_1d(vals)):
        if not v > 0:
            raise InputError(f"the initial state is outside the model's limits ({name}): "
                             f"{model.event_message(name, t0, np.asarray(x))}", "initial")


def _closed_loop(plant, plant_params, data: Mapping, sim: Mapping, base: Path):
    """The plant under the ``[controller]`` table (:mod:`wmrsim.control.table`): the closed
    loop, its parameters and its measurement-noise inputs."""
    from ..control.table import closed_loop_from_table

    if "path" in data:
        raise InputError("a closed loop tracks [controller.reference], not a [path]",
                         "controller")
    if "t_span" in sim and isinstance(sim["t_span"], list) and len(sim["t_span"]) == 2:
        span = (_num(sim["t_span"][0], "simulation.t_span[0]"),
                _num(sim["t_span"][1], "simulation.t_span[1]"))
    elif "t_end" in sim:
        span = (0.0, _num(sim["t_end"], "simulation.t_end", True))
    else:
        raise InputError("missing t_end (s) or t_span", "simulation")
    if not span[1] > span[0]:
        raise InputError(f"t_span = {list(span)}; expected t0 < t1", "simulation.t_span")
    return closed_loop_from_table(plant, plant_params, data["controller"], span, base=base)


def _read_model(entry, robot: Robot | None, data: Mapping, robot_where: str = "robot"):
    """The model, its parameters and look, by the model's reader (:mod:`.readers`)."""
    pdata, odata = data.get("params", {}), data.get("options", {})
    if not isinstance(pdata, Mapping):
        raise InputError("expected a table of parameter = value", "params")
    if not isinstance(odata, Mapping):
        raise InputError("expected a table of option = value", "options")
    if "controller" in data:  # a closed loop's report options (strict, goal tolerances)
        from ..control.closed_loop import REPORT_OPTIONS, report_options

        report_options(odata)
        own = ("strict",) if entry.name == "wheeled" else ()   # the wheeled model's own too
        odata = {k: v for k, v in odata.items() if k not in REPORT_OPTIONS or k in own}
    return entry.read(entry.model, robot, pdata, odata, robot_where)


def _path_inputs(pd, robot: Robot, base: Path):
    from ..inputs import paths
    from ..inputs.wheel_speeds import IKS, METHODS, wheel_speeds

    if not isinstance(pd, Mapping):
        raise InputError("expected a table", "path")
    method = pd.get("method", "difference")
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(f"method = {shown(method)}{suggest(str(method), METHODS)}; expected "
                         f"one of {', '.join(METHODS)}", "path.method")
    ik = pd.get("ik", "rolling")
    if not isinstance(ik, str) or ik not in IKS:
        raise InputError(f"ik = {shown(ik)}{suggest(str(ik), IKS)}; expected one of "
                         f"{', '.join(IKS)}", "path.ik")
    if "file" in pd:
        extra = set(pd) - _PATH_EXTRA
        if extra:
            raise InputError(f"unknown key {shown(sorted(extra)[0])} (a path from a file takes "
                             "file, ts, t0, method, ik)", "path")
        ts = _num(pd["ts"], "path.ts", True) if "ts" in pd else None
        t0 = _num(pd.get("t0", 0), "path.t0")
        if not isinstance(pd["file"], str):
            raise InputError(f"file = {shown(pd['file'])}; expected a CSV file name",
                             "path.file")
        try:
            pp = paths.load_path_csv(base / pd["file"], ts=ts, t0=t0)
        except InputError as e:  # name the key that pointed at the file
            raise e.within(f"path.file = {shown(pd['file'])}") from None
    else:
        pp = paths.path_from_dict({k: v for k, v in pd.items() if k not in ("method", "ik")},
                                  "path")
    steer = [0.0] * len(robot.groups) if robot.groups else None
    return pp, wheel_speeds(robot, pp, method, steer=steer, ik=ik)


def plant_of(scn: Scenario):
    """``(model, params)`` of the robot itself: the plant of a closed loop (its figures,
    drawing and viewer are the plant's), else the scenario's model and parameters
    (:attr:`~wmrsim.models.base.Model.plant`, :meth:`~wmrsim.models.base.Model.plant_params`)."""
    return scn.model.plant, scn.model.plant_params(scn.params)
