"""The command line, in process (``wmrsim.cli.main``) with one subprocess test of the real
console script: ``run`` (files, folders, ``--out``, ``--no-animation``, ``--format``, exit codes
0/1/2), ``derive`` (text, ``--json``, ``--latex``), ``validate`` and ``list``.

Runs use copies of ``p1_tricycle`` with the plots switched off (:func:`p1_copy`): they keep
its input tables' shapes, time grid and solver, so every run reuses one compiled program.
Deriving a robot with steering takes SymPy several seconds, so each of those is derived once
per module (:func:`derived`).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from wmrsim import cli
from wmrsim.scenario.files import find_scenarios

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "scenarios" / "guide1"
ROBOTS = ROOT / "scenarios" / "robots"
OMNI5, TRICYCLE, TABLE1 = (ROBOTS / f"{n}.toml" for n in
                           ("omni5", "tricycle", "tricycle_guide1_table1"))
P1_BETA = 'beta_s = { table = [[0, 0], [2, 0], [3, 0.4], [6, 0.4], [7, -0.35], [10, -0.35], ' \
          '[11, 0], [16, 0]], interp = "linear" }'
DIVERGING_BETA = 'beta_s = { table = [[0, 0], [2, 0], [3, "pi/2"], [6, "pi/2"], [7, "pi/2"], ' \
                 '[10, "pi/2"], [11, "pi/2"], [16, "pi/2"]], interp = "linear" }'


def p1_copy(folder: Path, name: str, *, diverge: bool = False, output: str = "plots = []",
            ) -> Path:
    """``folder/<name>.toml``: p1_tricycle renamed, with ``output`` as its ``[output]`` lines;
    ``diverge``: the steering ramps to exactly pi/2 at t = 3 s (the run fails)."""
    text = (GUIDE / "p1_tricycle.toml").read_text(encoding="utf-8")
    assert P1_BETA in text, "p1_tricycle.toml changed: update P1_BETA"
    text = text.replace('name = "p1_tricycle"', f'name = "{name}"')
    text = text.replace('robot = "../robots/tricycle.toml"', f"robot = {json.dumps(str(TRICYCLE))}")
    if diverge:
        text = text.replace(P1_BETA, DIVERGING_BETA)
    head, sep, _ = text.partition("\n[output]\n")
    assert sep, "p1_tricycle.toml: no [output] table"
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / f"{name}.toml"
    f.write_text(f"{head}\n[output]\n{output}\n", encoding="utf-8")
    return f


def run(capsys, *argv) -> tuple[int, str, str]:
    """``wmrsim <argv>`` in process: (exit code, stdout, stderr)."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def meta(folder: Path) -> dict:
    return json.loads((folder / "meta.json").read_text(encoding="utf-8"))


# -- run -------------------------------------------------------------------------------------
def test_run_file_with_out_and_no_animation(tmp_path, capsys):
    f = p1_copy(tmp_path / "scn", "one")  # animation on in the file; the flag turns it off
    code, out, err = run(capsys, "run", f, "--out", tmp_path / "o", "--no-animation")
    assert code == 0, err
    folder = tmp_path / "o" / "one"
    # scenario/: the copies of the scenario file (and its robot file) as run
    assert sorted(p.name for p in folder.iterdir()) == ["meta.json", "scenario",
                                                        "trajectory.csv"]
    assert meta(folder)["status"] == "success"
    assert "one: ok" in out and "1/1 scenarios ran to their end" in err


def test_shared_plotly_writes_one_copy_beside_the_folders_and_needs_html(tmp_path, capsys):
    pytest.importorskip("plotly")
    import plotly

    a, b = p1_copy(tmp_path / "scn", "one"), p1_copy(tmp_path / "scn", "two")
    out = tmp_path / "o"
    code, _, err = run(capsys, "run", a, b, "--out", out, "--no-animation", "--html",
                       "--shared-plotly")
    assert code == 0, err
    lib = f"plotly-{plotly.__version__}.min.js"
    assert sorted(p.name for p in out.iterdir()) == sorted([lib, "one", "two"])
    for name in ("one", "two"):
        page = (out / name / "viewer.html").read_text()
        assert f"data-src='../{lib}'" in page and len(page) < 1e6   # no copy inside
    code, _, err = run(capsys, "run", a, "--out", tmp_path / "p", "--shared-plotly")
    assert code == 2 and "--shared-plotly" in err and "needs --html" in err
    assert not (tmp_path / "p").exists()


