"""Robot logs from CSV files: a time column and named, unit-carrying columns.

A log file is plain CSV with one header line; lines starting with ``#`` (before or after the
header) are comments and are kept (:attr:`Log.comments`), blank lines are skipped::

    # skid-steer, 100 Hz, noise sigma 0.01 m
    t [s], x [m], y [m], theta [rad], tau_left [N m]
    0.00, 0.0, 0.0, 0.0, 1.5
    0.01, 0.0001, 0.0, 0.0, 1.5

A column's unit is written in square brackets after its name (``x [m]``) or given separately
(``units={"x": "m"}``) for headers without them; when both are present they must agree. A
caller that needs a column in a given unit says so (``expect={"theta": "rad"}``): a column in a
unit of the same dimension is converted (``deg`` → ``rad``, ``mm`` → ``m``, ``km/h`` → ``m/s``,
``ms`` → ``s``, … see :data:`UNIT_SCALES`); any other unit, or a column with no unit at all, is a
unit mismatch. Units are compared after removing spaces and ``*`` (``N m`` = ``N*m`` = ``Nm``).

The checks are strict and every error is an :class:`~wmrsim.errors.InputError` naming the file,
the line, the column and the value: a missing or repeated column, a row of the wrong length, a
cell that is not a finite number (``nan``, ``inf``, empty, text), time that does not strictly
increase (a repeated time or a step back), a unit mismatch, more than :data:`MAX_LOG_ROWS` data
rows or :data:`MAX_LOG_BYTES` bytes. A log file may be any file the scenario names, so a
message shows only the file's plain column names and quotes no more than a few characters of
its text (:mod:`._text`): a file that is not a log — ``/etc/passwd``, ``/proc/self/environ`` —
is refused without showing what it holds.

>>> import os, tempfile
>>> f = os.path.join(tempfile.mkdtemp(), "log.csv")
>>> _ = open(f, "w").write("t [s],x [mm],theta [deg]\\n0,0,0\\n0.5,250,90\\n")
>>> log = read_log(f, expect={"x": "m", "theta": "rad"})
>>> log.names, log.units
(('x', 'theta'), ('m', 'rad'))
>>> log.t.tolist(), log["x"].tolist(), round(float(log["theta"][1]), 6)
([0.0, 0.5], [0.0, 0.25], 1.570796)
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, shown, suggest
from ._text import (
    csv_rows,
    finite_number,
    is_plain,
    names_shown,
    plain_names,
    quoted,
    read_text_file,
)

__all__ = ["Log", "read_log", "convert", "log_signal", "UNIT_SCALES", "LOG_KEYS", "MAX_LOG_BYTES",
           "MAX_LOG_ROWS"]

#: Largest log file read [bytes] (64 MiB).
MAX_LOG_BYTES = 64 * 2**20
#: Most data rows of a log (the rows of an input table, :data:`~.signals.MAX_TABLE_ROWS`): a
#: longer file is refused as soon as its reader has counted that many, before its numbers are
#: read.
MAX_LOG_ROWS = 100_000

#: Units that convert into one another: unit → (SI unit, factor), value_SI = factor · value.
UNIT_SCALES: dict[str, tuple[str, float]] = {
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6), "ns": ("s", 1e-9),
    "min": ("s", 60.0),
    "m": ("m", 1.0), "mm": ("m", 1e-3), "cm": ("m", 1e-2), "km": ("m", 1e3),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180), "mrad": ("rad", 1e-3),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3), "cm/s": ("m/s", 1e-2),
    "km/h": ("m/s", 1 / 3.6),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180), "rpm": ("rad/s", math.pi / 30),
    "m/s^2": ("m/s^2", 1.0), "rad/s^2": ("rad/s^2", 1.0), "deg/s^2": ("rad/s^2", math.pi / 180),
    "N": ("N", 1.0), "kN": ("N", 1e3),
    "Nm": ("Nm", 1.0), "mNm": ("Nm", 1e-3),
    "kg": ("kg", 1.0), "g": ("kg", 1e-3),
    "W": ("W", 1.0), "J": ("J", 1.0), "V": ("V", 1.0), "A": ("A", 1.0),
    "1": ("1", 1.0),
}

_HEADER = re.compile(r"^\s*([^\[\]]*?)\s*(?:\[\s*([^\[\]]*?)\s*\])?\s*$")


def _label(name: str, j: int) -> str:
    """A column of a file for a message: its name when plain (:func:`._text.is_plain`), else
    its position (``"number 3"``) — a header name is the file's text."""
    return repr(name) if is_plain(name) else f"number {j + 1}"


