"""Finding and reading scenario files — without importing the models (or JAX).

The command line finds its files, tells sweeps from plain scenarios and robot files apart,
and forks its plot workers before anything imports JAX; these helpers read only TOML.

Reading is bounded: only regular files (not a device such as ``/dev/zero``, a FIFO or a
socket, which could block or never end) of at most :data:`MAX_FILE_BYTES`, tables and lists
nested at most :data:`MAX_DEPTH` deep. Anything else is an :class:`InputError` naming the file.
"""

from __future__ import annotations

import os
import stat
import tomllib
from collections.abc import Mapping
from pathlib import Path

from ..errors import InputError

__all__ = ["read_toml", "read_text", "is_sweep_file", "is_robot_file", "find_scenarios",
           "MAX_FILE_BYTES", "MAX_DEPTH"]

#: Largest scenario, robot or path file read [bytes] (16 MiB).
MAX_FILE_BYTES = 16 * 2**20
#: Deepest nesting of tables and lists in a scenario file (the schema needs 5).
MAX_DEPTH = 16


def read_text(path: str | Path, what: str = "a scenario .toml file") -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES`; otherwise an
    :class:`InputError` naming the file (missing, a folder, a device or FIFO, too large,
    unreadable, not UTF-8). ``what`` says what was expected."""
    p = Path(path)
    try:
        st = p.stat()
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"is a folder; expected {what}", str(p))
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"is not a regular file (a device, FIFO or socket); expected "
                             f"{what}", str(p))
        if st.st_size > MAX_FILE_BYTES:
            raise InputError(f"is {st.st_size} bytes; files over {MAX_FILE_BYTES} bytes "
                             f"(16 MiB) are not read", str(p))
        # O_NONBLOCK: should the file have been replaced by a FIFO since the check
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except IsADirectoryError:
        raise InputError(f"is a folder; expected {what}", str(p)) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", str(p)) from None
    if len(raw) > MAX_FILE_BYTES:
        raise InputError(f"is over {MAX_FILE_BYTES} bytes (16 MiB); not read", str(p))
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", str(p)) from None


def _too_deep(data) -> str | None:
    """The key path of the first value nested deeper than :data:`MAX_DEPTH`, or None."""
    stack = [(data, None, 0)]  # (container, linked key path (parent, key), depth)
    while stack:
        v, link, depth = stack.pop()
        if depth > MAX_DEPTH:
            keys = []
            while link is not None:
                link, k = link
                keys.append(f"[{k}]" if isinstance(k, int) else f".{k}")
            return "".join(reversed(keys)).lstrip(".") or "(top level)"
        items = v.items() if isinstance(v, Mapping) else enumerate(v)
        stack.extend((w, (link, k), depth + 1) for k, w in items
                     if isinstance(w, (Mapping, list)))
    return None


def _huge_int(data) -> str | None:
    """The key path of the first integer beyond the range of a float (|n| ≥ 2¹⁰²⁴, e.g. 401
    digits), or None: every number of a scenario becomes a float somewhere, and such an
    integer cannot (TOML itself only promises 64-bit integers)."""
    stack = [(data, None)]
    while stack:
        v, link = stack.pop()
        if isinstance(v, int) and not isinstance(v, bool):
            try:
                float(v)
                continue
            except OverflowError:
                keys = []
                while link is not None:
                    link, k = link
                    keys.append(f"[{k}]" if isinstance(k, int) else f".{k}")
                return "".join(reversed(keys)).lstrip(".") or "(top level)"
        if isinstance(v, (Mapping, list)):
            items = v.items() if isinstance(v, Mapping) else enumerate(v)
            stack.extend((w, (link, k)) for k, w in items)
    return None


def _deep_line(text: str) -> str:
    """``line N (key)`` where brackets first nest deeper than :data:`MAX_DEPTH` (strings and
    comments skipped; for a message only)."""
    depth, quote, line, start = 0, "", 1, 0
    i = 0
    while i < len(text):
        c = text[i]
        if c == "\n":
            line, start = line + 1, i + 1
        elif quote:
            if c == "\\" and quote == '"':
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            j = text.find("\n", i)
            i = len(text) if j < 0 else j
            continue
        elif c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                key = text[start:i].split("=")[0].strip(" [{\"'")
                return f"line {line}" + (f" ({key})" if key else "")
        elif c in "]}":
            depth = max(depth - 1, 0)
        i += 1
    return "(somewhere)"


def read_toml(path: str | Path) -> dict:
    """Parse a scenario TOML file; :class:`InputError` naming the file when it is missing, a
    folder, not a regular file, too large, not UTF-8, not valid TOML or nested too deeply
    (module docstring)."""
    p = Path(path)
    text = read_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    except RecursionError:
        raise InputError(f"not read: tables or lists nested more than {MAX_DEPTH} deep",
                         f"{p}: {_deep_line(text)}") from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits
        raise InputError(f"not read: {str(e)[:120]}", str(p)) from None
    deep = _too_deep(data)
    if deep is not None:
        raise InputError(f"nested more than {MAX_DEPTH} tables or lists deep (the format "
                         "needs a few)", f"{p}: {deep}")
    huge = _huge_int(data)
    if huge is not None:
        raise InputError("an integer beyond the range of a float (about ±1.8e308); expected "
                         "a number of sensible magnitude", f"{p}: {huge}")
    return data


def _peek(path) -> dict | None:
    try:
        return read_toml(path)
    except InputError:
        return None


def is_sweep_file(path) -> bool:
    """True when the TOML file at ``path`` has a top-level ``[sweep]`` table (run it with
    :func:`wmrsim.scenario.sweep_run.run_sweep`). Unreadable files are False: the loader reports
    them."""
    data = _peek(path)
    return data is not None and "sweep" in data


def find_scenarios(targets) -> list[Path]:
    """Scenario files from files and folders (folders: every ``*.toml`` below them that has a
    top-level ``model`` key — robot files are skipped), sorted, without duplicates."""
    out: list[Path] = []
    for t in targets:
        p = Path(t)
        if p.is_dir():
            for f in sorted(p.rglob("*.toml")):
                data = _peek(f)
                if data is None or "model" in data:
                    out.append(f)  # an unreadable file is reported as bad input when loaded
        elif p.exists() or p.is_symlink():
            out.append(p)
        else:
            raise InputError("no such file or folder", str(p))
    seen, uniq = set(), []
    for f in out:
        if f.resolve() not in seen:
            seen.add(f.resolve())
            uniq.append(f)
    return uniq


def is_robot_file(path: Path) -> bool:
    """True for a readable TOML file with a ``wheels`` table and no ``model`` key."""
    data = _peek(path)
    return data is not None and "wheels" in data and "model" not in data
