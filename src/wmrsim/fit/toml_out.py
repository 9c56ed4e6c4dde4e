"""A scenario table written back as TOML (the subset scenario files use): tables, arrays of
tables, strings, booleans, integers, floats (``inf``/``nan`` as TOML writes them), lists.

>>> print(dumps({"name": "a", "params": {"m": 50.0, "friction": {"Fc": 0.28}}}), end="")
name = "a"
<BLANKLINE>
[params]
m = 50.0
<BLANKLINE>
[params.friction]
Fc = 0.28
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping

__all__ = ["dumps"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if hasattr(v, "item"):                     # numpy scalars
        return _value(v.item())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_list(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def _table(d: Mapping, prefix: str, out: list[str]) -> None:
    plain = [(k, v) for k, v in d.items() if not isinstance(v, Mapping)
             and not _is_table_list(v)]
    for k, v in plain:
        out.append(f"{_key(k)} = {_value(v)}")
    for k, v in d.items():
        name = f"{prefix}{_key(k)}"
        if isinstance(v, Mapping):
            out.append("")
            out.append(f"[{name}]")
            _table(v, f"{name}.", out)
        elif _is_table_list(v):
            for item in v:
                out.append("")
                out.append(f"[[{name}]]")
                _table(item, f"{name}.", out)


def dumps(data: Mapping) -> str:
    """``data`` (a parsed scenario table) as TOML text that ``tomllib`` reads back equal."""
    out: list[str] = []
    _table(data, "", out)
    return "\n".join(out).lstrip("\n") + "\n"