def _norm(unit: str) -> str:
    """A unit with spaces and ``*`` removed (``"N m"`` → ``"Nm"``)."""
    return re.sub(r"[\s*·]", "", str(unit))


def convert(values: np.ndarray, unit: str, to: str, where: str) -> np.ndarray:
    """``values`` in ``unit`` expressed in ``to`` (same unit: unchanged; units of one dimension
    in :data:`UNIT_SCALES`: scaled). :class:`InputError` naming ``where`` otherwise."""
    a, b = _norm(unit), _norm(to)
    if a == b:
        return values
    sa, sb = UNIT_SCALES.get(a), UNIT_SCALES.get(b)
    if sa is None or sb is None or sa[0] != sb[0]:
        why = "" if sa is None or sb is None else f" (a unit of {sa[0]}, not of {sb[0]})"
        raise InputError(f"unit mismatch: the column is in {quoted(unit)}{why}; expected "
                         f"{to!r}", where)
    return values * (sa[1] / sb[1])


@dataclass(frozen=True)
class Log:
    """A log read from a file: times, named columns with units, and the file's comments.

    Attributes
    ----------
    file: the file it was read from (for messages).
    t: (n,) times [s], strictly increasing.
    names: the m data column names (the time column excluded), in file order.
    units: the m units (``None`` where neither the header nor the caller gave one).
    data: (n, m) values, in ``units``.
    lines: (n,) the 1-based line of each row in the file (for messages).
    comments: the ``#`` comment lines, without the ``#``.
    time: the name of the time column in the file.
    """

    file: str
    t: np.ndarray
    names: tuple[str, ...]
    units: tuple[str | None, ...]
    data: np.ndarray
    lines: np.ndarray = field(repr=False)
    comments: tuple[str, ...] = ()
    time: str = "t"

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name``: (n,) values in :meth:`unit`."""
        return self.data[:, self.index(name)]

    def index(self, name: str) -> int:
        """Position of column ``name`` in :attr:`names` (:class:`InputError` if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"no column {quoted(name)}{suggest(name, plain_names(self.names))}"
                             f"; the log has {names_shown(self.names, 'data columns')}",
                             self.file) from None

    def unit(self, name: str) -> str | None:
        """Unit of column ``name``."""
        return self.units[self.index(name)]

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.t.shape[0])

    def where(self, name: str, row: int | None = None) -> str:
        """``"file: line L (row r), column 'name'"`` for messages (``row`` 0-based)."""
        if row is None:
            return f"{self.file}: column {name!r}"
        return f"{self.file}: line {int(self.lines[row])} (row {row + 1}), column {name!r}"


def _read_text(p: Path) -> str:
    """The text of the file ``p`` (:func:`._text.read_text_file`, at most :data:`MAX_LOG_BYTES`)."""
    return read_text_file(p, MAX_LOG_BYTES, "a log .csv file")


