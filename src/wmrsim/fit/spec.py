"""The ``[fit]`` table of a scenario: what is measured, how well, what is free, and how.

```toml
[fit]
params = ["m", "I", "friction.sigma2"]      # free parameters (or --params on the command line)
data = ["run1.csv", "run2.csv"]              # logs (or --data); relative to the scenario
segments = 4                                 # shooting segments per log (default "auto")
hold = ["l[0,1]"]                            # held first where the data cannot see a direction
validate = ["run3.csv"]                      # held-out logs: simulated and compared, not fitted
time = "t"                                   # the logs' time column (default "t")
interp = "previous"                          # inputs read from the logs: previous | linear

[fit.sigma]                                  # measured channels and their noise levels
x = 0.01                                     #   (standard deviations, in the model's units)
theta = 0.005
[fit.columns]                                # model name → log column, when they differ
theta = { column = "yaw", unit = "deg" }     #   (a unit for a header without one)
[fit.bounds]
x_icr = [-0.5, 0.5]                          # numbers, or "-inf" / "inf"
```

For rosbag2 / MCAP logs, ``topics = ["/odom", "/cmd_vel"]`` (or a table topic = column
prefix) says which topics to read (:mod:`wmrsim.inputs.bags`; the first is the clock).

Every key is checked (unknown keys are errors with a suggestion). See docs/calibration.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, check_keys, shown
from ..expr import parse_quantity

__all__ = ["FitSpec", "read_fit_table", "FIT_KEYS"]

FIT_KEYS = ("params", "data", "segments", "time", "interp", "sigma", "weights", "columns",
            "bounds", "rtol", "atol", "max_iter", "max_steps", "level", "topics", "hold",
            "validate")
_COLUMN_KEYS = ("column", "unit")


@dataclass(frozen=True)
class FitSpec:
    """The ``[fit]`` table, checked (module docstring). ``sigma`` channel → σ in the model's
    unit (from ``sigma`` or ``1/weights``); ``columns`` model name → (column, unit or None);
    ``bounds`` parameter → (lower, upper) with ±inf for none."""

    params: tuple[str, ...] = ()
    data: tuple[Path, ...] = ()
    #: shooting segments per log; None: automatic (:func:`~.estimator.auto_segments`)
    segments: int | None = None
    #: parameters to hold, by preference, when the data cannot see a direction
    hold: tuple[str, ...] = ()
    #: held-out logs: the fitted model is simulated on them and compared (not fitted)
    validate: tuple[Path, ...] = ()
    time: str = "t"
    interp: str = "previous"
    sigma: dict = field(default_factory=dict)
    columns: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    rtol: float = 1e-10
    atol: float = 1e-12
    max_iter: int = 200
    max_steps: int | None = None
    level: float = 0.95
    topics: dict = field(default_factory=dict)


def _bound(v, where) -> float:
    if isinstance(v, str) and v.strip() in ("inf", "+inf", "-inf"):
        return -math.inf if v.strip().startswith("-") else math.inf
    x = parse_quantity(v, where).value
    if not math.isfinite(x):
        raise InputError(f"{shown(v)}: expected a number, or \"-inf\" / \"inf\"", where)
    return x


def _names(v, where) -> tuple[str, ...]:
    if isinstance(v, str):                    # commas outside brackets: "r[0],l[0,1]"
        from .names import split_names

        v = split_names(v, where)
    if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v):
        raise InputError(f"{shown(v)}: expected a list of names", where)
    if len(set(v)) != len(v):
        raise InputError(f"{shown(v)} names a parameter twice", where)
    return tuple(v)


def _files(v, base: Path, where) -> tuple[Path, ...]:
    """A log file name or a non-empty list of them, resolved against ``base``."""
    d = [v] if isinstance(v, str) else v
    if not isinstance(d, list) or not d or not all(isinstance(s, str) and s for s in d):
        raise InputError(f"{shown(v)}: expected a log file name or a list of them", where)
    return tuple(base / s for s in d)


def _int(v, lo, hi, where) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(f"{shown(v)}: expected an integer from {lo} to {hi}", where)
    return v


def read_fit_table(data: Mapping | None, base: Path, where: str = "fit") -> FitSpec:
    """Check a scenario's ``[fit]`` table (``None``: no table, all defaults) into a
    :class:`FitSpec`; file names are resolved against ``base``."""
    if data is None:
        return FitSpec()
    check_keys(data, FIT_KEYS, where)
    kw: dict = {}
    if "params" in data:
        kw["params"] = _names(data["params"], f"{where}.params")
    for key in ("data", "validate"):
        if key in data:
            kw[key] = _files(data[key], base, f"{where}.{key}")
    if "segments" in data and data["segments"] != "auto":
        kw["segments"] = _int(data["segments"], 1, 1000, f"{where}.segments")
    if "hold" in data:
        kw["hold"] = _names(data["hold"], f"{where}.hold")
    for k in ("time", "interp"):
        if k in data:
            if not isinstance(data[k], str) or not data[k]:
                raise InputError(f"{shown(data[k])}: expected a string", f"{where}.{k}")
            kw[k] = data[k]
    if kw.get("interp", "previous") not in ("previous", "linear"):
        raise InputError(f"interp = {shown(kw['interp'])}; expected previous or linear",
                         f"{where}.interp")
    if "sigma" in data and "weights" in data:
        raise InputError("give noise levels (sigma) or weights, not both", where)
    sig = {}
    for key in ("sigma", "weights"):
        if key in data:
            tab = data[key]
            check_keys(tab, tuple(tab) if isinstance(tab, Mapping) else (), f"{where}.{key}")
            if not tab:
                raise InputError("expected at least one measured channel = value",
                                 f"{where}.{key}")
            for ch, v in tab.items():
                x = parse_quantity(v, f"{where}.{key}.{ch}", positive=True).value
                if not (math.isfinite(x) and x > 0):
                    raise InputError(f"{ch} = {shown(v)}; expected a finite number > 0",
                                     f"{where}.{key}.{ch}")
                sig[ch] = x if key == "sigma" else 1.0 / x
    kw["sigma"] = sig
    cols = {}
    if "columns" in data:
        tab = data["columns"]
        check_keys(tab, tuple(tab) if isinstance(tab, Mapping) else (), f"{where}.columns")
        for name, v in tab.items():
            w = f"{where}.columns.{name}"
            if isinstance(v, str) and v:
                cols[name] = (v, None)
            elif isinstance(v, Mapping):
                check_keys(v, _COLUMN_KEYS, w)
                c, u = v.get("column", name), v.get("unit")
                if not isinstance(c, str) or not c or (u is not None and (
                        not isinstance(u, str) or not u)):
                    raise InputError(f"{shown(v)}: expected {{ column = \"name\", unit = "
                                     "\"unit\" }", w)
                cols[name] = (c, u)
            else:
                raise InputError(f"{shown(v)}: expected a column name or {{ column, unit }}", w)
    kw["columns"] = cols
    bnds = {}
    if "bounds" in data:
        tab = data["bounds"]
        check_keys(tab, tuple(tab) if isinstance(tab, Mapping) else (), f"{where}.bounds")
        for name, v in tab.items():
            w = f"{where}.bounds.{name}"
            if not isinstance(v, list) or len(v) != 2:
                raise InputError(f"{shown(v)}: expected [lower, upper]", w)
            lo, hi = _bound(v[0], f"{w}[0]"), _bound(v[1], f"{w}[1]")
            if not lo < hi:
                raise InputError(f"[{lo:g}, {hi:g}]: expected lower < upper", w)
            bnds[name] = (lo, hi)
    kw["bounds"] = bnds
    for k in ("rtol", "atol"):
        if k in data:
            x = parse_quantity(data[k], f"{where}.{k}", positive=True).value
            if not 0 < x < 1:
                raise InputError(f"{k} = {x:g}; expected a number in (0, 1)", f"{where}.{k}")
            kw[k] = x
    if "max_iter" in data:
        kw["max_iter"] = _int(data["max_iter"], 1, 10_000, f"{where}.max_iter")
    if "max_steps" in data:
        kw["max_steps"] = _int(data["max_steps"], 1, 10_000_000, f"{where}.max_steps")
    if "level" in data:
        x = parse_quantity(data["level"], f"{where}.level").value
        if not 0 < x < 1:
            raise InputError(f"level = {x:g}; expected a confidence level in (0, 1), e.g. "
                             "0.95", f"{where}.level")
        kw["level"] = x
    if "topics" in data:                      # rosbag2 / MCAP logs: topic → column prefix
        tp = data["topics"]
        if isinstance(tp, list) and tp and all(isinstance(x, str) and x for x in tp):
            kw["topics"] = {x: "" for x in tp}
        elif isinstance(tp, Mapping) and tp and all(isinstance(v, str) for v in tp.values()):
            kw["topics"] = dict(tp)
        else:
            raise InputError(f"{shown(tp)}: expected a list of topics or a table topic = "
                             "\"column prefix\"", f"{where}.topics")
    return FitSpec(**kw)
