"""Model parameters as states: a wheel radius or an x_ICR estimated with the pose.

An augmented state is a parameter of the model's pytree, named as the fit names it —
``"m"``, ``"friction.sigma2"``, ``"r[0]"`` (one entry of an array field), ``"r[0,1]"`` (entries
tied to one value) — appended after the model's states and constant under the motion model
(``θ̇ = 0``, with a random walk of intensity ``augment_density`` in the filter). The step of
the augmented state ``z = (x, θ)`` is

    z_{k+1} = (step_θ(t_k, x_k, Δt_k, w_k), θ_k)

where ``step_θ`` is the model's RK4 step with the parameters set to ``θ`` (``equinox.tree_at``,
traceable), so ``jax.jacfwd`` gives the exact ``∂x_{k+1}/∂θ`` too. The names follow the fit's
grammar (:mod:`wmrsim.models.param_names`); a robot's ``[parameters]`` symbols (which set
several wheel-table entries through the scenario's expressions) are the scenario layer's to
resolve into entries — name the entries here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError

__all__ = ["parse_param", "param_values", "with_params", "augmented_step", "augmented_rates"]

def parse_param(name: str, where: str = "augment") -> tuple[tuple[str, ...],
                                                            tuple[int, ...] | None]:
    """``"friction.sigma2"`` → ``(("friction", "sigma2"), None)``; ``"r[0,1]"`` →
    ``(("r",), (0, 1))`` (:func:`wmrsim.models.param_names.parse_name`, the fit's grammar);
    an :class:`InputError` naming ``where`` for anything else."""
    from ..models.param_names import parse_name

    return parse_name(name, where)


def _get(params, path, name, where):
    obj = params
    for i, k in enumerate(path):
        if obj is None or not hasattr(obj, "__dict__") or k not in vars(obj):
            known = [] if obj is None or not hasattr(obj, "__dict__") else list(vars(obj))
            raise InputError(f"unknown parameter {name!r}: {'.'.join(path[:i]) or 'the model'}"
                             f" has {', '.join(known) or 'no parameters'}", where)
        obj = getattr(obj, k)
    return obj


def param_values(params, names: Sequence[str], where: str = "augment") -> np.ndarray:
    """The current values (len(names),) of the named parameters in ``params`` — the
    augmented states' start values (tied entries must agree)."""
    out = []
    for j, name in enumerate(names):
        path, idx = parse_param(name, f"{where}[{j}]")
        v = np.asarray(_get(params, path, name, f"{where}[{j}]"), dtype=float)
        if idx is None:
            if v.ndim != 0:
                raise InputError(f"{name!r} is an array of {v.size} values; name one entry, "
                                 f"e.g. '{name}[0]'", f"{where}[{j}]")
            out.append(float(v))
            continue
        if v.ndim != 1 or max(idx) >= v.size:
            raise InputError(f"{name!r}: {'.'.join(path)} has {v.size if v.ndim else 'no'} "
                             "entries to index", f"{where}[{j}]")
        vals = v[list(idx)]
        if not np.all(vals == vals[0]):
            raise InputError(f"{name!r} ties entries with different values {vals.tolist()}",
                             f"{where}[{j}]")
        out.append(float(vals[0]))
    return np.asarray(out)


def with_params(params, names: Sequence[str], theta):
    """``params`` with the named parameters set to ``theta`` (len(names),) — traceable
    (``theta`` may be a JAX array); tied entries all get the one value."""
    import equinox as eqx
    import jax.numpy as jnp

    for j, name in enumerate(names):
        path, idx = parse_param(name)

        def get(p, _path=path):
            for k in _path:
                p = getattr(p, k)
            return p

        old = jnp.asarray(get(params), dtype=jnp.result_type(float))
        new = theta[j] + 0 * old if idx is None else old.at[jnp.array(idx)].set(theta[j])
        params = eqx.tree_at(get, params, new)
    return params


def augmented_step(model, params, inputs, names: Sequence[str], substeps: int = 1):
    """``(step, units)``: the augmented state's step (module docstring) for ``model`` with
    ``params`` driven by ``inputs`` (its signals), and the units of the augmented states
    (``""``: a parameter's unit is the model's documentation's). Checks every name against
    ``params`` (an :class:`InputError` naming ``augment[j]``)."""
    import jax.numpy as jnp

    from ..inputs.signals import evaluate
    from .rk4 import rk4

    names = tuple(names)
    if len(set(names)) != len(names):
        raise InputError(f"a parameter is named twice in {list(names)}", "augment")
    param_values(params, names)                        # checks the names
    n_x = len(model.state_names)

    def step(t, z, dt, w):
        x, th = z[:n_x], z[n_x:]
        p = with_params(params, names, th)
        x1 = rk4(lambda tt, xx: model.rhs(tt, xx, evaluate(inputs, tt) + w, p), t, x, dt,
                 substeps)
        return jnp.concatenate([x1, th])

    return step, ("",) * len(names)


def augmented_rates(model, params, inputs, names: Sequence[str]):
    """``rates(t, z) -> (n_x,)``: the model's ``ẋ`` at the augmented state ``z = (x, θ)``
    with the parameters ``θ`` (for a measurement of a rate, e.g.
    :func:`~wmrsim.estimation.measurements.gyro_measurement`'s ``rates``)."""
    from ..inputs.signals import evaluate

    names = tuple(names)
    n_x = len(model.state_names)
    param_values(params, names)

    def rates(t, z):
        return model.rhs(t, z[:n_x], evaluate(inputs, t), with_params(params, names, z[n_x:]))

    return rates
