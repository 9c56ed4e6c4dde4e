"""``wmrsim fit`` on bad input: exit 2 and a message naming the file and the column (the checks
run before anything is compiled, so these run in-process and fast)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from wmrsim.cli import main

FIT = Path(__file__).resolve().parents[2] / "scenarios" / "fit"
HEADER = "t [s], omega_0 [rad/s], v_0 [m/s], x_2 [m], y_2 [m], theta_2 [rad], theta_0 [rad]\n"
ROWS = ["0, 0, -0.25, 0, 0, 0, 0\n", "0.05, 0, -0.25, 0.01, 0, 0, 0\n",
        "0.1, 0, -0.25, 0.02, 0, 0, 0\n", "0.15, 0, -0.25, 0.03, 0, 0, 0\n",
        "0.2, 0, -0.25, 0.04, 0, 0, 0\n"]


@pytest.fixture
def scenario(tmp_path):
    f = tmp_path / "trailers_reverse.toml"
    shutil.copy(FIT / "trailers_reverse.toml", f)
    shutil.copy(FIT / "trailers_reverse.csv", tmp_path / "trailers_reverse.csv")
    return f


def run(scenario, log_text, tmp_path, capsys):
    log = tmp_path / "bad.csv"
    log.write_text(log_text)
    code = main(["fit", str(scenario), "--data", str(log), "--out", str(tmp_path / "out")])
    return code, capsys.readouterr().err, log


@pytest.mark.parametrize("text, where, what", [
    (HEADER.replace(", theta_0 [rad]", "") + "".join(r.rsplit(",", 1)[0] + "\n" for r in ROWS),
     "column", "missing column 'theta_0'"),
    (HEADER + ROWS[0] + ROWS[2] + ROWS[1] + ROWS[3], "line 4 (row 3), column 't'",
     "time goes back"),
    (HEADER + ROWS[0] + ROWS[1] + ROWS[1] + ROWS[3], "line 4 (row 3), column 't'",
     "repeats the previous time"),
    (HEADER + ROWS[0] + ROWS[1].replace("0.01", "nan") + ROWS[2], "line 3 (row 2), column 'x_2'",
     "not a finite number"),
    (HEADER.replace("x_2 [m]", "x_2 [deg]") + "".join(ROWS), "column 'x_2'", "unit mismatch"),
    (HEADER.replace("v_0 [m/s]", "v_0 [rad]") + "".join(ROWS), "column 'v_0'", "unit mismatch"),
])
def test_bad_logs_exit_2_naming_the_column(scenario, tmp_path, capsys, text, where, what):
    code, err, log = run(scenario, text, tmp_path, capsys)
    assert code == 2, err
    assert str(log) in err and where in err and what in err, err
    assert "Traceback" not in err


def test_bad_fit_tables_exit_2_naming_the_key(scenario, tmp_path, capsys):
    text = scenario.read_text()
    for old, new, what in [
        ('segments = 8', 'segmnets = 8', "unknown key 'segmnets'"),
        ('"L[0]"', '"Q[0]"', "unknown parameter 'Q[0]'"),
        ('"L[0]"', '"L[5]"', "index 5 is out of range"),
        ('x_2 = 0.02', 'x_9 = 0.02', "'x_9' is neither a state"),
        ('x_2 = 0.02', 'x_2 = -1', "x_2"),
    ]:
        scenario.write_text(text.replace(old, new, 1))
        code = main(["fit", str(scenario), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == 2 and what in err and str(scenario) in err, (old, err)


def test_fit_scenarios_are_also_runnable_scenarios():
    """``wmrsim run scenarios`` walks scenarios/fit too: its scenarios load as ordinary ones
    (the [fit] table is ignored by a run; the inputs come from the logs)."""
    from wmrsim.scenario.load import load_scenario

    for f in sorted(FIT.glob("*.toml")):
        scn = load_scenario(f)
        assert "fit" in scn.raw and scn.inputs, f


@pytest.mark.parametrize("value, what", [("0", "expected an integer ≥ 1"),
                                         ("many", "expected an integer ≥ 1 or auto")])
def test_bad_segments_on_the_command_line_exit_2(scenario, tmp_path, capsys, value, what):
    code = main(["fit", str(scenario), "--segments", value, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and what in err and "segments" in err, err
    assert "Traceback" not in err


def test_hold_must_name_a_free_parameter(scenario, tmp_path, capsys):
    text = scenario.read_text().replace('segments = 8', 'segments = 8\nhold = ["Q"]')
    scenario.write_text(text)
    code = main(["fit", str(scenario), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "hold = 'Q' is not a free parameter" in err, err
