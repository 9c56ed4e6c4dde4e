"""``wmrsim.fit(scenario, data)``: a scenario's parameters fitted to robot logs, with outputs.

The scenario gives the model, the start values (``[params]``), the initial state and the inputs
the logs do not hold; its ``[fit]`` table (:mod:`.spec`) says what the logs measure, how well,
and which parameters are free. Each log (CSV, :mod:`wmrsim.inputs.logs`) gives

* the **inputs**: every model input whose column is in the log (``[fit.columns]`` maps names)
  is read from it (zero-order hold by default, ``[fit] interp``), the others come from the
  scenario's ``[inputs]``;
* the **measurements**: the channels named in ``[fit.sigma]`` (or ``[fit.weights]``), states
  or derived quantities of the model, converted to the model's units;
* the **initial state**: the scenario's ``[initial]``, with the measured states taken from the
  log's first row; the simulation starts at the log's first time.

Then :func:`~.estimator.estimate` fits, :func:`~.uncertainty.summarise` reports, and
parameters the data do not determine (a direction of the scaled Jacobian with a singular value
below 10⁻⁸ of the largest) are held at their start values and the others fitted again: they
are reported as undetermined, with no estimate. With ``out``, the folder ``<out>/<name>_fit/``
gets ``fit.json``, ``fitted.toml`` (the scenario with the fitted values, ready for ``wmrsim
run``; for a robot given as a file also ``<robot>_fitted.toml``, which it names) and the
figures (:mod:`.plots`).

A wheeled robot's parameters are named by table index or wheel name (``r[L]``) or by its
``[parameters]`` symbols (``b``): :mod:`.names`. Units assumed for columns without one (the
time column's included) are listed; columns whose numbers look like another unit are warned
(:func:`unit_warnings`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, shown
from ..scenario.fit_data import (  # noqa: F401
    DEG_MAX,
    DEG_STEP,
    MM_RATE,
    MM_SPEED,
    MS_SPAN,
    MS_STEP,
    unit_warnings,
)
from ..scenario.fit_data import experiment as _experiment
from ..scenario.fit_data import free_params as _free_params
from ..scenario.fit_params import FreeParam, hold_symbols, set_values
from ..scenario.fit_table import FitSpec, read_fit_table
from .estimator import Estimate, Experiment, Settings, estimate

__all__ = ["fit", "FitResult", "prepare_fit"]


@dataclass
class FitResult:
    """What :func:`fit` found.

    ``names`` the free parameters; ``values`` name → fitted value (the start value for an
    undetermined one); ``report`` the content of ``fit.json``; ``estimate`` the estimator's
    :class:`~.estimator.Estimate` (of the final fit); ``params`` the model's parameter pytree
    with the fitted values; ``status`` ``"converged"`` | ``"failed"``; ``folder`` and
    ``files`` what was written (with ``out``).
    """

    names: tuple[str, ...]
    values: dict
    report: dict
    estimate: Estimate
    params: object
    status: str
    scenario: object = None
    experiments: list = field(default_factory=list)
    folder: Path | None = None
    files: list = field(default_factory=list)

    @property
    def undetermined(self) -> list[str]:
        """Parameters the data do not determine (held at their start values)."""
        return list(self.report["identifiability"]["undetermined"])


def prepare_fit(scenario, data=None, params=None, segments: int | None = None,
                warnings: list | None = None):
    """The scenario, its :class:`~wmrsim.scenario.fit_table.FitSpec`, the free parameters and
    the experiments (what :func:`fit` fits), with everything checked: ``(scn, spec, free,
    experiments, assumed_units)``. ``params`` a list of names or one string of them separated
    by commas outside brackets (``"r[0],r[1],l[0,1]"``,
    :func:`~wmrsim.scenario.fit_names.split_names`). ``warnings``: a list that gets the unit
    warnings of the logs (:func:`unit_warnings`; for ``fit.json`` ``warnings`` and the command
    line's ``wmrsim: warning:`` lines)."""
    from ..scenario.fit_names import split_names
    from ..scenario.load import Scenario, load_scenario

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    base = Path(scn.source).parent if scn.source != "<dict>" else Path.cwd()
    where = f"{scn.source}: fit"
    spec = read_fit_table(scn.raw.get("fit"), base, where)
    if segments is not None and segments != "auto":
        if isinstance(segments, bool) or not isinstance(segments, int) or segments < 1:
            raise InputError(f"segments = {shown(segments)}; expected an integer ≥ 1 or "
                             "\"auto\"", "segments")
        spec = FitSpec(**{**spec.__dict__, "segments": segments})
    elif segments == "auto":
        spec = FitSpec(**{**spec.__dict__, "segments": None})
    if params is not None:
        names = tuple(split_names(params, "--params")) if isinstance(params, str) \
            else tuple(params)
        if not names:
            raise InputError("no parameter named", "--params")
    else:
        names = spec.params
    if not names:
        raise InputError("no free parameter: list them in [fit] params = [...] or --params",
                         where)
    if len(set(names)) != len(names):
        raise InputError(f"{list(names)} names a parameter twice", "--params")
    free = _free_params(scn, names, spec, where)
    files = [Path(data)] if isinstance(data, (str, os.PathLike)) else \
        [Path(d) for d in data] if data is not None else list(spec.data)
    if not files:
        raise InputError("no log: give --data LOG or [fit] data = [\"log.csv\"]", where)
    assumed: list[str] = []
    exps = [_experiment(scn, spec, f, f.stem, assumed, warnings) for f in files]
    return scn, spec, free, exps, assumed


def fit(scenario, data=None, params=None, out=None, *, segments: int | str | None = None,
        plots: bool = True, validate=None, executor=None) -> FitResult:
    """Fit a scenario's free parameters to logs (module docstring).

    ``scenario`` a scenario file (or a loaded :class:`~wmrsim.scenario.load.Scenario`) with a
    ``[fit]`` table; ``data`` a log file or a list of them (default: ``[fit] data``);
    ``params`` the free parameters, a list or ``"m,I,friction.sigma2"`` (default: ``[fit]
    params``); ``out`` an output root (``<out>/<name>_fit/`` is written), or ``None``;
    ``segments`` overrides ``[fit] segments`` (an integer, or ``"auto"``); ``validate``
    held-out logs (default ``[fit] validate``): the fitted model is simulated on them and
    compared; ``executor`` (optional, a ``concurrent.futures`` executor of worker processes,
    e.g. the command line's plot pool) draws the figures (:func:`~.plots.write_plots`).
    Returns a :class:`FitResult` whose ``status`` is ``"converged"`` (the solver converged
    and the residuals match the stated noise), ``"misfit"`` (they do not: the
    report names the channels and what to try) or ``"failed"``; bad input raises
    :class:`~wmrsim.errors.InputError` naming the file, the key or the column.

    Example (from the repository root; compiles a fit, so not run as a doctest)::

        res = fit("scenarios/fit/skid_steer.toml", out="out")
        res.values["m"], res.report["parameters"]["m"]["ci95"], res.undetermined
    """
    warns: list[str] = []
    scn, spec, free, exps, assumed = prepare_fit(scenario, data, params, segments, warns)
    where = f"{scn.source}: fit"
    settings = Settings(rtol=spec.rtol, atol=spec.atol, max_steps=spec.max_steps,
                        max_iter=spec.max_iter)
    for h in spec.hold:
        if h not in [fp.name for fp in free]:
            raise InputError(f"hold = {h!r} is not a free parameter (free: "
                             f"{', '.join(fp.name for fp in free)})", f"{where}.hold")
    auto = spec.segments is None
    if auto:          # the start-value simulation compiles while the bounds are probed
        from .estimator import precompile_simulations

        precompile_simulations(scn.model, scn.params, exps, settings, where)
    free, bound_notes = _physical_bounds(scn, free, where)
    checks = _validation_experiments(scn, spec, validate, assumed, warns)
    seg_info = []
    if auto:
        exps = [_auto(scn, e, settings, where, seg_info) for e in exps]
    attempts, tried = [], []
    while True:
        out_ = _fit_once(scn, spec, free, exps, settings, where)
        attempts.append(out_)
        tried.append(exps)
        gof = out_["gof"]
        # with automatic segments, a local minimum (residuals far above the noise) or a retry
        # that failed is tried again with shorter segments, from the start values
        converged = out_["est_final"].status == "converged"
        wrong_basin = (converged and gof is not None and not gof["passed"]
                       and gof["residual_variance"] > _RETRY_VARIANCE)
        failed_retry = not converged and len(attempts) > 1
        room = any(e.segments * 2 <= (e.t.size - 1) // 2 for e in exps)
        if not (auto and len(attempts) <= _RETRIES and (wrong_basin or failed_retry) and room):
            break
        exps = [dataclasses.replace(e, segments=min(2 * e.segments, (e.t.size - 1) // 2))
                for e in exps]
    best = _best_attempt(attempts)
    out_, exps = attempts[best], tried[best]
    res = _result(scn, spec, free, exps, out_, attempts, assumed, warns, bound_notes, seg_info,
                  checks, settings)
    if out is not None:
        _write(res, Path(out), spec, out_["final_free"], plots, executor)
    return res


#: Automatic segments: a fit whose residual variance is above this (a local minimum rather
#: than a model that misses an effect) is tried again with twice the segments, at most
#: :data:`_RETRIES` times (a retry that fails is retried too: the first attempt's verdict
#: stands only if it was not a wrong basin).
_RETRY_VARIANCE = 10.0
_RETRIES = 2


def _best_attempt(attempts) -> int:
    """The attempt a fit reports: of those whose solver converged with every sample
    reached, the one with the lowest measurement cost (a retry with more segments that lands
    in a worse basin, or fails, does not replace a better result); the last attempt when none
    converged."""
    ok = [i for i, a in enumerate(attempts) if a["est_final"].status == "converged"
          and a["est_final"].reached]
    return min(ok, key=lambda i: attempts[i]["est_final"].cost) if ok else len(attempts) - 1


def _auto(scn, e: Experiment, settings, where, info: list) -> Experiment:
    from .estimator import auto_segments

    S, i = auto_segments(scn.model, scn.params, e, settings, where)
    info.append({"log": e.name, **i})
    return dataclasses.replace(e, segments=S)


def _physical_bounds(scn, free, where):
    """The free parameters with their bounds narrowed to what the model accepts
    (:func:`~.bounds.model_bounds`), and a note per narrowed parameter."""
    from .bounds import model_bounds

    out, notes = [], {}
    probed = model_bounds(scn.model, scn.params, free)
    # ordering rules with both free (Fc ≤ Fs): the upper one is fitted as the lower one plus a
    # positive amount; the lower one is then bounded by its own rules only (the probe held
    # the upper at its start, which would cap it there)
    by_path = {(fp.path, fp.index): fp.name for fp in free}
    above, freed = {}, set()
    for lo_path, hi_path in getattr(scn.model, "parameter_order", lambda: [])():
        a, b = by_path.get((tuple(lo_path), None)), by_path.get((tuple(hi_path), None))
        if a is not None and b is not None:
            above[b], freed = a, freed | {a}
    for fp, (lo, hi) in zip(free, probed):
        if fp.name in freed:
            hi = math.inf
        nlo, nhi = max(fp.lower, lo), min(fp.upper, hi)
        if fp.name in above:
            if math.isfinite(fp.upper):      # a bound of the user's own: keep the box
                above.pop(fp.name)
            else:
                nlo, nhi = -math.inf, math.inf
        if (nlo, nhi) != (fp.lower, fp.upper):
            notes[fp.name] = [_f(nlo), _f(nhi)]
        if fp.name in above:
            notes[fp.name] = f"above {above[fp.name]}"
        if not nlo < fp.start < nhi:
            raise InputError(f"the start value {fp.name} = {fp.start:g} is on the edge of what "
                             f"the model accepts [{nlo:g}, {nhi:g}]", f"{where}.params")
        out.append(dataclasses.replace(fp, lower=nlo, upper=nhi, above=above.get(fp.name)))
    return out, notes


def _validation_experiments(scn, spec, validate, assumed, warns):
    files = ([Path(validate)] if isinstance(validate, (str, os.PathLike)) else
             [Path(v) for v in validate] if validate is not None else list(spec.validate))
    return [_experiment(scn, dataclasses.replace(spec, segments=1), f, f.stem, assumed,
                        warns) for f in files]


def _normalised(model, exps, predictions):
    """Per log ``(ŷ − y)/σ`` with angle differences wrapped (NaN where not simulated)."""
    units = dict(zip(list(model.state_names) + list(model.derived_names),
                     list(model.state_units) + list(model.derived_units)))
    out = []
    for e, pred in zip(exps, predictions):
        d = np.asarray(pred, float) - e.y
        for k, c in enumerate(e.channels):
            if units.get(c) == "rad":
                d[:, k] = np.arctan2(np.sin(d[:, k]), np.cos(d[:, k]))
        out.append(d / e.sigma)
    return out


#: A parameter within this fraction of its scale from a bound has ended "at" it.
_NEAR_BOUND = 1e-3
#: Restarts from the interior after a fit that ended at a bound.
_BOUND_RESTARTS = 2


def _near_bounds(free, theta) -> list[str]:
    """The parameters within :data:`_NEAR_BOUND` of their scale from a bound (for one kept
    above another: of that one)."""
    vals = {fp.name: float(t) for fp, t in zip(free, theta)}
    out = []
    for fp in free:
        th, sc = vals[fp.name], max(abs(vals[fp.name]), fp.scale)
        edges = [vals[fp.above]] if fp.above is not None else [fp.lower, fp.upper]
        if any(math.isfinite(b) and abs(th - b) <= _NEAR_BOUND * sc for b in edges):
            out.append(fp.name)
    return out


def _away_from_bounds(scn, free, exps, settings, where, est):
    """A fit that ends with parameters at a bound may sit on a false stationary point of the
    bound transformation (``θ = lower + exp(φ)`` has no slope as φ → −∞, so the fit cannot
    come back even where the cost falls inwards, e.g. a static friction level collapsed onto
    the Coulomb level): fit again from the fitted values with those parameters back at their
    start values (the same compiled program), at most :data:`_BOUND_RESTARTS` times, and keep
    the lower cost."""
    for _ in range(_BOUND_RESTARTS):
        if est.status != "converged":        # a failed fit is reported as such, not retried
            return est
        near = _near_bounds(free, est.theta)
        if not near:
            return est
        fitted = {fp.name: float(t) for fp, t in zip(free, est.theta)}
        start = {fp.name: (fp.start if fp.name in near else
                           float(np.clip(fitted[fp.name], *_inside(fp)))) for fp in free}
        for fp in free:                       # keep an ordered pair's gap of the start
            if fp.above is not None and fp.name in near:
                other = next(f for f in free if f.name == fp.above)
                start[fp.name] = start[fp.above] + (fp.start - other.start)
        trial = [dataclasses.replace(fp, start=start[fp.name]) for fp in free]
        est2 = estimate(scn.model, scn.params, trial, exps, settings, where)
        if not (est2.status == "converged" and est2.cost < est.cost * (1 - 1e-9)):
            return est
        est = dataclasses.replace(est2, wall_s=est.wall_s + est2.wall_s,
                                  compile_s=est.compile_s + est2.compile_s)
    return est


def _fit_once(scn, spec, free, exps, settings, where) -> dict:
    """One fit at the given segments: estimate, hold one parameter per unseen direction and
    fit the rest again, the goodness of fit of the final one."""
    from .diagnostics import goodness_of_fit
    from .uncertainty import choose_held, combinations, summarise

    n0 = sum(len(e.x0_free) for e in exps)
    est = estimate(scn.model, scn.params, free, exps, settings, where)
    est = _away_from_bounds(scn, free, exps, settings, where, est)
    names = [fp.name for fp in free]
    summ = summarise(names, est.theta, est.jac, est.residuals, est.meas,
                     [fp.scale for fp in free], est.at_bound, spec.level, n_nuisance_free=n0)
    V = np.asarray(summ.get("null_directions", np.zeros((len(free), 0))), float)
    held: list[str] = []
    if V.size and V.shape[1]:
        held = list(choose_held(names, V, preferred=spec.hold))
    final_free, est_final, summ_final, combos = free, est, summ, []
    if held and len(held) < len(free) and est.reached:
        keep = [fp for fp in free if fp.name not in held]
        th = {fp.name: t for fp, t in zip(free, est.theta)}
        keep = [dataclasses.replace(fp, start=float(np.clip(th[fp.name], *_inside(fp))))
                for fp in hold_symbols(keep, {fp.name: fp.start for fp in free
                                              if fp.name in held})]
        est_final = estimate(scn.model, scn.params, keep, exps, settings, where)
        summ_final = summarise([fp.name for fp in keep], est_final.theta, est_final.jac,
                               est_final.residuals, est_final.meas, [fp.scale for fp in keep],
                               est_final.at_bound, spec.level, n_nuisance_free=n0)
        final_free = keep
        vals = {fp.name: fp.start for fp in free}
        ses = {fp.name: math.nan for fp in free}
        for j, fp in enumerate(keep):
            vals[fp.name], ses[fp.name] = float(est_final.theta[j]), float(summ_final["se"][j])
        try:
            combos = combinations(names, np.array([vals[n] for n in names]),
                                  np.array([ses[n] for n in names]), held, V)
        except ValueError:
            combos = []
    elif held and len(held) >= len(free):  # nothing determined: every parameter at its start
        held = list(names)
        final_free = []
        est_final = dataclasses.replace(est, theta=np.zeros(0))
    gof = None
    if est_final.reached:
        gof = goodness_of_fit(_normalised(scn.model, exps, est_final.predictions),
                              exps[0].channels, len(final_free) + n0)
    return {"est": est, "summ": summ, "held": held, "final_free": final_free,
            "est_final": est_final, "summ_final": summ_final, "combinations": combos,
            "gof": gof, "n0": n0, "segments": [e.segments for e in exps]}


def _result(scn, spec, free, exps, o, attempts, assumed, warns, bound_notes, seg_info, checks,
            settings) -> FitResult:
    from .._float64 import float64
    from .bounds import refusal
    from .diagnostics import information_criteria

    est, est_final, final_free = o["est"], o["est_final"], o["final_free"]
    with float64():
        fitted = set_values(scn.params, final_free, np.asarray(est_final.theta, float))
    values = {fp.name: fp.start for fp in free}
    values.update({fp.name: float(t) for fp, t in zip(final_free, est_final.theta)})
    why = refusal(scn.model, fitted)
    gof = o["gof"]
    if est_final.status != "converged":
        status, msg = "failed", est_final.message
    elif why is not None:
        status = "failed"
        msg = (f"the fit ended at values the model refuses ({why}); bound the parameters in "
               "[fit.bounds] or start closer")
    elif gof is not None and not gof["passed"]:
        status = "misfit"
        msg = (f"the solver converged ({est_final.message}) but the residuals do not match the "
               f"stated noise in {', '.join(gof['failed_channels'])}: "
               + "; ".join(gof.get("advice", [])[:2]))
    else:
        status, msg = "converged", est_final.message
    held = o["held"]
    if status == "converged" and held:
        msg += f"; held at their start values (the data cannot see them apart): {', '.join(held)}"
    report = _report(scn, spec, free, final_free, est, est_final, o["summ"], o["summ_final"],
                     held, values, exps, assumed, status, msg)
    report["goodness_of_fit"] = gof
    report["combinations"] = o["combinations"]
    report["identifiability"]["held"] = held
    k = len(final_free) + o["n0"] + sum((e.segments - 1) * len(scn.model.state_names)
                                        for e in exps)
    n_meas = int(np.sum(est_final.meas))
    chi2 = float(np.sum(est_final.residuals[est_final.meas] ** 2))
    report["n_fitted"] = k
    report.update(information_criteria(chi2, n_meas, len(final_free) + o["n0"]))
    report["timing"] = {
        "wall_s": sum(a["est"].wall_s + (a["est_final"].wall_s if a["est_final"] is not a["est"]
                                         else 0.0) for a in attempts),
        "compile_s": sum(a["est"].compile_s + (a["est_final"].compile_s
                                               if a["est_final"] is not a["est"] else 0.0)
                         for a in attempts)}
    report["bounds_from_model"] = bound_notes
    report["segments"] = {"automatic": spec.segments is None, "chosen": seg_info,
                          "used": o["segments"],
                          "attempts": [{"segments": a["segments"],
                                        "status": a["est_final"].status,
                                        "residual_variance": (a["gof"] or {}).get(
                                            "residual_variance")} for a in attempts]}
    if status != "converged":
        for entry in report["parameters"].values():
            if entry.get("estimate") is not None:
                entry["se"], entry["ci95"] = None, None
                entry["note"] = (f"no interval: the fit is a {status}, and intervals hold only "
                                 "for a model that matches the data")
    for a, b, rho in o["summ_final"].get("high_correlations", []):
        warns.append(f"{a} and {b} are correlated by {rho:+.3f}: the log hardly tells them "
                     "apart (their intervals are wide together)")
    report["warnings"] = warns
    report["validation"] = ([_validate_on(scn, fitted, e, settings, f"{scn.source}: fit."
                                          f"validate: {e.name}") for e in checks]
                            if est_final.reached else [])
    if status == "converged" and any(not v["passed"] for v in report["validation"]):
        bad = [v["log"] for v in report["validation"] if not v["passed"]]
        status = "misfit"
        msg = (f"fitted, but the model does not predict the held-out log(s) {', '.join(bad)} "
               "within their noise (see validation in fit.json)")
        report["status"], report["message"] = status, msg
    return FitResult(names=tuple(fp.name for fp in free), values=values, report=report,
                     estimate=est_final, params=fitted, status=status, scenario=scn,
                     experiments=list(exps))


def _validate_on(scn, params, e: Experiment, settings, where) -> dict:
    """The fitted model on a held-out log ``e`` (:func:`~.diagnostics.validation_metrics`).

    The parameters are the fitted ones and are not touched; what the held-out log needs of its
    own is what any log needs, its initial state — the measured states start at its first
    sample, which is as noisy as the others, and a heading off by its noise alone moves a
    long pose log by many σ. So the initial states (and, where the fitted model drifts from
    this log — :func:`~.estimator.auto_segments` at the fitted values — the segment states)
    are estimated on it, with nothing else free: a prediction of the log from its own
    states, as a system-identification toolbox's ``compare`` with estimated initial
    conditions."""
    from .diagnostics import validation_metrics
    from .estimator import auto_segments

    S, info = auto_segments(scn.model, params, e, settings, where)
    ev = dataclasses.replace(e, segments=S)
    est = estimate(scn.model, params, [], [ev], settings, where)
    units = dict(zip(list(scn.model.state_names) + list(scn.model.derived_names),
                     list(scn.model.state_units) + list(scn.model.derived_units)))
    m = validation_metrics(e.y, est.predictions[0], e.sigma, e.channels,
                           angles=[units.get(c) == "rad" for c in e.channels])
    if not est.reached:
        m["passed"] = False
        m["note"] = "the fitted model's simulation did not reach every sample of this log"
    return {"log": e.name, "segments": S, "initial_states_fitted": True, **m}


def _inside(fp: FreeParam):
    """Bounds just inside ``fp``'s (a refit must start strictly inside)."""
    lo = fp.lower + 1e-9 * max(abs(fp.lower), 1.0) if math.isfinite(fp.lower) else -math.inf
    hi = fp.upper - 1e-9 * max(abs(fp.upper), 1.0) if math.isfinite(fp.upper) else math.inf
    return lo, hi


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _report(scn, spec, free, final_free, est, est_final, summ, summ_final, held, values, exps,
            assumed, status, msg) -> dict:
    names_final = [fp.name for fp in final_free]
    pars = {}
    for fp in free:
        entry = {"start": fp.start, "unit": fp.unit, "bounds": [_f(fp.lower), _f(fp.upper)]}
        if fp.name in held:
            entry.update(estimate=None, determined=False, held_at=fp.start,
                         note="the data cannot see it apart from others (identifiability): "
                              "held at its start value; see combinations")
        else:
            j = names_final.index(fp.name)
            se = summ_final["se"][j]
            entry.update(estimate=float(est_final.theta[j]), se=_f(se),
                         ci95=[_f(summ_final["ci"][j, 0]), _f(summ_final["ci"][j, 1])],
                         relative_se=_f(se / abs(est_final.theta[j]))
                         if est_final.theta[j] != 0 else None,
                         determined=fp.name not in summ_final["poorly_determined"],
                         at_bound=bool(est_final.at_bound[j]))
            if fp.name in summ_final["poorly_determined"]:
                entry["note"] = ("poorly determined: its standard error is more than half "
                                 "its value; the interval, not the value, is the result")
        pars[fp.name] = entry
    corr = {a: {b: _f(summ_final["corr"][i, j]) for j, b in enumerate(names_final)}
            for i, a in enumerate(names_final)}
    logs = []
    for e, z in zip(exps, _normalised(scn.model, exps, est_final.predictions)):
        logs.append({"name": e.name, "samples": int(e.t.size), "channels": list(e.channels),
                     "sigma": e.sigma.tolist(), "segments": e.segments,
                     "rms_residual": {c: _f(np.sqrt(np.nanmean((z[:, k] * e.sigma[k]) ** 2)))
                                      for k, c in enumerate(e.channels)},
                     "rms_normalised_residual": _f(np.sqrt(np.nanmean(z ** 2)))})
    return {
        "scenario": scn.source, "model": scn.model.plant.name, "status": status,
        "message": msg, "parameters": pars,
        "correlation": corr,
        "cost": est_final.cost, "iterations": est_final.iterations,
        "solver": {k: _f(v) if isinstance(v, float) else v
                   for k, v in est_final.solver.items()},
        "residual_variance": _f(summ_final["residual_variance"]), "dof": summ_final["dof"],
        "confidence_level": spec.level, "t_quantile": summ_final["t_quantile"],
        "identifiability": {
            "undetermined": held,
            "poorly_determined": list(summ_final["poorly_determined"]),
            "relative_singular_values": summ["singular_values"],
            "directions": summ["directions"],
            "criterion": "a direction of the scaled Jacobian J·diag(|θ|) with singular value "
                         "< 1e-8 of the largest is not seen by the data: one parameter of it "
                         "is held (hold = [...] or the largest weight) and the combinations "
                         "the data do see are reported; a relative standard error > 0.5 is "
                         "poorly determined"},
        "first_fit": ({"iterations": est.iterations, "cost": est.cost, "status": est.status}
                      if held else None),
        "logs": logs, "assumed_units": assumed,
        "timing": {"wall_s": est.wall_s + (est_final.wall_s if est_final is not est else 0),
                   "compile_s": est.compile_s + (est_final.compile_s if est_final is not est
                                                 else 0)},
        "settings": {"rtol": spec.rtol, "atol": spec.atol, "max_iter": spec.max_iter,
                     "segments": [e.segments for e in exps], "interp": spec.interp},
        "values": values,
    }


# -- outputs ---------------------------------------------------------------------------------
def _fitted_scenario(res: FitResult, final_free, folder: Path, extra: dict | None = None) -> dict:
    """The scenario's table with the fitted values written in and its file names made
    relative to ``folder`` (where ``fitted.toml`` goes).

    The values go where the user's file has them: ``[params]`` (nested tables such as
    ``[params.friction]``; an old name of a renamed key is replaced, not kept beside the new
    one), or, for the wheeled model, the robot table (:func:`_wheeled_into_robot`). A robot
    given as a file is written as a fitted robot file into ``folder``: ``extra`` (file name →
    table) gets it, and ``fitted.toml`` names it."""
    scn = res.scenario
    raw = copy.deepcopy(scn.raw)
    base = Path(scn.source).parent

    def rel(p: str) -> str:
        return os.path.relpath((base / p).resolve(), folder.resolve())

    raw["name"] = f"{scn.name}_fitted"
    if isinstance(raw.get("robot"), str):
        raw["robot"] = rel(raw["robot"])
    for v in (raw.get("inputs") or {}).values():
        if isinstance(v, dict) and isinstance(v.get("log"), str):
            v["log"] = rel(v["log"])
    if isinstance(raw.get("path"), dict) and isinstance(raw["path"].get("file"), str):
        raw["path"]["file"] = rel(raw["path"]["file"])
    fitraw = raw.get("fit")
    if isinstance(fitraw, dict) and "data" in fitraw:
        d = fitraw["data"]
        fitraw["data"] = rel(d) if isinstance(d, str) else [rel(x) for x in d]
    if scn.model.plant.name == "wheeled":
        _wheeled_into_robot(raw, res, final_free, extra if extra is not None else {})
        return raw
    from ..registry.readers import RENAMED_PARAMS

    renamed = {new: old for old, new in RENAMED_PARAMS.get(scn.model.plant.name, {}).items()}
    params = raw.setdefault("params", {})
    for fp in final_free:
        tab = params
        for k in fp.path[:-1]:
            tab = tab.setdefault(k, {})
        leaf = res.params
        for k in fp.path:
            leaf = getattr(leaf, k)
        a = np.asarray(leaf, float)
        tab[fp.path[-1]] = a.item() if a.ndim == 0 else a.tolist()
        if len(fp.path) == 1 and fp.path[0] in renamed:
            tab.pop(renamed[fp.path[0]], None)
    return raw


_EXPR_KEYS = ("alpha", "beta", "l", "r", "gamma", "d", "x", "y", "heading", "wheelbase")


def _symbols_used(rob: dict) -> set[str]:
    """The names used by the expressions of a robot table (wheels and steering groups)."""
    import ast

    out = set()
    for tab in list(rob.get("wheels") or []) + list(rob.get("steering") or []):
        for k, v in (tab.items() if isinstance(tab, dict) else ()):
            if k in _EXPR_KEYS and isinstance(v, str):
                try:
                    node = ast.parse(v.strip().replace("^", "**"), mode="eval")
                except SyntaxError:
                    continue
                out |= {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
    return out


def _wheeled_into_robot(raw, res, final_free, extra: dict) -> None:
    """Write the fitted numbers of a wheeled model into its robot table as the user wrote it
    (:func:`~wmrsim.scenario.fit_names.raw_robot`):

    * a ``[parameters]`` symbol: its fitted value under ``[parameters]`` (every expression
      using it follows);
    * an entry of a polar wheel (``alpha, l, beta``) or ``r``/``gamma``: the number in that
      key of the wheel;
    * an entry ``alpha``, ``l`` or ``beta`` of a Cartesian wheel (``x, y, heading``): the
      wheel's ``x = l cos α``, ``y = l sin α`` (a new l moves the wheel along its ray; a new α
      turns it about P) and ``heading = β − π/2 + α`` (the inverse of the loader's
      ``β = heading + π/2 − atan2(y, x)``), only the keys the fitted entries change; never a
      polar key beside the Cartesian ones.

    Symbols of ``[parameters]`` that no expression uses any more (their wheels now have
    numbers) are removed. An inline robot is replaced in ``raw``; a robot file becomes
    ``<stem>_fitted.toml`` in ``extra`` and ``raw["robot"]`` names it."""
    from ..scenario.fit_names import raw_robot

    scn = res.scenario
    rob_raw, rfile = raw_robot(scn)
    rob = copy.deepcopy(rob_raw)
    before = _symbols_used(rob)
    for fp in final_free:
        if fp.link is not None:
            rob.setdefault("parameters", {})[fp.path[0]] = float(res.values[fp.name])
    touched: dict[int, set] = {}
    for fp in final_free:
        if fp.link is None:
            for i in fp.index or ():
                touched.setdefault(i, set()).add(fp.path[0])
    P = res.params
    for i, cols in sorted(touched.items()):
        wd = rob["wheels"][i]
        cart = any(k in wd for k in ("x", "y", "heading"))
        for c in sorted(cols - {"alpha", "l", "beta"} if cart else cols):
            wd[c] = float(np.asarray(getattr(P, c), float)[i])
        if cart:
            al, ll, be = (float(np.asarray(getattr(P, c), float)[i])
                          for c in ("alpha", "l", "beta"))
            if cols & {"alpha", "l"}:
                wd["x"], wd["y"] = ll * math.cos(al), ll * math.sin(al)
            if cols & {"alpha", "beta"}:
                wd["heading"] = be - math.pi / 2 + al
    pars = rob.get("parameters")
    if isinstance(pars, dict):
        for s in sorted(before - _symbols_used(rob)):
            pars.pop(s, None)
    if rfile is None:
        raw["robot"] = rob
    else:
        rob.setdefault("name", rfile.stem)
        fname = f"{rfile.stem}_fitted.toml"
        extra[fname] = rob
        raw["robot"] = fname


def _write(res: FitResult, out: Path, spec: FitSpec, final_free, plots: bool,
           executor=None) -> None:
    from .._files import atomic_write_text, write_json
    from ..scenario._outdir import OutputFolder
    from .toml_out import dumps

    name = f"{res.scenario.name}_fit"
    folder = out / name
    files = ["fit.json", "fitted.toml"]
    with OutputFolder(out, name, "fit.json") as staging:
        extra: dict = {}
        atomic_write_text(staging / "fitted.toml",
                          "# written by wmrsim fit: the scenario with the fitted values\n"
                          + dumps(_fitted_scenario(res, final_free, folder, extra)))
        for fname, table in extra.items():      # a fitted robot file, named by fitted.toml
            atomic_write_text(staging / fname, "# written by wmrsim fit: the robot file "
                              f"{res.scenario.raw.get('robot')} with the fitted values\n"
                              + dumps(table))
            files.append(fname)
        if plots:                               # a figure never costs the result
            from .plots import write_plots

            failed: list[str] = []
            files += write_plots(res, staging, failed, executor)
            if failed:
                res.report["figures_failed"] = failed
                res.report.setdefault("warnings", []).append(
                    f"{len(failed)} figure(s) could not be drawn ({'; '.join(failed)}); "
                    "the fit's results are written")
        res.report["files"] = files
        write_json(staging / "fit.json", res.report)
    res.folder, res.files = folder, files
