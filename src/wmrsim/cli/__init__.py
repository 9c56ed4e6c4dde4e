"""Command line: ``wmrsim run | derive | validate | list | sweep | view | export | fit |
estimate``. A thin shell over the library.

The commands are thin — parse, call the library, print, return the exit code — one module
per group: :mod:`.run` (``run``, ``sweep``), :mod:`.files` (``validate``, ``derive``,
``list``), :mod:`.folders` (``view``, ``export``), :mod:`.fit`, :mod:`.estimate`. What acts
on the process itself is apart, in :mod:`._process` (with its plot workers' pool,
:mod:`._forkpool`); here are only the parser and :func:`main`, the console entry point.

Exit codes: 0 success, 1 a simulation failed (``estimate``: or the filter is inconsistent), 2
bad input (the message names the file and key).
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
* for ``run``, the garbage collector paused during start-up
  (:func:`._process.startup_done`), the saved programs of the files' last runs loaded beside
  the imports (:func:`wmrsim.sim.cache.prefetch`), and ``os._exit`` once the work is done
  (:func:`._process._exit_quickly`);
* SIGTERM unwinds ``run``, ``sweep``, ``fit``, ``estimate``, ``export`` and ``view`` as
  Ctrl-C does (exit status 143 and 130): no worker left behind, the unfinished output folder
  removed, the previous results kept — every time, also when Python drops the handler's raise
  (inside a garbage-collection callback): the signal is recorded and raised again at the next
  checkpoint (:mod:`wmrsim._signals`).
"""

from __future__ import annotations

import argparse

from ..errors import InputError, WmrsimError
from ._common import (  # noqa: F401 - the names tests and scripts use as wmrsim.cli.*
    CLUSTER_ENV,
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    _err,
    _notes,
)
from ._process import (  # noqa: F401 - likewise
    _exit_quickly,
    _plain_warnings,
    _sigterm_unwinds,
    _startup_without_collections,
    plot_pool,
    plot_workers,
    startup_done,
)
from .estimate import cmd_estimate
from .files import cmd_derive, cmd_list, cmd_validate, validate_file  # noqa: F401
from .fit import cmd_fit
from .folders import cmd_export, cmd_view
from .run import cmd_run, cmd_sweep


def _viewer_options(p) -> None:
    """``--html`` and ``--shared-plotly`` of ``run`` and ``sweep``."""
    p.add_argument("--html", action="store_true",
                   help="also write viewer.html, the interactive viewer (needs plotly)")
    p.add_argument("--shared-plotly", action="store_true",
                   help="with --html: the pages share one copy of plotly's JavaScript, "
                   "written once as OUT/plotly-<version>.min.js (keep them beside it); default: "
                   "every page self-contained")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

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
    _viewer_options(r)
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
    _viewer_options(sw)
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
    vw.add_argument("--shared-plotly", action="store_true",
                    help="load plotly's JavaScript from one copy written beside OUT_DIR "
                    "(plotly-<version>.min.js in its parent) instead of embedding it")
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
    es = sub.add_parser("estimate", help="a scenario's [estimator] on its [sensors], simulated "
                        "or from a log: estimate, NIS/NEES checks, verdict")
    es.add_argument("scenario", metavar="SCENARIO",
                    help="a scenario file with [sensors] and [estimator] tables")
    es.add_argument("--data", default=None, metavar="LOG",
                    help="a folder of <sensor>.csv files (a run's sensors/ folder); default: "
                    "simulate the scenario (the truth known: NEES)")
    es.add_argument("--out", default="out", help="output folder (default: out)")
    es.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    es.set_defaults(fn=cmd_estimate)
    return ap


def main(argv=None) -> int:
    """Entry point of the ``wmrsim`` console script; returns the exit code.

    Called without ``argv`` it is the program: ``run`` starts with the garbage collector
    paused (:func:`_startup_without_collections`) and the process ends as soon as the work
    is done (:func:`._process._exit_quickly`); given ``argv`` (from Python) it changes neither."""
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