def read_log(file: str | Path, columns: Sequence[str] | None = None, *,
             units: Mapping[str, str] | None = None, expect: Mapping[str, str] | None = None,
             time: str = "t", max_rows: int = MAX_LOG_ROWS) -> Log:
    """Read a CSV log (module docstring): the time column ``time`` [s] and data columns.

    Parameters
    ----------
    file: the CSV file.
    columns: the data columns to keep, in this order; each must be in the file (missing →
        :class:`InputError` naming it). ``None``: every column but the time column.
    units: the file's units for columns whose header has none (``{"x": "m"}``); a header unit
        that differs is an error. The time column's unit, if given, must convert to ``s``.
    expect: the units the caller needs (``{"theta": "rad"}``); columns are converted to them
        (:func:`convert`), a column without any unit is an error.
    time: the name of the time column.
    max_rows: the most data rows read; a file with more is an :class:`InputError` naming the
        limit, raised once that many are counted (a huge file never costs its parse).

    Returns
    -------
    :class:`Log` with ``t`` (n,) [s] and ``data`` (n, m).
    """
    p = Path(file)
    f = str(p)
    text = _read_text(p)
    comments, rows = [], []
    for line, r in csv_rows(text.splitlines(), f):
        if r[0].lstrip().startswith("#"):
            comments.append(",".join(r).lstrip()[1:].strip())
        else:
            rows.append((line, r))
            if len(rows) > max_rows + 1:          # the header and max_rows data rows
                raise InputError(f"more than {max_rows} data rows (line {line} is row "
                                 f"{len(rows) - 1}); a log has at most {max_rows} rows", f)
    if not rows:
        raise InputError(f"empty file; expected a header line with a time column {time!r} "
                         "and named columns", f)
    hline, header = rows[0]
    names, hunits = [], []
    for j, cell in enumerate(header):
        m = _HEADER.match(cell)
        if m is None or not m.group(1):
            raise InputError(f"header cell {quoted(cell.strip())} is not 'name' or "
                             "'name [unit]'", f"{f}: line {hline}, column {j + 1}")
        nm = m.group(1)
        if nm in names:
            raise InputError(f"repeated column {quoted(nm)}",
                             f"{f}: line {hline}, column {j + 1}")
        names.append(nm)
        hunits.append(m.group(2) or None)
    plain = plain_names(names)
    if time not in names:
        has = (names_shown(names) if len(names) > 1 else
               "a single cell: this is not a log header (a time column and data columns, "
               "comma-separated)")
        raise InputError(f"missing time column {time!r}{suggest(time, plain)}; the header has "
                         f"{has}", f"{f}: line {hline}")
    given = dict(units or {})
    for k in list(given) + list(expect or {}):
        if k not in names:
            raise InputError(f"missing column {k!r}{suggest(k, plain)}; the header has "
                             f"{names_shown(names)}", f"{f}: line {hline}")
    fu = []
    for nm, hu in zip(names, hunits):
        gu = given.get(nm)
        if hu is not None and gu is not None and _norm(hu) != _norm(gu):
            raise InputError(f"unit mismatch: the header says {quoted(hu)}, the units given "
                             f"say {gu!r}", f"{f}: line {hline}, column {nm!r}")
        fu.append(hu if hu is not None else gu)
    keep = [nm for nm in names if nm != time] if columns is None else list(columns)
    for nm in keep:
        if nm == time:
            raise InputError(f"{time!r} is the time column; list only data columns", f)
        if nm not in names:
            raise InputError(f"missing column {nm!r}{suggest(nm, plain)}; the header has "
                             f"{names_shown(names)}", f"{f}: line {hline}")
    if len(set(keep)) != len(keep):
        dup = next(nm for nm in keep if keep.count(nm) > 1)
        raise InputError(f"column {dup!r} asked for twice", f)
    want = [time, *keep]
    col = [names.index(nm) for nm in want]
    body = rows[1:]
    if len(body) < 1:
        raise InputError("no data rows after the header", f)
    data = np.empty((len(body), len(want)))
    lines = np.empty(len(body), dtype=np.int64)
    for r, (ln, row) in enumerate(body):
        if len(row) != len(names):
            raise InputError(f"{len(row)} values; the header has {len(names)} columns",
                             f"{f}: line {ln} (row {r + 1})")
        lines[r] = ln
        for k, j in enumerate(col):
            cell = row[j].strip()
            v = finite_number(cell)
            if v is None:
                raise InputError(f"{quoted(cell) if cell else 'an empty cell'} is not a finite "
                                 "number", f"{f}: line {ln} (row {r + 1}), column "
                                 f"{_label(want[k], col[k])}")
            data[r, k] = v
    out_units = [fu[j] for j in col]
    tu = out_units[0]
    if tu is not None:
        data[:, 0] = convert(data[:, 0], tu, "s", f"{f}: column {time!r}")
    t = data[:, 0].copy()
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        what = "repeats the previous time" if dt[r - 1] == 0 else \
            f"is before the previous time {float(t[r - 1])!r} (time goes back)"
        raise InputError(f"{time} = {float(t[r])!r} {what}; times must be strictly increasing",
                         f"{f}: line {lines[r]} (row {r + 1}), column {time!r}")
    vals = data[:, 1:]
    units_out = list(out_units[1:])
    for k, nm in enumerate(keep):
        if expect and nm in expect:
            u = units_out[k]
            if u is None:
                raise InputError(f"unit mismatch: the column has no unit (neither 'name [unit]' "
                                 f"in the header nor given); expected {expect[nm]!r}",
                                 f"{f}: column {nm!r}")
            vals[:, k] = convert(vals[:, k], u, expect[nm], f"{f}: column {nm!r}")
            units_out[k] = expect[nm]
    return Log(file=f, t=t, names=tuple(keep), units=tuple(units_out), data=vals, lines=lines,
               comments=tuple(comments), time=time)


