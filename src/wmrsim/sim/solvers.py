"""Integrators by name, all from diffrax (physics is never integrated by hand-written loops).

========== =========================================================== ==========
name       method                                                      step size
========== =========================================================== ==========
dopri5     Dormand–Prince 5(4), MATLAB's ``ode45`` equivalent (default) adaptive
tsit5      Tsitouras 5(4)                                              adaptive
kvaerno5   Kværnø 5(4) ESDIRK, L-stable — for stiff models             adaptive
euler      explicit Euler (to match hand-written MATLAB loops)         fixed ``dt``
rk4        classic 4-stage Runge–Kutta (diffrax Butcher tableau)       fixed ``dt``
========== =========================================================== ==========
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError, suggest

__all__ = ["SolverInfo", "SOLVERS", "get_solver", "make_solver"]


@dataclass(frozen=True)
class SolverInfo:
    """Registry entry: ``order``, ``adaptive``, ``implicit``, rhs evaluations per step."""

    name: str
    description: str
    order: int
    adaptive: bool
    implicit: bool = False
    evals_per_step: int | None = None  # None: varies (implicit Newton iterations)
    first_same_as_last: bool = False


SOLVERS: dict[str, SolverInfo] = {
    s.name: s
    for s in (
        SolverInfo("dopri5", "Dormand–Prince 5(4), the ode45 equivalent", 5, True, False, 6, True),
        SolverInfo("tsit5", "Tsitouras 5(4)", 5, True, False, 6, True),
        SolverInfo("kvaerno5", "Kværnø 5(4) implicit ESDIRK for stiff models", 5, True, True),
        SolverInfo("euler", "explicit Euler, fixed step dt", 1, False, False, 1),
        SolverInfo("rk4", "classic Runge–Kutta 4, fixed step dt", 4, False, False, 4),
    )
}


def get_solver(name: str, where: str = "solver") -> SolverInfo:
    """Registry lookup; :class:`InputError` with a suggestion for unknown names."""
    if name not in SOLVERS:
        raise InputError(f"unknown solver {name!r}{suggest(name, SOLVERS)}; expected one of "
                         f"{', '.join(SOLVERS)}", where)
    return SOLVERS[name]


def make_solver(name: str, *, batched: bool = False):
    """A diffrax solver instance for a registered name.

    ``batched=True``: the solve integrates a batch — under ``jax.vmap`` (single-robot solves)
    or as a stacked ``(n_x, B)`` block (:mod:`wmrsim.sim.stacked`). Then ``kvaerno5`` solves
    its Newton systems with the unrolled elimination of :mod:`wmrsim.sim._blockdiag`, robot by
    robot and vectorised over the batch (a stacked block's dense Jacobian would be
    ``(n_x B)²``), instead of LAPACK, with the step-size controller's tolerances and norm.
    Under vmap jaxlib's batched LAPACK kernels spread over the intra-op thread pool, and with
    several host devices two such calls were seen to wait on each other forever (a benchmark
    run hung in ``jax::ParallelBatchMap``); the elimination is faster there too. For one robot
    LAPACK stays: the unrolled elimination is slower for a single system (docs/batch.md has
    the figures of both).
    """
    import diffrax as dfx

    get_solver(name)
    if name == "dopri5":
        return dfx.Dopri5()
    if name == "tsit5":
        return dfx.Tsit5()
    if name == "kvaerno5":
        if not batched:
            return dfx.Kvaerno5()
        from ._blockdiag import BlockDiagonalLU

        chord = dfx.with_stepsize_controller_tols(dfx.VeryChord)(linear_solver=BlockDiagonalLU())
        return dfx.Kvaerno5(root_finder=chord)
    if name == "euler":
        return dfx.Euler()
    from ._rk4 import RK4

    return RK4()
