"""Command line: ``wmrsim run | derive | validate | list | sweep | view | export | fit``. A
thin shell over the library.

Exit codes: 0 success, 1 a simulation failed, 2 bad input (the message names the file and key).
``derive`` and ``validate`` of robot files never import jax; ``list`` and validating a
scenario import the models (and so jax) but compile nothing.

The command line owns its process, so the process-wide settings the library never makes are
made here, before anything imports JAX:

* ``EQX_ON_ERROR=nan`` (unless set): equinox's runtime checks yield NaN — which the engine
  reports as a failed run — instead of a host callback, so compiled programs can be saved;
* the on-disk caches (:func:`wmrsim.sim.cache.enable_cache`) in ``$WMRSIM_CACHE_DIR``, else
  ``$XDG_CACHE_HOME/wmrsim/jax``; ``WMRSIM_CACHE_DIR=off`` turns them off;
* for sweeps, one JAX device per host core (``XLA_FLAGS``), so a batch's blocks run on all
  of them;
* a pool of one or two worker processes — the first forked before JAX is imported, the
  second from the first once it is warm — that renders plots while this process simulates,
  and that ends with this process however it ends (a kill -9 too);
* for ``run``, the garbage collector paused during start-up (:func:`startup_done`), the
  saved programs of the files' last runs loaded beside the imports
  (:func:`wmrsim.sim.cache.prefetch`), and ``os._exit`` once the work is done
  (:func:`_exit_quickly`);
* SIGTERM unwinds ``run``, ``sweep``, ``fit``, ``export`` and ``view`` as Ctrl-C does (exit
  status 143 and 130): no worker left behind, the unfinished output folder removed, the
  previous results kept — every time, also when Python drops the handler's raise (inside a
  garbage-collection callback): the signal is recorded and raised again at the next
  checkpoint (:mod:`wmrsim._signals`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .errors import InputError, WmrsimError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
#: Environment variable holding a Dask scheduler address (``tcp://HOST:PORT``) for sweeps.
CLUSTER_ENV = "WMRSIM_CLUSTER"


def _notes(meta: dict) -> list[str]:
    """Warnings a run's ``meta.json`` carries (``path.note``, ``report.note``, the figures left
    out, ``plots_skipped``), for the summary."""
    out = []
    for part in ("path", "report"):
        sec = meta.get(part)
        if isinstance(sec, dict) and isinstance(sec.get("note"), str):
            out.append(sec["note"])
    for kind, why in (meta.get("plots_skipped") or {}).items():
        out.append(f"{kind}.png not written: {why}")
    return out


def _err(msg: str) -> None:
    print(f"wmrsim: error: {msg}", file=sys.stderr)


def _warm_plot_worker() -> None:
    from .viz import plots as P

    P.preload()  # matplotlib imported and a first figure drawn while JAX loads in the parent


#: Seconds between two looks of a plot worker at its parent (:func:`_die_with_parent`).
PARENT_POLL_S = 0.5


def _die_with_parent(parent: int) -> None:
    """End this forked worker as soon as ``parent`` (the process that forked it) ends, also
    when that one is killed with SIGKILL and can clean nothing up.

    Two mechanisms. On Linux the kernel itself kills the worker when its parent dies
    (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): immediate and free. Since a parent that died
    before the call took effect would never trigger it, the parent pid is checked once it is
    set. Everywhere, and as the backstop of the first (the death signal follows the forking
    *thread*; a libc without ``prctl``), a daemon thread looks at ``os.getppid()`` every
    :data:`PARENT_POLL_S` seconds and exits once the worker has been handed to another parent.
    Polling rather than waiting for EOF on a pipe: every forked worker inherits the write ends
    of the pool's (and any such) pipes, so an EOF would need every copy accounted for, while
    the parent pid needs nothing shared and costs one system call per look.
    """
    import os
    import threading

    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1: SET
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="wmrsim-parent-watch", daemon=True).start()


def _plot_worker_init(parent: int) -> None:
    """Initializer of the first plot worker: dies with ``parent``, leaves Ctrl-C to it, warms
    up (matplotlib and a first figure), then turns the garbage collector back on."""
    import signal

    # Ctrl-C reaches the whole process group: the parent cancels the jobs and shuts the pool
    # down; a worker interrupted on its own would only print a traceback. (SIGTERM ends a
    # worker: its default.)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)
    _warm_plot_worker()
    startup_done()


def plot_pool(workers: int = 2):
    """A pool of ``workers`` processes that renders plots in parallel with simulation and
    animation (:func:`plot_workers`).

    The first worker is forked *before* JAX is imported in this process (forking after would
    be unsafe) and warms up at once (matplotlib imported and a first figure drawn while the
    main process imports JAX); the others are forked from it once it is warm
    (:class:`wmrsim._forkpool.WarmForkPool`), for ≈ 10 ms each instead of a second
    matplotlib import. The workers end with this process, however it ends
    (:func:`_die_with_parent`, each with the process that forked it; a kill -9 included), and
    ignore Ctrl-C. Returns None where ``fork`` is unavailable or JAX is already imported; the
    runs then plot in-process.
    """
    import os

    from ._forkpool import WarmForkPool

    if "jax" in sys.modules or not hasattr(os, "fork"):
        return None
    # What both processes import (numpy, the plotting module without matplotlib, ≈ 0.1 s of
    # CPU): once, here, for the workers to inherit.
    from .viz import plots  # noqa: F401

    return WarmForkPool(workers, _plot_worker_init, (os.getpid(),), after_fork=_die_with_parent)


def plot_workers(n_scenarios: int) -> int:
    """How many plot workers :func:`plot_pool` starts for ``n_scenarios`` runs: 2 where two
    cores or more are usable, else 1. Only the first imports matplotlib (≈ 0.4 s of CPU); the
    second is forked from it once warm, so a run's plots after its simulation are drawn two
    at a time (docs/performance.md)."""
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return 1 if cores <= 1 else 2


def _sigterm_unwinds(fn):
    """``fn(args)`` with SIGTERM turned into :class:`wmrsim._signals.Terminated` (exit status
    128 + 15) and Ctrl-C into :class:`KeyboardInterrupt` (130), both recorded so that a raise
    Python drops (inside a garbage-collection callback, a ``__del__``) is raised again at the
    work's next safe point (:func:`wmrsim._signals.checkpoint`) and, should the command still
    return, makes it exit with that status all the same (:mod:`wmrsim._signals`)."""
    import functools

    @functools.wraps(fn)
    def wrapped(args) -> int:
        import signal

        from . import _signals

        restore = _signals.install()
        try:
            code = fn(args)
        except KeyboardInterrupt as e:
            got = _signals.pending()
            if isinstance(e, _signals.Terminated) or got == signal.SIGTERM:
                _err("terminated")
                return 128 + int(signal.SIGTERM)
            raise
        finally:
            got = _signals.pending()
            _signals.clear()
            restore()
        if got is not None:  # received, its raise dropped, and no checkpoint since
            _err("terminated" if got == signal.SIGTERM else "interrupted")
            return 128 + int(got)
        return code

    return wrapped


def _enable_cache() -> None:
    """The on-disk caches, where ``$WMRSIM_CACHE_DIR`` (default: the user cache folder) says;
    a folder that cannot be created only costs compile time (a warning)."""
    import os

    env = os.environ.get("WMRSIM_CACHE_DIR")
    if env is not None and env.strip().lower() in ("", "0", "off", "none", "false"):
        return
    from .sim.cache import enable_cache

    try:
        enable_cache(env if env is not None else None)
    except InputError as e:
        print(f"wmrsim: warning: {e}; running without the cache", file=sys.stderr)


def _prefetch(files) -> None:
    """Start loading the saved executables the last runs of ``files`` ran
    (:func:`wmrsim.sim.cache.prefetch`), if the caches are on."""
    from .sim.cache import cache_folder, prefetch

    if cache_folder() is not None:
        prefetch([str(Path(f).resolve()) for f in files])


def _remember(source: str) -> None:
    """Note the executables a scenario file's run ran, for the next run's :func:`_prefetch`."""
    from .sim.cache import remember

    remember(str(Path(source).resolve()))


def _check_viewer(where: str) -> None:
    """The viewer needs plotly: bad input (exit 2) naming the extra, before any work."""
    try:
        from .viz.html import _need_plotly

        _need_plotly()
    except ImportError as e:
        raise InputError(str(e), where) from None


@_sigterm_unwinds
def cmd_run(args) -> int:
    t_start = time.perf_counter()
    if args.html:
        _check_viewer("--html")
    from .scenario.files import find_scenarios, is_sweep_file

    files = find_scenarios(args.paths)
    if not files:
        raise InputError("no scenario files found", " ".join(args.paths))
    sweep_files = [f for f in files if is_sweep_file(f)]
    if sweep_files:
        _use_every_core()
    # Before anything imports JAX: a forked worker renders plots while this process simulates.
    pool = plot_pool(plot_workers(len(files)))
    try:
        return _run_all(args, t_start, pool, files, sweep_files)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _run_all(args, t_start: float, pool, files, sweep_files) -> int:
    _enable_cache()  # imports JAX; then the programs the last runs of these files ran are
    _prefetch([f for f in files if f not in sweep_files])  # loaded beside the next imports
    from ._signals import checkpoint
    from .scenario.load import load_scenario
    from .scenario.run import check_animation, run_scenario
    from .scenario.sweep import load_sweep

    # Validate everything first: a typo in the last file should not cost the first runs.
    scenarios = [load_scenario(f) for f in files if f not in sweep_files]
    sweeps = [load_sweep(f) for f in sweep_files]
    startup_done()  # everything the runs need is imported
    names = [s.name for s in scenarios] + [s.name + "_sweep" for s, _ in sweeps]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        srcs = [s.source for s in scenarios] + [s.source for s, _ in sweeps]
        both = [f for f, n in zip(srcs, names) if n in dup]
        raise InputError(f"several scenarios share the name(s) {dup}; their outputs would "
                         "overwrite each other", f"{', '.join(both[:4])}: name")
    anim = False if args.no_animation else None
    for scn in scenarios:  # e.g. MP4 without ffmpeg: refuse before the first run
        try:
            check_animation(scn, anim, args.format)
        except InputError as e:
            if args.format is None:
                raise
            raise InputError(e.detail, f"--format {args.format}") from None
    from tqdm import tqdm

    show = not args.quiet and (len(scenarios) > 1 or not args.no_animation) and sys.stderr.isatty()
    failed = flagged = 0
    bar = tqdm(scenarios, desc="scenarios", unit="scn", disable=not show, leave=False)
    for scn in bar:
        checkpoint()  # a signal whose raise was dropped stops the command here
        bar.set_postfix_str(scn.name)
        frames = _FrameBar(scn.name) if show else None
        try:
            res = run_scenario(scn, args.out, animation=anim, fmt=args.format,
                               progress=frames, executor=pool, html=args.html)
        except InputError as e:  # found only when running: still name the file
            raise e if str(e).startswith(scn.source) else e.within(scn.source) from None
        finally:
            if frames is not None:
                frames.close()
        _remember(scn.source)
        tr = res.trajectory
        status = "ok" if tr.status == "success" else tr.status.upper()
        if status == "ok" and res.meta.get("verdict") == "flagged":  # a closed loop's checks
            status = "FLAGGED"
            flagged += 1
        if not args.quiet:
            tqdm.write(f"{scn.name}: {status} — {tr.message} → {res.folder}/ "
                       f"({len(res.files)} files)")
            for note in _notes(res.meta):
                tqdm.write(f"{scn.name}: NOTE — {note}")
        if not res.ok:
            failed += 1
            if res.meta.get("report_failures"):  # the simulation's files are kept
                _err(f"{scn.source}: the run's report or figures failed: " + "; ".join(
                    f"{f['stage']}: {f['error']}" for f in res.meta["report_failures"]))
            else:
                _err(f"{scn.source}: simulation failed: {tr.message}")
    bar.close()
    for scn, spec in sweeps:
        checkpoint()
        try:
            ok = _sweep(scn, spec, args.out, quiet=args.quiet, html=args.html)
        except InputError as e:
            raise e if str(e).startswith(scn.source) else e.within(scn.source) from None
        if not ok:
            failed += 1
            _err(f"{scn.source}: some robots of the sweep failed, or its figures did (see its "
                 "summary.json)")
    total = len(scenarios) + len(sweeps)
    if not args.quiet:
        note = f" ({flagged} of them FLAGGED by their checks)" if flagged else ""
        print(f"{total - failed}/{total} scenarios ran to their end{note} in "
              f"{time.perf_counter() - t_start:.2f} s", file=sys.stderr)
    # a flagged closed loop ran to its end but did not do what it was asked (goal not reached,
    # inputs saturated, running against its reference): not a success of the command
    return EXIT_FAILED if failed or flagged else EXIT_OK


def _use_every_core() -> None:
    """Batches run their blocks on every host core as separate jax devices; must be set
    before jax is imported (no effect afterwards, or where XLA_FLAGS already says so)."""
    import os

    if "jax" not in sys.modules:
        os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count="
                              f"{os.cpu_count() or 1}")


def _sweep(scn, spec, out, *, quiet: bool, samples=None, seed=None, chunk=None,
           cluster=None, html: bool = False) -> bool:
    """Run one sweep, print its line; True when no robot failed."""
    import os

    from .scenario.sweep_run import run_sweep

    cluster = cluster or os.environ.get(CLUSTER_ENV) or None
    from .scenario.sweep_run import warning_line

    res = run_sweep(scn, spec, out, samples=samples, seed=seed, chunk=chunk, cluster=cluster,
                    progress=not quiet and sys.stderr.isatty(), warn=False, html=html)
    c = res.summary["counts"]
    for f in res.summary.get("report_failures") or []:  # the sweep's data is kept
        _err(f"{scn.source}: {f['stage']} failed: {f['error']}")
    for w in res.summary["warnings"]:       # one line per kind, with its count of robots
        print(f"{scn.name}: warning: {warning_line(w, res.summary['samples'])}",
              file=sys.stderr)
    if not quiet:
        print(f"{scn.name}: {res.summary['samples']} robots — {c['success']} ok, {c['event']} "
              f"stopped by an event, {c['failed']} failed in {res.summary['wall_s']:.2f} s → "
              f"{Path(out) / (scn.name + '_sweep')}/", file=sys.stderr)
    return res.ok


class _FrameBar:
    """A tqdm bar over animation frames, created on the first frame (``progress`` callback)."""

    def __init__(self, name: str):
        self.name, self.bar = name, None

    def __call__(self, i: int, n: int) -> None:
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=n, desc=f"{self.name}: animation", unit="frame", leave=False)
        self.bar.update(i + 1 - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def validate_file(f: Path) -> str:
    """Validate one robot, sweep or scenario file as ``wmrsim validate`` does; returns its
    line. Raises :class:`InputError` whose message starts with the file's name."""
    from .scenario.files import is_robot_file, is_sweep_file

    try:
        if is_robot_file(f):
            from .kinematics.constraints import check_layout
            from .kinematics.robot import load_robot

            m = check_layout(load_robot(f), str(f))
            return f"{f}: robot ok — class ({m.delta_m}, {m.delta_s}) {m.name}"
        if is_sweep_file(f):
            from .scenario.sweep import load_sweep
            from .scenario.sweep_run import check_robots

            s, spec = load_sweep(f)
            check_robots(s, spec)          # every drawn robot through the model's checks
            return (f"{f}: sweep ok — model {s.model.name}, {spec.samples} robots, "
                    f"t = {s.t_span[0]:g}…{s.t_span[1]:g} s")
        from .scenario.load import load_scenario

        s = load_scenario(f)
        return (f"{f}: scenario ok — model {s.model.name}, {len(s.inputs)} inputs, "
                f"t = {s.t_span[0]:g}…{s.t_span[1]:g} s")
    except InputError as e:
        if str(e).startswith(str(f)):
            raise
        raise e.within(str(f)) from None


