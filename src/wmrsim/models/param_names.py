"""How a parameter of a model's pytree is named in scenario files and by the library.

A name is a field path with an optional index: ``"m"``, ``"friction.sigma2"`` (a field of a
nested table), ``"r[0]"`` (one entry of an array field), ``"l[0,1]"`` (entries tied to one
value). ``wmrsim fit``'s free parameters and the estimators' augmented states use the same
grammar (:func:`parse_name`).
"""

from __future__ import annotations

import re

from ..errors import InputError, shown

__all__ = ["parse_name"]

_NAME = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)"
                   r"(?:\[\s*(\d+(?:\s*,\s*\d+)*)\s*\])?$")


def parse_name(name: str, where: str) -> tuple[tuple[str, ...], tuple[int, ...] | None]:
    """``"friction.sigma2"`` → ``(("friction", "sigma2"), None)``; ``"l[0,1]"`` → ``(("l",),
    (0, 1))``. :class:`InputError` naming ``where`` for anything else (not a string, not of
    the grammar, an index repeated)."""
    if not isinstance(name, str):
        raise InputError(f"{shown(name)} is not a parameter name (a string such as 'm', "
                         "'friction.sigma2' or 'L[0]')", where)
    m = _NAME.match(name.strip())
    if m is None:
        raise InputError(f"{shown(name)} is not a parameter name: expected 'name', "
                         "'table.name' or 'name[i]' / 'name[i,j]'", where)
    path = tuple(m.group(1).split("."))
    idx = None if m.group(2) is None else tuple(int(i) for i in m.group(2).split(","))
    if idx is not None and len(set(idx)) != len(idx):
        raise InputError(f"{name!r} repeats an index", where)
    return path, idx
