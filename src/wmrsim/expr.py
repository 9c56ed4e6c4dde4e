"""Safe arithmetic expressions of numbers and ``pi`` for angles and lengths in files.

Robot and scenario files may write ``alpha = "2*pi/5"``. Such a string is parsed with
:mod:`ast` and only numbers, ``pi``, ``+ - * / **``, unary signs and parentheses are accepted;
nothing is evaluated with ``eval``. The value is available as a float (computed with exact
rational arithmetic where no ``pi`` or irrational power is involved, so ``"0.1 + 0.2"`` is
0.3) and, for the symbolic model, exactly as a SymPy expression (``2*pi/5``, not 1.2566),
built on first use so that commands which never need it do not import SymPy.

Other names (e.g. ``"R"``, ``"r"``) are accepted only where the caller allows symbols: they
become SymPy symbols, and the caller must give them a number before simulating.

>>> parse_quantity("2*pi/5").exact
2*pi/5
>>> round(parse_quantity("-pi/2").value, 6)
-1.570796
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass, field
from fractions import Fraction

from .errors import InputError

__all__ = ["Quantity", "parse_quantity"]

_BINOPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_MAX_LEN = 200
#: Largest |value| (and smallest non-zero |value|) of any intermediate result, as log10.
_MAX_LOG10 = 300
_EXPECTED = "a number or an arithmetic expression of numbers and pi, e.g. \"2*pi/5\""


@dataclass(frozen=True, eq=False)
class Quantity:
    """A number given in a file: its text, its value and (on demand) its exact SymPy form.

    Attributes
    ----------
    text: str
        What the file said.
    names: frozenset[str]
        Free symbols (names other than ``pi``) not yet given a value.
    exact: sympy.Expr
        The exact value (``Rational``, ``pi`` multiples, or an expression of symbols); built
        (and SymPy imported) on first access.
    """

    text: str
    _node: object = field(repr=False, default=None)  # ast node, or an int/float literal
    _env: tuple = field(repr=False, default=())      # ((name, float), ...) bound by subs
    names: frozenset = field(default=frozenset())

    def __eq__(self, other):
        return isinstance(other, Quantity) and (self.text, self._env) == (other.text, other._env)

    def __hash__(self):
        return hash((self.text, self._env))

    @property
    def is_numeric(self) -> bool:
        """True when the quantity has no free symbols."""
        return not self.names

    @property
    def value(self) -> float:
        """The float value; raises :class:`InputError` if the quantity has free symbols."""
        if not self.is_numeric:
            raise InputError(f"{self.text!r} depends on {', '.join(sorted(self.names))}, which "
                             "has no numeric value")
        v = _evaluate(self._node, dict(self._env))
        return float(v)

    @property
    def exact(self):
        """The exact SymPy expression (see class docstring)."""
        cached = self.__dict__.get("_exact")
        if cached is None:
            e = _to_sympy(self._node)
            if self._env:
                import sympy as sp

                e = e.subs({sp.Symbol(k, positive=True): _to_exact(v) for k, v in self._env})
            object.__setattr__(self, "_exact", e)
            cached = e
        return cached

    def subs(self, values: dict[str, float]) -> Quantity:
        """Return the quantity with symbols replaced by numbers from ``values``.

        Each number enters as the exact decimal it prints as (``0.2`` → ``1/5``), the same rule
        as for numbers written in a file; nothing is guessed (``0.7071067811865476`` stays that
        decimal, not ``sqrt(2)/2``).
        """
        if self.is_numeric:
            return self
        bind = {k: float(values[k]) for k in self.names if k in values}
        if not bind:
            return self
        env = tuple(sorted(dict(self._env, **bind).items()))
        return Quantity(self.text, self._node, env, frozenset(self.names - set(bind)))


def _to_exact(x):
    import sympy as sp

    if isinstance(x, bool):
        raise TypeError("bool")
    if isinstance(x, sp.Basic):
        return x
    if isinstance(x, int):
        return sp.Integer(x)
    if not math.isfinite(x):
        raise InputError(f"got {x!r}; expected a finite number")
    # Floats written in a file are decimals: keep them as the decimal the user wrote.
    return sp.Rational(repr(float(x)))


def _fraction(x: int | float) -> Fraction:
    """The decimal a number prints as, exactly (``0.1`` → 1/10)."""
    return Fraction(x) if isinstance(x, int) else Fraction(repr(float(x)))


def parse_quantity(
    value: object, where: str = "value", *, symbols: bool = False, positive: bool = False
) -> Quantity:
    """Parse a number or a safe arithmetic string into a :class:`Quantity`.

    Parameters
    ----------
    value: int | float | str
        ``0.2``, ``3``, ``"pi/2"``, ``"2*pi*(3-1)/5"``; with ``symbols=True`` also names such
        as ``"R"`` or ``"-b"``.
    where: str
        Key or argument name used in error messages.
    symbols: bool
        Accept names other than ``pi`` (they become real SymPy symbols).
    positive: bool
        Require a numeric value > 0 (symbols are assumed positive).

    Raises
    ------
    InputError
        On anything else, naming ``where``, the bad value and what is accepted.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(f"got {value!r} ({type(value).__name__}); expected {_EXPECTED}", where)
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise InputError(f"got {value!r}; expected a finite number", where)
        q = Quantity(repr(value), value)
    else:
        text = value.strip()
        if not text or len(text) > _MAX_LEN:
            raise InputError(f"got {value!r}; expected {_EXPECTED}", where)
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise InputError(f"cannot parse {value!r}; expected {_EXPECTED}", where) from None
        names: set[str] = set()
        try:
            _check(tree.body, symbols, names)
        except _Reject as e:
            raise InputError(f"{value!r}: {e}; expected {_EXPECTED}", where) from None
        except (ZeroDivisionError, OverflowError):
            raise InputError(f"{value!r} has no finite value", where) from None
        except _NotReal as e:
            raise InputError(f"{value!r} {e}", where) from None
        q = Quantity(text, tree.body, (), frozenset(names))
    if positive and q.is_numeric and not q.value > 0:
        raise InputError(f"got {q.text} = {q.value:g}; expected a value > 0", where)
    return q


