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

A wheeled robot's parameters may also be named the way the robot was written
(:mod:`.fit_names`): by wheel name (``r[L]``, ``l[L,R]``, resolved to table indices) or by a
symbol of the robot's ``[parameters]`` (``b``, ``r_L``). A symbol is not a field of the
pytree: it sets every wheel-table entry whose expression uses it. Such a parameter carries a
:class:`SymbolMap` (``FreeParam.link``), the map from the fit's symbols to those entries,
which :func:`set_values` evaluates with ``jax.numpy`` (so the fit differentiates through it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, suggest

__all__ = ["FreeParam", "SymbolMap", "get_value", "set_values", "param_names",
           "to_phi", "from_phi", "jacobian_phi", "dtheta_dphi", "hold_symbols", "eval_expression"]

@dataclass(frozen=True)
class SymbolMap:
    """The wheel-table entries that a fit's robot symbols set (hashable: part of a compiled
    fit's cache key, with the values of the symbols that stay fixed).

    ``symbols`` the free symbols of the fit, in its order; ``constants`` ``(name, value)`` of
    every other symbol of the robot's ``[parameters]``; ``entries`` ``(column, wheel index,
    expression)`` for every entry (columns ``alpha, beta, l, r, gamma`` of
    :class:`~wmrsim.models.wheeled.WheeledParams`) whose expression uses a free symbol; the
    expression is the text of the robot file's entry in the expression language of
    :mod:`wmrsim.expr` (a Cartesian wheel's ``x, y, heading`` already combined into polar
    ``alpha = atan2(y, x)``, ``l = hypot(x, y)``, ``beta = heading + pi/2 − atan2(y, x)``).
    """

    symbols: tuple[str, ...]
    constants: tuple[tuple[str, float], ...]
    entries: tuple[tuple[str, int, str], ...]

    def columns(self, values: dict):
        """``{column: (indices, values)}`` of the entries at the symbol values ``values``
        (name → scalar; jax-traceable); the constants fill the other symbols."""
        import jax.numpy as jnp

        env = dict(self.constants)
        env.update(values)
        out: dict = {}
        for col, i, text in self.entries:
            idx, vals = out.setdefault(col, ([], []))
            idx.append(i)
            vals.append(jnp.asarray(eval_expression(text, env), dtype=jnp.result_type(float)))
        return {c: (tuple(ix), jnp.stack(v)) for c, (ix, v) in out.items()}

    def hold(self, name: str, value: float) -> SymbolMap:
        """The map with symbol ``name`` no longer free but a constant ``value`` (a parameter
        held out of a fit)."""
        return SymbolMap(tuple(s for s in self.symbols if s != name),
                         tuple(sorted(dict(self.constants, **{name: float(value)}).items())),
                         self.entries)


def eval_expression(text: str, env: dict):
    """The value of an expression of :mod:`wmrsim.expr` (numbers, ``pi``, ``+ - * / **``,
    ``sin cos tan asin acos atan atan2 sqrt hypot deg``) with the symbols ``env`` (name →
    number or jax scalar), evaluated with ``jax.numpy`` (traceable, differentiable). The text
    is one that :func:`wmrsim.expr.parse_quantity` accepted."""
    import ast

    import jax.numpy as jnp

    funcs = {"sin": jnp.sin, "cos": jnp.cos, "tan": jnp.tan, "asin": jnp.arcsin,
             "acos": jnp.arccos, "atan": jnp.arctan, "atan2": jnp.arctan2, "sqrt": jnp.sqrt,
             "hypot": lambda a, b: jnp.sqrt(a * a + b * b), "deg": lambda a: a * (math.pi / 180)}
    ops = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}

    def ev(n):
        if isinstance(n, ast.Constant):
            return float(n.value)
        if isinstance(n, ast.Name):
            if n.id == "pi":
                return math.pi
            if n.id not in env:
                raise KeyError(f"expression {text!r}: no value for {n.id!r}")
            return env[n.id]
        if isinstance(n, ast.BinOp):
            return ops[type(n.op)](ev(n.left), ev(n.right))
        if isinstance(n, ast.UnaryOp):
            v = ev(n.operand)
            return -v if isinstance(n.op, ast.USub) else v
        if isinstance(n, ast.Call):
            return funcs[n.func.id](*(ev(a) for a in n.args))
        raise ValueError(f"expression {text!r}: {type(n).__name__} is not allowed")

    return ev(ast.parse(text.strip().replace("^", "**"), mode="eval").body)


