"""From a scenario's ``robot``, ``[params]`` and ``[options]`` to a model and its parameters.

Models know physics, not file formats: this module turns the file's tables into a model
object, its parameter pytree and its *look* (drawing options that are not physics, e.g. the
drawn sizes of trailers). Each registered model names its reader in :mod:`wmrsim.registry`;
:func:`read_generic` serves any model whose options are its dataclass fields and whose
parameters are the fields of its parameter pytree — a new model needs no reader of its own.

Every error is an :class:`~wmrsim.errors.InputError` naming ``params.<key>`` or
``options.<key>``; values may be arithmetic of numbers and ``pi`` (:mod:`wmrsim.expr`).
Renamed keys are still read, with a :class:`~wmrsim.errors.DeprecatedKeyWarning` naming the
new key (:data:`RENAMED_PARAMS`).
"""

from __future__ import annotations

import dataclasses
import math
import typing
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import DeprecatedKeyWarning, InputError, shown, suggest
from ..expr import parse_quantity
from ..friction import get_friction_law
from ..kinematics.constraints import check_layout
from ..kinematics.robot import Robot
from ..models.base import Model
from ..models.bicycle import Bicycle, BicycleParams
from ..models.skid_steer import AbstractSkidSteer
from ..models.trailers import GUIDE_L, GUIDE_LH, TrailerParams, Trailers
from ..models.wheeled import DRIVE_MODES, STEERING_MODES, WheeledRobot
from ..viz.trailers import TRACTOR_SIZE, TRAILER_SIZE, TrailerSizes

__all__ = ["ModelSetup", "Reader", "read_generic", "read_bicycle", "read_wheeled",
           "read_trailers", "read_skid_steer", "RENAMED_PARAMS", "renamed", "MAX_TRAILERS",
           "BICYCLE_PARAMS", "WHEELED_OPTIONS", "TRAILER_PARAMS", "TRAILER_OPTIONS",
           "SKID_STEER_OPTIONS", "SKID_STEER_PARAMS", "SLIP_PARAMS", "FRICTION_TABLES"]

#: Most trailers of a chain (``options.N``, or the length of ``L``/``Lh``).
MAX_TRAILERS = 1000

#: Parameter keys renamed for one name per concept: old key → new key, per model name.
RENAMED_PARAMS: dict[str, dict[str, str]] = {"trailers": {"x_ICR": "x_icr"}}

#: The keys each reader accepts (docs/scenarios.md documents every one; a test checks).
BICYCLE_PARAMS = ("d", "b", "r")
WHEELED_OPTIONS = ("steering", "drive", "strict")
TRAILER_PARAMS = ("L", "Lh", "x_icr")
TRAILER_OPTIONS = ("N", "jackknife", "jackknife_limit", "tractor_size", "trailer_size")
SKID_STEER_OPTIONS = ("friction", "lateral", "work")
SKID_STEER_PARAMS = ("m", "I", "r", "c", "a", "b", "x_icr", "g")
#: Added for the wheel-slip model (``skid_steer_slip``).
SLIP_PARAMS = ("J_w", "b_w")
#: Tables of friction-law parameters under ``[params]`` of the skid-steer models.
FRICTION_TABLES = ("friction", "lateral")


@dataclass(frozen=True)
class ModelSetup:
    """What a reader builds: the model (structure), its parameter pytree, and its look
    (drawing options for :mod:`wmrsim.viz`, or None)."""

    model: Model
    params: object
    look: object = None


#: ``reader(model_class, robot, params, options, robot_where) -> ModelSetup``.
Reader = Callable[[type, Robot | None, Mapping, Mapping, str], ModelSetup]


def renamed(model_name: str, table: Mapping, where: str = "params") -> dict:
    """``table`` with renamed keys (:data:`RENAMED_PARAMS`) under their new names, warning once
    per key; an error when both the old and the new key are given."""
    out = dict(table)
    for old, new in RENAMED_PARAMS.get(model_name, {}).items():
        if old in out:
            if new in out:
                raise InputError(f"give {new} only ({old} is its old name)", f"{where}.{old}")
            warnings.warn(f"{where}.{old} is deprecated: write {where}.{new} (the same value; "
                          "one name across the models)", DeprecatedKeyWarning, stacklevel=3)
            out[new] = out.pop(old)
    return out


def _num(v, where: str, positive: bool = False) -> float:
    return parse_quantity(v, where, positive=positive).value


