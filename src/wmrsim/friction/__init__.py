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

Laws are looked up by name in :data:`wmrsim.registry.FRICTION_LAWS`
(:func:`wmrsim.registry.get_friction_law`). Import cost: numpy and equinox only; jax is
imported when a law is evaluated.
"""

from .base import FrictionLaw, FrictionParams, FrictionWarning
from .coulomb import Coulomb, CoulombParams
from .lugre import LuGre, LuGreParams
from .stribeck import Stribeck, StribeckParams
from .tire_lugre import TireLuGre, TireLuGreParams
from .viscous import Viscous, ViscousParams

__all__ = ["FrictionLaw", "FrictionParams", "FrictionWarning", "Viscous", "ViscousParams",
           "Coulomb", "CoulombParams", "Stribeck", "StribeckParams", "LuGre", "LuGreParams",
           "TireLuGre", "TireLuGreParams"]
