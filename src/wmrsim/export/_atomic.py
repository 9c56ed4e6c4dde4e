"""Export files and folders written whole or not at all, never through a symbolic link.

An exporter writes into a hidden temporary path beside the target
(``.<name>.<pid>-<random>.tmp``) and renames it over the target when complete; on an error or
an interrupt the temporary path is removed and a previous file of that name stays as it was. A
folder target (a rosbag2 bag, a Zarr store) is built inside a hidden folder of that pattern;
one that exists is renamed aside first (``.<name>.old-<pid>-<random>.tmp``) and removed after
the swap.

The rules, the same for every format:

* **An existing target is replaced only when it is an earlier export of the same format**: a
  file that starts with the format's magic bytes (``magic``; an empty file too), a folder that
  holds one of the format's marker files (``marker``). Anything else there — another file, a
  folder of other things, a folder where a file is written or the reverse — is refused with
  an :class:`~wmrsim.errors.InputError` naming it (exit status 2), and left as it is.
* **No symbolic link is followed**: a target that is a link is refused (never written
  through, never replaced); a leftover temporary entry that is a link is removed as a link.
* **Leftovers of a killed export are cleaned up** by the next export to the same target: the
  hidden temporary entries of that target whose process (the pid in the name) is gone are
  removed, as ``wmrsim run`` removes its staging folders (a folder target's ``old`` entry whose
  swap was cut short is put back when the target is missing). Those of an export still going
  are left alone.
* **A full disk** (``ENOSPC`` and its kin, :data:`~wmrsim._files.WRITE_ERRNOS`) while writing
  is a :class:`~wmrsim.errors.WriteError` naming the target (exit status 1), raised once the
  temporary path is removed.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import stat
import tempfile
import uuid
from pathlib import Path

from .._files import _umask, pid_alive, remove_entry, write_error
from .._signals import checkpoint
from ..errors import InputError

__all__ = ["atomic_path", "cleanup_leftovers"]


def _hold_interrupts():
    """Block SIGINT and SIGTERM in this thread; the previous mask (None where the platform has
    no ``pthread_sigmask``)."""
    if not hasattr(signal, "pthread_sigmask"):
        return None
    return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})


def _release_interrupts(held) -> None:
    """Restore the mask :func:`_hold_interrupts` returned: a signal that came meanwhile is
    delivered now."""
    if held is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _lmode(p: Path) -> int | None:
    """``lstat`` mode of ``p`` (a link is a link), None when nothing is there."""
    try:
        return os.lstat(p).st_mode
    except OSError:
        return None


def _starts_with(p: Path, magic: tuple[bytes, ...]) -> bool:
    """The regular file ``p`` is empty or starts with one of ``magic``; read without following
    a link (``O_NOFOLLOW``) and without blocking on a FIFO (``O_NONBLOCK``)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(p, flags)
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        head = os.read(fd, max((len(m) for m in magic), default=0))
    except OSError:
        return False
    finally:
        os.close(fd)
    return head == b"" or any(head.startswith(m) for m in magic)


def _check_target(p: Path, folder: bool, marker: tuple[str, ...],
                  magic: tuple[bytes, ...], what: str) -> None:
    mode = _lmode(p)
    if mode is not None:
        if stat.S_ISLNK(mode):
            raise InputError("is a symbolic link; an export never writes through a link: "
                             "remove the link or choose another output path", str(p))
        if folder != stat.S_ISDIR(mode):
            kind = "a folder" if stat.S_ISDIR(mode) else (
                "a file" if stat.S_ISREG(mode) else "something other than a file")
            raise InputError(f"{kind} is in the way (this export writes "
                             f"{'a folder' if folder else 'a file'}); remove it or choose "
                             "another output path", str(p))
        if folder and marker and not any(_lmode(p / m) is not None for m in marker):
            raise InputError(f"a folder that is not an earlier export (a {what} export "
                             f"holds {' or '.join(marker)}) is in the way; remove it or "
                             "choose another output path", str(p))
        if not folder and (not stat.S_ISREG(mode) or (magic and not _starts_with(p, magic))):
            raise InputError(f"a file that is not an earlier export (of {what}: an export "
                             "replaces only a file of its own format) is in the way; remove "
                             "it or choose another output path", str(p))
    for q in p.parents:
        if q.exists():
            if not q.is_dir():
                raise InputError("cannot create the output file: a file is in the way", str(q))
            break


def _leftover(name: str) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(name)}\.(?P<old>old-)?(?P<pid>\d+)-[0-9A-Za-z_]+\.tmp$")


def cleanup_leftovers(path, folder: bool = False) -> list[str]:
    """Remove what exports to ``path`` that were killed left beside it: the hidden entries
    ``.<name>.<pid>-<random>.tmp`` and ``.<name>.old-<pid>-<random>.tmp`` whose process is gone
    (for a ``folder`` target, its ``old`` entry is put back when ``path`` is missing: it holds
    the last complete export). An entry of that pattern that is a symbolic link is removed as a
    link, whatever its pid (an export never makes one); entries of exports still going are
    left alone. Returns the names removed or put back."""
    p = Path(path)
    pat = _leftover(p.name)
    try:
        entries = sorted(p.parent.iterdir())
    except OSError:
        return []
    done = []
    for e in entries:
        m = pat.match(e.name)
        if not m:
            continue
        mode = _lmode(e)
        if mode is None:
            continue
        if not stat.S_ISLNK(mode) and pid_alive(int(m["pid"])):
            continue
        if folder and m["old"] and stat.S_ISDIR(mode) and _lmode(p) is None:
            with contextlib.suppress(OSError):
                os.rename(e, p)
                done.append(e.name)
                continue
        remove_entry(e)
        done.append(e.name)
    return done


@contextlib.contextmanager
def atomic_path(path, *, folder: bool = False, marker: tuple[str, ...] = (),
                magic: tuple[bytes, ...] = (), what: str = "wmrsim"):
    """Yield a temporary path beside ``path`` to write into (``folder=True``: a path of the same
    name, not existing yet, inside a hidden folder beside ``path``, for writers that create
    their own folder); on a normal exit it replaces ``path``, on an exception it is removed.

    An existing ``path`` is replaced only when it is an earlier export of the same format
    (module docstring): a file starting with one of ``magic`` (or empty), a folder holding one
    of ``marker``; ``what`` names the format in the message. Leftovers of killed exports to
    ``path`` are removed first (:func:`cleanup_leftovers`).
    Raises :class:`InputError` when the parent folder cannot be made, ``path`` is a symbolic
    link, or something else is in the way; :class:`~wmrsim.errors.WriteError` when a write
    fails for want of room (the temporary path removed first)."""
    p = Path(path)
    _check_target(p, folder, marker, magic, what)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create the output folder: {e.strerror or e}",
                         str(p.parent)) from None
    cleanup_leftovers(p, folder)
    prefix = f".{p.name}.{os.getpid()}-"
    # SIGINT/SIGTERM are held while the temporary path is created, so that an interrupt can
    # only arrive once the path is known, and the handler below removes it
    held = _hold_interrupts()
    box = tmp = None  # folder targets: built as <hidden box>/<name>, so that writers that
    try:              # name their files after the folder (rosbag2) name them as the target
        try:
            if folder:
                box = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=p.parent))
                tmp = box / p.name
            else:
                fd, name = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=p.parent)
                tmp = Path(name)
                os.close(fd)
                os.chmod(name, 0o666 & ~_umask())
        except OSError as e:
            err = write_error(e, p)
            if err is not None:
                raise err from None
            raise InputError(f"cannot write into the output folder: {e.strerror or e}",
                             str(p.parent)) from None
        finally:
            _release_interrupts(held)
        yield tmp
        checkpoint()    # a signal whose raise was dropped: the export is not put in place
        _check_target(p, folder, marker, magic, what)   # again: nothing swapped in meanwhile
        if folder:
            old = None
            if _lmode(p) is not None:
                old = p.parent / f".{p.name}.old-{os.getpid()}-{uuid.uuid4().hex[:12]}.tmp"
                os.rename(p, old)
            try:
                os.rename(tmp, p)
            except BaseException:
                if old is not None:
                    os.rename(old, p)
                raise
            if old is not None:
                remove_entry(old)
            remove_entry(box)
        else:
            os.replace(tmp, p)
    except BaseException as exc:
        if box is not None:
            remove_entry(box)
        elif tmp is not None:
            remove_entry(tmp)
        err = write_error(exc, p)
        if err is not None:
            raise err from None
        raise
