"""What each integration path does: one table, one check, one message.

A solve runs on one of three paths:

* ``"loop"`` — wmrsim's Dormand–Prince loop (:mod:`wmrsim.sim._loop`) with one robot's rules
  (:func:`wmrsim.sim.integrate.solve_dopri5`): what :func:`~wmrsim.sim.simulate` runs for
  ``dopri5``, and, under ``jax.vmap``, a batch's ``method = "vmap"``.
* ``"stacked"`` — the same loop with a block's rules, a block of robots as one system
  (:func:`wmrsim.sim.stacked.solve_stacked` with ``dopri5``): a batch's
  ``method = "stacked"``.
* ``"diffrax"`` — diffrax's ``diffeqsolve`` (:func:`wmrsim.sim.integrate.solve`, and the
  stacked block of the other solvers): every solver of :data:`wmrsim.sim.solvers.SOLVERS`.

:data:`CAPABILITIES` says, for each path and capability, how the path honours it, or None
where it refuses it; :func:`require` is the one check every path calls, and raises the one
message of :func:`refusal`. ``tests/sim/test_capabilities.py`` runs every cell: each one
either runs or raises that message.
"""

from __future__ import annotations

from ..errors import InputError

__all__ = ["PATHS", "CAPABILITIES", "require", "refusal", "path_of"]

#: The integration paths (module docstring).
PATHS = ("loop", "stacked", "diffrax")

#: path → capability → how it is honoured (None: refused). The capabilities: ``events``
#: (a model's terminating events), ``resets`` (state resets at sample instants: a sampled
#: controller's hold), ``dense`` (samples at arbitrary output times, interpolated), ``jumps``
#: (steps clipped at the break points of the inputs), ``gradients`` (``jax.grad``).
CAPABILITIES: dict[str, dict[str, str | None]] = {
    "loop": {
        "events": "located on the step's dense output (Illinois root search); the run stops",
        "resets": "steps end on each sample instant, where the state is reset",
        "dense": "4th-order dense output of Dormand–Prince",
        "jumps": "steps end on kinks and one rounding unit before jumps",
        "gradients": "forward mode; reverse mode from forward sensitivities (grad=True)",
    },
    "stacked": {
        "events": "checked at the output samples; the robots that fired are re-run alone on "
                  "the loop (simulate_batch)",
        "resets": "steps end on each sample instant, where every robot's state is reset",
        "dense": "4th-order dense output of Dormand–Prince (or the end points only)",
        "jumps": "steps end on kinks and one rounding unit before jumps",
        "gradients": None,
    },
    "diffrax": {
        "events": "diffrax's event root finder; the run stops",
        "resets": None,
        "dense": "diffrax's dense output of the solver",
        "jumps": "diffrax's ClipStepSizeController (jump_ts, step_ts)",
        "gradients": "reverse mode through diffrax's loop (RecursiveCheckpointAdjoint)",
    },
}

#: Which path runs a capability that another path refuses.
_INSTEAD = {"resets": "solver 'dopri5' (method 'stacked' or 'vmap' in a batch)",
            "gradients": "solve_dopri5(grad=True) or solve (diffrax)"}

#: What a capability is, in a message.
_WHAT = {"events": "terminating events", "resets": "a sampled controller (state resets at its "
         "sample instants)", "dense": "interpolated output samples",
         "jumps": "break points of the inputs", "gradients": "jax.grad"}


def path_of(solver: str, method: str = "loop") -> str:
    """The path (:data:`PATHS`) that runs ``solver`` with batch ``method`` (``"loop"`` for one
    robot, ``"vmap"`` or ``"stacked"``): wmrsim's loops run ``dopri5``, diffrax the rest."""
    if solver != "dopri5":
        return "diffrax"
    return "stacked" if method == "stacked" else "loop"


def refusal(path: str, capability: str, solver: str) -> str:
    """The one message of a refused capability: what was asked, on which path, and what runs
    it instead."""
    return (f"solver {solver!r} on the {path} path does not support {_WHAT[capability]}; "
            f"use {_INSTEAD.get(capability, 'another solver')}")


def require(path: str, capability: str, solver: str, where: str = "solver") -> str:
    """How ``path`` honours ``capability`` (a phrase of :data:`CAPABILITIES`), or
    :class:`~wmrsim.errors.InputError` naming ``where`` with :func:`refusal`'s message."""
    how = CAPABILITIES[path][capability]
    if how is None:
        raise InputError(refusal(path, capability, solver), where)
    return how
