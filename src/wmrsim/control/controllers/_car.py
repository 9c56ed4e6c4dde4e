"""What the car-like controllers share: the plants they drive and their wheelbase.

A car-like plant is the ``bicycle`` model or the ``wheeled`` model of a car-like table driven
by body inputs (``drive = "body"``, ``steering = "angle"``: inputs ``v``, ``beta_s``). The
wheelbase ``d`` the laws read is the plant's declared wheelbase parameter where it has one
(:attr:`~wmrsim.models.base.Model.wheelbase_param`: the bicycle's ``params.d``, so a sweep
over it reaches the controller), else the table's, which
:meth:`wmrsim.models.Bicycle.from_robot` reads from the table (checking that the table behaves
as the bicycle) into the gains' ``wheelbase`` field.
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
    """The wheelbase [m] of a car-like wheel table (a plant steered by ``beta_s`` with no
    wheelbase parameter), stored in the gains; 0 for a plant that declares a wheelbase
    parameter (the bicycle: :func:`wheelbase` reads that) or does not steer (a unicycle)."""
    if plant.wheelbase_param is not None or "beta_s" not in plant.input_names:
        return 0.0
    from ...models.bicycle import Bicycle

    try:
        return float(Bicycle.from_robot(plant.robot).default.d)
    except InputError as e:
        raise InputError(f"the wheel table is not a bicycle: {e}", "controller.type") from None


def wheelbase(plant, p, pp):
    """``d`` [m] for a car-like law, from the controller's gains ``p`` and the plant's
    parameters ``pp``: the plant's parameter named by its ``wheelbase_param`` (the bicycle's
    ``pp.d``), or the wheel table's, stored in the gains ``p.wheelbase``."""
    key = plant.wheelbase_param
    return p.wheelbase if key is None else getattr(pp, key)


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
