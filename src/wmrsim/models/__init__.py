"""Models: one file per model family behind the :class:`~wmrsim.models.base.Model` contract."""

from .base import Model
from .bicycle import Bicycle, BicycleParams
from .unicycle import Unicycle, UnicycleParams
from .wheeled import WheeledParams, WheeledRobot

__all__ = ["Model", "Unicycle", "UnicycleParams", "Bicycle", "BicycleParams", "WheeledRobot",
           "WheeledParams"]
