"""Output folders that cannot be turned against the user (issue 26): symbolic links in an output
folder are never followed nor moved through, and a full disk keeps the previous results.

The output folder is driven directly (:class:`wmrsim.scenario._outdir.OutputFolder`, what
``wmrsim run`` and ``wmrsim sweep`` write through): no simulation, each test in milliseconds.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import pytest

from wmrsim.errors import InputError, WriteError
from wmrsim.scenario._outdir import OutputFolder

#: A scenario that runs in a moment (a unicycle on a circle, 11 output samples, no plots).
TINY = """
name = "{name}"
model = "unicycle"
[inputs]
v = 1.0
omega = 0.5
[simulation]
t_end = 1.0
dt_out = 0.1
[output]
plots = []
animation = false
"""


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def snapshot(root) -> dict:
    """Every entry under ``root`` (links as links): relative path → content or link target."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for n in dirs + files:
            p = os.path.join(dirpath, n)
            rel = os.path.relpath(p, root)
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif os.path.isfile(p):
                with open(p, "rb") as f:
                    out[rel] = f.read()
            else:
                out[rel] = "dir"
    return out


def elsewhere(tmp_path):
    """A folder outside the output folder whose files an attacker would like moved."""
    v = tmp_path / "victim"
    v.mkdir()
    (v / "thesis.tex").write_text("years of work")
    (v / "meta.json").write_text(json.dumps({"files": []}))
    (v / "sub").mkdir()
    (v / "sub" / "data.bin").write_bytes(b"\x00\x01")
    return v


def write_run(folder, text="new"):
    (folder / "trajectory.csv").write_text(text)
    (folder / "meta.json").write_text(json.dumps({"files": ["trajectory.csv", "meta.json"]}))


@pytest.mark.parametrize("kind", ["old", "partial"])
@pytest.mark.parametrize("pid", ["dead", "alive"])
def test_a_linked_staging_or_old_entry_is_removed_as_a_link(tmp_path, kind, pid):
    """``.p1.old-<pid>-x`` → a folder elsewhere: before, the next run moved that folder's
    files into ``out/p1``. Now the link is removed, its target is untouched, ``out/p1`` holds
    only the run's files — whether the pid in the name is gone or alive (a run never makes a
    link, so the link is nobody's staging folder)."""
    victim = elsewhere(tmp_path)
    before = snapshot(victim)
    out = tmp_path / "out"
    out.mkdir()
    n = dead_pid() if pid == "dead" else os.getppid()
    link = out / f".p1.{kind}-{n}-abc123"
    link.symlink_to(victim, target_is_directory=True)
    with OutputFolder(out, "p1", "meta.json") as staging:
        write_run(staging)
    assert snapshot(victim) == before
    assert sorted(p.name for p in out.iterdir()) == ["p1"]
    assert sorted(p.name for p in (out / "p1").iterdir()) == ["meta.json", "trajectory.csv"]


def test_a_linked_old_entry_with_the_target_missing_is_not_put_back(tmp_path):
    """A killed swap leaves ``out/p1`` missing and ``.p1.old-*``: a real old folder is put
    back, a link of that name is not (the link would become ``out/p1``)."""
    victim = elsewhere(tmp_path)
    before = snapshot(victim)
    out = tmp_path / "out"
    out.mkdir()
    (out / f".p1.old-{dead_pid()}-0f0f").symlink_to(victim, target_is_directory=True)
    with OutputFolder(out, "p1", "meta.json") as staging:
        write_run(staging)
    assert not (out / "p1").is_symlink()
    assert snapshot(victim) == before
    assert sorted(p.name for p in (out / "p1").iterdir()) == ["meta.json", "trajectory.csv"]


@pytest.mark.parametrize("to", ["folder", "file", "dangling"])
def test_a_linked_target_is_refused_before_any_work(tmp_path, to):
    """``out/p1`` a symbolic link: refused when the folder is set up (before a run simulates),
    naming it; nothing written through it, the link and its target as they were."""
    victim = elsewhere(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    target = {"folder": victim, "file": victim / "thesis.tex",
              "dangling": tmp_path / "nowhere"}[to]
    (out / "p1").symlink_to(target)
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=r"p1: is a symbolic link.*never writes through"):
        OutputFolder(out, "p1", "meta.json")
    assert snapshot(tmp_path) == before


