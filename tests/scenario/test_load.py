"""wmrsim.scenario.load and wmrsim.scenario.files: strict loading — bad files are rejected with
messages that name the file and the key, nothing in a file is evaluated — and finding files."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from wmrsim.errors import InputError, LayoutError
from wmrsim.scenario.files import find_scenarios
from wmrsim.scenario.load import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
GUIDE = SCENARIOS / "guide1"
ROBOTS = SCENARIOS / "robots"


# -- finding files ----------------------------------------------------------------------------
def test_find_scenarios_finds_the_bundled_ones_and_skips_robot_files():
    files = find_scenarios([SCENARIOS])
    every = sorted(p for p in SCENARIOS.rglob("*.toml") if "model" in tomllib.loads(
        p.read_text()))
    assert files == every and {"p1_tricycle", "p2_omni5_line"} <= {f.stem for f in files}
    assert not any(f.parent == ROBOTS for f in files)
    # a file named twice (directly and through its folder) is listed once
    guide = find_scenarios([GUIDE])
    assert find_scenarios([GUIDE / "p1_tricycle.toml", GUIDE]) == guide


# -- bad scenario files ----------------------------------------------------------------------
GOOD = """\
model = "bicycle"

[initial]
x = 0
theta = 0

[inputs]
v = 1
beta_s = 0.1

