"""Atomic writes of single files (``wmrsim._files.atomic_write_bytes``): the temporary files of
writes cut short by a kill (process gone, older than a minute) are removed by the next write
to the same file."""

import os
import subprocess
import sys
import time

from wmrsim._files import LEFTOVER_AGE_S, atomic_write_bytes


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_killed_writes_leftover_goes_with_the_next_write_a_live_ones_stays(tmp_path):
    dead, target = _dead_pid(), tmp_path / "viewer.html"
    left = tmp_path / f".viewer.html.{dead}-abc123.tmp"
    live = tmp_path / f".viewer.html.{os.getpid()}-def456.tmp"   # a write still going
    other = tmp_path / f".notes.txt.{dead}-abc123.tmp"           # another file's: not ours
    young = tmp_path / f".viewer.html.{dead}-ghi789.tmp"          # maybe another machine's
    for f in (left, live, other, young):
        f.write_text("partial")
    old = time.time() - 2 * LEFTOVER_AGE_S
    for f in (left, live, other):
        os.utime(f, (old, old))
    atomic_write_bytes(target, b"page")
    assert target.read_bytes() == b"page"
    assert not left.exists() and live.exists() and other.exists() and young.exists()
    assert sorted(p.name for p in tmp_path.glob(".viewer.html.*.tmp")) == sorted(
        [live.name, young.name])


def test_a_leftover_that_is_a_link_is_removed_as_a_link(tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "precious.txt").write_text("keep")
    (tmp_path / "out").mkdir()
    link = tmp_path / "out" / f".page.html.{_dead_pid()}-x.tmp"
    link.symlink_to(victim / "precious.txt")
    old = time.time() - 2 * LEFTOVER_AGE_S
    os.utime(link, (old, old), follow_symlinks=False)
    atomic_write_bytes(tmp_path / "out" / "page.html", b"x")
    assert not os.path.lexists(link)
    assert (victim / "precious.txt").read_text() == "keep"
