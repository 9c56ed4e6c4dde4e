"""One estimation run: a model, its sensors' streams and an ``[estimator]`` table → a filtered
(and smoothed) estimate, its consistency checks and its output files.

:func:`run_filter` is the pipeline, on plain objects (the scenario layer loads the file,
simulates or reads the streams and calls it: :mod:`wmrsim.scenario.estimate`):

1. the **motion model** — :func:`~.model.state_space` of the model with the filter's
   parameters (the robot's, or ``[estimator.params]``), the process noise of the table
   (``state_density`` per state, ``input_sigma`` per input) and the augmented parameters;
   with ``odometry``, the model's wheel inputs ``phi_dot_<w>`` are the encoders' rates,
   ``(φ_w(t_{j+1}) − φ_w(t_j)) / (t_{j+1} − t_j)`` at each interval's middle and linear in
   between (:func:`odometry_signals`), from the stream's angle columns ``phi_<w>`` (the
   ticks read as angles): the motion over each encoder interval is, to second order in the
   rates' change, the one the ticks counted, within their quantisation ``2π/N``;
2. the **measurements** — one :class:`~.measurements.Measurement` per used sensor
   (:func:`~.measurements.measurement_for`), each with the table's gate;
3. the **epochs** — :func:`~.epochs.epochs_from_streams`: the streams' instants, and a grid
   so that no prediction spans more than ``dt_max``;
4. the **filter** — :func:`~.gaussian.ekf`, :func:`~.gaussian.ukf` or :func:`~.particle.pf`
   from ``x0`` (the table's values over the model's initial state; augmented parameters
   start at the filter's values) with ``P0 = diag(std²)``; then :func:`~.gaussian.rts` with
   ``smoother = "rts"``;
5. the **checks** — :func:`~.result.consistency` at the table's ``level``: mean NIS per sensor
   in its χ² band, NEES in its band when the truth is known, innovation whiteness; the
   verdict is ``"consistent"`` only when every check it rests on passes, and
   ``reasons`` says which failed.

:func:`write_outputs` writes ``estimate.csv``, ``innovations.csv`` and the figures into a
folder; the caller writes ``meta.json`` (:func:`meta_of`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..inputs.signals import Signal

__all__ = ["EstimationRun", "run_filter", "odometry_signals", "write_outputs", "meta_of",
           "used_sensors", "noise_grid", "perturbed_inputs"]


@dataclass(frozen=True)
class EstimationRun:
    """What :func:`run_filter` made.

    ``estimate`` the :class:`~.result.Estimate` (smoothed with RTS); ``filtered`` the
    filter's own when smoothed (else the same object); ``names``/``units``/``angles`` the
    estimated states (the model's, then augmented parameters); ``truth`` (K, n) at the epochs
    or ``None``; ``checks`` :func:`~.result.consistency`'s dict (of the filter: NIS is the
    filter's, NEES of the final estimate); ``verdict`` ``"consistent"`` | ``"inconsistent"``;
    ``reasons`` one sentence per failed check; ``sensors`` name → kind of the used streams;
    ``measurements`` their :class:`~.measurements.Measurement`; ``info`` what else the
    outputs report (odometry stream, gate thresholds)."""

    spec: object
    estimate: object
    filtered: object
    names: tuple[str, ...]
    units: tuple[str, ...]
    angles: tuple[int, ...]
    truth: np.ndarray | None
    checks: dict
    verdict: str
    reasons: tuple[str, ...]
    sensors: dict
    measurements: tuple
    info: dict = field(default_factory=dict)


def used_sensors(spec, devices: Mapping) -> tuple[str, ...]:
    """The sensors the filter updates on: ``spec.sensors``, or every one of ``devices`` but
    the odometry stream, in the ``[sensors]`` table's order."""
    return tuple(spec.sensors) or tuple(n for n in devices if n != spec.odometry)


def odometry_signals(stream, inputs: tuple[str, ...], wheels: tuple[str, ...]) -> dict:
    """The wheel-rate inputs from an encoders ``stream``: input name → a linear
    :class:`~wmrsim.inputs.signals.Table` through the mean rates ``(φ(t_{j+1}) − φ(t_j)) /
    Δt_j`` [rad/s] placed at the intervals' middles (module docstring), for ``inputs[i]``
    from the column ``phi_<wheels[i]>`` [rad]; the first and last rates hold before and after
    them. Continuous, not held: a rate that jumped at each sample — the filter's epochs —
    would be read on either side of the jump by the RK4 stages at the interval's ends (by
    the rounding of the times), mixing neighbouring intervals' rates. :class:`InputError` for
    a stream with fewer than two samples or without the column."""
    from ..inputs.signals import Table

    t = np.asarray(stream.t, float)
    if t.size < 2:
        raise InputError(f"the odometry stream {stream.name!r} has {t.size} sample(s); it needs "
                         "at least two to give wheel rates", "estimator.odometry")
    out = {}
    for name, w in zip(inputs, wheels):
        col = f"phi_{w}"
        if col not in stream.columns:
            raise InputError(f"the odometry stream {stream.name!r} has no column {col!r} "
                             f"(columns: {', '.join(stream.columns)})", "estimator.odometry")
        phi = np.asarray(stream[col], float)
        rate = np.diff(phi) / np.diff(t)
        out[name] = Table(ts=0.5 * (t[1:] + t[:-1]), values=rate, interp="linear")
    return out


def noise_grid(t0: float, t1: float, dt_max: float) -> np.ndarray:
    """The regular grid of the filter's epochs (:func:`~.epochs.epochs_from_streams`): ``t0 +
    (t1 − t0) j / n``, j = 0 … n, with the fewest ``n`` intervals of at most ``dt_max``."""
    n = max(1, int(math.ceil((t1 - t0) / dt_max * (1 - 1e-12))))
    return t0 + (t1 - t0) * np.arange(n + 1) / n


def perturbed_inputs(model, inputs: Mapping, spec, t_span, skip=()) -> dict:
    """The inputs of a simulated robot whose motion has the noise the filter assumes: each
    input ``u_i`` with ``input_sigma`` σ_i > 0 (but those in ``skip``: odometry inputs, whose
    noise is the encoders') becomes ``u_i(t) + σ_i w_{ij}``, ``w_{ij} ~ 𝒩(0, 1)`` held over
    each interval ``(τ_j, τ_{j+1}]`` of :func:`noise_grid` — the filter's intervals when the
    sensors' instants are on that grid — drawn from the estimator's ``seed``. (Each noise
    starts a millionth of the interval after ``τ_j``: a sensor sampled at ``τ_j`` sees the
    robot driven by the interval before, as the filter's measurement model ``h(t_k, x_k)``
    with the nominal input says.) Returns input
    name → signal (the others unchanged). ``state_density`` is not simulated: it stands for
    what the model leaves out."""
    from ..inputs.signals import Table, parse_signal

    sig = {n: spec.input_sigma.get(n, 0.0) for n in model.input_names if n not in skip}
    out = dict(inputs)
    if not any(v > 0 for v in sig.values()):
        return out
    rng = np.random.default_rng([int(spec.seed), 1])
    grid = noise_grid(float(t_span[0]), float(t_span[1]), spec.dt_max)
    shift = 1e-6 * float(np.min(np.diff(grid))) if grid.size > 1 else 0.0
    for n in model.input_names:
        if sig.get(n, 0.0) > 0:
            w = rng.standard_normal(grid.size) * sig[n]
            out[n] = _Perturbed(parse_signal(inputs[n], f"inputs.{n}"),
                                Table(ts=grid + shift, values=w, interp="previous"))
    return out


class _Perturbed(Signal):
    """``base(t) + noise(t)``: a signal with a held noise added (:func:`perturbed_inputs`)."""

    base: Signal
    noise: Signal

    def __call__(self, t):
        return self.base(t) + self.noise(t)

    def jump_times(self) -> np.ndarray:
        return np.union1d(type(self.base).jump_times(self.base),
                          type(self.noise).jump_times(self.noise))

    def kink_times(self) -> np.ndarray:
        return type(self.base).kink_times(self.base)


def _vector(table: Mapping, names, default: float = 0.0) -> np.ndarray:
    return np.array([float(table.get(n, default)) for n in names])


def run_filter(model, params, inputs: Mapping, x0: Mapping, t_span, devices: Mapping,
               streams: Mapping, spec, *, filter_params=None, augment_start=None,
               truth: Callable | None = None, augment_truth=None,
               augment_units=None) -> EstimationRun:
    """Filter ``streams`` (name → :class:`~wmrsim.sensors.stream.Stream`) of the sensors
    ``devices`` (name → device) with the ``[estimator]`` table ``spec``
    (:class:`~wmrsim.scenario.estimator_table.EstimatorSpec`) on ``model`` (module
    docstring).

    ``params`` the robot's parameter pytree and ``filter_params`` the filter's (default the
    same); ``inputs`` input name → signal (the scenario's), ``x0`` state name → value (the
    scenario's initial state), ``t_span`` (t0, t1) [s]. ``augment_start`` (p,) the augmented
    parameters' start values (their values in ``filter_params``) and ``augment_truth`` (p,)
    their true values, ``augment_units`` their units (default the state space's). ``truth``:
    a function of the epochs' times (K,) → the true states
    (K, n_x), when known (a simulation) — then NEES is computed. Returns an
    :class:`EstimationRun`."""
    from .._float64 import float64
    from ..sim.integrate import prepare

    used = used_sensors(spec, devices)
    fparams = params if filter_params is None else filter_params
    inputs = dict(inputs)
    info: dict = {}
    with float64():
        if spec.odometry:
            enc = streams[spec.odometry]
            wheels = tuple(enc.info.get("wheels") or [c[len("phi_"):] for c in enc.columns
                                                      if c.startswith("phi_")])
            names_in = tuple(f"phi_dot_{w}" for w in wheels)
            inputs.update(odometry_signals(enc, names_in, wheels))
            info["odometry"] = {"sensor": spec.odometry, "inputs": list(names_in),
                                "samples": int(np.asarray(enc.t).size)}
        x_start, u, p = prepare(model, dict(x0) | dict(spec.x0), inputs, fparams)
        info["augment_units"] = augment_units
        return _filter(model, p, u, x_start, t_span, devices, streams, spec, used, info,
                       augment_start, truth, augment_truth)


def _filter(model, p, u, x_start, t_span, devices, streams, spec, used, info, augment_start,
            truth, augment_truth) -> EstimationRun:
    from .epochs import epochs_from_streams
    from .measurements import measurement_for
    from .model import state_space

    aug = tuple(spec.augment)
    ss = state_space(model, p, u, substeps=spec.substeps, augment=aug,
                     state_density=_vector(spec.state_density, model.state_names),
                     input_sigma=_vector(spec.input_sigma, model.input_names),
                     augment_density=_vector(spec.augment_density, aug) if aug else None)
    meas = []
    for n in used:
        m = measurement_for(devices[n], model, p, u)
        meas.append(dataclasses.replace(m, name=n, gate=spec.gate))
    t0, t1 = (float(v) for v in t_span)
    sub = {n: streams[n] for n in used}
    epochs = epochs_from_streams(sub, meas, t0, t1, dt_max=spec.dt_max)
    start = np.asarray(augment_start if augment_start is not None else [], float)
    m0 = np.concatenate([np.asarray(x_start, float), start])
    std = np.concatenate([_vector(spec.P0, model.state_names),
                          _vector(spec.augment, aug)])
    P0 = np.diag(std**2)
    tuning = None
    if spec.tune:  # the noise that makes this log most likely, then the filter with it
        from .tune import tune_noise

        tuning = tune_noise(ss, meas, [(epochs, m0, P0)], spec.tune, level=spec.level)
        info["tuning"] = tuning.as_dict()
        if tuning.converged:
            ss, meas = tuning.apply(ss, meas)
    est = _run_method(spec, ss, meas, epochs, m0, P0)
    filtered = est
    if spec.smoother == "rts":
        from .gaussian import rts

        est = rts(ss, est, epochs)
    tr = None
    if truth is not None:
        tr = np.asarray(truth(np.asarray(epochs.t, float)), float)
        if aug:
            tr = np.column_stack([tr, np.broadcast_to(np.asarray(augment_truth, float),
                                                      (tr.shape[0], len(aug)))])
    checks = _checks(filtered, est, tr, spec.level)
    reasons = tuple(_failed(checks, checks["check_level"]))
    if tuning is not None and not tuning.converged:
        reasons += (f"the noise tuning did not converge ({tuning.message}); the filter ran "
                    "with the table's noise",)
    a_units = info.pop("augment_units", None)
    units = tuple(model.state_units) + (tuple(a_units) if a_units is not None
                                        else tuple(_aug_units(ss, model, aug)))
    info["gate"] = {m.name: _gate(m) for m in meas} if spec.gate is not None else None
    info["epochs"] = int(np.asarray(epochs.t).size)
    return EstimationRun(spec=spec, estimate=est, filtered=filtered, names=tuple(ss.names),
                         units=units, angles=tuple(ss.angles), truth=tr, checks=checks,
                         verdict="inconsistent" if reasons else "consistent", reasons=reasons,
                         sensors={n: _kind(devices[n], streams.get(n)) for n in used},
                         measurements=tuple(meas), info=info)


def _run_method(spec, ss, meas, epochs, m0, P0):
    if spec.method == "ekf":
        from .gaussian import ekf

        return ekf(ss, meas, epochs, m0, P0)
    if spec.method == "ukf":
        from .gaussian import ukf

        return ukf(ss, meas, epochs, m0, P0)
    from .particle import pf

    return pf(ss, meas, epochs, m0, P0, particles=spec.particles, seed=spec.seed)


def _gate(m) -> dict:
    """The gate of one measurement: its level, degrees of freedom and χ² threshold."""
    from scipy.stats import chi2

    d = len(m.columns)
    return {"level": m.gate, "dof": d, "threshold": float(chi2.ppf(m.gate, d))}


def _kind(device, stream) -> str:
    kind = getattr(stream, "kind", None)
    return str(kind) if kind else type(device).__name__.lower()


def _aug_units(ss, model, aug) -> tuple[str, ...]:
    units = tuple(getattr(ss, "units", ()))
    n = len(model.state_names)
    return units[n:n + len(aug)] if len(units) == n + len(aug) else ("",) * len(aug)


def check_level(level: float, sensors: int, nees: bool) -> float:
    """The level of each check of a verdict at the family ``level``: ``1 − (1 − level) / m``
    for its ``m = 2 · sensors (+ 1 with the NEES)`` checks (each sensor's NIS band and
    whiteness test). By the union bound a consistent filter then fails the verdict with
    probability at most ``1 − level`` — at 95 % for each of m = 4 checks it would fail up to
    one run in five."""
    m = 2 * sensors + (1 if nees else 0)
    return 1.0 - (1.0 - level) / max(m, 1)


def _checks(filtered, est, truth, level) -> dict:
    """:func:`~.consistency.consistency` of the final estimate (its innovations are the
    filter's: a smoother keeps them) at each check's level (:func:`check_level` of the family
    ``level``); with the truth, ``nees`` is :func:`nees_over_run`'s check, which allows for a
    run's errors being correlated in time (``band_if_independent``: the band K independent
    epochs would have), and ``verdict_band`` one epoch's. ``level`` and ``check_level`` are
    in the dict."""
    from .consistency import consistency

    nees = None
    if truth is not None:
        try:
            nees = est.nees(truth)
        except np.linalg.LinAlgError:       # a covariance singular at some epoch
            nees = None
    used = sum(1 for inn in est.innovations.values() if np.any(np.asarray(inn.used)))
    each = check_level(level, used, nees is not None)
    checks = consistency(est, truth if nees is not None else None, each)
    checks.pop("consistent", None)          # the verdict is :func:`_failed`'s
    checks["level"], checks["check_level"] = level, each
    level = each
    if nees is not None:
        plain = checks.pop("nees", None) or {}
        from scipy.stats import chi2

        n = len(est.names)
        rep = nees_over_run(nees, n, level)
        wide = [float(chi2.ppf((1 - level) / 2, n)), float(chi2.ppf((1 + level) / 2, n))]
        rep.update(band_if_independent=plain.get("band"), verdict_band=wide,
                   verdict_inside=None if rep["mean"] is None else
                   bool(wide[0] <= rep["mean"] <= wide[1]))
        checks["nees"] = rep
    elif truth is not None:
        checks["nees"] = {"mean": None, "note": "not computed: the covariance is singular at "
                          "some epoch (a direction the filter knows exactly)"}
    return checks


def nees_over_run(nees: np.ndarray, n: int, level: float) -> dict:
    """The NEES check of one run, whose K epochs' errors are correlated in time (a filter's
    error at one epoch is mostly the error of the epoch before): the mean NEES of K epochs
    varies as that of ``K_eff = K / τ`` independent χ²_n samples, τ the integrated
    autocorrelation time ``1 + 2 Σ_{l=1}^{M} ρ_l`` of the NEES series (its sample
    autocorrelation ρ, Sokal's window: the smallest M ≥ 5 τ(M)). The band is then
    ``χ²_{K_eff n}⁻¹((1 ∓ level)/2) / K_eff`` (:func:`~.consistency.chi2_band` for a
    non-integer count); with independent errors (τ = 1) it is the plain band of K epochs.
    Returns ``epochs``, ``tau``, ``effective``, ``mean``, ``band``, ``inside``."""
    from scipy.stats import chi2

    e = np.asarray(nees, float)
    e = e[np.isfinite(e)]
    K = int(e.size)
    if K == 0:
        return {"epochs": 0, "tau": None, "effective": 0, "mean": None, "band": None,
                "inside": None}
    x = e - e.mean()
    den = float(np.dot(x, x))
    tau = 1.0
    if den > 0 and K > 2:
        f = np.fft.rfft(x, 2 * K)
        acf = np.fft.irfft(f * np.conj(f))[:K] / den
        csum = 1.0 + 2.0 * np.cumsum(acf[1:])
        m = np.arange(1, K)
        ok = m >= 5.0 * csum
        tau = float(csum[np.argmax(ok)]) if ok.any() else float(csum[-1])
    tau = min(max(tau, 1.0), float(K))
    keff = K / tau
    lo = float(chi2.ppf((1 - level) / 2, keff * n) / keff)
    hi = float(chi2.ppf((1 + level) / 2, keff * n) / keff)
    mean = float(e.mean())
    return {"epochs": K, "dof": n, "tau": tau, "effective": keff, "mean": mean,
            "band": [lo, hi], "inside": bool(lo <= mean <= hi)}


def _failed(checks: dict, level: float) -> list[str]:
    """One sentence per failed check of the verdict: a sensor's mean NIS outside its band, its
    innovations not white; a run with no update at all fails too (nothing was checked).

    With the truth, the run's mean NEES fails the verdict only outside the band of a single
    epoch's χ²_n (``verdict_band``): a run's errors are correlated over times comparable to
    the run itself (a filter's error is mostly the error of the epoch before, and in a weakly
    observed direction it persists for seconds), so the mean of one run's epochs varies
    nearly as much as one epoch — on the bundled trailer chain four seeds of a consistent
    filter gave 5.1, 7.1, 3.6 and 3.0 for n = 5, outside the bands :func:`nees_over_run`
    estimates from the run (reported as ``band``) three times of four. The wide band never
    fails a consistent filter and still catches a gross error (a particle cloud collapsed to
    a point); the NIS of a consistent filter is white, and its band exact."""
    out = []
    pct = f"{100 * level:.4g} %"
    made = 0
    for name, c in (checks.get("sensors") or {}).items():
        if c.get("inside") is not None:
            made += 1
            if not c["inside"]:
                lo, hi = c["band"]
                side = "above" if c["mean_nis"] > hi else "below"
                out.append(f"{name}: mean NIS {c['mean_nis']:.4g} over {c['updates']} updates "
                           f"is {side} its {pct} band [{lo:.4g}, {hi:.4g}]")
        w = c.get("whiteness") or {}
        if w.get("white") is False:
            q = ", ".join(f"{v:.3g}" for v in w["ljung_box"])
            out.append(f"{name}: innovations not white (Ljung–Box Q = {q} over lags 1–"
                       f"{len(w['lags'])}, limit {w['limit']:.3g}; {w['outside']} "
                       f"autocorrelations outside ±{w['bound']:.3g})")
    n = checks.get("nees") or {}
    if n.get("verdict_inside") is False:
        lo, hi = n["verdict_band"]
        side = "above" if n["mean"] > hi else "below"
        out.append(f"NEES: mean {n['mean']:.4g} over {n['epochs']} epochs is {side} even one "
                   f"epoch's {pct} band [{lo:.4g}, {hi:.4g}] (χ²_{n['dof']})")
    if not made:
        out.append("no check was made: no sensor updated the estimate")
    return out


def _wrap(a):
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def column_name(name: str) -> str:
    """A state's name as a CSV column: brackets (an augmented parameter's index, ``r[0]``)
    become parentheses (``r(0)``), since brackets in a header hold the column's unit."""
    return name.replace("[", "(").replace("]", ")")


def _header(name: str, unit: str) -> str:
    name = column_name(name)
    return f"{name} [{unit}]" if unit else name


def _fmt(v: float) -> str:
    return repr(float(v)) if np.isfinite(v) else ("nan" if np.isnan(v) else str(float(v)))


def estimate_table(run: EstimationRun) -> tuple[list[str], np.ndarray]:
    """The columns of ``estimate.csv`` and its rows (K, ·): ``t``, the mean of each state,
    ``std_<state>`` (√ of the covariance's diagonal), and with the truth ``true_<state>`` and
    ``err_<state>`` (estimate − truth, angles wrapped to (−π, π]); names as
    :func:`column_name` writes them."""
    est = run.estimate
    t = np.asarray(est.t, float)
    mean = np.asarray(est.mean, float)
    std = np.sqrt(np.maximum(np.diagonal(np.asarray(est.cov, float), axis1=1, axis2=2), 0.0))
    head = ["t [s]"] + [_header(n, u) for n, u in zip(run.names, run.units)] + \
        [_header(f"std_{n}", u) for n, u in zip(run.names, run.units)]
    cols = [t[:, None], mean, std]
    if run.truth is not None:
        err = mean - run.truth
        for i in run.angles:
            err[:, i] = _wrap(err[:, i])
        head += [_header(f"true_{n}", u) for n, u in zip(run.names, run.units)]
        head += [_header(f"err_{n}", u) for n, u in zip(run.names, run.units)]
        cols += [run.truth, err]
    return head, np.column_stack(cols)


def innovation_rows(run: EstimationRun) -> tuple[list[str], list[list[str]]]:
    """The columns and rows of ``innovations.csv``: one row per block with a sample (time,
    sensor, block index, NIS, whether the gate rejected it, then ``nu_<component>`` for the
    components of every sensor, empty where a sensor has no such component), by time, the
    sensors in their order at one instant."""
    est = run.estimate
    t = np.asarray(est.t, float)
    comps: list[str] = []
    for m in run.measurements:
        for c in m.columns:
            if c not in comps:
                comps.append(c)
    head = ["t [s]", "sensor", "block", "nis", "gated"] + [f"nu_{c}" for c in comps]
    keyed = []
    for order, m in enumerate(run.measurements):
        inn = est.innovations[m.name]
        nis = np.asarray(inn.nis, float)
        nu = np.asarray(inn.nu, float)
        gated = np.asarray(inn.gated, bool)
        ks, bs = np.nonzero(np.isfinite(nis))
        for k, b in zip(ks, bs):
            row = [_fmt(t[k]), m.name, str(int(b)), _fmt(nis[k, b]),
                   "1" if gated[k, b] else "0"]
            vals = dict(zip(m.columns, nu[k, b]))
            row += [_fmt(vals[c]) if c in vals else "" for c in comps]
            keyed.append((k, order, b, row))
    keyed.sort(key=lambda r: r[:3])
    return head, [r[3] for r in keyed]


def write_outputs(run: EstimationRun, folder: Path, *, plots: bool = True,
                  failed: list | None = None, executor=None) -> list[str]:
    """Write ``estimate.csv``, ``innovations.csv`` and (``plots``) the figures of ``run`` into
    ``folder`` (each file whole or not at all); returns the names written. A figure that
    cannot be drawn is skipped and, with a list ``failed``, named there
    (:func:`~.plots.write_plots`)."""
    import csv
    import io

    from .._files import atomic_write_text, write_csv

    folder = Path(folder)
    head, rows = estimate_table(run)
    write_csv(folder / "estimate.csv", head, rows)
    ihead, irows = innovation_rows(run)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ihead)
    w.writerows(irows)
    atomic_write_text(folder / "innovations.csv", buf.getvalue())
    files = ["estimate.csv", "innovations.csv"]
    if plots:
        from .plots import write_plots

        files += write_plots(run, folder, failed, executor)
    return files


def _plain(v):
    """``v`` with numpy scalars and arrays as plain Python numbers and lists, for JSON."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        x = float(v)
        return x if math.isfinite(x) else None
    return v


def meta_of(run: EstimationRun) -> dict:
    """The content of ``meta.json`` for ``run`` (without ``files``, ``scenario``, ``data``,
    which the caller adds): method, sensors, gates, the consistency checks, the verdict and
    the reasons, the log-likelihood."""
    spec = run.spec
    return _plain({
        "method": spec.label,
        "states": list(run.names),
        "units": list(run.units),
        "sensors": run.sensors,
        "odometry": run.info.get("odometry"),
        "gate": run.info.get("gate"),
        "level": spec.level,
        "epochs": run.info.get("epochs"),
        "truth_known": run.truth is not None,
        "consistency": run.checks,
        "verdict": run.verdict,
        "reasons": list(run.reasons),
        "loglik": float(run.filtered.loglik),
        "tuning": run.info.get("tuning"),
        "filter_info": {k: v for k, v in (getattr(run.filtered, "info", {}) or {}).items()
                        if np.ndim(v) == 0},
    })
