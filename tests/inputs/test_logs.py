"""wmrsim.inputs.logs: CSV robot logs — columns, units, comments and strict checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmrsim.errors import InputError
from wmrsim.inputs.logs import UNIT_SCALES, convert, read_log


def write(tmp_path, text, name="log.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


GOOD = ("# model: unicycle\n# noise: none\n"
        "t [s], x [m], y [m], theta [deg], v\n"
        "0.0, 0.0, 0.0, 0, 1\n"
        "\n"
        "0.1, 0.1, 0.0, 90, 1\n"
        "0.2, 0.2, 0.1, 180, 1\n")


def test_reads_columns_units_comments_and_lines(tmp_path):
    f = write(tmp_path, GOOD)
    log = read_log(f)
    assert log.names == ("x", "y", "theta", "v")
    assert log.units == ("m", "m", "deg", None)
    assert log.comments == ("model: unicycle", "noise: none")
    np.testing.assert_array_equal(log.t, [0.0, 0.1, 0.2])
    np.testing.assert_array_equal(log["theta"], [0.0, 90.0, 180.0])
    assert log.lines.tolist() == [4, 6, 7]  # the blank line is skipped, lines still counted
    assert log.n == 3 and log.data.shape == (3, 4)
    assert log.where("y", 1) == f"{f}: line 6 (row 2), column 'y'"


def test_selected_columns_given_units_and_conversion(tmp_path):
    f = write(tmp_path, GOOD)
    log = read_log(f, ["theta", "x", "v"], units={"v": "m/s"},
                   expect={"theta": "rad", "x": "mm", "v": "km/h"})
    assert log.names == ("theta", "x", "v") and log.units == ("rad", "mm", "km/h")
    np.testing.assert_allclose(log["theta"], [0, math.pi / 2, math.pi], rtol=1e-15)
    np.testing.assert_allclose(log["x"], [0, 100, 200], rtol=1e-15)
    np.testing.assert_allclose(log["v"], [3.6] * 3, rtol=1e-15)


def test_time_in_milliseconds_and_other_time_name(tmp_path):
    f = write(tmp_path, "stamp [ms],x [m]\n0,1\n10,2\n20,3\n")
    log = read_log(f, time="stamp")
    np.testing.assert_allclose(log.t, [0, 0.01, 0.02], rtol=1e-15)
    assert log.time == "stamp"


def test_units_ignore_spaces_and_stars(tmp_path):
    f = write(tmp_path, "t,tau [N m]\n0,1\n1,2\n")
    assert read_log(f, expect={"tau": "N*m"})["tau"].tolist() == [1.0, 2.0]
    assert read_log(f, units={"tau": "Nm"}).unit("tau") == "N m"


def test_convert_table_is_consistent():
    # every unit converts to its SI unit by its factor, and back
    for u, (si, k) in UNIT_SCALES.items():
        x = np.array([1.5])
        np.testing.assert_allclose(convert(x, u, si, "w"), k * 1.5, rtol=1e-15)
        np.testing.assert_allclose(convert(convert(x, u, si, "w"), si, u, "w"), x, rtol=1e-14)


# -- strict checks -----------------------------------------------------------------------
@pytest.mark.parametrize("text, columns, where, what", [
    ("t,x\n0,1\n1,2\n", ["x", "y"], "line 1", "missing column 'y'"),
    ("time,x\n0,1\n1,2\n", None, "line 1", "missing time column 't'"),
    ("t,x,x\n0,1,1\n1,2,2\n", None, "line 1, column 3", "repeated column 'x'"),
    ("t,x\n0,1\n1,nan\n", None, "line 3 (row 2), column 'x'", "'nan' is not a finite number"),
    ("t,x\n0,1\n1,\n", None, "line 3 (row 2), column 'x'", "an empty cell is not a finite"),
    ("t,x\n0,1\n1,inf\n", None, "line 3 (row 2), column 'x'", "not a finite number"),
    ("t,x\n0,1\n1,abc\n", None, "line 3 (row 2), column 'x'", "'abc' is not a finite"),
    ("t,x\n0,1\n1,2\n1,3\n", None, "line 4 (row 3), column 't'", "repeats the previous time"),
    ("t,x\n0,1\n2,2\n1,3\n", None, "line 4 (row 3), column 't'",
     "t = 1.0 is before the previous time 2.0 (time goes back)"),
    ("t,x\n0,1\n1,2,3\n", None, "line 3 (row 2)", "3 values; the header has 2 columns"),
    ("t,x\n", None, "", "no data rows"),
    ("# only a comment\n", None, "", "empty file"),
    ("t [m],x\n0,1\n1,2\n", None, "column 't'", "unit mismatch"),
])
def test_bad_logs_name_file_line_and_column(tmp_path, text, columns, where, what):
    f = write(tmp_path, text)
    with pytest.raises(InputError) as e:
        read_log(f, columns)
    msg = str(e.value)
    assert str(f) in msg and where in msg and what in msg, msg


def test_unit_mismatches(tmp_path):
    f = write(tmp_path, "t [s],x [m],theta [rad],v\n0,1,0,1\n1,2,0,1\n")
    with pytest.raises(InputError, match=r"column 'x'.*unit mismatch.*'m'.*expected 'rad'"):
        read_log(f, expect={"x": "rad"})
    with pytest.raises(InputError, match=r"column 'theta'.*unit mismatch.*'rad'.*'deg'"):
        read_log(f, units={"theta": "deg"})
    with pytest.raises(InputError, match=r"column 'v'.*no unit.*expected 'm/s'"):
        read_log(f, expect={"v": "m/s"})
    with pytest.raises(InputError, match=r"column 'x'.*'furlong'.*expected 'm'"):
        read_log(write(tmp_path, "t,x [furlong]\n0,1\n1,2\n", "b.csv"), expect={"x": "m"})
    with pytest.raises(InputError, match=r"missing column 'vv'.*did you mean 'v'"):
        read_log(f, units={"vv": "m/s"})


def test_files_that_are_not_logs(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_log(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a folder"):
        read_log(tmp_path)
    b = tmp_path / "bin.csv"
    b.write_bytes(b"\xff\xfe\x00t,x")
    with pytest.raises(InputError, match="not a UTF-8"):
        read_log(b)
    with pytest.raises(InputError, match="no column 'z'"):
        read_log(write(tmp_path, "t,x\n0,1\n1,2\n"))["z"]
