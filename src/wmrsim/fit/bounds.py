"""The model's own parameter rules as bounds of a fit.

A fit must not return a value the model refuses (a negative mass, a Coulomb level below zero or
above the static one, a wheel radius ≤ 0): ``wmrsim validate`` would then refuse the fitted
scenario. Each model states its rules once, in ``validate_params`` (host code raising
:class:`~wmrsim.errors.InputError`); this module reads them from there instead of asking every
model for a second, declarative copy.

For each free parameter ``θ_j``, with the others at their start values, :func:`model_bounds`
walks away from the start in both directions, ``θ₀ ± s·2^k`` (``s`` the parameter's scale,
``k = 0, 1, …, 40``), until the model refuses the value, then bisects between the last accepted
and the first refused value to the boundary, until it is bracketed to ``10⁻⁹`` of its size
(:data:`_RESOLUTION`; the accepted end is kept). A boundary within ``2·10⁻⁹·s`` of 0 is taken
as 0. The result is the largest interval around the start, along
that axis, inside the model's valid set: for rules on one parameter (``m > 0``, ``Fc > 0``) it
is the rule itself; for a rule between two parameters (``Fc ≤ Fs``) it holds the other at its
start (``Fc ≤ Fs₀`` when only Fc is free). When both of such a pair are free the box of the two
axes is not the valid set (``Fc`` near ``Fs₀`` and ``Fs`` near ``Fc₀`` violate ``Fc ≤ Fs``):
the fit checks its result with ``validate_params`` again (:func:`refusal`) and fails, naming
the rule, rather than return such a value.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np

from ..errors import InputError

__all__ = ["model_bounds", "refusal"]

_EXPAND = 40
_BISECT = 60
#: The bisection stops when the boundary is bracketed to this fraction of its magnitude (the
#: value kept is the last accepted one, so every value inside is valid either way).
_RESOLUTION = 1e-9


def refusal(model, params) -> str | None:
    """The model's reason to refuse ``params`` (the message of its ``validate_params``), or
    ``None`` when it accepts them. Warnings it gives on the way (friction caveats) are not
    shown: this is a check, not the user's scenario."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.validate_params(params)
    except InputError as e:
        return str(e)
    except (ValueError, TypeError, ArithmeticError) as e:   # a value the checks cannot handle
        return f"{type(e).__name__}: {e}"
    return None


def _with(params, free, j: int, value: float):
    """``params`` with the free parameter ``free[j]`` set to ``value``, the others at their
    start values (:func:`~wmrsim.scenario.fit_params.set_values`, which also maps a robot
    symbol into the wheel table), as host numpy arrays."""
    import jax

    from .._float64 import float64
    from ..scenario.fit_params import set_values

    theta = np.array([f.start for f in free], dtype=float)
    theta[j] = value
    with float64():
        return jax.tree_util.tree_map(np.asarray, set_values(params, free, theta))


def _edge(ok, start: float, direction: float, scale: float) -> float:
    """The boundary of ``ok`` from ``start`` along ``direction`` (±1): ±inf when none."""
    good = start
    for k in range(_EXPAND):
        trial = start + direction * scale * 2.0 ** k
        if not math.isfinite(trial):
            return direction * math.inf
        if not ok(trial):
            bad = trial
            break
        good = trial
    else:
        return direction * math.inf
    for _ in range(_BISECT):
        mid = 0.5 * (good + bad)
        if mid in (good, bad) or abs(bad - good) <= _RESOLUTION * max(abs(good), scale):
            break
        if ok(mid):
            good = mid
        else:
            bad = mid
    edge = good                         # the last accepted value: every value inside is valid
    if abs(edge) <= 2.0 * _RESOLUTION * scale:    # a boundary at 0, to the probe's resolution
        edge = 0.0
    return edge


def model_bounds(model, params, free: Sequence) -> list[tuple[float, float]]:
    """``(lower, upper)`` per free parameter: the interval around its start value, with the
    other parameters at theirs, that ``model.validate_params`` accepts (module docstring);
    ``±inf`` where it accepts everything up to ``2⁴⁰`` scales away. ``free`` are
    :class:`~wmrsim.scenario.fit_params.FreeParam`. Raises :class:`InputError` when the start
    itself is refused."""
    why = refusal(model, params)
    if why is not None:
        raise InputError(f"the start values are refused by the model: {why}", "params")
    out = []
    for j, fp in enumerate(free):
        def ok(v, _j=j):
            return refusal(model, _with(params, free, _j, v)) is None

        s = fp.scale
        out.append((_edge(ok, fp.start, -1.0, s), _edge(ok, fp.start, 1.0, s)))
    return out
