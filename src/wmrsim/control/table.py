"""The ``[controller]`` table of a scenario file → a :class:`~wmrsim.control.ClosedLoop`.

Read by :mod:`wmrsim.scenario.load` when a scenario has a ``[controller]`` table (the format is
in docs/control.md). Strict like every reader: unknown keys are errors with a suggestion,
every error names the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import InputError, check_keys, shown, suggest
from ..expr import parse_quantity

__all__ = ["closed_loop_from_table", "reference_from_table", "reference_warnings",
           "CONTROLLER_KEYS", "REFERENCE_KEYS", "MAX_RATE_HZ"]

CONTROLLER_KEYS = ("type", "gains", "options", "rate", "limits", "rate_limits", "noise",
                   "noise_dt", "seed", "reference")
_COMMON = ("type", "speed", "profile", "s0", "t0", "spin", "spin_length", "gear")
REFERENCE_KEYS = {"line": _COMMON + ("start", "heading"),
                  "circle": _COMMON + ("center", "radius", "start_angle", "direction"),
                  "polyline": _COMMON + ("points",),
                  "csv": ("type", "file", "time", "x", "y", "spin", "spin_length", "gear")}
PROFILE_KEYS = ("v", "a", "length", "a_lat")
#: Highest sample rate [Hz] (every sample is a step of the solver).
MAX_RATE_HZ = 1e6
#: Largest speed [m/s] or acceleration [m/s²] of a reference's time law.
MAX_REFERENCE_RATE = 1e6
#: Most noise draws per state (span / interval).
MAX_NOISE_DRAWS = 100_000


def _num(v, where, positive=False):
    return parse_quantity(v, where, positive=positive).value


def _geo(v, where, unit, positive=False):
    """A number of a reference's geometry or time law, bounded: lengths and coordinates by
    :data:`wmrsim.inputs.paths.MAX_COORD` [m], angles by :data:`~wmrsim.inputs.paths.MAX_ANGLE`
    [rad], speeds and accelerations by :data:`MAX_REFERENCE_RATE` — past any robot, and
    small enough that the reports' squares and products of them stay finite."""
    from ..inputs.paths import MAX_ANGLE, MAX_COORD

    x = _num(v, where, positive)
    lim = {"m": MAX_COORD, "rad": MAX_ANGLE}.get(unit, MAX_REFERENCE_RATE)
    if abs(x) > lim:
        raise InputError(f"{shown(v)}; expected a magnitude of at most {lim:g} {unit}", where)
    return x


def _pair(v, where):
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise InputError(f"{shown(v)}; expected [x, y] in m", where)
    return _geo(v[0], f"{where}[0]", "m"), _geo(v[1], f"{where}[1]", "m")


def _from_csv(d: Mapping, where: str, base):
    from pathlib import Path

    from ..inputs.logs import read_log
    from .reference import reference_from_log

    f = d.get("file")
    if not isinstance(f, str):
        raise InputError(f"file = {shown(f)}; expected a CSV file name", f"{where}.file")
    names = {}
    for k in ("time", "x", "y"):
        v = d.get(k, "t" if k == "time" else k)
        if not isinstance(v, str):
            raise InputError(f"{k} = {shown(v)}; expected a column name", f"{where}.{k}")
        names[k] = v
    try:
        log = read_log(Path(base or ".") / f, [names["x"], names["y"]], time=names["time"],
                       expect={names["x"]: "m", names["y"]: "m"})
    except InputError as e:
        raise e.within(f"{where}.file = {shown(f)}") from None
    if log.n < 3:
        raise InputError(f"{log.n} rows; a reference needs at least 3", f"{where}.file")
    return reference_from_log(log.t, log[names["x"]], log[names["y"]], f"{where}.file")