def _no_robot(cls, robot, robot_where: str, hint: str = "") -> None:
    if robot is not None:
        raise InputError(f"the {cls.name} model takes no robot table{hint}", robot_where)


def _option_value(f: dataclasses.Field, hint, v, where: str):
    if hint is bool:
        if not isinstance(v, bool):
            raise InputError(f"{f.name} = {shown(v)}; expected true or false", where)
        return v
    if hint is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"{f.name} = {shown(v)}; expected a whole number", where)
        return v
    if hint is float:
        return _num(v, where)
    if hint is str:
        if not isinstance(v, str):
            raise InputError(f"{f.name} = {shown(v)}; expected a string", where)
        return v
    raise InputError(f"option {shown(f.name)} cannot be set from a file", where)


def read_generic(cls: type[Model], robot: Robot | None, params: Mapping, options: Mapping,
                 robot_where: str = "robot") -> ModelSetup:
    """Any model without a reader of its own: ``[options]`` set the model's dataclass fields
    (bool, int, float or str), ``[params]`` the fields of its parameter pytree (numbers, or
    lists of numbers for array fields). No robot table."""
    _no_robot(cls, robot, robot_where)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init} \
        if dataclasses.is_dataclass(cls) else {}
    kw = {}
    for k, v in options.items():
        if not fields:
            raise InputError(f"the {cls.name} model takes no options", f"options.{k}")
        if k not in fields:
            raise InputError(f"unknown option {shown(k)}{suggest(k, fields)}; the {cls.name} "
                             f"model's options: {', '.join(fields)}", f"options.{k}")
        kw[k] = _option_value(fields[k], hints.get(k), v, f"options.{k}")
    model = cls(**kw)
    p = model.default_params()
    names = [f.name for f in dataclasses.fields(p)] if dataclasses.is_dataclass(p) else []
    vals = {}
    for k, v in renamed(cls.name, params).items():
        if not names:
            raise InputError(f"the {cls.name} model takes no params", f"params.{k}")
        if k not in names:
            raise InputError(f"unknown key {shown(k)}{suggest(k, names)}; the {cls.name} model's "
                             f"parameters are {', '.join(names)}", f"params.{k}")
        if isinstance(v, list):
            vals[k] = np.array([_num(e, f"params.{k}[{i}]") for i, e in enumerate(v)])
        else:
            vals[k] = _num(v, f"params.{k}")
    if vals:
        p = dataclasses.replace(p, **vals)
    model.validate_params(p)
    return ModelSetup(model, p)


def read_bicycle(cls: type[Bicycle], robot, params, options, robot_where="robot"):
    """``robot`` (optional): a car-like table — a tricycle, or a car with an Ackermann front
    group — read by :meth:`Bicycle.from_robot` (which says what it assumes); ``[params]``:
    ``d``, ``b``, ``r`` [m] override it. No options."""
    for k in options:
        raise InputError("the bicycle model takes no options", f"options.{k}")
    try:
        model = cls.from_robot(robot) if robot is not None else cls()
    except InputError as e:  # a layout the bicycle model cannot use: name the robot key
        raise type(e)(e.detail, robot_where) from None
    p = model.default_params()
    vals = {k: float(getattr(p, k)) for k in BICYCLE_PARAMS}
    for k, v in params.items():
        if k not in vals:
            raise InputError(f"unknown key {k!r}{suggest(k, vals)}; the bicycle model's "
                             "parameters are d, b, r (m)", "params")
        vals[k] = _num(v, f"params.{k}")
    p = BicycleParams(**vals)
    model.validate_params(p)
    return ModelSetup(model, p)


