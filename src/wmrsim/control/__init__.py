"""Closed-loop control: controllers, references and the closed loop they make with a model.

The layer sits between :mod:`wmrsim.inputs` (references are signals in time) and the engine
(:mod:`wmrsim.sim`), which runs a :class:`ClosedLoop` like any other model. One file per
controller in ``controllers/``, behind the contract of :mod:`wmrsim.control.base`, listed by
name in :data:`CONTROLLERS` (``controllers/__init__.py``; docs/control.md). This module only
re-exports.
"""

from __future__ import annotations

from .base import Controller
from .closed_loop import ClosedLoop, ClosedLoopParams, control_metrics
from .controllers import CONTROLLERS, get_controller
from .reference import Circle, ConstantSpeed, Line, Reference, RefSample, SampledCurve, Trapezoid

__all__ = ["CONTROLLERS", "get_controller", "Controller", "ClosedLoop", "ClosedLoopParams",
           "control_metrics", "Reference", "RefSample", "Line", "Circle", "SampledCurve",
           "ConstantSpeed", "Trapezoid"]