def test_a_target_turned_into_a_link_during_the_run_is_refused_at_the_swap(tmp_path):
    """Replaced by a link while the run writes: the swap is refused, the staging folder
    removed, the link and its target untouched."""
    victim = elsewhere(tmp_path)
    before = snapshot(victim)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="symbolic link"):
        with OutputFolder(out, "p1", "meta.json") as staging:
            write_run(staging)
            (out / "p1").symlink_to(victim, target_is_directory=True)
    assert snapshot(victim) == before
    assert sorted(p.name for p in out.iterdir()) == ["p1"]
    assert os.readlink(out / "p1") == str(victim)


def test_links_inside_the_previous_results_are_not_carried_over(tmp_path):
    """Files of the previous folder that no run wrote are carried into the new one; a link
    among them is not (it is removed with the old folder, as a link), a real file is."""
    victim = elsewhere(tmp_path)
    before = snapshot(victim)
    out = tmp_path / "out"
    folder = out / "p1"
    folder.mkdir(parents=True)
    write_run(folder, "previous")
    (folder / "notes.txt").write_text("mine")
    (folder / "evil").symlink_to(victim, target_is_directory=True)
    (folder / "evil.tex").symlink_to(victim / "thesis.tex")
    with OutputFolder(out, "p1", "meta.json") as staging:
        write_run(staging)
    assert snapshot(victim) == before
    assert sorted(p.name for p in folder.iterdir()) == ["meta.json", "notes.txt",
                                                        "trajectory.csv"]
    assert (folder / "trajectory.csv").read_text() == "new"
    assert sorted(p.name for p in out.iterdir()) == ["p1"]


def test_a_manifest_that_is_a_link_is_not_read(tmp_path):
    """A ``meta.json`` that links elsewhere is not read as the manifest (it could name the
    victim's files as the run's): the previous folder's other files count as foreign."""
    victim = elsewhere(tmp_path)
    out = tmp_path / "out"
    folder = out / "p1"
    folder.mkdir(parents=True)
    (folder / "trajectory.csv").write_text("previous")
    (folder / "meta.json").symlink_to(victim / "meta.json")
    with OutputFolder(out, "p1", "meta.json") as staging:
        write_run(staging)
    assert (victim / "meta.json").read_text() == json.dumps({"files": []})
    assert (folder / "trajectory.csv").read_text() == "new"
    assert not (folder / "meta.json").is_symlink()


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EFBIG])
def test_a_full_disk_keeps_the_previous_results(tmp_path, code):
    """An ``OSError(ENOSPC)`` while the run writes: a :class:`WriteError` (exit 1, an
    OSError with the errno) naming the target and the reason, not the hidden staging file;
    the previous results as they were; no staging folder left."""
    out = tmp_path / "out"
    folder = out / "p1"
    folder.mkdir(parents=True)
    write_run(folder, "previous")
    before = snapshot(out)
    with pytest.raises(WriteError) as e:
        with OutputFolder(out, "p1", "meta.json") as staging:
            (staging / "trajectory.csv").write_text("half")
            raise OSError(code, os.strerror(code), str(staging / "trajectory.csv"))
    assert e.value.errno == code and isinstance(e.value, OSError)
    msg = str(e.value)
    assert msg.startswith(str(folder)) and os.strerror(code) in msg and ".partial" not in msg
    assert snapshot(out) == before


def test_other_errors_pass_through_unchanged(tmp_path):
    """Only a want of room becomes a WriteError: a permission error, or any other exception,
    is raised as it was (the staging folder removed all the same)."""
    out = tmp_path / "out"
    for exc in (OSError(errno.EACCES, "Permission denied"), RuntimeError("bug")):
        with pytest.raises(type(exc)) as e:
            with OutputFolder(out, "p1", "meta.json"):
                raise exc
        assert e.value is exc
        assert list(out.iterdir()) == []


def test_a_full_disk_during_a_run_is_exit_1_with_the_previous_results_kept(tmp_path,
                                                                          monkeypatch,
                                                                          capsys):
    """The whole command: ``wmrsim run`` with every atomic write failing with ENOSPC exits 1
    with one line naming the output folder (no traceback); the previous folder is intact."""
    import wmrsim._files as F
    from wmrsim.cli import main

    scn = tmp_path / "p1_full.toml"
    scn.write_text(TINY.format(name="p1_full"))
    out = tmp_path / "out"
    (out / "p1_full").mkdir(parents=True)
    write_run(out / "p1_full", "previous")
    before = snapshot(out)

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(F, "atomic_write_bytes", full)
    rc = main(["run", str(scn), "--out", str(out), "--no-animation", "-q"])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "No space left on device" in err and str(out / "p1_full") in err
    assert "Traceback" not in err
    assert snapshot(out) == before
