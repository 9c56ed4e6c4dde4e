"""Export files and folders written whole or not at all.

An exporter writes into a hidden temporary path beside the target (``.<name>.<random>.tmp``)
and renames it over the target when complete; on an error or an interrupt the temporary path
is removed and a previous file of that name stays as it was. A folder target (a rosbag2 bag)
that exists is renamed aside first and removed after the swap.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import uuid
from pathlib import Path

from .._files import _umask
from ..errors import InputError

__all__ = ["atomic_path"]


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


def _check_target(p: Path, folder: bool, marker: tuple[str, ...]) -> None:
    if p.exists() and folder != p.is_dir():
        what = "a folder" if p.is_dir() else "a file"
        raise InputError(f"{what} is in the way; remove it or choose another output path",
                         str(p))
    if folder and p.is_dir() and marker and not any((p / m).exists() for m in marker):
        raise InputError(f"a folder that is not an earlier export (it has no "
                         f"{' or '.join(marker)}) is in the way; remove it or choose another "
                         "output path", str(p))
    for q in p.parents:
        if q.exists():
            if not q.is_dir():
                raise InputError("cannot create the output file: a file is in the way", str(q))
            break


@contextlib.contextmanager
def atomic_path(path, *, folder: bool = False, marker: tuple[str, ...] = ()):
    """Yield a temporary path beside ``path`` to write into (``folder=True``: a path of the same
    name, not existing yet, inside a hidden folder beside ``path``, for writers that create
    their own folder); on a normal exit it replaces
    ``path``, on an exception it is removed. A folder is only ever replaced by a folder that
    holds one of ``marker`` (e.g. ``metadata.yaml``: a bag replaces a bag, never a run's
    folder).
    Raises :class:`InputError` when the parent folder cannot be made or something else is in
    the way."""
    p = Path(path)
    _check_target(p, folder, marker)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create the output folder: {e.strerror or e}",
                         str(p.parent)) from None
    # SIGINT/SIGTERM are held while the temporary path is created, so that an interrupt can
    # only arrive once the path is known, and the handler below removes it
    held = _hold_interrupts()
    box = tmp = None  # folder targets: built as <hidden box>/<name>, so that writers that
    try:              # name their files after the folder (rosbag2) name them as the target
        try:
            if folder:
                box = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent))
                tmp = box / p.name
            else:
                fd, name = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
                tmp = Path(name)
                os.close(fd)
                os.chmod(name, 0o666 & ~_umask())
        except OSError as e:
            raise InputError(f"cannot write into the output folder: {e.strerror or e}",
                             str(p.parent)) from None
        finally:
            _release_interrupts(held)
        yield tmp
        if folder:
            old = None
            if p.exists():
                old = p.parent / f".{p.name}.old-{uuid.uuid4().hex[:12]}.tmp"
                os.rename(p, old)
            try:
                os.rename(tmp, p)
            except BaseException:
                if old is not None:
                    os.rename(old, p)
                raise
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            shutil.rmtree(box, ignore_errors=True)
        else:
            os.replace(tmp, p)
    except BaseException:
        if box is not None:
            shutil.rmtree(box, ignore_errors=True)
        elif tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise
