"""How a run ended: result codes, the status rules and their messages — one place for both
:func:`~wmrsim.sim.simulate` and :func:`~wmrsim.sim.simulate_batch`.

A compiled solve reports diffrax's result as a small integer of wmrsim's own
(:data:`RESULTS`: ``0`` successful, ``1`` stopped by an event, ``2`` too many steps, …),
computed inside the program from comparisons with ``diffrax.RESULTS`` (public API), and a
boolean mask ``event``: the blow-up guard first, then the model's terminating events.

The rules (:func:`classify`), in this order:

1. a model event fired and the solver stopped cleanly → ``"event"`` (a valid outcome);
2. the blow-up guard fired, or a sample the solver reached is non-finite or ``|x| ≥``
   :data:`BLOW_UP` → ``"failed"`` (the state diverged);
3. the solver failed (too many steps, step size underflow, a Newton failure) → ``"failed"``;
4. otherwise ``"success"``.

Rule 2 comes before 3 only for a solver that stopped cleanly: after a solver failure the
samples it never reached are ``inf`` too, which must not be reported as a blow-up.

After the run, a model's check of its results may find a violation (the ``wheeled`` model's
wheels slipping: ``report()["violation"]``). :func:`with_violation` adds it to the message,
and with ``strict`` makes the status ``"failed"`` (the samples are kept).
"""

from __future__ import annotations

import numpy as np

__all__ = ["RESULTS", "SUCCESS", "EVENT", "BLOW_UP", "STATUSES", "result_code", "classify",
           "solver_message", "with_violation"]

#: wmrsim's result codes: index → diffrax's ``RESULTS`` member of that name.
RESULTS = ("successful", "event_occurred", "max_steps_reached", "dt_min_reached", "singular",
           "breakdown", "nonlinear_max_steps_reached", "nonlinear_divergence")
SUCCESS, EVENT = 0, 1
#: A result diffrax reports that is none of :data:`RESULTS`.
OTHER = len(RESULTS)
#: Ceiling on |state| past which a run is declared diverged (treated like a non-finite state).
BLOW_UP = 1e12
STATUSES = ("success", "event", "failed")


def result_code(result):
    """wmrsim's code (an int32 jax scalar, :data:`RESULTS`) of a diffrax ``RESULTS`` value;
    traceable (used inside the compiled solves)."""
    import diffrax as dfx
    import jax.numpy as jnp

    code = jnp.asarray(OTHER, dtype=jnp.int32)
    for i in range(len(RESULTS) - 1, -1, -1):
        member = getattr(dfx.RESULTS, RESULTS[i], None)
        if member is not None:
            code = jnp.where(result == member, jnp.int32(i), code)
    return code


def classify(code, event_mask, finite):
    """The status rules (module docstring), vectorised over any leading robot axes.

    ``code`` (...,) int result codes; ``event_mask`` (..., 1 + n_events) bool, the blow-up
    guard then the model's events; ``finite`` (...,) bool: every reached sample finite and
    below :data:`BLOW_UP`. Returns ``(status, reason, first_event)``: ``status`` (...,) of
    :data:`STATUSES`; ``reason`` (...,) ``"event" | "blow_up" | "solver" | "success"``;
    ``first_event`` (...,) index of the first model event that fired (−1: none).
    """
    code = np.asarray(code)
    mask = np.asarray(event_mask, dtype=bool)
    finite = np.asarray(finite, dtype=bool)
    clean = (code == SUCCESS) | (code == EVENT)
    fired = mask[..., 1:]
    any_fired = fired.any(axis=-1) if fired.shape[-1] else np.zeros(code.shape, bool)
    first = np.where(any_fired, np.argmax(fired, axis=-1) if fired.shape[-1] else 0, -1)
    # rule by rule, as an index into _REASONS (integer arithmetic: cheap for one robot too)
    rule = np.where(any_fired & clean, 0,
                    np.where(mask[..., 0] | (clean & ~finite), 1, np.where(~clean, 2, 3)))
    return _STATUS_OF[rule], _REASONS[rule], first


_REASONS = np.array(["event", "blow_up", "solver", "success"])
_STATUS_OF = np.array(["event", "failed", "failed", "success"])


def solver_message(code: int, max_steps: int | None = None) -> str:
    """Words for a solver failure with result ``code``."""
    limit = f"max_steps = {max_steps}" if max_steps is not None else "max_steps"
    if not 0 <= code < len(RESULTS):
        return "an unrecognised solver result"
    name = RESULTS[code]
    return {
        "max_steps_reached": f"too many steps ({limit}); raise max_steps, or the problem may "
                             "be stiff — try solver = \"kvaerno5\"",
        "dt_min_reached": "step size underflow",
    }.get(name, name.replace("_", " "))


def with_violation(status: str, message: str, violation: str, strict: bool) -> tuple[str, str]:
    """Status and message of a run whose results violate a model's check (module docstring).

    ``violation``: words for what was violated (where, when, how much). Not ``strict``: the
    status stays and the message gains the words; ``strict``: the status becomes ``"failed"``
    (a run that already failed keeps its own message first).
    """
    if strict and status != "failed":
        return "failed", f"{violation}; strict = true makes this a failure ({message})"
    return status, f"{message}; {violation}"
