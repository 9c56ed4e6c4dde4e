"""Bad input is a clean InputError naming the file and the key — never a traceback, a hang or
an unbounded allocation: one reproducer per case found by fuzzing the bundled files
(docs/scenarios.md, "Limits")."""

from __future__ import annotations

import os
import re
import shutil
import threading
from pathlib import Path

import pytest

from wmrsim.cli import main, validate_file
from wmrsim.errors import InputError, shown
from wmrsim.scenario.files import find_scenarios, is_robot_file, is_sweep_file, read_toml
from wmrsim.scenario.load import load_scenario, scenario_from_dict
from wmrsim.scenario.sweep import load_sweep, with_overrides

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """A copy of the bundled scenarios (mutants are written next to their originals)."""
    d = tmp_path_factory.mktemp("limits") / "scenarios"
    shutil.copytree(SCENARIOS, d)
    return d


def mutant(tree: Path, base: str, old: str | None, new: str, name: str) -> Path:
    """``base`` with ``old`` replaced by ``new`` (or ``new`` appended), as ``name``.toml."""
    text = (tree / base).read_text()
    if old is None:
        text += new
    else:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    f = (tree / base).parent / f"{name}.toml"
    f.write_text(text)
    return f


LINE = "guide1/p2_omni5_line.toml"
SLALOM = "examples/unicycle_slalom.toml"
JACK = "guide1/p3_reverse_jackknife.toml"
SWEEP = "sweeps/unicycle_motion_model.toml"
TRAILER_LOOP = "control/p3_reverse_circle.toml"
KANAYAMA = "control/unicycle_circle_kanayama.toml"
WHEELS = "control/agv_wheel_table_kanayama.toml"

CASES = {
    # name: (base file, old text, new text, key named, fragment of the message)
    "path type a table": (LINE, 'type = "line"', "type = { a = 1 }", "path.type",
                          "expected one of line, circle, polyline"),
    "path type a list": (LINE, 'type = "line"', "type = [1]", "path.type", "expected one of"),
    "path n past int64": (LINE, "n = 20", "n = 9223372036854775808", "path.n",
                          "at most 100000 points"),
    "path n a float of 3e6": (LINE, "n = 20", "n = 3e6", "path.n", "integer number of points"),
    "path n of 3 000 000": (LINE, "n = 20", "n = 3000000", "path.n", "at most 100000 points"),
    "path spacing 1e-9": (LINE, "n = 20", "spacing = 1e-9", "path.spacing",
                          "2e+09 points; a path has at most 100000"),
    "path ts 1e-300": (LINE, "ts = 0.5", "ts = 1e-300", "path.ts", "at least 1e-06 s"),
    "dt_out 1e-9": (LINE, "dt_out = 0.05", "dt_out = 1e-9", "simulation.dt_out",
                    "exceed 20000000 numbers"),
    "rtol 10": (LINE, "rtol = 1e-9", "rtol = 10", "simulation.rtol", "in (0, 1)"),
    "atol 1": (LINE, "atol = 1e-12", "atol = 1", "simulation.atol", "in (0, 1)"),
    "t_end 1e300": (SLALOM, "t_end = 10", "t_end = 1e300", "simulation.t_end",
                    "within ±1e+09 s"),
    "euler with dt 1e-9": (SLALOM, "t_end = 10", 't_end = 10\nsolver = "euler"\ndt = 1e-9',
                           "simulation.dt", "needs 10000000000 steps, more than max_steps = "
                           "100000"),
    "euler needing more than max_steps": (
        SLALOM, "t_end = 10", 't_end = 10\nsolver = "euler"\ndt = 5e-5', "simulation.dt",
        "needs 200000 steps"),
    "max_steps 2**64": (SLALOM, "t_end = 10", "t_end = 10\nmax_steps = 18446744073709551616",
                        "simulation.max_steps", "from 1 to 10000000"),
    "a 300-character name": (SLALOM, 'name = "unicycle_slalom"', f'name = "{"a" * 300}"', "name",
                             "300 bytes long; a folder name of at most 200 bytes"),
    "fps 1e-300": (SLALOM, None, "\n[output]\nfps = 1e-300\n", "output.fps", "0.1 to 100"),
    "max_frames 10**9": (SLALOM, None, "\n[output]\nmax_frames = 1000000000\n",
                         "output.max_frames", "from 2 to 2000"),
    "a plot named by a table": (SLALOM, None, "\n[output]\nplots = [{ a = 1 }]\n",
                                "output.plots", "expected plot names"),
    "solver a table": (SLALOM, "t_end = 10", "t_end = 10\nsolver = { a = 1 }",
                       "simulation.solver", "a solver name"),
    "a chain past the jackknife limit": (JACK, "theta_0 = 0.02", "theta_0 = 2.0", "initial",
                                         "outside the model's limits (jackknife)"),
    "a chain at the jackknife limit": (JACK, "theta_0 = 0.02", 'theta_0 = "-pi/2"', "initial",
                                       "outside the model's limits"),
    "an initial position past the blow-up bound": (
        JACK, "theta_0 = 0.02", "theta_0 = 0.02\nx_2 = -9223372036854775808", "initial.x_2",
        "expected |x_2| < 1e+12"),
    "N of 10**6 trailers": (JACK, 'jackknife_limit = "pi/2"',
                            'jackknife_limit = "pi/2"\nN = 1000000', "options.N",
                            "from 0 to 1000"),
    "a deep table": (SLALOM, "\nv = 0.5", "\nv = " + "[" * 3000 + "]" * 3000, "",
                     "nested more than 16"),
    "a table 30 deep": (SLALOM, "\nv = 0.5", "\nv = " + "[" * 30 + "]" * 30, "inputs.v",
                        "nested more than 16"),
    "an integer of 5000 digits": (SLALOM, "\nv = 0.5", "\nv = " + "9" * 5000, "",
                                  "integer string conversion"),
    "sweep seed 2**64": (SWEEP, "seed = 0", "seed = 18446744073709551616", "sweep.seed",
                         "≤ 4294967295"),
    "sweep samples 10**12": (SWEEP, "samples = 5000", "samples = 1000000000000",
                             "sweep.samples", "≤ 1000000"),
    "sweep noise dt 1e-9": (SWEEP, "dt = 0.1 } }\nomega", "dt = 1e-9 } }\nomega",
                            "sweep.inputs.v.noise.dt", "draws per robot; at most 10000"),
    # validate ⇒ run (issue 26): magnitudes that passed validate and broke the run's report
    "a limit of 1e-300 on a trailer loop": (TRAILER_LOOP, "omega_0 = 1.5", "omega_0 = 1e-300",
                                            "controller.limits.omega_0",
                                            "expected a bound of magnitude 1e-09 to 1e+09"),
    "a limit of 1e300": (TRAILER_LOOP, "omega_0 = 1.5", "omega_0 = 1e300",
                         "controller.limits.omega_0", "magnitude 1e-09 to 1e+09"),
    "a [min, max] limit ending at 1e-300": (
        KANAYAMA, "v = [-1, 1]", "v = [0, 1e-300]", "controller.limits.v[1]",
        "magnitude 1e-09 to 1e+09 (or 0)"),
    "a rate limit of 1e-300": (KANAYAMA, "limits = { v = [-1, 1], omega = 2 }",
                               "limits = { v = [-1, 1], omega = 2 }\nrate = 20\n"
                               "rate_limits = { v = 1e-300 }",
                               "controller.rate_limits.v", "magnitude 1e-09 to 1e+09"),
    "a 401-digit integer in an LQR's Q": (TRAILER_LOOP, "Q = [1, 1, 1, 1]",
                                          f"Q = [1, 1, 1, {'1' * 401}]",
                                          "controller.options.Q[3]",
                                          "an integer beyond the range of a float"),
    "a 401-digit integer in an LQR's R": (TRAILER_LOOP, "R = 1 }", f"R = {'9' * 401} }}",
                                          "controller.options.R", "beyond the range of a float"),
    "a reference centre at 1e308": (KANAYAMA, "center = [0, 0]", "center = [1e308, 0]",
                                    "controller.reference.center[0]",
                                    "a magnitude of at most 1e+09 m"),
    "a reference radius of 1e300": (KANAYAMA, "radius = 2", "radius = 1e300",
                                    "controller.reference.radius", "at most 1e+09 m"),
    "path start at -1e308": (LINE, "start = [0, 0]", "start = [0, -1e308]", "path.start[1]",
                             "a magnitude of at most 1e+09 m"),
    "a path spin of 1e300 rad": (LINE, 'heading = { spin = [0, "2*pi"] }',
                                 'heading = { spin = [0, 1e300] }', "path.heading.spin[1]",
                                 "at most 1e+06 rad"),
    "a sweep's uniform over ±1e308": (
        SWEEP, "v = { noise = { std = 0.1, per = \"sample\", dt = 0.1 } }",
        "v = { dist = \"uniform\", low = -1e308, high = 1e308 }", "sweep.inputs.v.",
        "a magnitude of at most 1e+12"),
    "a sweep noise std of 1e300": (SWEEP, "v = { noise = { std = 0.1,",
                                   "v = { noise = { std = 1e300,", "sweep.inputs.v.noise.std",
                                   "at most 1e+12"),
    "sweep chunk too large": (SWEEP, "samples = 5000", "samples = 1000000\nchunk = 1000000",
                              "sweep.chunk", "exceeds 100000000 numbers"),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_value_is_an_input_error_naming_file_and_key(tree, case):
    base, old, new, key, fragment = CASES[case]
    f = mutant(tree, base, old, new, re.sub(r"\W+", "_", case))
    loader = load_sweep if "sweep" in base else load_scenario
    with pytest.raises(InputError) as e:
        loader(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: {key}"), msg
    assert fragment in msg
    assert len(msg) < 2000


def test_huge_lists_give_short_messages():
    # a million trailers: the message lists a few values and says how many
    data = {"model": "trailers", "params": {"L": [0.66] * 1_000_000},
            "inputs": {"omega_0": 0, "v_0": 1}, "simulation": {"t_end": 1}}
    with pytest.raises(InputError, match=r"^params\.L: 1000000 values; at most 1000") as e:
        scenario_from_dict(data)
    assert len(str(e.value)) < 200
    data = {"model": "unicycle", "inputs": {"v": [0.0] * 1_000_000, "omega": "y" * 200_000},
            "simulation": {"t_end": 1}}
    with pytest.raises(InputError) as e:
        scenario_from_dict(data)
    assert len(str(e.value)) < 2000 and "inputs.v" in str(e.value)
    data["inputs"] = {"v": {"table": [[i, 1] for i in range(100_001)]}, "omega": 0}
    with pytest.raises(InputError, match=r"^inputs\.v\.table: 100001 rows; a table has at most "
                       r"100000"):
        scenario_from_dict(data)


def test_input_error_cuts_long_messages_and_shown_is_short():
    e = InputError("got " + "x" * 100_000, "k" * 10_000)
    assert len(str(e)) < 2000 and "characters left out" in str(e)
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    assert len(shown(deep)) < 100 and len(shown("z" * 10**6)) < 300


def _finishes(fn, seconds=10.0):
    """``fn()`` run in a thread that must finish within ``seconds`` (its exception re-raised)."""
    out = {}

    def target():
        try:
            out["v"] = fn()
        except BaseException as e:  # noqa: BLE001 - handed to the caller
            out["e"] = e

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(seconds)
    assert not th.is_alive(), "blocked"
    if "e" in out:
        raise out["e"]
    return out.get("v")


def test_special_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for f in (fifo, Path("/dev/zero")):
        assert _finishes(lambda f=f: is_sweep_file(f)) is False
        assert _finishes(lambda f=f: is_robot_file(f)) is False
        with pytest.raises(InputError, match=r"is not a regular file \(a device, FIFO or "):
            _finishes(lambda f=f: read_toml(f))
    assert _finishes(lambda: find_scenarios([tmp_path])) == [fifo]
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(InputError, match=r"dir\.toml: is a folder"):
        read_toml(tmp_path / "dir.toml")
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(17 * 2**20)
    with pytest.raises(InputError, match=r"big\.toml: is 17825792 bytes; files over"):
        read_toml(big)


@pytest.mark.parametrize(("robot", "fragment"), [
    ("/dev/zero", "is not a regular file"),
    ("fifo.toml", "is not a regular file"),
    ("deep.toml", "nested more than 16"),
])
def test_a_robot_path_to_a_special_file_is_refused(tree, tmp_path, robot, fragment):
    if robot == "fifo.toml":
        os.mkfifo(tmp_path / robot)
    elif robot == "deep.toml":
        (tmp_path / robot).write_text("wheels = " + "[" * 40 + "]" * 40 + "\n")
    target = robot if robot.startswith("/") else str(tmp_path / robot)
    f = mutant(tree, LINE, 'robot = "../robots/omni5.toml"', f'robot = "{target}"',
               "robot_" + robot.replace("/", "_").replace(".", "_"))
    with pytest.raises(InputError) as e:
        _finishes(lambda: load_scenario(f))
    assert str(e.value).startswith(f"{f}: robot = ") and fragment in str(e.value)


@pytest.mark.parametrize(("text", "where", "fragment"), [
    ("x,y,theta\n" + "1" * 200_000 + ",0,0\n1,0,0\n", "line 2", "not a CSV row"),
    ("t,x,y,theta\n0,0,0,0\n1,1\x00,0,0\n", "line 3, column 2 (x)", "is not a finite number"),
    ("t,x,y,theta\n" + "".join(f"{i},0,0,0\n" for i in range(101_500)), "", "at most 100000"),
])
def test_bad_path_csv_is_an_input_error(tree, text, where, fragment):
    csv = tree / "guide1" / f"bad_{len(text)}.csv"
    csv.write_text(text)
    f = mutant(tree, LINE, None, "", f"csv_{len(text)}")
    data = f.read_text()
    start = data.index("[path]")
    end = data.index("[simulation]")
    f.write_text(data[:start] + f'[path]\nfile = "{csv.name}"\n' + ("ts = 0.5\n" if
                 text.startswith("x") else "") + "\n" + data[end:])
    with pytest.raises(InputError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: path.file = ") and where in msg and fragment in msg


def test_command_line_overrides_of_a_sweep_are_bounded():
    scn, spec = load_sweep(SCENARIOS / SWEEP)
    with pytest.raises(InputError, match=r"^--samples: samples = 2000000; expected 1 to"):
        with_overrides(scn, spec, samples=2_000_000)
    with pytest.raises(InputError, match=r"^--seed: seed = 18446744073709551616; expected an "):
        with_overrides(scn, spec, seed=2**64)
    assert with_overrides(scn, spec, samples=10, seed=3).samples == 10


def test_validate_names_the_robot_file_in_every_message(tmp_path, capsys):
    robot = tmp_path / "r.toml"
    text = (SCENARIOS / "robots" / "omni5.toml").read_text().replace('alpha = "8*pi/5"',
                                                                       'alpha = "8*p"')
    assert text != (SCENARIOS / "robots" / "omni5.toml").read_text()
    robot.write_text(text)
    with pytest.raises(InputError) as e:
        validate_file(robot)
    assert str(e.value).startswith(f"{robot}: ")
    assert main(["validate", str(robot)]) == 2
    assert f"wmrsim: error: {robot}: " in capsys.readouterr().err


def test_an_unreadable_file_is_an_input_error(tmp_path, monkeypatch):
    f = tmp_path / "s.toml"
    f.write_text('model = "unicycle"\n')

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "open", denied)
    with pytest.raises(InputError, match=r"s\.toml: cannot read: Permission denied"):
        read_toml(f)
