"""SIGTERM and SIGHUP end a run the way Ctrl-C does: every cleanup runs, then the process exits.

Python turns SIGINT into ``KeyboardInterrupt``, so ``finally`` blocks and context managers
(atomic writes, tile folders, Dask clients) clean up; SIGTERM (``kill``, a batch scheduler's
time limit) and SIGHUP (a closed terminal) would kill the process on the spot and leave
``.NAME.<hex>.tmp`` files and tile folders behind. :func:`terminate_like_interrupt` installs
handlers that raise :class:`Terminated`, a ``KeyboardInterrupt``, so the same cleanup runs;
the CLI then exits with the conventional ``128 + signal number``.

A handler runs in the main thread at the next bytecode, wherever that is: inside a
garbage-collector callback (Dask's scheduler installs one) or a ``__del__``, Python can
only report the exception as "unraisable" and carries on. Such an interrupt is not lost:
the unraisable hook sends the signal again, to be handled once that code has returned.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

#: Signals handled: SIGINT as Python does (but quietly, see below), SIGTERM and SIGHUP like it.
HANDLED = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None
)

#: Loggers whose messages after an interrupt are only shutdown noise: Dask's nannies report
#: workers they kill, and asyncio reports the tasks the interrupt cancelled ("Task exception
#: was never retrieved") with tracebacks.
SHUTDOWN_NOISE = ("distributed", "asyncio", "tornado")


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when SIGTERM or SIGHUP arrives."""

    def __init__(self, signum: int):
        name = signal.Signals(signum).name
        super().__init__("interrupted (SIGINT)" if signum == signal.SIGINT else f"terminated by {name}")
        self.signum = signum


def _raise(signum, frame):
    import logging
    import sys

    for name in SHUTDOWN_NOISE:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    # Dask's atexit hook then closes a cluster the interrupt caught half-started, and fails
    # with "Exception ignored in atexit callback" and a traceback: nothing a user can act on
    sys.unraisablehook = _ignore
    raise Terminated(signum)


#: Seconds before an interrupt that Python could not raise is sent again.
REDELIVERY_DELAY = 0.02


def _ignore(unraisable):
    """After an interrupt: exceptions during interpreter shutdown are not reported; the
    interrupt itself, if swallowed, is sent again (from a timer thread, so that the handler
    runs after the callback or finalizer has returned, not in this hook)."""
    interrupt = unraisable.exc_value
    if isinstance(interrupt, Terminated) and signal.getsignal(interrupt.signum) is _raise:
        timer = threading.Timer(REDELIVERY_DELAY, _send_again, (interrupt.signum,))
        timer.daemon = True
        with contextlib.suppress(RuntimeError):  # no new threads at interpreter shutdown
            timer.start()


def _send_again(signum):
    if signal.getsignal(signum) is _raise:  # still inside terminate_like_interrupt
        os.kill(os.getpid(), signum)


@contextlib.contextmanager
def terminate_like_interrupt():
    """Within the block, SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in HANDLED}
    for s in HANDLED:
        signal.signal(s, _raise)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def exit_code(interrupt: KeyboardInterrupt) -> int:
    """The shell's convention: 128 + the signal number (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + getattr(interrupt, "signum", signal.SIGINT)