def cmd_validate(args) -> int:
    from .scenario.files import find_scenarios

    bad = 0
    files = find_scenarios(args.paths)
    if not files:
        raise InputError("no scenario files found (robot files are validated when named "
                         "explicitly)", " ".join(args.paths))
    for f in files:
        try:
            print(validate_file(f))
        except InputError as e:
            bad += 1
            _err(str(e))
    return EXIT_BAD_INPUT if bad else EXIT_OK


@_sigterm_unwinds
def cmd_sweep(args) -> int:
    """``wmrsim sweep SCENARIO``: a thin shell over :func:`wmrsim.scenario.sweep_run.run_sweep`."""
    _use_every_core()
    if args.html:
        _check_viewer("--html")
    from .scenario.sweep import load_sweep

    _enable_cache()
    scn, spec = load_sweep(args.scenario)
    from .scenario.sweep import with_overrides

    spec = with_overrides(scn, spec, args.samples, args.seed, args.chunk)
    ok = _sweep(scn, spec, args.out, quiet=args.quiet, samples=args.samples, seed=args.seed,
                chunk=args.chunk, cluster=args.cluster, html=args.html)
    return EXIT_OK if ok else EXIT_FAILED


@_sigterm_unwinds
def cmd_view(args) -> int:
    """``wmrsim view OUT_DIR``: write the interactive viewer of a run or sweep folder."""
    _check_viewer("wmrsim view")
    from .scenario.viewer import view_folder

    p = view_folder(args.folder, args.output)
    if not args.quiet:
        print(f"{p} ({p.stat().st_size / 1e6:.1f} MB)")
    return EXIT_OK


