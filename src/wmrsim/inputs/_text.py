"""Reading a text file given in a scenario (a path or a log CSV) safely, and describing it in
messages without disclosing it.

A file named in a scenario may be any file the process can read (``/etc/passwd``,
``/proc/self/environ``), and a message goes to whoever supplied the scenario. So a message
describes such a file by its name, line and column numbers and the names it parsed — only
*plain* names (:func:`is_plain`: letters, digits, ``_ . - ( )`` and inner spaces, at most
:data:`MAX_NAME` characters), at most :data:`MAX_NAMES_SHOWN` of them — and quotes any other
piece of its text (a cell, a unit) only when it is at most :data:`MAX_QUOTED` characters long,
escaped (:func:`quoted`): enough for ``'nan'`` or ``'1,5'``, too little for a password.
"""

from __future__ import annotations

import csv
import math
import os
import re
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import InputError

__all__ = ["read_text_file", "csv_rows", "finite_number", "check_regular", "quoted", "is_plain",
           "names_shown", "plain_names", "MAX_QUOTED", "MAX_NAME", "MAX_NAMES_SHOWN"]

#: Most characters of a file's own text a message quotes (a cell, a unit).
MAX_QUOTED = 12
#: Longest name of a file (a column, a topic) a message shows.
MAX_NAME = 32
#: Most column (or topic) names of a file a message lists.
MAX_NAMES_SHOWN = 12
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_.()\-]*(?: [A-Za-z0-9_.()\-]+)*")


def quoted(text: str, limit: int = MAX_QUOTED) -> str:
    """A piece of a file's text for a message: its ``repr`` (control characters escaped) when
    it has at most ``limit`` characters, else only its length (``"a 43-character text"``) —
    a message never shows more than ``limit`` characters of a file it was not asked to
    print."""
    s = str(text)
    if len(s) <= limit:
        return repr(s)
    return f"a {len(s)}-character text"


def is_plain(name: str) -> bool:
    """A name as a log's header or a recording's topic list would have it: at most
    :data:`MAX_NAME` characters, a letter or ``_`` first, then letters, digits, ``_ . - ( )``
    and single inner spaces (``"x"``, ``"tau_left"``, ``"yaw (deg)"``), or a topic of such
    names separated by ``/`` (``"/odom"``). Only plain names are quoted in messages."""
    s = str(name)
    if len(s) > MAX_NAME:
        return False
    parts = s.split("/")
    if len(parts) > 1:
        parts = [q for q in parts[1:]] if parts[0] == "" else parts
    return all(_PLAIN.fullmatch(q) for q in parts)


def plain_names(names) -> list[str]:
    """The plain names (:func:`is_plain`) of ``names``, in order (for suggestions)."""
    return [str(n) for n in names if is_plain(n)]


def names_shown(names, what: str = "columns") -> str:
    """``names`` for a message (``"t, x, y"``): the plain ones (:func:`is_plain`), at most
    :data:`MAX_NAMES_SHOWN`, the others counted but not quoted (``"t, x and 2 cells that are
    not plain names (not shown)"``); ``"no <what>"`` when empty."""
    names = [str(n) for n in names]
    if not names:
        return f"no {what}"
    plain = plain_names(names)
    hidden = len(names) - len(plain)
    shown_ = plain[:MAX_NAMES_SHOWN]
    parts = [", ".join(shown_)] if shown_ else []
    if len(plain) > len(shown_):
        parts.append(f"{len(plain) - len(shown_)} more")
    if hidden:
        parts.append("1 entry that is not a plain name (not shown)" if hidden == 1 else
                     f"{hidden} entries that are not plain names (not shown)")
    return " and ".join(parts) if len(parts) <= 2 else f"{parts[0]}, {parts[1]} and {parts[2]}"


def check_regular(p: Path, what: str, folder: bool = False) -> os.stat_result:
    """``os.stat`` of ``p`` (a link followed) when it is a regular file — or, with ``folder``,
    a folder — else an :class:`InputError` naming it: a FIFO, a device or a socket is refused
    before anything opens it (opening one may block for ever)."""
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None
    if stat.S_ISREG(st.st_mode) or (folder and stat.S_ISDIR(st.st_mode)):
        return st
    kind = "is a folder" if stat.S_ISDIR(st.st_mode) else \
        "is not a regular file (a device, FIFO or socket)"
    raise InputError(f"{kind}; expected {what}", str(p))


def read_text_file(p: Path, max_bytes: int, what: str) -> str:
    """The UTF-8 text (a byte-order mark dropped) of the regular file ``p`` of at most
    ``max_bytes`` bytes — never a folder, device or FIFO, which could block or never end.
    ``what`` names the kind of file in messages (``"a log .csv file"``); every failure is an
    :class:`InputError` naming the file."""
    st = check_regular(p, what)
    try:
        if st.st_size > max_bytes:
            raise InputError(f"is {st.st_size} bytes; files over {max_bytes} bytes "
                             f"({max_bytes / 2**20:g} MiB) are not read as {what}", str(p))
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):   # replaced since the stat
                raise InputError(f"is not a regular file; expected {what}", str(p))
            raw = fh.read(max_bytes + 1)
        if len(raw) > max_bytes:           # a file whose size the stat does not tell (/proc)
            raise InputError(f"is over {max_bytes} bytes; files over {max_bytes} bytes "
                             f"({max_bytes / 2**20:g} MiB) are not read as {what}", str(p))
        return raw.decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", str(p)) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None


def csv_rows(lines: Iterable[str], where: str) -> Iterator[tuple[int, list[str]]]:
    """``(line number, cells)`` of each non-blank CSV row of ``lines`` (comment rows, whose
    first cell starts with ``#``, included: the caller keeps or drops them); a malformed row
    is an :class:`InputError` at ``where: line N``."""
    reader = csv.reader(lines)
    while True:
        try:
            r = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise InputError(f"not a CSV row: {e}", f"{where}: line {reader.line_num}") from None
        if r and any(c.strip() for c in r):
            yield reader.line_num, r


def finite_number(cell: str) -> float | None:
    """``float(cell)`` when the (stripped) text is a finite number, else None."""
    try:
        v = float(cell)
    except ValueError:
        return None
    return v if math.isfinite(v) else None