def test_run_folder_runs_every_scenario_and_skips_robot_files(tmp_path, capsys):
    scn = tmp_path / "scn"
    p1_copy(scn, "a")
    p1_copy(scn / "sub", "b")
    shutil.copy(OMNI5, scn / "omni5.toml")  # a robot file in the folder is not a scenario
    code, out, err = run(capsys, "run", scn, "--out", tmp_path / "o", "--no-animation")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["a", "b"]
    assert "2/2 scenarios ran to their end" in err


def test_run_default_out_folder_and_quiet(tmp_path, capsys, monkeypatch):
    f = p1_copy(tmp_path, "quiet")
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "run", f, "--no-animation", "-q")
    assert code == 0 and out == "" and err == ""
    assert (tmp_path / "out" / "quiet" / "trajectory.csv").is_file()


def test_run_writes_the_animation_unless_told_not_to(tmp_path, capsys):
    f = p1_copy(tmp_path, "anim", output="plots = []\nmax_frames = 3")
    code, _, err = run(capsys, "run", f, "--out", tmp_path / "o")
    assert code == 0, err
    gif = tmp_path / "o" / "anim" / "animation.gif"
    assert gif.read_bytes()[:6] == b"GIF89a"
    assert "animation.gif" in meta(gif.parent)["files"]


def test_run_exit_1_when_a_simulation_fails(tmp_path, capsys):
    scn = tmp_path / "scn"
    p1_copy(scn, "good")
    p1_copy(scn, "bad", diverge=True)
    code, out, err = run(capsys, "run", scn, "--out", tmp_path / "o", "--no-animation")
    assert code == 1
    assert "bad.toml: simulation failed" in err and "1/2 scenarios ran to their end" in err
    assert "bad: FAILED" in out
    # the failed run still wrote what it computed; the good one is unaffected
    assert meta(tmp_path / "o" / "bad")["status"] == "failed"
    assert meta(tmp_path / "o" / "good")["status"] == "success"


@pytest.mark.parametrize("case", ["bad key", "missing file", "empty folder", "same names"])
def test_run_exit_2_on_bad_input_before_running_anything(tmp_path, capsys, case):
    scn = tmp_path / "scn"
    good = p1_copy(scn, "good")
    if case == "bad key":
        bad = scn / "zz_bad.toml"
        bad.write_text(good.read_text(encoding="utf-8").replace("[inputs]", "[inptus]"),
                       encoding="utf-8")
        target, expect = scn, [f"{bad}: scenario: unknown key 'inptus'", "did you mean 'inputs'"]
    elif case == "missing file":
        target, expect = tmp_path / "nope.toml", ["nope.toml: no such file or folder"]
    elif case == "empty folder":
        (tmp_path / "empty").mkdir()
        target, expect = tmp_path / "empty", ["no scenario files found"]
    else:
        p1_copy(scn / "sub", "good")
        target, expect = scn, ["share the name(s) ['good']"]
    code, _, err = run(capsys, "run", target, "--out", tmp_path / "o", "--no-animation")
    assert code == 2
    assert err.startswith("wmrsim: error: ")
    for e in expect:
        assert e in err, err
    assert not (tmp_path / "o").exists()  # validated first: not even the good file ran


def test_run_mp4_without_ffmpeg_is_refused_before_running(tmp_path, capsys, monkeypatch):
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda cmd, *a, **k: None if cmd == "ffmpeg"
                        else real_which(cmd, *a, **k))
    f = p1_copy(tmp_path, "mp4")
    code, _, err = run(capsys, "run", f, "--out", tmp_path / "o", "--format", "mp4")
    assert code == 2
    assert "--format mp4" in err and "ffmpeg" in err and "PATH" in err
    assert not (tmp_path / "o").exists()
    # the same from the scenario file: the message names the file and the key
    g = p1_copy(tmp_path, "mp4file", output='plots = []\nformat = "mp4"')
    code, _, err = run(capsys, "run", g, "--out", tmp_path / "o")
    assert code == 2 and f"{g}: output.format" in err and "ffmpeg" in err
    assert not (tmp_path / "o").exists()
    # without an animation no ffmpeg is needed
    code, _, err = run(capsys, "run", g, "--out", tmp_path / "o", "--no-animation")
    assert code == 0, err


def test_bad_command_line_is_exit_2(capsys):
    for argv in (["nosuchcommand"], ["run"], ["run", "x.toml", "--format", "avi"], []):
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        assert e.value.code == 2
    capsys.readouterr()


# -- derive ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def derived():
    """``wmrsim derive`` outputs, each robot with steering derived once: key → stdout."""
    import contextlib
    import io

    out = {}
    for key, argv in {"omni5": ["derive", OMNI5],
                      "omni5 json": ["derive", "--json", OMNI5],
                      "tricycle latex": ["derive", "--latex", TRICYCLE],
                      "table1 json": ["derive", "--json", TABLE1]}.items():
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = cli.main([str(a) for a in argv])
        assert code == 0, key
        out[key] = buf.getvalue()
    return out


def test_derive_omni5_text_has_the_exact_jacobian(derived):
    text = derived["omni5"]
    assert "forward Jacobian J" in text
    assert "-r/(5*R)" in text  # θ̇ row: r(2/5)(−1/(2R))
    assert "2*r*sin(2*pi/5)/5" in text and "-2*r*cos(2*pi/5)/5" in text
    assert "class (3, 0) omnidirectional" in text
    assert "DIAGNOSIS" not in text


def test_derive_json_jacobian_is_the_closed_form(derived):
    rep = json.loads(derived["omni5 json"])
    r, R = 0.04, 0.2
    alpha = 2 * np.pi * np.arange(5) / 5
    closed = r * (2 / 5) * np.vstack([np.sin(alpha), -np.cos(alpha), -np.ones(5) / (2 * R)])
    J = np.array(rep["jacobian"], dtype=float)
    assert J.shape == (3, 5)
    np.testing.assert_allclose(J, closed, rtol=1e-12, atol=1e-15)
    assert rep["jacobian_columns"] == [f"phi_dot_{i}" for i in range(1, 6)]
    m = rep["mobility"]
    assert {"delta_m", "delta_s", "delta_M", "class", "name"} <= set(m)
    assert (m["delta_m"], m["delta_s"], m["delta_M"], m["class"], m["name"]) == (
        3, 0, 3, [3, 0], "omnidirectional")
    assert rep["diagnosis"] is None
    assert rep["jacobian_exact"][2] == ["-r/(5*R)"] * 5


def test_derive_guide1_table1_is_diagnosed_not_rejected(derived):
    rep = json.loads(derived["table1 json"])
    assert rep["diagnosis"] and "Steering has no effect" in rep["diagnosis"]
    assert rep["mobility"]["name"] == "degenerate" and rep["mobility"]["class"] == [1, 0]


def test_derive_tricycle_gives_the_bicycle_model_and_latex(derived):
    text = derived["tricycle latex"]
    assert "class (1, 1) car-like" in text
    assert "θ̇ = v*tan(beta_F)/d" in text
    assert "ẋ = v*cos(theta)" in text and "ẏ = v*sin(theta)" in text
    assert "the unicycle form [ẋ; ẏ; θ̇] = [[cos θ, 0], [sin θ, 0], [0, 1]] [v; ω]" in text
    latex = text.split("LaTeX:", 1)[1]
    assert r"\begin{bmatrix}" in latex
    assert r"omega: \frac{v \tan{\left(\beta_{F} \right)}}{d}" in latex