@_sigterm_unwinds
def cmd_fit(args) -> int:
    """``wmrsim fit SCENARIO --data LOG``: a thin shell over :func:`wmrsim.fit.run.fit`; one
    summary line per parameter and combination, the verdict. Exit 0 converged (and the
    residuals match the stated noise), 1 a misfit or a failed fit, 2 bad input."""
    # Before anything imports JAX: forked workers draw the figures (matplotlib imported there
    # while this process imports JAX and compiles the fit)
    pool = plot_pool(plot_workers(1))
    try:
        return _fit_command(args, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _fit_command(args, pool) -> int:
    from .fit.run import fit

    _enable_cache()
    data = [d for group in (args.data or []) for d in group.split(",") if d] or None
    check = [d for group in (args.validate or []) for d in group.split(",") if d] or None
    seg = args.segments
    if seg is not None and seg != "auto":
        try:
            seg = int(seg)
        except ValueError:
            raise InputError(f"--segments {seg!r}: expected an integer ≥ 1 or auto",
                             "--segments") from None
    res = fit(args.scenario, data, args.params, args.out, segments=seg, validate=check,
              executor=pool)
    rep = res.report
    for w in rep.get("warnings") or []:
        print(f"wmrsim: warning: {w}", file=sys.stderr)
    if not args.quiet:
        for name, p in rep["parameters"].items():
            unit = f" {p['unit']}" if p.get("unit") else ""
            if p.get("estimate") is None:
                print(f"  {name}: not seen apart by the data (held at {p['held_at']:.6g}{unit})")
            elif p.get("ci95") is None:
                print(f"  {name} = {p['estimate']:.6g}{unit} (no interval: {rep['status']})")
            else:
                lo, hi = (f"{v:.6g}" if v is not None else "?" for v in p["ci95"])
                flag = "  (at its bound)" if p.get("at_bound") else "" if p["determined"] \
                    else "  (poorly determined)"
                print(f"  {name} = {p['estimate']:.6g}{unit}, 95 % CI [{lo}, {hi}]{flag}")
        for c in rep.get("combinations") or []:
            se = f" ± {c['se']:.3g} (SE)" if c.get("se") is not None else ""
            print(f"  {c['expression']} = {c['value']:.6g}{se}  (determined; "
                  f"{c['held']} held)")
        for v in rep.get("validation") or []:
            print(f"  held-out {v['log']}: χ²/N = {v['chi2_per_sample']:.3g}, "
                  + ", ".join(f"{c} fit {m['fit_percent']:.1f} %" for c, m in
                              v["channels"].items() if m.get("fit_percent") is not None)
                  + ("" if v["passed"] else "  (FAILED)"))
        for note in rep.get("assumed_units") or []:
            print(f"  note: {note}")
        t = rep["timing"]
        g = rep.get("goodness_of_fit") or {}
        rv = g.get("residual_variance")
        print(f"{rep['scenario']}: fit {rep['status']}: {rep['message']}; cost {rep['cost']:.6g}"
              + (f", residual variance {rv:.4g}" if rv is not None else "")
              + f", {t['wall_s']:.2f} s (compile {t['compile_s']:.2f} s)"
              + (f" -> {res.folder}/" if res.folder else ""))
    if rep["status"] != "converged":
        _err(f"{rep['scenario']}: fit {rep['status']}: {rep['message']}")
        return EXIT_FAILED
    if rep.get("figures_failed"):            # the results are written; a figure is not
        _err(f"{rep['scenario']}: fit converged, but {len(rep['figures_failed'])} figure(s) "
             "could not be drawn (figures_failed in fit.json)")
        return EXIT_FAILED
    return EXIT_OK


def cmd_list(args) -> int:
    from .registry import listing

    data = listing()
    if args.json:
        print(json.dumps(data, indent=2))
        return EXIT_OK
    for cat, items in data.items():
        print(f"{cat}:")
        w = max(len(k) for k in items)
        for k, v in items.items():
            print(f"  {k:<{w}}  {v}")
    return EXIT_OK


def cmd_derive(args) -> int:
    from .kinematics.derive import EXACT_BUDGET_S, derive_report, format_text

    robot = _load_robot_or_scenario_robot(Path(args.file))
    rep = derive_report(robot, latex=args.latex, numeric=args.numeric, budget_s=EXACT_BUDGET_S)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print(format_text(rep, latex=args.latex))
    return EXIT_OK


def _load_robot_or_scenario_robot(p: Path):
    import tomllib

    from .kinematics.robot import load_robot, robot_from_dict

    if not p.exists():
        raise InputError("file not found", str(p))
    if p.is_dir():
        raise InputError("is a folder; expected a robot or scenario .toml file", str(p))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", str(p)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read: {getattr(e, 'strerror', None) or e}", str(p)) from None
    if "model" in data:  # a scenario: derive its robot
        rd = data.get("robot")
        if rd is None:
            raise InputError("this scenario has no robot table to derive", str(p))
        if isinstance(rd, str):
            return load_robot(p.parent / rd)
        return robot_from_dict(rd, f"{p}: robot")
    return load_robot(p)


