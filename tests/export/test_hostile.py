"""Exports and ``view`` on hostile ground (issue 26): symbolic links, leftovers of killed exports,
existing files in the way, a full disk, and corrupted output folders given as input.

Each export goes through :func:`wmrsim.export._atomic.atomic_path`; these tests drive the
writers directly on small closed-form trajectories (tests/export/conftest.py) or the command
line in-process (``main(argv)``): no simulation.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmrsim._files import write_json
from wmrsim.cli import main
from wmrsim.errors import InputError, WriteError

pytest.importorskip("mcap")
pytest.importorskip("rosbags")
pytest.importorskip("h5netcdf")

from wmrsim.export import to_mcap, to_netcdf, to_rosbag2  # noqa: E402
from wmrsim.export.mcap_file import MCAP_MAGIC  # noqa: E402


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def run_folder(tmp_path: Path, traj) -> Path:
    f = tmp_path / "run"
    f.mkdir()
    traj.to_csv(f / "trajectory.csv")
    s = traj.summary()
    write_json(f / "meta.json", {"model": traj.model, "params": traj.params,
                                 "status": traj.status, "message": traj.message,
                                 "columns": s["columns"], "column_groups": s["column_groups"]})
    return f


def cli(capsys, *argv):
    rc = main(list(map(str, argv)))
    out = capsys.readouterr()
    return rc, out.out, out.err


WRITERS = {"mcap": (to_mcap, "x.mcap", False), "netcdf": (to_netcdf, "x.nc", False),
           "rosbag2": (to_rosbag2, "bag", True)}


def victim(tmp_path) -> Path:
    v = tmp_path / "victim"
    v.mkdir()
    (v / "thesis.tex").write_text("years of work")
    (v / "metadata.yaml").write_text("not a bag, but it says so")
    return v


def contents(p: Path) -> dict:
    return {q.name: q.read_bytes() for q in sorted(p.iterdir())}


# -- symbolic links --------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", WRITERS)
def test_a_target_that_is_a_symbolic_link_is_refused(tmp_path, bicycle, fmt):
    """``--out`` naming a link (to a file, to a folder — even one that looks like a bag): the
    export is refused naming it; the link and what it points to are as they were."""
    write, name, _ = WRITERS[fmt]
    v = victim(tmp_path)
    before = contents(v)
    for target in (v / "thesis.tex", v):
        link = tmp_path / name
        link.symlink_to(target)
        with pytest.raises(InputError, match=rf"{name}: is a symbolic link"):
            write(bicycle, link)
        assert os.readlink(link) == str(target)
        link.unlink()
    assert contents(v) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["victim"]


@pytest.mark.parametrize("fmt", WRITERS)
def test_leftovers_of_killed_exports_are_cleaned_up_and_links_removed_as_links(tmp_path,
                                                                              bicycle, fmt):
    """What a SIGKILL left (the temporary file or folder, a folder target's ``old`` entry, with
    the pid of the dead export in the name) goes with the next export to that target; a live
    export's temporary file stays; a link of that pattern is removed as a link, its target
    untouched; other hidden files are not touched."""
    write, name, folder = WRITERS[fmt]
    v = victim(tmp_path)
    before = contents(v)
    dead = dead_pid()
    killed = tmp_path / f".{name}.{dead}-k1ll3d.tmp"
    (killed.mkdir() if folder else killed.write_bytes(b"half"))
    old = tmp_path / f".{name}.old-{dead}-0f0f0f.tmp"
    old.mkdir()
    (old / "metadata.yaml").write_text("a previous bag")
    live = tmp_path / f".{name}.{os.getppid()}-l1ve.tmp"
    live.write_bytes(b"still being written")
    link = tmp_path / f".{name}.{dead}-l1nk.tmp"
    link.symlink_to(v, target_is_directory=True)
    other = tmp_path / f".other.{dead}-abc.tmp"
    other.write_bytes(b"not ours")
    write(bicycle, tmp_path / name)
    assert contents(v) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [name, live.name, other.name, "victim"])


def test_an_old_bag_whose_swap_was_cut_short_is_put_back_first(tmp_path, bicycle):
    """Killed between the two renames of a folder swap: the bag is missing and the previous
    one is in the ``old`` entry. The next export puts it back first, then replaces it."""
    old = tmp_path / f".bag.old-{dead_pid()}-0f0f0f.tmp"
    to_rosbag2(bicycle, old)
    to_rosbag2(bicycle, tmp_path / "bag")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


# -- what is in the way ----------------------------------------------------------------------
@pytest.mark.parametrize("fmt", WRITERS)
def test_only_an_earlier_export_of_the_format_is_replaced(tmp_path, bicycle, fmt):
    """The one rule for an existing ``--out``: replaced when it is an earlier export of the
    same format (its magic bytes or marker file; an empty file), refused otherwise — a file
    of other content, a file of another format, a folder where a file goes or the reverse."""
    write, name, folder = WRITERS[fmt]
    target = tmp_path / name
    write(bicycle, target)               # an earlier export: replaced
    write(bicycle, target)
    assert target.is_dir() == folder
    other = tmp_path / "other"
    if folder:
        other.mkdir()
        (other / "meta.json").write_text("{}")          # a run folder, not a bag
    else:
        other.write_text("t,x\n0,1\n")                  # e.g. someone's CSV
    before = other.read_bytes() if not folder else contents(other)
    with pytest.raises(InputError, match="not an earlier export"):
        write(bicycle, other)
    assert (other.read_bytes() if not folder else contents(other)) == before
    wrong = tmp_path / "wrong"
    (wrong.write_bytes(b"\x00" * 4) if folder else wrong.mkdir())
    with pytest.raises(InputError, match="in the way"):
        write(bicycle, wrong)
    if not folder:
        empty = tmp_path / "empty"
        empty.write_bytes(b"")
        write(bicycle, empty)
        assert empty.stat().st_size > 0
        foreign = tmp_path / "foreign"       # a file of the other file format
        foreign.write_bytes((b"\x89HDF\r\n\x1a\n" if fmt == "mcap" else MCAP_MAGIC) + b"x")
        with pytest.raises(InputError, match="not an earlier export"):
            write(bicycle, foreign)


def test_cli_refuses_to_overwrite_a_file_of_another_kind(tmp_path, capsys, bicycle):
    """``wmrsim export --out scenario.toml``: exit 2, the file untouched, whatever the format."""
    f = run_folder(tmp_path, bicycle)
    toml = tmp_path / "scenario.toml"
    toml.write_text('name = "mine"\n')
    for fmt in ("mcap", "netcdf", "rosbag2"):
        rc, _, err = cli(capsys, "export", f, "--to", fmt, "--out", toml)
        assert rc == 2 and "in the way" in err and str(toml) in err, err
    assert toml.read_text() == 'name = "mine"\n'


# -- a full disk -----------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", WRITERS)
def test_a_full_disk_keeps_the_previous_export_and_leaves_no_temporary(tmp_path, bicycle,
                                                                       monkeypatch, fmt):
    """ENOSPC from the final rename (after the writer filled the temporary path): a WriteError
    naming the target, the earlier export byte for byte, nothing hidden left."""
    import wmrsim.export._atomic as A

    write, name, folder = WRITERS[fmt]
    target = tmp_path / name
    write(bicycle, target)
    before = contents(target) if folder else target.read_bytes()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(A.os, "rename" if folder else "replace", full)
    with pytest.raises(WriteError, match=rf"{name}: cannot write the results: No space left"):
        write(bicycle, target)
    monkeypatch.undo()
    assert (contents(target) if folder else target.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_a_full_disk_during_export_is_exit_1(tmp_path, capsys, bicycle, monkeypatch):
    import wmrsim.export._atomic as A

    f = run_folder(tmp_path, bicycle)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(A.os, "replace", full)
    rc, _, err = cli(capsys, "export", f, "--to", "mcap")
    assert rc == 1 and "No space left on device" in err and "trajectory.mcap" in err
    assert sorted(p.name for p in f.iterdir()) == ["meta.json", "trajectory.csv"]


# -- one rule for times ----------------------------------------------------------------------
@pytest.mark.parametrize("fmt", WRITERS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0])
def test_every_format_refuses_a_time_that_is_not_finite(tmp_path, make_bicycle, fmt, bad):
    """NaN, inf or a negative time at sample 3: every exporter refuses it naming the column
    and the sample; nothing is written."""
    import dataclasses

    write, name, _ = WRITERS[fmt]
    tr = make_bicycle(n=8)
    t = tr.t.copy()
    t[3] = bad
    with pytest.raises(InputError, match=r"column t: sample 3: t = "):
        write(dataclasses.replace(tr, t=t), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_non_finite_values_are_the_formats_missing_value(tmp_path, make_bicycle):
    """A value that is not finite (a failed run's blow-up) is data: null in MCAP JSON, NaN in
    NetCDF; a sample whose pose is not finite is left out of the frames and counted."""
    import dataclasses

    import xarray as xr
    from mcap.reader import make_reader

    tr = make_bicycle(n=6)
    x = tr.x.copy()
    x[2, 0] = np.nan
    tr = dataclasses.replace(tr, x=x)
    rep = to_mcap(tr, tmp_path / "a.mcap")
    assert rep["skipped"] == {"/tf": 1}
    with open(tmp_path / "a.mcap", "rb") as fh:
        states = [json.loads(m.data) for _, c, m in make_reader(fh).iter_messages()
                  if c.topic == "/states"]
    assert [s["x"] is None for s in states] == [False, False, True, False, False, False]
    to_netcdf(tr, tmp_path / "a.nc")
    with xr.open_dataset(tmp_path / "a.nc", engine="h5netcdf") as ds:
        assert np.isnan(ds["x"].values[2]) and np.isfinite(ds["x"].values[[0, 1, 3]]).all()


# -- corrupted output folders as input -------------------------------------------------------
def _meta(f):
    return json.loads((f / "meta.json").read_text())


def _rows(f, edit):
    lines = (f / "trajectory.csv").read_text().splitlines()
    (f / "trajectory.csv").write_text("\n".join(edit(lines)) + "\n")


SECRET = "AWS_SECRET_ACCESS_KEY=wJalrXUtnFEMI/K7MDENG/bPxRfiCYEXAMPLEKEY"

CORRUPT = {
    "meta nested 100000 deep": (lambda f: (f / "meta.json").write_text(
        "[" * 100_000 + "]" * 100_000), "meta.json: nested too deeply"),
    "meta a list": (lambda f: (f / "meta.json").write_text("[1, 2]"),
                    "meta.json: a JSON list; expected an object"),
    "meta a string": (lambda f: (f / "meta.json").write_text('"run"'),
                      "meta.json: a JSON str; expected an object"),
    "meta not JSON": (lambda f: (f / "meta.json").write_text("{" + SECRET),
                      "meta.json: not valid JSON"),
    "columns a list": (lambda f: write_json(f / "meta.json", {**_meta(f), "columns": ["x"]}),
                       "meta.json: columns"),
    "a unit of the wrong type": (lambda f: write_json(f / "meta.json", {
        **_meta(f), "columns": {**_meta(f)["columns"], "x": {"u": 1}}}),
        "meta.json: columns.x: .*expected a unit"),
    "groups of numbers": (lambda f: write_json(f / "meta.json", {
        **_meta(f), "column_groups": {"states": [1], "inputs": [], "derived": []}}),
        "column_groups.states"),
    "scenario of the wrong type": (lambda f: write_json(f / "meta.json", {
        **_meta(f), "scenario": {"source": 5, "file": []}, "events": 5, "params": [1]}),
        None),
    "a secret instead of a number": (lambda f: _rows(f, lambda L: L[:3] + [
        SECRET.replace("=", "") + L[3][L[3].index(","):]] + L[4:]),
        r"trajectory.csv: line 4, column 't': 'AWS_SECRET_ACCESS_KE'… is not a number"),
    "1e308 everywhere": (lambda f: _rows(f, lambda L: L[:1] + [",".join(
        v if j == 0 else "1e308" for j, v in enumerate(r.split(","))) for r in L[1:]]), None),
    "t past the format": (lambda f: _rows(f, lambda L: L[:1] + [",".join(
        "1e308" if j == 0 else v for j, v in enumerate(r.split(","))) for r in L[1:]]),
        "column t: sample 0: t = 1e[+]308 s, past the largest time"),
    "a NaN time": (lambda f: _rows(f, lambda L: L[:2] + ["nan" + L[2][L[2].index(","):]]
                                   + L[3:]), "trajectory.csv: line 3: t = nan"),
    "times going back": (lambda f: _rows(f, lambda L: L[:1] + L[1:][::-1]),
                         "trajectory.csv: line 3: .*times must not decrease"),
    "a short row": (lambda f: _rows(f, lambda L: L[:3] + ["1,2"] + L[3:]),
                    "trajectory.csv: line 4: 2 values; the header has"),
    "not UTF-8": (lambda f: (f / "trajectory.csv").write_bytes(b"\xff\xfe" * 50),
                  "trajectory.csv: cannot read: not UTF-8"),
    "trajectory.csv missing": (lambda f: (f / "trajectory.csv").unlink(),
                               "neither|missing trajectory.csv"),
    "trajectory.csv a link to a secret": (lambda f: ((f / "trajectory.csv").unlink(), (
        f / "trajectory.csv").symlink_to(f.parent / "secret.txt")), "is a symbolic link"),
    "meta.json a FIFO": (lambda f: ((f / "meta.json").unlink(), os.mkfifo(f / "meta.json")),
                         "meta.json: not a plain file"),
}


@pytest.mark.parametrize("case", CORRUPT)
def test_a_corrupted_run_folder_is_a_clear_error_never_a_traceback(tmp_path, capsys,
                                                                   make_bicycle, case):
    """Each corruption given to ``view`` and to ``export`` (mcap, netcdf, rosbag2): exit 2 with
    one line naming the file and what is wrong (exit 0 where the folder is still readable:
    values of 1e308 are data), never a traceback, never a hang (a FIFO is not opened); no
    message quotes more than 20 characters of what the file holds."""
    pytest.importorskip("plotly")
    (tmp_path / "secret.txt").write_text(SECRET + "\n")
    f = run_folder(tmp_path, make_bicycle(n=6))
    corrupt, match = CORRUPT[case]
    corrupt(f)
    for argv in (["view", f, "-o", tmp_path / "v.html"],
                 *(["export", f, "--to", fmt, "--out", tmp_path / f"e.{fmt}"]
                   for fmt in ("mcap", "netcdf", "rosbag2"))):
        rc, out, err = cli(capsys, *argv, "-q")
        assert "Traceback" not in err and SECRET[:21] not in err + out, err
        if match is None or (case == "t past the format" and ("netcdf" in argv
                                                              or argv[0] == "view")):
            assert rc == 0, (argv, err)
        else:
            assert rc == 2, (argv, err)
            import re

            assert re.search(match, err), (argv, err)
            assert err.count("\n") == 1 and err.startswith(f"wmrsim: error: {f}") or \
                case == "t past the format", err


def test_a_run_exported_as_an_mcap_bag_reads_back_as_a_fit_log(tmp_path, capsys, bicycle):
    """docs/export.md, "As a fit log": ``--to rosbag2 --storage mcap`` gives a bag that the fit
    reader loads (``/odom``: the run's pose, exactly, at its times)."""
    from wmrsim.inputs.bags import read_bag

    f = run_folder(tmp_path, bicycle)
    rc, _, err = cli(capsys, "export", f, "--to", "rosbag2", "--storage", "mcap", "--out",
                     tmp_path / "bag")
    assert rc == 0, err
    log = read_bag(tmp_path / "bag", ["/odom"])
    assert log.names[:3] == ("x", "y", "theta")
    np.testing.assert_allclose(log.t, bicycle.t, rtol=0, atol=1e-9)
    assert np.array_equal(log["x"], bicycle["x"]) and np.array_equal(log["y"], bicycle["y"])
    np.testing.assert_allclose(log["theta"], bicycle["theta"], rtol=0, atol=1e-12)
