"""One file per controller, and the table of their names: :data:`CONTROLLERS`.

``[controller] type = "<name>"`` in a scenario file is looked up here
(:func:`get_controller`, by :mod:`wmrsim.control.table`); :mod:`wmrsim.control` and
:mod:`wmrsim.registry` re-export both. To add a controller: its file beside these, one entry
in :data:`CONTROLLERS` (docs/extending.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ...errors import InputError, suggest
from ..base import Controller
from .kanayama import Kanayama
from .lqr import LQR
from .off_axle import OffAxle
from .omni_pose import OmniPose
from .pure_pursuit import PurePursuit
from .rear_wheel import RearWheel
from .skid_steer_pi import SkidSteerPI
from .stanley import Stanley
from .trailer_path import TrailerPath
from .trailer_tractor import TrailerTractor

__all__ = ["CONTROLLERS", "get_controller"]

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