def test_derive_a_scenario_derives_its_robot(capsys):
    code, out, err = run(capsys, "derive", GUIDE / "p2_omni5_line.toml")
    assert code == 0, err
    assert out.startswith("robot omni5") and "-r/(5*R)" in out


def test_derive_bad_input_is_exit_2(tmp_path, capsys):
    code, _, err = run(capsys, "derive", tmp_path / "nope.toml")
    assert code == 2 and "nope.toml: file not found" in err
    code, _, err = run(capsys, "derive", tmp_path)
    assert code == 2 and "is a folder" in err
    bad = tmp_path / "bad.toml"
    bad.write_text(OMNI5.read_text(encoding="utf-8").replace('alpha = "2*pi/5"',
                                                             "alpha = \"__import__('os')\""),
                   encoding="utf-8")
    code, _, err = run(capsys, "derive", bad)
    assert code == 2 and f"{bad}: wheels[1].alpha" in err and "not allowed" in err


# -- validate --------------------------------------------------------------------------------
def test_validate_good_files(capsys):
    code, out, err = run(capsys, "validate", GUIDE, OMNI5, TRICYCLE)
    assert code == 0, err
    lines = out.splitlines()
    n_guide = len(find_scenarios([GUIDE]))
    assert n_guide >= 4 and len(lines) == n_guide + 2
    assert sum("scenario ok" in ln for ln in lines) == n_guide
    assert f"{OMNI5}: robot ok — class (3, 0) omnidirectional" in lines
    assert f"{TRICYCLE}: robot ok — class (1, 1) car-like" in lines


def test_validate_bad_file_names_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((GUIDE / "p2_omni5_line.toml").read_text(encoding="utf-8")
                   .replace('"../robots/omni5.toml"', json.dumps(str(OMNI5)))
                   .replace("method =", "metod ="), encoding="utf-8")
    code, out, err = run(capsys, "validate", GUIDE / "p1_tricycle.toml", bad)
    assert code == 2
    assert "p1_tricycle.toml: scenario ok" in out  # the good one is still reported
    assert f"{bad}: path" in err and "'metod'" in err


def test_validate_guide1_table1_exits_2_with_the_diagnosis(capsys):
    code, out, err = run(capsys, "validate", TABLE1)
    assert code == 2 and out == ""
    assert f"{TABLE1}: Steering has no effect" in err and "class (1, 0)" in err


def test_validate_a_folder_without_scenarios_is_exit_2(capsys):
    code, _, err = run(capsys, "validate", ROBOTS)
    assert code == 2 and "no scenario files found" in err


# -- list ------------------------------------------------------------------------------------
def test_list(capsys):
    code, out, _ = run(capsys, "list")
    out_text = out
    assert code == 0
    for heading in ("models:", "wheel types:", "friction laws:", "solvers:", "controllers:"):
        assert heading in out.splitlines()
    for name in ("unicycle", "bicycle", "wheeled", "fixed", "steered", "castor", "swedish",
                 "spherical", "dopri5", "tsit5", "kvaerno5", "euler", "rk4", "kanayama",
                 "lqr"):
        assert f"  {name} " in out, name
    code, out, _ = run(capsys, "list", "--json")
    assert code == 0
    data = json.loads(out)
    assert list(data) == ["models", "wheel types", "friction laws", "solvers", "controllers"]
    # each description is the named class's own (one source), and the text lists the same
    from wmrsim.friction import FRICTION_LAWS
    from wmrsim.kinematics.wheels import WHEEL_TYPES
    from wmrsim.models import Unicycle
    from wmrsim.sim.solvers import SOLVERS

    assert data["models"]["unicycle"] == Unicycle.description
    assert data["friction laws"] == {k: c.description for k, c in FRICTION_LAWS.items()}
    assert data["wheel types"] == {k: c.description for k, c in WHEEL_TYPES.items()}
    assert data["solvers"] == {k: s.description for k, s in SOLVERS.items()}
    for cat in data.values():
        for name, desc in cat.items():
            assert f"  {name} " in out_text and desc in out_text


