"""Safe arithmetic expressions (wmrsim.expr): what is accepted, what is rejected and how."""

from __future__ import annotations

import math
import time

import pytest
import sympy as sp

from wmrsim.errors import InputError
from wmrsim.expr import Quantity, parse_quantity


# -- accepted --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "exact"),
    [
        ("2*pi/5", 2 * sp.pi / 5),
        ("-pi/2", -sp.pi / 2),
        ("+pi", sp.pi),
        ("2*pi*(3-1)/5", 4 * sp.pi / 5),
        ("pi - 3*pi/4", sp.pi / 4),
        ("0.2", sp.Rational(1, 5)),
        ("1e-3", sp.Rational(1, 1000)),
        ("2**-3", sp.Rational(1, 8)),
        ("3**0.5", sp.sqrt(3)),
        ("(1/0.5)", sp.Integer(2)),
        ("--1", sp.Integer(1)),
        ("  7  ", sp.Integer(7)),
    ],
)
def test_accepted_strings_are_exact(text, exact):
    q = parse_quantity(text, "k")
    assert isinstance(q, Quantity)
    assert sp.simplify(q.exact - exact) == 0
    assert q.value == pytest.approx(float(exact), rel=1e-15)
    assert q.text == text.strip()


def test_numbers_keep_the_decimal_written():
    # 0.1 is not 3602879701896397/36028797018963968: the file said one tenth.
    assert parse_quantity(0.1).exact == sp.Rational(1, 10)
    assert parse_quantity(3).exact == sp.Integer(3)
    assert parse_quantity(-2.5).exact == sp.Rational(-5, 2)
    assert parse_quantity("0.1 + 0.2").exact == sp.Rational(3, 10)


def test_symbols_only_where_allowed():
    q = parse_quantity("-b", "wheels[1].l", symbols=True)
    (b,) = q.exact.free_symbols
    assert str(b) == "b" and b.is_positive
    assert not q.is_numeric
    with pytest.raises(InputError, match=r"wheels\[1\]\.l.*'b'"):
        parse_quantity("-b", "wheels[1].l")
    with pytest.raises(InputError, match="depends on b"):
        _ = q.value
    assert q.subs({"b": 0.25}).value == -0.25


def test_subs_uses_the_decimal_not_a_guess():
    # nsimplify would turn 0.7071067811865476 into sqrt(2)/2 and pi*0.31830988618379 into 1.
    x = 0.7071067811865476
    assert parse_quantity("2*R", symbols=True).subs({"R": x}).exact == 2 * sp.Rational(repr(x))
    q = parse_quantity("pi*a", symbols=True).subs({"a": 0.31830988618379})
    assert q.exact == sp.pi * sp.Rational("0.31830988618379")
    assert q.exact != 1


def test_positive():
    assert parse_quantity("0.05", "r", positive=True).value == 0.05
    for bad in ("0", "-0.05", "1-1", 0, -1.0):
        with pytest.raises(InputError, match=r"^r: .*expected a value > 0"):
            parse_quantity(bad, "r", positive=True)
    # A symbol is assumed positive; its number is checked when it gets one.
    assert not parse_quantity("r", "r", symbols=True, positive=True).is_numeric


# -- rejected --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("R", "unknown name 'R'"),
        ("nan", "unknown name 'nan'"),
        ("inf", "unknown name 'inf'"),
        ("__import__", "unknown name"),
        ("abs(-1)", "function 'abs' is not allowed"),
        ("math.sin(1)", "but a plain function name is not allowed"),
        ("sin", "'sin' is a function"),
        ("sin(1, 2)", "sin() takes 1 argument, got 2"),
        ("atan2(1)", "atan2() takes 2 arguments, got 1"),
        ("hypot()", "hypot() takes 2 arguments, got 0"),
        ("sqrt(x=4)", "no keyword arguments"),
        ("sqrt(*[4])", "takes 1 argument"),
        ("sqrt(-1)", "square root of a negative number"),
        ("sqrt(1 - 2)", "square root of a negative number"),
        ("asin(2)", "must be in [-1, 1]"),
        ("acos(-1.5)", "must be in [-1, 1]"),
        ("atan2(0, 0)", "atan2(0, 0) is undefined"),
        ("tan(pi/2)", "tan is undefined"),
        ("sin(1e999)", "not a finite number"),
        ("2^3^2", "chain of powers"),
        ("1 ^", "cannot parse"),
        ("pi.real", "Attribute is not allowed"),
        ("[1]", "List is not allowed"),
        ("1 if 1 else 2", "IfExp is not allowed"),
        ("2 // 3", "BinOp is not allowed"),
        ("5 % 3", "BinOp is not allowed"),
        ("'a'", "'a' is not a number"),
        ("True", "True is not a number"),
        ("1e999", "inf is not a finite number"),
        ("2**100", "exponent too large"),
        ("9**9**9", "exponent too large"),
        ("(9**64)**64", "magnitude out of range"),
        ("(((9**64)**64)**64)**64", "magnitude out of range"),
        ("1e-200*1e-200", "magnitude out of range"),
        ("1/0", "no finite value"),
        ("1/(pi-pi)", "no finite value"),
        ("0**-1", "no finite value"),
        ("(-1)**0.5", "not a real number"),
        ("(-8)**(1/3)", "not a real number"),
        ("2**((-1)**0.5)", "exponent is not a real number"),
        ("", "expected a number"),
        ("   ", "expected a number"),
        ("1 +", "cannot parse"),
        ("x" * 201, "expected a number"),
        (True, "bool"),
        (False, "bool"),
        (None, "NoneType"),
        ([1.0], "list"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
        (-float("inf"), "finite"),
    ],
)
def test_rejected_with_the_key_named(value, why):
    with pytest.raises(InputError) as e:
        parse_quantity(value, "wheels[2].alpha")
    msg = str(e.value)
    assert msg.startswith("wheels[2].alpha: ")
    assert e.value.where == "wheels[2].alpha"
    assert why in msg


