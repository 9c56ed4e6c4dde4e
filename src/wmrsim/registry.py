"""One registry of names shared by the command line, scenario files, docs and tests.

Models, wheel types, friction laws and solvers are looked up here by name. To add a model,
write its file in ``wmrsim/models/`` and add one entry to :data:`MODELS` (docs/extending.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError, suggest
from .kinematics.wheels import WHEEL_TYPES
from .sim.solvers import SOLVERS

__all__ = ["ModelEntry", "MODELS", "FrictionEntry", "FRICTION_LAWS", "get_model_entry",
           "get_friction_law", "listing"]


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
        ModelEntry("trailers", "wmrsim.models.trailers:Trailers",
                   "tractor with N on/off-axle trailers (N-trailer kinematics); inputs "
                   "omega_0 [rad/s], v_0 [m/s]"),
        ModelEntry("skid_steer", "wmrsim.models.skid_steer:SkidSteer",
                   "4-wheel skid-steer dynamics with friction laws per wheel; inputs tau_left, "
                   "tau_right [N m]"),
        ModelEntry("skid_steer_slip", "wmrsim.models.skid_steer:SkidSteerSlip",
                   "skid-steer dynamics with wheel slip and wheel-spin states (tire LuGre); "
                   "inputs tau_left, tau_right [N m]"),
    )
}

@dataclass(frozen=True)
class FrictionEntry:
    """A registered friction law: ``factory`` is ``"module:Class"`` (a
    :class:`~wmrsim.friction.base.FrictionLaw`); ``description`` one line for ``wmrsim list``."""

    name: str
    factory: str
    description: str

    def load(self):
        import importlib

        mod, cls = self.factory.split(":")
        return getattr(importlib.import_module(mod), cls)


#: Friction laws by name (wmrsim/friction/, one file each; docs/friction.md).
FRICTION_LAWS: dict[str, FrictionEntry] = {
    e.name: e
    for e in (
        FrictionEntry("viscous", "wmrsim.friction.viscous:Viscous",
                      "viscous F = mu v [mu: N s/m]"),
        FrictionEntry("coulomb", "wmrsim.friction.coulomb:Coulomb",
                      "Coulomb regularised, F = Fc tanh(v / v_eps) [Fc: N, v_eps: m/s]"),
        FrictionEntry("stribeck", "wmrsim.friction.stribeck:Stribeck",
                      "static Stribeck curve F = g(v) tanh(v / v_eps) + sigma2 v"),
        FrictionEntry("lugre", "wmrsim.friction.lugre:LuGre",
                      "LuGre in force units, bristle state z [m]; optional sigma1(v) (vd)"),
        FrictionEntry("tire_lugre", "wmrsim.friction.tire_lugre:TireLuGre",
                      "normalised tire LuGre on the slip velocity (x normal load); "
                      "skid_steer_slip only"),
    )
}


def get_friction_law(name: str, where: str = "friction") -> FrictionEntry:
    """Look a friction law up by name; :class:`InputError` with a suggestion otherwise."""
    if not isinstance(name, str) or name not in FRICTION_LAWS:
        hint = suggest(str(name), FRICTION_LAWS) if isinstance(name, str) else ""
        raise InputError(f"unknown friction law {name!r}{hint}; expected one of "
                         f"{', '.join(FRICTION_LAWS)}", where)
    return FRICTION_LAWS[name]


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
        "friction laws": {k: v.description for k, v in FRICTION_LAWS.items()},
        "solvers": {k: v.description for k, v in SOLVERS.items()},
    }
