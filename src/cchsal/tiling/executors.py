"""Executors of the tiled engine: threads or a loop in this process, or a Dask cluster.

:class:`ThreadExecutor` runs ``n_workers`` tile tasks at once in threads of this process
(the local default, ``scheduler=None`` or ``"threads"``: nothing to start);
:class:`SyncExecutor` runs them one after the other here (``scheduler="sync"``);
:class:`DaskExecutor` maps them over a Dask cluster (a :func:`local_cluster` of
single-threaded worker processes for ``scheduler="processes"``, started in the background
by :class:`StartingExecutor`, or the user's) and sums the partial histograms in a tree.
Each task runs the numba kernels on ``cores // worker threads`` threads of its host
(:func:`set_threads`), so that workers and numba threads do not oversubscribe the cores.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import struct
import threading
import time

import numba
import numpy as np

import cchsal._optional as extras
from cchsal._threads import run_cancellable
from cchsal._validate import positive_int
from cchsal.cch import kept_counts, partial_histogram, self_histogram, self_saliency_sums
from cchsal.curvature import gaussian_curvature
from cchsal.errors import InputError
from cchsal.neighbors import build_grid, neighbor_counts
from cchsal.regional import cooccurrence_sum
from cchsal.smooth import gaussian_smooth
from cchsal.tiling.cross import cross_saliency_sums

#: Partial histograms summed per reduction task (each holds fan-in + 1 k x k arrays).
_REDUCE_FANIN = 4


def sum_arrays(*arrays) -> np.ndarray:
    """The int64 sum of the arrays (a fresh array; the reduction step of ``sum``)."""
    total = np.array(arrays[0], dtype=np.int64, copy=True)
    for a in arrays[1:]:
        total += a
    return total


def set_threads(threads) -> None:
    """Numba threads for this task: ``cores // worker threads on the host`` (see :class:`DaskExecutor`)."""
    if threads is None:
        return
    if isinstance(threads, dict):
        from distributed import get_worker

        threads = threads.get(get_worker().address, 1)
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))


class SyncExecutor:
    """Tasks in a loop in this process.

    An executor has ``map(fn, items, **kwargs)`` (results in order), ``sum(fn, items)``
    (the sum of the int64 arrays that ``fn`` returns), ``broadcast(value)`` (a handle
    that tasks receive in place of a large argument), ``close()``, ``n_workers`` and
    ``threads`` (numba threads per task: None, an int, or a dict worker address -> int).
    """

    n_workers = 1
    threads = None

    def map(self, fn, items, **kwargs):
        """``[fn(item, **kwargs) for item in items]``."""
        return [fn(item, **kwargs) for item in items]

    def sum(self, fn, items):
        """The sum of ``fn(item)`` over the items."""
        total = None
        for item in items:
            part = fn(item)
            total = part if total is None else sum_arrays(total, part)
        return total

    def broadcast(self, value):
        """``value`` itself (tasks run here)."""
        return value

    def close(self):
        """Nothing to release."""