def read_wheeled(cls: type[WheeledRobot], robot, params, options, robot_where="robot"):
    """``robot`` (required; its layout is checked); ``[options]``: ``steering`` =
    ``"angle"`` | ``"rate"``, ``drive`` = ``"wheels"`` (spin rates of the driven wheels) |
    ``"body"`` (``v`` and ``beta_s``, car-like tables), ``strict`` (bool, default false: a run
    whose wheels slip beyond the solver tolerance fails). The numbers come from the robot
    table, so no ``[params]``."""
    for k in params:
        raise InputError("the wheeled model takes its numbers from the robot table; set "
                         "them under the robot's [parameters]", f"params.{k}")
    allowed = WHEELED_OPTIONS
    for k in options:
        if k not in allowed:
            raise InputError(f"unknown option {k!r}{suggest(k, allowed)}; the wheeled model's "
                             f"options: {', '.join(allowed)}", f"options.{k}")
    check_layout(robot, robot_where)
    steering = options.get("steering", "angle")
    if steering not in STEERING_MODES:
        raise InputError(f"steering = {steering!r}; expected one of "
                         f"{', '.join(STEERING_MODES)}", "options.steering")
    drive = options.get("drive", "wheels")
    if drive not in DRIVE_MODES:
        raise InputError(f"drive = {drive!r}; expected one of {', '.join(DRIVE_MODES)}",
                         "options.drive")
    strict = options.get("strict", False)
    if not isinstance(strict, bool):
        raise InputError(f"strict = {strict!r}; expected true or false", "options.strict")
    try:
        model = cls(robot, steering=steering, drive=drive, strict=strict)
    except InputError as e:  # e.g. body inputs on a layout that is not car-like
        raise InputError(e.detail, f"options.{e.where}") from None
    return ModelSetup(model, model.default_params())


def read_trailers(cls: type[Trailers], robot, params, options, robot_where="robot"):
    """``[params]``: ``L``, ``Lh`` — a list with one length per trailer [m], or one number for
    every trailer (then ``options.N`` gives N); ``x_icr`` [m] (default 0; ``x_ICR`` is its
    old name). Without ``L``/``Lh`` Guide 1's Table III values (0.66 m, 0.2 m) are used.
    ``[options]``: ``N`` (number of trailers; default: the length of the lists, else 2),
    ``jackknife`` (bool, default true), ``jackknife_limit`` [rad] (default ``"pi/2"``),
    ``tractor_size = [length, width]`` [m] (default [0.508, 0.430]), ``trailer_size`` =
    ``[length, width]`` for every trailer or a list of N such pairs (default [0.66, 0.60]) —
    the sizes are the look (:class:`~wmrsim.viz.trailers.TrailerSizes`). No robot table.
    """
    _no_robot(cls, robot, robot_where, "; give the chain under [params] (L, Lh, x_icr)")
    params = renamed(cls.name, params)
    pk, ok = TRAILER_PARAMS, TRAILER_OPTIONS
    for k in params:
        if k not in pk:
            raise InputError(f"unknown key {shown(k)}{suggest(k, pk)}; the trailers model's "
                             "parameters are L, Lh (m, one per trailer), x_icr (m)", "params")
    for k in options:
        if k not in ok:
            raise InputError(f"unknown key {shown(k)}{suggest(k, ok)}; the trailers model's "
                             f"options are {', '.join(ok)}", "options")

    def vec(k):
        if k not in params:
            return None
        v = params[k]
        if isinstance(v, list) and len(v) > MAX_TRAILERS:
            raise InputError(f"{len(v)} values; at most {MAX_TRAILERS} trailers",
                             f"params.{k}")
        if isinstance(v, list):
            return [_num(e, f"params.{k}[{i}]") for i, e in enumerate(v)]
        return _num(v, f"params.{k}")

    L, Lh = vec("L"), vec("Lh")
    n = options.get("N")
    if n is not None and (isinstance(n, bool) or not isinstance(n, int)
                          or not 0 <= n <= MAX_TRAILERS):
        raise InputError(f"N = {shown(n)}; expected a whole number of trailers from 0 to "
                         f"{MAX_TRAILERS}", "options.N")
    for k, v in (("L", L), ("Lh", Lh)):
        if isinstance(v, list):
            if n is not None and len(v) != n:
                raise InputError(f"{k} has {len(v)} values but N = {n}; give one per "
                                 "trailer", f"params.{k}")
            n = len(v)
    if n is None:
        if L is not None or Lh is not None:
            raise InputError("L and Lh are single numbers: give the number of trailers "
                             "as options.N, or list one value per trailer", "params")
        n = 2
    vals = {}
    for k, v, d in (("L", L, GUIDE_L), ("Lh", Lh, GUIDE_LH)):
        vals[k] = np.full(n, d if v is None else v) if not isinstance(v, list) else \
            np.asarray(v, dtype=float)
    x_icr = _num(params["x_icr"], "params.x_icr") if "x_icr" in params else 0.0

    jk = options.get("jackknife", True)
    if not isinstance(jk, bool):
        raise InputError(f"jackknife = {shown(jk)}; expected true or false", "options.jackknife")
    lim = _num(options.get("jackknife_limit", "pi/2"), "options.jackknife_limit")
    if not (0 < lim < math.pi):
        raise InputError(f"jackknife_limit = {lim:g} rad; expected an angle in (0, π) "
                         "(e.g. \"pi/2\")", "options.jackknife_limit")

    def size(v, where):
        if not isinstance(v, list) or len(v) != 2:
            raise InputError(f"got {shown(v)}; expected [length, width] in m", where)
        return tuple(_num(e, f"{where}[{j}]", positive=True) for j, e in enumerate(v))

    tractor = size(options["tractor_size"], "options.tractor_size") \
        if "tractor_size" in options else TRACTOR_SIZE
    ts = options.get("trailer_size", list(TRAILER_SIZE))
    if isinstance(ts, list) and ts and all(isinstance(e, list) for e in ts):
        if len(ts) != n:
            raise InputError(f"{len(ts)} sizes for N = {n} trailers; give one [length, "
                             "width] for all or one per trailer", "options.trailer_size")
        trailers = tuple(size(e, f"options.trailer_size[{i}]") for i, e in enumerate(ts))
    else:
        trailers = (size(ts, "options.trailer_size"),) * n
    p = TrailerParams(vals["L"], vals["Lh"], float(x_icr))
    model = cls(n, jackknife=jk, jackknife_limit=lim)
    model.validate_params(p)
    return ModelSetup(model, p, TrailerSizes(tractor, trailers))


