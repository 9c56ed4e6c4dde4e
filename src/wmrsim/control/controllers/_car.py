"""What the car-like controllers share: the plants they drive and their wheelbase.

A car-like plant is the ``bicycle`` model (wheelbase ``params.d``) or the ``wheeled`` model of
a car-like table driven by body inputs (``drive = "body"``, ``steering = "angle"``: inputs
``v``, ``beta_s``), whose wheelbase :meth:`wmrsim.models.Bicycle.from_robot` reads from the
table (checking that the table behaves as the bicycle).
"""

from __future__ import annotations

from typing import ClassVar

from ...errors import InputError
from ._path import PathFollower

CAR_MODELS = ("bicycle", "wheeled")


def check_car(plant, name: str, where: str) -> None:
    """:class:`InputError` unless ``plant`` is car-like (module docstring)."""
    if plant.name == "wheeled" and not (plant.body and plant.steering == "angle"):
        raise InputError(f"the {name!r} controller drives a wheel table by body inputs v, "
                         "beta_s: set options drive = \"body\" (steering = \"angle\")",
                         f"{where}.type")


def table_wheelbase(plant) -> float:
    """The wheelbase [m] of a ``wheeled`` car-like plant (0 for the bicycle: its ``d`` is a
    parameter)."""
    if plant.name != "wheeled":
        return 0.0
    from ...models.bicycle import Bicycle

    try:
        return float(Bicycle.from_robot(plant.robot).default.d)
    except InputError as e:
        raise InputError(f"the wheel table is not a bicycle: {e}", "controller.type") from None


def wheelbase(plant, p, pp):
    """``d`` [m]: the bicycle's parameter, or the table's (stored in the gains)."""
    return pp.d if plant.name == "bicycle" else p.wheelbase


class CarController(PathFollower):
    """Base of the car-like path followers: car-like plants only (:func:`check_car`), gains
    of class :attr:`gains_class` with the table's ``wheelbase`` filled in; the progress state,
    windowed nearest point and stopping speed of :class:`._path.PathFollower`."""

    models: ClassVar[tuple[str, ...]] = CAR_MODELS
    #: the gains' equinox module; it has a ``wheelbase`` field [m]
    gains_class: ClassVar[type]

    def check(self, plant, where: str = "controller") -> None:
        super().check(plant, where)
        check_car(plant, self.name, where)

    def default_params(self, plant):
        return self.gains_class(wheelbase=table_wheelbase(plant))