def reference_from_table(d: Mapping, where: str = "controller.reference", base=None):
    """A :class:`~wmrsim.control.reference.Reference` from its table (docs/control.md);
    ``base``: the folder a ``csv`` reference's file is relative to.

    Typed ``points`` become the smooth curve through them
    (:class:`~wmrsim.control.reference.SampledCurve`). ``gear = "reverse"`` drives the curve
    facing backwards (``θ_r = τ + π``, ``v_r = −ṡ``). On a finite curve (polyline, csv) a
    time law that would leave the curve at once (a negative speed from its start) is refused,
    as are ``s0`` off the curve and a ``profile.length`` longer than the curve ahead;
    ``profile.length`` defaults to the rest of the curve there. ``profile.a_lat`` [m/s²]
    limits the speed to ``√(a_lat / |κ|)``
    (:meth:`~wmrsim.control.reference.ProfileLaw.curvature_limited`)."""
    from .reference import (
        MAX_POINTS,
        Circle,
        ConstantSpeed,
        Line,
        ProfileLaw,
        Reference,
        SampledCurve,
        Trapezoid,
    )

    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {shown(d)}", where)
    kind = d.get("type")
    if not isinstance(kind, str) or kind not in REFERENCE_KEYS:
        raise InputError(f"type = {shown(kind)}{suggest(str(kind), REFERENCE_KEYS)}; expected "
                         f"one of {', '.join(REFERENCE_KEYS)}", f"{where}.type")
    check_keys(d, REFERENCE_KEYS[kind], where)
    gear = _gear(d, where)
    if kind == "csv":
        ref = _from_csv(d, where, base)
        if "spin" in d:
            raise InputError("a CSV trajectory's heading is its tangent; spin is not "
                             "supported for it", f"{where}.spin")
        return Reference(ref.curve, ref.law, None, gear)
    if kind == "line":
        x0, y0 = _pair(d.get("start", [0, 0]), f"{where}.start")
        curve = Line(x0, y0, _geo(d.get("heading", 0), f"{where}.heading", "rad"))
    elif kind == "circle":
        if "radius" not in d:
            raise InputError("missing key 'radius' (m)", where)
        cx, cy = _pair(d.get("center", [0, 0]), f"{where}.center")
        direction = d.get("direction", 1)
        if direction not in (1, -1):
            raise InputError(f"direction = {shown(direction)}; expected 1 (counter-clockwise) "
                             "or -1 (clockwise)", f"{where}.direction")
        curve = Circle(cx, cy, _geo(d["radius"], f"{where}.radius", "m", True),
                       _geo(d.get("start_angle", "-pi/2"), f"{where}.start_angle", "rad"),
                       float(direction))
    else:
        pts = d.get("points")
        if not isinstance(pts, list):
            raise InputError(f"points = {shown(pts)}; expected a list of [x, y]",
                             f"{where}.points")
        if len(pts) > MAX_POINTS:
            raise InputError(f"{len(pts)} points; at most {MAX_POINTS}", f"{where}.points")
        xy = np.array([_pair(p, f"{where}.points[{i}]") for i, p in enumerate(pts)])
        curve = SampledCurve.from_points(xy, f"{where}.points")
    if "speed" in d and "profile" in d:
        raise InputError("give speed (constant) or profile (trapezoid), not both", where)
    t0 = _num(d.get("t0", 0), f"{where}.t0")
    s0 = _geo(d.get("s0", 0), f"{where}.s0", "m")
    total = curve.length()
    finite = math.isfinite(total)
    if finite and not 0.0 <= s0 <= total:
        raise InputError(f"s0 = {s0:g} m is off the {kind} (its arc length runs from 0 to "
                         f"{total:.6g} m)", f"{where}.s0")
    profile_length = None
    if "profile" in d:
        pr = d["profile"]
        if not isinstance(pr, Mapping):
            raise InputError(f"profile = {shown(pr)}; expected a table {{ v, a, length }}",
                             f"{where}.profile")
        check_keys(pr, PROFILE_KEYS, f"{where}.profile")
        for k in ("v", "a"):
            if k not in pr:
                raise InputError(f"missing key {k!r}", f"{where}.profile")
        v = _geo(pr["v"], f"{where}.profile.v", "m/s")
        if v == 0:
            raise InputError("v = 0; expected a non-zero cruise speed (m/s; negative: "
                             "backwards along the curve)", f"{where}.profile.v")
        ahead = (total - s0 if v > 0 else s0) if finite else math.inf
        if finite:
            _refuse_standing(kind, v, s0, total, f"{where}.profile.v")
        if "length" in pr:
            length = _geo(pr["length"], f"{where}.profile.length", "m", True)
            if length > ahead * (1 + 1e-12):
                raise InputError(f"length = {length:g} m is longer than the {kind} ahead of "
                                 f"s0 = {s0:g} m in the direction of travel ({ahead:.6g} m of "
                                 f"a {total:.6g} m path)", f"{where}.profile.length")
        elif finite:
            length = ahead
        else:
            raise InputError(f"missing key 'length' (m): a {kind} has no end to stop at",
                             f"{where}.profile")
        profile_length = length
        acc = _geo(pr["a"], f"{where}.profile.a", "m/s²", True)
        sign = math.copysign(1.0, v)
        if "a_lat" in pr:
            a_lat = _geo(pr["a_lat"], f"{where}.profile.a_lat", "m/s²", True)
            law = ProfileLaw.curvature_limited(curve, abs(v), acc, length, a_lat, t0, sign, s0)
        else:
            law = Trapezoid(abs(v), acc, length, t0, sign, s0)
    else:
        speed = _geo(d.get("speed", 0.5), f"{where}.speed", "m/s")
        if finite:
            _refuse_standing(kind, speed, s0, total, f"{where}.speed")
        law = ConstantSpeed(speed, s0, t0)
    spin = None
    if "spin" in d:
        sp = d["spin"]
        if not isinstance(sp, list | tuple) or len(sp) != 2:
            raise InputError(f"spin = {shown(sp)}; expected [from, to] headings in rad",
                             f"{where}.spin")
        if "spin_length" in d:
            length = _geo(d["spin_length"], f"{where}.spin_length", "m", True)
        elif profile_length is not None:
            length = profile_length
        elif finite:
            length = total
        else:
            raise InputError("a spinning reference on an unbounded curve needs spin_length "
                             "(m of arc over which the heading turns)", f"{where}.spin")
        spin = (_geo(sp[0], f"{where}.spin[0]", "rad"), _geo(sp[1], f"{where}.spin[1]", "rad"),
                length)
    elif "spin_length" in d:
        raise InputError("spin_length without spin", f"{where}.spin_length")
    return Reference(curve, law, spin, gear)


