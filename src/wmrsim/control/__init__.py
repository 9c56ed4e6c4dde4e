"""Closed-loop control: controllers, references and the closed loop they make with a model.

The layer sits between :mod:`wmrsim.inputs` (references are signals in time) and the engine
(:mod:`wmrsim.sim`), which runs a :class:`ClosedLoop` like any other model. One file per
controller in ``controllers/``, behind the contract of :mod:`wmrsim.control.base`, listed by
name in :data:`CONTROLLERS` (docs/control.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ..errors import InputError, suggest
from .base import Controller
from .closed_loop import ClosedLoop, ClosedLoopParams, control_metrics
from .controllers.kanayama import Kanayama
from .controllers.lqr import LQR
from .controllers.off_axle import OffAxle
from .controllers.omni_pose import OmniPose
from .controllers.pure_pursuit import PurePursuit
from .controllers.rear_wheel import RearWheel
from .controllers.skid_steer_pi import SkidSteerPI
from .controllers.stanley import Stanley
from .controllers.trailer_path import TrailerPath
from .controllers.trailer_tractor import TrailerTractor
from .reference import Circle, ConstantSpeed, Line, Reference, RefSample, SampledCurve, Trapezoid

__all__ = ["CONTROLLERS", "get_controller", "Controller", "ClosedLoop", "ClosedLoopParams",
           "control_metrics", "Reference", "RefSample", "Line", "Circle", "SampledCurve",
           "ConstantSpeed", "Trapezoid"]

#: Controllers by name (``[controller] type = "..."``).
CONTROLLERS: Mapping[str, type[Controller]] = MappingProxyType({c.name: c for c in (
    Kanayama, OffAxle, PurePursuit, Stanley, RearWheel, OmniPose, SkidSteerPI,
    TrailerTractor, TrailerPath, LQR,
)})


def get_controller(name, where: str = "controller.type") -> type[Controller]:
    """The controller class named ``name``; :class:`InputError` with a suggestion otherwise."""
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise InputError(f"unknown controller {name!r}{suggest(str(name), CONTROLLERS)}; "
                         f"expected one of {', '.join(CONTROLLERS)}", where)
    return CONTROLLERS[name]
