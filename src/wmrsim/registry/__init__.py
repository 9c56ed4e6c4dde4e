"""One registry: every name a scenario file or the command line can choose.

=============== ================================================ ===========================
what            where it is defined                              looked up with
=============== ================================================ ===========================
models          :data:`MODELS` (here: class, reader, figures)    :func:`get_model_entry`
friction laws   :data:`wmrsim.friction.FRICTION_LAWS`            :func:`get_friction_law`
solvers         :data:`wmrsim.sim.solvers.SOLVERS`               :func:`get_solver`
wheel types     :data:`wmrsim.kinematics.wheels.WHEEL_TYPES`     (robot files)
controllers     :data:`wmrsim.control.controllers.CONTROLLERS`   :func:`get_controller`
=============== ================================================ ===========================

Each entry holds real references — classes and functions, not strings — so a reader or a
static tool can follow them. Friction laws, solvers and wheel types are tabled in their own
layer (the engine looks solvers up without climbing up to this module); this module is where
they meet, with the models, for scenario files, the command line, the docs and the tests.

A :class:`ModelEntry` says everything the file and output layers need about a model besides
its physics: how a scenario's ``[params]``/``[options]`` become the model
(:mod:`wmrsim.registry.readers`), whether it needs a robot table, its own figures and
animation (:mod:`wmrsim.viz`), and how to draw it in the generic plots. To add a model, write
its file in ``wmrsim/models/`` and add one entry to :data:`MODELS` (docs/extending.md).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from ..control import CONTROLLERS, get_controller
from ..errors import InputError, suggest
from ..friction import FRICTION_LAWS, get_friction_law
from ..kinematics.wheels import WHEEL_TYPES
from ..models.base import Model
from ..models.bicycle import Bicycle
from ..models.skid_steer import SkidSteer, SkidSteerSlip
from ..models.trailers import Trailers
from ..models.unicycle import Unicycle
from ..models.wheeled import WheeledRobot
from ..sim.solvers import SOLVERS, get_solver
from ..viz import draw
from ..viz import html as viz_html
from ..viz import skid_steer as viz_skid_steer
from ..viz import trailers as viz_trailers
from . import readers

__all__ = ["ModelEntry", "MODELS", "FRICTION_LAWS", "SOLVERS", "WHEEL_TYPES", "GENERIC_PLOTS",
           "get_model_entry", "get_friction_law", "get_solver", "listing", "CONTROLLERS",
           "get_controller"]

#: The plots every model can draw from its trajectory (``output.plots``); ``poses`` and
#: ``wheel_speeds`` need a ``[path]``.
GENERIC_PLOTS = ("path", "states", "inputs", "derived", "poses", "wheel_speeds")


def _all_generic(model: Model) -> tuple[str, ...]:
    return ("path", "states", "inputs", "derived")


def _default_drawing(model: Model, params, robot) -> draw.RobotDrawing:
    return draw.unicycle_drawing()


@dataclass(frozen=True)
class ModelEntry:
    """A registered model (module docstring).

    ``model``: the :class:`~wmrsim.models.base.Model` class (its ``name`` and ``description``
    are the entry's). ``read``: the scenario reader, ``read(cls, robot, params, options,
    robot_where) -> ModelSetup``. ``needs_robot``: scenario files must give a wheel table.
    ``plots``: model-specific figures by name, ``fn(traj, model, params, *, title, look) ->
    Figure``, offered in ``output.plots`` and drawn by default. ``generic_plots``: which of
    :data:`GENERIC_PLOTS` are drawn by default, ``fn(model) -> names``. ``drawing``: the robot
    drawn in the generic ``path`` plot and animation, ``fn(model, params, robot) ->
    RobotDrawing``. ``animation``: the model's own animation, ``fn(traj, model, params, path,
    *, title, look, fps, max_frames, fmt, progress)``, or None for the generic one.
    ``viewer``: the robot in the HTML viewer, ``fn(traj, model, params, look, idx) -> (layers,
    trails, pose)`` (:mod:`wmrsim.viz.html`), or None for ``drawing`` at ``x, y, theta``.
    """

    model: type[Model]
    read: readers.Reader = readers.read_generic
    needs_robot: bool = False
    plots: Mapping[str, Callable] = field(default_factory=dict)
    generic_plots: Callable[[Model], tuple[str, ...]] = _all_generic
    drawing: Callable = _default_drawing
    animation: Callable | None = None
    viewer: Callable | None = None

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def description(self) -> str:
        return self.model.description


_SKID_STEER = dict(
    read=readers.read_skid_steer,
    plots={"trajectory": viz_skid_steer.figure_trajectory,
           "velocities": viz_skid_steer.figure_velocities,
           "friction": viz_skid_steer.figure_friction,
           "energy": viz_skid_steer.figure_energy},
    generic_plots=lambda model: ("inputs",),
    animation=viz_skid_steer.animation,
    drawing=lambda model, params, robot: viz_skid_steer.skid_steer_drawing(params),
    viewer=viz_html.skid_steer_view,
)

#: Models by name.
MODELS: Mapping[str, ModelEntry] = MappingProxyType({e.name: e for e in (
    ModelEntry(Unicycle),
    ModelEntry(Bicycle, read=readers.read_bicycle,
               drawing=lambda model, params, robot: (draw.drawing_from_robot(robot)
                                                     if robot is not None
                                                     else draw.bicycle_drawing(params))),
    ModelEntry(WheeledRobot, read=readers.read_wheeled, needs_robot=True,
               drawing=lambda model, params, robot: draw.drawing_from_robot(robot)),
    ModelEntry(Trailers, read=readers.read_trailers,
               plots={"segment_paths": viz_trailers.figure_segment_paths,
                      "joint_angles": viz_trailers.figure_joint_angles,
                      "offtracking": viz_trailers.figure_offtracking},
               generic_plots=lambda model: (("states", "inputs") if model.n <= 3
                                            else ("inputs",)),
               animation=viz_trailers.animation, viewer=viz_html.trailers_view),
    ModelEntry(SkidSteer, **_SKID_STEER),
    ModelEntry(SkidSteerSlip, **_SKID_STEER),
)})


def get_model_entry(name: str, where: str = "model") -> ModelEntry:
    """Look a model up by name; :class:`InputError` with a suggestion otherwise."""
    if not isinstance(name, str):
        raise InputError(f"model = {name!r}; expected a model name (a string), one of "
                         f"{', '.join(MODELS)}", where)
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}{suggest(str(name), MODELS)}; expected one of "
                         f"{', '.join(MODELS)}", where)
    return MODELS[name]


def listing() -> dict[str, dict[str, str]]:
    """Every registered name with a one-line description, by category."""
    return {
        "models": {k: v.description for k, v in MODELS.items()},
        "wheel types": {k: v.description for k, v in WHEEL_TYPES.items()},
        "friction laws": {k: v.description for k, v in FRICTION_LAWS.items()},
        "solvers": {k: v.description for k, v in SOLVERS.items()},
        "controllers": {k: v.description for k, v in CONTROLLERS.items()},
    }
