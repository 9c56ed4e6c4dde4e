"""Free parameters named the way the user wrote the robot, and their units.

A list of names (``--params`` or ``[fit] params`` as one string) is split at the commas
outside brackets and quotes (:func:`split_names`): ``"r[0],r[1],l[0,1]"`` is three names.

For the ``wheeled`` model, whose numbers are the robot's wheel table
(:class:`~wmrsim.models.wheeled.WheeledParams`, columns ``alpha, beta, l, r, gamma``), a free
parameter is (:func:`wheeled_targets`)

* an entry (or entries sharing one value) of a column, by table index or by wheel name:
  ``r[0]``, ``r[L]``, ``l[L,R]``, ``r["front left"]`` (quotes for a name that is not a plain
  word). A bare number is the 0-based index; where a wheel is *named* by a number that is not
  its index (wheels ``"1"…"5"``), a bare number is ambiguous and refused: quote it for the
  name (``r["1"]``);
* a symbol of the robot's ``[parameters]`` (``b``, ``r_L``): every entry whose expression
  uses it (``y = "-b"``, ``r = "r_L"``) follows it, through a
  :class:`~.fit_params.SymbolMap`. A symbol that also sets a castor offset ``d`` or an
  Ackermann ``wheelbase`` (not part of the parameter pytree) cannot be fitted.

Two free parameters that set the same entry (``r[L]`` and ``r_L``) are refused.

Units (:func:`symbol_unit`): a wheel column's entries are ``m`` (``r``, ``l``) or ``rad``
(``alpha``, ``beta``, ``gamma``). A symbol gets ``m`` when every entry of the robot file that
uses it is a length (``r``, ``l``, ``x``, ``y``, ``d``, ``wheelbase``) and is linear in the
symbols (``"-b"``, ``"2*b + a"``), ``rad`` when every one is an angle (``alpha``, ``beta``,
``heading``, ``gamma``) and linear, and otherwise ``"as written"`` (its unit is whatever the
file's expressions make of it).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError, shown, suggest
from .fit_params import SymbolMap

__all__ = ["split_names", "wheeled_targets", "symbol_unit", "WHEEL_COLUMNS", "raw_robot"]

#: The wheel-table columns of the wheeled model's parameter pytree, with their units.
WHEEL_COLUMNS = {"alpha": "rad", "beta": "rad", "l": "m", "r": "m", "gamma": "rad"}
_LENGTH_KEYS = ("r", "l", "x", "y", "d", "wheelbase")
_ANGLE_KEYS = ("alpha", "beta", "heading", "gamma")
_ENTRY = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[(.*)\]\s*$", re.S)
_WORD = re.compile(r"^[A-Za-z0-9_\-]+$")


def split_names(text: str, where: str, *, keep_empty: bool = False) -> list[str]:
    """``"r[0],r[1],l[0,1]"`` → ``["r[0]", "r[1]", "l[0,1]"]``: split at the commas outside
    ``[...]`` and quotes, names stripped, empty pieces dropped. :class:`InputError` naming
    ``where`` for an unbalanced bracket or quote."""
    out, cur, depth, quote = [], [], 0, None
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
            if depth < 0:
                raise InputError(f"{shown(text)}: a ']' without its '['", where)
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    if depth or quote:
        raise InputError(f"{shown(text)}: an unclosed {'quote' if quote else '['}", where)
    out.append("".join(cur).strip())
    return out if keep_empty else [s for s in out if s]


def raw_robot(scn) -> tuple[dict, Path | None]:
    """The robot table of a wheeled scenario as the user wrote it (inline or the robot
    file's) and the robot file (``None`` for an inline table)."""
    from .files import read_toml

    rob = scn.raw.get("robot")
    if isinstance(rob, str):
        base = Path(scn.source).parent if scn.source != "<dict>" else Path.cwd()
        return read_toml(base / rob), base / rob
    return rob, None


def _wheel_indices(robot, inner: str, name: str, where: str) -> tuple[int, ...]:
    wheels = [w.name for w in robot.wheels]
    toks = split_names(inner, where, keep_empty=True)
    if not all(toks):
        raise InputError(f"{name!r}: expected wheel indices or names in the brackets, e.g. "
                         f"'{name.split('[')[0]}[0]' or '{name.split('[')[0]}[{wheels[0]}]'",
                         where)
    out = []
    for t in toks:
        if len(t) >= 2 and t[0] == t[-1] and t[0] in "\"'":
            w = t[1:-1]
        elif t.isdigit():
            i = int(t)
            if t in wheels and wheels.index(t) != i:
                raise InputError(f"{name!r}: {t} is ambiguous: wheel index {i} is "
                                 + (f"wheel {wheels[i]!r}" if i < len(wheels) else
                                    "out of range")
                                 + f", and the wheel named {t!r} is index {wheels.index(t)}; "
                                 f"quote a wheel name: [\"{t}\"]", where)
            if i >= len(wheels):
                raise InputError(f"{name!r}: index {i} is out of range (the robot has "
                                 f"{len(wheels)} wheels, 0…{len(wheels) - 1}: "
                                 f"{', '.join(wheels)})", where)
            out.append(i)
            continue
        elif _WORD.match(t):
            w = t
        else:
            raise InputError(f"{name!r}: {t!r} is neither a wheel index nor a wheel name "
                             "(quote a name that is not a plain word)", where)
        if w not in wheels:
            raise InputError(f"{name!r}: no wheel named {w!r}{suggest(w, wheels)}; the "
                             f"wheels are {', '.join(wheels)}", where)
        out.append(wheels.index(w))
    if len(set(out)) != len(out):
        raise InputError(f"{name!r} names a wheel twice", where)
    return tuple(out)


def _entries(robot):
    """``(column, wheel index, Quantity)`` of every entry of the parameter pytree."""
    for i, w in enumerate(robot.wheels):
        for col in WHEEL_COLUMNS:
            yield col, i, (w.gamma_q if col == "gamma" else getattr(w, col))


def wheeled_targets(scn, names: Sequence[str], where: str) -> list[dict]:
    """Resolve free-parameter ``names`` of a wheeled scenario (module docstring). Returns per
    name ``{"name", "path", "index", "start", "unit", "link"}`` (``link`` the shared
    :class:`~.fit_params.SymbolMap` of the robot symbols, or ``None``)."""
    robot = scn.robot
    pvals = dict(robot.parameters)
    out, syms = [], []
    for n in names:
        if not isinstance(n, str):
            raise InputError(f"{shown(n)} is not a parameter name", where)
        s = n.strip()
        m = _ENTRY.match(s)
        if m is None:
            if s in pvals:
                syms.append(s)
                out.append({"name": n, "path": (s,), "index": None, "start": pvals[s],
                            "unit": None, "link": None})
                continue
            known = list(WHEEL_COLUMNS) + list(pvals)
            if s in WHEEL_COLUMNS:
                raise InputError(f"{s!r} is a column of the wheel table ({len(robot.wheels)} "
                                 f"wheels: {', '.join(w.name for w in robot.wheels)}); name "
                                 f"entries, e.g. '{s}[0]' or '{s}[{robot.wheels[0].name}]'",
                                 where)
            raise InputError(f"unknown parameter {n!r}{suggest(s, known)}: the wheeled model's "
                             "parameters are the wheel columns alpha, beta, l, r, gamma "
                             "(e.g. 'r[0]', 'r[<wheel name>]') and the robot's [parameters]"
                             f" ({', '.join(pvals) or 'none'})", where)
        col, inner = m.group(1), m.group(2)
        if col not in WHEEL_COLUMNS:
            raise InputError(f"{n!r}: {col!r} is not a column of the wheel table"
                             f"{suggest(col, list(WHEEL_COLUMNS))} (alpha, beta, l, r, gamma)",
                             where)
        idx = _wheel_indices(robot, inner, n, where)
        if col == "gamma" and any(robot.wheels[i].kind != "swedish" for i in idx):
            raise InputError(f"{n!r}: gamma is the roller angle of a Swedish wheel; "
                             + ", ".join(repr(robot.wheels[i].name) for i in idx
                                         if robot.wheels[i].kind != "swedish")
                             + " is not one", where)
        t = robot.table()[col]
        vals = [t[i] for i in idx]
        if any(v != vals[0] for v in vals):
            raise InputError(f"{n!r} ties entries with different start values {vals}; give "
                             "them one value", where)
        out.append({"name": n, "path": (col,), "index": idx, "start": float(vals[0]),
                    "unit": WHEEL_COLUMNS[col], "link": None})
    link = None
    if syms:
        for s in syms:
            for w in robot.wheels:
                d = getattr(w, "d", None)
                if d is not None and s in getattr(d, "names", ()):
                    raise InputError(f"{s!r} also sets the castor offset d of wheel "
                                     f"{w.name!r}, which the wheeled model's fit does not vary; "
                                     "write that d as a number to fit it", where)
            for g in robot.groups:
                if g.wheelbase is not None and s in g.wheelbase.names:
                    raise InputError(f"{s!r} also sets the wheelbase of the steering group "
                                     f"{g.name!r}, part of the model's structure; it cannot "
                                     "be fitted (write that wheelbase as a number)", where)
        entries = tuple((c, i, q.text) for c, i, q in _entries(robot) if q.names & set(syms))
        for s in syms:
            if not any(s in q.names for _, _, q in _entries(robot)):
                raise InputError(f"{s!r} is in the robot's [parameters] but no wheel entry "
                                 "(alpha, beta, l, r, gamma, or x, y, heading) uses it", where)
        link = SymbolMap(tuple(syms), tuple(sorted((k, float(v)) for k, v in pvals.items()
                                                   if k not in syms)), entries)
        raw, _ = raw_robot(scn)
        for o in out:
            if o["index"] is None:
                o["link"], o["unit"] = link, symbol_unit(raw, o["path"][0])
    # two parameters setting one entry
    owner: dict = {}
    for o in out:
        tgt = ([(o["path"][0], i) for i in o["index"]] if o["index"] is not None else
               [(c, i) for c, i, q in _entries(robot) if o["path"][0] in q.names])
        for c, i in tgt:
            if (c, i) in owner:
                raise InputError(f"{owner[(c, i)]!r} and {o['name']!r} both set {c} of wheel "
                                 f"{robot.wheels[i].name!r}; free only one of them", where)
            owner[(c, i)] = o["name"]
    return out


def _degree(node):
    """Degree of an expression in its symbols: 0 or 1, ``None`` when it is not linear."""
    if isinstance(node, ast.Constant):
        return 0
    if isinstance(node, ast.Name):
        return 0 if node.id == "pi" else 1
    if isinstance(node, ast.UnaryOp):
        return _degree(node.operand)
    if isinstance(node, ast.BinOp):
        a, b = _degree(node.left), _degree(node.right)
        if a is None or b is None:
            return None
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return max(a, b)
        if isinstance(node.op, ast.Mult):
            return a + b if a + b <= 1 else None
        if isinstance(node.op, ast.Div):
            return a if b == 0 else None
        return 0 if a == b == 0 else None
    if isinstance(node, ast.Call):
        return 0 if all(_degree(x) == 0 for x in node.args) else None
    return None


def _uses(node, sym: str) -> bool:
    return any(isinstance(n, ast.Name) and n.id == sym for n in ast.walk(node))


def symbol_unit(raw: dict, sym: str) -> str:
    """The unit of the robot symbol ``sym`` inferred from the robot table ``raw`` as written
    (module docstring): ``"m"``, ``"rad"`` or ``"as written"``."""
    kinds = set()
    tables = list(raw.get("wheels") or []) + list(raw.get("steering") or [])
    for tab in tables:
        if not isinstance(tab, dict):
            continue
        for k, v in tab.items():
            if not isinstance(v, str) or k not in _LENGTH_KEYS + _ANGLE_KEYS:
                continue
            try:
                node = ast.parse(v.strip().replace("^", "**"), mode="eval").body
            except SyntaxError:
                return "as written"
            if not _uses(node, sym):
                continue
            if _degree(node) is None:
                return "as written"
            kinds.add("m" if k in _LENGTH_KEYS else "rad")
    return kinds.pop() if len(kinds) == 1 else "as written"