class _Reject(Exception):
    pass


class _NotReal(Exception):
    pass


_SYMBOLIC = object()  # the value of a sub-expression that depends on a free symbol


def _check(node: ast.AST, symbols: bool, names: set[str]):
    """Validate ``node`` and evaluate what does not depend on symbols (see :func:`_num`)."""
    v = _num(node, {}, symbols, names)
    if isinstance(v, complex):
        raise _NotReal("is not a real number")
    return v


def _evaluate(node, env: dict):
    if isinstance(node, (int, float)):
        return node
    return _num(node, env, True, set())


def _num(node: ast.AST, env: dict, symbols: bool, names: set[str]):
    """Numeric value of an allowed expression: ``Fraction`` while exact, float once ``pi`` or
    an irrational power enters (complex where a power leaves the reals; :func:`_check` rejects
    a complex result); ``_SYMBOLIC`` for parts depending on unbound symbols.

    Raises :class:`_Reject` (not allowed / out of range), :class:`_NotReal`,
    ``ZeroDivisionError``.
    """
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _Reject(f"{node.value!r} is not a number")
        if isinstance(node.value, float) and not math.isfinite(node.value):
            raise _Reject(f"{node.value!r} is not a finite number")
        return _bounded(_fraction(node.value))
    if isinstance(node, ast.Name):
        if node.id == "pi":
            return math.pi
        if symbols and node.id.isidentifier() and not node.id.startswith("_"):
            if node.id in env:
                return _fraction(env[node.id])
            names.add(node.id)
            return _SYMBOLIC
        raise _Reject(f"unknown name {node.id!r}")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left = _num(node.left, env, symbols, names)
        right = _num(node.right, env, symbols, names)
        if isinstance(node.op, ast.Pow) and right is not _SYMBOLIC:
            if isinstance(right, complex):
                raise _Reject("the exponent is not a real number")
            if abs(float(right)) > 64:
                raise _Reject("exponent too large")
            # Bound |left|**right before computing it: chains like ((9**64)**64)**64 would
            # otherwise build integers of millions of digits.
            if left is not _SYMBOLIC and left != 0 and abs(
                    float(right) * _log10_abs(left)) > _MAX_LOG10:
                raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")
        if isinstance(node.op, ast.Div) and right is not _SYMBOLIC and right == 0:
            raise ZeroDivisionError
        if left is _SYMBOLIC or right is _SYMBOLIC:
            return _SYMBOLIC
        if isinstance(node.op, ast.Pow) and left == 0 and not isinstance(right, complex) \
                and right < 0:
            raise ZeroDivisionError
        try:
            out = _BINOPS[type(node.op)](left, right)
        except OverflowError:
            raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})") from None
        if out == 0 and left != 0 and (right != 0 or isinstance(node.op, ast.Pow)) \
                and isinstance(node.op, (ast.Mult, ast.Div, ast.Pow)):
            raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")  # underflow
        return _bounded(out)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        v = _num(node.operand, env, symbols, names)
        return v if v is _SYMBOLIC else _UNARY[type(node.op)](v)
    raise _Reject(f"{type(node).__name__} is not allowed")


def _log10_abs(x) -> float:
    """log10 |x| of a non-zero Fraction or float, without forming a float of a huge Fraction."""
    if isinstance(x, Fraction):
        return math.log10(abs(x.numerator)) - math.log10(x.denominator)
    return math.log10(abs(x))


def _bounded(x):
    """``x`` unchanged, or :class:`_Reject` if |x| > 1e300 or 0 < |x| < 1e-300."""
    if isinstance(x, float) and not math.isfinite(x):
        raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")
    if x != 0 and abs(_log10_abs(x)) > _MAX_LOG10:
        raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")
    return x


def _to_sympy(node):
    """Exact SymPy expression of a validated node (the float/int literal of a number)."""
    import sympy as sp

    if isinstance(node, (int, float)):
        return _to_exact(node)
    if isinstance(node, ast.Constant):
        return _to_exact(node.value)
    if isinstance(node, ast.Name):
        return sp.pi if node.id == "pi" else sp.Symbol(node.id, positive=True)
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_to_sympy(node.left), _to_sympy(node.right))
    return _UNARY[type(node.op)](_to_sympy(node.operand))