@_sigterm_unwinds
def cmd_export(args) -> int:
    """``wmrsim export OUT_DIR --to FORMAT``: a run or sweep folder to MCAP, rosbag2, NetCDF
    or Zarr (:func:`wmrsim.export.export_folder`); a missing extra is bad input (exit 2).
    SIGTERM unwinds as Ctrl-C does: the temporary file goes, a previous export stays."""
    from .export import export_folder

    robot_opts = {"start": args.start_time, "world_frame": args.world_frame,
                  "base_frame": args.base_frame, "frame_prefix": args.frame_prefix,
                  "topic_prefix": args.topic_prefix}
    given = {k: v for k, v in robot_opts.items() if v is not None}
    if args.storage is not None:
        if args.to != "rosbag2":
            raise InputError("only for --to rosbag2", f"--storage {args.storage}")
        given["storage"] = args.storage
    if given and args.to not in ("mcap", "rosbag2"):
        flag = "--" + next(iter(given)).replace("_", "-").replace("start", "start-time")
        raise InputError(f"only for --to mcap or rosbag2, not {args.to}", flag)
    notes = []
    if args.to in ("mcap", "rosbag2"):
        from .scenario.exporting import scenario_extras

        extras, why = scenario_extras(Path(args.folder))
        if extras is not None:
            given.update(extras)
        elif why:
            notes.append(why)
    try:
        rep = export_folder(args.folder, args.to, args.out, **given)
    except ImportError as e:
        raise InputError(str(e), f"--to {args.to}") from None
    rep["notes"] = list(rep.get("notes", [])) + notes
    if args.json:
        print(json.dumps(rep, indent=2))
        return EXIT_OK
    msgs = rep.get("messages")
    what = (f"{sum(msgs.values())} messages on {len(msgs)} topics, twist from "
            f"{rep['twist']}" if msgs is not None else
            f"{rep['variables']} variables, dims {rep['dims']}")
    skipped = rep.get("skipped") or {}
    if skipped:
        what += "; " + ", ".join(f"{n} samples left out of {t} (pose not finite)"
                                 for t, n in skipped.items())
    if not args.quiet:
        print(f"{args.folder} → {rep['file']}: {rep['format']}, {what}")
        for note in rep.get("notes", []):
            print(f"  note: {note}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    ap = argparse.ArgumentParser(
        prog="wmrsim", description="Model and simulate wheeled mobile robots.",
        epilog="exit codes: 0 success, 1 simulation failed, 2 bad input")
    ap.add_argument("--version", action="version", version=f"wmrsim {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run scenario files or folders into out/<name>/")
    r.add_argument("paths", nargs="+", metavar="PATH", help="scenario files or folders")
    r.add_argument("--out", default="out", help="output folder (default: out)")
    r.add_argument("--no-animation", action="store_true", help="skip the animation")
    r.add_argument("--format", choices=("gif", "mp4"), default=None,
                   help="animation format (mp4 needs ffmpeg); default: the scenario's, gif")
    r.add_argument("--html", action="store_true",
                   help="also write viewer.html, the interactive viewer (needs plotly)")
    r.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    r.set_defaults(fn=cmd_run)

    d = sub.add_parser("derive", help="constraint matrices, Jacobian, mobility class, model")
    d.add_argument("file", metavar="FILE", help="a robot file (or a scenario with a robot)")
    d.add_argument("--latex", action="store_true", help="also print LaTeX")
    d.add_argument("--json", action="store_true", help="machine-readable output")
    d.add_argument("--numeric", action="store_true",
                   help="numbers only (numpy, at zero steering): no SymPy")
    d.set_defaults(fn=cmd_derive)

    v = sub.add_parser("validate", help="check scenario and robot files without running")
    v.add_argument("paths", nargs="+", metavar="FILE")
    v.set_defaults(fn=cmd_validate)

    ls = sub.add_parser("list", help="models, wheel types, friction laws, solvers")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(fn=cmd_list)

    sw = sub.add_parser("sweep", help="many robots from a scenario's [sweep] table: "
                        "statistics, fan chart, histograms, .npz")
    sw.add_argument("scenario", metavar="SCENARIO", help="a scenario file with a [sweep] table")
    sw.add_argument("--samples", type=int, default=None, help="robots (default: the file's)")
    sw.add_argument("--seed", type=int, default=None, help="random seed (default: the file's)")
    sw.add_argument("--chunk", type=int, default=None, help="robots per chunk (memory bound)")
    sw.add_argument("--out", default="out", help="output folder (default: out)")
    sw.add_argument("--cluster", default=None, metavar="ADDR",
                    help="Dask scheduler tcp://HOST:PORT (default: $WMRSIM_CLUSTER; "
                    "none: in-process)")
    sw.add_argument("--html", action="store_true",
                    help="also write viewer.html, the interactive viewer (needs plotly)")
    sw.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    sw.set_defaults(fn=cmd_sweep)

    ex = sub.add_parser("export", help="a run or sweep folder to MCAP (Foxglove), rosbag2, "
                        "NetCDF-4 or Zarr")
    ex.add_argument("folder", metavar="OUT_DIR", help="a folder `wmrsim run` or `sweep` wrote")
    ex.add_argument("--to", required=True, choices=("mcap", "rosbag2", "netcdf", "zarr"))
    ex.add_argument("--out", default=None, metavar="FILE",
                    help="output file (a folder for rosbag2 and zarr); default: inside OUT_DIR")
    ex.add_argument("--storage", choices=("sqlite3", "mcap"), default=None,
                    help="rosbag2 storage (default sqlite3)")
    ex.add_argument("--start-time", default=None, metavar="SECONDS",
                    help="ROS time of t = 0 [s] (default 0)")
    ex.add_argument("--world-frame", default=None, help="fixed frame id (default world)")
    ex.add_argument("--base-frame", default=None, help="robot frame id (default base_link)")
    ex.add_argument("--frame-prefix", default=None, help="put before every robot frame id")
    ex.add_argument("--topic-prefix", default=None, help="put before every topic")
    ex.add_argument("--json", action="store_true", help="print the report as JSON")
    ex.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    ex.set_defaults(fn=cmd_export)
    vw = sub.add_parser("view", help="write OUT_DIR/viewer.html: the interactive viewer of a "
                        "run or sweep folder (one self-contained file)")
    vw.add_argument("folder", metavar="OUT_DIR", help="a folder written by wmrsim run or sweep")
    vw.add_argument("-o", "--output", default=None, metavar="FILE",
                    help="where to write the page (default: OUT_DIR/viewer.html)")
    vw.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    vw.set_defaults(fn=cmd_view)
    ft = sub.add_parser("fit", help="fit a scenario's parameters to robot logs (its [fit] "
                        "table): estimates, intervals, identifiability, fitted scenario")
    ft.add_argument("scenario", metavar="SCENARIO", help="a scenario file with a [fit] table")
    ft.add_argument("--data", action="append", metavar="LOG",
                    help="CSV log(s), repeated or comma-separated (default: [fit] data)")
    ft.add_argument("--params", default=None, metavar="A,B.C",
                    help="free parameters, e.g. m,I,friction.sigma2 (default: [fit] params)")
    ft.add_argument("--segments", default=None, metavar="S|auto",
                    help="multiple-shooting segments per log (default: [fit] segments, auto)")
    ft.add_argument("--validate", action="append", metavar="LOG",
                    help="held-out log(s): the fitted model is simulated on them and compared "
                    "(default: [fit] validate)")
    ft.add_argument("--out", default="out", help="output folder (default: out)")
    ft.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    ft.set_defaults(fn=cmd_fit)
    return ap


