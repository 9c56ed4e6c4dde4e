"""LuGre dynamic friction in force units (Canudas de Wit, Olsson, Åström & Lischinsky 1995).

One bristle deflection ``z`` [m] per contact (docs/physics.md §4)::

    ż = v − σ0 |v| z / g(v)
    F = σ0 z + σ1(v) ż + σ2 v
    g(v) = Fc + (Fs − Fc) exp(−|v / vs|^δ)

with ``σ1(v) = σ1`` (default) or, when ``vd`` is given, the velocity-dependent damping
``σ1(v) = σ1 exp(−(v / vd)²)`` of Åström & Canudas de Wit (2008), which keeps the model
dissipative for any σ1.

Units: ``sigma0`` [N/m] > 0, ``sigma1``, ``sigma2`` [N s/m] ≥ 0, ``Fc`` [N] > 0, ``Fs`` [N] ≥ Fc,
``vs`` [m/s] > 0, ``vd`` [m/s] > 0. Defaults: Guide 1's Table V read in force units
(σ0 = 20, σ1 = 5, σ2 = 20, Fc = 0.28, Fs = 0.34, vs = 12.5). The exponent δ (2 in Guide 1) is
structure, a field of the law (``LuGre(delta=2.0)``; key ``delta`` in a scenario's friction
table): δ = 2 compiles to a product instead of a power, which halves the cost of the
right-hand side.

Exact results (tested): the steady state at constant ``v`` is ``z_ss = g(v) sgn(v) / σ0`` and
``F_ss(v) = g(v) sgn(v) + σ2 v``, reached exponentially with time constant ``g(v)/(σ0 |v|)``
(stiff for large σ0: use the implicit solver); ``|z(0)| ≤ Fs/σ0`` implies ``|z(t)| ≤ Fs/σ0``;
with constant σ1 the law is passive iff ``σ1 < σ2 Fc / (Fs − Fc)`` (Åström & Canudas de Wit
2008, eq. 7) — a set that violates it gets a :class:`~wmrsim.friction.base.FrictionWarning`.
The stored energy is ``½ σ0 z²``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError
from .base import FrictionLaw, FrictionParams, check_nonneg, read_delta, stribeck_curve

__all__ = ["LuGre", "AbstractLuGre", "LuGreParams", "LuGreLikeParams", "lugre_rate", "lugre_force",
           "passivity_bound"]


class LuGreLikeParams(FrictionParams):
    """Shared checks and Stribeck curve of the LuGre laws (no fields of its own).

    Subclasses name their lower and upper friction levels in ``low``/``high`` (``Fc``/``Fs``
    in force units, ``mu_c``/``mu_s`` normalised).
    """

    low: ClassVar[str] = "Fc"
    high: ClassVar[str] = "Fs"

    @classmethod
    def problems(cls, values):
        lo, hi = cls.low, cls.high
        out = (super().problems(values) or check_nonneg(values, ("sigma1", "sigma2"))
               or check_nonneg(values, ("sigma0", lo, "vs", "vd"), strict=True))
        if not out and np.any(values[hi] < values[lo]):
            out = [(hi, f"{hi} = {float(np.min(values[hi])):g} < {lo} = "
                        f"{float(np.max(values[lo])):g}; the static (breakaway) level {hi} must "
                        f"be ≥ the Coulomb level {lo}")]
        return out

    def g(self, v, delta: float = 2.0):
        """Stribeck curve ``g(v) = low + (high − low) exp(−|v/vs|^δ)`` (jnp)."""
        return stribeck_curve(v, getattr(self, self.low), getattr(self, self.high), self.vs,
                              delta)


class LuGreParams(LuGreLikeParams):
    """LuGre parameters in force units (see the module docstring for units and defaults).

    ``vd`` is used only by ``LuGre(velocity_damping=True)``.
    """

    sigma0: float = 20.0
    sigma1: float = 5.0
    sigma2: float = 20.0
    Fc: float = 0.28
    Fs: float = 0.34
    vs: float = 12.5
    vd: float = 0.1
    units: ClassVar[dict[str, str]] = {"sigma0": "N/m", "sigma1": "N s/m", "sigma2": "N s/m",
                                       "Fc": "N", "Fs": "N", "vs": "m/s", "vd": "m/s"}


def lugre_rate(v, z, p, delta: float = 2.0):
    """``ż = v − σ0 |v| z / g(v)``: ``v`` (k,), ``z`` (k,) → (k,) [m/s] (jnp)."""
    import jax.numpy as jnp

    return v - p.sigma0 * jnp.abs(v) * z / p.g(v, delta)


def lugre_force(v, z, p, velocity_damping: bool = False, delta: float = 2.0):
    """``F = σ0 z + σ1(v) ż + σ2 v``: ``v``, ``z`` (k,) → (k,) (jnp)."""
    import jax.numpy as jnp

    s1 = p.sigma1 * jnp.exp(-((v / p.vd) ** 2)) if velocity_damping else p.sigma1
    return p.sigma0 * z + s1 * lugre_rate(v, z, p, delta) + p.sigma2 * v


def passivity_bound(p) -> float:
    """``σ2 Fc / (Fs − Fc)`` (``inf`` when Fs = Fc): constant σ1 below it is passive."""
    lo, hi = float(np.max(getattr(p, p.low))), float(np.min(getattr(p, p.high)))
    s2 = float(np.min(p.sigma2))
    return float("inf") if hi <= lo else s2 * lo / (hi - lo)


@dataclass(frozen=True)
class AbstractLuGre(FrictionLaw):
    """The LuGre equations (module docstring), shared by :class:`LuGre` (force units) and
    :class:`~wmrsim.friction.tire_lugre.TireLuGre` (normalised, on the slip velocity), which
    differ in their parameter class only.

    ``velocity_damping``: use ``σ1(v) = σ1 exp(−(v/vd)²)``; scenario files switch it on by
    giving ``vd``. ``delta``: the Stribeck exponent δ (> 0).
    """

    velocity_damping: bool = False
    delta: float = 2.0

    def __post_init__(self):
        if type(self) is AbstractLuGre:
            raise TypeError("AbstractLuGre is abstract: use LuGre or TireLuGre")
        if not (isinstance(self.delta, int | float) and math.isfinite(self.delta)
                and self.delta > 0):
            raise InputError(f"delta = {self.delta!r}; expected an exponent > 0", "delta")
        object.__setattr__(self, "delta", float(self.delta))

    state_names: ClassVar[tuple[str, ...]] = ("z",)
    state_units: ClassVar[tuple[str, ...]] = ("m",)

    @classmethod
    def from_mapping(cls, values, where):
        """As :meth:`FrictionLaw.from_mapping`; a ``vd`` key turns velocity damping on and
        ``delta`` sets the exponent."""
        delta = read_delta(values, where, cls.delta)
        p = cls.params_from_mapping(values, where, extra=("delta",))
        return cls(velocity_damping="vd" in values, delta=delta), p

    def force(self, v, z, p):
        """``F = σ0 z + σ1(v) ż + σ2 v``: ``v`` (k,) [m/s], ``z`` (k, 1) [m] → (k,) [N]."""
        return lugre_force(v, z[..., 0], p, self.velocity_damping, self.delta)

    def state_rate(self, v, z, p):
        """``ż = v − σ0 |v| z / g(v)``: (k, 1) [m/s]."""
        return lugre_rate(v, z[..., 0], p, self.delta)[..., None]

    def steady_force(self, v, p):
        """``F_ss(v) = g(v) sgn(v) + σ2 v`` [N]."""
        import jax.numpy as jnp

        return p.g(v, self.delta) * jnp.sign(v) + p.sigma2 * v

    def steady_states(self, v, p):
        """``z_ss = g(v) sgn(v) / σ0``: (k, 1) [m]."""
        import jax.numpy as jnp

        return (p.g(v, self.delta) * jnp.sign(v) / p.sigma0)[..., None]

    def storage(self, z, p):
        """``½ σ0 z²`` [J], (k,)."""
        return 0.5 * p.sigma0 * z[..., 0] ** 2

    def storage_rate(self, v, z, p):
        """``σ0 z ż`` [W], (k,)."""
        return p.sigma0 * z[..., 0] * lugre_rate(v, z[..., 0], p, self.delta)

    #: problems and the passivity caveat are elementwise (a batch warns when a robot would)
    checks_batches: ClassVar[bool] = True

    def caveats(self, p):
        """The passivity condition ``σ1 < σ2 Fc/(Fs − Fc)`` (constant σ1 only), checked
        elementwise: for parameters of a batch (a leading robot axis) the message gives the
        first robot that breaks it."""
        if self.velocity_damping:
            return []
        lo_v, hi_v, s1_v, s2_v = np.broadcast_arrays(*(
            np.asarray(getattr(p, k), dtype=float) for k in (p.low, p.high, "sigma1",
                                                             "sigma2")))
        with np.errstate(divide="ignore", invalid="ignore"):
            bound_v = np.where(hi_v > lo_v, s2_v * lo_v / (hi_v - lo_v), np.inf)
        broken = s1_v >= bound_v
        if np.any(broken):
            i = np.unravel_index(np.argmax(broken), broken.shape)
            s1, bound = float(s1_v[i]), float(bound_v[i])
            lo, hi = p.low, p.high
            return [f"the {self.name} parameters violate the passivity condition sigma1 < "
                    f"sigma2*{lo}/({hi} - {lo}) (Åström & Canudas de Wit 2008, eq. 7): sigma1 = "
                    f"{s1:g} ≥ {bound:.4g}; the friction model can then return energy it never "
                    "received (limit cycles, unphysical acceleration near v = 0). Lower sigma1 "
                    "or give vd to use sigma1(v) = sigma1 exp(-(v/vd)^2)."]
        return []


@dataclass(frozen=True)
class LuGre(AbstractLuGre):
    """LuGre friction in force units (see module docstring)."""

    name: ClassVar[str] = "lugre"
    description: ClassVar[str] = ("LuGre in force units, bristle state z [m]; optional "
                                  "sigma1(v) (vd)")
    params_class: ClassVar[type] = LuGreParams