def read_skid_steer(cls: type[AbstractSkidSteer], robot, params, options, robot_where="robot"):
    """``[options]``: ``friction`` (law name, default the model's: ``"lugre"``, or
    ``"tire_lugre"`` for the slip model), ``lateral`` (law name or ``"none"``, default),
    ``work`` (bool). ``[params]``: ``m, I, r, c, a, b, x_icr, g`` (+ ``J_w, b_w`` for the slip
    model); ``b`` defaults to ``a`` when only ``a`` is given; ``[params.friction]`` and
    ``[params.lateral]``: the laws' parameters (defaults: each law's). No robot table."""
    _no_robot(cls, robot, robot_where, " (its geometry comes from [params]: m, I, r, c, a, b)")
    allowed_opts = SKID_STEER_OPTIONS
    for k in options:
        if k not in allowed_opts:
            raise InputError(f"unknown option {shown(k)}{suggest(k, allowed_opts)}; the "
                             f"{cls.name} model's options: {', '.join(allowed_opts)}",
                             f"options.{k}")
    fname = options.get("friction", cls.default_friction)
    law_cls = get_friction_law(fname, "options.friction")
    lname = options.get("lateral", "none")
    lat_cls = None if lname == "none" else get_friction_law(lname, "options.lateral")
    work = options.get("work", False)
    if not isinstance(work, bool):
        raise InputError(f"work = {shown(work)}; expected true or false", "options.work")
    if law_cls.needs_wheel_spin and not cls.slip:
        raise InputError(f"the {fname} law works on wheel slip and needs wheel-spin "
                         "states: use model = \"skid_steer_slip\"", "options.friction")
    if lat_cls is not None and lat_cls.needs_wheel_spin:
        raise InputError(f"the {lname} law needs wheel spin; it cannot be the lateral law",
                         "options.lateral")
    scalars = SKID_STEER_PARAMS + (SLIP_PARAMS if cls.slip else ())
    keys = scalars + FRICTION_TABLES
    vals: dict[str, float] = {}
    for k, v in params.items():
        if k not in keys:
            raise InputError(f"unknown key {shown(k)}{suggest(k, keys)}; the {cls.name} "
                             f"model's parameters are {', '.join(scalars)} and the tables "
                             "friction, lateral", f"params.{k}")
        if k in ("friction", "lateral"):
            continue
        if isinstance(v, Mapping):
            raise InputError(f"expected a number [{cls.params_class.units[k]}]",
                             f"params.{k}")
        vals[k] = _num(v, f"params.{k}")
    if "a" in vals and "b" not in vals:
        vals["b"] = vals["a"]
    law, pf = law_cls.from_mapping(params.get("friction", {}), "params.friction")
    lat = pl = None
    if lat_cls is not None:
        lat, pl = lat_cls.from_mapping(params.get("lateral", {}), "params.lateral")
    elif "lateral" in params:
        raise InputError("lateral friction parameters given, but options.lateral is "
                         "\"none\"; name a lateral law in [options]", "params.lateral")
    model = cls(friction=law, lateral=lat, work=work)
    p = cls.params_class(**vals, friction=pf, lateral=pl)
    model.validate_params(p)
    return ModelSetup(model, p)
