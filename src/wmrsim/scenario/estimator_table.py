"""The ``[estimator]`` table of a scenario: which filter, on which sensors, with what noise.

```toml
[estimator]
method = "ekf"                      # ekf | ukf | pf
smoother = "rts"                    # optional: a Rauch–Tung–Striebel pass after the filter
sensors = ["gnss", "gyro"]          # the [sensors] streams it updates on (default: all of them
                                    #   but the odometry stream)
odometry = "wheels"                 # optional: an encoders stream whose wheel rates drive the
                                    #   model's phi_dot_<wheel> inputs (dead reckoning)
dt_max = 0.05                       # longest prediction interval [s] (default 0.1)
substeps = 1                        # RK4 steps per prediction interval (default 1)
gate = 0.999                        # χ² gate's confidence level (default: no gate)
level = 0.95                        # the consistency checks' confidence level
particles = 2000                    # pf: particles (default 1000)
seed = 0                            # pf: random seed (default 0)

[estimator.x0]                      # the filter's initial mean (default: the scenario's
x = 0.0                             #   initial state, the truth of a simulation)
[estimator.P0]                      # initial standard deviation of every state, in its unit
x = 0.1                             #   (required for each state and augmented parameter)
y = 0.1
theta = 0.05
[estimator.state_density]           # white-noise intensity on a state [unit²/s] (default 0)
theta = 1e-4
[estimator.input_sigma]             # std of an input's perturbation over one interval
phi_dot_R = 0.2                     #   [input unit] (default 0)
[estimator.augment]                 # model parameters estimated as states: name = prior std
"r[0]" = 0.002                      #   (named as [fit] names them: "r[0]", "x_icr", "m")
[estimator.augment_density]         # their random-walk intensity [unit²/s] (default 0)
"r[0]" = 1e-8
[estimator.params]                  # the filter's model parameters where they differ from
"r[1]" = 0.081                      #   the robot's [params] (a model mismatch; names as above)
```

Every key is checked — unknown keys are errors with a suggestion — and loading a scenario
checks its ``[estimator]`` table whole (:func:`check_estimator`, called by
:func:`~wmrsim.scenario.load.scenario_from_dict`, so ``wmrsim validate`` does): the names of
states, inputs, parameters and sensors against the model and the ``[sensors]`` table, every
number in its range. See docs/estimation.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..errors import InputError, check_keys, shown, suggest
from ..expr import parse_quantity

__all__ = ["EstimatorSpec", "read_estimator_table", "check_estimator", "feedback_loop",
           "ESTIMATOR_KEYS", "METHODS", "MAX_PARTICLES", "MAX_SUBSTEPS"]

ESTIMATOR_KEYS = ("method", "smoother", "sensors", "odometry", "dt_max", "substeps", "x0", "P0",
                  "state_density", "input_sigma", "augment", "augment_density", "gate",
                  "particles", "seed", "level", "params", "feedback", "tune")
#: Keys an estimator in the loop (``feedback = true``) has no use for.
NOT_IN_LOOP = ("smoother", "odometry", "dt_max", "augment", "augment_density", "particles",
               "params", "tune")
#: What ``tune`` can free: ``state_density.<state>``, ``input_sigma.<input>``,
#: ``sigma.<sensor>`` (all its components as one) or ``sigma.<sensor>.<column>``.
TUNE_KINDS = ("state_density", "input_sigma", "sigma")
#: The filters ``method`` names.
METHODS = ("ekf", "ukf", "pf")
#: Most particles of ``pf`` (the cloud is (particles, n) floats per interval).
MAX_PARTICLES = 10_000_000
#: Most RK4 substeps per prediction interval.
MAX_SUBSTEPS = 1000
#: Allowed ``dt_max`` [s].
DT_MAX_RANGE = (1e-6, 1e3)
#: Largest standard deviation, noise intensity or initial value accepted (the filter squares
#: them; their squares must stay far from overflow).
MAX_VALUE = 1e100


@dataclass(frozen=True)
class EstimatorSpec:
    """The ``[estimator]`` table, checked (module docstring). The tables are dicts name →
    float, in the model's units; ``sensors`` ``()`` means every sensor but ``odometry``;
    ``gate`` ``None`` means no gate."""

    method: str = "ekf"
    smoother: str | None = None
    sensors: tuple[str, ...] = ()
    odometry: str | None = None
    dt_max: float = 0.1
    substeps: int = 1
    x0: dict = field(default_factory=dict)
    P0: dict = field(default_factory=dict)
    state_density: dict = field(default_factory=dict)
    input_sigma: dict = field(default_factory=dict)
    augment: dict = field(default_factory=dict)
    augment_density: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    gate: float | None = None
    particles: int = 1000
    seed: int = 0
    level: float = 0.95
    feedback: bool = False
    tune: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """The method as the outputs name it: ``"ekf"``, ``"ukf+rts"`` …"""
        return self.method + (f"+{self.smoother}" if self.smoother else "")


def _int(v, lo: int, hi: int, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(f"{shown(v)}: expected an integer from {lo} to {hi}", where)
    return v


def _level(v, where: str) -> float:
    x = parse_quantity(v, where).value
    if not 0 < x < 1:
        raise InputError(f"{shown(v)}: expected a confidence level in (0, 1), e.g. 0.95",
                         where)
    return x


def _numbers(tab, where: str, *, positive: bool, nonneg: bool = False) -> dict:
    """A table name = number (each finite, ``positive`` > 0 or ``nonneg`` ≥ 0, at most
    :data:`MAX_VALUE` in magnitude)."""
    check_keys(tab, tuple(tab) if isinstance(tab, Mapping) else (), where)
    out = {}
    for name, v in tab.items():
        w = f"{where}.{name}"
        if isinstance(v, bool) or isinstance(v, (list, dict)):
            raise InputError(f"{shown(v)}: expected a number", w)
        x = parse_quantity(v, w).value
        what = ("a positive number" if positive else "a number ≥ 0" if nonneg
                else "a finite number")
        if not math.isfinite(x) or abs(x) > MAX_VALUE or (positive and x <= 0) or (
                nonneg and x < 0):
            raise InputError(f"{name} = {shown(v)}; expected {what} of at most "
                             f"{MAX_VALUE:g} in magnitude", w)
        out[str(name)] = x
    return out


def _names(v, where: str) -> tuple[str, ...]:
    if isinstance(v, str) and v:
        v = [v]
    if not isinstance(v, list) or not v or not all(isinstance(s, str) and s for s in v):
        raise InputError(f"{shown(v)}: expected a list of sensor names", where)
    dup = next((s for s in v if v.count(s) > 1), None)
    if dup is not None:
        raise InputError(f"{dup!r} is named twice; name each sensor once", where)
    return tuple(v)


def read_estimator_table(data: Mapping | None, where: str = "estimator") -> EstimatorSpec:
    """Check a scenario's ``[estimator]`` table (``None``: no table, all defaults) into an
    :class:`EstimatorSpec`: its keys, the types and ranges of its values (module docstring).
    Names are checked against the model by :func:`check_estimator`. Errors are
    :class:`InputError` naming ``where.key``, the value and what was expected."""
    if data is None:
        return EstimatorSpec()
    check_keys(data, ESTIMATOR_KEYS, where)
    kw: dict = {}
    if "method" in data:
        m = data["method"]
        if not isinstance(m, str) or m not in METHODS:
            raise InputError(f"method = {shown(m)}{suggest(str(m), METHODS)}; expected one of "
                             f"{', '.join(METHODS)}", f"{where}.method")
        kw["method"] = m
    if "smoother" in data:
        s = data["smoother"]
        if s != "rts":
            raise InputError(f"smoother = {shown(s)}; expected \"rts\" (or no smoother key)",
                             f"{where}.smoother")
        if kw.get("method", "ekf") == "pf":
            raise InputError("the RTS smoother runs after a Gaussian filter: method = \"ekf\" "
                             "or \"ukf\", not \"pf\"", f"{where}.smoother")
        kw["smoother"] = s
    if "sensors" in data:
        kw["sensors"] = _names(data["sensors"], f"{where}.sensors")
    if "odometry" in data:
        o = data["odometry"]
        if not isinstance(o, str) or not o:
            raise InputError(f"odometry = {shown(o)}; expected the name of an encoders sensor",
                             f"{where}.odometry")
        if o in kw.get("sensors", ()):
            raise InputError(f"{o!r} drives the model's inputs (odometry); it cannot also be a "
                             "measurement: leave it out of sensors", f"{where}.sensors")
        kw["odometry"] = o
    if "dt_max" in data:
        x = parse_quantity(data["dt_max"], f"{where}.dt_max", positive=True).value
        if not DT_MAX_RANGE[0] <= x <= DT_MAX_RANGE[1]:
            raise InputError(f"dt_max = {x:g}; expected {DT_MAX_RANGE[0]:g} to "
                             f"{DT_MAX_RANGE[1]:g} s", f"{where}.dt_max")
        kw["dt_max"] = x
    if "substeps" in data:
        kw["substeps"] = _int(data["substeps"], 1, MAX_SUBSTEPS, f"{where}.substeps")
    if "x0" in data:
        kw["x0"] = _numbers(data["x0"], f"{where}.x0", positive=False)
    if "P0" in data:
        kw["P0"] = _numbers(data["P0"], f"{where}.P0", positive=True)
    for key in ("state_density", "input_sigma", "augment_density"):
        if key in data:
            kw[key] = _numbers(data[key], f"{where}.{key}", positive=False, nonneg=True)
    if "augment" in data:
        kw["augment"] = _numbers(data["augment"], f"{where}.augment", positive=True)
    if "params" in data:
        kw["params"] = _numbers(data["params"], f"{where}.params", positive=False)
    extra = set(kw.get("augment_density", {})) - set(kw.get("augment", {}))
    if extra:
        name = sorted(extra)[0]
        raise InputError(f"{name!r} is not an augmented parameter (augment: "
                         f"{', '.join(kw.get('augment', {})) or 'none'})",
                         f"{where}.augment_density.{name}")
    if "gate" in data:
        kw["gate"] = _level(data["gate"], f"{where}.gate")
    if "level" in data:
        kw["level"] = _level(data["level"], f"{where}.level")
    if "particles" in data:
        if kw.get("method", "ekf") != "pf":
            raise InputError("particles is a key of the particle filter (method = \"pf\")",
                             f"{where}.particles")
        kw["particles"] = _int(data["particles"], 10, MAX_PARTICLES, f"{where}.particles")
    if "seed" in data:
        kw["seed"] = _int(data["seed"], 0, 2**32 - 1, f"{where}.seed")
    if "tune" in data:
        tn = data["tune"]
        if isinstance(tn, str):
            tn = [tn]
        if not isinstance(tn, list) or not tn or not all(isinstance(v, str) for v in tn):
            raise InputError(f"tune = {shown(tn)}; expected a list of noise quantities such as "
                             "\"input_sigma.v\", \"sigma.gnss\"", f"{where}.tune")
        for v in tn:
            kind = v.split(".", 1)[0]
            if kind not in TUNE_KINDS or "." not in v:
                raise InputError(f"{v!r} is not a noise quantity; expected "
                                 "state_density.<state>, input_sigma.<input>, sigma.<sensor> "
                                 "or sigma.<sensor>.<column>", f"{where}.tune")
            if tn.count(v) > 1:
                raise InputError(f"{v!r} is named twice", f"{where}.tune")
        kw["tune"] = tuple(tn)
    if "feedback" in data:
        fb = data["feedback"]
        if not isinstance(fb, bool):
            raise InputError(f"feedback = {shown(fb)}; expected true (the controller acts on "
                             "the estimate) or false", f"{where}.feedback")
        if fb:
            for k in NOT_IN_LOOP:
                if k in data:
                    raise InputError(f"{k} is not a key of an estimator in the loop "
                                     "(feedback = true: a square-root EKF at the controller's "
                                     "samples); drop it", f"{where}.{k}")
            if kw.get("seed", 0) >= 2**31:
                raise InputError(f"seed = {kw['seed']}; in the loop a seed is below 2³¹",
                                 f"{where}.seed")
            if kw.get("method", "ekf") != "ekf":
                raise InputError(f"method = {kw['method']!r}: the estimator in the loop is the "
                                 "EKF (method = \"ekf\")", f"{where}.method")
        kw["feedback"] = fb
    return EstimatorSpec(**kw)


def sensor_devices(scn) -> dict:
    """The scenario's sensors, name → device (its ``[sensors]`` table; ``{}`` without one)."""
    dev = getattr(scn, "sensors", None)
    return dict(dev) if dev else {}


