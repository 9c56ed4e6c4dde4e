"""Running a sweep: chunks of robots through the batch engine, streaming statistics, the
figures and files of ``<out>/<name>_sweep/`` (the ``[sweep]`` table itself:
:mod:`wmrsim.scenario.sweep`).

Chunks are whole groups of ``block × sort_blocks`` robots; each is simulated with
:func:`wmrsim.simulate_batch` and reduced at once to what the summary needs (:func:`run_chunk`:
finals, statuses, per-block sums of the pose over time, the kept trajectories), so memory is
bounded by the chunk. With a Dask scheduler (``cluster``) the chunks run there and come back in
order: the same numbers, bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._signals import checkpoint
from ..errors import InputError
from ._outdir import INPUTS_DIR, OutputFolder, copy_inputs
from .sweep import SweepSpec, _sample, sample_names

__all__ = ["run_chunk", "run_sweep", "SweepResult", "sweep_figures", "warning_line",
           "kept_dataset"]


def run_chunk(scn, spec: SweepSpec, lo: int, hi: int, solver: str,
              validate: bool = True) -> dict:
    """Simulate robots lo…hi−1 with ``solver`` and reduce them to what the summary needs:
    plain numpy (copies, never views of the chunk's trajectories), which is also what a Dask
    worker sends back. ``validate=False``: the robots' parameters were checked before
    (:func:`check_robots`, which :func:`run_sweep` runs first)."""
    import warnings

    from ..sim.batch import simulate_batch

    x0, inputs, p, samples = _sample(scn, spec, lo, hi)
    with warnings.catch_warnings():
        # the batch's parameter warnings come back as records (stats["warnings"]) and are
        # reported once per kind for the whole sweep (run_sweep), not once per chunk
        warnings.simplefilter("ignore")
        b = simulate_batch(scn.model, x0, inputs, scn.t_span, p, solver=solver,
                           rtol=scn.rtol, atol=scn.atol, dt=scn.dt, dt_out=scn.dt_out,
                           max_steps=scn.max_steps, block=spec.block,
                           sort_blocks=spec.sort_blocks, method=spec.method,
                           validate=validate)
    warned = [{**w, "first_robots": [lo + i for i in w["first_robots"]]}
              for w in b.stats.get("warnings", [])]
    pose = tuple(scn.model.pose_names) if all(
        n in b.names for n in scn.model.pose_names) else tuple(scn.model.state_names[:2])
    cols = tuple(dict.fromkeys(pose + spec.quantities))
    applied = {n for n in b.input_names if f"{n}_applied" in b.derived_names} \
        if scn.model.is_closed_loop else set()   # a closed loop's: as applied
    finals = np.stack([b.final(f"{c}_applied" if c in applied else c) for c in cols], axis=1)
    ok = b.ok
    # per-block sums of the pose over time (robots that did not fail, samples they reached)
    valid = b.valid & ok[:, None]
    xy = np.stack([np.where(valid, b[c], 0.0) for c in pose[:2]], axis=2)   # (k, n_t, 2)
    sums, sqs, cnt = [], [], []
    for s in range(0, hi - lo, spec.block):
        sl = slice(s, s + spec.block)
        sums.append(xy[sl].sum(axis=0))
        sqs.append((xy[sl] ** 2).sum(axis=0))
        cnt.append(valid[sl].sum(axis=0))
    keep = max(0, min(hi, spec.keep) - lo)
    dec = slice(None, None, spec.decimate)
    names = (b.state_names, b.input_names, b.derived_names)
    units = (b.state_units, b.input_units, b.derived_units)
    keep_u, keep_d = b.u[:keep, dec], b.derived[:keep, dec]
    plan = _applied_plan(scn, names, units)
    if plan is not None:  # a closed loop's kept robots with their inputs as applied
        from ..control.closed_loop import take_columns

        (i_n, i_u, i_s), (d_n, d_u, d_s) = plan
        keep_u, keep_d = take_columns(i_s, keep_u, keep_d), take_columns(d_s, keep_u, keep_d)
        names, units = (names[0], tuple(i_n), tuple(d_n)), (units[0], tuple(i_u), tuple(d_u))
    return {"lo": lo, "hi": hi, "cols": cols, "finals": finals, "status": b.status,
            "event": b.event, "t_end": b.t_end, "sums": sums, "sqs": sqs, "cnt": cnt,
            "samples": np.ascontiguousarray(samples, float), "warnings": warned,
            # copies: a slice is a view that would keep the chunk's whole arrays alive (a
            # 1,000,000-robot sweep grew by ~4 kB per robot before this)
            "t": b.t.copy(), "keep_x": b.x[:keep, dec].copy(), "keep_u": keep_u.copy(),
            "keep_d": keep_d.copy(), "keep_status": b.status[:keep].copy(),
            "names": names, "units": units, "pose": pose,
            "tracking": _tracking(scn, spec, b, p),
            # the steps summed (integers: exact), so that the mean over robots is the same
            # whatever the chunking
            "steps": int(np.sum(np.asarray(b.num_steps, dtype=np.int64))),
            "method": b.stats["method"]}


def _applied_plan(scn, names, units):
    """:func:`~wmrsim.control.closed_loop.applied_columns` of a closed loop's batch columns;
    None for any other model."""
    if not scn.model.is_closed_loop:
        return None
    from ..control.closed_loop import applied_columns

    return applied_columns(names[1], units[1], names[2], units[2])


#: Per-robot tracking statistics of a closed-loop sweep: name → unit (:func:`_tracking`).
TRACKING_UNITS = {"rms_cross_track": "m", "max_cross_track": "m", "goal_distance": "m",
                  "final_lag": "m", "max_joint_angle": "rad", "jackknife_margin": "rad"}


def _tracking(scn, spec: SweepSpec, b, p) -> dict:
    """Per robot of a closed-loop batch ``b`` (parameters ``p``), each (k,) over the samples
    it reached: ``rms_cross_track``, ``max_cross_track`` [m] (``e_cross``); ``goal_distance``
    [m], the tracked pose's distance at its end from the goal of a finite reference
    (:func:`~wmrsim.control.closed_loop.control_metrics`; only when no reference parameter
    is swept), else ``final_lag`` [m], its distance from the reference point at its end; a
    trailer chain's ``max_joint_angle`` max |β_i| [rad] and ``jackknife_margin`` (the
    jackknife limit minus it) [rad]. Empty for other models."""
    m = scn.model
    if not m.is_closed_loop or "e_cross" not in b.names:
        return {}
    import jax
    import jax.numpy as jnp

    from ..control.closed_loop import _device, _goal, _ref_arrays
    from ..sim.batch import _batch_params

    valid = b.valid
    with np.errstate(invalid="ignore", divide="ignore"):
        ec = np.where(valid, b["e_cross"], 0.0)
        cnt = valid.sum(axis=1)
        out = {"rms_cross_track": np.where(cnt > 0, np.sqrt((ec * ec).sum(axis=1) / cnt),
                                           np.nan),
               "max_cross_track": np.where(cnt > 0, np.abs(ec).max(axis=1), np.nan)}
    k = b.x.shape[0]
    xf = np.stack([b.final(s) for s in m.plant.state_names], axis=1)
    pp, pax, _n = _batch_params(m, p, k)
    pp = _device(pp)
    pose = np.asarray(jax.vmap(lambda x_, pr: jnp.stack([jnp.asarray(v, float) for v in
                                                         m.controller.tracked_pose(
                                                             m.plant, x_, pr.plant)]),
                               in_axes=(0, pax))(jnp.asarray(xf), pp))
    swept_ref = any(path[0] == "reference" for path, _ in spec.params)
    ref = _device(scn.params.reference)
    goal = None if swept_ref else _goal(ref, _ref_arrays(ref, b.t))
    if goal is not None:
        out["goal_distance"] = np.hypot(pose[:, 0] - goal[0], pose[:, 1] - goal[1])
    else:
        out["final_lag"] = np.hypot(pose[:, 0] - b.final("ref_x"),
                                    pose[:, 1] - b.final("ref_y"))
    betas = [c for c in b.names if c.startswith("beta_") and c[5:].isdigit()]
    if m.plant.name == "trailers" and betas:
        bmax = np.max([np.where(valid, np.abs(b[c]), 0.0) for c in betas], axis=0).max(axis=1)
        out["max_joint_angle"] = np.where(cnt > 0, bmax, np.nan)
        out["jackknife_margin"] = float(m.plant.jackknife_limit) - out["max_joint_angle"]
    return {key: np.asarray(v, float).copy() for key, v in out.items()}


def chunked(scn, spec: SweepSpec) -> tuple[SweepSpec, list[tuple[int, int]]]:
    """The spec as a sweep runs it — ``block`` at most the number of robots, ``chunk`` a
    whole number of groups of ``block × sort_blocks`` robots, ``method = "auto"`` resolved
    once for the whole sweep (a last chunk of one robot would otherwise be integrated another
    way than the same robot in a bigger chunk) — and its chunks' ``(lo, hi)`` robot ranges."""
    import dataclasses

    block = min(spec.block, spec.samples)
    group = block * max(spec.sort_blocks, 1)          # robots sorted together (batch.py)
    ch = max(group, (spec.chunk // group) * group)     # a whole number of groups
    n = spec.samples
    method = spec.method if spec.method != "auto" else (
        "vmap" if n == 1 else "stacked")
    spec = dataclasses.replace(spec, block=block, chunk=ch, method=method)
    return spec, [(lo, min(lo + ch, n)) for lo in range(0, n, ch)]


def check_robots(scn, spec: SweepSpec, bounds=None) -> list[dict]:
    """Every robot's drawn parameters through the model's checks before any robot runs
    (``wmrsim validate`` and :func:`run_sweep`): the robots are drawn chunk by chunk as the
    sweep draws them (``bounds`` from :func:`chunked`; the same numbers) and checked batch by
    batch (:func:`wmrsim.sim.batch.simulate_batch`'s ``validate``). Raises the
    :class:`InputError` of the first robot the model refuses, naming the robot, the key and
    its value. Returns the parameter warnings as records (``{kind, message, robots,
    first_robots}``, robots counted over the whole sweep), not issued here: the run reports
    them once per kind with their count of robots. Costs the draws (≈ 1 ms per 1,000 robots
    once compiled) and the checks (for models without batch checks ≈ 0.2 ms per robot), which
    the chunks then skip."""
    import warnings

    from ..sim.batch import _batch_params, _validate_robots

    if bounds is None:
        spec, bounds = chunked(scn, spec)
    if not spec.params:                 # every robot has the scenario's parameters
        bounds = [(0, spec.samples)]
    records = []
    for lo, hi in bounds:
        p = _sample(scn, spec, lo, hi)[2] if spec.params else scn.params
        pp, pax, n = _batch_params(scn.model, p, hi - lo)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = _validate_robots(scn.model, pp, pax, n, first=lo)
        records += [{**w, "first_robots": [lo + i for i in w["first_robots"]]} for w in got]
    return records


@dataclass
class SweepResult:
    """What :func:`run_sweep` produced: ``summary`` (the JSON), ``finals`` (n, k) final values
    of ``columns``, ``status`` (n,), the files written, and ``samples`` (n, m): every robot's
    drawn value of each of ``sample_names`` (:func:`~wmrsim.scenario.sweep.sample_names`)."""

    summary: dict
    columns: tuple[str, ...]
    finals: np.ndarray
    status: np.ndarray
    files: list[Path] = field(default_factory=list)
    sample_names: tuple[str, ...] = ()
    samples: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def ok(self) -> bool:
        """No robot failed, and every figure and the viewer were written (a failure there
        keeps the sweep's data and is in ``summary["report_failures"]``)."""
        return not (bool(np.any(self.status == "failed"))
                    or bool(self.summary.get("report_failures")))


def run_sweep(scn, spec: SweepSpec, out: str | Path | None = "out", *,
              samples: int | None = None, seed: int | None = None, chunk: int | None = None,
              cluster: str | None = None, progress: bool = False,
              plots: bool = True, warn: bool = True, html: bool = False,
              plotly_src: str | None = None) -> SweepResult:
    """Run a sweep in chunks and write ``<out>/<name>_sweep/`` (``out=None``: write nothing).

    Files: ``summary.json`` (counts of statuses and events, the event times per event,
    mean/std/percentiles of the final pose and the ``quantities``, covariance of the final
    position, mean/std/min/max of every sampled variable, the parameter warnings),
    ``fan.png``, ``final_poses.png``, ``histograms.png``, ``samples.png``, ``events.png``
    (when an event fired), ``trajectories.npz`` (decimated trajectories of the first ``keep``
    robots; finals, statuses, event names, end times and sampled values of all N), built in a
    hidden staging folder that replaces the previous folder only once complete
    (:mod:`wmrsim.scenario._outdir`). Every field of the summary but ``chunk`` itself and the
    timings is the same whatever the chunking. Memory: the chunk's batch arrays plus, for all
    N robots, the final values (8 B × (3 + n_quantities)), the sampled values (8 B × m), the
    end time, status and event name.

    ``html``: also write ``viewer.html``, the interactive viewer (:mod:`.viewer`; needs
    plotly, ``pip install 'wmrsim[viewer]'``, checked before any robot runs); ``plotly_src``:
    the page loads plotly from that URL (a shared copy, as for
    :func:`~wmrsim.scenario.run.run_scenario`) instead of embedding it.

    ``warn``: issue each kind of parameter warning of the robots (e.g. a LuGre
    :class:`~wmrsim.friction.FrictionWarning`) once, as ``"<kind> ×<count> of <N> robots
    (first: robot i): <message>"``; they are in ``summary["warnings"]`` either way (the
    ``wmrsim`` command prints them itself).

    ``cluster``: a Dask scheduler address (``tcp://HOST:PORT``) or a ``distributed.Client``
    (the ``wmrsim sweep`` command reads ``$WMRSIM_CLUSTER`` when ``--cluster`` is not given)
    — chunks are submitted there and gathered in order; results are the same bit for bit.
    """
    import dataclasses

    changes = {k: v for k, v in (("samples", samples), ("seed", seed), ("chunk", chunk))
               if v is not None}
    for k, v in changes.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
            raise InputError(f"{v!r}; expected a {'non-negative' if k == 'seed' else 'positive'}"
                             " integer", f"--{k}")
    spec, bounds = chunked(scn, dataclasses.replace(spec, **changes))
    n = spec.samples
    # checked before any robot runs (e.g. --out names a file, a drawn robot the model refuses)
    out_folder = None if out is None else OutputFolder(out, f"{scn.name}_sweep", "summary.json")
    checked = check_robots(scn, spec, bounds)
    if html and out is not None:
        from ..viz.html import _need_plotly

        _need_plotly()
    tic = time.perf_counter()
    solver, choice = _resolve_solver(scn)
    from tqdm import tqdm

    bar = tqdm(total=n, desc=f"{scn.name}: sweep", unit="robot", disable=not progress,
               leave=False)
    results = []
    if cluster:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("a cluster needs Dask: pip install 'wmrsim[cluster]'",
                             "--cluster") from None
        try:
            client = Client(cluster, timeout=10) if isinstance(cluster, str) else cluster
        except OSError as e:
            raise InputError(f"cannot reach the Dask scheduler: {e}", "--cluster") from None
        futs = [client.submit(run_chunk, scn, spec, lo, hi, solver, False, pure=False)
                for lo, hi in bounds]
        for f in futs:               # in chunk order: statistics are accumulated in order
            r = f.result()
            results.append(r)
            bar.update(r["hi"] - r["lo"])
        if isinstance(cluster, str):
            client.close()
    else:
        for lo, hi in bounds:
            checkpoint()  # a signal whose raise was dropped stops the sweep here
            results.append(run_chunk(scn, spec, lo, hi, solver, validate=False))
            bar.update(hi - lo)
    bar.close()
    wall = time.perf_counter() - tic
    res = _summarise(scn, spec, results, out_folder, wall, plots, solver, choice, html,
                     checked, plotly_src)
    if warn:
        import warnings

        for w in res.summary["warnings"]:
            warnings.warn(warning_line(w, spec.samples), _category(w["kind"]), stacklevel=2)
    return res


def warning_line(w: dict, n: int) -> str:
    """One line for a warning record of a sweep: ``"FrictionWarning ×48 of 100 robots
    (first: robot 3): params.friction: ..."``."""
    first = w["first_robots"][0] if w["first_robots"] else None
    at = f" (first: robot {first})" if first is not None else ""
    return f"{w['kind']} ×{w['robots']} of {n} robots{at}: {w['message']}"


def _category(kind: str) -> type:
    from ..friction import FrictionWarning

    return {"FrictionWarning": FrictionWarning}.get(kind, UserWarning)


def _resolve_solver(scn) -> tuple[str, dict | None]:
    """The sweep's solver: the scenario's, or for ``"auto"`` the choice made once on the
    scenario's own robot (every robot of a sweep integrates with the same solver)."""
    if scn.solver != "auto":
        return scn.solver, None
    from ..sim import choose_solver, prepare

    x, u, p = prepare(scn.model, scn.x0, scn.inputs, scn.params)
    return choose_solver(scn.model, x, u, scn.t_span, p)


def _stats(v: np.ndarray, pcs) -> dict:
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0}
    d = {"n": int(v.size), "mean": float(np.mean(v)), "std": float(np.std(v, ddof=1))
         if v.size > 1 else 0.0, "min": float(v.min()), "max": float(v.max())}
    for q, val in zip(pcs, np.percentile(v, pcs)):
        d[f"p{q:g}"] = float(val)
    return d


def _sample_units(scn, names) -> list[str]:
    """The unit of each sampled variable (``params.m`` → ``kg``; "" where unknown)."""
    from .sweep import _split_index

    m = scn.model
    su = dict(zip(m.state_names, m.state_units))
    iu = dict(zip(m.input_names, m.input_units))
    out = []
    for nm in names:
        kind, _, rest = nm.partition(".")
        if kind == "initial":
            out.append(su.get(rest, ""))
        elif kind == "inputs":
            out.append(iu.get(rest.split(".")[0], ""))
        else:
            path, _ = _split_index(tuple(rest.split(".")))
            obj = scn.params
            try:
                for k in path[:-1]:
                    obj = getattr(obj, k)
                units = getattr(obj, "units", None) or {}
                out.append(str(units.get(path[-1], "")) if isinstance(units, dict) else "")
            except AttributeError:
                out.append("")
    return out


def _tracking_summary(results, ok, spec) -> dict:
    """``{"tracking": name → {"unit", statistics over the robots that did not fail}}`` of a
    closed-loop sweep (:func:`_tracking`); ``{}`` for other models."""
    keys = list(results[0].get("tracking") or {})
    if not keys:
        return {}
    out = {}
    for key in keys:
        v = np.concatenate([r["tracking"][key] for r in results])
        out[key] = {"unit": TRACKING_UNITS.get(key, ""), **_stats(v[ok], spec.percentiles)}
    return {"tracking": out}


def _summarise(scn, spec, results, out_folder, wall, plots, solver, choice,
               html: bool = False, checked: list | None = None,
               plotly_src: str | None = None) -> SweepResult:
    from ..sim.batch import merge_warnings

    r0 = results[0]
    cols, pose = r0["cols"], r0["pose"]
    finals = np.concatenate([r["finals"] for r in results])
    status = np.concatenate([r["status"] for r in results])
    event = np.concatenate([r["event"] for r in results])
    t_end = np.concatenate([r["t_end"] for r in results])
    samples = np.concatenate([r["samples"] for r in results])
    snames = sample_names(spec)
    sunits = _sample_units(scn, snames)
    ok = status != "failed"
    s = sum((x for r in results for x in r["sums"]), start=np.zeros_like(r0["sums"][0]))
    sq = sum((x for r in results for x in r["sqs"]), start=np.zeros_like(r0["sqs"][0]))
    c = sum((x for r in results for x in r["cnt"]), start=np.zeros_like(r0["cnt"][0]))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_xy = s / c[:, None]
        std_xy = np.sqrt(np.maximum(sq / c[:, None] - mean_xy**2, 0.0) * c[:, None]
                         / np.maximum(c[:, None] - 1, 1))
    # robots running at each output sample: all but those stopped (event, failure) before it
    t = r0["t"]
    stopped = np.sort(t_end[status != "success"])
    running = spec.samples - np.searchsorted(stopped, t, side="left")
    first_stop = float(stopped[0]) if stopped.size else None
    fin_ok = finals[ok]
    xy = fin_ok[:, :2]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    cov = np.cov(xy.T).tolist() if xy.shape[0] > 1 else None
    names, units = r0["names"], r0["units"]
    unit = dict(zip(names[0] + names[1] + names[2], units[0] + units[1] + units[2]))
    kinds = [str(e) for e in np.unique(event) if e]
    n_event = int(np.sum(event != ""))
    warned = merge_warnings((checked or []) + [w for r in results for w in r["warnings"]])
    if scn.sensors and not getattr(scn.model, "estimates_in_loop", False):
        # never silently: a sweep simulates the robots, not their [sensors] streams
        warned.append({"kind": "SensorsNotSimulated", "robots": spec.samples,
                       "first_robots": [], "message": (
                           f"[sensors] ({', '.join(sorted(scn.sensors))}) are not simulated "
                           "in a sweep (a run of the scenario without [sweep] writes "
                           "its streams); with [estimator] feedback = true the loop "
                           "measures inside each robot")})
    summary = {
        "scenario": scn.name, "source": scn.source, "model": scn.model.plant.name,
        "samples": spec.samples, "seed": spec.seed, "chunk": spec.chunk, "block": spec.block,
        "sort_blocks": spec.sort_blocks,
        "counts": {k: int(np.sum(status == k)) for k in ("success", "event", "failed")},
        "events": {e: int(np.sum(event == e)) for e in kinds},
        "event_times": {
            "unit": "s", "robots_with_event": n_event,
            "robots_without_event": int(spec.samples - n_event),
            "note": "times of the robots an event stopped; robots without an event are not "
                    "in these statistics",
            "kinds": {e: _stats(t_end[event == e], spec.percentiles) for e in kinds}},
        "first_stop_t": first_stop,
        "final": {col: {"unit": unit.get(col, ""), **_stats(finals[ok, j], spec.percentiles)}
                  for j, col in enumerate(cols)},
        "final_position_covariance": cov, "position_columns": list(pose[:2]),
        "sampled": {nm: {"unit": u, **_stats(samples[:, j], ())}
                    for j, (nm, u) in enumerate(zip(snames, sunits))},
        **_tracking_summary(results, ok, spec),
        "warnings": warned,
        "solver": solver, **({"solver_choice": choice} if choice is not None else {}),
        "method": r0["method"],
        "mean_steps": sum(r["steps"] for r in results) / spec.samples,  # over all robots
        "wall_s": wall, "robots_per_s": spec.samples / wall if wall > 0 else None,
        "sweep": {"params": {".".join(p): vars(d) for p, d in spec.params},
                  "initial": {k: vars(d) for k, d in spec.initial},
                  "inputs": {k: {"dist": vars(d) if d else None,
                                 "noise": vars(nz) if nz else None}
                             for k, d, nz in spec.inputs}},
    }
    res = SweepResult(summary, cols, finals, status, sample_names=snames, samples=samples)
    if out_folder is None:
        return res
    fan = {"running": running, "count": c, "n_ok": int(np.sum(ok)), "first_stop": first_stop,
           "event": event, "t_end": t_end}
    with out_folder as staging:
        _write_sweep(staging, scn, spec, results, res, summary, mean_xy, std_xy, xy, fin_ok,
                     cols, pose, names, unit, plots, fan, html, plotly_src)
        checkpoint()  # a signal whose raise was dropped: the folder is not swapped in
    res.files = [out_folder.target / f.name for f in res.files]
    return res


def _write_sweep(folder: Path, scn, spec, results, res: SweepResult, summary: dict, mean_xy,
                 std_xy, xy, fin_ok, cols, pose, names, unit, plots: bool, fan: dict,
                 html: bool = False, plotly_src: str | None = None) -> None:
    """The files of a sweep, written into ``folder`` (the staging folder)."""
    from .._files import atomic_write_bytes, write_json

    r0 = results[0]
    finals, status = res.finals, res.status
    t = r0["t"]
    import io

    data = dict(
        t=t[::spec.decimate], x=np.concatenate([r["keep_x"] for r in results]),
        u=np.concatenate([r["keep_u"] for r in results]),
        derived=np.concatenate([r["keep_d"] for r in results]),
        status=np.concatenate([r["keep_status"] for r in results]),
        state_names=np.array(names[0]), input_names=np.array(names[1]),
        derived_names=np.array(names[2]), final_columns=np.array(cols), finals=finals,
        state_units=np.array(r0["units"][0], dtype=str),
        input_units=np.array(r0["units"][1], dtype=str),
        derived_units=np.array(r0["units"][2], dtype=str),
        final_status=status, final_event=fan["event"], t_end=fan["t_end"],
        sample_names=np.array(res.sample_names, dtype=str), samples=res.samples,
        t_full=t, mean_xy=mean_xy, std_xy=std_xy, mean_count=fan["count"],
        running=fan["running"])
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    atomic_write_bytes(folder / "trajectories.npz", buf.getvalue())
    res.files.append(folder / "trajectories.npz")
    # the data is on disk: a figure or the viewer that fails costs only itself (recorded in
    # summary["report_failures"]; the sweep's exit status is then 1)
    failures = []

    def failed(stage: str, e: Exception) -> None:
        text = str(e).strip().splitlines()
        failures.append({"stage": stage, "error": f"{type(e).__name__}: "
                         f"{text[0][:300] if text else ''}".rstrip(": ")})

    if plots:
        import matplotlib.pyplot as plt

        try:
            figs = sweep_figures(summary, data)
        except Exception as e:  # noqa: BLE001 - recorded; the data is kept
            failed("the figures", e)
            figs = {}
        for fname, fig in figs.items():
            try:
                b2 = io.BytesIO()
                fig.savefig(b2, format="png", dpi=100)
                atomic_write_bytes(folder / fname, b2.getvalue())
                res.files.append(folder / fname)
            except Exception as e:  # noqa: BLE001 - recorded; the data is kept
                failed(f"the figure {fname}", e)
            finally:
                plt.close(fig)
    if html:
        from .viewer import write_sweep_viewer

        try:
            res.files.append(write_sweep_viewer(summary, data, folder, scn, plotly_src))
        except Exception as e:  # noqa: BLE001 - recorded; the data is kept
            failed("the viewer (viewer.html)", e)
            (folder / "viewer.html").unlink(missing_ok=True)
    if failures:
        summary["report_failures"] = failures
    # the folder describes itself: the scenario file and the files it names, as run
    copy, copied, not_copied = copy_inputs(scn.source, scn.raw, folder)
    summary["inputs"] = {"copy": copy, "files": copied}
    if not_copied:
        summary["inputs"]["not_copied"] = not_copied
    if copy is not None:
        res.files.append(folder / INPUTS_DIR)
    summary["files"] = [f.name for f in res.files] + ["summary.json"]
    write_json(folder / "summary.json", summary)
    res.files.append(folder / "summary.json")


def sweep_figures(summary: dict, data) -> dict:
    """The figures of a sweep by file name, from its ``summary.json`` (dict) and the arrays of
    its ``trajectories.npz`` (a mapping, e.g. ``np.load(...)``): ``fan.png``,
    ``final_poses.png``, ``histograms.png``, ``samples.png`` (when anything is sampled) and
    ``events.png`` (when any robot fired an event), each titled "<scenario> sweep:
    <quantity>" (:mod:`wmrsim.viz.batch`). What ``wmrsim sweep`` draws; also redraws a saved
    sweep."""
    from ..viz import batch as vb

    name, n = summary["scenario"], int(summary["samples"])
    t, t_full = np.asarray(data["t"]), np.asarray(data["t_full"])
    at = np.searchsorted(t_full, t)                       # the kept (decimated) samples
    state_names = [str(v) for v in data["state_names"]]
    pose = summary["position_columns"]
    kx = [state_names.index(p_) for p_ in pose] if all(
        p_ in state_names for p_ in pose) else [0, 1]
    ok_keep = np.asarray(data["status"]) != "failed"
    kept = int(np.sum(ok_keep))
    cols = [str(c) for c in data["final_columns"]]
    status = np.asarray(data["final_status"])
    fin_ok = np.asarray(data["finals"])[status != "failed"]
    xy = fin_ok[:, :2]
    fine = np.all(np.isfinite(xy), axis=1)
    xy, stopped = xy[fine], (status[status != "failed"] == "event")[fine]
    first = summary.get("first_stop_t")
    ref, ref_label = _kept_reference(data)
    figs = {
        "fan.png": vb.plot_fan(
            t, np.asarray(data["x"])[ok_keep][:, :, kx], pose,
            mean=np.asarray(data["mean_xy"])[at], mean_count=np.asarray(data["mean_count"])[at],
            n_mean=int(np.sum(status != "failed")), running=np.asarray(data["running"])[at],
            n_robots=n, t_first_stop=first, reference=ref, reference_label=ref_label,
            title=f"{name} sweep: paths of {kept} kept robots of {n} (bands of the kept, "
                  "mean of all)"),
        "final_poses.png": vb.plot_final_poses(
            xy, pose, title=f"{name} sweep: final positions of {xy.shape[0]} robots",
            stopped=stopped),
        "histograms.png": vb.plot_histograms(
            fin_ok, cols, [summary["final"][c_]["unit"] for c_ in cols],
            title=f"{name} sweep: final values of {fin_ok.shape[0]} robots" + (
                f" ({int(np.sum(status == 'event'))} of them at the event that stopped them)"
                if np.any(status == "event") else "")),
    }
    snames = [str(v) for v in data["sample_names"]]
    if snames:
        figs["samples.png"] = vb.plot_histograms(
            np.asarray(data["samples"]), snames,
            [summary["sampled"][s_]["unit"] for s_ in snames], what="sampled",
            title=f"{name} sweep: sampled values of {n} robots")
    ev = summary["event_times"]
    if ev["robots_with_event"]:
        event, t_end = np.asarray(data["final_event"]), np.asarray(data["t_end"])
        figs["events.png"] = vb.plot_event_times(
            {e: t_end[event == e] for e in ev["kinds"]}, n,
            title=f"{name} sweep: event times\n{ev['robots_with_event']} of {n} robots "
                  f"stopped by an event ({ev['robots_without_event']} without one: not shown)")
    return figs


def _kept_reference(data):
    """A closed-loop sweep's reference in its fan: ``(ref, label)``, the kept robots'
    ``ref_x, ref_y`` (n_t, 2) at the kept samples — "reference" when the same for every kept
    robot, else robot 0's — or ``(None, "")``."""
    dn = [str(v) for v in data["derived_names"]]
    d = np.asarray(data["derived"])
    if not ({"ref_x", "ref_y"} <= set(dn)) or d.shape[0] == 0:
        return None, ""
    r = d[:, :, [dn.index("ref_x"), dn.index("ref_y")]]
    same = bool(np.all((r == r[:1]) | ~np.isfinite(r)))
    return r[0], "reference" if same else "reference of robot 0"


def kept_dataset(data):
    """The kept robots of a saved sweep as an :class:`xarray.Dataset`, from the arrays of its
    ``trajectories.npz`` (a mapping, e.g. ``np.load(...)``).

    Dims ``robot`` (the first ``keep`` robots, by index) × ``time`` (the decimated ``t``
    [s]); one (robot, time) variable per state, input and derived column (with its ``units``
    attribute where the file has them); coordinates along
    ``robot``: ``status``, ``event``, ``t_end`` [s] and every sampled variable under its
    sample name (``params.m``, ``params.L[1]``, ``initial.theta``, ...), the values the robot
    was simulated with. Needs xarray (``pip install wmrsim[tables]``).
    """
    from ..sim.trajectory import _need

    xr = _need("xarray")
    k = int(np.asarray(data["x"]).shape[0])
    dims = ("robot", "time")
    out = {}
    for key, names in (("x", "state_names"), ("u", "input_names"), ("derived", "derived_names")):
        arr = np.asarray(data[key])
        ukey = names.replace("_names", "_units")     # written since the units were kept
        units = np.asarray(data[ukey]).tolist() if ukey in data else None
        for j, nm in enumerate(np.asarray(data[names]).tolist()):
            out[str(nm)] = xr.Variable(dims, arr[..., j],
                                       attrs={"units": str(units[j])} if units else None)
    coords = {"time": xr.Variable("time", np.asarray(data["t"], float), attrs={"units": "s"}),
              "robot": np.arange(k), "status": ("robot", np.asarray(data["status"], str)),
              "event": ("robot", np.asarray(data["final_event"], str)[:k]),
              "t_end": xr.Variable("robot", np.asarray(data["t_end"], float)[:k],
                                   attrs={"units": "s"})}
    samples = np.asarray(data["samples"])
    for j, nm in enumerate(np.asarray(data["sample_names"]).tolist()):
        coords[str(nm)] = ("robot", samples[:k, j])
    return xr.Dataset(out, coords=coords)
