"""Reading a text file given in a scenario (a path or a log CSV) safely."""

from __future__ import annotations

import csv
import math
import os
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import InputError

__all__ = ["read_text_file", "csv_rows", "finite_number"]


def read_text_file(p: Path, max_bytes: int, what: str) -> str:
    """The UTF-8 text (a byte-order mark dropped) of the regular file ``p`` of at most
    ``max_bytes`` bytes — never a folder, device or FIFO, which could block or never end.
    ``what`` names the kind of file in messages (``"a log .csv file"``); every failure is an
    :class:`InputError` naming the file."""
    try:
        st = p.stat()
        if not stat.S_ISREG(st.st_mode):
            kind = "is a folder" if stat.S_ISDIR(st.st_mode) else \
                "is not a regular file (a device, FIFO or socket)"
            raise InputError(f"{kind}; expected {what}", str(p))
        if st.st_size > max_bytes:
            raise InputError(f"is {st.st_size} bytes; files over {max_bytes} bytes "
                             f"({max_bytes / 2**20:g} MiB) are not read as {what}", str(p))
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            return fh.read(max_bytes + 1).decode("utf-8-sig")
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