# -- input signals from a log -------------------------------------------------------------------
#: The keys of an input read from a log: ``{ log = "run.csv", column = "tau_left", ... }``.
LOG_KEYS = ("log", "column", "time", "interp", "unit")


def log_signal(spec: Mapping, base: Path, unit: str | None, name: str, where: str):
    """An input signal (a :class:`~wmrsim.inputs.signals.Table`) from a column of a CSV log.

    ``spec`` is ``{ log = FILE, column = NAME, time = "t", interp = "previous" | "linear",
    unit = UNIT }``: ``FILE`` relative to ``base``; ``column`` defaults to the input's ``name``;
    ``interp`` ``"previous"`` (zero-order hold, the default: a logged command holds until the
    next sample) or ``"linear"``; ``unit`` is the column's unit when its header has none. The
    values are converted to the model's input unit ``unit`` (a mismatch is an error); a column
    without any unit is taken to be in the model's unit. Errors name ``where`` and the file.
    """
    from .signals import INTERPS, MAX_TABLE_ROWS, Table

    for k in spec:
        if k not in LOG_KEYS:
            raise InputError(f"unknown key {shown(k)}{suggest(str(k), LOG_KEYS)}; an input "
                             f"from a log has {', '.join(LOG_KEYS)}", where)
    file = spec["log"]
    if not isinstance(file, str) or not file:
        raise InputError(f"log = {shown(file)}; expected a CSV file name", f"{where}.log")
    col = spec.get("column", name)
    tcol = spec.get("time", "t")
    for k, v in (("column", col), ("time", tcol)):
        if not isinstance(v, str) or not v:
            raise InputError(f"{k} = {shown(v)}; expected a column name", f"{where}.{k}")
    interp = spec.get("interp", "previous")
    if not isinstance(interp, str) or interp not in INTERPS:
        raise InputError(f"interp = {shown(interp)}; expected one of {', '.join(INTERPS)}",
                         f"{where}.interp")
    fu = spec.get("unit")
    if fu is not None and (not isinstance(fu, str) or not fu):
        raise InputError(f"unit = {shown(fu)}; expected a unit such as 'N m'", f"{where}.unit")
    try:
        log = read_log(Path(base) / file, [col], units={col: fu} if fu else None, time=tcol)
        values = log[col]
        u = log.unit(col)
        if u is not None and unit is not None:
            values = convert(values, u, unit, log.where(col))
    except InputError as e:
        raise e.within(f"{where}.log = {shown(file)}") from None
    if log.n > MAX_TABLE_ROWS:
        raise InputError(f"{log.n} rows; an input has at most {MAX_TABLE_ROWS}",
                         f"{where}.log = {shown(file)}")
    return Table(np.asarray(log.t, float), np.asarray(values, float), interp)