# -- the real console script; no jax for derive and validate of a robot -----------------------
@pytest.mark.slow
def test_console_script_and_no_jax_import(tmp_path):
    exe = Path(sys.executable).with_name("wmrsim")
    if not exe.exists():
        pytest.skip("the wmrsim console script is not installed next to this python")
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    p = subprocess.run([str(exe), "list"], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "models:" in p.stdout and "wheeled" in p.stdout
    code = textwrap.dedent("""
        import sys
        from wmrsim import cli
        assert cli.main(["derive", "scenarios/robots/omni5.toml"]) == 0
        assert cli.main(["validate", "scenarios/robots/omni5.toml",
                         "scenarios/robots/tricycle.toml"]) == 0
        assert cli.main(["validate", "scenarios/robots/tricycle_guide1_table1.toml"]) == 2
        heavy = sorted(m for m in ("jax", "jaxlib", "diffrax", "equinox", "matplotlib")
                       if m in sys.modules)
        assert not heavy, heavy
    """)
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr


# -- killed runs: no process left, the previous results whole --------------------------------
P2_LINE = GUIDE / "p2_omni5_line.toml"   # plots (two before simulating) and an animation


def group_members(pgid: int) -> list[str]:
    """The live (not zombie) processes of process group ``pgid``, read from /proc."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        state, _ppid, pgrp = stat[stat.rindex(")") + 2:].split()[:3]
        if int(pgrp) == pgid and state != "Z":
            found.append(stat[: stat.rindex(")") + 1])
    return found


def tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder``: relative path → bytes."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def p2_result(tmp_path_factory):
    """A complete ``wmrsim run`` of p2_omni5_line (plots, animation): its out folder."""
    out = tmp_path_factory.mktemp("p2-previous") / "out"
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(P2_LINE), "--out",
                        str(out), "-q"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_a_killed_rerun_leaves_no_process_and_the_previous_results_whole(p2_result, tmp_path,
                                                                          sig):
    """``wmrsim run`` killed while its plot workers render into a folder that holds a complete
    previous result: within 2 s no process of its group is left (SIGKILL gives the main
    process no chance to stop its workers), and the previous results are all there, byte for
    byte. SIGTERM is a clean exit (143) that also leaves no unfinished folder behind."""
    import signal
    import time

    out = tmp_path / "out"
    shutil.copytree(p2_result, out)
    name = P2_LINE.stem
    before = tree(out / name)
    assert {"path.png", "poses.png", "animation.gif", "meta.json"} <= set(before)
    proc = subprocess.Popen([sys.executable, "-m", "wmrsim.cli", "run", str(P2_LINE), "--out",
                             str(out), "-q"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        while True:  # until this run has written a plot, and before it has finished
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no plot written in 300 s"
            # the staging folder holds a new plot but not yet the GIF (written last, in about
            # 0.3 s, and whole: the swap cannot have happened), so the kill lands mid-run
            staging = [d for d in out.iterdir() if d.name.startswith(f".{name}.partial-")]
            if any(any(d.glob("*.png")) and not (d / "animation.gif").exists()
                   and not (d / "meta.json").exists() for d in staging):
                break
            time.sleep(0.005)
        assert len(group_members(proc.pid)) >= 2   # the plot workers are running
        os.kill(proc.pid, getattr(signal, sig))
        code = proc.wait(timeout=60)
        t_end = time.monotonic() + 2.0
        while group_members(proc.pid) and time.monotonic() < t_end:
            time.sleep(0.05)
        assert group_members(proc.pid) == []
    finally:
        if proc.poll() is None:
            proc.kill()
        for line in group_members(proc.pid):   # never leave a process behind, even failing
            os.kill(int(line.split()[0]), signal.SIGKILL)
        proc.stderr.close()
    assert tree(out / name) == before
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert visible == [name]
    if sig == "SIGTERM":
        assert code == 143
        assert sorted(p.name for p in out.iterdir()) == [name]   # no staging folder left


def test_the_programs_own_warnings_are_one_line(capsys):
    """The ``wmrsim`` program prints wmrsim's warnings as ``wmrsim: warning: <message>``
    (not Python's file:line and source line), other packages' as Python does."""
    import warnings

    from wmrsim import cli
    from wmrsim.friction import FrictionWarning

    before, seen = warnings.showwarning, []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = lambda message, category, *a, **k: seen.append(category)
            cli._plain_warnings()
            warnings.warn("sigma1 = 200 ≥ 93.33", FrictionWarning, stacklevel=1)
            warnings.warn("from elsewhere", UserWarning, stacklevel=1)
    finally:
        warnings.showwarning = before
    err = capsys.readouterr().err
    assert "wmrsim: warning: sigma1 = 200 ≥ 93.33\n" in err
    assert "FrictionWarning" not in err and "from elsewhere" not in err
    assert seen == [UserWarning]                    # shown as before


def _signal_inside_a_gc_callback(signum: int) -> list:
    """Register a garbage-collection callback that, at the next collection, sends ``signum``
    to this process and runs on long enough for the handler to run inside the callback —
    where Python drops whatever the handler raises ("Exception ignored in …"), as it did with
    JAX's ``_xla_gc_callback``. Returns the list the callback appends to when it fired."""
    import gc
    import signal

    fired: list = []

    def callback(phase, info):
        if phase == "start" and not fired:
            fired.append(signum)
            os.kill(os.getpid(), signum)
            for _ in range(10_000):  # the eval loop runs the Python-level handler here
                pass
            gc.callbacks.remove(callback)

    gc.callbacks.append(callback)
    assert signal.getsignal(signum) is not None
    return fired


@pytest.mark.parametrize(("sig", "code"), [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_dropped_inside_a_gc_callback_still_ends_the_command(capfd, sig, code):
    """The handler's raise is dropped by the collector; the command still exits 128 + signal
    (it used to finish with exit 0), and the dropped exception prints nothing."""
    import gc
    import signal

    seen = []
    before = (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT))

    @cli._sigterm_unwinds
    def command(args):
        fired = _signal_inside_a_gc_callback(getattr(signal, sig))
        gc.collect()
        seen.append(fired)
        return cli.EXIT_OK  # the work went on to its end

    assert command(None) == code
    assert seen == [[getattr(signal, sig)]]       # the signal came, and its raise was dropped
    err = capfd.readouterr().err
    assert "Exception ignored" not in err and "Traceback" not in err
    assert err.strip() == ("wmrsim: error: terminated" if sig == "SIGTERM"
                           else "wmrsim: error: interrupted")
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_a_dropped_sigterm_is_raised_again_at_the_next_checkpoint():
    import gc
    import signal

    from wmrsim import _signals

    after = []

    @cli._sigterm_unwinds
    def command(args):
        _signal_inside_a_gc_callback(signal.SIGTERM)
        gc.collect()
        _signals.checkpoint()   # the next unit of work does not start
        after.append(True)
        return cli.EXIT_OK

    assert command(None) == 143
    assert after == []
    assert _signals.pending() is None   # handled: a later command starts clean


def test_a_sweep_told_to_stop_during_a_collection_writes_nothing_and_exits_143(
        tmp_path, monkeypatch):
    """The regression of issue 26: SIGTERM arriving while a collection's callback runs was
    dropped and the sweep finished with exit 0 (1 in 4 tries). Now the sweep stops at its next
    checkpoint, before its folder is swapped in: exit 143, no output folder, no staging
    folder."""
    import gc
    import signal

    import wmrsim.scenario.sweep_run as SR

    real = SR.run_chunk

    def chunk_with_a_collection(*a, **k):
        _signal_inside_a_gc_callback(signal.SIGTERM)
        gc.collect()
        return real(*a, **k)

    monkeypatch.setattr(SR, "run_chunk", chunk_with_a_collection)
    out = tmp_path / "out"
    sweep = ROOT / "scenarios" / "sweeps" / "unicycle_motion_model.toml"
    code = cli.main(["sweep", str(sweep), "--samples", "4", "--out", str(out), "-q"])
    assert code == 143
    assert not out.exists() or list(out.iterdir()) == []