def _refuse_standing(kind: str, v: float, s0: float, total: float, where: str) -> None:
    """InputError for a time law that leaves a finite curve at once: backwards from its start
    or forwards from its end (the reference would stand there for the whole run)."""
    key = where.rsplit(".", 1)[-1]
    if v < 0 and s0 <= 0.0:
        raise InputError(f"{key} = {v:g} runs the {kind} backwards from its start (s0 = 0), "
                         "so the reference would stand there: to reverse along the points in "
                         "their order give gear = \"reverse\" with a positive speed; to run "
                         f"the {kind} backwards from its end give s0 = {total:.6g} (its "
                         "length)", where)
    if v > 0 and s0 >= total:
        raise InputError(f"{key} = {v:g} runs the {kind} forwards from its end (s0 = "
                         f"{s0:g} m), so the reference would stand there: give a negative "
                         "speed to run it backwards, or a smaller s0", where)


GEARS = {"forward": 1.0, "reverse": -1.0}


def _gear(d: Mapping, where: str) -> float:
    """``gear`` → +1.0 (``"forward"``, default) or −1.0 (``"reverse"``: the vehicle faces
    backwards along the curve, driving the points in the order given)."""
    g = d.get("gear", "forward")
    if not isinstance(g, str) or g not in GEARS:
        raise InputError(f"gear = {shown(g)}{suggest(str(g), GEARS)}; expected \"forward\" or "
                         "\"reverse\" (the vehicle facing backwards along the points)",
                         f"{where}.gear")
    return GEARS[g]