@dataclass(frozen=True)
class FreeParam:
    """One free parameter: ``name`` as written, ``path`` (field names), ``index`` (entries of
    an array field, or ``None`` for a scalar field), ``lower``/``upper`` bounds (±inf when
    absent), ``start`` θ₀ and ``unit`` (for reports).

    ``link``: for a robot's ``[parameters]`` symbol (``path = (symbol,)``, ``index = None``),
    the :class:`SymbolMap` of the fit's symbols into the wheel table (shared by every symbol
    of one fit); ``None`` for a field or entries of the pytree. Build a copy with another
    start with :func:`dataclasses.replace` (the link stays); dropping a symbol from a fit
    needs :func:`hold_symbols`."""

    name: str
    path: tuple[str, ...]
    index: tuple[int, ...] | None
    #: not part of equality or the hash: new start values reuse a compiled fit
    start: float = field(compare=False)
    lower: float = -math.inf
    upper: float = math.inf
    unit: str = ""
    link: SymbolMap | None = None
    #: the name of another free parameter this one stays above (a model's ordering rule such
    #: as ``Fc ≤ Fs`` with both free): ``θ = θ_other + exp(φ)``; its own bounds are then unused
    above: str | None = None

    @property
    def scale(self) -> float:
        """The linear scale ``s`` of an unbounded parameter."""
        return abs(self.start) if self.start != 0 else 1.0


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


def hold_symbols(free: Sequence[FreeParam], held: dict) -> list[FreeParam]:
    """``free`` with the robot symbols ``held`` (name → value) taken out of the fit: the
    remaining symbols' :class:`SymbolMap` gets them as constants (entries of the pytree that
    are held need nothing: they keep their value in the base pytree)."""
    out = []
    for fp in free:
        if fp.name in held:
            continue
        if fp.link is not None:
            link = fp.link
            for n, v in held.items():
                if n in link.symbols:
                    link = link.hold(n, v)
            fp = dataclasses.replace(fp, link=link)
        out.append(fp)
    return out


def set_values(params, free: Sequence[FreeParam], theta):
    """``params`` with the free parameters set to ``theta`` (p,) (traceable: works on jax
    arrays; tied entries all get the one value). Robot symbols (``link`` set) set every
    wheel-table entry that uses them, through their :class:`SymbolMap`."""
    import equinox as eqx
    import jax.numpy as jnp

    links = {fp.link for fp in free if fp.link is not None}
    if len(links) > 1:
        raise ValueError("the robot symbols of one fit must share one SymbolMap")
    if links:
        link = links.pop()
        vals = {fp.path[0]: theta[j] for j, fp in enumerate(free) if fp.link is not None}
        missing = [s for s in link.symbols if s not in vals]
        if missing:
            raise ValueError(f"the robot symbols {missing} are in the SymbolMap but not free: "
                             "take them out with hold_symbols")
        for col, (idx, new) in link.columns(vals).items():
            old = jnp.asarray(getattr(params, col), dtype=jnp.result_type(float))
            params = eqx.tree_at(lambda p, _c=col: getattr(p, _c), params,
                                 old.at[jnp.array(idx)].set(new))
    for j, fp in enumerate(free):
        if fp.link is not None:
            continue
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
    if fp.above is not None:
        return "above"
    lo, hi = math.isfinite(fp.lower), math.isfinite(fp.upper)
    return "both" if lo and hi else "lower" if lo else "upper" if hi else "none"


