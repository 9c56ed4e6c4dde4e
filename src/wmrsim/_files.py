"""Output files written whole or not at all: bytes, text, CSV and JSON.

Each writer puts the data in a temporary file in the target folder and renames it over the
target (``os.replace``, atomic on POSIX), so a reader — or a run that is killed — never sees a
half-written file.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_bytes", "atomic_write_text", "write_csv", "write_json",
           "WRITE_ERRNOS", "write_error", "remove_entry", "pid_alive"]

#: The ``errno`` values of a write that failed for want of room or of a writable disk.
WRITE_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS",
                                                     "EIO") if hasattr(errno, n))


def write_error(exc, target) -> Exception | None:
    """A :class:`~wmrsim.errors.WriteError` naming ``target`` for ``exc`` when it is an
    :class:`OSError` whose ``errno`` is in :data:`WRITE_ERRNOS` (a full disk while writing
    the output ``target``); None for any other exception (left as it is). The message names
    the target and the reason, not the hidden temporary file the write went to."""
    from .errors import WriteError

    if isinstance(exc, WriteError) or not isinstance(exc, OSError) \
            or exc.errno not in WRITE_ERRNOS:
        return None
    why = exc.strerror or os.strerror(exc.errno)
    return WriteError(f"{target}: cannot write the results: {why} (errno {exc.errno}); "
                      "nothing of this write was kept and what was there before is as it was",
                      exc.errno)


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` may still be running (the owner of a hidden staging or
    temporary entry named after it): False only when the system says there is no such
    process; this process, someone else's, or a pid that cannot be asked about count as
    alive (their entries are left alone)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError):   # PermissionError: someone else's process
        return True
    return True


def remove_entry(p: str | Path) -> None:
    """Remove the directory entry ``p`` without following a symbolic link: a link or a file
    is unlinked, a real folder removed with its contents (:func:`shutil.rmtree` removes links
    inside as links). Nothing when ``p`` is not there; errors ignored (best effort)."""
    try:
        mode = os.lstat(p).st_mode
    except OSError:
        return
    try:
        if stat.S_ISDIR(mode):
            shutil.rmtree(p, ignore_errors=True)
        else:
            os.unlink(p)
    except OSError:
        pass


def write_csv(path: str | Path, header, rows: np.ndarray) -> None:
    """Write a CSV with a header line, all or nothing (temporary file + rename)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in np.asarray(rows, dtype=float):
        w.writerow([repr(float(v)) if np.isfinite(v) else str(v) for v in row])
    atomic_write_text(path, buf.getvalue())


#: A temporary file of an atomic write is taken for a killed write's leftover only when its
#: process is gone *and* it is older than this: a folder shared between machines (the on-disk
#: cache) may hold a write in progress by a process this machine cannot see.
LEFTOVER_AGE_S = 60.0


def _leftovers(p: Path) -> None:
    """Remove the temporary files of writes to ``p`` cut short by a kill
    (``.<name>.<pid>-*.tmp`` of a process that is gone, last modified more than
    :data:`LEFTOVER_AGE_S` ago; a link is removed as a link)."""
    import time

    head = f".{p.name}."
    now = time.time()
    try:
        entries = list(os.scandir(p.parent))
    except OSError:
        return
    for e in entries:
        if not (e.name.startswith(head) and e.name.endswith(".tmp")):
            continue
        pid = e.name[len(head):].split("-", 1)[0]
        try:
            if (pid.isdigit() and not pid_alive(int(pid))
                    and now - e.stat(follow_symlinks=False).st_mtime > LEFTOVER_AGE_S
                    and not e.is_dir(follow_symlinks=False)):
                os.unlink(e.path)
        except OSError:
            pass


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (temporary file
    ``.<name>.<pid>-<random>.tmp`` in the same folder; those left by killed writes to the same
    file are removed first)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    _leftovers(p)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.{os.getpid()}-", suffix=".tmp", dir=p.parent)
    try:
        # mkstemp creates the file 0600; give it the permissions a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> None:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj) -> None:
    """Write JSON atomically, indented, with numpy values converted."""

    def conv(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, (np.floating, np.integer, np.bool_)):
            return o.item()
        raise TypeError(type(o).__name__)

    atomic_write_text(path, json.dumps(obj, indent=2, default=conv) + "\n")
