"""A pool of worker processes in which only the first one starts cold.

:class:`WarmForkPool` forks one worker from the calling process; that worker runs the
initializer (for the command line's plot workers: import matplotlib and draw a throw-away
figure, ≈ 0.5 s of CPU), then forks every further worker from itself. The further workers so
start warm — matplotlib imported, its fonts and caches loaded — for the cost of a fork
(≈ 10 ms) instead of a second cold start, so that a run's plots can be drawn by two processes
at once without a second import competing with the calling process for the cores while it
imports JAX (docs/performance.md).

It is a :class:`concurrent.futures.Executor`: ``submit(fn, *args, **kwargs)`` returns a
:class:`~concurrent.futures.Future`; jobs are pickled in ``submit`` and handed, in order, to
whichever worker is free; a job still queued can be cancelled; ``shutdown`` waits for the
running ones. A worker that dies (killed, crashed) breaks the pool like
:class:`~concurrent.futures.ProcessPoolExecutor`'s: its job and every queued one fail with
:class:`~concurrent.futures.process.BrokenProcessPool`, never a hang.

Why not the standard library's forkserver (a ``ProcessPoolExecutor`` on a ``forkserver``
context whose ``set_forkserver_preload`` imports matplotlib and draws the first figure)? It
was measured against this pool on ``wmrsim run`` (three bundled scenarios, three rounds back
to back, CPU time of the whole process tree, a shared two-core machine under load 10–15): the
forkserver cost 0.38–1.3 s more CPU per run in 8 of 9 pairs (median +0.55 s, +10–24 % of a
2.3–4.2 s run) — it is a fresh interpreter, importing numpy and wmrsim again where this pool's
first worker inherits them — and its first figure came later in the medians (by 0.4–1.3 s,
within the noise of the wall times); on ``wmrsim fit`` (43–47 s of CPU here) the two were
alike. Nor does it keep the guarantee for free: after a kill -9 of the main process its
workers and the server stay alive (each worker holds the server's liveness pipe, so the
server never sees its client go), so the workers would need a watch of their own all the same.

POSIX only (``os.fork``), and only safe before the calling process has started threads
(e.g. before JAX is imported). The further workers run ``after_fork(parent_pid)`` first,
with the first worker's pid: the command line makes each worker die with its parent, so a
chain main → first worker → further workers ends as a whole however the main process ends.
"""

from __future__ import annotations

import itertools
import os
import pickle
import signal
import sys
import threading
import traceback
from collections import deque
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures import wait as _wait
from concurrent.futures.process import BrokenProcessPool

__all__ = ["WarmForkPool"]