def reference_warnings(plant, plant_params, ref, u_min, u_max, t_span) -> list[str]:
    """What a reference asks that the plant cannot do, as one-line messages (empty: nothing),
    from :func:`~wmrsim.control.reference.curvature_report` over the run ``t_span``:

    * a car-like plant (``bicycle``, or a wheel table driven by body inputs ``v``,
      ``beta_s``) with a steering limit ``β ∈ [β_lo, β_hi]``: body curvatures
      ``κ_r = tan β / d`` within ``[tan β_lo / d, tan β_hi / d]`` (``d`` the wheelbase);
    * a ``unicycle`` with a limit on ``omega``: the turn rate ``ω_r = v_r κ_r`` at the
      reference's own speed;
    * a limit on ``v`` (either): the reference's speed ``v_r``.

    Other plants (trailer chains, skid steer, omnidirectional tables) are not checked."""
    from .reference import curvature_report

    names = tuple(plant.input_names)
    lo, hi = np.asarray(u_min, float), np.asarray(u_max, float)

    def rng(name):
        i = names.index(name)
        return float(lo[i]), float(hi[i])

    kappa = omega = speed = None
    car = names == ("v", "beta_s") and plant.name in ("bicycle", "wheeled")
    if car:
        b_lo, b_hi = rng("beta_s")
        if math.isfinite(b_lo) or math.isfinite(b_hi):
            if plant.wheelbase_param is not None:     # the bicycle's d
                wb = float(getattr(plant_params, plant.wheelbase_param))
            else:
                from .controllers._car import table_wheelbase

                try:
                    wb = table_wheelbase(plant)
                except InputError:
                    wb = 0.0
            if wb > 0:
                def k(b):
                    return math.copysign(math.inf, b) if abs(b) >= math.pi / 2 \
                        else math.tan(b) / wb
                kappa = (k(b_lo), k(b_hi), f"beta_s within [{b_lo:g}, {b_hi:g}] rad with "
                         f"wheelbase {wb:g} m")
    elif plant.name == "unicycle" and names == ("v", "omega"):
        w_lo, w_hi = rng("omega")
        if math.isfinite(w_lo) or math.isfinite(w_hi):
            omega = (w_lo, w_hi, "omega is limited")
    if (car or plant.name == "unicycle") and "v" in names:
        v_lo, v_hi = rng("v")
        if math.isfinite(v_lo) or math.isfinite(v_hi):
            speed = (v_lo, v_hi, "v is limited")
    if kappa is None and omega is None and speed is None:
        return []
    return curvature_report(ref, t_span, kappa=kappa, omega=omega, speed=speed)


def _bound(v, where, positive=False):
    from .drive import in_limit_range

    return in_limit_range(_num(v, where, positive), v, where, zero=not positive)


def _limits(d, names, where, rate=False):
    """``(lo, hi)`` (n,) from a ``limits`` (``name = b`` for ±b, or ``[min, max]``) or
    ``rate_limits`` (``name = b`` [unit/s]) table; every bound's magnitude within
    :data:`wmrsim.control.drive.LIMIT_RANGE` (0 allowed as one end of ``[min, max]``), ±inf
    where none is given."""
    lo, hi = np.full(len(names), -np.inf), np.full(len(names), np.inf)
    check_keys(d, names, where)
    for k, v in d.items():
        i = names.index(k)
        if rate:
            lo[i], hi[i] = -np.inf, _bound(v, f"{where}.{k}", True)
            continue
        if isinstance(v, list | tuple):
            if len(v) != 2:
                raise InputError(f"{shown(v)}; expected [min, max] or a bound b (for ±b)",
                                 f"{where}.{k}")
            lo[i], hi[i] = _bound(v[0], f"{where}.{k}[0]"), _bound(v[1], f"{where}.{k}[1]")
            if not lo[i] < hi[i]:
                raise InputError(f"{shown(v)}; expected min < max", f"{where}.{k}")
        else:
            b = _bound(v, f"{where}.{k}", True)
            lo[i], hi[i] = -b, b
    return lo, hi


