"""``wmrsim run`` and ``wmrsim sweep``: scenario files, folders and sweeps into output folders."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import InputError
from ._common import CLUSTER_ENV, EXIT_FAILED, EXIT_OK, _check_viewer, _err, _notes
from ._process import (
    _enable_cache,
    _prefetch,
    _remember,
    _sigterm_unwinds,
    _use_every_core,
    plot_pool,
    plot_workers,
    startup_done,
)


@_sigterm_unwinds
def cmd_run(args) -> int:
    t_start = time.perf_counter()
    if args.html:
        _check_viewer("--html")
    _shared_needs_html(args)
    from ..scenario.files import find_scenarios, is_sweep_file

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
    from .._signals import checkpoint
    from ..scenario.load import load_scenario
    from ..scenario.run import check_animation, run_scenario
    from ..scenario.sweep import load_sweep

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
                               progress=frames, executor=pool, html=args.html,
                               plotly_src=_plotly_src(args))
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
            ok = _sweep(scn, spec, args.out, quiet=args.quiet, html=args.html,
                        plotly_src=_plotly_src(args))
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


def _sweep(scn, spec, out, *, quiet: bool, samples=None, seed=None, chunk=None,
           cluster=None, html: bool = False, plotly_src: str | None = None) -> bool:
    """Run one sweep, print its line; True when no robot failed."""
    import os

    from ..scenario.sweep_run import run_sweep

    cluster = cluster or os.environ.get(CLUSTER_ENV) or None
    from ..scenario.sweep_run import warning_line

    res = run_sweep(scn, spec, out, samples=samples, seed=seed, chunk=chunk, cluster=cluster,
                    progress=not quiet and sys.stderr.isatty(), warn=False, html=html,
                    plotly_src=plotly_src)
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


def _shared_needs_html(args) -> None:
    if args.shared_plotly and not args.html:
        raise InputError("needs --html (it shares the viewer pages' copy of plotly)",
                         "--shared-plotly")


def _plotly_src(args) -> str | None:
    """With ``--html --shared-plotly``: plotly's JavaScript written once into ``--out``
    (:func:`wmrsim.viz.html.shared_plotly`) and its URL from a page in ``OUT/<name>/``."""
    if not (args.html and args.shared_plotly):
        return None
    from ..viz.html import shared_plotly

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return "../" + shared_plotly(out)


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


@_sigterm_unwinds
def cmd_sweep(args) -> int:
    """``wmrsim sweep SCENARIO``: a thin shell over :func:`wmrsim.scenario.sweep_run.run_sweep`."""
    _use_every_core()
    if args.html:
        _check_viewer("--html")
    _shared_needs_html(args)
    from ..scenario.sweep import load_sweep

    _enable_cache()
    scn, spec = load_sweep(args.scenario)
    from ..scenario.sweep import with_overrides

    spec = with_overrides(scn, spec, args.samples, args.seed, args.chunk)
    ok = _sweep(scn, spec, args.out, quiet=args.quiet, samples=args.samples, seed=args.seed,
                chunk=args.chunk, cluster=args.cluster, html=args.html,
                plotly_src=_plotly_src(args))
    return EXIT_OK if ok else EXIT_FAILED
