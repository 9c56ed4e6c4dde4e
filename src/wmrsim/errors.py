"""Exceptions raised by wmrsim.

Every error a user can cause is an :class:`InputError`: it names where the bad value came from
(file and key, or argument), the value, and what was expected. The command line maps
``InputError`` to exit code 2. A simulation that fails is not an exception: its result says
``status = "failed"`` and why (:mod:`wmrsim.sim.outcome`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping

__all__ = ["WmrsimError", "InputError", "WriteError", "LayoutError", "DeprecatedKeyWarning",
           "suggest", "check_keys", "shown"]


class WmrsimError(Exception):
    """Base class of every wmrsim error."""


class InputError(WmrsimError, ValueError):
    """Bad input: a file, a key, an argument or a value that cannot be used.

    Parameters
    ----------
    message:
        What is wrong and what was expected.
    where:
        Where the value came from, e.g. ``"robots/omni5.toml: wheels[2].alpha"`` or
        ``"argument rtol"``. Prepended to the message.
    """

    def __init__(self, message: str, where: str | None = None):
        self.where = _cut(where, 400) if where else where
        self.detail = _cut(message, 1500)
        super().__init__(f"{self.where}: {self.detail}" if where else self.detail)

    def within(self, prefix: str) -> InputError:
        """Return the same error with ``prefix`` (e.g. a file name) put in front of ``where``."""
        where = f"{prefix}: {self.where}" if self.where else prefix
        return type(self)(self.detail, where)


def _cut(text: str, limit: int) -> str:
    """``text``, or its start and end with the middle left out when longer than ``limit``
    (a message stays readable whatever value it quotes)."""
    text = str(text)
    if len(text) <= limit:
        return text
    left = f" … ({len(text) - limit} characters left out) … "
    keep = limit - len(left)
    return text[:keep - keep // 4] + left + text[len(text) - keep // 4:]


class WriteError(WmrsimError, OSError):
    """Results that could not be written for want of room or a writable disk (``ENOSPC``,
    ``EDQUOT``, ``EFBIG``, ``EROFS``, ``EIO``): the message names the output and the reason;
    what was written before stays as it was. An :class:`OSError` too (``errno`` kept), and
    not an :class:`InputError`: the command line's exit status 1."""

    def __init__(self, message: str, errno_: int | None = None):
        super().__init__(message)
        self.errno = errno_

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class LayoutError(InputError):
    """A wheel layout that cannot be simulated (degenerate, immobile, inconsistent)."""


class DeprecatedKeyWarning(FutureWarning):
    """A file key that was renamed: it is still read, under its new name (the message says
    which). A ``FutureWarning``, so Python shows it by default."""


def suggest(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest of ``choices``, or ``""``."""
    name = str(name)
    if len(name) > 100:  # nothing registered is that long (and difflib is quadratic)
        return ""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def shown(value: object, limit: int = 60) -> str:
    """A short ``repr`` of a value for an error message: strings, lists and tables cut to a
    few elements and ``limit`` characters, nesting to three levels (a file's values can be
    huge or deeply nested; the message stays a line)."""
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlong = 3, limit, limit, limit
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = 6
    try:
        text = r.repr(value)
    except (RecursionError, ValueError):  # a pathological object
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 4 * limit else text[:4 * limit] + "…"


def check_keys(d: object, allowed: Iterable[str], where: str) -> None:
    """Strict reading of a file's table: :class:`InputError` at ``where`` if ``d`` is not a
    table (a mapping) or has a key outside ``allowed`` (the message suggests the closest and
    lists the allowed keys, sorted)."""
    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {type(d).__name__} {shown(d)}", where)
    for k in d:
        if k not in allowed:
            raise InputError(f"unknown key {shown(k)}{suggest(str(k), allowed)}; allowed: "
                             f"{', '.join(sorted(allowed))}", where)