def closed_loop_from_table(plant, plant_params, d: Mapping, t_span, where="controller",
                           base=None):
    """``(ClosedLoop, ClosedLoopParams, noise inputs)`` from a ``[controller]`` table:
    ``noise inputs`` maps ``noise_<state>`` to a held :class:`~wmrsim.inputs.signals.Table`
    of seeded Gaussian draws (one per sample, or per ``noise_dt`` for a continuous loop).
    ``base``: the scenario's folder (for a CSV reference)."""
    from ..inputs.signals import Table
    from .closed_loop import ClosedLoop, ClosedLoopParams
    from .controllers import get_controller
    from .reference import ConstantSpeed, Line, Reference

    check_keys(d, CONTROLLER_KEYS, where)
    if "type" not in d:
        raise InputError("missing key 'type' (a controller name)", where)
    cls = get_controller(d["type"], f"{where}.type")
    gains, options = d.get("gains", {}), d.get("options", {})
    check_keys(gains, set(gains) if isinstance(gains, Mapping) else (), f"{where}.gains")
    check_keys(options, set(options) if isinstance(options, Mapping) else (), f"{where}.options")
    # a unicycle controller on a wheel table is wrapped, its (v, ω) mapped to wheel speeds;
    # limits = { wheels = b } expands to every driven wheel (wmrsim.control.drive)
    from .drive import build_controller, wheel_limits

    ctrl, cparams = build_controller(cls, plant, plant_params, options, gains,
                                     f"{where}.options" if options else where)
    limits, rate_limits = wheel_limits(plant, ctrl, d, where)
    period = None
    if "rate" in d:
        hz = _num(d["rate"], f"{where}.rate", True)
        if hz > MAX_RATE_HZ:
            raise InputError(f"rate = {hz:g} Hz; at most {MAX_RATE_HZ:g}", f"{where}.rate")
        n = (t_span[1] - t_span[0]) * hz
        if n > 1_000_000:
            raise InputError(f"rate = {hz:g} Hz over {t_span[1] - t_span[0]:g} s is {n:.3g} "
                             "samples; at most 10⁶ (each is a solver step)", f"{where}.rate")
        period = 1.0 / hz
    ins = tuple(plant.input_names)
    lo, hi = _limits(limits, ins, f"{where}.limits")
    if "rate_limits" in d and period is None:
        raise InputError("rate limits act between samples: give rate (Hz) too",
                         f"{where}.rate_limits")
    _, rmax = _limits(rate_limits, ins, f"{where}.rate_limits", rate=True)
    noise = d.get("noise", {})
    check_keys(noise, tuple(plant.state_names), f"{where}.noise")
    stds = {k: _num(v, f"{where}.noise.{k}", True) for k, v in noise.items()}
    if "noise_dt" in d and not noise:
        raise InputError("noise_dt without noise", f"{where}.noise_dt")
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise InputError(f"seed = {shown(seed)}; expected an integer 0 … 2³² − 1",
                         f"{where}.seed")
    signals = {}
    if stds:
        if period is None and "noise_dt" not in d:
            raise InputError("measurement noise is drawn once per sample: give rate (Hz), or "
                             "noise_dt (s) for a continuous controller", f"{where}.noise")
        ndt = period if "noise_dt" not in d else _num(d["noise_dt"], f"{where}.noise_dt", True)
        k = int(math.floor((t_span[1] - t_span[0]) / ndt + 1e-9)) + 1
        if k > MAX_NOISE_DRAWS:
            raise InputError(f"{k} noise draws per state; at most {MAX_NOISE_DRAWS}",
                             f"{where}.noise_dt")
        rng = np.random.default_rng(seed)
        ts = t_span[0] + ndt * np.arange(k)
        for s, sd in stds.items():
            signals[f"noise_{s}"] = Table(ts, sd * rng.standard_normal(k), "previous")
    ref = (reference_from_table(d["reference"], f"{where}.reference", base) if "reference" in d
           else Reference(Line(), ConstantSpeed(0.0)))
    # -- the reference against what the plant can do (refs branch; reported before the run)
    if "reference" in d:
        import warnings

        from .reference import ReferenceWarning

        for msg in reference_warnings(plant, plant_params, ref, lo, hi, t_span):
            warnings.warn(f"{where}.reference: {msg}", ReferenceWarning, stacklevel=2)
    # --
    params = ClosedLoopParams(plant_params, cparams, ref, lo, hi, rmax)
    ctrl.validate_params(cparams)          # before anything runs (wmrsim validate too)
    ctrl.check_reference(plant, cparams, ref, f"{where}.reference")
    return ClosedLoop(plant, ctrl, period, tuple(stds), params), params, signals
