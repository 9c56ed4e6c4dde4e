"""Safe arithmetic expressions of numbers and ``pi`` for angles and lengths in files.

Robot and scenario files may write ``alpha = "2*pi/5"``. Such a string is parsed with
:mod:`ast` and only numbers, ``pi``, ``+ - * / **``, unary signs and parentheses are accepted;
nothing is evaluated with ``eval``. The value is kept exact as a SymPy expression (so the
symbolic model shows ``2*pi/5``, not 1.2566) and is available as a float.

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
from dataclasses import dataclass

import sympy as sp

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
_CONSTANTS = {"pi": sp.pi}
_MAX_LEN = 200
#: Largest |value| (and smallest non-zero |value|) of any intermediate result, as log10.
_MAX_LOG10 = 300


@dataclass(frozen=True)
class Quantity:
    """A number given in a file: exact SymPy value and its free symbols.

    Attributes
    ----------
    exact: sympy.Expr
        The exact value (``Rational``, ``pi`` multiples, or an expression of symbols).
    text: str
        What the file said.
    """

    exact: sp.Expr
    text: str

    @property
    def is_numeric(self) -> bool:
        """True when the quantity has no free symbols."""
        return not self.exact.free_symbols

    @property
    def value(self) -> float:
        """The float value; raises :class:`InputError` if the quantity has free symbols."""
        if not self.is_numeric:
            names = ", ".join(sorted(str(s) for s in self.exact.free_symbols))
            raise InputError(f"{self.text!r} depends on {names}, which has no numeric value")
        return float(self.exact)

    def subs(self, values: dict[str, float]) -> Quantity:
        """Return the quantity with symbols replaced by numbers from ``values``.

        Each number enters as the exact decimal it prints as (``0.2`` → ``1/5``), the same rule
        as for numbers written in a file; nothing is guessed (``0.7071067811865476`` stays that
        decimal, not ``sqrt(2)/2``).
        """
        if self.is_numeric:
            return self
        repl = {s: _to_exact(values[str(s)]) for s in self.exact.free_symbols
                if str(s) in values}
        return Quantity(self.exact.subs(repl) if repl else self.exact, self.text)


def _to_exact(x: float | int) -> sp.Expr:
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
    expected = "a number or an arithmetic expression of numbers and pi, e.g. \"2*pi/5\""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(f"got {value!r} ({type(value).__name__}); expected {expected}", where)
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise InputError(f"got {value!r}; expected a finite number", where)
        q = Quantity(_to_exact(value), repr(value))
    else:
        text = value.strip()
        if not text or len(text) > _MAX_LEN:
            raise InputError(f"got {value!r}; expected {expected}", where)
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise InputError(f"cannot parse {value!r}; expected {expected}", where) from None
        try:
            exact = _walk(tree.body, symbols)
        except _Reject as e:
            raise InputError(f"{value!r}: {e}; expected {expected}", where) from None
        except (ZeroDivisionError, OverflowError):
            raise InputError(f"{value!r} has no finite value", where) from None
        if exact.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            raise InputError(f"{value!r} has no finite value", where)
        if exact.is_number and exact.is_extended_real is not True:
            raise InputError(f"{value!r} is not a real number", where)
        q = Quantity(exact, text)
    if positive and q.is_numeric and not q.value > 0:
        raise InputError(f"got {q.text} = {q.value:g}; expected a value > 0", where)
    return q


class _Reject(Exception):
    pass


def _walk(node: ast.AST, symbols: bool) -> sp.Expr:
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _Reject(f"{node.value!r} is not a number")
        if isinstance(node.value, float) and not math.isfinite(node.value):
            raise _Reject(f"{node.value!r} is not a finite number")
        return _to_exact(node.value)
    if isinstance(node, ast.Name):
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        if symbols and node.id.isidentifier() and not node.id.startswith("_"):
            return sp.Symbol(node.id, positive=True)
        raise _Reject(f"unknown name {node.id!r}")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = _walk(node.left, symbols), _walk(node.right, symbols)
        if isinstance(node.op, ast.Pow) and right.is_number:
            if right.is_extended_real is not True:
                raise _Reject("the exponent is not a real number")
            if abs(float(right)) > 64:
                raise _Reject("exponent too large")
            # Bound |left|**right before computing it: chains like ((9**64)**64)**64 would
            # otherwise build integers of millions of digits.
            if left.is_number and left != 0 and abs(
                    float(right) * _log10_abs(left)) > _MAX_LOG10:
                raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")
        if isinstance(node.op, ast.Div) and right == 0:
            raise ZeroDivisionError
        return _bounded(_BINOPS[type(node.op)](left, right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_walk(node.operand, symbols))
    raise _Reject(f"{type(node).__name__} is not allowed")


def _log10_abs(x: sp.Expr) -> float:
    """log10 |x| of a non-zero SymPy number (real or complex), without forming a float of x."""
    return float(sp.log(sp.Abs(x), 10).evalf(15))


def _bounded(x: sp.Expr) -> sp.Expr:
    """``x`` unchanged, or :class:`_Reject` if it is a number with |x| > 1e300 or < 1e-300."""
    if x.is_number and x != 0:
        if x.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            raise ZeroDivisionError
        if abs(_log10_abs(x)) > _MAX_LOG10:
            raise _Reject(f"magnitude out of range (beyond 1e±{_MAX_LOG10})")
    return x
