"""A file a scenario names may be any readable file: messages describe it by its name, line,
column and plain column names, and never show its content (issue 26). Every test feeds a file
whose text holds a secret and checks the secret is absent from the whole message."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from wmrsim.errors import InputError

SECRET = "hunter2-s3cr3t-T0KEN"
#: ``.env``-style lines, a password-file line and a bare token first.
SECRET_LINES = [
    f"AWS_SECRET_ACCESS_KEY={SECRET},PASSWORD={SECRET}\n",
    f"root:{SECRET}:0:0:root:/root:/bin/bash\n",
    f"token {SECRET}\n",
    f"t,x [{SECRET}]\n0,1\n",
    f"t,x\n0,{SECRET}\n",
    f"t,{SECRET}=1,x\n0,1,2\n",
]


def _message(fn) -> str:
    with pytest.raises(InputError) as e:
        fn()
    return str(e.value)


@pytest.mark.parametrize("text", SECRET_LINES)
def test_a_secret_in_a_log_is_never_quoted(tmp_path, text):
    from wmrsim.inputs.logs import read_log

    f = tmp_path / "log.csv"
    f.write_text(text + "1,2\n")
    raised = 0
    for kw in ({}, {"columns": ["x"]}, {"columns": ["y"]}, {"expect": {"x": "m"}}):
        try:
            read_log(f, **kw)
        except InputError as e:
            raised += 1
            assert str(f) in str(e)
            assert SECRET not in str(e) and "hunter2" not in str(e), str(e)
    assert raised >= 2


def test_proc_self_environ_as_a_log_shows_no_variable(monkeypatch):
    from wmrsim.inputs.logs import read_log

    if not Path("/proc/self/environ").exists():
        pytest.skip("no /proc")
    monkeypatch.setenv("WMRSIM_TEST_SECRET", SECRET)
    os.environ["WMRSIM_TEST_SECRET_2"] = SECRET          # both before the file is read
    msg = _message(lambda: read_log("/proc/self/environ"))
    assert "/proc/self/environ" in msg and SECRET not in msg, msg
    assert "WMRSIM_TEST_SECRET" not in msg and "PATH=" not in msg, msg
    del os.environ["WMRSIM_TEST_SECRET_2"]


def test_plain_column_names_are_still_listed(tmp_path):
    """The rule does not cost the ordinary message: a missing column lists a real header."""
    from wmrsim.inputs.logs import read_log

    f = tmp_path / "log.csv"
    f.write_text("t [s], x [m], yaw (deg), tau_left\n0, 0, 0, 0\n")
    msg = _message(lambda: read_log(f, ["theta"]))
    assert "the header has t, x, yaw (deg), tau_left" in msg, msg
    f.write_text("time,x\n0,1\n")
    assert "the header has time, x" in _message(lambda: read_log(f))
    f.write_text("t,x\n0,nan\n")
    assert "'nan' is not a finite number" in _message(lambda: read_log(f))


def test_quoted_and_names_shown_bound_what_they_show():
    from wmrsim.inputs._text import MAX_NAME, MAX_QUOTED, is_plain, names_shown, quoted

    assert quoted("1,5") == "'1,5'" and quoted("a\x00b") == "'a\\x00b'"
    assert quoted("x" * (MAX_QUOTED + 1)) == f"a {MAX_QUOTED + 1}-character text"
    assert is_plain("tau_left") and is_plain("/odom") and is_plain("yaw (deg)")
    assert is_plain("x" * MAX_NAME) and MAX_QUOTED <= 12
    assert not any(is_plain(s) for s in ("A=b", "root:x", "x" * (MAX_NAME + 1), "", " x", "a  b",
                                         "/a//b"))
    assert names_shown(["t", "K=v", "x"]) == \
        "t, x and 1 entry that is not a plain name (not shown)"
    many = [f"c{i}" for i in range(30)]
    assert names_shown(many).endswith("c11 and 18 more")


def _control_scenario(tmp_path, ref: Path) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'''
model = "unicycle"
[controller]
type = "kanayama"
[controller.reference]
type = "csv"
file = "{ref}"
[simulation]
t_end = 1
''')
    return f


@pytest.mark.parametrize("text", SECRET_LINES[:3])
def test_a_secret_reference_or_path_file_is_never_quoted(tmp_path, capsys, text):
    """``controller.reference.file`` and ``path.file`` through ``wmrsim validate``: exit 2, the
    message names the scenario, the key and the file, never the content."""
    from wmrsim.cli import main

    ref = tmp_path / "ref.csv"
    ref.write_text(text + "1,2,3\n")
    f = _control_scenario(tmp_path, ref)
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "controller.reference.file" in err and str(ref) in err and SECRET not in err, err
    from wmrsim.inputs.paths import load_path_csv

    msg = _message(lambda: load_path_csv(ref, ts=0.1))
    assert str(ref) in msg and SECRET not in msg, msg


def test_proc_self_environ_as_a_reference_and_a_fit_log(tmp_path, capsys, monkeypatch):
    from wmrsim.cli import main

    if not Path("/proc/self/environ").exists():
        pytest.skip("no /proc")
    monkeypatch.setenv("WMRSIM_TEST_SECRET", SECRET)
    f = _control_scenario(tmp_path, Path("/proc/self/environ"))
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "/proc/self/environ" in err and SECRET not in err and "HOME=" not in err, err
    fit = Path(__file__).resolve().parents[2] / "scenarios" / "fit" / "trailers_reverse.toml"
    assert main(["fit", str(fit), "--data", "/proc/self/environ", "--out",
                 str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "/proc/self/environ" in err and SECRET not in err and "HOME=" not in err, err
    assert "Traceback" not in err