class WarmForkPool(Executor):
    """``workers`` processes: the first forked from this one, running
    ``initializer(*initargs)``; each further one forked from the first once that has
    returned, running ``after_fork(first_worker_pid)`` (module docstring)."""

    def __init__(self, workers: int, initializer: Callable | None = None,
                 initargs: tuple = (), after_fork: Callable[[int], object] | None = None):
        from multiprocessing import Pipe

        if workers < 1:
            raise ValueError(f"workers = {workers}; expected at least 1")
        pairs = [Pipe(duplex=True) for _ in range(workers)]  # (this end, the worker's end)
        for stream in (sys.stdout, sys.stderr):  # no buffered text printed twice
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        pid = os.fork()
        if pid == 0:  # the first worker: never returns into the caller's code
            code = 1
            try:
                for mine, _ in pairs:
                    mine.close()
                _first_worker([w for _, w in pairs], initializer, initargs, after_fork)
                code = 0
            except BaseException:  # noqa: BLE001 - a worker ends here whatever happens
                pass
            finally:
                os._exit(code)
        self._pid = pid
        for _, theirs in pairs:
            theirs.close()
        self._conns = [mine for mine, _ in pairs]
        self._lock = threading.Lock()
        self._ids = itertools.count()
        self._queue: deque = deque()          # (future, job bytes) not yet handed out
        self._idle: list[int] = []            # workers ready and without a job
        self._busy: dict[int, Future] = {}    # worker -> the future of its job
        self._ready: set[int] = set()
        self._stopped: set[int] = set()       # workers told to end
        self._broken: str | None = None
        self._closing = False
        self._reader = threading.Thread(target=self._read, name="wmrsim-pool-results",
                                        daemon=True)
        self._reader.start()

    # -- the calling process's side ------------------------------------------------------
    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Queue ``fn(*args, **kwargs)`` (pickled now: an argument that cannot be pickled
        raises here) for the next free worker; returns its future."""
        job = pickle.dumps((fn, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            if self._broken is not None:
                raise BrokenProcessPool(self._broken)
            if self._closing:
                raise RuntimeError("cannot schedule new futures after shutdown")
            fut: Future = Future()
            self._queue.append((fut, job))
            self._dispatch()
        return fut

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """No new jobs; ``cancel_futures``: cancel the queued ones. The workers end once the
        queue is empty (at once if one is still starting: it holds no job). ``wait``: return
        only when the running jobs are done and the first worker has ended (the further
        ones end with it)."""
        with self._lock:
            self._closing = True
            if cancel_futures:
                while self._queue:
                    self._queue.popleft()[0].cancel()
            self._dispatch()
            left = [f for f, _ in self._queue] + list(self._busy.values())
        if not wait:
            return
        _wait(left)
        with self._lock:
            starting = len(self._ready) < len(self._conns) and self._broken is None
        if starting:  # still in its initializer, with nothing to do: no need to wait for it
            try:
                os.kill(self._pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self._reader.join()
        try:
            os.waitpid(self._pid, 0)
        except ChildProcessError:
            pass

    def _dispatch(self) -> None:
        """Hand queued jobs to free workers; once closing with nothing queued, tell free
        workers to end. Called with the lock held."""
        while self._queue and self._idle:
            fut, job = self._queue.popleft()
            if not fut.set_running_or_notify_cancel():
                continue  # cancelled while queued
            w = self._idle.pop(0)
            try:
                self._conns[w].send((next(self._ids), job))
            except (OSError, ValueError):
                self._break("a plot worker ended unexpectedly", fut)
                return
            self._busy[w] = fut
        if self._closing and not self._queue:
            self._stop(self._idle)
            self._idle.clear()

    def _stop(self, workers) -> None:
        """Tell ``workers`` to end once done with their job (if any). Lock held."""
        for w in workers:
            if w not in self._stopped:
                self._stopped.add(w)
                try:
                    self._conns[w].send(None)
                except (OSError, ValueError):
                    pass

    def _break(self, why: str, *running: Future) -> None:
        """A worker is gone: fail ``running``, the busy and the queued jobs. Lock held."""
        if self._broken is None:
            self._broken = why
        failed = list(running) + list(self._busy.values())
        self._busy.clear()
        while self._queue:
            fut, _ = self._queue.popleft()
            if fut.set_running_or_notify_cancel():
                failed.append(fut)
        for fut in failed:
            if not fut.done():
                fut.set_exception(BrokenProcessPool(why))
        self._idle.clear()
        self._stop(range(len(self._conns)))  # the others end too, after their job

    def _read(self) -> None:
        """The results thread (:meth:`_read_all`); should it fail, the pool is broken rather
        than leaving futures that never complete."""
        try:
            self._read_all()
        except BaseException as e:
            with self._lock:
                self._break(f"the plot pool's results thread failed: {e!r}")
            raise

    def _read_all(self) -> None:
        """Workers' ``ready`` and results, and their ends (EOF), until every worker is gone."""
        from multiprocessing.connection import wait

        index = {c: i for i, c in enumerate(self._conns)}
        live = list(self._conns)
        while live:
            for conn in wait(live):
                w = index[conn]
                try:
                    msg = conn.recv()
                except (EOFError, OSError):
                    live.remove(conn)
                    conn.close()
                    with self._lock:
                        if w in self._busy or not self._closing:
                            self._break("a plot worker ended unexpectedly (killed, or it "
                                        "crashed)")
                        if w in self._idle:
                            self._idle.remove(w)
                    continue
                except Exception as e:  # noqa: BLE001 - a result that cannot be unpickled
                    msg = ("done", False, RuntimeError(f"a plot job's result could not be "
                                                       f"read: {e!r}"))
                done = None
                with self._lock:
                    if msg == ("ready",):
                        self._ready.add(w)
                    else:
                        done = self._busy.pop(w, None)
                    if self._broken is None:
                        self._idle.append(w)
                        self._dispatch()
                if done is not None:
                    _, ok, value = msg
                    if ok:
                        done.set_result(value)
                    else:
                        done.set_exception(value)


# -- the workers' side ---------------------------------------------------------------------
def _first_worker(conns, initializer, initargs, after_fork) -> None:
    """The first worker: initializer, then fork the others from here, then serve."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a worker just ends on SIGTERM
    if initializer is not None:
        initializer(*initargs)
    me, children = os.getpid(), []
    for i in range(1, len(conns)):
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                for j, c in enumerate(conns):
                    if j != i:
                        c.close()
                if after_fork is not None:
                    after_fork(me)
                _serve(conns[i])
                code = 0
            except BaseException:  # noqa: BLE001 - a worker ends here whatever happens
                pass
            finally:
                os._exit(code)
        children.append(pid)
        conns[i].close()
    try:
        _serve(conns[0])
    finally:
        for pid in children:  # told to end too (or gone): do not leave them as zombies
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass


def _serve(conn) -> None:
    """Say ready, then run jobs until told to end (None) or the pool's end is closed."""
    conn.send(("ready",))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        _, job = msg
        try:
            fn, args, kwargs = pickle.loads(job)
            out = ("done", True, fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - reported to the caller's future
            e.add_note("in the plot worker:\n" + "".join(traceback.format_exception(e)))
            out = ("done", False, e)
        try:
            conn.send(out)
        except (pickle.PicklingError, TypeError, AttributeError) as e:
            conn.send(("done", False, RuntimeError(f"a plot job's result or error could "
                                                   f"not be sent: {e!r}; {out[2]!r}")))
