"""Output folders replaced whole: a run builds its results next to the previous ones and swaps
them in only when complete.

``<out>/<name>/`` is never written in place. A run writes into a hidden staging folder
``<out>/.<name>.partial-<pid>-<random>/``; when every file is there the previous folder is
renamed to ``.<name>.old-<pid>-<random>``, the staging folder to ``<name>``, and the old one is
removed (files in it that the previous run did not list in its manifest — ``meta.json`` or
``summary.json`` → ``files`` — are kept: they are moved into the new folder). A run that is
killed or raises leaves the previous results as they were; what it leaves behind is hidden
(``.``-prefixed), never taken for a result, and cleaned up by the next run into the same folder
once the process that made it is gone (an ``old`` folder whose swap was cut short is put back,
or merged, first).

Symbolic links are never followed (every entry is looked at with ``lstat``): ``<name>`` that
is a link is refused (:class:`~wmrsim.errors.InputError`; wmrsim never writes through a link
in an output folder); a hidden staging or ``old`` entry that is a link is removed as a link
(its target untouched, nothing moved out of it); a link inside an ``old`` folder is removed
with it, never carried over. A write that fails for lack of room (``ENOSPC`` and its kin,
:data:`~wmrsim._files.WRITE_ERRNOS`) raises :class:`~wmrsim.errors.WriteError` (the command
line's exit 1) after the staging folder is removed: the previous results stay.
"""

from __future__ import annotations

import json
import os
import re
import stat
import tempfile
import uuid
from pathlib import Path

from .._files import pid_alive as _alive
from .._files import remove_entry, write_error
from .._signals import checkpoint
from ..errors import InputError

__all__ = ["OutputFolder", "INPUTS_DIR", "named_files", "copy_inputs"]

_STAGING = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old)-(?P<pid>\d+)-[0-9a-z_]+$")


def _rmtree(p: Path) -> None:
    """Remove ``p`` without following a link: a link or file is unlinked, a folder removed
    with its contents (links inside removed as links: :func:`shutil.rmtree` never follows)."""
    remove_entry(p)


def _is_dir(p: Path) -> bool:
    """``p`` is a real folder (not a link to one); False when it is not there."""
    try:
        return stat.S_ISDIR(os.lstat(p).st_mode)
    except OSError:
        return False


def _is_link(p: Path) -> bool:
    try:
        return stat.S_ISLNK(os.lstat(p).st_mode)
    except OSError:
        return False


def _listed(folder: Path, manifest: str) -> set[str] | None:
    """The file names ``folder``'s manifest says a run wrote; None without a readable one (a
    manifest that is a link, not a plain file, or over 16 MiB is not read)."""
    m = folder / manifest
    try:
        st = os.lstat(m)
        if not stat.S_ISREG(st.st_mode) or st.st_size > 16 << 20:
            return None
        names = json.loads(m.read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError, RecursionError):
        return None
    return {n for n in names if isinstance(n, str)} if isinstance(names, list) else None


def _carry_foreign(old: Path, new: Path, manifest: str) -> None:
    """Move what a previous run did not write (not in its manifest; no temporary files of an
    interrupted write) from ``old`` into ``new`` where ``new`` has no entry of that name.
    Only plain files and real folders move: a link (in ``old``, or ``old`` itself) is left to
    be removed as a link, never followed."""
    if not _is_dir(old) or not _is_dir(new):
        return
    listed = _listed(old, manifest) or set()
    try:
        entries = list(old.iterdir())
    except OSError:
        return
    for e in entries:
        if e.name in listed or e.name == manifest or (e.name.startswith(".")
                                                      and e.name.endswith(".tmp")):
            continue
        try:
            mode = os.lstat(e).st_mode
        except OSError:
            continue
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
            continue
        if not os.path.lexists(new / e.name):
            try:
                os.rename(e, new / e.name)
            except OSError:
                pass


