"""Fuzzing the loaders with mutated bundled files (hypothesis, derandomized): every mutant is
either refused with an InputError that names the file and the mutated key, or accepted — and
then (a small sample, marked slow) runs with ``wmrsim run`` to exit 0 or 1 without a
traceback. The mutations are those of ``bench/fuzz.py`` (which runs thousands of them)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmrsim.cli import validate_file
from wmrsim.errors import InputError, LayoutError

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("wmrsim_bench_fuzz", ROOT / "bench" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)

BASES = [(p, tomllib.loads(p.read_text(encoding="utf-8"))) for p in fuzz.bundled()]


def _refused(p: Path) -> bool:
    try:
        validate_file(p)
    except InputError:
        return True
    return False


#: Bundled files refused as they are (Guide 1's inconsistent tricycle table, diagnosed).
REFUSED = {p for p, _ in BASES if _refused(p)}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A copy of scenarios/ to write the mutants into, and the special files."""
    import shutil

    d = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(fuzz.SCENARIOS, d / "scenarios")
    return d, fuzz.specials(d / "special")


@st.composite
def mutants(draw):
    """(base file, mutated table, mutated key path, description)."""
    src, data = draw(st.sampled_from(BASES))
    path = draw(st.sampled_from(fuzz.locations(data)))
    kind = draw(st.sampled_from(sorted(set(fuzz.KINDS))))
    value = {"replace": st.sampled_from(fuzz.VALUES),
             "scale": st.sampled_from((-1, -1e6, 1e6, 1e-6, 1e300, 0)),
             "special": st.sampled_from(fuzz.SPECIAL_NAMES),
             "add_key": st.sampled_from(("unknwn_key", "inptus", "x" * 300))}.get(
        kind, st.none())
    return src, data, path, kind, draw(value)


def _write(work, src, mdata, n=[0]):  # noqa: B006 - a counter for unique names
    tree, _ = work
    n[0] += 1
    rel = src.relative_to(fuzz.SCENARIOS)
    f = tree / "scenarios" / rel.parent / f"h{n[0]:05d}_{rel.stem}.toml"
    f.write_text(fuzz.to_toml(mdata), encoding="utf-8")
    return f


def _names_the_key(e: InputError, f: Path, path: tuple, kind: str, src: Path) -> bool:
    """The message names a key of the mutated path — or, where the error is about something
    else by design, some key: a deleted key is reported where it is missed (a missing input,
    a missing table), a layout error is about the whole wheel table, and a file that is refused
    as bundled keeps being refused for its own reason."""
    msg = str(e)[len(str(f)) + 2:]
    if src in REFUSED or isinstance(e, LayoutError):
        return True
    if kind == "delete":
        return bool(e.where) and e.where != str(f)
    return any(str(k) in msg for k in path if not isinstance(k, int))


@settings(max_examples=1000, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(m=mutants())
def test_a_mutant_is_refused_naming_file_and_key_or_accepted(work, m):
    src, data, path, kind, value = m
    mdata, change = fuzz.mutate(data, path, kind, value, work[1])
    f = _write(work, src, mdata)
    try:
        validate_file(f)
    except InputError as e:
        msg = str(e)
        assert msg.startswith(f"{f}: "), (change, msg)
        assert len(msg) < fuzz.MAX_MESSAGE, change
        assert _names_the_key(e, f, path, kind, src), (change, msg)


RUN_SAMPLE = [
    # accepted mutants run end to end: (base, key path, replacement)
    ("examples/unicycle_slalom.toml", ("simulation", "t_end"), 1e-9),
    ("examples/unicycle_slalom.toml", ("output", ), {"fps": 0.1, "max_frames": 2000}),
    ("guide1/p3_line.toml", ("simulation", "rtol"), 0.999),
    ("guide1/p2_omni5_line.toml", ("path", "ts"), 1e-6),
]


@pytest.mark.slow
@pytest.mark.parametrize(("base", "path", "value"), RUN_SAMPLE)
def test_an_accepted_mutant_runs_to_exit_0_or_1(work, tmp_path, base, path, value):
    src = fuzz.SCENARIOS / base
    data = tomllib.loads(src.read_text())
    if path[-1] not in fuzz._get(data, path[:-1]):
        fuzz._get(data, path[:-1])[path[-1]] = {}
    mdata, _ = fuzz.mutate(data, path, "replace", value)
    f = _write(work, src, mdata)
    validate_file(f)  # accepted
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), WMRSIM_CACHE_DIR="off")
    p = subprocess.run([sys.executable, "-m", "wmrsim.cli", "run", str(f), "--out",
                        str(tmp_path), "-q"], capture_output=True, text=True, timeout=300,
                       env=env)
    assert p.returncode in (0, 1), p.stderr[-2000:]
    assert "Traceback" not in p.stderr


