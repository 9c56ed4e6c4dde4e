"""SIGTERM and Ctrl-C honoured every time: a raise that cannot be lost.

The command line turns SIGTERM into an exception (:class:`Terminated`, a
:class:`KeyboardInterrupt`) so that a command unwinds as on Ctrl-C: plot jobs cancelled,
workers shut down, the unfinished output folder removed, the previous results kept. An
exception raised by a signal handler is delivered wherever the main thread happens to be, and
in a few places Python *drops* it: inside a garbage-collection callback (JAX registers one,
``_xla_gc_callback``), a ``__del__`` method or a weak-reference callback, Python prints
"Exception ignored in …" and carries on — a command that was told to stop would then finish
and exit 0.

So the handler (:func:`install`) does two things: it records the signal (:func:`pending`) and
raises. The record is cleared only by whoever catches the exception (:func:`clear`, the
command line at the top of the command). When the raise is dropped, the record stays, and

* :func:`checkpoint`, called at safe points of the work (before each scenario of a run, each
  chunk of a sweep, before a finished output folder is swapped in), raises it again there;
* ``sys.unraisablehook`` is wrapped so that a dropped :class:`Terminated` or
  :class:`KeyboardInterrupt` prints nothing (it is not lost: it is pending);
* the command line checks :func:`pending` once the command returns, and exits with
  128 + the signal's number even then (143 for SIGTERM, 130 for SIGINT).

Everything here is process-wide and only for the main thread (signal handlers run there);
:func:`install` returns a function that restores what it replaced.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

__all__ = ["Terminated", "install", "checkpoint", "pending", "clear"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that a command unwinds as on Ctrl-C (exit status
    128 + 15 = 143)."""


#: The number of the signal received and not yet handled by the command line, or None.
_pending: int | None = None


def pending() -> int | None:
    """The signal (its number: ``signal.SIGTERM`` or ``signal.SIGINT``) received since the
    last :func:`clear` — also when its exception was dropped on the way — or None."""
    return _pending


def clear() -> None:
    """Forget the pending signal (called by whoever handled its exception)."""
    global _pending
    _pending = None


def _exception(signum: int) -> BaseException:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def checkpoint() -> None:
    """A safe point: raise the pending signal's exception (:class:`Terminated` for SIGTERM,
    :class:`KeyboardInterrupt` for SIGINT) if one was received and its first raise was
    dropped (module docstring); else nothing. Cheap (one global read): call it between
    units of work, and before committing a result."""
    if _pending is not None:
        raise _exception(_pending)


def _on_signal(signum, frame):
    global _pending
    _pending = int(signum)
    raise _exception(signum)


def install(signals=(signal.SIGTERM, signal.SIGINT)) -> Callable[[], None]:
    """Handle ``signals`` as the module docstring says (record, then raise) and make a dropped
    :class:`KeyboardInterrupt` silent; returns a function restoring the previous handlers and
    hook. Does nothing (returns a no-op) outside the main thread, where Python allows no
    handler; a signal whose handler is ``SIG_IGN`` (e.g. SIGINT of a background job) stays
    ignored."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    clear()
    previous = {}
    for s in signals:
        old = signal.getsignal(s)
        if old is signal.SIG_IGN:
            continue
        previous[s] = signal.signal(s, _on_signal)
    hook = sys.unraisablehook

    def unraisable(u) -> None:
        if isinstance(u.exc_value, KeyboardInterrupt) and _pending is not None:
            return  # dropped on the way; still pending, raised again at the next checkpoint
        hook(u)

    sys.unraisablehook = unraisable

    def restore() -> None:
        for s, old in previous.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)
        if sys.unraisablehook is unraisable:
            sys.unraisablehook = hook

    return restore