class OutputFolder:
    """``<out_root>/<name>/`` rebuilt whole: a context manager that yields the staging folder
    to write into and, on a normal exit, swaps it in for the previous results.

    On an exception (an error, ``KeyboardInterrupt``, the SIGTERM the command line turns into
    one) the staging folder is removed and the previous results stay as they were. ``manifest``
    is the file (``meta.json``, ``summary.json``) whose ``files`` list names what a run wrote.
    Raises :class:`InputError` — when made, so before any work where possible, and again on
    entering and before the swap — when the folder cannot be made (``out_root`` is a file, no
    permission) or ``<name>`` is something other than a folder (a file, a symbolic link: a
    link is never written through). A write into the staging folder that fails for lack of
    room (:data:`~wmrsim._files.WRITE_ERRNOS`) becomes a :class:`~wmrsim.errors.WriteError`
    naming the target, once the staging folder is removed.
    """

    def __init__(self, out_root: str | Path, name: str, manifest: str):
        if _STAGING.match(name):
            raise InputError(f"name = {name!r} looks like the hidden staging folder of another "
                             "run; choose another name", "name")
        self.target = Path(out_root) / name
        self.parent, self.name, self.manifest = self.target.parent, self.target.name, manifest
        self.staging: Path | None = None
        self._check()

    def _check(self) -> None:
        if _is_link(self.target):
            raise InputError("is a symbolic link; wmrsim never writes through a link in an "
                             "output folder: remove the link or choose another --out",
                             str(self.target))
        if os.path.lexists(self.target) and not _is_dir(self.target):
            raise InputError("exists and is not a folder; remove it or choose another --out",
                             str(self.target))
        for p in (self.parent, *self.parent.parents):
            if os.path.lexists(p):
                if not p.is_dir():
                    raise InputError("cannot create the output folder: a file is in the way",
                                     str(p))
                break

    def __enter__(self) -> Path:
        self._check()
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise InputError("cannot create the output folder: a file is in the way",
                             str(self.parent)) from None
        except OSError as e:
            raise InputError(f"cannot create the output folder: {e.strerror or e}",
                             str(self.parent)) from None
        self.recover()
        try:
            self.staging = Path(tempfile.mkdtemp(prefix=f".{self.name}.partial-{os.getpid()}-",
                                                 dir=self.parent))
        except OSError as e:
            raise InputError(f"cannot write into the output folder: {e.strerror or e}",
                             str(self.parent)) from None
        os.chmod(self.staging, 0o777 & ~_umask())   # mkdtemp makes it 0700
        return self.staging

    def __exit__(self, exc_type, exc, tb) -> bool:
        staging, self.staging = self.staging, None
        if staging is None:
            return False
        if exc_type is not None:
            _rmtree(staging)
            err = write_error(exc, self.target)
            if err is not None:
                raise err from None
            return False
        try:
            checkpoint()    # a signal whose raise was dropped: nothing is swapped in
            self._check()
            self._swap(staging)
        except OSError as e:
            _rmtree(staging)
            err = write_error(e, self.target)
            if err is not None:
                raise err from None
            raise InputError(f"cannot replace the previous results: {e.strerror or e}",
                             str(self.target)) from None
        except BaseException:
            _rmtree(staging)
            raise
        return False

    def _swap(self, staging: Path) -> None:
        old = None
        if os.path.lexists(self.target):
            old = self.parent / f".{self.name}.old-{os.getpid()}-{uuid.uuid4().hex[:12]}"
            os.rename(self.target, old)
        try:
            os.rename(staging, self.target)
        except BaseException:
            if old is not None:
                os.rename(old, self.target)
            raise
        if old is not None:
            _carry_foreign(old, self.target, self.manifest)
            _rmtree(old)

    def recover(self) -> None:
        """Clean up after earlier runs into this folder that were killed: staging folders of
        processes that are gone are removed; an ``old`` folder whose swap was cut short is put
        back when ``<name>`` is missing (it holds the last complete results), else merged and
        removed. Folders of runs still going are left alone; an entry of such a name that is a
        symbolic link is removed as a link (never followed, its target untouched)."""
        try:
            entries = sorted(self.parent.iterdir())
        except OSError:
            return
        for e in entries:
            m = _STAGING.match(e.name)
            if not m or m["name"] != self.name:
                continue
            if _is_link(e):   # never one of ours: removed as a link, its target untouched
                _rmtree(e)
                continue
            if _alive(int(m["pid"])) or not _is_dir(e):
                continue
            if m["kind"] == "partial":
                _rmtree(e)
            elif not os.path.lexists(self.target):
                try:
                    os.rename(e, self.target)
                except OSError:
                    pass
            else:
                _carry_foreign(e, self.target, self.manifest)
                _rmtree(e)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: The folder of a run folder that holds the copies of the scenario and the files it names.
INPUTS_DIR = "scenario"


def named_files(raw, base: Path) -> list[Path]:
    """The regular files that string values of the scenario table ``raw`` name, relative to
    ``base`` (the robot file, a path CSV, a log, a reference table), as absolute paths with
    ``..`` folded into the name (not through links: the layout as the names give it), in
    order."""
    out: list[Path] = []

    def walk(v):
        if isinstance(v, dict):
            for w in v.values():
                walk(w)
        elif isinstance(v, list):
            for w in v:
                walk(w)
        elif isinstance(v, str) and 0 < len(v) < 4096 and "\0" not in v:
            p = base / v
            try:
                if p.is_file():
                    r = Path(os.path.normpath(os.path.abspath(p)))
                    if r not in out:
                        out.append(r)
            except (OSError, ValueError):
                pass

    walk(raw)
    return out


def copy_inputs(source: str, raw: dict, folder: Path) -> tuple[str | None, list[str], list[str]]:
    """Copy the scenario file ``source`` and the files its table ``raw`` names
    (:func:`named_files`) into ``folder/scenario/`` (:data:`INPUTS_DIR`), keeping their
    layout relative to one another (a robot file ``../robots/r.toml`` is copied to
    ``scenario/robots/r.toml`` beside ``scenario/control/s.toml``), so that the copy loads as
    the run did. Returns the copy's path relative to ``folder`` (None for a scenario not read
    from a file), the copied files (relative to ``folder``, the scenario first) and the
    files not copied (over :data:`wmrsim.scenario.files.MAX_FILE_BYTES`), by source."""
    from .._files import atomic_write_bytes
    from .files import MAX_FILE_BYTES

    if not source or source == "<dict>" or not Path(source).is_file():
        return None, [], []
    src = Path(os.path.normpath(os.path.abspath(source)))
    named = [p for p in named_files(raw, src.parent) if p != src]
    big = [str(p) for p in named if p.stat().st_size > MAX_FILE_BYTES]
    named = [p for p in named if str(p) not in big]
    root = Path(os.path.commonpath([src.parent, *(p.parent for p in named)]))
    copied = []
    for p in [src, *named]:
        rel = Path(INPUTS_DIR) / p.relative_to(root)
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(folder / rel, p.read_bytes())
        copied.append(rel.as_posix())
    return copied[0], copied, big
