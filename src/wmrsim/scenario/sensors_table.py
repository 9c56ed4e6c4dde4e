"""The ``[sensors]`` table of a scenario file: one sub-table per sensor.

::

    [sensors.gps]
    type = "gnss"          # gyro | accelerometer | gnss | range_bearing | encoders | lidar
    rate_hz = 5
    sigma = 0.5
    dropout = 0.1
    seed = 2

Each sub-table's name is the sensor's (its stream file ``sensors/<name>.csv``: letters,
digits, ``_`` and ``-``); ``type`` picks the device of :mod:`wmrsim.sensors` and the other
keys are that device's settings (:data:`KEYS`; units as in docs/sensors.md). Reading is strict,
as the rest of the file: an unknown type or key, a value of the wrong kind, encoders on a model
without wheel spin rates — an :class:`~wmrsim.errors.InputError` naming
``sensors.<name>.<key>``, the value and what was expected (with a suggestion for a near
miss). Numbers may be arithmetic of numbers and ``pi`` (:mod:`wmrsim.expr`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

from ..errors import InputError, check_keys, shown, suggest
from ..expr import parse_quantity

__all__ = ["KEYS", "TYPES", "sensors_from_table", "MAX_SENSORS"]

#: The keys every sensor takes.
COMMON = ("type", "rate_hz", "seed")

#: type → its own keys (besides :data:`COMMON`).
KEYS: dict[str, tuple[str, ...]] = {
    "gyro": ("noise_density", "bias_walk", "bias"),
    "accelerometer": ("noise_density", "bias_walk", "bias", "gravity"),
    "gnss": ("sigma", "latency", "dropout", "mount"),
    "range_bearing": ("landmarks", "sigma_range", "sigma_bearing", "max_range", "fov", "mount"),
    "encoders": ("ticks_per_rev", "wheels", "slip"),
    "lidar": ("beams", "fov", "max_range", "sigma", "polygons", "mount"),
}
#: The sensor types.
TYPES = tuple(KEYS)
#: Most sensors in one scenario.
MAX_SENSORS = 32

_REQUIRED = {"gnss": ("sigma",), "range_bearing": ("landmarks",),
             "encoders": ("ticks_per_rev",), "lidar": ("beams", "fov", "max_range", "polygons")}
_INTS = ("seed", "beams", "ticks_per_rev")
_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


def _number(v, where):
    return float(parse_quantity(v, where).value)


def _int(v, where):
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError(f"{shown(v)}; expected a whole number", where)
    if v < 0 or v >= 2**63:
        raise InputError(f"{v}; expected a whole number from 0 to 2⁶³ − 1", where)
    return v


def _points(v, where, what="[x, y] points"):
    if not isinstance(v, list) or not v:
        raise InputError(f"{shown(v)}; expected a list of {what}", where)
    out = []
    for i, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2:
            raise InputError(f"{shown(p)}; expected [x, y] [m]", f"{where}[{i}]")
        out.append((_number(p[0], f"{where}[{i}][0]"), _number(p[1], f"{where}[{i}][1]")))
    return out


def _value(key: str, v, where: str, kind: str):
    """One setting read from the file (numbers, ints, points, names) as the device takes it."""
    if key in _INTS:
        return _int(v, where)
    if key == "mount":
        if not isinstance(v, list) or len(v) != 2:
            raise InputError(f"{shown(v)}; expected [r_x, r_y] [m, body frame]", where)
        return (_number(v[0], f"{where}[0]"), _number(v[1], f"{where}[1]"))
    if key == "bias" and kind == "accelerometer":
        if not isinstance(v, list) or len(v) != 3:
            raise InputError(f"{shown(v)}; expected three biases [b_x, b_y, b_z] [m/s²]", where)
        return tuple(_number(b, f"{where}[{i}]") for i, b in enumerate(v))
    if key == "landmarks":
        return tuple(_points(v, where))
    if key == "polygons":
        if not isinstance(v, list) or not v:
            raise InputError(f"{shown(v)}; expected a list of polygons, each a list of "
                             "[x, y] vertices [m]", where)
        return tuple(tuple(_points(p, f"{where}[{i}]", "[x, y] vertices"))
                     for i, p in enumerate(v))
    if key == "wheels":
        if not isinstance(v, list) or not all(isinstance(w, str) and w for w in v):
            raise InputError(f"{shown(v)}; expected a list of wheel names", where)
        return tuple(v)
    return _number(v, where)


def _device(kind: str, name: str, settings: dict):
    from ..sensors import Accelerometer, Encoders, Gnss, Gyro, Lidar, RangeBearing

    cls = {"gyro": Gyro, "accelerometer": Accelerometer, "gnss": Gnss,
           "range_bearing": RangeBearing, "encoders": Encoders, "lidar": Lidar}[kind]
    return cls(name=name, **settings)


def sensors_from_table(data, model, t_span=None, where: str = "sensors") -> dict:
    """The sensors of a ``[sensors]`` table (module docstring): name → device of
    :mod:`wmrsim.sensors`, in the file's order. ``model``: the scenario's model (encoders'
    wheels are looked up in it, :func:`wmrsim.sensors.encoders.spin_sources`); ``t_span``
    ``(t0, t1)`` [s]: with it, a sensor whose stream would exceed
    :data:`wmrsim.sim.solvers.MAX_OUTPUT_VALUES` numbers is refused. :class:`InputError` at
    ``sensors.<name>.<key>`` for anything else."""
    from ..sim.solvers import MAX_OUTPUT_VALUES

    if not isinstance(data, Mapping) or not data:
        raise InputError(f"{shown(data)}; expected one table per sensor, [sensors.<name>] "
                         "with a type", where)
    if len(data) > MAX_SENSORS:
        raise InputError(f"{len(data)} sensors; at most {MAX_SENSORS} are allowed", where)
    out = {}
    for name, table in data.items():
        at = f"{where}.{name}"
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise InputError(f"sensor name {shown(name)}; expected 1 to 64 letters, digits, _ "
                             "or - (it names the file sensors/<name>.csv)", at)
        if not isinstance(table, Mapping):
            raise InputError(f"{shown(table)}; expected a table with a type and its settings",
                             at)
        kind = table.get("type")
        if kind is None:
            raise InputError(f"missing key 'type' (one of {', '.join(TYPES)})", at)
        if not isinstance(kind, str) or kind not in KEYS:
            raise InputError(f"type = {shown(kind)}{suggest(str(kind), TYPES)}; expected one "
                             f"of {', '.join(TYPES)}", f"{at}.type")
        check_keys(table, COMMON + KEYS[kind], f"{at} (a {kind})")
        if "rate_hz" not in table:
            raise InputError("missing key 'rate_hz' [Hz]", at)
        for key in _REQUIRED.get(kind, ()):
            if key not in table:
                raise InputError(f"missing key {key!r} (a {kind} needs "
                                 f"{', '.join(_REQUIRED[kind])})", at)
        settings = {k: _value(k, v, f"{at}.{k}", kind) for k, v in table.items() if k != "type"}
        try:
            dev = _device(kind, name, settings)
            if kind == "encoders":
                dev.sources(model)
        except InputError as e:  # the device names "<name>.<key>": the file's key is longer
            w = e.where or ""
            raise InputError(e.detail, f"{where}.{w}" if w.startswith(f"{name}.") else at) from None
        if t_span is not None:
            rows = math.floor((t_span[1] - t_span[0]) * dev.rate_hz) + 1
            cols = 2 * _columns(kind, dev, model) + 1
            if rows * cols > MAX_OUTPUT_VALUES:
                raise InputError(f"{rows} samples × {cols} columns exceed {MAX_OUTPUT_VALUES} "
                                 "numbers; lower rate_hz", f"{at}.rate_hz")
        out[name] = dev
    return out


def _columns(kind: str, dev, model) -> int:
    """How many value columns the sensor's stream has (range–bearing: per landmark seen)."""
    if kind == "accelerometer":
        return 3
    if kind in ("gnss",):
        return 2
    if kind == "range_bearing":
        return 3 * len(dev.landmarks)
    if kind == "encoders":
        return 2 * len(dev.sources(model))
    if kind == "lidar":
        return dev.beams
    return 1
