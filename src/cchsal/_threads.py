"""Serial numba kernels run over tasks in Python threads (instead of ``parallel=True``).

A ``parallel=True`` kernel is lowered into one gufunc per ``prange`` loop, which is most
of a first run's compile time; a serial kernel compiled with ``nogil=True`` releases the
GIL, so a few Python threads run it in parallel just as fast. :func:`task_bounds` splits
``0:count`` into tasks, :func:`run_tasks` runs them on numba's thread count of threads,
each thread pulling the next task when it is done (so a thread slowed by other processes
does less of the work). A worker owns its slice of any per-worker array (private
histograms, side sums), so kernels never race; callers that add those up in integers get
the same result for any split and any number of threads.
"""

from __future__ import annotations

import contextvars
import itertools
import threading

import numba
import numpy as np

#: At least this many items per task, so that a task's start-up does not count.
MIN_TASK = 256
#: At most this many tasks per thread: enough to balance threads that other processes
#: slow down, few enough that the per-task overhead stays negligible.
TASKS_PER_THREAD = 16

#: The cancel event of the executor task this thread runs (None outside one). A signal
#: reaches only the main thread; a tile task running in another thread learns of it here,
#: and every :func:`run_tasks` under it stops at its next task.
_CANCEL = contextvars.ContextVar("cchsal_cancel", default=None)


def run_cancellable(cancel: threading.Event, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` with every :func:`run_tasks` under it stopped once ``cancel`` is set.

    For executors that run long tasks in threads of their own: when the driver is
    interrupted it sets ``cancel``, and the kernels of the running tasks stop at their
    next task and raise :class:`KeyboardInterrupt` instead of running to their end.
    """
    token = _CANCEL.set(cancel)
    try:
        return fn(*args, **kwargs)
    finally:
        _CANCEL.reset(token)


def task_bounds(count: int, min_task: int = MIN_TASK):
    """Split ``0:count`` into tasks for numba's thread count.

    Parameters
    ----------
    count : int
        Items to process, >= 0.
    min_task : int
        Fewest items per task.

    Returns
    -------
    bounds : (tasks + 1,) int64
        Task ``t`` covers ``bounds[t]:bounds[t + 1]``.
    workers : int
        Threads to run them on (at least 1, at most the number of tasks).
    """
    threads = max(1, numba.get_num_threads())
    tasks = max(1, min(count // max(1, min_task), TASKS_PER_THREAD * threads))
    return np.linspace(0, count, tasks + 1).astype(np.int64), min(threads, tasks)


def run_tasks(kernel, bounds, workers: int, arguments: tuple, per_worker: tuple = ()) -> None:
    """``kernel(start, stop, *[a[w] for a in per_worker], *arguments)`` for every task.

    Parameters
    ----------
    kernel : numba dispatcher
        Serial, ``nogil=True``; its first two arguments are the task's bounds.
    bounds, workers
        From :func:`task_bounds`.
    arguments : tuple
        Passed to every call.
    per_worker : tuple of arrays
        Each with a first axis of length >= ``workers``; worker ``w`` passes ``a[w]``.

    Raises
    ------
    Exception
        Whatever a kernel call raises, re-raised in the calling thread.
    KeyboardInterrupt
        Ctrl-C, or SIGTERM/SIGHUP under :func:`cchsal._signals.terminate_like_interrupt`,
        while the threads run: no thread starts another task, so the interrupt waits for
        the tasks under way only (1/16 of a thread's share), not for the whole pass.
    """
    tasks = len(bounds) - 1
    stop = threading.Event()
    cancel = _CANCEL.get()

    def stopped() -> bool:
        return stop.is_set() or (cancel is not None and cancel.is_set())

    def work(worker: int) -> None:
        own = tuple(a[worker] for a in per_worker)
        while not stopped():
            task = next(counter)
            if task >= tasks:
                return
            kernel(int(bounds[task]), int(bounds[task + 1]), *own, *arguments)

    def raise_if_cancelled() -> None:
        # the pass is incomplete: its caller must not go on with partial sums
        if cancel is not None and cancel.is_set():
            raise KeyboardInterrupt("cancelled by the driver's interrupt")

    counter = itertools.count()  # next() on it is atomic under the GIL
    if workers <= 1:
        work(0)
        raise_if_cancelled()
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(workers) as pool:
        try:
            for done in [pool.submit(work, w) for w in range(workers)]:
                done.result()
        except BaseException:  # the interrupt (or a kernel's error): the others stop too
            stop.set()
            raise
    raise_if_cancelled()