# -- [controller] and [fit] tables, fit logs, output folders used as input (issue 26) --------
class _Timeout(BaseException):
    pass


def _within(seconds: float, fn, *args, **kwargs):
    """``fn(*args)`` under a SIGALRM deadline (a hang is a failure, not a stuck suite; a
    blocking ``open`` of a FIFO is interrupted too)."""
    import signal

    def alarm(signum, frame):
        raise _Timeout

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return fn(*args, **kwargs)
    except _Timeout:
        pytest.fail(f"no answer within {seconds:g} s: {fn.__name__}{args}")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


TABLES = ("controller", "fit")
TABLE_BASES = [(p, d) for p, d in BASES if any(t in d for t in TABLES)]


@st.composite
def table_mutants(draw):
    """A mutant of a bundled file with a ``[controller]`` or ``[fit]`` table, changed inside
    that table: values as in :func:`mutants`, plus bounds that used to pass validate and break
    the run (a limit of 1e-300, a 401-digit integer)."""
    src, data = draw(st.sampled_from(TABLE_BASES))
    locs = [p for p in fuzz.locations(data) if p[0] in TABLES]
    path = draw(st.sampled_from(locs))
    kind = draw(st.sampled_from(sorted(set(fuzz.KINDS))))
    value = {"replace": st.sampled_from(fuzz.VALUES + [10**401, -(10**401), 1e-300, 5e-324]),
             "scale": st.sampled_from((-1, 1e-300, 1e300, 0)),
             "special": st.sampled_from(fuzz.SPECIAL_NAMES),
             "add_key": st.sampled_from(("unknwn_key", "x" * 300))}.get(kind, st.none())
    return src, data, path, kind, draw(value)


def _fit_ready(f: Path):
    """What ``wmrsim fit`` checks before fitting: the scenario, its [fit] table, the free
    parameters and the logs (read and checked)."""
    from wmrsim.fit.run import prepare_fit

    return prepare_fit(f)


