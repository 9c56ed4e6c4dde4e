"""Safe arithmetic expressions of numbers and ``pi`` for angles and lengths in files.

Robot and scenario files may write ``alpha = "2*pi/5"``. Such a string is parsed with
:mod:`ast` and only numbers, ``pi``, ``+ - * / **`` (``^`` is read as ``**``), unary signs,
parentheses and the functions ``sin cos tan asin acos atan atan2 sqrt hypot deg`` are
accepted; nothing is evaluated with ``eval``. The value is available as a float (computed with exact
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
#: Functions of the expression language: name → number of arguments.
_FUNC_NAMES = {"sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2,
               "sqrt": 1, "hypot": 2, "deg": 1}
#: Largest |value| (and smallest non-zero |value|) of any intermediate result, as log10.
_MAX_LOG10 = 300
_EXPECTED = ("a number or an arithmetic expression of numbers, pi and the functions "
             + ", ".join(sorted(_FUNC_NAMES)) + ", e.g. \"2*pi/5\"")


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
    #: Where the text came from (file and key), named by errors found after substitution.
    where: str = field(default="", repr=False)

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
                             "has no numeric value", self.where or None)
        cached = self.__dict__.get("_value")
        if cached is not None:
            return cached
        env = dict(self._env)
        with_vals = (" with " + ", ".join(f"{k} = {v:g}" for k, v in self._env)) if env else ""
        try:
            v = _evaluate(self._node, env)
        except (ZeroDivisionError, OverflowError):
            raise InputError(f"{self.text!r}{with_vals} has no finite value (division by zero)",
                             self.where or None) from None
        except _Reject as e:
            raise InputError(f"{self.text!r}{with_vals}: {e}", self.where or None) from None
        except _NotReal as e:
            raise InputError(f"{self.text!r}{with_vals} {e}", self.where or None) from None
        if isinstance(v, complex):
            raise InputError(f"{self.text!r}{with_vals} is not a real number",
                             self.where or None)
        out = float(v)
        object.__setattr__(self, "_value", out)
        return out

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
        return Quantity(self.text, self._node, env, frozenset(self.names - set(bind)),
                        self.where)


def _to_exact(x):
    import sympy as sp

    if isinstance(x, bool):
        raise TypeError("bool")
    if isinstance(x, sp.Basic):
        return x
    if isinstance(x, int):
        return sp.Integer(x)
    if isinstance(x, Fraction):
        return sp.Rational(x.numerator, x.denominator)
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
        if isinstance(value, int):
            # a Python int may exceed float range (math.isfinite would raise OverflowError)
            if value != 0 and abs(_log10_abs(Fraction(value))) > _MAX_LOG10:
                raise InputError(f"got an integer of {len(str(abs(value)))} digits; expected a "
                                 f"magnitude within 1e±{_MAX_LOG10}", where)
        elif not math.isfinite(value):
            raise InputError(f"got {value!r}; expected a finite number", where)
        q = Quantity(repr(value), value, where=where)
    else:
        text = value.strip()
        if not text or len(text) > _MAX_LEN:
            raise InputError(f"got {value!r}; expected {_EXPECTED}", where)
        try:
            tree = ast.parse(text.replace("^", "**"), mode="eval")
        except SyntaxError:
            raise InputError(f"cannot parse {value!r}; expected {_EXPECTED}", where) from None
        names: set[str] = set()
        try:
            if "^" in text:
                _check_caret(tree.body)
            _check(tree.body, symbols, names)
        except _Domain as e:
            raise InputError(f"{value!r}: {e}", where) from None
        except _Reject as e:
            raise InputError(f"{value!r}: {e}; expected {_EXPECTED}", where) from None
        except (ZeroDivisionError, OverflowError):
            raise InputError(f"{value!r} has no finite value", where) from None
        except _NotReal as e:
            raise InputError(f"{value!r} {e}", where) from None
        q = Quantity(text, tree.body, (), frozenset(names), where)
    if positive and q.is_numeric and not q.value > 0:
        raise InputError(f"got {q.text} = {q.value:g}; expected a value > 0", where)
    return q


class _Reject(Exception):
    pass


class _NotReal(Exception):
    pass


class _Domain(_Reject):
    """A function argument outside its domain (sqrt(-1), asin(2), atan2(0, 0))."""


def _check_caret(node: ast.AST) -> None:
    """``^`` is read as ``**`` (right-associative, binds tighter than unary minus on its left:
    ``-a^2`` = ``-(a**2)``). A chain ``a^b^c`` is rejected: MATLAB reads it as ``(a^b)^c``,
    Python's ``**`` as ``a^(b^c)``."""
    for n in ast.walk(node):
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) and isinstance(
                n.right, ast.BinOp) and isinstance(n.right.op, ast.Pow):
            raise _Reject("a chain of powers a^b^c is ambiguous (MATLAB reads (a^b)^c, "
                          "Python a^(b^c)); add parentheses")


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
        if node.id in _FUNC_NAMES:
            raise _Reject(f"{node.id!r} is a function; call it as {node.id}(...)")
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
    if isinstance(node, ast.Call):
        fname = _call_name(node)
        args = [_num(a, env, symbols, names) for a in node.args]
        if any(a is _SYMBOLIC for a in args):
            return _SYMBOLIC
        if any(isinstance(a, complex) for a in args):
            raise _NotReal(f"is not a real number (complex argument of {fname})")
        return _bounded(_call_value(fname, args))
    raise _Reject(f"{type(node).__name__} is not allowed")


