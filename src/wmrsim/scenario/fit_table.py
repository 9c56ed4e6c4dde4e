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

Every key is checked (unknown keys are errors with a suggestion). Loading a scenario checks
its ``[fit]`` table whole (:func:`check_fit`, called by
:func:`~wmrsim.scenario.load.scenario_from_dict`, so ``wmrsim validate`` does): the keys and
types, the free parameters (names, start values, bounds, ``hold``), the measured channels, the
``[fit.columns]`` names, and every log of ``data`` and ``validate`` read as ``wmrsim fit`` reads
it (the columns it needs, their units). See docs/calibration.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, check_keys, shown
from ..expr import parse_quantity
from .fit_data import MAX_FIT_VALUE

__all__ = ["FitSpec", "read_fit_table", "check_fit", "FIT_KEYS", "MAX_FIT_VALUE", "MAX_FIT_LOGS",
           "SIGMA_RANGE"]

#: Most logs of ``data`` (and of ``validate``): each may hold 64 MiB.
MAX_FIT_LOGS = 100
#: Allowed noise levels σ (and 1/weights), in the channel's unit: the residuals are divided
#: by σ and squared, which must not overflow.
SIGMA_RANGE = (1e-100, 1e100)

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
    #: shooting segments per log; None: automatic (:func:`~wmrsim.fit.estimator.auto_segments`)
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
    if abs(x) > MAX_FIT_VALUE:
        raise InputError(f"{x:g}: a finite bound is at most {MAX_FIT_VALUE:g} in magnitude; "
                         "write \"-inf\" / \"inf\" for none", where)
    return x


def _names(v, where) -> tuple[str, ...]:
    if isinstance(v, str):                    # commas outside brackets: "r[0],l[0,1]"
        from .fit_names import split_names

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
    if len(d) > MAX_FIT_LOGS:
        raise InputError(f"{len(d)} logs; at most {MAX_FIT_LOGS}", where)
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
        v = data["segments"]
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
            raise InputError(f"{shown(v)}: expected \"auto\" or an integer from 1 to 1000",
                             f"{where}.segments")
        kw["segments"] = v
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
                if not (math.isfinite(x) and SIGMA_RANGE[0] <= x <= SIGMA_RANGE[1]):
                    raise InputError(f"{ch} = {shown(v)}; expected a number from "
                                     f"{SIGMA_RANGE[0]:g} to {SIGMA_RANGE[1]:g}",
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
            dup = next((x for x in tp if tp.count(x) > 1), None)
            if dup is not None:
                raise InputError(f"topic {shown(dup)} is named twice; name each topic once",
                                 f"{where}.topics")
            kw["topics"] = {x: "" for x in tp}
        elif isinstance(tp, Mapping) and tp and all(isinstance(v, str) for v in tp.values()):
            kw["topics"] = dict(tp)
        else:
            raise InputError(f"{shown(tp)}: expected a list of topics or a table topic = "
                             "\"column prefix\"", f"{where}.topics")
    return FitSpec(**kw)


def check_fit(scn, base: Path, where: str = "fit") -> FitSpec:
    """Check the ``[fit]`` table of a loaded scenario ``scn`` as ``wmrsim fit`` will use it
    (module docstring); ``base`` is the folder its file names are relative to. Returns the
    :class:`FitSpec`; every problem is an :class:`InputError` naming the key at ``where``
    (``fit.columns.theta``) or the log and the key that names it (``fit.data = 'run.csv':
    run.csv: line 4 …``).

    Checked: :func:`read_fit_table`; the free parameters ``params`` (when given here rather
    than on the command line) resolve, with start values inside their bounds and at most
    :data:`MAX_FIT_VALUE`, and ``hold`` names some of them; ``[fit.sigma]`` names states or
    derived quantities; each ``[fit.columns]`` name is a model input, a measured channel or
    the time column; and each log of ``data`` and ``validate`` reads into an experiment (the
    file a regular file within the size limits, its time column, the measured channels and
    mapped inputs present, units that convert)."""
    from ..inputs.bags import check_recording, is_bag
    from .fit_data import experiment, free_params

    spec = read_fit_table(scn.raw.get("fit"), base, where)
    model = scn.model
    if spec.params:
        free_params(scn, spec.params, spec, where)
        for h in spec.hold:
            if h not in spec.params:
                raise InputError(f"hold = {h!r} is not a free parameter (free: "
                                 f"{', '.join(spec.params)})", f"{where}.hold")
    names_all = list(model.state_names) + list(model.derived_names)
    for ch in spec.sigma:
        if ch not in names_all:
            from ..errors import suggest

            raise InputError(f"{ch!r} is neither a state nor a derived quantity of the "
                             f"{model.plant.name} model{suggest(ch, names_all)}",
                             f"{where}.{'weights' if 'weights' in scn.raw['fit'] else 'sigma'}"
                             f".{ch}")
    if not spec.sigma:
        raise InputError("no measured channel: name them with their noise levels in "
                         "[fit.sigma] (e.g. x = 0.01)", f"{where}.sigma")
    usable = list(model.input_names) + list(spec.sigma) + [spec.time]
    for name in spec.columns:
        if name not in usable:
            from ..errors import suggest

            raise InputError(f"{name!r} is neither an input of the {model.plant.name} model, nor a "
                             "channel measured in [fit.sigma], nor the time column "
                             f"{spec.time!r}{suggest(name, usable)}: the mapping would be "
                             "ignored", f"{where}.columns.{name}")
    raw = scn.raw["fit"]
    for key, files in (("data", spec.data), ("validate", spec.validate)):
        given = raw.get(key)
        given = [given] if isinstance(given, str) else list(given or [])
        for g, file in zip(given, files):
            try:
                if is_bag(file) and not _have_rosbags():   # the file itself, and the topics
                    check_recording(file)
                    if not spec.topics:
                        raise InputError("a rosbag2/MCAP log: name the topics to read in "
                                         "[fit] topics = [\"/odom\", ...]", f"{where}.topics")
                    continue
                experiment(scn, spec, file, file.stem, [], [], where=where)
            except InputError as e:
                if e.where and e.where.startswith(str(file)):
                    raise e.within(f"{where}.{key} = {shown(g)}") from None
                raise
    return spec


def _have_rosbags() -> bool:
    """Whether the optional package that reads recordings is installed."""
    import importlib.util

    return importlib.util.find_spec("rosbags") is not None
