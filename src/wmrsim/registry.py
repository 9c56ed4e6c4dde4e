"""One registry of names shared by the command line, scenario files, docs and tests.

Models, wheel types, friction laws and solvers are looked up here by name. To add a model,
write its file in ``wmrsim/models/`` and add one entry to :data:`MODELS` (docs/extending.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError, suggest
from .solvers import SOLVERS
from .wheels import WHEEL_TYPES

__all__ = ["ModelEntry", "MODELS", "FRICTION_LAWS", "get_model_entry", "listing"]


@dataclass(frozen=True)
class ModelEntry:
    """A registered model: ``factory`` is ``"module:Class"``; ``needs_robot``: a wheel table."""

    name: str
    factory: str
    description: str
    needs_robot: bool = False

    def load(self):
        import importlib

        mod, cls = self.factory.split(":")
        return getattr(importlib.import_module(mod), cls)


MODELS: dict[str, ModelEntry] = {
    e.name: e
    for e in (
        ModelEntry("unicycle", "wmrsim.models.unicycle:Unicycle",
                   "unicycle / differential drive kinematics; inputs v [m/s], omega [rad/s]"),
        ModelEntry("bicycle", "wmrsim.models.bicycle:Bicycle",
                   "bicycle / rear-drive tricycle kinematics; inputs v [m/s], beta_s [rad]"),
        ModelEntry("wheeled", "wmrsim.models.wheeled:WheeledRobot",
                   "any wheel table; inputs phi_dot_<wheel> [rad/s] and steering beta_<group>",
                   needs_robot=True),
    )
}

#: Friction laws (the skid-steer dynamics add their entries here).
FRICTION_LAWS: dict[str, str] = {}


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
        "friction laws": dict(FRICTION_LAWS) or {"(none yet)": "arrive with the dynamic models"},
        "solvers": {k: v.description for k, v in SOLVERS.items()},
    }