def test_huge_power_chains_fail_fast():
    # Without a bound these build integers of millions of digits (~20 s).
    t0 = time.perf_counter()
    with pytest.raises(InputError):
        parse_quantity("((((9**64)**64)**64)**64)**64", "k")
    assert time.perf_counter() - t0 < 1.0


def test_largest_accepted_magnitudes():
    assert parse_quantity("10**64*10**64").value == 1e128
    assert parse_quantity("9**64").value == pytest.approx(9.0**64, rel=1e-15)
    assert math.isfinite(parse_quantity("2**-64").value)


# -- functions and ^ ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "exact", "value"),
    [
        ("sqrt(2)", sp.sqrt(2), math.sqrt(2)),
        ("sqrt(0.25)", sp.Rational(1, 2), 0.5),
        ("hypot(3, 4)", sp.Integer(5), 5.0),
        ("hypot(0.25, 0.2)", sp.sqrt(sp.Rational(41, 400)), math.hypot(0.25, 0.2)),
        ("atan2(1, 1)", sp.pi / 4, math.pi / 4),
        ("atan2(0.2, -0.25)", sp.pi - sp.atan(sp.Rational(4, 5)), math.atan2(0.2, -0.25)),
        ("asin(1/2)", sp.pi / 6, math.pi / 6),
        ("acos(-1)", sp.pi, math.pi),
        ("atan(1)", sp.pi / 4, math.pi / 4),
        ("deg(45)", sp.pi / 4, math.pi / 4),
        ("deg(-90) + pi", sp.pi / 2, math.pi / 2),
        ("sin(pi/6)", sp.Rational(1, 2), 0.5),
        ("cos(0.3)", sp.cos(sp.Rational(3, 10)), math.cos(0.3)),
        ("tan(pi/4)", sp.Integer(1), 1.0),
        ("2^3", sp.Integer(8), 8.0),
        ("-2^2", sp.Integer(-4), -4.0),
        ("(2^3)^2", sp.Integer(64), 64.0),
        ("sqrt(3^2 + 4^2)", sp.Integer(5), 5.0),
    ],
)
def test_functions_are_exact_and_float(text, exact, value):
    q = parse_quantity(text, "k")
    assert sp.simplify(q.exact - exact) == 0
    assert q.value == pytest.approx(value, rel=1e-15, abs=1e-15)


def test_functions_of_symbols_stay_symbolic():
    q = parse_quantity("sqrt(a^2 + b^2)", "l", symbols=True)
    a, b = sp.symbols("a b", positive=True)
    assert q.exact == sp.sqrt(a**2 + b**2)
    assert q.subs({"a": 0.3, "b": 0.4}).value == pytest.approx(0.5, rel=1e-15)
    t = parse_quantity("atan2(b, a)", "alpha", symbols=True)
    assert sp.simplify(sp.sin(t.exact) - b / sp.sqrt(a**2 + b**2)) == 0
    assert t.subs({"a": 0.15, "b": 0.125}).value == pytest.approx(math.atan2(0.125, 0.15))


# -- errors after substitution -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("1/(R-0.2)", "with R = 0.2 has no finite value"),
        ("R*1e-300", "magnitude out of range"),
        ("(-R)**0.5", "is not a real number"),
        ("sqrt(-R)", "square root of a negative number"),
        ("asin(6*R)", "must be in [-1, 1]"),
        ("atan2(R - 0.2, 0)", "atan2(0, 0) is undefined"),
    ],
)
def test_errors_after_substitution_name_the_key(text, why):
    q = parse_quantity(text, "robot.toml: wheels[0].l", symbols=True).subs({"R": 0.2})
    with pytest.raises(InputError) as e:
        _ = q.value
    assert e.value.where == "robot.toml: wheels[0].l"
    assert why in str(e.value) and text in str(e.value)


def test_huge_integers_are_input_errors():
    with pytest.raises(InputError, match=r"k: got an integer of 401 digits"):
        parse_quantity(10**400, "k")
    assert parse_quantity(10**300, "k").value == 1e300
