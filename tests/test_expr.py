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
        ("sin(1)", "Call is not allowed"),
        ("abs(-1)", "Call is not allowed"),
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
