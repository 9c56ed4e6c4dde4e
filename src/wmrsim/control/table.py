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

__all__ = ["closed_loop_from_table", "reference_from_table", "CONTROLLER_KEYS",
           "REFERENCE_KEYS", "MAX_RATE_HZ"]

CONTROLLER_KEYS = ("type", "gains", "options", "rate", "limits", "rate_limits", "noise",
                   "noise_dt", "seed", "reference")
_COMMON = ("type", "speed", "profile", "s0", "t0", "spin", "spin_length")
REFERENCE_KEYS = {"line": _COMMON + ("start", "heading"),
                  "circle": _COMMON + ("center", "radius", "start_angle", "direction"),
                  "polyline": _COMMON + ("points",),
                  "csv": ("type", "file", "time", "x", "y", "spin", "spin_length")}
PROFILE_KEYS = ("v", "a", "length")
#: Highest sample rate [Hz] (every sample is a step of the solver).
MAX_RATE_HZ = 1e6
#: Most noise draws per state (span / interval).
MAX_NOISE_DRAWS = 100_000


def _num(v, where, positive=False):
    return parse_quantity(v, where, positive=positive).value


def _pair(v, where):
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise InputError(f"{shown(v)}; expected [x, y] in m", where)
    return _num(v[0], f"{where}[0]"), _num(v[1], f"{where}[1]")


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
    ``base``: the folder a ``csv`` reference's file is relative to."""
    from .reference import Circle, ConstantSpeed, Line, Reference, SampledCurve, Trapezoid

    if not isinstance(d, Mapping):
        raise InputError(f"expected a table, got {shown(d)}", where)
    kind = d.get("type")
    if not isinstance(kind, str) or kind not in REFERENCE_KEYS:
        raise InputError(f"type = {shown(kind)}{suggest(str(kind), REFERENCE_KEYS)}; expected "
                         f"one of {', '.join(REFERENCE_KEYS)}", f"{where}.type")
    check_keys(d, REFERENCE_KEYS[kind], where)
    if kind == "csv":
        ref = _from_csv(d, where, base)
        if "spin" in d:
            raise InputError("a CSV trajectory's heading is its tangent; spin is not "
                             "supported for it", f"{where}.spin")
        return ref
    if kind == "line":
        x0, y0 = _pair(d.get("start", [0, 0]), f"{where}.start")
        curve = Line(x0, y0, _num(d.get("heading", 0), f"{where}.heading"))
    elif kind == "circle":
        if "radius" not in d:
            raise InputError("missing key 'radius' (m)", where)
        cx, cy = _pair(d.get("center", [0, 0]), f"{where}.center")
        direction = d.get("direction", 1)
        if direction not in (1, -1):
            raise InputError(f"direction = {shown(direction)}; expected 1 (counter-clockwise) "
                             "or -1 (clockwise)", f"{where}.direction")
        curve = Circle(cx, cy, _num(d["radius"], f"{where}.radius", True),
                       _num(d.get("start_angle", "-pi/2"), f"{where}.start_angle"),
                       float(direction))
    else:
        pts = d.get("points")
        if not isinstance(pts, list):
            raise InputError(f"points = {shown(pts)}; expected a list of [x, y]",
                             f"{where}.points")
        if len(pts) > 100_000:
            raise InputError(f"{len(pts)} points; at most 100000", f"{where}.points")
        xy = np.array([_pair(p, f"{where}.points[{i}]") for i, p in enumerate(pts)])
        curve = SampledCurve.from_points(xy, f"{where}.points")
    if "speed" in d and "profile" in d:
        raise InputError("give speed (constant) or profile (trapezoid), not both", where)
    t0 = _num(d.get("t0", 0), f"{where}.t0")
    if "profile" in d:
        pr = d["profile"]
        check_keys(pr, PROFILE_KEYS, f"{where}.profile")
        for k in PROFILE_KEYS:
            if k not in pr:
                raise InputError(f"missing key {k!r}", f"{where}.profile")
        v = _num(pr["v"], f"{where}.profile.v")
        if v == 0:
            raise InputError("v = 0; expected a non-zero cruise speed (m/s; negative: "
                             "backwards)", f"{where}.profile.v")
        law = Trapezoid(abs(v), _num(pr["a"], f"{where}.profile.a", True),
                        _num(pr["length"], f"{where}.profile.length", True), t0,
                        math.copysign(1.0, v))
    else:
        law = ConstantSpeed(_num(d.get("speed", 0.5), f"{where}.speed"),
                            _num(d.get("s0", 0), f"{where}.s0"), t0)
    spin = None
    if "spin" in d:
        sp = d["spin"]
        if not isinstance(sp, list | tuple) or len(sp) != 2:
            raise InputError(f"spin = {shown(sp)}; expected [from, to] headings in rad",
                             f"{where}.spin")
        if "spin_length" in d:
            length = _num(d["spin_length"], f"{where}.spin_length", True)
        elif "profile" in d:
            length = _num(d["profile"]["length"], f"{where}.profile.length", True)
        elif math.isfinite(curve.length()):
            length = curve.length()
        else:
            raise InputError("a spinning reference on an unbounded curve needs spin_length "
                             "(m of arc over which the heading turns)", f"{where}.spin")
        spin = (_num(sp[0], f"{where}.spin[0]"), _num(sp[1], f"{where}.spin[1]"), length)
    elif "spin_length" in d:
        raise InputError("spin_length without spin", f"{where}.spin_length")
    return Reference(curve, law, spin)


def _limits(d, names, where, rate=False):
    lo, hi = np.full(len(names), -np.inf), np.full(len(names), np.inf)
    check_keys(d, names, where)
    for k, v in d.items():
        i = names.index(k)
        if rate:
            lo[i], hi[i] = -np.inf, _num(v, f"{where}.{k}", True)
            continue
        if isinstance(v, list | tuple):
            if len(v) != 2:
                raise InputError(f"{shown(v)}; expected [min, max] or a bound b (for ±b)",
                                 f"{where}.{k}")
            lo[i], hi[i] = _num(v[0], f"{where}.{k}[0]"), _num(v[1], f"{where}.{k}[1]")
            if not lo[i] < hi[i]:
                raise InputError(f"{shown(v)}; expected min < max", f"{where}.{k}")
        else:
            b = _num(v, f"{where}.{k}", True)
            lo[i], hi[i] = -b, b
    return lo, hi


def closed_loop_from_table(plant, plant_params, d: Mapping, t_span, where="controller",
                           base=None):
    """``(ClosedLoop, ClosedLoopParams, noise inputs)`` from a ``[controller]`` table:
    ``noise inputs`` maps ``noise_<state>`` to a held :class:`~wmrsim.inputs.signals.Table`
    of seeded Gaussian draws (one per sample, or per ``noise_dt`` for a continuous loop).
    ``base``: the scenario's folder (for a CSV reference)."""
    from ..inputs.signals import Table
    from . import get_controller
    from .closed_loop import ClosedLoop, ClosedLoopParams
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
    params = ClosedLoopParams(plant_params, cparams, ref, lo, hi, rmax)
    ctrl.validate_params(cparams)          # before anything runs (wmrsim validate too)
    return ClosedLoop(plant, ctrl, period, tuple(stds), params), params, signals
