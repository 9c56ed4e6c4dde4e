"""Scenario inputs read from CSV logs (``{ log = FILE, column, time, interp, unit }``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.scenario.load import scenario_from_dict


def unicycle(inputs, t_end=2.0):
    return {"model": "unicycle", "inputs": inputs,
            "simulation": {"t_end": t_end, "dt_out": 0.05, "rtol": 1e-10, "atol": 1e-12}}


def write_log(tmp_path, text="t [s],v [m/s],w [deg/s]\n0,1,0\n1,0.5,90\n1.5,0.5,-90\n"):
    f = tmp_path / "run.csv"
    f.write_text(text)
    return f


def test_log_inputs_equal_the_same_tables(tmp_path):
    write_log(tmp_path)
    a = scenario_from_dict(unicycle({"v": {"log": "run.csv"},
                                     "omega": {"log": "run.csv", "column": "w",
                                               "interp": "linear"}}), base=tmp_path)
    b = scenario_from_dict(unicycle({
        "v": {"table": [[0, 1], [1, 0.5], [1.5, 0.5]]},
        "omega": {"table": [[0, 0], [1, "pi/2"], [1.5, "-pi/2"]], "interp": "linear"}}))
    ta, tb = a.simulate(), b.simulate()
    assert ta.status == tb.status == "success"
    np.testing.assert_allclose(ta.x, tb.x, rtol=0, atol=1e-12)
    # the deg/s column came in as rad/s
    np.testing.assert_allclose(np.asarray(a.inputs["omega"].values), [0, math.pi / 2,
                                                                     -math.pi / 2], rtol=1e-15)
    # zero-order hold: v = 1 on [0, 1)
    k = np.searchsorted(ta.t, 0.5)
    np.testing.assert_allclose(float(ta["v"][k]), 1.0)


def test_column_unit_given_when_the_header_has_none(tmp_path):
    write_log(tmp_path, "t,v,omega\n0,100,0\n1,50,0\n")
    s = scenario_from_dict(unicycle({"v": {"log": "run.csv", "unit": "cm/s"},
                                     "omega": {"log": "run.csv"}}), base=tmp_path)
    np.testing.assert_allclose(np.asarray(s.inputs["v"].values), [1.0, 0.5], rtol=1e-15)


@pytest.mark.parametrize("spec, where, what", [
    ({"log": "run.csv", "column": "vv"}, "inputs.v.log = 'run.csv'", "missing column 'vv'"),
    ({"log": "run.csv", "column": "w"}, "column 'w'", "unit mismatch"),  # deg/s into m/s
    ({"log": "run.csv", "interp": "cubic"}, "inputs.v.interp", "expected one of"),
    ({"log": "run.csv", "colum": "v"}, "inputs.v", "did you mean 'column'"),
    ({"log": "nope.csv"}, "nope.csv", "file not found"),
    ({"log": 3}, "inputs.v.log", "expected a CSV file name"),
    ({"log": "run.csv", "unit": "rad/s"}, "column 'v'", "unit mismatch"),
])
def test_bad_log_inputs_name_the_key_and_column(tmp_path, spec, where, what):
    write_log(tmp_path)
    with pytest.raises(InputError) as e:
        scenario_from_dict(unicycle({"v": spec, "omega": 0}), base=tmp_path)
    assert where in str(e.value) and what in str(e.value), str(e.value)


def test_nan_in_a_log_input_names_line_and_column(tmp_path):
    write_log(tmp_path, "t,v [m/s]\n0,1\n1,nan\n")
    with pytest.raises(InputError, match=r"line 3 \(row 2\), column 'v'.*not a finite"):
        scenario_from_dict(unicycle({"v": {"log": "run.csv"}, "omega": 0}), base=tmp_path)
