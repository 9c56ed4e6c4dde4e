"""The command line's process: what the library never does to the process it runs in.

Everything here acts on the whole process, so only the ``wmrsim`` program does it
(:mod:`wmrsim.cli`), never a library function:

* the plot workers (:func:`plot_pool`): forked before JAX is imported, warmed up while the
  main process imports JAX, ending with it however it ends (:func:`_die_with_parent`, a
  kill -9 too), leaving Ctrl-C to it;
* SIGTERM and Ctrl-C unwinding a command (:func:`_sigterm_unwinds`, over :mod:`wmrsim._signals`);
* the on-disk caches and their prefetch (:func:`_enable_cache`, :func:`_prefetch`,
  :func:`_remember`), one JAX device per core for sweeps (:func:`_use_every_core`);
* the garbage collector paused during start-up (:func:`_startup_without_collections`,
  :func:`startup_done`), wmrsim's warnings as one line (:func:`_plain_warnings`), and
  ``os._exit`` once the work is done (:func:`_exit_quickly`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import InputError
from ._common import _err


def _warm_plot_worker() -> None:
    from ..viz import plots as P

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
    (:class:`wmrsim.cli._forkpool.WarmForkPool`), for ≈ 10 ms each instead of a second
    matplotlib import. The workers end with this process, however it ends
    (:func:`_die_with_parent`, each with the process that forked it; a kill -9 included), and
    ignore Ctrl-C. Returns None where ``fork`` is unavailable or JAX is already imported; the
    runs then plot in-process. (The standard library's forkserver with a preload was measured
    against it: ≈ 0.55 s more CPU per ``wmrsim run``, :mod:`wmrsim.cli._forkpool`.)
    """
    import os

    from ._forkpool import WarmForkPool

    if "jax" in sys.modules or not hasattr(os, "fork"):
        return None
    # What both processes import (numpy, the plotting module without matplotlib, ≈ 0.1 s of
    # CPU): once, here, for the workers to inherit.
    from ..viz import plots  # noqa: F401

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

        from .. import _signals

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
    from ..sim.cache import enable_cache

    try:
        enable_cache(env if env is not None else None)
    except InputError as e:
        print(f"wmrsim: warning: {e}; running without the cache", file=sys.stderr)


def _prefetch(files) -> None:
    """Start loading the saved executables the last runs of ``files`` ran
    (:func:`wmrsim.sim.cache.prefetch`), if the caches are on."""
    from ..sim.cache import cache_folder, prefetch

    if cache_folder() is not None:
        prefetch([str(Path(f).resolve()) for f in files])


def _remember(source: str) -> None:
    """Note the executables a scenario file's run ran, for the next run's :func:`_prefetch`."""
    from ..sim.cache import remember

    remember(str(Path(source).resolve()))


def _use_every_core() -> None:
    """Batches run their blocks on every host core as separate jax devices; must be set
    before jax is imported (no effect afterwards, or where XLA_FLAGS already says so)."""
    import os

    if "jax" not in sys.modules:
        os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count="
                              f"{os.cpu_count() or 1}")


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