def _call_name(node: ast.Call) -> str:
    """The function name of an allowed call, after checking the argument count."""
    if not isinstance(node.func, ast.Name):
        raise _Reject("calling anything but a plain function name is not allowed")
    fname = node.func.id
    if fname not in _FUNC_NAMES:
        raise _Reject(f"function {fname!r} is not allowed (unknown)")
    if node.keywords:
        raise _Reject(f"{fname}() takes no keyword arguments")
    n = _FUNC_NAMES[fname]
    if len(node.args) != n or any(isinstance(a, ast.Starred) for a in node.args):
        raise _Reject(f"{fname}() takes {n} argument{'s' if n > 1 else ''}, got "
                      f"{len(node.args)}")
    return fname


def _call_value(fname: str, args: list):
    """Value of ``fname(*args)`` (args: Fraction or float). ``sqrt`` of a square rational stays
    a Fraction, ``deg`` of a rational is a float; domain errors raise :class:`_Domain`."""
    x = args[0]
    if fname == "sqrt":
        if x < 0:
            raise _Domain(f"sqrt({_fmt(x)}): square root of a negative number")
        if isinstance(x, Fraction):
            n, d = math.isqrt(x.numerator), math.isqrt(x.denominator)
            if n * n == x.numerator and d * d == x.denominator:
                return Fraction(n, d)
        return math.sqrt(x)
    if fname in ("asin", "acos"):
        if abs(x) > 1:
            raise _Domain(f"{fname}({_fmt(x)}): the argument must be in [-1, 1]")
        return getattr(math, fname)(float(x))
    if fname == "atan2":
        y, x = args
        if y == 0 and x == 0:
            raise _Domain("atan2(0, 0) is undefined")
        return math.atan2(float(y), float(x))
    if fname == "hypot":
        return math.hypot(float(args[0]), float(args[1]))
    if fname == "deg":
        return float(x) * math.pi / 180.0
    if fname == "tan" and abs(math.cos(float(x))) < 1e-12:
        raise _Domain(f"tan({_fmt(x)}): tan is undefined at odd multiples of pi/2")
    return getattr(math, fname)(float(x))


def _fmt(x) -> str:
    return f"{float(x):g}"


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
    if isinstance(node, ast.Call):
        args = [_to_sympy(a) for a in node.args]
        return _SYMPY_FUNCS[node.func.id](*args)
    return _UNARY[type(node.op)](_to_sympy(node.operand))


def _sympy_funcs() -> dict:
    import sympy as sp

    return {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "asin": sp.asin, "acos": sp.acos,
            "atan": sp.atan, "atan2": sp.atan2, "sqrt": sp.sqrt,
            "hypot": lambda a, b: sp.sqrt(a**2 + b**2), "deg": lambda a: a * sp.pi / 180}


class _LazyFuncs(dict):
    def __missing__(self, key):
        self.update(_sympy_funcs())
        return dict.__getitem__(self, key)


_SYMPY_FUNCS = _LazyFuncs()