def _is_encoders(device) -> bool:
    return type(device).__name__ == "Encoders"


def check_estimator(scn, where: str = "estimator") -> EstimatorSpec:
    """Check the ``[estimator]`` table of a loaded scenario ``scn`` against its model and its
    ``[sensors]`` (module docstring); returns the :class:`EstimatorSpec`.

    Checked beyond :func:`read_estimator_table`: the scenario has sensors, and ``sensors`` and
    ``odometry`` name some of them (``odometry`` an encoders sensor whose wheels are inputs
    ``phi_dot_<wheel>`` of the model); ``x0``, ``P0`` and ``state_density`` name states;
    ``input_sigma`` names inputs; ``augment`` names parameters as ``wmrsim fit`` does; ``P0``
    gives every state and augmented parameter a standard deviation."""
    spec = read_estimator_table(scn.raw.get("estimator"), where)
    model = scn.model
    if spec.feedback:  # the filter runs on the plant, inside the sampled loop
        if not getattr(model, "is_closed_loop", False) or not getattr(model, "sampled", False):
            raise InputError("feedback = true puts the estimator between the sensors and a "
                             "sampled controller: the scenario needs a [controller] with a "
                             "rate [Hz]", f"{where}.feedback")
        model = model.plant
    devices = sensor_devices(scn)
    if not devices:
        raise InputError("an estimator needs sensors: add a [sensors] table (docs/sensors.md)",
                         where)
    for name in (*spec.sensors, *([spec.odometry] if spec.odometry else [])):
        if name not in devices:
            key = "odometry" if name == spec.odometry else "sensors"
            raise InputError(f"no sensor {name!r}{suggest(name, devices)} in [sensors]; it has "
                             f"{', '.join(devices)}", f"{where}.{key}")
    if spec.odometry:
        dev = devices[spec.odometry]
        if not _is_encoders(dev):
            raise InputError(f"sensor {spec.odometry!r} is a {type(dev).__name__}; odometry "
                             "reads an encoders sensor", f"{where}.odometry")
        odometry_inputs(model, dev, f"{where}.odometry")
    used = spec.sensors or tuple(n for n in devices if n != spec.odometry)
    for name in used:
        if _is_encoders(devices[name]):
            raise InputError(f"sensor {name!r} is wheel encoders: the filter reads encoders as "
                             f"odometry (odometry = {name!r}), not as a measurement",
                             f"{where}.sensors")
    if not used:
        raise InputError("no sensor to update on: [sensors] has only the odometry stream",
                         f"{where}.sensors")
    states, inputs = tuple(model.state_names), tuple(model.input_names)
    for key, names, what in (("x0", states, "state"), ("P0", states + tuple(spec.augment),
                                                       "state or augmented parameter"),
                             ("state_density", states, "state"),
                             ("input_sigma", inputs, "input")):
        for n in getattr(spec, key):
            if n not in names:
                raise InputError(f"{n!r} is not a {what} of the {model.name} model"
                                 f"{suggest(n, names)}; expected one of {', '.join(names)}",
                                 f"{where}.{key}.{n}")
    for key in ("augment", "params"):
        if getattr(spec, key):
            filter_params(scn, tuple(getattr(spec, key)), f"{where}.{key}")
    from ..models.param_names import parse_name

    for n in spec.augment:                  # the filter sets them by field and index
        try:
            parse_name(n, f"{where}.augment")
        except InputError as e:
            raise InputError(f"{e.detail}; an augmented parameter is named by its field and "
                             "index (a wheel by its row in the table: \"r[0]\")",
                             f"{where}.augment") from None
        if n in spec.P0:
            raise InputError(f"{n!r}: an augmented parameter's prior std is its augment "
                             "value; leave it out of P0", f"{where}.P0.{n}")
    for key, module, what in (("method", "particle", "the particle filter"),
                              ("augment", "augment", "augmented parameters")):
        wanted = spec.method == "pf" if key == "method" else bool(spec.augment)
        if wanted and not _have(f"wmrsim.estimation.{module}"):
            raise InputError(f"{what} are not in this build of wmrsim (no "
                             f"wmrsim.estimation.{module})", f"{where}.{key}")
    for v in spec.tune:
        kind, _, rest = v.partition(".")
        if kind == "sigma":
            sensor = rest.split(".", 1)[0]
            if sensor not in used:
                raise InputError(f"{v!r}: {sensor!r} is not a sensor the filter updates on "
                                 f"({', '.join(used)})", f"{where}.tune")
            continue
        names, table = (states, spec.state_density) if kind == "state_density" \
            else (inputs, spec.input_sigma)
        if rest not in names:
            what = "an input" if kind == "input_sigma" else "a state"
            raise InputError(f"{v!r}: {rest!r} is not {what} of the {model.name} model"
                             f"{suggest(rest, names)}; expected one of {', '.join(names)}",
                             f"{where}.tune")
        if not table.get(rest, 0.0) > 0:
            raise InputError(f"{v!r} is tuned from its start value, which must be > 0 (tuning "
                             f"is in logarithms): give [{where}.{kind}] {rest} a value",
                             f"{where}.tune")
    missing = [n for n in states if n not in spec.P0]
    if missing:
        raise InputError(f"no initial standard deviation for {', '.join(missing)}: give every "
                         f"state one (e.g. {missing[0]} = 0.1, in its unit)", f"{where}.P0")
    return spec


