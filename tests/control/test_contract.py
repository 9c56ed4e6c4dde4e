"""The controller contract: every controller takes the documented argument names, no law
tests which plant it drives, the plant's geometry comes through its parameters, the closed
loop wraps its plant without forwarding its attributes (the minimal controller of
docs/extending.md: tests/models/test_extending_docs.py)."""

from __future__ import annotations

import inspect
import re

import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.control import CONTROLLERS, Circle, ClosedLoop, ConstantSpeed, Reference
from wmrsim.control.base import Controller
from wmrsim.control.controllers.pure_pursuit import PurePursuit
from wmrsim.control.controllers.rear_wheel import RearWheel
from wmrsim.control.drive import WheelDrive
from wmrsim.models import Bicycle, BicycleParams
from wmrsim.models.trailers import Trailers
from wmrsim.registry import MODELS

#: The contract's methods and the argument names the closed loop passes them by.
SIGNATURES = {
    "command": ("plant", "t", "x", "z", "ref", "gains", "plant_params"),
    "state_rate": ("plant", "t", "x", "z", "ref", "gains", "plant_params"),
    "nearest": ("plant", "x", "z", "ref", "gains", "plant_params"),
    "tracked_pose": ("plant", "x", "plant_params"),
}
ALL = [*CONTROLLERS.values(), WheelDrive]


def _names(fn) -> tuple[str, ...]:
    return tuple(inspect.signature(fn).parameters)[1:]   # without self


def test_the_base_declares_the_documented_names():
    for meth, names in SIGNATURES.items():
        if meth != "nearest":
            assert _names(getattr(Controller, meth)) == names, meth


@pytest.mark.parametrize("cls", ALL, ids=lambda c: c.__name__)
def test_every_controller_takes_the_documented_argument_names(cls):
    for meth, names in SIGNATURES.items():
        fn = getattr(cls, meth, None)
        if fn is not None:
            assert _names(fn) == names, f"{cls.__name__}.{meth}{_names(fn)}"


@pytest.mark.parametrize("cls", ALL, ids=lambda c: c.__name__)
def test_no_law_tests_which_plant_it_drives(cls):
    """The traced functions read the plant's names and parameters, never its model name."""
    for klass in cls.__mro__:
        for meth in SIGNATURES:
            fn = vars(klass).get(meth)
            if fn is not None:
                src = inspect.getsource(fn)
                assert not re.search(r"plant\.name\b", src), f"{klass.__name__}.{meth}"


@pytest.mark.parametrize("cls", [PurePursuit, RearWheel], ids=lambda c: c.name)
def test_a_car_law_reads_the_wheelbase_from_the_plants_declared_parameter(cls):
    """β = arctan(d κ) with d the bicycle's ``params.d`` (its ``wheelbase_param``): doubling
    d doubles tan β at the same state, gains and reference (the gains' own ``wheelbase``,
    a wheel table's, is not read)."""
    plant = Bicycle()
    assert plant.wheelbase_param == "d"
    ctrl = cls()
    gains = ctrl.default_params(plant)
    assert float(gains.wheelbase) == 0.0
    ref = Reference(Circle(0.0, 0.0, 2.0), ConstantSpeed(0.5))(jnp.asarray(1.0))
    x, z = jnp.asarray([0.1, -2.1, 0.05]), jnp.zeros(1)
    tan = [float(jnp.tan(ctrl.command(plant, t=1.0, x=x, z=z, ref=ref, gains=gains,
                                      plant_params=BicycleParams(d=d))[1]))
           for d in (0.5, 1.0)]
    assert tan[0] != 0.0
    np.testing.assert_allclose(tan[1], 2.0 * tan[0], rtol=1e-12)


def test_the_closed_loop_wraps_its_plant_without_forwarding():
    plant = Trailers()
    loop = ClosedLoop(plant, CONTROLLERS["trailer_tractor"]())
    assert loop.is_closed_loop and loop.plant is plant
    assert not any(e.model.is_closed_loop for e in MODELS.values())
    assert hasattr(plant, "n")
    with pytest.raises(AttributeError):
        _ = loop.n   # the plant's structure is read from loop.plant, not the loop