[simulation]
t_end = 2
"""

BAD = {
    # case: (file text, regex the message must match after "bad.toml: ")
    "unknown top-level key": (GOOD.replace("[inputs]", "[inptus]"),
                              r"scenario: unknown key 'inptus' \(did you mean 'inputs'\?\)"),
    "unknown input": (GOOD.replace("beta_s = 0.1", "beta_s = 0.1\nomega = 1"),
                      r"inputs\.omega: unknown input 'omega'.*inputs are: v, beta_s"),
    "missing input": (GOOD.replace("beta_s = 0.1", ""), r"inputs: missing input\(s\) beta_s"),
    "unknown state": (GOOD.replace("theta = 0", "thetta = 0"),
                      r"initial\.thetta: unknown state 'thetta' \(did you mean 'theta'\?\)"),
    "unknown model": (GOOD.replace('"bicycle"', '"bicylce"'),
                      r"model: unknown model 'bicylce' \(did you mean 'bicycle'\?\)"),
    "model not a string": (GOOD.replace('"bicycle"', '["bicycle"]'),
                           r"model: model = \['bicycle'\]; expected a model name"),
    "unknown solver": (GOOD.replace("t_end = 2", 't_end = 2\nsolver = "rk45"'),
                       r"simulation\.solver: unknown solver 'rk45'.*expected one of dopri5"),
    "euler without dt": (GOOD.replace("t_end = 2", 't_end = 2\nsolver = "euler"'),
                         r"simulation\.dt: solver 'euler' has a fixed step: give dt"),
    "non-increasing table times": (
        GOOD.replace("v = 1", "v = { table = [[0, 1], [2, 1], [1, 0]] }"),
        r"inputs\.v\.table: row 2: t = 1 is not after t = 2 \(row 1\); times must be strictly "
        r"increasing"),
    "table row not a pair": (GOOD.replace("v = 1", "v = { table = [[0, 1, 2]] }"),
                             r"inputs\.v\.table: row 0 is \[0, 1, 2\]; expected \[t, value\]"),
    "unknown simulation key": (GOOD.replace("t_end = 2", "t_end = 2\nrtoll = 1e-6"),
                               r"simulation: unknown key 'rtoll' \(did you mean 'rtol'\?\)"),
    "unknown param": (GOOD + "\n[params]\ndd = 1\n",
                      r"params: unknown key 'dd' \(did you mean 'd'\?\)"),
    "invalid TOML": (GOOD + "\n[[[\n", r"not valid TOML"),
    "missing robot file": (GOOD.replace('model = "bicycle"',
                                        'model = "bicycle"\nrobot = "no_such_robot.toml"'),
                           r"robot = 'no_such_robot\.toml': .*no_such_robot\.toml: file not found"),
    "degenerate layout (Guide 1 Table I)": (
        'model = "wheeled"\n'
        f'robot = {json.dumps(str(ROBOTS / "tricycle_guide1_table1.toml"))}\n'
        "[inputs]\nphi_dot_L = 1\nphi_dot_R = 1\nbeta_F = 0\n[simulation]\nt_end = 1\n",
        r"robot = '.*tricycle_guide1_table1\.toml': Steering has no effect.*class \(1, 0\)"),
    "degenerate layout for the bicycle": (
        GOOD.replace('model = "bicycle"', 'model = "bicycle"\nrobot = '
                     + json.dumps(str(ROBOTS / "tricycle_guide1_table1.toml"))),
        r"robot = '.*tricycle_guide1_table1\.toml': Steering has no effect"),
    "expression is never evaluated": (GOOD.replace("beta_s = 0.1", "beta_s = \"__import__('os')\""),
                                      r"inputs\.beta_s: .*__import__.*is not allowed"),
    "name with ..": ('name = "../evil"\n' + GOOD,
                     r"name: name = '\.\./evil'; expected a plain folder name"),
    "name with a separator": ('name = "a/b"\n' + GOOD, r"name: name = 'a/b'"),
    "name not a string": ("name = 5\n" + GOOD, r"name: name = 5; expected a plain folder name"),
    "unknown plot": (GOOD + '\n[output]\nplots = ["paht"]\n',
                     r"output\.plots: unknown plot 'paht' \(did you mean 'path'\?\)"),
    "bad animation format": (GOOD + '\n[output]\nformat = "avi"\n',
                             r"output\.format: format = 'avi'; expected 'gif' or 'mp4'"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_file_is_rejected_naming_file_and_key(tmp_path, case):
    text, pattern = BAD[case]
    f = tmp_path / "bad.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: "), msg
    assert re.search(pattern, msg[len(str(f)) + 2:]), msg
    if case.startswith("degenerate"):
        assert isinstance(e.value, LayoutError)


def test_missing_scenario_file_and_folder(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(InputError, match="is a folder"):
        load_scenario(tmp_path)
    with pytest.raises(InputError, match="no such file or folder"):
        find_scenarios([tmp_path / "nope"])


def test_values_are_never_evaluated(tmp_path):
    """An expression that would create a file if it were evaluated is rejected, and the file
    does not appear (both in a scenario input and in a robot's wheel table)."""
    marker = tmp_path / "pwned"
    payload = f"__import__('pathlib').Path({str(marker)!r}).touch()"
    robot = (f'name = "r"\n[[wheels]]\nname = "a"\ntype = "fixed"\nalpha = {json.dumps(payload)}'
             '\nbeta = 0\nl = 0.2\nr = 0.1\n')
    (tmp_path / "robot.toml").write_text(robot, encoding="utf-8")
    cases = {
        "input.toml": (GOOD.replace("beta_s = 0.1", f"beta_s = {json.dumps(payload)}"),
                       "inputs.beta_s"),
        "robot_file.toml": ('model = "wheeled"\nrobot = "robot.toml"\n[simulation]\nt_end = 1\n',
                            "wheels[0].alpha"),
        "inline.toml": ('model = "wheeled"\n[robot]\n' + robot.replace("[[wheels]]",
                                                                        "[[robot.wheels]]")
                        + "[simulation]\nt_end = 1\n", "wheels[0].alpha"),
    }
    for fname, (text, key) in cases.items():
        f = tmp_path / fname
        f.write_text(text, encoding="utf-8")
        with pytest.raises(InputError) as e:
            load_scenario(f)
        assert str(e.value).startswith(f"{f}: ") and key in str(e.value), str(e.value)
        assert "not allowed" in str(e.value)
    assert not marker.exists()


def test_name_cannot_escape_the_output_folder(tmp_path):
    f = tmp_path / "scn" / "evil.toml"
    f.parent.mkdir()
    f.write_text('name = "../evil"\n' + GOOD, encoding="utf-8")
    with pytest.raises(InputError, match="plain folder name"):
        load_scenario(f)
    assert not (tmp_path / "evil").exists()
