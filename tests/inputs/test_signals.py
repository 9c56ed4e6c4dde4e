"""Input signals (wmrsim.inputs.signals): table semantics, constants, parsing, jump times, errors.

Evaluated eagerly with jax (no diffrax, nothing compiled): these tests cost milliseconds. The
simulation-level checks (a step input integrated exactly, tables inside the solver) are in
tests/sim/test_integrate.py.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.inputs.signals import (
    Signal,
    Sine,
    Table,
    constant,
    evaluate,
    jump_times,
    kink_times,
    parse_signal,
    table,
)

ROWS = [[0.5, 1.0], [1.0, 3.0], [2.0, -1.0]]


def at(sig: Table, ts) -> np.ndarray:
    return np.array([float(sig(t)) for t in ts])


def test_previous_is_a_zero_order_hold():
    s = table(ROWS, "previous")
    # before the first row the first value holds; at a break point the new value applies;
    # after the last row the last value holds.
    ts = [-3.0, 0.0, 0.5, 0.75, 1.0 - 1e-12, 1.0, 1.5, 2.0, 2.5, 1e6]
    np.testing.assert_array_equal(at(s, ts), [1, 1, 1, 1, 1, 3, 3, -1, -1, -1])


def test_linear_interpolates_and_holds_the_ends():
    s = table(ROWS, "linear")
    ts = [-3.0, 0.5, 0.75, 1.0, 1.5, 1.75, 2.0, 2.5]
    np.testing.assert_allclose(at(s, ts), [1, 1, 2, 3, 1, 0, -1, -1], rtol=0, atol=1e-15)


def test_constant_and_one_row_tables_are_constant_for_all_t():
    for s in (constant(0.25), table([[1.0, 0.25]], "linear"), parse_signal(0.25, "u")):
        np.testing.assert_array_equal(at(s, [-1.0, 0.0, 1.0, 1e3]), 0.25)


def test_parse_signal_forms():
    assert float(parse_signal("pi/4", "u")(0.0)) == pytest.approx(np.pi / 4, abs=1e-15)
    s = parse_signal({"table": ROWS, "interp": "linear"}, "u")
    assert s.interp == "linear" and float(s(0.75)) == pytest.approx(2.0)
    assert parse_signal({"table": ROWS}, "u").interp == "previous"  # the default
    t = Table(np.array([0.0, 1.0]), np.array([2.0, 4.0]), "linear")
    assert parse_signal(t, "u") is t


def test_evaluate_stacks_signals_in_order():
    u = evaluate((constant(1.0), table(ROWS, "linear")), 0.75)
    assert u.shape == (2,)
    np.testing.assert_allclose(np.asarray(u), [1.0, 2.0])
    assert evaluate((), 0.0).shape == (0,)


def test_jump_times_are_the_inner_break_points_of_previous_tables():
    sig = (table(ROWS, "previous"), table([[0.2, 0.0], [0.7, 1.0]], "linear"),
           table([[0.0, 0.0], [1.0, 2.0], [3.0, 1.0]], "previous"), constant(2.0))
    # A first row is no jump (its value also holds before it); 1.0 is in two tables (kept
    # once); linear tables and constants have none; 3.0 lies outside (t0, t1).
    np.testing.assert_array_equal(jump_times(sig, 0.0, 2.5), [1.0, 2.0])
    np.testing.assert_array_equal(jump_times(sig, 0.5, 2.0), [1.0])  # strictly inside
    assert jump_times((constant(1.0),), 0.0, 1.0) is None


@pytest.mark.parametrize(
    ("spec", "fragment"),
    [
        ({"table": [[0.0, 1.0], [0.0, 2.0]]}, "strictly increasing"),
        ({"table": [[1.0, 1.0], [0.5, 2.0]]}, "strictly increasing"),
        ({"table": ROWS, "interp": "cubic"}, "interp = 'cubic'"),
        ({"table": []}, "non-empty"),
        ({"table": [[0.0, 1.0, 2.0]]}, "row 0"),
        ({"table": [[0.0, "x"]]}, "u.table[0][1]"),
        ({"table": [[0.0, float("nan")]]}, "finite"),
        ({"rows": ROWS}, "unknown key 'rows'"),
        ({"interp": "linear"}, "missing key 'table'"),
        (float("inf"), "finite"),
        ("1 +", "cannot parse"),
        (None, "expected a number"),
    ],
)
def test_bad_signals_raise_input_error_naming_where(spec, fragment):
    with pytest.raises(InputError) as e:
        parse_signal(spec, "u")
    assert e.value.where.startswith("u")
    assert fragment in str(e.value)


# -- ramp and sine inputs ------------------------------------------------------------------
def test_ramp_and_sine_signals():

    r = parse_signal({"ramp": {"t0": 1, "t1": 3, "from": 2, "to": 10}}, "inputs.tau_left")
    assert [float(r(jnp.asarray(t))) for t in (0.0, 2.0, 3.0, 9.0)] == [2.0, 6.0, 10.0, 10.0]
    s = parse_signal({"sine": {"amplitude": 3, "frequency": 0.5, "offset": 1, "phase": "pi/2"}},
                     "inputs.tau_right")
    assert isinstance(s, Sine)
    t = np.linspace(0, 4, 9)
    np.testing.assert_allclose([float(s(jnp.asarray(x))) for x in t],
                               1 + 3 * np.sin(np.pi * t + np.pi / 2), atol=1e-14)
    assert parse_signal(s, "x") is s
    assert kink_times((r, s), 0.0, 10.0).tolist() == [1.0, 3.0]
    assert jump_times((r, s), 0.0, 10.0) is None


@pytest.mark.parametrize(("spec", "where", "fragment"), [
    ({"ramp": {"t0": 1, "t1": 3, "from": 0}}, "inputs.u.ramp", "missing key(s) to"),
    ({"ramp": {"t0": 3, "t1": 1, "from": 0, "to": 1}}, "inputs.u.ramp", "t0 < t1"),
    ({"ramp": {"t0": 0, "t1": 1, "from": 0, "to": 1, "slope": 2}}, "inputs.u.ramp", "slope"),
    ({"sine": {"amplitude": 1}}, "inputs.u.sine", "frequency"),
    ({"sine": {"amplitude": 1, "frequency": -1}}, "inputs.u.sine.frequency", "≥ 0"),
    ({"sine": {"amplitude": "x", "frequency": 1}}, "inputs.u.sine.amplitude", "arithmetic"),
    ({"sine": {"amplitude": 1, "frequency": 1}, "ramp": {}}, "inputs.u", "exactly one"),
])
def test_bad_signals_name_the_key(spec, where, fragment):
    with pytest.raises(InputError) as e:
        parse_signal(spec, "inputs.u")
    assert e.value.where == where and fragment in str(e.value)


def test_every_signal_kind_follows_the_contract():
    """Each kind is a Signal with its value, jump and kink times; parse_signal passes a
    Signal through unchanged."""
    for s, jumps, kinks in ((table(ROWS, "previous"), [1.0, 2.0], []),
                            (table(ROWS, "linear"), [], [0.5, 1.0, 2.0]),
                            (constant(2.0), [], []),
                            (Sine(amplitude=1.0, frequency=1.0), [], [])):
        assert isinstance(s, Signal) and parse_signal(s, "u") is s
        assert s.jump_times().tolist() == jumps and s.kink_times().tolist() == kinks
    with pytest.raises(TypeError):
        Signal()            # abstract


def test_tables_are_bounded_and_their_messages_short():
    with pytest.raises(InputError, match=r"^inputs\.v\.table: 100001 rows; a table has at most "):
        parse_signal({"table": [[i, 0.0] for i in range(100_001)]}, "inputs.v")
    rows = [[i, 0.0] for i in range(50_000)] + [[0, 1.0]]
    with pytest.raises(InputError, match=r"row 50000: t = 0 is not after t = 49999 \(row 49999\)"
                       ) as e:
        parse_signal({"table": rows}, "inputs.v")
    assert len(str(e.value)) < 200
    with pytest.raises(InputError, match=r"interp = \{'a': 1\}; expected one of previous"):
        parse_signal({"table": [[0, 1]], "interp": {"a": 1}}, "inputs.v")
