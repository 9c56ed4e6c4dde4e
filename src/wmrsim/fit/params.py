"""Free parameters: names into a model's parameter pytree, bounds, and the transformations
that keep them inside their bounds.

A free parameter is named by its path in the parameter pytree (the names of ``[params]`` in a
scenario file): ``m``, ``I``, ``friction.sigma2`` (a field of a nested table), ``L[1]`` (one
entry of an array parameter, 0-based), ``l[0,1]`` (one value shared by several entries: a
differential drive's two wheels at one half-track). Each gets bounds ``lower ≤ θ ≤ upper``
that the estimator keeps by fitting an unconstrained ``φ`` instead:

=====================  ==========================================  ======================
bounds                 θ(φ)                                        φ at the start θ₀
=====================  ==========================================  ======================
none                   ``θ₀ + s φ`` (``s = |θ₀|``, or 1 if θ₀ = 0)  0
lower only             ``lower + exp(φ)``                          ``log(θ₀ − lower)``
upper only             ``upper − exp(φ)``                          ``log(upper − θ₀)``
both                   ``lower + (upper − lower) · σ(φ)``          ``logit(...)``
=====================  ==========================================  ======================

(σ the logistic function). A positive parameter is ``lower = 0``: its logarithm is fitted,
which also makes the fit scale-free. The start must lie strictly inside the bounds.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, shown, suggest

__all__ = ["FreeParam", "parse_name", "get_value", "set_values", "param_names", "to_phi",
           "from_phi", "dtheta_dphi"]

_NAME = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)"
                   r"(?:\[\s*(\d+(?:\s*,\s*\d+)*)\s*\])?$")


@dataclass(frozen=True)
class FreeParam:
    """One free parameter: ``name`` as written, ``path`` (field names), ``index`` (entries of
    an array field, or ``None`` for a scalar field), ``lower``/``upper`` bounds (±inf when
    absent), ``start`` θ₀ and ``unit`` (for reports)."""

    name: str
    path: tuple[str, ...]
    index: tuple[int, ...] | None
    #: not part of equality or the hash: new start values reuse a compiled fit
    start: float = field(compare=False)
    lower: float = -math.inf
    upper: float = math.inf
    unit: str = ""

    @property
    def scale(self) -> float:
        """The linear scale ``s`` of an unbounded parameter."""
        return abs(self.start) if self.start != 0 else 1.0


def parse_name(name: str, where: str) -> tuple[tuple[str, ...], tuple[int, ...] | None]:
    """``"friction.sigma2"`` → ``(("friction", "sigma2"), None)``; ``"l[0,1]"`` → ``(("l",),
    (0, 1))``. :class:`InputError` naming ``where`` for anything else."""
    if not isinstance(name, str):
        raise InputError(f"{shown(name)} is not a parameter name (a string such as 'm', "
                         "'friction.sigma2' or 'L[0]')", where)
    m = _NAME.match(name.strip())
    if m is None:
        raise InputError(f"{shown(name)} is not a parameter name: expected 'name', "
                         "'table.name' or 'name[i]' / 'name[i,j]'", where)
    path = tuple(m.group(1).split("."))
    idx = None if m.group(2) is None else tuple(int(i) for i in m.group(2).split(","))
    if idx is not None and len(set(idx)) != len(idx):
        raise InputError(f"{name!r} repeats an index", where)
    return path, idx


def param_names(params, prefix: str = "") -> list[str]:
    """Every numeric leaf path of a parameter pytree (``["m", "I", "friction.sigma0", ...]``)."""
    out = []
    for k, v in vars(params).items():
        if hasattr(v, "__dict__") and not isinstance(v, np.ndarray) and not hasattr(v, "shape"):
            out += param_names(v, f"{prefix}{k}.")
        elif v is not None:
            out.append(prefix + k)
    return out


def _field(params, path: tuple[str, ...], name: str, where: str):
    obj = params
    for i, k in enumerate(path):
        if obj is None or not hasattr(obj, "__dict__") or k not in vars(obj):
            here = ".".join(path[:i]) or "the model"
            known = [] if obj is None or not hasattr(obj, "__dict__") else list(vars(obj))
            raise InputError(f"unknown parameter {name!r}{suggest(k, known)}: {here} has "
                             f"{', '.join(known) or 'no parameters'}", where)
        obj = getattr(obj, k)
    return obj


def get_value(params, path, index, name: str, where: str) -> float:
    """The current value of a free parameter in ``params`` (tied entries must agree)."""
    v = np.asarray(_field(params, path, name, where), dtype=float)
    if index is None:
        if v.ndim != 0:
            raise InputError(f"{name!r} is an array of {v.size} values; name one entry, e.g. "
                             f"'{name}[0]', or several sharing one value, '{name}[0,1]'", where)
        return float(v)
    if v.ndim != 1:
        raise InputError(f"{name!r}: {'.'.join(path)} is a scalar; drop the [index]", where)
    for i in index:
        if i >= v.size:
            raise InputError(f"{name!r}: index {i} is out of range ({'.'.join(path)} has "
                             f"{v.size} entries, 0…{v.size - 1})", where)
    vals = v[list(index)]
    if not np.all(vals == vals[0]):
        raise InputError(f"{name!r} ties entries with different start values {vals.tolist()}; "
                         "give them one value", where)
    return float(vals[0])


def set_values(params, free: Sequence[FreeParam], theta):
    """``params`` with the free parameters set to ``theta`` (p,) (traceable: works on jax
    arrays; tied entries all get the one value)."""
    import equinox as eqx
    import jax.numpy as jnp

    for j, fp in enumerate(free):
        def get(p, _path=fp.path):
            for k in _path:
                p = getattr(p, k)
            return p

        old = get(params)
        if fp.index is None:
            new = jnp.asarray(theta[j], dtype=jnp.result_type(float))
        else:
            new = jnp.asarray(old, dtype=jnp.result_type(float)).at[jnp.array(fp.index)].set(
                theta[j])
        params = eqx.tree_at(get, params, new)
    return params


def _kind(fp: FreeParam) -> str:
    lo, hi = math.isfinite(fp.lower), math.isfinite(fp.upper)
    return "both" if lo and hi else "lower" if lo else "upper" if hi else "none"


def to_phi(free: Sequence[FreeParam], theta) -> np.ndarray:
    """Unconstrained ``φ`` (p,) of the values ``theta`` (module docstring); numpy."""
    out = np.empty(len(free))
    for j, fp in enumerate(free):
        th, k = float(theta[j]), _kind(fp)
        if k == "none":
            out[j] = (th - fp.start) / fp.scale
        elif k == "lower":
            out[j] = math.log(th - fp.lower)
        elif k == "upper":
            out[j] = math.log(fp.upper - th)
        else:
            q = (th - fp.lower) / (fp.upper - fp.lower)
            out[j] = math.log(q / (1 - q))
    return out


def from_phi(free: Sequence[FreeParam], phi, starts=None):
    """Values ``θ`` (p,) of ``φ`` (module docstring); traceable (jax in, jax out).
    ``starts`` (p,) the start values as an array (inside a compiled fit, where they are data;
    default: the parameters' own)."""
    import jax
    import jax.numpy as jnp

    vals = []
    for j, fp in enumerate(free):
        f, k = phi[j], _kind(fp)
        if k == "none":
            if starts is None:
                vals.append(fp.start + fp.scale * f)
            else:
                s0 = starts[j]
                vals.append(s0 + jnp.where(s0 != 0, jnp.abs(s0), 1.0) * f)
        elif k == "lower":
            vals.append(fp.lower + jnp.exp(f))
        elif k == "upper":
            vals.append(fp.upper - jnp.exp(f))
        else:
            vals.append(fp.lower + (fp.upper - fp.lower) * jax.nn.sigmoid(f))
    return jnp.stack(vals) if vals else jnp.zeros((0,))


def dtheta_dphi(free: Sequence[FreeParam], theta) -> np.ndarray:
    """``dθ/dφ`` (p,) at the values ``theta`` (numpy): 0 at a bound (negative for an upper
    bound alone: θ = upper − exp(φ))."""
    out = np.empty(len(free))
    for j, fp in enumerate(free):
        th, k = float(theta[j]), _kind(fp)
        out[j] = (fp.scale if k == "none" else th - fp.lower if k == "lower" else
                  th - fp.upper if k == "upper" else
                  (th - fp.lower) * (fp.upper - th) / (fp.upper - fp.lower))
    return out