def main(argv=None) -> int:
    """Entry point of the ``wmrsim`` console script; returns the exit code.

    Called without ``argv`` it is the program: ``run`` starts with the garbage collector
    paused (:func:`_startup_without_collections`) and the process ends as soon as the work
    is done (:func:`_exit_quickly`); given ``argv`` (from Python) it changes neither."""
    import os

    # Before equinox is imported (module docstring); a user's own setting wins.
    os.environ.setdefault("EQX_ON_ERROR", "nan")
    args = build_parser().parse_args(argv)
    program = argv is None
    if program:  # the program itself: its warnings as the rest of its messages
        _plain_warnings()
    if program and args.fn is cmd_run:
        _startup_without_collections()
    try:
        code = args.fn(args)
    except InputError as e:
        _err(str(e))
        code = EXIT_BAD_INPUT
    except WmrsimError as e:
        _err(str(e))
        code = EXIT_FAILED
    except KeyboardInterrupt:
        _err("interrupted")
        code = 130
    except BaseException:
        if program:  # a bug: its traceback as usual, without the final collections
            import gc

            gc.freeze()
        raise
    if program:
        _exit_quickly(code)
    return code


def _plain_warnings() -> None:
    """wmrsim's own warnings (a LuGre parameter set that is not passive, a deprecated
    scenario key) printed as one line ``wmrsim: warning: <message>``, as the command's errors
    are, instead of Python's ``file:line: Category: message`` and the source line that
    issued it; other packages' warnings as Python shows them. Set by :func:`main` for the
    ``wmrsim`` program only (not when called with ``argv`` from Python)."""
    import warnings

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if getattr(category, "__module__", "").startswith("wmrsim."):
            print(f"wmrsim: warning: {message}", file=file or sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def _startup_without_collections() -> None:
    """Pause the garbage collector while ``wmrsim run`` imports JAX, equinox, numpy and
    wmrsim (and its plot worker matplotlib): imports make ≈ 10⁵ long-lived objects and no
    garbage, and each full collection on the way walks all of them (≈ 0.05–0.1 s of CPU in
    all here, docs/performance.md). :func:`startup_done` turns it back on."""
    import gc

    gc.disable()


def startup_done() -> None:
    """The end of start-up (the scenarios are loaded; in a plot worker, matplotlib is warm):
    if :func:`_startup_without_collections` paused the garbage collector, move everything
    made so far into its permanent generation (:func:`gc.freeze`: never walked again) and
    turn it back on, so that a long run collects its garbage as usual. Else nothing."""
    import gc

    if not gc.isenabled():
        gc.freeze()
        gc.enable()


def _exit_quickly(code: int) -> None:
    """End the process of the ``wmrsim`` command with ``code`` now that its work is done:
    standard output and error flushed, then :func:`os._exit`. Everything is written and
    closed by then (every output file whole and renamed into place, the plot workers shut
    down); what is skipped is the interpreter's tear-down — its last garbage collections
    over what JAX leaves (≈ 10⁵ objects, reference cycles of traced programs and compiled
    executables), clearing every module, the XLA client's destructors: 0.25–0.34 s after a
    warm run with all of it, ≈ 0.08 s with :func:`gc.freeze` alone, ≈ 0.01 s so
    (docs/performance.md). Not done when :func:`main` is given ``argv`` (called from Python,
    by a process that goes on), nor when the command raised an unexpected error."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`wmrsim run … | head`), a closed file
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
