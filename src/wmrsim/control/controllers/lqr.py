"""Generic LQR for any model, designed from the model's own linearisation (``jax.jacfwd``).

B. D. O. Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, Prentice Hall
1990, ch. 3. About an operating point ``(x*, u*)`` of the plant, with ``ξ`` the regulated
states (a subset of the plant's, named in ``states``) and

    A = ∂f_ξ/∂ξ (x*, u*),   B = ∂f_ξ/∂u (x*, u*)        (jax.jacfwd of plant.rhs)

the gain minimising ``∫ ξᵀQξ + uᵀRu dt`` is ``K = R⁻¹BᵀP`` with ``P`` the stabilising solution
of the continuous algebraic Riccati equation ``AᵀP + PA − PBR⁻¹BᵀP + Q = 0``, by the Schur
method (:func:`care`). The command is

    u = u* − K (ξ − ξ*)

The regulated states must not depend on the others at the operating point (a chain's
headings and lateral offset do not depend on its position along the line); positions along a
moving reference are excluded so. Design options (scenario ``[controller]``): ``states``
(names), ``x_op`` / ``u_op`` (tables name → value, missing = 0), ``Q``, ``R`` (diagonals, or
full matrices). ``K``, ``x_ref`` and ``u_ref`` are the parameters (a sweep can vary them).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import equinox as eqx
import numpy as np
from jax.typing import ArrayLike

from ..._float64 import with_float64
from ...errors import InputError, shown, suggest
from ..base import Controller

__all__ = ["LQR", "LQRGains", "care", "care_for", "linearise", "design"]


class LQRGains(eqx.Module):
    """``K`` (n_u, k) gain; ``x_ref`` (k,) the regulated states' operating values; ``u_ref``
    (n_u,) the operating input."""

    K: ArrayLike
    x_ref: ArrayLike
    u_ref: ArrayLike


def care(A, B, Q, R):
    """Stabilising solution ``P`` of ``AᵀP + PA − PBR⁻¹BᵀP + Q = 0`` (numpy, host side) by
    the Schur method (A. J. Laub, *A Schur method for solving algebraic Riccati equations*,
    IEEE TAC 24(6), 1979; ``scipy.linalg.solve_continuous_are``): an ordered Schur form of
    the Hamiltonian ``[[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]``, whose orthonormal basis of the stable
    invariant subspace stays well conditioned where eigenvectors would not (repeated or
    close eigenvalues). Raises :class:`InputError` when (A, B) is not stabilisable: no
    solution, or ``A − BR⁻¹BᵀP`` not stable."""
    from scipy.linalg import solve_continuous_are

    A, B, Q, R = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, Q, R))
    refused = InputError("the linearisation is not stabilisable (a mode that the inputs "
                         "cannot move is not stable): regulate other states, or choose "
                         "another operating point", "controller.states")
    try:
        P = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        raise refused from None
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P)
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    scale = max(1.0, float(np.abs(H).max()))
    if not np.isfinite(P).all() or np.linalg.eigvals(A - B @ K).real.max() > -1e-8 * scale:
        raise refused
    return P


def care_for(plant, A, B, Q, R, where: str):
    """:func:`care` for ``plant``'s linearisation; its refusal names the model's parameters
    (``params``), the operating point and the weights, all of which decide it."""
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise InputError(f"the {plant.name} model's linearisation at the operating point is "
                         "not finite: check its params and the operating point", where)
    try:
        return care(A, B, Q, R)
    except InputError as e:
        raise InputError(f"{e.detail}; with the {plant.name} model's params at this "
                         "operating point (x_op, u_op) and these weights (Q, R)", where) from None


@with_float64
def linearise(plant, pp, x_op, u_op, idx):
    """``(A, B)`` of ``plant.rhs`` at ``(x_op, u_op)`` restricted to the state indices
    ``idx`` (numpy arrays (k, k), (k, n_u)), and the full ``∂f/∂x`` (n_x, n_x)."""
    import jax
    import jax.numpy as jnp

    x = jnp.asarray(x_op, float)
    u = jnp.asarray(u_op, float)
    # one compiled program (op-by-op evaluation would compile every jax operation on its own)
    fx, fu = jax.jit(lambda xx, uu, q: (jax.jacfwd(lambda a: plant.rhs(0.0, a, uu, q))(xx),
                                        jax.jacfwd(lambda b: plant.rhs(0.0, xx, b, q))(uu)))(
        x, u, pp)
    fx, fu = np.asarray(fx), np.asarray(fu)
    idx = np.asarray(idx)
    return fx[np.ix_(idx, idx)], fu[idx], fx


def _matrix(v, k: int, where: str) -> np.ndarray:
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{shown(v)}; expected {k} diagonal weights or a {k}×{k} matrix",
                         where) from None
    if a.ndim == 0:
        a = np.full(k, float(a))
    if a.shape == (k,):
        a = np.diag(a)
    if a.shape != (k, k) or not np.isfinite(a).all():
        raise InputError(f"{shown(v)}; expected {k} diagonal weights or a {k}×{k} matrix",
                         where)
    return a


def design(plant, pp, states, x_op: Mapping, u_op: Mapping, Q, R, where="controller"):
    """``(idx, LQRGains, info)`` of the LQR about the operating point (module docstring);
    ``info``: ``A``, ``B``, ``P`` and the designed closed-loop eigenvalues of ``A − BK``."""
    names, ins = plant.state_names, plant.input_names
    if not isinstance(states, list | tuple) or not states:
        raise InputError(f"states = {shown(states)}; expected a list of state names to "
                         f"regulate, some of {', '.join(names)}", f"{where}.states")
    for s in states:
        if s not in names:
            raise InputError(f"unknown state {shown(s)}{suggest(str(s), names)}; states: "
                             f"{', '.join(names)}", f"{where}.states")
    for key, tab, known in (("x_op", x_op, names), ("u_op", u_op, ins)):
        if not isinstance(tab, Mapping):
            raise InputError(f"{shown(tab)}; expected a table name = value", f"{where}.{key}")
        for k in tab:
            if k not in known:
                raise InputError(f"unknown name {shown(k)}{suggest(str(k), known)}; expected "
                                 f"one of {', '.join(known)}", f"{where}.{key}.{k}")
    from ...expr import parse_quantity

    x = np.array([parse_quantity(x_op.get(n, 0.0), f"{where}.x_op.{n}").value for n in names])
    u = np.array([parse_quantity(u_op.get(n, 0.0), f"{where}.u_op.{n}").value for n in ins])
    idx = tuple(names.index(s) for s in states)
    A, B, fx = linearise(plant, pp, x, u, idx)
    others = [i for i in range(len(names)) if i not in idx]
    if others and np.abs(fx[np.ix_(list(idx), others)]).max() > 1e-9:
        bad = names[others[int(np.argmax(np.abs(fx[np.ix_(list(idx), others)]).max(axis=0)))]]
        raise InputError(f"the regulated states depend on {bad!r} at the operating point; "
                         "add it to states", f"{where}.states")
    k = len(idx)
    Qm = _matrix(Q if Q is not None else 1.0, k, f"{where}.Q")
    Rm = _matrix(R if R is not None else 1.0, len(ins), f"{where}.R")
    if np.any(np.linalg.eigvalsh(0.5 * (Rm + Rm.T)) <= 0):
        raise InputError("R must be positive definite", f"{where}.R")
    P = care_for(plant, A, B, Qm, Rm, f"{where}.states")
    K = np.linalg.solve(Rm, B.T @ P)
    eig = np.linalg.eigvals(A - B @ K)
    gains = LQRGains(K, x[list(idx)], u)
    return idx, gains, {"A": A, "B": B, "P": P, "eigenvalues": eig}


@dataclass(frozen=True)
class LQR(Controller):
    """Generic LQR (module docstring); ``idx``: the regulated states' indices."""

    idx: tuple[int, ...] = ()

    name: ClassVar[str] = "lqr"
    description: ClassVar[str] = ("LQR about an operating point from the model's jacfwd "
                                  "linearisation (any model)")

    def default_params(self, plant):
        nu = len(plant.input_names)
        return LQRGains(np.zeros((nu, len(self.idx))), np.zeros(len(self.idx)), np.zeros(nu))

    def command(self, plant, t, x, z, ref, gains, plant_params):
        import jax.numpy as jnp

        xi = x[jnp.asarray(self.idx)]
        return gains.u_ref - gains.K @ (xi - gains.x_ref)

    @classmethod
    def build(cls, plant, plant_params, options, gains, where):
        allowed = ("states", "x_op", "u_op", "Q", "R")
        for k in options:
            if k not in allowed:
                raise InputError(f"unknown option {shown(k)}{suggest(str(k), allowed)} of the "
                                 f"'lqr' controller; its options are: {', '.join(allowed)}",
                                 f"{where}.{k}")
        if "states" not in options:
            raise InputError("the 'lqr' controller needs states = [names of the states to "
                             "regulate]", f"{where}.states")
        idx, g, _info = design(plant, plant_params, options["states"],
                               options.get("x_op", {}), options.get("u_op", {}),
                               options.get("Q"), options.get("R"), where)
        if gains:
            raise InputError("the LQR's gain is designed from Q and R; give those, not gains",
                             f"{where}.gains")
        return cls(idx), g
