"""Integrators by name.

``dopri5`` runs on wmrsim's own Dormand–Prince loop (diffrax's tableau and step-size rules,
a smaller program; :mod:`wmrsim.sim._loop`) for one robot (``simulate``, ``method =
"vmap"``) and for a stacked block alike; the tests compare it with diffrax's
``diffeqsolve`` on every model. Every other solver, and :func:`wmrsim.sim.solve` (reverse-mode
differentiable), runs diffrax's. What each path supports: :mod:`wmrsim.sim.capabilities`.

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

import math
from dataclasses import dataclass

from ..errors import InputError, shown, suggest

__all__ = ["SolverInfo", "SOLVERS", "get_solver", "make_solver", "check_tolerance",
           "fixed_steps", "MAX_STEPS", "MAX_TIME", "MAX_OUTPUT_VALUES", "COMPILER_OPTIONS"]

#: XLA options of wmrsim's single-robot programs (given to ``jax.jit(compiler_options=...)``
#: of those programs only, never process-wide). ``xla_cpu_use_fusion_emitters = False``: XLA's
#: CPU backend then emits its fused kernels through its older LLVM path, which compiles a
#: solve in about half the time (1.75 → 0.91 s for the skid-steer robot's program, 2.68 →
#: 1.34 s on diffrax's loop) at the same run time; a small program's run is dominated by
#: per-step bookkeeping, not by the code quality of its kernels (docs/performance.md). The
#: option is ignored by other backends.
COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

#: Largest step budget ``max_steps`` (a run that needs more is refused before it starts).
MAX_STEPS = 10_000_000
#: Largest |time| [s] of a time span (about 32 years).
MAX_TIME = 1e9
#: Largest output: samples × columns (states, inputs, derived quantities) of one robot —
#: 2·10⁷ float64 numbers, 160 MB per output array.
MAX_OUTPUT_VALUES = 20_000_000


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
    if not isinstance(name, str) or name not in SOLVERS:
        raise InputError(f"unknown solver {shown(name)}{suggest(str(name), SOLVERS)}; "
                         f"expected one of {', '.join(SOLVERS)}", where)
    return SOLVERS[name]


def check_tolerance(v, where: str) -> float:
    """``rtol``/``atol`` as a float in (0, 1); :class:`InputError` naming ``where`` otherwise
    (a tolerance of 1 or more turns the error control off)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 1):
        raise InputError(f"{where.rsplit('.', 1)[-1]} = {v!r}; expected a number in (0, 1) "
                         "(e.g. 1e-6; 1 or more turns the error control off)", where)
    return float(v)


def fixed_steps(t0: float, t1: float, dt: float, max_steps: int, where: str = "dt") -> int:
    """The number of steps of a fixed-step solver over ``[t0, t1]`` with step ``dt``;
    :class:`InputError` naming ``where`` when it exceeds ``max_steps`` (nothing is raised
    silently: give a larger ``max_steps``, up to :data:`MAX_STEPS`, or a larger ``dt``)."""
    ratio = (t1 - t0) / dt
    need = math.ceil(ratio) if ratio < 1e18 else None
    if need is None or need > max_steps:
        count = f"{ratio:.4g}" if need is None else f"{need}"
        raise InputError(f"dt = {dt:g} s over t = {t0:g}…{t1:g} s needs {count} steps, more "
                         f"than max_steps = {max_steps}; raise max_steps (at most {MAX_STEPS}) "
                         "or the step dt", where)
    return need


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
