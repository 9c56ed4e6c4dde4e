"""Wheel–ground friction laws, one file each behind the :class:`~.base.FrictionLaw` contract.

========== ============================================================ ===========
name       law                                                          states
========== ============================================================ ===========
viscous    ``F = μ v``                                                  –
coulomb    ``F = Fc tanh(v / v_eps)`` (regularised Coulomb)             –
stribeck   ``F = g(v) tanh(v / v_eps) + σ2 v`` (static Stribeck curve)  –
lugre      LuGre in force units, optional σ1(v) damping                 ``z`` [m]
tire_lugre normalised LuGre on the slip velocity (×F_n), wheel slip     ``z`` [m]
========== ============================================================ ===========

:data:`FRICTION_LAWS` maps each name to its class (:func:`get_friction_law` looks one up,
with a suggestion for a near miss); :mod:`wmrsim.registry` lists them with everything else.
Import cost: numpy and equinox; jax computes only when a law is evaluated.
"""

from ..errors import InputError, suggest
from .base import FrictionLaw, FrictionParams, FrictionWarning
from .coulomb import Coulomb, CoulombParams
from .lugre import AbstractLuGre, LuGre, LuGreParams
from .stribeck import Stribeck, StribeckParams
from .tire_lugre import TireLuGre, TireLuGreParams
from .viscous import Viscous, ViscousParams

__all__ = ["FrictionLaw", "FrictionParams", "FrictionWarning", "Viscous", "ViscousParams",
           "Coulomb", "CoulombParams", "Stribeck", "StribeckParams", "AbstractLuGre", "LuGre",
           "LuGreParams", "TireLuGre", "TireLuGreParams", "FRICTION_LAWS", "get_friction_law"]

#: Friction laws by name (one file each; docs/friction.md).
FRICTION_LAWS: dict[str, type[FrictionLaw]] = {
    law.name: law for law in (Viscous, Coulomb, Stribeck, LuGre, TireLuGre)}


def get_friction_law(name: str, where: str = "friction") -> type[FrictionLaw]:
    """The friction law class registered as ``name``; :class:`InputError` naming ``where``
    (with a suggestion for a near miss) otherwise."""
    if not isinstance(name, str) or name not in FRICTION_LAWS:
        hint = suggest(str(name), FRICTION_LAWS) if isinstance(name, str) else ""
        raise InputError(f"unknown friction law {name!r}{hint}; expected one of "
                         f"{', '.join(FRICTION_LAWS)}", where)
    return FRICTION_LAWS[name]
