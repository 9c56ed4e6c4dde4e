"""The data of a fit, read and checked: the free parameters (names, start values, bounds,
units) and each log as an :class:`Experiment` — what :func:`wmrsim.fit.run.prepare_fit` fits
and what loading a scenario checks of its ``[fit]`` table
(:func:`~wmrsim.scenario.fit_table.check_fit`), by the one code, so that a scenario ``wmrsim
validate`` accepts is one ``wmrsim fit`` can read. Below the fit's run (the scenario layer),
so that loading checks the table without importing the fit; :mod:`wmrsim.fit.estimator`
fits the experiments.

Each log (CSV, :mod:`wmrsim.inputs.logs`, or a rosbag2/MCAP recording,
:mod:`wmrsim.inputs.bags`) gives

* the **inputs**: every model input whose column is in the log is read from it (zero-order
  hold by default, ``[fit] interp``), the others come from the scenario's ``[inputs]``; an
  input mapped to a column in ``[fit.columns]`` must be in the log (an error, not a silent
  fallback to the scenario's input);
* the **measurements**: the channels named in ``[fit.sigma]`` (or ``[fit.weights]``), states
  or derived quantities of the model, converted to the model's units;
* the **initial state**: the scenario's ``[initial]``, with the measured states taken from the
  log's first row; the simulation starts at the log's first time.

A free parameter's start value and finite bounds are at most :data:`MAX_FIT_VALUE` in
magnitude (larger ones overflow the fit's scaling).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, shown
from ..models.param_names import parse_name
from .fit_params import FreeParam, get_value

__all__ = ["Experiment", "free_params", "experiment", "unit_warnings", "unit_of", "time_unit",
           "MS_STEP", "MS_SPAN", "DEG_MAX", "DEG_STEP", "MM_RATE", "MM_SPEED", "MAX_FIT_VALUE"]

#: Largest magnitude of a free parameter's start value and of a finite bound (larger ones
#: overflow the fit's scaling of the parameters; no robot parameter in SI units comes near).
MAX_FIT_VALUE = 1e15


@dataclass(frozen=True)
class Experiment:
    """One log, ready for the estimator.

    ``x0`` (n_x,) initial state at ``t[0]``; ``inputs`` the model's input signals in its input
    order; ``t`` (n,) sample times [s], strictly increasing; ``channels`` the k measured names
    (states or derived quantities); ``y`` (n, k) measured values in the model's units;
    ``sigma`` (k,) noise levels (standard deviations) in the same units; ``segments`` the
    number of shooting segments S ≥ 1; ``name`` for reports; ``x0_free`` the indices of the
    initial states fitted too (nuisance parameters starting at ``x0``; e.g. the measured
    ones, whose first sample is as noisy as the others).
    """

    x0: np.ndarray
    inputs: tuple
    t: np.ndarray
    channels: tuple[str, ...]
    y: np.ndarray
    sigma: np.ndarray
    segments: int = 1
    name: str = "log"
    x0_free: tuple[int, ...] = ()


#: Units of the parameter classes that declare none (``units`` class attribute).
_UNITS = {"BicycleParams": {"d": "m", "b": "m", "r": "m"},
          "TrailerParams": {"L": "m", "Lh": "m", "x_icr": "m"}}


def unit_of(params, path) -> str:
    """The unit of the pytree field ``path`` of ``params``: the parameter class's ``units``
    (or :data:`_UNITS`), ``""`` where none is known."""
    obj = params
    for k in path[:-1]:
        obj = getattr(obj, k)
    cls = type(obj)
    units = getattr(cls, "units", None) or _UNITS.get(cls.__name__, {})
    return units.get(path[-1], "")


def free_params(scn, names: Sequence[str], spec, where: str) -> list[FreeParam]:
    """The :class:`~.fit_params.FreeParam` of ``names`` with their start values (from
    ``[params]``, or the robot table: :func:`.fit_names.wheeled_targets`), bounds and units."""
    w = f"{where}.params"
    origin = "the robot table" if scn.model.plant.name == "wheeled" else "[params]"
    if scn.model.plant.name == "wheeled" and scn.robot is not None:
        from .fit_names import wheeled_targets

        targets = wheeled_targets(scn, names, w)
    else:
        targets = []
        for n in names:
            path, idx = parse_name(n, w)
            start = get_value(scn.params, path, idx, n, w)
            targets.append({"name": n, "path": path, "index": idx, "start": start,
                            "unit": unit_of(scn.params, path), "link": None})
        seen: dict = {}
        for t in targets:                      # two names setting one entry: l[0] and l[0,1]
            for i in (t["index"] or (None,)):
                key = (t["path"], i)
                clash = [k for k in seen if k[0] == t["path"] and (
                    i is None or k[1] is None or k[1] == i)]
                if clash:
                    raise InputError(f"{seen[clash[0]]!r} and {t['name']!r} both set "
                                     f"{'.'.join(t['path'])}"
                                     + (f"[{i}]" if i is not None else "")
                                     + "; free only one of them", w)
                seen[key] = t["name"]
    out = []
    for t in targets:
        n, start = t["name"], float(t["start"])
        if not abs(start) <= MAX_FIT_VALUE:
            raise InputError(f"the start value {n} = {start:g} (from {origin}); a free "
                             f"parameter's start value is at most {MAX_FIT_VALUE:g} in "
                             "magnitude", f"{where}.params")
        lo, hi = spec.bounds.get(n, (-math.inf, math.inf))
        if not lo < start < hi:
            raise InputError(f"the start value {n} = {start:g} (from {origin}) is not "
                             f"strictly inside its bounds [{lo:g}, {hi:g}]",
                             f"{where}.bounds.{n}")
        out.append(FreeParam(n, t["path"], t["index"], start, lo, hi, t["unit"], t["link"]))
    for n in spec.bounds:
        if n not in names:
            raise InputError(f"bounds for {n!r}, which is not a free parameter (free: "
                             f"{', '.join(names)})", f"{where}.bounds.{n}")
    return out


#: Thresholds of the unit warnings (docs/calibration.md, "Units"): a time column without a
#: unit whose median step is ≥ 1 and whose span exceeds 1000 looks like milliseconds; an
#: angle (model unit rad) whose largest magnitude exceeds 1.5 turns (3π) or whose median
#: non-zero step between samples exceeds 0.5 looks like degrees; a length (m) whose median
#: rate |Δ/Δt| exceeds 20 (per second), or a speed (m/s) whose magnitude exceeds 20, looks
#: like millimetres.
MS_STEP, MS_SPAN = 1.0, 1000.0
DEG_MAX, DEG_STEP = 3 * math.pi, 0.5
MM_RATE, MM_SPEED = 20.0, 20.0


def time_unit(file: Path, time: str) -> str | None:
    """The unit in the CSV header of the time column (``None``: none written)."""
    from ..inputs import logs
    from ..inputs._text import csv_rows

    for _, row in csv_rows(logs._read_text(file).splitlines(), str(file)):
        if row[0].lstrip().startswith("#"):
            continue
        for cell in row:
            m = logs._HEADER.match(cell)
            if m is not None and m.group(1) == time:
                return m.group(2) or None
        return None
    return None


def unit_warnings(where: str, values, unit: str, t) -> list[str]:
    """Warnings for a column read without a unit and taken in the model's ``unit`` whose
    values look like another unit (the thresholds above): ``values`` (n,), ``t`` (n,) [s as
    assumed]. ``unit`` ``"s"`` checks ``values`` as the time column itself."""
    v = np.asarray(values, float)
    out = []
    if v.size < 2:
        return out
    if unit == "s":
        step, span = float(np.median(np.diff(v))), float(v[-1] - v[0])
        if step >= MS_STEP and span > MS_SPAN:
            out.append(f"{where}: the time column has no unit and its median step is {step:g} "
                       f"over a span of {span:g}: this looks like milliseconds, not seconds; "
                       "if so, write its header as 't [ms]'")
        return out
    d = np.abs(np.diff(v))
    if unit == "rad":
        big = float(np.max(np.abs(v)))
        nz = d[d > 0]
        med = float(np.median(nz)) if nz.size else 0.0
        if big > DEG_MAX or med > DEG_STEP:
            why = (f"values up to {big:g} (beyond 1.5 turns, 3π = {DEG_MAX:.3g} rad)"
                   if big > DEG_MAX else f"a median step of {med:g} between samples")
            out.append(f"{where}: no unit, taken as rad, but {why} look like degrees; if so, "
                       "write its header as 'name [deg]' (an unwrapped angle of several turns "
                       "is fine as it is)")
    elif unit == "m":
        dt = np.diff(np.asarray(t, float))
        rate = float(np.median(d / dt)) if dt.size else 0.0
        if rate > MM_RATE:
            out.append(f"{where}: no unit, taken as m, but it changes at a median {rate:g} per "
                       "second (a robot at that many m/s is unlikely): this looks like "
                       "millimetres; if so, write its header as 'name [mm]'")
    elif unit == "m/s":
        big = float(np.max(np.abs(v)))
        if big > MM_SPEED:
            out.append(f"{where}: no unit, taken as m/s, but values up to {big:g} look like "
                       "mm/s; if so, write its header as 'name [mm/s]'")
    return out


def experiment(scn, spec, file: Path, name: str, assumed: list,
               warnings: list | None = None, where: str | None = None):
    """One log as an :class:`Experiment` (module docstring). Every unit assumed
    (a column, the time column included, read without a unit) is appended to ``assumed``;
    every column whose values look like another unit (:func:`unit_warnings`) to
    ``warnings``. Errors name the log (its file, line and column) or the ``[fit]`` key at
    ``where`` (default ``"<scenario file>: fit"``)."""
    from ..inputs._text import names_shown, quoted
    from ..inputs.logs import convert, read_log
    from ..inputs.signals import Table

    where = where or f"{scn.source}: fit"

    warns = warnings if warnings is not None else []
    model = scn.model
    from ..inputs.bags import check_recording, is_bag, read_bag

    f = str(file)
    if is_bag(file):
        check_recording(file)                       # a FIFO refused before the topics
        if not spec.topics:
            raise InputError("a rosbag2/MCAP log: name the topics to read in [fit] topics = "
                             "[\"/odom\", ...]", f"{where}.topics")
        log = read_bag(file, spec.topics)
        t = np.asarray(log.t)                       # header stamps, in s
    else:
        log = read_log(file, time=spec.time)
        t = np.asarray(log.t)
        tu = time_unit(Path(file), spec.time)
        given = spec.columns.get(spec.time, (spec.time, None))[1]
        if tu is not None and given is not None and tu.replace(" ", "") != given.replace(" ",
                                                                                        ""):
            raise InputError(f"unit mismatch: the header says {quoted(tu)}, [fit.columns] says "
                             f"{given!r}", f"{f}: column {spec.time!r}")
        if tu is None and given is not None:
            t = convert(t, given, "s", f"{f}: column {spec.time!r} (time)")
        elif tu is None:
            assumed.append(f"{f}: time column {spec.time!r} has no unit; taken as 's'")
            warns += unit_warnings(f"{f}: column {spec.time!r}", t, "s", t)

    def column(mname: str, munit: str, why: str):
        col, unit = spec.columns.get(mname, (mname, None))
        if col not in log.names:
            return None, col
        hu = log.unit(col)
        if hu is not None and unit is not None and hu.replace(" ", "") != unit.replace(" ", ""):
            raise InputError(f"unit mismatch: the header says {quoted(hu)}, [fit.columns] says "
                             f"{unit!r}", f"{f}: column {col!r}")
        u = hu or unit
        if u is None:
            assumed.append(f"{f}: column {col!r} has no unit; taken as {munit!r} ({why})")
            warns.extend(unit_warnings(f"{f}: column {col!r} ({why})", log[col], munit, t))
            return log[col], col
        return convert(log[col], u, munit, f"{f}: column {col!r} ({why})"), col

    inputs = []
    for n, u in zip(model.input_names, model.input_units):
        vals, col = column(n, u, f"input {n}")
        if vals is None and n in spec.columns:
            raise InputError(f"missing column {shown(col)}, which [fit.columns] names for the "
                             f"input {n}; the log has {names_shown(log.names)} (remove the "
                             "mapping to take the input from the scenario's [inputs])", f)
        if vals is None:
            if n not in scn.inputs:
                raise InputError(f"missing column {col!r}: the input {n} is neither in the log "
                                 "nor in the scenario's [inputs]", f)
            if not isinstance(scn.inputs[n], Table):
                raise InputError(f"the input {n} is not in the log and the scenario gives it as "
                                 f"a {type(scn.inputs[n]).__name__.lower()}; a fit takes an "
                                 "input from the log, or from [inputs] as a number or a table",
                                 f"{scn.source}: inputs.{n}")
            inputs.append(scn.inputs[n])
        else:
            inputs.append(Table(t, np.asarray(vals), spec.interp))
    names_all = list(model.state_names) + list(model.derived_names)
    units_all = list(model.state_units) + list(model.derived_units)
    channels, ys = [], []
    for ch in spec.sigma:
        if ch not in names_all:
            from ..errors import suggest

            raise InputError(f"{ch!r} is neither a state nor a derived quantity of the "
                             f"{model.plant.name} model{suggest(ch, names_all)}",
                             f"{where}.sigma.{ch}")
        vals, col = column(ch, units_all[names_all.index(ch)], f"measured {ch}")
        if vals is None:
            raise InputError(f"missing column {shown(col)} (the measured channel {ch}, "
                             f"[fit.sigma]); the log has {names_shown(log.names)}", f)
        channels.append(ch)
        ys.append(vals)
    if not channels:
        raise InputError("no measured channel: name them with their noise levels in "
                         "[fit.sigma] (e.g. x = 0.01)", f"{where}.sigma")
    if t.size < 3:
        raise InputError(f"{t.size} samples; a fitted log needs at least 3", f)
    if spec.segments is not None and t.size - 1 < 2 * spec.segments:
        raise InputError(f"segments = {spec.segments} over the {t.size} samples of {f}; each "
                         "segment needs at least 2 samples", f"{where}.segments")
    x0 = np.array([float(scn.x0.get(n, 0.0)) for n in model.state_names])
    free0 = []
    for ch, y in zip(channels, ys):
        if ch in model.state_names:
            x0[model.state_names.index(ch)] = y[0]
            free0.append(model.state_names.index(ch))
    sigma = np.array([spec.sigma[c] for c in channels])
    return Experiment(x0=x0, inputs=tuple(inputs), t=t, channels=tuple(channels),
                      y=np.column_stack(ys), sigma=sigma, segments=spec.segments or 1, name=name,
                      x0_free=tuple(sorted(free0)))
