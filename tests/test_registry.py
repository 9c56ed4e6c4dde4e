"""wmrsim.registry: one table of every name a file or the command line can choose, holding
real references (classes and functions), each consistent with what it names."""

from __future__ import annotations

import pytest

from wmrsim.errors import InputError
from wmrsim.friction import FRICTION_LAWS
from wmrsim.kinematics.wheels import WHEEL_TYPES
from wmrsim.models.base import Model
from wmrsim.registry import GENERIC_PLOTS, MODELS, SOLVERS, get_model_entry, listing
from wmrsim.registry.readers import ModelSetup
from wmrsim.viz.draw import RobotDrawing

EXPECTED_MODELS = {"unicycle", "bicycle", "wheeled", "trailers", "skid_steer", "skid_steer_slip"}


def test_every_category_is_there_with_its_names():
    assert set(MODELS) == EXPECTED_MODELS
    assert set(FRICTION_LAWS) == {"viscous", "coulomb", "stribeck", "lugre", "tire_lugre"}
    assert set(SOLVERS) == {"dopri5", "tsit5", "kvaerno5", "euler", "rk4"}
    assert set(WHEEL_TYPES) == {"fixed", "steered", "castor", "swedish", "spherical"}


@pytest.mark.parametrize("name", sorted(EXPECTED_MODELS))
def test_a_model_entry_is_consistent_with_its_model(name, tricycle):
    entry = MODELS[name]
    assert issubclass(entry.model, Model) and entry.model.name == name == entry.name
    assert entry.description == entry.model.description and "inputs" in entry.description
    assert entry.needs_robot == (name == "wheeled")
    setup = entry.read(entry.model, tricycle if entry.needs_robot else None, {}, {}, "robot")
    assert isinstance(setup, ModelSetup)
    assert set(entry.generic_plots(setup.model)) <= set(GENERIC_PLOTS)
    assert not set(entry.plots) & set(GENERIC_PLOTS)
    assert all(callable(f) for f in entry.plots.values())
    assert entry.animation is None or callable(entry.animation)
    drawing = entry.drawing(setup.model, setup.params, tricycle if entry.needs_robot else None)
    assert isinstance(drawing, RobotDrawing)


def test_lookups_suggest_near_misses():
    with pytest.raises(InputError, match="did you mean 'bicycle'") as e:
        get_model_entry("bicylce", "model")
    assert e.value.where == "model"
    with pytest.raises(InputError, match="a string"):
        get_model_entry(["bicycle"])


def test_listing_describes_every_name():
    data = listing()
    assert list(data) == ["models", "wheel types", "friction laws", "solvers", "controllers"]
    assert set(data["models"]) == EXPECTED_MODELS
    assert data["friction laws"]["lugre"] == FRICTION_LAWS["lugre"].description
    assert all(isinstance(v, str) and v for cat in data.values() for v in cat.values())
