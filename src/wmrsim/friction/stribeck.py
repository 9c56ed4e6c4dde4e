"""Static Stribeck curve: ``F = g(v) tanh(v / v_eps) + σ2 v`` (no internal state).

``g(v) = Fc + (Fs − Fc) exp(−|v/vs|^δ)`` is the Stribeck curve of docs/physics.md §4: the
steady-state map of LuGre (``F_ss(v) = g(v) sgn(v) + σ2 v``) without the bristle dynamics, with
``sgn`` regularised by ``tanh(v / v_eps)`` as in :mod:`~wmrsim.friction.coulomb`.

``Fc`` [N] ≥ 0, ``Fs`` [N] ≥ ``Fc``, ``vs`` [m/s] > 0, ``sigma2`` [N s/m] ≥ 0, ``v_eps``
[m/s] > 0. Defaults: Guide 1's Table V (Fc 0.28, Fs 0.34, vs 12.5, σ2 20) and v_eps 1e-3.
The exponent δ (default 2) is the law's ``delta`` field (structure, as for LuGre).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import FrictionLaw, FrictionParams, check_nonneg, read_delta, stribeck_curve

__all__ = ["Stribeck", "StribeckParams"]


class StribeckParams(FrictionParams):
    """See the module docstring for meanings and units."""

    Fc: float = 0.28
    Fs: float = 0.34
    vs: float = 12.5
    sigma2: float = 20.0
    v_eps: float = 1e-3
    units: ClassVar[dict[str, str]] = {"Fc": "N", "Fs": "N", "vs": "m/s",
                                       "sigma2": "N s/m", "v_eps": "m/s"}

    @classmethod
    def problems(cls, values):
        out = (super().problems(values) or check_nonneg(values, ("Fc", "sigma2"))
               or check_nonneg(values, ("vs", "v_eps"), strict=True))
        if not out and np.any(values["Fs"] < values["Fc"]):
            out = [("Fs", f"Fs = {float(np.min(values['Fs'])):g} N < Fc = "
                          f"{float(np.max(values['Fc'])):g} N; the static (breakaway) level Fs "
                          "must be ≥ the Coulomb level Fc")]
        return out


@dataclass(frozen=True)
class Stribeck(FrictionLaw):
    """``F = g(v) tanh(v / v_eps) + σ2 v`` (see module docstring)."""

    name: ClassVar[str] = "stribeck"
    checks_batches: ClassVar[bool] = True    # elementwise checks only
    description: ClassVar[str] = "static Stribeck curve F = g(v) tanh(v / v_eps) + sigma2 v"
    params_class: ClassVar[type] = StribeckParams

    delta: float = 2.0

    @classmethod
    def from_mapping(cls, values, where):
        """As :meth:`FrictionLaw.from_mapping`; ``delta`` sets the exponent (structure)."""
        delta = read_delta(values, where, cls.delta)
        return cls(delta=delta), cls.params_from_mapping(values, where, extra=("delta",))

    def force(self, v, z, p):
        """``F = g(v) tanh(v / v_eps) + σ2 v``: ``v`` (k,) [m/s] → (k,) [N]."""
        import jax.numpy as jnp

        g = stribeck_curve(v, p.Fc, p.Fs, p.vs, self.delta)
        return g * jnp.tanh(v / p.v_eps) + p.sigma2 * v

    def steady_force(self, v, p):
        """Same as :meth:`force` (static law)."""
        return self.force(v, None, p)
