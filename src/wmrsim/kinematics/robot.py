"""A robot as a wheel table: reference point P, wheels, steering groups, parameter values.

Robot files (TOML) look like::

    name = "omni5"
    description = "five omni wheels on a circle of radius R"
    [parameters]          # numbers for the symbols used in the table (m)
    R = 0.2
    r = 0.04
    [[wheels]]
    name = "1"
    type = "swedish"      # fixed | steered | castor | swedish | spherical
    alpha = "0"           # numbers or expressions of numbers, pi and parameters
    beta = 0
    l = "R"
    r = "r"
    gamma = 0

A wheel may give its position as ``x``, ``y`` (m) and ``heading`` (rad, the rolling direction
from the body x axis) instead of ``alpha``, ``l``, ``beta``; see docs/kinematics.md.

Steered wheels are steered by a steering group. By default each steered wheel is its own
group (named after the wheel). Mechanically coupled wheels are declared together::

    [[steering]]
    name = "front"
    type = "ackermann"    # linked: same angle for all; ackermann: axles meet on the rear axle
    wheels = ["FL", "FR"]
    wheelbase = 0.5       # ackermann: distance of the virtual centre wheel ahead of the rear axle

With ``ackermann`` the group coordinate δ is the steering angle of a virtual wheel a
``wheelbase`` ahead of the rear axle (the axle line of the fixed wheels); wheel i at
``(x'_i, y'_i)`` in the rear-axle frame turns by ``atan(x'_i tan δ / (wheelbase − y'_i tan δ))``
so that every axle passes through the ICR on the rear-axle line, ``wheelbase / tan δ`` to the
left of P's foot — ``(0, wheelbase / tan δ)`` when P is on the rear axle
(:func:`wmrsim.kinematics.constraints.wheel_betas`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..errors import InputError, shown, suggest
from ..expr import Quantity, parse_quantity
from .wheels import WHEEL_TYPES, Wheel

__all__ = ["SteeringGroup", "Robot", "load_robot", "robot_from_dict"]

STEERING_KINDS = ("single", "linked", "ackermann")


@dataclass(frozen=True)
class SteeringGroup:
    """Steered wheels driven by one steering coordinate (rad)."""

    name: str
    kind: str
    wheels: tuple[str, ...]
    wheelbase: Quantity | None = None


@dataclass(frozen=True)
class Robot:
    """Reference point P plus a wheel table (docs/physics.md §1).

    Attributes
    ----------
    wheels: tuple[Wheel, ...]
    groups: tuple[SteeringGroup, ...]
        One per independent steering coordinate, in input order.
    parameters: dict[str, float]
        Numbers for the symbols used by the table (e.g. ``R``, ``r``).
    """

    name: str
    wheels: tuple[Wheel, ...]
    groups: tuple[SteeringGroup, ...] = ()
    parameters: dict[str, float] = field(default_factory=dict)
    description: str = ""

    def __post_init__(self):
        names = [w.name for w in self.wheels]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"wheel names must be unique; repeated: {dup}", "wheels")
        steered = {w.name for w in self.wheels if w.steerable}
        seen: dict[str, str] = {}
        for g in self.groups:
            for wn in g.wheels:
                if wn not in steered:
                    raise InputError(
                        f"group {g.name!r} lists {wn!r}, which is not a steered wheel "
                        f"(steered wheels: {sorted(steered)})" + suggest(wn, steered),
                        "steering",
                    )
                if wn in seen:
                    raise InputError(f"wheel {wn!r} is in groups {seen[wn]!r} and {g.name!r}",
                                     "steering")
                seen[wn] = g.name
        missing = [w for w in self.wheels if w.steerable and w.name not in seen]
        if missing:
            extra = tuple(SteeringGroup(w.name, "single", (w.name,)) for w in missing)
            object.__setattr__(self, "groups", tuple(self.groups) + extra)

    # -- numbers -------------------------------------------------------------------------
    @property
    def is_numeric(self) -> bool:
        """True when every table entry has a number (symbols all have parameter values)."""
        return all(
            q.subs(self.parameters).is_numeric
            for w in self.wheels
            for q in (w.alpha, w.beta, w.l, w.r, w.gamma_q)
        )

    def value(self, q: Quantity, where: str = "") -> float:
        """Float value of a table entry, substituting :attr:`parameters`."""
        q2 = q.subs(self.parameters)
        if not q2.is_numeric:
            names = sorted(q2.names)
            raise InputError(
                f"{q.text!r} uses {', '.join(names)}, which has no value; give it under "
                "[parameters]", where or f"robot {self.name!r}"
            )
        return q2.value

    def table(self) -> dict[str, list[float]]:
        """Numeric wheel table: lists ``alpha, beta, l, r, gamma, d`` (one entry per wheel)."""
        cols: dict[str, list[float]] = {k: [] for k in ("alpha", "beta", "l", "r", "gamma", "d")}
        for w in self.wheels:
            for k in ("alpha", "beta", "l", "r"):
                cols[k].append(self.value(getattr(w, k), f"wheel {w.name!r}: {k}"))
            cols["gamma"].append(self.value(w.gamma_q, f"wheel {w.name!r}: gamma"))
            d = getattr(w, "d", None)
            cols["d"].append(self.value(d, f"wheel {w.name!r}: d") if d is not None else 0.0)
        return cols

    def positions(self) -> list[tuple[float, float]]:
        """Wheel centres ``(l cos α, l sin α)`` in the robot frame [m]."""
        t = self.table()
        return [(li * math.cos(a), li * math.sin(a)) for a, li in zip(t["alpha"], t["l"])]

    # -- structure -----------------------------------------------------------------------
    @property
    def steering_names(self) -> tuple[str, ...]:
        """Names of the independent steering coordinates, in input order."""
        return tuple(g.name for g in self.groups)

    @property
    def driven(self) -> tuple[bool, ...]:
        return tuple(w.driven for w in self.wheels)

    @property
    def driven_names(self) -> tuple[str, ...]:
        return tuple(w.name for w in self.wheels if w.driven)

    def with_parameters(self, **values: float) -> Robot:
        """Copy with parameter values replaced or added."""
        return replace(self, parameters={**self.parameters, **values})


# -- loading ---------------------------------------------------------------------------------
_WHEEL_KEYS = {"name", "type", "alpha", "beta", "l", "r", "driven", "gamma", "d", "x", "y",
               "heading"}
_POLAR = ("alpha", "beta", "l")
_CARTESIAN = ("x", "y", "heading")
_ROBOT_KEYS = {"name", "description", "parameters", "wheels", "steering"}
_GROUP_KEYS = {"name", "type", "wheels", "wheelbase"}


def _check_keys(d: dict, allowed: set[str], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise InputError(
                f"unknown key {k!r}{suggest(k, allowed)}; allowed: {', '.join(sorted(allowed))}",
                where,
            )


def robot_from_dict(data: dict, where: str = "robot") -> Robot:
    """Build a :class:`Robot` from a parsed robot table (see module docstring).

    Raises :class:`InputError` naming ``where`` and the key on any unknown key, bad type or
    bad value.
    """
    if not isinstance(data, dict):
        raise InputError(f"expected a table, got {type(data).__name__}", where)
    _check_keys(data, _ROBOT_KEYS, where)
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError("expected a table of name = number", f"{where}: parameters")
    pvals: dict[str, float] = {}
    for k, v in params.items():
        if k == "pi":
            raise InputError("'pi' is a constant and cannot be a parameter", f"{where}: parameters")
        pvals[k] = parse_quantity(v, f"{where}: parameters.{k}").value
    wheels_data = data.get("wheels")
    if not isinstance(wheels_data, list) or not wheels_data:
        raise InputError("expected at least one [[wheels]] table", f"{where}: wheels")
    wheels = []
    for i, wd in enumerate(wheels_data):
        ww = f"{where}: wheels[{i}]"
        if not isinstance(wd, dict):
            raise InputError("expected a table", ww)
        _check_keys(wd, _WHEEL_KEYS, ww)
        kind = wd.get("type")
        if not isinstance(kind, str) or kind not in WHEEL_TYPES:
            raise InputError(
                f"type = {shown(kind)}{suggest(str(kind), WHEEL_TYPES)}; expected one of "
                f"{', '.join(WHEEL_TYPES)}", f"{ww}.type"
            )
        cls = WHEEL_TYPES[kind]
        name = wd.get("name", i + 1)
        if isinstance(name, bool) or not isinstance(name, (str, int)) or not str(name).strip():
            raise InputError(f"name = {shown(name)}; expected a non-empty wheel name (it names "
                             "the wheel's inputs and columns, e.g. phi_dot_<name>)", f"{ww}.name")
        kw: dict = {"name": str(name)}
        if any(k in wd for k in _CARTESIAN):
            wd = _polar_from_cartesian(wd, kind, ww)
        for k in ("alpha", "beta", "l", "r"):
            if k not in wd:
                if k == "beta" and kind in ("castor", "spherical", "swedish"):
                    wd = {**wd, "beta": 0}
                else:
                    raise InputError(f"missing key {k!r}", ww)
            kw[k] = parse_quantity(wd[k], f"{ww}.{k}", symbols=True, positive=(k == "r"))
        if "gamma" in wd:
            if kind != "swedish":
                raise InputError("gamma is only for swedish wheels", f"{ww}.gamma")
            kw["gamma"] = parse_quantity(wd["gamma"], f"{ww}.gamma", symbols=True)
        if "d" in wd:
            if kind != "castor":
                raise InputError("d is only for castor wheels", f"{ww}.d")
            kw["d"] = parse_quantity(wd["d"], f"{ww}.d", symbols=True, positive=True)
        if "driven" in wd:
            if not isinstance(wd["driven"], bool):
                raise InputError(f"expected true or false, got {wd['driven']!r}", f"{ww}.driven")
            kw["driven"] = wd["driven"]
        try:
            w = cls(**kw)
        except InputError as e:
            # The wheel's own checks are on gamma ("gamma = ...") and r ("radius r = ...").
            key = ".gamma" if e.detail.startswith("gamma") else (
                ".r" if e.detail.startswith("radius") else "")
            raise InputError(e.detail, ww + key) from None
        _check_after_substitution(w, pvals, ww, "d" in wd)
        g = w.gamma_q.subs(pvals)
        if w.driven and g.is_numeric and abs(math.cos(g.value)) < 1e-9:
            # Same check as SwedishWheel's, for a roller angle given by a parameter.
            raise InputError(f"gamma = {g.text} = {g.value:g}: at a roller angle of ±π/2 the "
                             "rolling row loses φ̇, so the wheel cannot drive the robot; declare "
                             "it driven = false or use another γ", f"{ww}.gamma")
        wheels.append(w)
    groups = []
    steering = data.get("steering", [])
    if not isinstance(steering, list):
        raise InputError(f"steering = {shown(steering)}; expected [[steering]] tables",
                         f"{where}: steering")
    for i, gd in enumerate(steering):
        gw = f"{where}: steering[{i}]"
        if not isinstance(gd, dict):
            raise InputError("expected a table", gw)
        _check_keys(gd, _GROUP_KEYS, gw)
        kind = gd.get("type", "linked")
        if not isinstance(kind, str) or kind not in STEERING_KINDS:
            raise InputError(f"type = {shown(kind)}{suggest(str(kind), STEERING_KINDS)}; "
                             f"expected one of {', '.join(STEERING_KINDS)}", f"{gw}.type")
        members = gd.get("wheels")
        if not isinstance(members, list) or not members or not all(
                isinstance(m, str) for m in members):
            raise InputError(f"wheels = {shown(members)}; expected a list of wheel names",
                             f"{gw}.wheels")
        wb = None
        if kind == "ackermann":
            if "wheelbase" not in gd:
                raise InputError("an ackermann group needs wheelbase (m)", gw)
            wb = parse_quantity(gd["wheelbase"], f"{gw}.wheelbase", symbols=True, positive=True)
            _check_positive(wb, pvals, f"{gw}.wheelbase", "an Ackermann wheelbase")
        groups.append(SteeringGroup(str(gd.get("name", f"steer{i + 1}")), kind,
                                    tuple(str(m) for m in members), wb))
    try:
        return Robot(str(data.get("name", "robot")), tuple(wheels), tuple(groups), pvals,
                     str(data.get("description", "")))
    except InputError as e:
        raise e.within(where) from None


def _polar_from_cartesian(wd: dict, kind: str, ww: str) -> dict:
    """Wheel keys ``x, y, heading`` → ``alpha, l, beta`` (docs/kinematics.md, "Cartesian wheel
    positions"): ``alpha = atan2(y, x)``, ``l = hypot(x, y)``,
    ``beta = heading + pi/2 − atan2(y, x)``; a wheel at ``x = y = 0`` gets ``alpha = 0``,
    ``l = 0``, ``beta = heading + pi/2``. ``heading`` is the angle from the body x axis to the
    direction in which the wheel rolls for φ̇ > 0 (0: forward), at zero steering."""
    both = [k for k in _POLAR if k in wd]
    if both:
        raise InputError(f"give the wheel either polar alpha, l, beta or Cartesian x, y, heading, "
                         f"not both (found {', '.join(both)} with "
                         f"{', '.join(k for k in _CARTESIAN if k in wd)})", ww)
    need = ("x", "y") if kind == "spherical" else _CARTESIAN
    missing = [k for k in need if k not in wd]
    if missing:
        raise InputError(f"missing key {missing[0]!r}: the Cartesian form needs x, y"
                         + ("" if kind == "spherical" else " and heading"), ww)
    q = {k: parse_quantity(wd.get(k, 0), f"{ww}.{k}", symbols=True) for k in _CARTESIAN}
    x, y, h = (f"({q[k].text})" for k in _CARTESIAN)
    out = {k: v for k, v in wd.items() if k not in _CARTESIAN}
    if q["x"].is_numeric and q["y"].is_numeric and q["x"].value == 0 and q["y"].value == 0:
        out.update(alpha=0, l=0, beta=f"{h} + pi/2")
    else:
        out.update(alpha=f"atan2({y}, {x})", l=f"hypot({x}, {y})",
                   beta=f"{h} + pi/2 - atan2({y}, {x})")
    for k in _POLAR:
        if len(out[k] if isinstance(out[k], str) else "") > 200:
            raise InputError(f"the expressions of x, y, heading are too long to combine into "
                             f"{k} (200 characters at most); use [parameters]", ww)
    return out


def _check_positive(q: Quantity, pvals: dict, where: str, what: str) -> None:
    """InputError unless ``q`` (after substituting ``pvals``) is > 0; a quantity still symbolic
    is rejected only when SymPy proves it ≤ 0 (``"-r"`` with r assumed positive)."""
    q2 = q.subs(pvals)
    if q2.is_numeric:
        v = q2.value
        if not v > 0:
            vals = ", ".join(f"{k} = {pvals[k]:g}" for k in sorted(q.names) if k in pvals)
            raise InputError(f"{q.text}{' with ' + vals if vals else ''} = {v:g}; {what} must "
                             "be > 0", where)
    elif q.exact.is_nonpositive:
        raise InputError(f"{q.text} is ≤ 0 for every positive value of its symbols; {what} must "
                         "be > 0", where)


def _check_after_substitution(w: Wheel, pvals: dict, ww: str, has_d: bool) -> None:
    """Evaluate every entry of wheel ``w`` with the parameter values (raising InputError
    naming the key for 1/(R-0.2) at R = 0.2, underflow, sqrt(-R), ...) and check its geometry:
    radius and castor offset > 0."""
    for k in ("alpha", "beta", "l", "r", "gamma", "d"):
        q = getattr(w, k, None)
        if not isinstance(q, Quantity):
            continue
        q2 = q.subs(pvals)
        if q2.is_numeric:
            try:
                _ = q2.value
            except InputError as e:
                raise InputError(e.detail, f"{ww}.{k}") from None
    _check_positive(w.r, pvals, f"{ww}.r", "a wheel radius")
    if has_d:
        _check_positive(w.d, pvals, f"{ww}.d", "a castor offset d")


def load_robot(path: str | Path) -> Robot:
    """Read a robot TOML file (see module docstring). Errors name the file and the key."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("file not found", str(p)) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    data.setdefault("name", p.stem)
    return robot_from_dict(data, str(p))
