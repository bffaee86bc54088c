"""Exact selection for the tiled engine: the global quantization range without sorting.

The ``"clipped"`` quantization needs two percentiles of the whole cloud's curvature;
:func:`exact_percentiles` finds them bit-identical to ``np.percentile`` by a streaming
radix selection, and :func:`cchsal.cch.quantize_with_bounds` bins any chunk with that global
range exactly as :func:`cchsal.cch.quantize` bins the whole array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cchsal._validate import positive_int
from cchsal.tiling.executors import SyncExecutor
from cchsal.tiling.sources import CHUNK_POINTS

#: Buckets per round of the exact selection, and the bucket size below which its values
#: are collected and selected in memory.
_SELECT_BUCKETS = 1 << 16
_SELECT_COLLECT = 1 << 20


def _numpy_linear_percentile(n, percentiles, order_statistic):
    """``np.percentile(a, percentiles)`` (method "linear") from order statistics of ``a``.

    ``order_statistic(rank)`` returns the value of rank ``rank`` (0-based) of ``a``. The
    arithmetic copies numpy's: ``q = p / 100``, virtual index ``(n - 1) q``, and its
    ``_lerp`` (``a + (b - a) t``, or ``b - (b - a)(1 - t)`` when ``t >= 0.5``).
    """
    q = np.true_divide(np.asarray(percentiles, dtype=np.float64), 100)
    virtual = (n - 1) * q
    out = []
    for index in virtual:
        if index >= n - 1:
            out.append(float(order_statistic(n - 1)))
            continue
        previous = np.floor(index)
        gamma = index - previous
        a = np.float64(order_statistic(int(previous)))
        b = np.float64(order_statistic(int(previous) + 1))
        diff = b - a
        value = b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma
        out.append(float(value))
    return out


def exact_percentiles(values, percentiles, *, chunk_size: int = CHUNK_POINTS) -> list:
    """Percentiles equal to ``np.percentile(values, percentiles)``, without sorting in memory.

    A streaming radix selection on the IEEE bits of the values, read in their order: each
    round counts the candidate interval of every wanted rank into 65,536 buckets and keeps
    the bucket that holds the rank; once a bucket holds at most about a million values
    they are collected and sorted. A round takes 16 bits off the 64-bit interval, so at
    most four passes follow the first, and memory stays one chunk plus the buckets.
    Inputs of at most a million values go straight to ``np.percentile``.

    Parameters
    ----------
    values : (n,) float
        An array or a ``numpy.memmap``; finite.
    percentiles : sequence of float
        In [0, 100].
    chunk_size : int
        Values per chunk of each pass.

    Returns
    -------
    list of float
        Bit-identical to ``np.percentile(values, percentiles)`` (method "linear"): the
        order statistics are exact and the interpolation repeats numpy's arithmetic.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.random.default_rng(0).standard_cauchy(10_000)
    >>> exact_percentiles(v, [1, 99]) == [float(x) for x in np.percentile(v, [1, 99])]
    True
    """
    if not isinstance(values, np.ndarray):
        values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.shape[0] == 0:
        raise ValueError(f"values must have shape (n,) with n >= 1; got {values.shape}")
    chunk_size = positive_int(chunk_size, "chunk_size")
    percentiles = np.asarray(percentiles, dtype=np.float64)
    if percentiles.ndim != 1 or not ((percentiles >= 0) & (percentiles <= 100)).all():
        raise ValueError(f"percentiles must be a sequence of numbers in [0, 100]; got {percentiles.tolist()}")
    n = int(values.shape[0])
    if n <= _SELECT_COLLECT:
        return [float(v) for v in np.percentile(np.asarray(values, dtype=np.float64), percentiles)]
    reader = ValueReader(array=values)
    ranges = chunk_ranges(n, chunk_size)
    extremes = [_select_minmax(reader, r) for r in ranges]
    lo, hi = min(e[0] for e in extremes), max(e[1] for e in extremes)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError("values must be finite")
    return percentiles_by_selection(reader, n, percentiles, lo, hi, ranges, SyncExecutor().map)


def chunk_ranges(n: int, chunk_size: int) -> list:
    """``[(start, stop), ...]``: consecutive chunks of ``chunk_size`` covering ``0..n``."""
    return [(s, min(n, s + chunk_size)) for s in range(0, n, chunk_size)]


@dataclass(frozen=True)
class ValueReader:
    """Per-point values for the selection tasks: an in-memory array or a .npy path (picklable)."""

    array: object = None
    path: str | None = None

    def block(self, start, stop):
        """Values ``start:stop`` as float64."""
        source = np.load(self.path, mmap_mode="r") if self.path is not None else self.array
        return np.asarray(source[start:stop], dtype=np.float64)


def percentiles_by_selection(reader, n, percentiles, lo, hi, ranges, run) -> list:
    """np.percentile of ``n`` values in [lo, hi] read through ``reader``, exactly.

    Parameters
    ----------
    reader : ValueReader
    n : int
        Number of values.
    percentiles : (p,) float
    lo, hi : float
        Minimum and maximum of the values.
    ranges : list of (int, int)
        The chunks to read (:func:`chunk_ranges`); one task each.
    run : callable
        ``run(fn, ranges, **kwargs)`` maps the counting tasks over the chunks (an
        executor's ``map``).

    Returns
    -------
    list of float
    """
    if n <= _SELECT_COLLECT:
        full = np.concatenate([reader.block(a, b) for a, b in ranges])
        return [float(v) for v in np.percentile(full, percentiles)]
    q = np.true_divide(np.asarray(percentiles, dtype=np.float64), 100)
    ranks = set()
    for index in (n - 1) * q:
        if index >= n - 1:
            ranks.add(n - 1)
        else:
            ranks.update((int(np.floor(index)), int(np.floor(index)) + 1))
    found = _select_ranks(reader, sorted(ranks), lo, hi, ranges, run)
    return _numpy_linear_percentile(n, percentiles, found.__getitem__)


def _select_minmax(reader, bounds):
    v = reader.block(*bounds)
    return float(v.min()), float(v.max())


_SIGN = np.uint64(1 << 63)


def _ordered_keys(values):
    """uint64 keys in the order of the float64 values (the IEEE bits, negatives flipped)."""
    bits = np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)
    return np.where(bits & _SIGN, ~bits, bits | _SIGN)


def _key_value(key):
    key = np.uint64(key)
    bits = key ^ _SIGN if key & _SIGN else ~key
    return float(np.array([bits], dtype=np.uint64).view(np.float64)[0])


def _select_count(bounds, reader, intervals):
    """Per interval ``(low key, shift, buckets)``: counts of ``(key - low) >> shift``."""
    keys = _ordered_keys(reader.block(*bounds))
    out = []
    for low, high, shift, buckets in intervals:
        inside = keys[(keys >= low) & (keys <= high)]
        out.append(np.bincount(((inside - low) >> shift).astype(np.int64), minlength=buckets))
    return out


def _select_collect(bounds, reader, intervals):
    keys = _ordered_keys(reader.block(*bounds))
    return [keys[(keys >= low) & (keys <= high)] for low, high in intervals]


def _select_ranks(reader, ranks, lo, hi, ranges, run):
    """Values of the given ranks (0-based), as a dict: a radix selection on the ordered keys.

    Each round splits every candidate key interval into at most ``_SELECT_BUCKETS``
    buckets of equal key width (a power of two) and keeps the bucket holding the rank, so
    a 64-bit interval is down to one key after ``ceil(64 / log2(buckets))`` rounds at the
    latest; buckets of at most ``_SELECT_COLLECT`` values are collected and sorted instead.
    """
    bucket_bits = max(1, int(_SELECT_BUCKETS).bit_length() - 1)
    low0 = int(_ordered_keys(np.array([lo]))[0])
    high0 = int(_ordered_keys(np.array([hi]))[0])
    state = {r: (low0, high0, 0) for r in ranks}  # key interval [low, high], values below it
    found = {}
    for _ in range(64):
        pending = {}
        for r, (low, high, below) in state.items():
            if r in found:
                continue
            if low == high:
                found[r] = _key_value(low)
            else:
                pending.setdefault((low, high, below), []).append(r)
        if not pending:
            return found
        intervals = []
        for low, high, below in pending:
            shift = max(0, (high - low).bit_length() - bucket_bits)
            intervals.append((np.uint64(low), np.uint64(high), np.uint64(shift), ((high - low) >> shift) + 1))
        counts = run(_select_count, ranges, reader=reader, intervals=intervals)
        collect = []
        for t, (low, high, below) in enumerate(pending):
            totals = np.sum([c[t] for c in counts], axis=0)
            cumulative = below + np.cumsum(totals)
            shift = int(intervals[t][2])
            for r in pending[(low, high, below)]:
                bucket = int(np.searchsorted(cumulative, r, side="right"))
                new_below = below if bucket == 0 else int(cumulative[bucket - 1])
                new_low = low + (bucket << shift)
                new_high = min(high, new_low + (1 << shift) - 1)
                state[r] = (new_low, new_high, new_below)
                if new_low != new_high and int(totals[bucket]) <= _SELECT_COLLECT:
                    collect.append(r)
        if collect:
            wanted = sorted({state[r][:2] for r in collect})
            gathered = run(
                _select_collect, ranges, reader=reader,
                intervals=[(np.uint64(a), np.uint64(b)) for a, b in wanted],
            )
            for w, interval in enumerate(wanted):
                pool = np.sort(np.concatenate([g[w] for g in gathered]))
                for r in collect:
                    if state[r][:2] == interval:
                        found[r] = _key_value(pool[r - state[r][2]])
    raise RuntimeError("exact percentile selection did not converge")  # pragma: no cover