def to_phi(free: Sequence[FreeParam], theta) -> np.ndarray:
    """Unconstrained ``φ`` (p,) of the values ``theta`` (module docstring); numpy."""
    out = np.empty(len(free))
    names = [fp.name for fp in free]
    for j, fp in enumerate(free):
        th, k = float(theta[j]), _kind(fp)
        if k == "none":
            out[j] = (th - fp.start) / fp.scale
        elif k == "lower":
            out[j] = math.log(th - fp.lower)
        elif k == "upper":
            out[j] = math.log(fp.upper - th)
        elif k == "above":
            out[j] = math.log(th - float(theta[names.index(fp.above)]))
        else:
            q = (th - fp.lower) / (fp.upper - fp.lower)
            out[j] = math.log(q / (1 - q))
    return out


def from_phi(free: Sequence[FreeParam], phi, starts=None):
    """Values ``θ`` (p,) of ``φ`` (module docstring); traceable (jax in, jax out), or numpy in
    and numpy out (the fit's own bookkeeping outside the compiled program, where a jax call
    would compile a program per operation). ``starts`` (p,) the start values as an array
    (inside a compiled fit, where they are data; default: the parameters' own). A parameter
    kept above another (``above``) is that one's value plus ``exp(φ)``."""
    if isinstance(phi, np.ndarray):
        from scipy.special import expit as sigmoid

        xp = np
    else:
        import jax
        import jax.numpy as xp

        sigmoid = jax.nn.sigmoid
    vals = []
    for j, fp in enumerate(free):
        f, k = phi[j], _kind(fp)
        if k == "none":
            if starts is None:
                vals.append(fp.start + fp.scale * f)
            else:
                s0 = starts[j]
                vals.append(s0 + xp.where(s0 != 0, xp.abs(s0), 1.0) * f)
        elif k == "lower":
            vals.append(fp.lower + xp.exp(f))
        elif k == "upper":
            vals.append(fp.upper - xp.exp(f))
        elif k == "above":
            vals.append(None)
        else:
            vals.append(fp.lower + (fp.upper - fp.lower) * sigmoid(f))
    names = [fp.name for fp in free]
    for j, fp in enumerate(free):
        if vals[j] is None:
            vals[j] = vals[names.index(fp.above)] + xp.exp(phi[j])
    return xp.stack(vals) if vals else xp.zeros((0,))


def jacobian_phi(free: Sequence[FreeParam], phi: np.ndarray) -> np.ndarray:
    """``∂θ/∂φ`` (p, p) of :func:`from_phi` at ``phi`` (numpy, exact): diagonal (``dθ_j/dφ_j``
    of :func:`dtheta_dphi`), except that a parameter kept above another also moves with that
    one (``θ_j = θ_a + exp(φ_j)``: row j is row a plus ``exp(φ_j)`` on the diagonal)."""
    theta = from_phi(free, np.asarray(phi, float))
    T = np.diag(dtheta_dphi(free, theta))
    names = [fp.name for fp in free]
    for j, fp in enumerate(free):
        if fp.above is not None:
            T[j] += T[names.index(fp.above)]
    return T


def dtheta_dphi(free: Sequence[FreeParam], theta) -> np.ndarray:
    """``dθ/dφ`` (p,) at the values ``theta`` (numpy): 0 at a bound (negative for an upper
    bound alone: θ = upper − exp(φ))."""
    out = np.empty(len(free))
    names = [fp.name for fp in free]
    for j, fp in enumerate(free):
        th, k = float(theta[j]), _kind(fp)
        if k == "above":                       # the diagonal of a triangular dθ/dφ
            out[j] = th - float(theta[names.index(fp.above)])
            continue
        out[j] = (fp.scale if k == "none" else th - fp.lower if k == "lower" else
                  th - fp.upper if k == "upper" else
                  (th - fp.lower) * (fp.upper - th) / (fp.upper - fp.lower))
    return out
