"""Classic fourth-order Runge–Kutta as a diffrax explicit Runge–Kutta solver.

Diffrax ships no classic RK4; it is defined here the way diffrax defines its own explicit
methods (a Butcher tableau on :class:`diffrax.AbstractERK`, see diffrax's ``_solver/heun.py``),
so stepping, saving and statistics stay diffrax's. It has no error estimate: fixed steps only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import numpy as np

_TABLEAU = dfx.ButcherTableau(
    c=np.array([0.5, 0.5, 1.0]),
    b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    b_error=np.zeros(4),
    a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
)


class RK4(dfx.AbstractERK):
    """Classic RK4: 4 stages, order 4, fixed step (use with ``ConstantStepSize``)."""

    tableau: ClassVar[dfx.ButcherTableau] = _TABLEAU
    interpolation_cls: ClassVar[Callable[..., dfx.ThirdOrderHermitePolynomialInterpolation]] = (
        dfx.ThirdOrderHermitePolynomialInterpolation.from_k
    )

    def order(self, terms):
        return 4
