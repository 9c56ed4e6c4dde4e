"""Exact symbolic kinematics in SymPy: the same rows as :mod:`wmrsim.kinematics`, kept exact.

Numbers written in the robot file stay exact (``2*pi/5`` stays ``2*pi/5``); symbols (``R``,
``r``) stay symbolic; steering coordinates are symbols ``beta_<group>``. For the seed's
5-wheel omni robot :func:`jacobian` gives ``r*[[0, 2*sin(2*pi/5)/5, ...], ...]`` and
:func:`world_jacobian` the seed's eq. 12 exactly.

>>> from wmrsim.robot import robot_from_dict
>>> omni = robot_from_dict({"wheels": [
...     {"name": str(i + 1), "type": "swedish", "alpha": f"2*pi*{i}/3", "l": "R", "r": "r"}
...     for i in range(3)]})
>>> jacobian(omni)[2, 0]
-r/(3*R)
"""

from __future__ import annotations

import sympy as sp

from .robot import Robot

__all__ = ["exact_table", "steering_symbols", "constraints", "jacobian", "world_jacobian",
           "exact_pinv", "latex", "theta"]

theta = sp.Symbol("theta", real=True)


def exact_table(robot: Robot) -> dict[str, list[sp.Expr]]:
    """Wheel table as exact SymPy expressions (symbols kept; no parameter values substituted)."""
    cols: dict[str, list[sp.Expr]] = {k: [] for k in ("alpha", "beta", "l", "r", "gamma", "d")}
    for w in robot.wheels:
        for k in ("alpha", "beta", "l", "r"):
            cols[k].append(getattr(w, k).exact)
        cols["gamma"].append(w.gamma_q.exact)
        d = getattr(w, "d", None)
        cols["d"].append(d.exact if d is not None else sp.Integer(0))
    return cols


def steering_symbols(robot: Robot) -> list[sp.Symbol]:
    """One real symbol ``beta_<group>`` per steering group (rad)."""
    return [sp.Symbol(f"beta_{g.name}", real=True) for g in robot.groups]


def constraints(robot: Robot, steer=None, numeric: bool = False):
    """Exact ``J1, J2, C1`` (:class:`~wmrsim.kinematics.Constraints` of SymPy matrices).

    ``steer``: SymPy expressions per group (default: the symbols of :func:`steering_symbols`).
    ``numeric``: substitute the robot's parameter values.
    """
    from . import kinematics

    s = list(steer) if steer is not None else steering_symbols(robot)
    c = kinematics.constraint_matrices(robot, s, xp=sp)
    if numeric:
        rep = _param_subs(robot)
        c = kinematics.Constraints(c.J1.subs(rep), [sp.nsimplify(x).subs(rep) for x in c.J2],
                                   c.C1.subs(rep), c.C1f.subs(rep), c.C1s.subs(rep), c.driven)
    return c


def _param_subs(robot: Robot) -> dict:
    return {sp.Symbol(k, positive=True): sp.nsimplify(v) for k, v in robot.parameters.items()}


def exact_pinv(A: sp.Matrix) -> sp.Matrix:
    """Moore–Penrose pseudo-inverse, exact: ``(AᵀA)⁻¹Aᵀ`` at full column rank, else SymPy's."""
    AtA = sp.simplify(A.T * A)
    if AtA.rank(simplify=True) == A.cols:
        return sp.simplify(AtA.inv() * A.T)
    return sp.simplify(A.pinv())


def jacobian(robot: Robot, steer=None, numeric: bool = False) -> sp.Matrix:
    """Exact forward Jacobian J (3 × n_driven): ``ξ̇_R = J φ̇`` (seed eq. 7, ``J = A# B``)."""
    from . import kinematics

    s = list(steer) if steer is not None else steering_symbols(robot)
    J = kinematics.forward_jacobian(robot, s, xp=sp)
    if numeric:
        J = J.subs(_param_subs(robot))
    return J.applyfunc(lambda e: sp.factor(sp.nsimplify(sp.simplify(e))))


def world_jacobian(robot: Robot, steer=None, numeric: bool = False) -> sp.Matrix:
    """Exact world-frame Jacobian ``R(θ)ᵀ J`` (3 × n_driven), seed eq. 12 (transposed there)."""
    c, s = sp.cos(theta), sp.sin(theta)
    Rt = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return (Rt * jacobian(robot, steer, numeric)).applyfunc(sp.simplify)


def latex(expr) -> str:
    """LaTeX of a SymPy expression or matrix (``bmatrix``)."""
    return sp.latex(expr, mat_delim="", mat_str="bmatrix")