class DaskExecutor:
    """Tasks on a Dask cluster; small results gathered, histograms summed in a tree.

    ``cancelled`` (a ``threading.Event``, for a local cluster started in the background):
    once set, the start ends as soon as the cluster exists, for :meth:`close` to close it.

    Raises
    ------
    ImportError
        Dask (the ``[dask]`` extra) is not installed.
    """

    def __init__(self, scheduler, n_workers, progress, *, cancelled=None):
        distributed = extras.require("distributed", "Tiled saliency on a Dask cluster")
        extras.require("dask", "Tiled saliency on a Dask cluster")
        self._progress = distributed.progress if progress else None
        self._cluster = None
        self._own_client = True
        self.startup = 0.0
        started = time.perf_counter()
        if isinstance(scheduler, distributed.Client):
            self.client = scheduler
            self._own_client = False
        elif isinstance(scheduler, str):
            check_scheduler(scheduler)
            try:
                self.client = distributed.Client(scheduler, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"scheduler {scheduler}: no Dask handshake ({exc})") from None
        else:
            self._cluster, self.client = local_cluster(n_workers, cancelled=cancelled)
            if cancelled is not None and cancelled.is_set():
                return  # the run was interrupted while the cluster started: only close() follows
        try:
            self.client.wait_for_workers(1)
            self.startup = time.perf_counter() - started
            self.threads = self._threads_by_worker()
            self.n_workers = len(self.threads)
        except BaseException:
            self.close()
            raise

    def _threads_by_worker(self):
        """Numba threads per worker: the host's cores over the task threads on that host."""
        workers = self.client.scheduler_info(n_workers=-1)["workers"] if _accepts_n_workers(self.client) else (
            self.client.scheduler_info()["workers"]
        )
        cores = self.client.run(_cores)
        per_host = {}
        for address, info in workers.items():
            per_host[info["host"]] = per_host.get(info["host"], 0) + int(info["nthreads"])
        return {
            address: max(1, int(cores.get(address, 1)) // max(1, per_host[info["host"]]))
            for address, info in workers.items()
        }

    def _wait(self, futures):
        if self._progress is not None:
            self._progress(futures)

    @contextlib.contextmanager
    def _cluster_faults(self):
        """A worker killed (out of memory, a node lost) or the scheduler gone: one clear error.

        Dask retries a task whose worker dies (``distributed.scheduler.allowed-failures``)
        and then raises ``KilledWorker``; a lost scheduler closes the comm. Either ends the
        run here with a message, and the caller's cleanup removes the partial output.
        """
        distributed = extras.require("distributed", "Tiled saliency on a Dask cluster")
        from distributed.comm.core import CommClosedError

        try:
            yield
        except distributed.KilledWorker as exc:
            raise InputError(
                f"the Dask cluster failed: workers died while computing a tile ({exc}); "
                "often memory: use more, smaller tiles (--tiles) or workers with more memory"
            ) from None
        except (CommClosedError, TimeoutError) as exc:
            raise InputError(f"the Dask cluster failed: lost the connection to the scheduler ({exc})") from None

    def map(self, fn, items, **kwargs):
        """``fn`` over the items on the cluster, results gathered in order."""
        with self._cluster_faults():
            futures = self.client.map(fn, items, pure=False, **kwargs)
            self._wait(futures)
            return self.client.gather(futures)

    def sum(self, fn, items):
        """The sum of ``fn(item)`` over the items, added in a tree of fan-in 4 on the cluster."""
        with self._cluster_faults():
            level = self.client.map(fn, items, pure=False)
            while len(level) > 1:
                level = [
                    self.client.submit(sum_arrays, *level[i : i + _REDUCE_FANIN], pure=False)
                    for i in range(0, len(level), _REDUCE_FANIN)
                ]
            self._wait(level)
            return level[0].result()

    def broadcast(self, value):
        """``value`` scattered to every worker once."""
        return self.client.scatter(value, broadcast=True)

    def close(self):
        """Close the client and the cluster that this executor started."""
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _cores():
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def local_cluster(n_workers=None, *, cancelled=None):
    """A ``LocalCluster`` for the tiles and its client: ``(cluster, client)``.

    One task thread per worker process (default: one worker per core), so that numba owns
    the threads of its worker. The numba kernels hold the GIL for as long as a tile
    takes, which starves a worker's heartbeat: the scheduler's time-out for silent workers
    is lifted, and the workers' statistical profiler (a sampling thread) is off.
    The workers load the numba kernels before the first task, unless ``cancelled`` (a
    ``threading.Event``) is set by then.
    """
    dask = extras.require("dask", "Tiled saliency on a Dask cluster")
    distributed = extras.require("distributed", "Tiled saliency on a Dask cluster")
    settings = {"distributed.scheduler.worker-ttl": None, "distributed.worker.profile.enabled": False}
    with dask.config.set(settings):
        cluster = distributed.LocalCluster(
            # ":0", not None: None still serves HTTP on port 8787, and a second cchsal run
            # (or any Dask cluster) on the machine makes that fail
            n_workers=n_workers or _cores(), threads_per_worker=1, processes=True, dashboard_address=":0",
            # the workers' own warnings and errors are shutdown chatter ("ended with
            # CancelledError", "Failed to communicate with scheduler during heartbeat" and its
            # traceback) when a run is interrupted; what goes wrong in a task reaches the
            # client as an error
            silence_logs=logging.CRITICAL,
        )
        try:
            client = distributed.Client(cluster)
        except BaseException:
            cluster.close()
            raise
    try:
        if cancelled is None or not cancelled.is_set():
            # load the cached numba kernels in every worker now, not in the first pass
            client.run(_warm_up)
    except BaseException:
        client.close()
        cluster.close()
        raise
    return cluster, client


def _warm_up():
    # every kernel a tile task runs, on a tiny cloud (its own histogram as the global one)
    points = np.random.default_rng(0).random((64, 3))
    grid = build_grid(points, 0.5)
    bins = np.zeros(64, dtype=np.int64)
    histogram = self_histogram(grid, bins, 1)
    self_saliency_sums(grid, bins, histogram)
    partial_histogram(points, bins, grid, bins, 1)
    cross_saliency_sums(points, bins, grid, bins, kept_counts(histogram))
    cooccurrence_sum(points, bins, np.ones((1, 1)), 0.5, mean=True, grid=grid, centers=np.arange(8))
    gaussian_smooth(points, np.ones(64), 0.25, grid=grid, centers=np.arange(8))
    gaussian_curvature(points)
    neighbor_counts(points, 0.5, grid=grid)


def _accepts_n_workers(client):
    import inspect

    return "n_workers" in inspect.signature(client.scheduler_info).parameters


#: Local worker processes allowed per core (more than one per core is already oversubscribed).
MAX_WORKERS_PER_CORE = 4

#: Seconds to connect to a scheduler address and to wait for its first message.
SCHEDULER_TIMEOUT = 5.0


def check_scheduler(address: str, *, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Check that ``address`` (``tcp://host:port``) answers like a Dask scheduler, quickly.

    Other schemes (``tls://``, ``ws://``, ``inproc://``) are left to Dask's own timeout.

    A Dask scheduler sends its handshake as soon as a connection opens: a frame header
    (total length, number of frames, both little-endian uint64) then a small msgpack
    message. Anything else — a closed port, an unroutable host, an HTTP server, which
    waits for a request, or a service that answers with other bytes (whose first 8 bytes
    Dask would take as a frame length and try to allocate) — is refused here within
    ``timeout`` seconds instead of hanging or failing deep inside Dask.

    Raises
    ------
    InputError
        Naming the address and what went wrong.
    """
    import socket

    if "://" in address and not address.startswith("tcp://"):
        return  # tls://, ws://, inproc://: no plain handshake to read; Client's own timeout applies
    match = re.fullmatch(r"(?:tcp://)?\[?([^\]\s/]+?)\]?:(\d{1,5})/?", address.strip())
    if match is None:
        raise InputError(f"scheduler {address}: expected an address like tcp://host:8786")
    host, port = match.group(1), int(match.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            connection.settimeout(timeout)
            header = b""
            while len(header) < 16:
                chunk = connection.recv(16 - len(header))
                if not chunk:
                    break
                header += chunk
    except TimeoutError:
        raise InputError(
            f"scheduler {address}: no Dask scheduler answered within {timeout:g} s "
            "(unreachable host, or a service that is not Dask)"
        ) from None
    except OSError as exc:
        raise InputError(f"scheduler {address}: cannot connect ({exc.strerror or exc})") from None
    if len(header) < 16:
        raise InputError(f"scheduler {address}: the peer closed the connection; it is not a Dask scheduler")
    total, frames = struct.unpack("<QQ", header)
    if not (0 < frames <= 64 and 0 < total < 1 << 20):
        raise InputError(f"scheduler {address}: the peer answered, but not with a Dask handshake")


#: The local schedulers: tasks in threads of this process (the default), or on a Dask
#: ``LocalCluster`` of worker processes started for the run.
LOCAL_SCHEDULERS = ("threads", "processes")


def make_executor(scheduler, n_workers, progress):
    """The executor for ``scheduler`` (see :func:`cchsal.tiling.tiled_cch`).

    Raises
    ------
    ValueError, TypeError
        A bad ``scheduler`` / ``n_workers`` combination.
    ImportError
        Dask missing when it is needed (``"processes"``, an address or a Client).
    """
    if scheduler == "sync":
        if n_workers not in (None, 1):
            raise ValueError(f"scheduler='sync' runs one task at a time; got n_workers={n_workers}")
        return SyncExecutor()
    if scheduler is None or scheduler == "threads":
        return ThreadExecutor(n_workers)
    if scheduler == "processes":
        if n_workers is not None:
            check_local_workers(n_workers)
        return DaskExecutor(None, n_workers, progress)
    if not isinstance(scheduler, str):
        distributed = extras.require("distributed", "Tiled saliency on a Dask cluster")
        if not isinstance(scheduler, distributed.Client):
            raise TypeError(
                "scheduler must be None, 'threads', 'processes', 'sync', a scheduler address such as "
                f"'tcp://host:8786' or a distributed.Client; got {type(scheduler).__name__}"
            )
    if n_workers is not None:
        positive_int(n_workers, "n_workers")
        raise ValueError("n_workers sizes the local cluster; with a scheduler the cluster has its own workers")
    return DaskExecutor(scheduler, n_workers, progress)


def check_local_workers(n_workers) -> int:
    """``n_workers`` for a local run (threads or a local cluster): an integer from 1 to
    :data:`MAX_WORKERS_PER_CORE` per core.

    Raises
    ------
    ValueError, TypeError
        Anything else.
    """
    n_workers = positive_int(n_workers, "n_workers")
    most = MAX_WORKERS_PER_CORE * _cores()
    if n_workers > most:
        raise ValueError(
            f"n_workers={n_workers} local workers on {_cores()} core(s): at most {most}; each worker "
            "computes whole tiles with every thread it has, so more processes only compete for the cores"
        )
    return n_workers


class StartingExecutor:
    """An executor being made: for ``scheduler="processes"`` a Dask ``LocalCluster`` started in
    a background thread; any other scheduler's executor (:func:`make_executor`) at once.

    A ``LocalCluster`` takes seconds to start (worker processes, imports, the numba cache);
    the driver scans and tiles the source meanwhile. Errors are raised by :meth:`get`.

    The driver waits for the start in short slices, so that a signal (Ctrl-C, SIGTERM) is
    handled at once (Python runs its handlers in the main thread, between bytecodes);
    :meth:`close` then lets the start skip what is left of it (the workers' warm-up) and
    closes what it made, so that no worker process outlives the run.

    Attributes
    ----------
    n_workers : int
        The workers the executor will have (known before it is up for a local cluster).
    """

    #: Seconds between the driver's checks while it waits for the start.
    POLL = 0.1

    def __init__(self, scheduler, n_workers, progress):
        self._executor = None
        self._error = None
        self._thread = None
        self._cancelled = threading.Event()
        if isinstance(scheduler, str) and scheduler == "processes":
            extras.require("distributed", "Tiled saliency on a Dask cluster")
            extras.require("dask", "Tiled saliency on a Dask cluster")
            if n_workers is not None:
                check_local_workers(n_workers)
            self.n_workers = int(n_workers or _cores())
            self._thread = threading.Thread(
                target=self._start, args=(n_workers, progress), name="cchsal-cluster-start", daemon=True
            )
            self._thread.start()
        else:
            self._executor = make_executor(scheduler, n_workers, progress)
            self.n_workers = self._executor.n_workers

    def _start(self, n_workers, progress):
        try:
            self._executor = DaskExecutor(None, n_workers, progress, cancelled=self._cancelled)
        except BaseException as exc:  # noqa: BLE001 -- raised again in the caller's thread by get()
            self._error = exc

    def _join(self):
        while self._thread.is_alive():
            self._thread.join(self.POLL)

    def get(self):
        """The executor, once it is up (raises what its start raised)."""
        if self._thread is not None:
            self._join()
        if self._error is not None:
            raise self._error
        return self._executor

    def close(self):
        """Close the executor; a start still running is cut short, waited for, and closed."""
        if self._thread is not None:
            self._cancelled.set()
            self._join()
        if self._executor is not None:
            self._executor.close()


class ThreadExecutor:
    """Tasks on a pool of threads in this process: a local run without worker processes.

    ``n_workers`` tasks run at once, each on ``cores // n_workers`` numba threads (numba's
    thread count is per thread); the kernels release the GIL. Nothing to start: no worker
    processes to spawn, import and warm up, nothing pickled; the tile files are the same.
    The driver waits for the tasks in short slices, so that a signal is handled at once;
    :meth:`close` cancels the tasks not started and waits for the running ones.

    Raises
    ------
    ValueError, TypeError
        ``n_workers`` not a positive integer, or more than :data:`MAX_WORKERS_PER_CORE`
        per core.
    """

    #: Seconds between the driver's checks while it waits for the tasks.
    POLL = 0.1

    def __init__(self, n_workers=None):
        from concurrent.futures import ThreadPoolExecutor

        self.n_workers = _cores() if n_workers is None else check_local_workers(n_workers)
        self.threads = max(1, _cores() // self.n_workers)
        self._pool = ThreadPoolExecutor(self.n_workers, thread_name_prefix="cchsal-tile")
        # set when the driver is interrupted or fails: the kernels of the running tasks
        # stop at their next task (cchsal._threads.run_cancellable) instead of running
        # a whole tile's pass to its end (minutes at 10^8 points) before close() returns
        self._cancel = threading.Event()

    def _submit(self, fn, *args, **kwargs):
        return self._pool.submit(run_cancellable, self._cancel, fn, *args, **kwargs)

    def _completed(self, futures):
        """Yield ``(position, result)`` of each task as it ends (a task's error raised at once).

        No reference to a task's future or result stays here once it is yielded: the
        caller decides how long a result lives.
        """
        from concurrent.futures import FIRST_EXCEPTION, wait

        pending = {future: position for position, future in enumerate(futures)}
        del futures
        try:
            while pending:
                done, _ = wait(pending, timeout=self.POLL, return_when=FIRST_EXCEPTION)
                for future in done:
                    if future.exception() is not None:
                        raise future.exception()
                while done:
                    future = done.pop()
                    item = (pending.pop(future), future.result())
                    future = None
                    yield item
                    item = None
        except BaseException:
            self._cancel.set()
            raise

    def map(self, fn, items, **kwargs):
        """``[fn(item, **kwargs) for item in items]``, ``n_workers`` at a time."""
        futures = [self._submit(fn, item, **kwargs) for item in items]
        results = [None] * len(futures)
        for position, result in self._completed(futures):
            results[position] = result
        return results

    def sum(self, fn, items):
        """The sum of ``fn(item)`` over the items (int64 arrays), added up as the tasks end.

        Each part is dropped once added: a tiled run's partial histograms are k x k int64
        (76 MB each at 10^8 points), and holding all of them (one per tile) cost gigabytes.
        The sum is exact in integers, so the order of the parts does not matter.
        """
        total = None
        for _, part in self._completed([self._submit(fn, item) for item in items]):
            if total is None:
                total = sum_arrays(part)
            else:
                total += part
            del part  # not held while the next task runs
        return total

    def broadcast(self, value):
        """``value`` itself (tasks run in this process)."""
        return value

    def close(self):
        """Cancel the tasks not started; stop the running ones at their next kernel task."""
        self._cancel.set()
        self._pool.shutdown(wait=True, cancel_futures=True)
