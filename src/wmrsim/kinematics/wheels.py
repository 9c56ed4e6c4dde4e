"""Wheel types and their constraint rows (Siegwart & Nourbakhsh §3.2; docs/physics.md §1.1).

A wheel centre sits at polar coordinates ``(l, alpha)`` about the robot reference point P;
``beta`` is the angle of the wheel plane relative to the line from P to the wheel, ``r`` its
radius. For a steered or castor wheel ``beta`` is the angle at zero steering and the steering
coordinate adds to it.

Each wheel type writes its rows **once**, as a function of an array namespace ``xp``
(``numpy``, ``jax.numpy`` or ``sympy``), so the numeric simulation and the exact symbolic model
come from the same formula:

=========  ==============================================  ==================================
wheel      rolling row ``· ξ̇_R = r_eff φ̇``                 sliding row ``· ξ̇_R = 0``
=========  ==============================================  ==================================
fixed      ``[sin(α+β), −cos(α+β), −l cos β]``, r_eff = r  ``[cos(α+β), sin(α+β), l sin β]``
steered    same, with β = β0 + steering                    same, with β(t)
castor     same as fixed, β free                           none on the chassis (``+ d β̇``
                                                           absorbs it)
swedish    ``[sin(α+β+γ), −cos(α+β+γ), −l cos(β+γ)]``,     none on the chassis
           r_eff = r cos γ
spherical  same as fixed, β free                           none on the chassis
=========  ==============================================  ==================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from ..errors import InputError
from ..expr import Quantity, parse_quantity

__all__ = [
    "Wheel",
    "FixedWheel",
    "SteeredWheel",
    "CastorWheel",
    "SwedishWheel",
    "SphericalWheel",
    "WHEEL_TYPES",
    "rolling_row",
    "sliding_row",
]


def _q(x) -> Quantity:
    return x if isinstance(x, Quantity) else parse_quantity(x, symbols=True)


@dataclass(frozen=True)
class Wheel:
    """One wheel of a robot (abstract). Lengths in m, angles in rad.

    Attributes
    ----------
    alpha, beta, l, r: Quantity
        Polar angle and distance of the wheel centre about P, wheel-plane angle, radius.
    name: str
        Label used in messages, columns (``phi_dot_<name>``) and plots.
    driven: bool
        True if the wheel's spin rate is an input (its rolling row enters J1).
    """

    alpha: Quantity
    beta: Quantity
    l: Quantity
    r: Quantity
    name: str = ""
    driven: bool = True

    kind: ClassVar[str] = ""
    #: True when the wheel puts a sliding constraint on the chassis (enters C1).
    constrains_sliding: ClassVar[bool] = False
    #: True when β is a steering coordinate.
    steerable: ClassVar[bool] = False
    description: ClassVar[str] = ""

    def __post_init__(self):
        for f in ("alpha", "beta", "l", "r"):
            object.__setattr__(self, f, _q(getattr(self, f)))
        if self.r.is_numeric and not self.r.value > 0:
            raise InputError(
                f"radius r = {self.r.text} (= {self.r.value:g} m); a wheel radius must be > 0",
                f"wheel {self.name!r}",
            )

    @property
    def gamma_q(self) -> Quantity:
        return parse_quantity(0)

    def position(self) -> tuple[float, float]:
        """Wheel centre in the robot frame, ``(l cos α, l sin α)`` in m."""
        a, l = self.alpha.value, self.l.value
        return (l * math.cos(a), l * math.sin(a))


@dataclass(frozen=True)
class FixedWheel(Wheel):
    kind: ClassVar[str] = "fixed"
    constrains_sliding: ClassVar[bool] = True
    description: ClassVar[str] = "fixed standard wheel: rolls along its plane, no sideways slip"


@dataclass(frozen=True)
class SteeredWheel(Wheel):
    """Steered standard wheel; β = beta + steering angle of its steering group."""

    group: str = ""
    kind: ClassVar[str] = "steered"
    constrains_sliding: ClassVar[bool] = True
    steerable: ClassVar[bool] = True
    description: ClassVar[str] = "steered standard wheel: like fixed, with β(t) = β0 + steering"


@dataclass(frozen=True)
class CastorWheel(Wheel):
    """Castor (off-centred orientable) wheel with offset ``d`` > 0 [m]; passive by default."""

    d: Quantity = field(default_factory=lambda: parse_quantity(0))
    driven: bool = False
    kind: ClassVar[str] = "castor"
    description: ClassVar[str] = "castor wheel (offset d): free to swivel, no chassis constraint"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "d", _q(self.d))


@dataclass(frozen=True)
class SwedishWheel(Wheel):
    """Swedish wheel with roller angle ``gamma`` (0: omni wheel, π/4: Mecanum)."""

    gamma: Quantity = field(default_factory=lambda: parse_quantity(0))
    kind: ClassVar[str] = "swedish"
    description: ClassVar[str] = "Swedish wheel (roller angle γ; 0 = omni, π/4 = Mecanum)"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "gamma", _q(self.gamma))
        g = self.gamma
        if self.driven and g.is_numeric and abs(math.cos(g.value)) < 1e-9:
            raise InputError(
                f"gamma = {g.text}: at a roller angle of ±π/2 the rolling row loses φ̇, so the "
                "wheel cannot drive the robot; declare it driven = false or use another γ",
                f"wheel {self.name!r}",
            )

    @property
    def gamma_q(self) -> Quantity:
        return self.gamma


@dataclass(frozen=True)
class SphericalWheel(Wheel):
    driven: bool = False
    kind: ClassVar[str] = "spherical"
    description: ClassVar[str] = "spherical (ball) wheel: no chassis constraint"


WHEEL_TYPES: dict[str, type[Wheel]] = {
    w.kind: w for w in (FixedWheel, SteeredWheel, CastorWheel, SwedishWheel, SphericalWheel)
}


def rolling_row(xp, kind: str, alpha, beta, l, r, gamma=0):
    """Rolling constraint of one wheel: ``(row, r_eff)`` with ``row · ξ̇_R = r_eff φ̇``.

    ``xp`` is ``numpy``, ``jax.numpy`` or ``sympy``; the other arguments are scalars of that
    namespace. Swedish: ``[sin(α+β+γ), −cos(α+β+γ), −l cos(β+γ)]``, ``r_eff = r cos γ``;
    every other type: the same with γ = 0.
    """
    if kind != "swedish":
        gamma = 0
    a = alpha + beta + gamma
    return [xp.sin(a), -xp.cos(a), -l * xp.cos(beta + gamma)], r * xp.cos(gamma)


def sliding_row(xp, alpha, beta, l):
    """Sliding constraint of a fixed or steered wheel: ``[cos(α+β), sin(α+β), l sin β]``."""
    a = alpha + beta
    return [xp.cos(a), xp.sin(a), l * xp.sin(beta)]
