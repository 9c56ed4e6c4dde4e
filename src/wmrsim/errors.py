"""Exceptions raised by wmrsim.

Every error a user can cause is an :class:`InputError`: it names where the bad value came from
(file and key, or argument), the value, and what was expected. The command line maps
``InputError`` to exit code 2. A simulation that fails is not an exception: its result says
``status = "failed"`` and why (:mod:`wmrsim.sim.outcome`).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["WmrsimError", "InputError", "LayoutError", "DeprecatedKeyWarning", "suggest"]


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
        self.where = where
        self.detail = message
        super().__init__(f"{where}: {message}" if where else message)

    def within(self, prefix: str) -> InputError:
        """Return the same error with ``prefix`` (e.g. a file name) put in front of ``where``."""
        where = f"{prefix}: {self.where}" if self.where else prefix
        return type(self)(self.detail, where)


class LayoutError(InputError):
    """A wheel layout that cannot be simulated (degenerate, immobile, inconsistent)."""


class DeprecatedKeyWarning(FutureWarning):
    """A file key that was renamed: it is still read, under its new name (the message says
    which). A ``FutureWarning``, so Python shows it by default."""


def suggest(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest of ``choices``, or ``""``."""
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
