"""The motion model a filter runs on: a wmrsim model discretised over one filter interval.

A :class:`StateSpace` is the robot's own model as a discrete-time process

    x_{k+1} = step(t_k, x_k, Δt_k, w_k),   w_k ~ 𝒩(0, diag(input_sigma²)),

where ``step`` is ``substeps`` classic Runge–Kutta (RK4) steps of ``ẋ = model.rhs(t, x,
u(t) + w, params)`` over ``[t_k, t_k + Δt_k]`` — the perturbation ``w`` of the inputs held over
the interval — plus white noise of intensity ``state_density`` on each state. A filter
linearises exactly this function (``jax.jacfwd``), so its Jacobians are those of the
discretisation it runs, not of the continuous model. The process noise over one interval is

    Q_k = diag(state_density) Δt_k + G_k diag(input_sigma²) G_kᵀ,   G_k = ∂step/∂w at w = 0,

and its square root ``[diag(√(state_density Δt_k)), G_k diag(input_sigma)]`` (n × (n + n_w))
is what the square-root filters use (:func:`noise_sqrt`): ``Q_k`` is positive semi-definite by
construction, even where a density is zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .rk4 import rk4

__all__ = ["StateSpace", "state_space", "rk4", "noise_sqrt"]


@dataclass(frozen=True)
class StateSpace:
    """``x_{k+1} = step(t_k, x_k, Δt_k, w_k)``: the motion model over one filter interval
    (module docstring).

    ``names``, ``units`` (n,): the states (the model's, then the augmented parameters);
    ``angles``: indices of the angle states (wrapped in residuals and NEES); ``step``: pure JAX,
    ``step(t, x (n,), dt, w (n_w,)) -> (n,)``; ``state_density`` (n,) [unit²/s] the white-noise
    intensity on each state; ``input_sigma`` (n_w,) [input unit] the standard deviation of
    each input's perturbation, held over one interval and independent between intervals.
    ``input_names`` (n_w,) names the perturbed inputs (the model's inputs)."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    angles: tuple[int, ...]
    step: Callable
    state_density: np.ndarray
    input_sigma: np.ndarray
    input_names: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """The number of states."""
        return len(self.names)


def noise_sqrt(ss: StateSpace, t, x, dt, state_density=None, input_sigma=None):
    """The square root ``L_Q`` (n × (n + n_w)) of the process noise over ``[t, t + dt]`` at
    the state ``x``: ``L_Q L_Qᵀ = diag(q) dt + G diag(σ²) Gᵀ`` with ``G = ∂step/∂w`` (n, n_w)
    at ``w = 0`` (``jax.jacfwd``); ``q``, ``σ`` default to the StateSpace's ``state_density``
    and ``input_sigma`` (pass arrays to tune or differentiate them). Pure JAX."""
    import jax
    import jax.numpy as jnp

    q = jnp.asarray(ss.state_density if state_density is None else state_density)
    s = jnp.asarray(ss.input_sigma if input_sigma is None else input_sigma)
    parts = [jnp.diag(jnp.sqrt(q * dt))]
    if s.shape[0]:
        G = jax.jacfwd(lambda w: ss.step(t, x, dt, w))(jnp.zeros(s.shape[0], x.dtype))
        parts.append(G * s[None, :])
    return jnp.concatenate(parts, axis=1)


def _densities(value, size: int, names: Sequence[str], key: str) -> np.ndarray:
    """``value`` as a (size,) array of finite numbers ≥ 0: None → zeros, a number → that
    number on each, a mapping name → number (the others 0), or a sequence of ``size``."""
    if value is None:
        return np.zeros(size)
    if isinstance(value, dict):
        out = np.zeros(size)
        for k, v in value.items():
            if k not in names:
                raise InputError(f"unknown name {k!r}; expected one of {', '.join(names)}",
                                 key)
            out[list(names).index(k)] = _number(v, f"{key}.{k}")
        return out
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.full(size, _number(value, key))
    arr = np.asarray(value, dtype=float).reshape(-1) if not isinstance(value, str) else None
    if arr is None or arr.shape != (size,):
        raise InputError(f"expected {size} numbers ({', '.join(names)}), got {value!r}", key)
    for i, v in enumerate(arr):
        _number(float(v), f"{key}[{i}]")
    return arr


def _number(v, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or v < 0:
        raise InputError(f"expected a finite number ≥ 0, got {v!r}", key)
    return float(v)


def state_space(model, params, inputs, *, substeps: int = 1, augment: Sequence[str] = (),
                state_density=None, input_sigma=None, augment_density=None) -> StateSpace:
    """The :class:`StateSpace` of ``model`` with ``params`` driven by ``inputs`` (the model's
    input signals in its input order, :func:`wmrsim.sim.integrate.prepare`'s second output):
    ``step`` is ``substeps`` RK4 steps (:func:`rk4`) of ``model.rhs(t, x, evaluate(inputs, t)
    + w, params)`` (module docstring).

    ``state_density`` (n_x,) [state unit²/s] and ``input_sigma`` (n_u,) [input unit]: a
    number for all, a sequence, or a mapping name → value (others 0); default 0.
    ``augment``: model parameters as states, named as the fit names them (e.g. ``"r[0]"``),
    appended after the model's states and held constant by the motion model, with the
    random-walk intensity ``augment_density`` (one per name, default 0) — see
    :func:`wmrsim.estimation.augment.augmented_step`. The angle states are those whose unit
    is ``"rad"``."""
    from ..inputs.signals import evaluate

    if not (isinstance(substeps, int) and not isinstance(substeps, bool) and substeps >= 1):
        raise InputError(f"expected a whole number ≥ 1, got {substeps!r}", "substeps")
    names = tuple(model.state_names)
    units = tuple(model.state_units)
    u_names = tuple(model.input_names)
    inputs = tuple(inputs)
    if len(inputs) != len(u_names):
        raise InputError(f"expected {len(u_names)} input signals ({', '.join(u_names)}), got "
                         f"{len(inputs)}", "inputs")
    q = _densities(state_density, len(names), names, "state_density")
    s = _densities(input_sigma, len(u_names), u_names, "input_sigma")
    augment = tuple(augment)
    if augment:
        from .augment import augmented_step

        step, a_units = augmented_step(model, params, inputs, augment, substeps)
        qa = _densities(augment_density, len(augment), augment, "augment_density")
        return StateSpace(names + augment, units + a_units,
                          tuple(i for i, un in enumerate(units) if un == "rad"), step,
                          np.concatenate([q, qa]), s, u_names)
    if augment_density is not None:
        raise InputError("augment_density is given but no parameter is augmented",
                         "augment_density")

    def step(t, x, dt, w):
        return rk4(lambda tt, xx: model.rhs(tt, xx, evaluate(inputs, tt) + w, params), t, x,
                   dt, substeps)

    return StateSpace(names, units, tuple(i for i, un in enumerate(units) if un == "rad"),
                      step, q, s, u_names)
