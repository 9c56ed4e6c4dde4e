"""The controller contract: every controller takes the documented argument names, no law
tests which plant it drives, the plant's geometry comes through its parameters, the closed
loop wraps its plant without forwarding its attributes (the minimal controller of
docs/extending.md: tests/models/test_extending_docs.py)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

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
ROOT = Path(__file__).resolve().parents[2]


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

CONTROLLED = sorted((ROOT / "scenarios" / "control").glob("*.toml"))


def test_the_closed_loop_has_its_own_name_and_answers_its_plant():
    """``<plant>+<controller>``; ``plant`` and ``plant_params`` are the declared way to the
    robot's model, and a plain model is its own plant."""
    plant = Trailers()
    loop = ClosedLoop(plant, CONTROLLERS["trailer_tractor"]())
    assert loop.name == "trailers+trailer_tractor" and plant.name == "trailers"
    assert loop.plant is plant and plant.plant is plant
    p = loop.default_params()
    assert loop.plant_params(p) is p.plant and plant.plant_params(p.plant) is p.plant
    assert "plant" not in vars(plant)     # a plain model stores no reference to itself


def test_a_wheel_drive_forwards_nothing_to_its_inner_controller():
    """Every member of the controller contract is the wrapper's own (or its base's); what
    only the inner controller has (a path follower's ``s_path``, a car law's
    ``gains_class``) is read from ``inner``, not through the wrapper."""
    assert "__getattr__" not in vars(WheelDrive)
    contract = [a for a in dir(Controller) if not a.startswith("_")]
    assert {"command", "state_rate", "tracked_pose", "path_following"} <= set(contract)
    for member in contract:
        assert hasattr(WheelDrive, member), member
    drive = WheelDrive(PurePursuit())
    assert drive.name == "pure_pursuit" and drive.path_following
    for own in ("s_path", "gains_class"):
        assert hasattr(drive.inner, own)
        with pytest.raises(AttributeError):
            getattr(drive, own)


@pytest.mark.parametrize("path", CONTROLLED, ids=lambda p: p.stem)
def test_every_bundled_closed_loop_finds_its_robots_registry_entry(path):
    """A run's ``model`` (meta.json, the exports), its figures, drawing and viewer are the
    plant's: reached through ``model.plant``, never the loop's own name."""
    from wmrsim.cli.files import validate_file
    from wmrsim.registry import get_model_entry
    from wmrsim.scenario.files import is_sweep_file
    from wmrsim.scenario.load import load_scenario, plant_of
    from wmrsim.scenario.run import drawing
    from wmrsim.scenario.sweep import load_sweep

    scn = load_sweep(path)[0] if is_sweep_file(path) else load_scenario(path)
    loop = scn.model
    # an estimator in the loop names itself too: <plant>+<controller>+ekf
    own = "+ekf" if getattr(loop, "estimates_in_loop", False) else ""
    assert loop.is_closed_loop and loop.name == f"{loop.plant.name}+{loop.controller.name}{own}"
    assert loop.plant.name in MODELS and loop.name not in MODELS
    assert get_model_entry(loop.plant.name).model is type(loop.plant)
    model, params = plant_of(scn)
    assert model is loop.plant and params is scn.params.plant
    assert drawing(scn) is not None
    assert f"model {loop.plant.name}," in validate_file(path)


def test_a_closed_loops_trajectory_names_the_robots_model():
    """``Trajectory.model`` (a run's meta.json ``model``, the exports' layout) is the
    plant's registry name, not the loop's."""
    from wmrsim import simulate
    from wmrsim.models import Unicycle

    loop = ClosedLoop(Unicycle(), CONTROLLERS["kanayama"]())
    tr = simulate(loop, {"y": 0.1}, dict.fromkeys(loop.input_names, 0.0), (0.0, 0.5))
    assert tr.ok and tr.model == "unicycle" != loop.name
