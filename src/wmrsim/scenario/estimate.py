"""``wmrsim estimate``: a scenario's ``[estimator]`` run on its ``[sensors]`` — simulated, or
read from a log — into ``<out>/<name>_estimate/``.

Without a log the scenario is simulated with its sensors
(:func:`wmrsim.sensors.simulate_sensors`, the solver settings of ``[simulation]``): the truth
is known, and the true states at the filter's epochs come from a second solve of the same
problem sampled there (the same solver and tolerances), so the NEES is computed; unless
``[estimator.x0]`` is given, the filter starts from the true initial state plus a draw of
𝒩(0, P0) (seeded by the estimator's ``seed``), and the simulated robot's inputs carry the
noise ``[estimator.input_sigma]`` says they have
(:func:`~wmrsim.estimation.run.perturbed_inputs`), as a consistency check needs: the check
then tests the filter — its linearisation, discretisation and gating — against the truth
of its own noise model (a model mismatch is set with ``[estimator.params]``). With a log
(``data``) there is no truth; the log is

* a **folder of CSV files**, one per sensor, named ``<sensor>.csv`` — the ``sensors/`` folder
  ``wmrsim run`` writes is one: each file has the time column ``t`` [s] and the sensor's
  columns (:data:`STREAM_COLUMNS`; units in the header, converted as
  :mod:`wmrsim.inputs.logs` does; a column without a unit is read in the sensor's, and
  ``meta.json`` says so under ``assumed_units``; other columns ignored). The sensors'
  noise, rates, mounts and latencies are those of the ``[sensors]`` table; the log gives the
  values.

The folder ``<out>/<name>_estimate/`` (``_estimate`` so that it sits beside the run folder
``wmrsim run`` writes for the same scenario) gets ``estimate.csv``, ``innovations.csv``,
``meta.json`` and the figures (:mod:`wmrsim.estimation.run`, :mod:`wmrsim.estimation.plots`),
written whole or not at all (:class:`~._outdir.OutputFolder`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import write_json
from ..errors import InputError, WmrsimError
from ._outdir import OutputFolder
from .estimator_table import check_estimator, filter_params, sensor_devices
from .load import Scenario, load_scenario

__all__ = ["EstimateResult", "estimate", "read_streams", "STREAM_COLUMNS"]

#: The columns read from a sensor's CSV file, by its kind, with their units (encoders:
#: ``ticks_<wheel>`` for each of its wheels).
STREAM_COLUMNS = {"gnss": (("x", "m"), ("y", "m")), "gyro": (("omega_z", "rad/s"),)}


@dataclass
class EstimateResult:
    """What :func:`estimate` made: the :class:`~wmrsim.estimation.run.EstimationRun`, the
    content of ``meta.json`` (``meta``), the folder and the files written (with ``out``)."""

    scenario: Scenario
    run: object
    meta: dict
    folder: Path | None = None
    files: list = field(default_factory=list)

    @property
    def verdict(self) -> str:
        """``"consistent"`` or ``"inconsistent"`` (:mod:`wmrsim.estimation.run`)."""
        return self.run.verdict


def _kind(device) -> str:
    return {"Gnss": "gnss", "Gyro": "gyro", "Encoders": "encoders",
            "RangeBearing": "range_bearing", "Accelerometer": "accelerometer",
            "Lidar": "lidar"}.get(type(device).__name__, type(device).__name__.lower())


def read_streams(folder: Path, devices: dict, names, assumed: list | None = None) -> dict:
    """The streams ``names`` of the sensors ``devices`` read from ``folder``'s
    ``<name>.csv`` files (module docstring): name → :class:`~wmrsim.sensors.Stream` with no
    truth. An encoders file's ``ticks_<wheel>`` become the angles ``phi_<wheel> = ticks · 2π /
    N`` [rad]. A column with a unit is converted to the sensor's (``mm`` → ``m``, ``deg/s`` →
    ``rad/s``); one without is read in the sensor's unit, and ``assumed`` (a list) gets a
    note saying so — the files ``wmrsim run`` writes have plain headers. :class:`InputError`
    naming the file (and its line and column) for anything that cannot be read."""
    from ..inputs.logs import convert, read_log
    from ..sensors.stream import Stream

    p = Path(folder)
    if not p.is_dir():
        raise InputError("expected a folder of sensor CSV files (<sensor>.csv, as `wmrsim run` "
                         "writes them in its sensors/ folder)", str(p))
    out = {}
    for n in names:
        dev = devices[n]
        kind = _kind(dev)
        f = p / f"{n}.csv"
        if not f.is_file():
            raise InputError(f"no file {n}.csv for the sensor {n!r} (the folder has "
                             f"{', '.join(sorted(q.name for q in p.glob('*.csv'))[:8]) or 'none'})",
                             str(p))
        if kind == "encoders":
            wheels = tuple(getattr(dev, "wheels", ()) or ())
            if not wheels:
                raise InputError(f"sensor {n!r}: name its wheels (wheels = [...]) to read its "
                                 "ticks from a log", f"sensors.{n}.wheels")
            cols = tuple(f"ticks_{w}" for w in wheels)
            log = read_log(f, cols, units={c: "1" for c in cols})
            scale = 2 * math.pi / dev.ticks_per_rev
            out[n] = Stream(n, kind, log.t, log.data * scale,
                            tuple(f"phi_{w}" for w in wheels), ("rad",) * len(wheels),
                            np.full(log.data.shape, np.nan), {"wheels": list(wheels)})
            continue
        if kind not in STREAM_COLUMNS:
            raise InputError(f"sensor {n!r} is {kind}; estimate reads logs of "
                             f"{', '.join(STREAM_COLUMNS)} sensors and encoders",
                             f"sensors.{n}")
        cols = tuple(c for c, _ in STREAM_COLUMNS[kind])
        log = read_log(f, cols)
        data = np.array(log.data, float)
        for j, (c, unit) in enumerate(STREAM_COLUMNS[kind]):
            if log.units[j] is None:
                if assumed is not None:
                    assumed.append(f"{f}: column {c!r} has no unit; read as {unit}")
            else:
                data[:, j] = convert(data[:, j], log.units[j], unit, log.where(c))
        info = {"latency": float(getattr(dev, "latency", 0.0))}
        out[n] = Stream(n, kind, log.t, data, cols, tuple(u for _, u in STREAM_COLUMNS[kind]),
                        np.full(data.shape, np.nan), info)
    return out


def _drawn_start(scn, spec, a_start):
    """The filter's initial mean for a simulated run: the true initial state (and the
    augmented parameters' values) plus a draw of 𝒩(0, P0) from the estimator's ``seed`` —
    a consistency check needs the initial error to be what P0 says it is (starting on the
    truth, the NEES would start at 0 and read as a filter too cautious)."""
    rng = np.random.default_rng(spec.seed)
    names = scn.model.state_names
    true = {n: float(scn.x0.get(n, 0.0)) for n in names}
    z = rng.standard_normal(len(names) + len(spec.augment))
    x0 = {n: true[n] + spec.P0[n] * z[i] for i, n in enumerate(names)}
    if spec.augment:
        std = np.array([spec.augment[n] for n in spec.augment])
        a_start = np.asarray(a_start, float) + std * z[len(names):]
    return x0, a_start


def estimate(scenario, data=None, out=None, *, plots: bool = True,
             executor=None) -> EstimateResult:
    """Run the ``[estimator]`` of ``scenario`` (a file or a loaded :class:`~.load.Scenario`)
    on its sensors: simulated (``data`` None) or read from ``data`` (module docstring). With
    ``out``, write ``<out>/<name>_estimate/``. Returns an :class:`EstimateResult`; its
    ``verdict`` is ``"inconsistent"`` when a consistency check fails (``meta["reasons"]``
    says which). A simulation that fails raises :class:`~wmrsim.errors.WmrsimError`; bad
    input :class:`InputError`."""
    from ..estimation.run import meta_of, run_filter, used_sensors

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    where = f"{scn.source}: estimator"
    if "estimator" not in scn.raw:
        raise InputError("no [estimator] table: add one (docs/estimation.md)", scn.source)
    spec = check_estimator(scn, where)
    folder = OutputFolder(out, f"{scn.name}_estimate", "meta.json") if out is not None \
        else None
    devices = sensor_devices(scn)
    used = used_sensors(spec, devices)
    needed = used + ((spec.odometry,) if spec.odometry else ())
    fparams, a_start, a_true = scn.params, None, None
    if spec.params:
        from .fit_params import set_values

        free = filter_params(scn, tuple(spec.params), f"{where}.params")
        fparams = set_values(scn.params, free, np.array([spec.params[f.name] for f in free]))
    if spec.augment:
        from .fit_params import get_value

        aug = filter_params(scn, tuple(spec.augment), f"{where}.augment")
        a_true = np.array([f.start for f in aug])
        if spec.params:
            a_start = np.array([get_value(fparams, f.path, f.index, f.name, where)
                                if f.link is None else spec.params.get(f.name, f.start)
                                for f in aug])
        else:
            a_start = a_true
    t0 = time.perf_counter()
    sim_kw = {"solver": scn.solver, "rtol": scn.rtol, "atol": scn.atol,
              "max_steps": scn.max_steps}
    if scn.dt is not None:
        sim_kw["dt"] = scn.dt
    truth = None
    if data is None:
        from ..estimation.run import perturbed_inputs
        from ..sensors.run import simulate_sensors
        from ..sim.integrate import simulate

        skip = ()
        if spec.odometry:
            from .estimator_table import odometry_inputs

            skip = odometry_inputs(scn.model, devices[spec.odometry], f"{where}.odometry")
        inputs = perturbed_inputs(scn.model, scn.inputs, spec, scn.t_span, skip)
        tr, streams = simulate_sensors(scn.model, scn.x0, inputs, scn.t_span, scn.params,
                                       sensors={n: devices[n] for n in needed}, **sim_kw)
        if not tr.ok:
            raise WmrsimError(f"{scn.source}: the simulation failed ({tr.message}); nothing to "
                              "estimate")
        t_span = scn.t_span
        n_x = len(scn.model.state_names)

        def truth(ts):
            ref = simulate(scn.model, scn.x0, inputs, t_span, scn.params, ts=ts, **sim_kw)
            if not ref.ok or ref.t.size != ts.size:
                raise WmrsimError(f"{scn.source}: the truth's simulation failed "
                                  f"({ref.message})")
            return np.asarray(ref.x, float)[:, :n_x]
        source = "simulated"
    else:
        assumed: list[str] = []
        streams = read_streams(Path(data), devices, needed, assumed)
        firsts = [float(s.t[0]) for s in streams.values() if np.asarray(s.t).size]
        lasts = [float(s.t[-1]) for s in streams.values() if np.asarray(s.t).size]
        if not firsts:
            raise InputError("the log's streams have no samples", str(data))
        t_span = (min(firsts), max(lasts))
        source = str(data)
    x0 = dict(scn.x0)
    if data is None and not spec.x0:          # the filter starts from a draw of its prior
        x0, a_start = _drawn_start(scn, spec, a_start)
    run = run_filter(scn.model, scn.params, scn.inputs, x0, t_span, devices, streams, spec,
                     filter_params=fparams, augment_start=a_start, truth=truth,
                     augment_truth=a_true)
    meta = {"scenario": scn.name, "source": scn.source, "data": source, **meta_of(run),
            "streams": {n: {"kind": s.kind, "rows": int(np.asarray(s.t).size)}
                        for n, s in streams.items()},
            "t_span": [float(t_span[0]), float(t_span[1])]}
    if data is not None and assumed:
        meta["assumed_units"] = assumed
    res = EstimateResult(scn, run, meta)
    if folder is not None:
        from ..estimation.run import write_outputs

        with folder as staging:
            failed: list[str] = []
            files = write_outputs(run, staging, plots=plots, failed=failed, executor=executor)
            if failed:
                meta["figures_failed"] = failed
            meta["timing"] = {"wall_s": time.perf_counter() - t0}
            meta["files"] = files + ["meta.json"]
            write_json(staging / "meta.json", meta)
        res.folder, res.files = folder.target, meta["files"]
    else:
        meta["timing"] = {"wall_s": time.perf_counter() - t0}
    return res