def filter_params(scn, names, where: str) -> list:
    """The :class:`~wmrsim.scenario.fit_params.FreeParam` of the parameter ``names`` (as
    ``wmrsim fit`` names them), start values from the scenario; :class:`InputError` at
    ``where`` for a name the model does not have."""
    from .fit_data import free_params
    from .fit_table import FitSpec

    try:
        return free_params(scn, tuple(names), FitSpec(), where)
    except InputError as e:                 # free_params names its table's `params` key
        detail = e.detail
        raise InputError(detail, where) from None


def _have(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def odometry_inputs(model, device, where: str) -> tuple[str, ...]:
    """The model inputs ``phi_dot_<wheel>`` [rad/s] the encoders ``device`` drives, one per
    wheel it counts; :class:`InputError` at ``where`` when the model has no such input (a
    model driven by torques or body velocities cannot be driven by wheel odometry)."""
    wheels = tuple(getattr(device, "wheels", ()) or ())
    names = tuple(model.input_names)
    if not wheels:
        wheels = tuple(n[len("phi_dot_"):] for n in names if n.startswith("phi_dot_"))
    out = tuple(f"phi_dot_{w}" for w in wheels)
    bad = [n for n in out if n not in names]
    if bad or not out:
        raise InputError(f"the {model.name} model has no input {bad[0] if bad else 'phi_dot_*'}"
                         f"; odometry drives a model by its wheel spin rates (inputs: "
                         f"{', '.join(names)})", where)
    return out


def feedback_loop(scn, spec: EstimatorSpec, where: str = "estimator"):
    """``(model, x0)`` of a scenario whose ``[estimator]`` has ``feedback = true``: its sampled
    closed loop with the controller on a square-root EKF's estimate
    (:class:`~wmrsim.estimation.feedback.EstimatedLoop`) from the ``sensors`` it names (all of
    them by default), the filter's process noise ``state_density`` and ``input_sigma``, the
    χ² ``gate``, ``substeps``; and the loop's full initial state by name — the scenario's
    ``x0``, the estimate's mean (``[estimator.x0]``, default the true ``x0``), the Cholesky
    factor of ``diag(P0²)`` and ``noise_seed = seed``."""
    from ..estimation.feedback import estimated_loop

    loop = scn.model
    plant = loop.plant
    devices = sensor_devices(scn)
    used = spec.sensors or tuple(devices)
    states, inputs = tuple(plant.state_names), tuple(plant.input_names)
    el = estimated_loop(loop, [devices[n] for n in used],
                        state_density=[spec.state_density.get(n, 0.0) for n in states],
                        input_sigma=[spec.input_sigma.get(n, 0.0) for n in inputs],
                        gate=spec.gate, substeps=spec.substeps)
    x0p = {n: float(scn.x0.get(n, 0.0)) for n in states}
    mean = [spec.x0.get(n, x0p[n]) for n in states]
    full = el.initial_state(x0p, [spec.P0[n] for n in states], mean=mean,
                            noise_seed=int(spec.seed))
    return el, dict(zip(el.state_names, (float(v) for v in full), strict=True))