@settings(max_examples=20, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(m=table_mutants())
def test_a_controller_or_fit_mutant_is_refused_cleanly_or_accepted(work, m):
    """Validating (and, for a [fit] table, preparing the fit: its logs read) ends in an
    InputError naming a file — the scenario, or the log or special file it names — within
    20 s, or in acceptance; never another exception or a hang."""
    src, data, path, kind, value = m
    mdata, change = fuzz.mutate(data, path, kind, value, work[1])
    f = _write(work, src, mdata)
    try:
        _within(20, validate_file, f)
        if "fit" in mdata:
            _within(20, _fit_ready, f)
    except InputError as e:
        msg = str(e)
        assert len(msg) < fuzz.MAX_MESSAGE, change
        named = [str(f), str(work[1]["@folder"]).rsplit("/", 1)[0], str(f.parent), "/dev/"]
        assert any(msg.startswith(n) for n in named), (change, msg)


FIT_SCENARIO = fuzz.SCENARIOS / "fit" / "odometry.toml"
FIT_LOG = (fuzz.SCENARIOS / "fit" / "odometry_cw.csv").read_text(encoding="utf-8")


def _log_mutations() -> dict[str, str | bytes]:
    """Corrupt versions of a bundled fit log (header, cells, rows, encodings, sizes)."""
    lines = FIT_LOG.splitlines(keepends=True)
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    top, header, rows = "".join(lines[:head]), lines[head], lines[head + 1:]

    def cell(v, row=3, col=3):
        r = rows[row].rstrip("\n").split(",")
        r[col] = v
        return top + header + "".join(rows[:row]) + ",".join(r) + "\n" + "".join(rows[row + 1:])

    return {
        "empty": "", "comments only": top, "header only": top + header,
        "one row": top + header + rows[0],
        "no header": top + "".join(rows),
        "a header column missing": top + header.replace(", y [m]", "") + "".join(rows),
        "a header column twice": top + header.rstrip("\n") + ", x [m]\n" + "".join(rows),
        "a cell nan": cell("nan"), "a cell inf": cell("inf"), "a cell 1e308": cell("1e308"),
        "a cell -1e308 time": cell("-1e308", 5, 0), "a cell abc": cell("abc"),
        "a cell empty": cell(""), "a cell with a NUL": cell("1\x00"),
        "a row too short": top + header + rows[0] + "1,2\n" + "".join(rows[2:]),
        "a row too long": top + header + rows[0].rstrip("\n") + ",1,2\n" + "".join(rows[1:]),
        "time going back": top + header + "".join(reversed(rows)),
        "a time repeated": top + header + rows[0] + rows[0] + "".join(rows[1:]),
        "cut mid-row": FIT_LOG[: len(FIT_LOG) // 2],
        "a 300000-character cell": cell("1" * 300_000),
        "CRLF line ends": FIT_LOG.replace("\n", "\r\n"),
        "a byte-order mark": "\ufeff" + FIT_LOG,
        "not UTF-8": FIT_LOG.encode("utf-8")[:500] + b"\xff\xfe" + FIT_LOG.encode()[500:],
        "binary": bytes(range(256)) * 8,
    }


LOG_MUTATIONS = _log_mutations()


@pytest.mark.parametrize("case", list(LOG_MUTATIONS))
def test_a_corrupt_fit_log_is_refused_naming_it_or_read(tmp_path, case):
    """A fit log broken in one way: an InputError that names the log (never quoting more than
    a few characters of it), or a log that is read; never another exception or a hang."""
    from wmrsim.fit.run import prepare_fit

    body = LOG_MUTATIONS[case]
    log = tmp_path / "log.csv"
    (log.write_bytes if isinstance(body, bytes) else log.write_text)(body)
    try:
        _within(20, prepare_fit, FIT_SCENARIO, [log])
    except InputError as e:
        msg = str(e)
        assert str(log) in msg, msg
        assert len(msg) < fuzz.MAX_MESSAGE
        assert "1" * 100 not in msg   # no long quote of the file's content


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A small run's output folder (a unicycle, 1 s, no plots): the original of the corrupted
    folders given to view and export."""
    from wmrsim._float64 import float64
    from wmrsim.scenario.load import load_scenario
    from wmrsim.scenario.run import run_scenario

    d = tmp_path_factory.mktemp("fuzz-folder")
    f = d / "u.toml"
    f.write_text('name = "u_fuzz"\nmodel = "unicycle"\n[inputs]\nv = 0.5\nomega = 0.3\n'
                 '[simulation]\nt_end = 1\ndt_out = 0.1\n[output]\nplots = []\n'
                 'animation = false\n')
    with float64():
        return run_scenario(load_scenario(f), d / "out").folder


def _meta_with(**kw):
    import json

    def change(d: Path):
        meta = json.loads((d / "meta.json").read_text())
        meta.update(kw)
        (d / "meta.json").write_text(json.dumps(meta))
    return change


def _write_in(name: str, text: str | bytes):
    def change(d: Path):
        p = d / name
        (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return change


def _replace_by(name: str, how: str):
    def change(d: Path):
        p = d / name
        p.unlink()
        if how == "folder":
            p.mkdir()
        elif how == "fifo":
            os.mkfifo(p)
        elif how == "zero":
            p.symlink_to("/dev/zero")
    return change


def _csv_rows(fn):
    def change(d: Path):
        lines = (d / "trajectory.csv").read_text().splitlines(keepends=True)
        (d / "trajectory.csv").write_text(lines[0] + "".join(fn(lines[1:])))
    return change


def _x_is(v: str):
    return _csv_rows(lambda rows: [r.split(",")[0] + f",{v}," + r.split(",", 2)[2]
                                   for r in rows])


#: A run folder corrupted in one way → whether view and export must refuse it (True) or may
#: also take it (False).
FOLDER_CASES = {
    "meta.json not JSON": (_write_in("meta.json", "{"), True),
    "meta.json not UTF-8": (_write_in("meta.json", b"\xff\xfe\x00"), True),
    "meta.json missing": (lambda d: (d / "meta.json").unlink(), True),
    "meta.json a folder": (_replace_by("meta.json", "folder"), True),
    "meta.json a FIFO": (_replace_by("meta.json", "fifo"), True),
    "meta.json model a table": (_meta_with(model={"a": 1}), False),
    "meta.json params a string": (_meta_with(params="x"), False),
    "meta.json t_span wrong": (_meta_with(t_span=[1e308, "a"]), False),
    "trajectory.csv x = 1e308": (_x_is("1e308"), False),
    "trajectory.csv a word": (_csv_rows(lambda rows: ["abc," + rows[0]] + rows[1:]), True),
    "trajectory.csv cut": (_csv_rows(lambda rows: rows[: len(rows) // 2]
                                     + [rows[len(rows) // 2][:5]]), False),
    "trajectory.csv header only": (_csv_rows(lambda rows: []), False),
    "trajectory.csv empty": (_write_in("trajectory.csv", ""), True),
    "trajectory.csv missing": (lambda d: (d / "trajectory.csv").unlink(), True),
    "trajectory.csv other header": (_write_in("trajectory.csv", "a,b,c\n1,2,3\n"), True),
    "trajectory.csv a FIFO": (_replace_by("trajectory.csv", "fifo"), True),
    "trajectory.csv /dev/zero": (_replace_by("trajectory.csv", "zero"), True),
    "meta.json nested 100000 deep": (_write_in("meta.json", "[" * 100_000 + "]" * 100_000),
                                     True),
    "meta.json scenario a list": (_meta_with(scenario=[1]), False),
    "meta.json a list": (_write_in("meta.json", "[]"), True),
    "meta.json columns a number": (_meta_with(columns=5), True),
    "trajectory.csv a 300000-character cell": (_csv_rows(lambda rows: ["1" * 300_000 + "\n"]
                                                          + rows), True),
}

#: The cases also given to the NetCDF exporter (it shares the run-folder reader with MCAP).
NETCDF_CASES = {"meta.json not JSON", "trajectory.csv x = 1e308", "trajectory.csv cut",
                "trajectory.csv header only", "trajectory.csv a FIFO"}


def _view(d: Path, out: Path):
    from wmrsim.scenario.viewer import view_folder

    return view_folder(d, out / "viewer.html")


def _export(to: str):
    def run(d: Path, out: Path):
        from wmrsim.export import export_folder

        return export_folder(d, to, out / f"export.{to}")
    run.__name__ = f"export_{to}"
    return run


READERS = {"view": _view, "mcap": _export("mcap"), "netcdf": _export("netcdf")}


@pytest.mark.parametrize("reader", list(READERS))
@pytest.mark.parametrize("case", list(FOLDER_CASES))
def test_a_corrupted_output_folder_is_refused_or_read_by_view_and_export(
        run_folder, tmp_path, case, reader):
    """``wmrsim view`` and ``wmrsim export`` on a run folder corrupted in one way: an
    InputError naming the folder or its file (where the case must be refused), or a page or
    file written; never another exception or a hang."""
    import shutil

    from wmrsim._float64 import float64

    pytest.importorskip({"view": "plotly", "mcap": "mcap", "netcdf": "h5netcdf"}[reader])
    change, must_refuse = FOLDER_CASES[case]
    if reader == "netcdf" and case not in NETCDF_CASES:
        pytest.skip("a case the other readers cover (each netcdf export costs more)")
    d = tmp_path / "u_fuzz"
    shutil.copytree(run_folder, d)
    change(d)
    try:
        with float64():
            _within(20, READERS[reader], d, tmp_path)
    except InputError as e:
        assert str(e).startswith(str(d)), str(e)
        assert len(str(e)) < fuzz.MAX_MESSAGE
    else:
        assert not must_refuse, f"{case}: accepted by {reader}"
