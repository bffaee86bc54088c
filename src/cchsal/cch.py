"""Curvature co-occurrence histogram (CCH) saliency, Wei et al., section II.

Exactly docs/method.rst, section 'CCH saliency':

* bins ``k = round((N**2 / 2) ** (2 / (log10(N) + 1)))`` (:func:`bins_for`);
* quantization ``"uniform"`` over ``[gmin, gmax]`` (the paper's), or ``"clipped"``:
  uniform between two percentiles of the curvature, values outside in the end bins;
* ``H[m, n]`` counts ordered pairs ``(i, j)`` with ``|v_i - v_j| <= r`` (``i`` itself
  included), ``b_i = m``, ``b_j = n`` (eq. 1);
* ``P = H / sum(H)`` (eq. 2), ``T = 1 / count_nonzero(P)`` (eq. 4),
  ``Pbar = T - P`` where ``0 < P <= T``, else 0 (eq. 3);
* ``S_i = sum over j in B(i) of Pbar[b_i, b_j]`` (eq. 5).

The paper computes eqs. 1 and 5 over all N**2 pairs. Here both are two passes over the
neighbor pairs of :mod:`cchsal.neighbors`, never stored: O(neighbor pairs) time and
O(N + T k**2) memory for T threads. Each thread fills a private histogram that is summed
at the end, and S_i is formed from integer sums, so H is identical and S is
bit-identical whatever the number of threads. The kernels are serial and release the
GIL; :mod:`cchsal._threads` runs them over tasks in Python threads, which compiles in a
fraction of the time of ``parallel=True`` kernels (a first run's wait). When centers and neighbors are the same
cloud (:func:`cch_histogram`, :func:`cch_paper_saliency`) each unordered pair is visited once
and credited to both ends; :func:`partial_histogram` / :func:`partial_saliency` (tiles
against a halo) visit every ordered pair.

The kernel layer, on a :class:`cchsal.neighbors.RadiusGrid`, is what both
:func:`cch_paper_saliency` and the tiled engine (:mod:`cchsal.tiling`) run, so that the two
cannot drift apart:

* :func:`self_histogram` (eq. 1, self-join) and :func:`partial_histogram` (centers
  against other neighbor points);
* :func:`histogram_totals` (``sum(H)`` and ``nnz(H)``, all that eqs. 2-4 need);
* :func:`self_saliency_sums` and :func:`partial_saliency_sums`: the integer sums of eq. 5
  per point (kept count and H sum), which add up over disjoint neighbor sets;
* :func:`saliency_from_sums`: eq. 5 from those sums, rounded once.

References
----------
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit

from cchsal._deprecation import module_getattr
from cchsal._threads import run_tasks, task_bounds
from cchsal._validate import as_points, as_values, one_of, percentile_pair, positive_int
from cchsal.defaults import CLIP_PERCENTILES
from cchsal.neighbors import RadiusGrid, build_grid, check_radius, locality_order
# bins_for, check_bins and QUANTIZATIONS are defined in cchsal.settings and stay importable from here
from cchsal.settings import QUANTIZATIONS, CCHSettings, bins_for, cch_radius, check_bins, settings_or_options
from cchsal.walk import (
    ball_chunks, ball_ranges, chunk_buffers, forward_chunks, inside_chunk, point, range_buffers, squared_distance,
)

#: Below this many (center, neighbor) combinations the per-thread histograms are int32.
_INT32_PAIR_LIMIT = 2**31
#: Packed per-point sums (kept count low, hsum high) must stay below this bound in int64.
_PACK_LIMIT = 2.0**62


def default_radius(points) -> float:
    """The paper's ball radius: 4 % of the bounding-box diagonal (:func:`cchsal.settings.cch_radius`)."""
    return cch_radius(points)


def quantize(curvature, bins: int, *, quantization: str = "uniform", clip_percentiles=CLIP_PERCENTILES):
    """Bin index in ``[0, bins)`` of every curvature value.

    Parameters
    ----------
    curvature : (n,) float
        Finite values.
    bins : int
        Number of bins k.
    quantization : {"uniform", "clipped"}
        ``"uniform"`` (the paper's): ``b = min(floor((g - gmin) / (gmax - gmin) * k), k - 1)``,
        all points in bin 0 when ``gmax == gmin``. ``"clipped"``: the same between the
        ``clip_percentiles`` of ``curvature``, values outside clamped to the end bins.
    clip_percentiles : (2,) float
        Lower and upper percentile for ``"clipped"``, 0 <= lo < hi <= 100.

    Returns
    -------
    point_bins : (n,) int64

    Raises
    ------
    ValueError
        ``curvature`` not (n,) or not finite, ``bins`` < 1, an unknown ``quantization``,
        ``clip_percentiles`` not 0 <= lo < hi <= 100.
    TypeError
        ``bins`` not an integer.
    """
    g = np.asarray(curvature, dtype=np.float64)
    if g.ndim != 1:
        raise ValueError(f"curvature must have shape (n,); got {g.shape}")
    if not np.isfinite(g).all():
        raise ValueError(f"curvature has {int((~np.isfinite(g)).sum())} NaN or infinite value(s)")
    bins = positive_int(bins, "bins")
    one_of(quantization, "quantization", QUANTIZATIONS)
    if g.size == 0:
        return np.zeros(0, dtype=np.int64)
    if quantization == "uniform":
        lo, hi = float(g.min()), float(g.max())
    else:
        p_lo, p_hi = percentile_pair(clip_percentiles)
        lo, hi = (float(v) for v in np.percentile(g, [p_lo, p_hi]))
    return quantize_with_bounds(g, bins, lo, hi)


def quantize_with_bounds(curvature, bins: int, lo: float, hi: float) -> np.ndarray:
    """The bins of :func:`quantize` for a range ``[lo, hi]`` given (found elsewhere: the tiled
    engine's global minimum and maximum, or clip percentiles, of the whole cloud).

    ``b = clip(floor((g - lo) / (hi - lo) * k), 0, k - 1)``, all zeros when ``hi <= lo``:
    :func:`quantize` is this with the range of ``curvature`` itself, so a chunk of a cloud
    gets the bins the whole cloud gets.

    Parameters
    ----------
    curvature : (m,) float
    bins : int
    lo, hi : float

    Returns
    -------
    point_bins : (m,) int64
    """
    g = np.asarray(curvature, dtype=np.float64)
    lo, hi = float(lo), float(hi)
    if not hi > lo:
        return np.zeros(g.shape[0], dtype=np.int64)
    if not np.isfinite(hi - lo):
        # a range wider than float64's largest value (values near -1e308 and +1e308): the
        # same ratio of halves, which are exact there
        g, lo, hi = g * 0.5, lo * 0.5, hi * 0.5
    with np.errstate(over="ignore"):  # a value far outside [lo, hi] (clipped) goes to +-inf: an end bin
        scaled = np.floor((g - lo) / (hi - lo) * bins)
    return np.clip(scaled, 0, bins - 1).astype(np.int64)


@njit(cache=True)
def _count_into_row(row, inside, lo_buf, hi_buf, n_chunks, grid, px, py, pz, r2, nbins):
    # the second step of each chunk (cchsal.walk.inside_chunk): each 0/1 to the neighbor's bin
    for t in range(n_chunks):
        m = inside_chunk(grid, lo_buf[t], hi_buf[t], px, py, pz, r2, inside)
        b = nbins[lo_buf[t]:hi_buf[t]]
        for q in range(m):
            row[b[q]] += inside[q]


@njit(cache=True)
def _sum_both_ends(krow, side, inside, lo_buf, hi_buf, n_chunks, grid, px, py, pz, r2, nbins):
    # The pair's term goes to the center (returned sum) and to the neighbor (side[j]).
    # Two steps per chunk as in _count_into_row: N = 100k, one thread, 0.21 s with a
    # select in one loop, 0.13 s in two steps.
    s = 0
    for t in range(n_chunks):
        m = inside_chunk(grid, lo_buf[t], hi_buf[t], px, py, pz, r2, inside)
        b = nbins[lo_buf[t]:hi_buf[t]]
        sd = side[lo_buf[t]:hi_buf[t]]
        for q in range(m):
            v = krow[b[q]] * inside[q]
            s += v
            sd[q] += v
    return s


@njit(cache=True, nogil=True)
def _histogram_kernel(start, stop, h, cx, cy, cz, cbins, radius, grid, nbins, max_chunks):
    # centers start:stop against the grid, counted into the worker's own histogram h
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int32)
    for i in range(start, stop):
        n_chunks = ball_chunks(grid, cx[i], cy[i], cz[i], radius, lo_buf, hi_buf)
        _count_into_row(h[cbins[i]], inside, lo_buf, hi_buf, n_chunks, grid, cx[i], cy[i], cz[i], radius * radius,
                        nbins)


@njit(cache=True, nogil=True)
def _saliency_kernel(
    start, stop, side_kept, side_hsum, kept, hsum, cx, cy, cz, cbins, radius, kept_counts, grid, nbins, max_ranges,
):
    # Eq. 5 in integers: with P = H / total and T = 1 / nnz, every kept term is
    # T - H[b_i, b_j] / total, so S_i = kept_i / nnz - hsum_i / total where kept_i counts
    # the neighbors whose pair is kept and hsum_i sums their H. Integer sums are exact,
    # carry no latency chain, and leave one rounding for the end. With side arrays (not
    # empty: the pairs across a tile boundary, cchsal.tiling.cross) each term goes to the
    # grid point as well, in this worker's own rows (K is symmetric, as H is).
    both = side_kept.shape[0] > 0
    r2 = radius * radius
    lo_buf, hi_buf = range_buffers(max_ranges)
    for i in range(start, stop):
        krow = kept_counts[cbins[i]]
        c = 0
        s = 0
        for t in range(ball_ranges(grid, cx[i], cy[i], cz[i], radius, lo_buf, hi_buf)):
            for j in range(lo_buf[t], hi_buf[t]):
                v = krow[nbins[j]] if squared_distance(grid, j, cx[i], cy[i], cz[i]) <= r2 else 0
                e = 1 if v > 0 else 0
                s += v
                c += e
                if both:
                    side_kept[j] += e
                    side_hsum[j] += v
        kept[i] = c
        hsum[i] = s


@njit(cache=True, nogil=True)
def _self_histogram_kernel(start, stop, h, radius, grid, nbins, max_chunks):
    # Self-join: every unordered pair {i, j}, i < j in sorted order, once, credited to
    # U[b_i, b_j] of the worker's own histogram h only; the caller forms
    # H = U + U^T + diag(bin counts) over the workers' U.
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int32)
    for i in range(start, stop):
        px, py, pz = point(grid, i)
        n_chunks = forward_chunks(grid, i, radius, lo_buf, hi_buf)
        _count_into_row(h[nbins[i]], inside, lo_buf, hi_buf, n_chunks, grid, px, py, pz, radius * radius, nbins)


@njit(cache=True, nogil=True)
def _symmetric_sum(partial, workers, diagonal):
    # H = U + U^T + diag over the workers' upper-pair histograms U, in square tiles so
    # that the transposed reads stay in cache (numpy's U + U.T took 4x longer). Serial:
    # k x k work of milliseconds, where a parfor loop cost seconds of compile.
    k = partial.shape[1]
    tile = 64
    out = np.zeros((k, k), dtype=np.int64)
    for m0 in range(0, k, tile):
        m_stop = min(k, m0 + tile)
        for c0 in range(0, k, tile):
            c_stop = min(k, c0 + tile)
            for t in range(workers):
                for m in range(m0, m_stop):
                    for c in range(c0, c_stop):
                        out[m, c] += partial[t, m, c] + partial[t, c, m]
    for m in range(k):
        out[m, m] += diagonal[m]
    return out


@njit(cache=True, nogil=True)
def _self_saliency_kernel(start, stop, side, packed, radius, grid, nbins, max_chunks, packed_counts):
    # Self-join twin of _saliency_kernel: each unordered pair once. packed_counts holds
    # K * 2**shift + (K > 0) for the kept counts K (see _self_saliency_sums), so one
    # integer sum per point carries both hsum (high bits) and kept (low bits): one
    # accumulator and one store per candidate instead of two (measured 1.2x). K is
    # symmetric (H is), so the pair's term K[b_i, b_j] = K[b_j, b_i] goes to both ends:
    # to i in a register (packed[i], this task's own), to j in the worker's own side
    # array (no race; integer sums, so the result does not depend on the split).
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int64)
    for i in range(start, stop):
        krow = packed_counts[nbins[i]]
        px, py, pz = point(grid, i)
        n_chunks = forward_chunks(grid, i, radius, lo_buf, hi_buf)
        packed[i] = krow[nbins[i]] + _sum_both_ends(
            krow, side, inside, lo_buf, hi_buf, n_chunks, grid, px, py, pz, radius * radius, nbins
        )


# ------------------------------------------------------------------------------ kernel layer
#
# The steps of eqs. 1-5 as public functions on a RadiusGrid. cch_histogram, cch_paper_saliency
# and the tiled engine (cchsal.tiling) all call these, so "tiled == untiled" rests on one
# implementation of each step: the self-join histogram, the per-point integer sums of
# eq. 5 (with the choice between the packed and the general kernel), and their rounding.


def _as_histogram(histogram):
    h = np.asarray(histogram)
    if h.ndim != 2 or h.shape[0] != h.shape[1]:
        raise ValueError(f"histogram must be a square (k, k) array; got {h.shape}")
    if h.dtype.kind not in "iu":
        raise TypeError(f"histogram must hold integer counts; got dtype {h.dtype}")
    return np.ascontiguousarray(h, dtype=np.int64)


def self_histogram(grid: RadiusGrid, point_bins, bins: int) -> np.ndarray:
    """Eq. 1 for the grid's points against themselves: the H of :func:`cch_histogram`.

    Each unordered pair within ``grid.radius`` is visited once and credited to both ends;
    every point pairs with itself once.

    Parameters
    ----------
    grid : RadiusGrid
        The points (see :func:`cchsal.neighbors.build_grid`); its radius is the ball radius.
    point_bins : (n,) int
        Bin of every point, in the grid's input order, in ``[0, bins)``.
    bins : int
        Number of bins k.

    Returns
    -------
    H : (bins, bins) int64
        Symmetric; its sum is the number of ordered neighbor pairs, self pairs included.

    Raises
    ------
    ValueError
        ``point_bins`` of the wrong shape or outside ``[0, bins)``; ``bins < 1``.
    TypeError
        ``point_bins`` not integers.

    Examples
    --------
    >>> import numpy as np
    >>> from cchsal.neighbors import build_grid
    >>> grid = build_grid(np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]]), 1.5)
    >>> self_histogram(grid, np.array([0, 1, 1]), 2).tolist()
    [[1, 1], [1, 2]]
    """
    bins = positive_int(bins, "bins")
    sorted_bins = _as_bins(point_bins, grid.n_points, bins, "point_bins")[grid.order]
    return _self_histogram(grid, sorted_bins, bins)


def histogram_totals(histogram) -> tuple:
    """``(H.sum(), count_nonzero(H))``: the two integers eqs. 2-4 need from H.

    Parameters
    ----------
    histogram : (k, k) int

    Returns
    -------
    total, nnz : int

    Raises
    ------
    ValueError
        ``histogram`` not square, or empty (sum 0).
    TypeError
        ``histogram`` not integers.
    """
    total, nnz = _histogram_totals(_as_histogram(histogram))
    if total <= 0:
        raise ValueError("histogram is empty (its sum is 0): no neighbor pairs were counted")
    return int(total), int(nnz)


def self_saliency_sums(grid: RadiusGrid, point_bins, histogram, *, totals=None, halo: int = 0):
    """The integer sums of eq. 5 for the grid's points against themselves.

    With ``P = H / total`` and ``T = 1 / nnz``, every term that eq. 3 keeps is
    ``T - H[b_i, b_j] / total``, so ``S_i = kept_i / nnz - hsum_i / total``: ``kept_i``
    counts the neighbors ``j`` of ``i`` (``i`` included) with ``0 < H[b_i, b_j] <=
    total // nnz`` and ``hsum_i`` sums those ``H[b_i, b_j]``. Integer sums are exact, so
    the sums of disjoint neighbor sets (a tile's core and its halo) add up to the
    untiled ones; :func:`saliency_from_sums` rounds them once.

    Each unordered pair is visited once. When the bound below allows, the two sums travel
    packed in one int64 per point (the kept count in the low bits); a histogram with very
    few, very full bins runs the general kernel, which keeps them apart. Both give the
    same integers.

    Parameters
    ----------
    grid : RadiusGrid
    point_bins : (n,) int
        Bin of every point, in the grid's input order.
    histogram : (k, k) int
        The *global* H of eq. 1 (for a tile: the sum of all tiles' histograms).
    totals : (int, int), optional
        :func:`histogram_totals` ``(histogram)``, when the caller has it already.
    halo : int
        Neighbors per point that the caller will add to these sums from elsewhere (a
        tile's halo points); the packed kernel runs only when the sums stay exact with them.

    Returns
    -------
    kept : (n,) int64
    hsum : (n,) int64
        In the grid's input order.

    Raises
    ------
    ValueError
        A histogram that is not square or is empty; ``point_bins`` of the wrong shape or
        outside ``[0, k)``.
    TypeError
        Non-integer ``histogram`` or ``point_bins``.
    """
    histogram = _as_histogram(histogram)
    total, nnz = histogram_totals(histogram) if totals is None else (int(totals[0]), int(totals[1]))
    sorted_bins = _as_bins(point_bins, grid.n_points, histogram.shape[0], "point_bins")[grid.order]
    kept_sorted, hsum_sorted = _self_saliency_sums(grid, sorted_bins, histogram, total, nnz, halo)
    kept = np.empty_like(kept_sorted)
    hsum = np.empty_like(hsum_sorted)
    kept[grid.order] = kept_sorted
    hsum[grid.order] = hsum_sorted
    return kept, hsum


def saliency_from_sums(kept, hsum, total: int, nnz: int) -> np.ndarray:
    """Eq. 5 from its integer sums: ``S = kept / nnz - hsum / total``, rounded once.

    The numerator ``kept * total - hsum * nnz`` is formed in int64 where it fits (else in
    long double) and divided once by ``nnz * total``.

    Parameters
    ----------
    kept, hsum : (n,) int64
        From :func:`self_saliency_sums` / :func:`partial_saliency_sums`, summed over
        disjoint neighbor sets if need be.
    total, nnz : int
        :func:`histogram_totals` of the global H.

    Returns
    -------
    saliency : (n,) float64
    """
    return _combine(np.asarray(kept, dtype=np.int64), np.asarray(hsum, dtype=np.int64), int(total), int(nnz))


def _self_histogram(grid: RadiusGrid, sorted_bins, bins: int):
    """H of eq. 1 for the grid's points against themselves (each unordered pair once)."""
    n = grid.n_points
    small = n * n < _INT32_PAIR_LIMIT
    bounds, workers = task_bounds(n)
    # one private upper-pair histogram per worker; no count can exceed n * n, so when
    # that fits in int32 the private copies take half the memory
    partial = np.zeros((workers, bins, bins), dtype=np.int32 if small else np.int64)
    arguments = (grid.radius, grid.kernel, sorted_bins, grid.max_chunks())
    run_tasks(_self_histogram_kernel, bounds, workers, arguments, per_worker=(partial,))
    return _symmetric_sum(partial, workers, np.bincount(sorted_bins, minlength=bins))


def _histogram_totals(histogram):
    # NumPy, not a kernel: k x k work of milliseconds that is not worth a compile
    return int(histogram.sum()), int(np.count_nonzero(histogram))


@njit(cache=True, nogil=True)
def _pack_kept(histogram, limit, shift):
    # eq. 3's kept counts K (0 < H <= limit), packed as K * 2**shift + 1, else 0. A loop
    # rather than NumPy expressions: no k x k temporaries (k = 10**4: 800 MB each).
    k = histogram.shape[0]
    out = np.empty((k, k), dtype=np.int64)
    for m in range(k):
        for c in range(k):
            v = histogram[m, c]
            out[m, c] = (v << shift) + 1 if 0 < v <= limit else 0
    return out


def _self_saliency_sums(grid: RadiusGrid, sorted_bins, histogram, total, nnz, halo=0):
    """(kept, hsum) of eq. 5 for the grid's points against themselves, in sorted order.

    The per-point sums are packed: the kept count (< 2**shift, as a point has at most n
    neighbors) in the low bits, hsum (at most n times the largest kept count, which is
    at most ``total // nnz``) above. When ``(n + halo) * (total // nnz) * 2**shift`` could
    reach 2**62 (a histogram with very few, very full bins) the general kernel, which
    keeps the two sums apart, runs instead. The k x k steps here are numba loops rather
    than NumPy expressions: at small N (the bunny, k = 1478) their temporaries cost more
    than the pair loops (0.08 s against 0.01 s).
    """
    n = grid.n_points
    limit = total // nnz  # P <= T  <=>  H <= floor(total / nnz) for integers
    shift = int(n).bit_length()
    if float(n + halo) * float(limit) * 2.0**shift >= _PACK_LIMIT:
        kept, hsum, _, _ = _saliency_sums(grid.xs, grid.ys, grid.zs, sorted_bins, grid.radius, kept_counts(histogram),
                                          grid, sorted_bins)
        return kept, hsum
    packed_counts = _pack_kept(histogram, limit, shift)
    bounds, workers = task_bounds(n)
    packed = np.empty(n, dtype=np.int64)
    side = np.zeros((workers, n), dtype=np.int64)
    arguments = (packed, grid.radius, grid.kernel, sorted_bins, grid.max_chunks(), packed_counts)
    run_tasks(_self_saliency_kernel, bounds, workers, arguments, per_worker=(side,))
    sums = packed + side.sum(axis=0) if workers > 1 else packed + side[0]
    return sums & ((1 << shift) - 1), sums >> shift


def _saliency_sums(cx, cy, cz, cbins, radius, kept, grid, neighbor_bins, *, both_ends: bool = False):
    """(kept, hsum) of eq. 5 for centers (in locality order) against the grid's points,
    and with ``both_ends`` the same sums for the grid's points (in sorted order; else None)."""
    n = cx.shape[0]
    center_kept = np.empty(n, dtype=np.int64)
    center_hsum = np.empty(n, dtype=np.int64)
    bounds, workers = task_bounds(n)
    side_kept = np.zeros((workers, grid.n_points if both_ends else 0), dtype=np.int64)
    side_hsum = np.zeros_like(side_kept)
    arguments = (center_kept, center_hsum, cx, cy, cz, cbins, radius, np.ascontiguousarray(kept, dtype=np.int64),
                 grid.kernel, neighbor_bins, grid.max_ranges())
    run_tasks(_saliency_kernel, bounds, workers, arguments, per_worker=(side_kept, side_hsum))
    if not both_ends:
        return center_kept, center_hsum, None, None
    return center_kept, center_hsum, side_kept.sum(axis=0), side_hsum.sum(axis=0)


def kept_counts(histogram) -> np.ndarray:
    """Eq. 3's kept entries of H: ``H[m, n]`` where ``0 < P <= T``, else 0 (in integers).

    ``P <= T`` is ``H / sum(H) <= 1 / nnz(H)``, that is ``H <= sum(H) // nnz(H)`` for
    integers, decided without rounding.

    Parameters
    ----------
    histogram : (k, k) int

    Returns
    -------
    (k, k) int64

    Raises
    ------
    ValueError
        A histogram that is not square, or empty (its sum is 0).
    TypeError
        Not integers.
    """
    h = _as_histogram(histogram)
    total, nnz = histogram_totals(h)
    return np.ascontiguousarray(np.where((h > 0) & (h <= total // nnz), h, 0))


def _combine(kept, hsum, total, nnz):
    """S = kept / nnz - hsum / total with one rounding where int64 holds the numerator."""
    if kept.size == 0:
        return np.zeros(0, dtype=np.float64)
    if float(kept.max()) * total < 2.0**62 and float(hsum.max()) * nnz < 2.0**62:
        return (kept * total - hsum * nnz) / (float(nnz) * float(total))
    ld = np.longdouble
    return ((kept.astype(ld) * total - hsum.astype(ld) * nnz) / (ld(nnz) * ld(total))).astype(np.float64)


def _split(points):
    return (
        np.ascontiguousarray(points[:, 0]),
        np.ascontiguousarray(points[:, 1]),
        np.ascontiguousarray(points[:, 2]),
    )


def partial_histogram(centers, center_bins, grid: RadiusGrid, neighbor_bins, bins: int, *, radius=None):
    """Eq. 1 restricted to some centers: ``H[b_i, b_j]`` over ``i`` in centers, ``j`` in the grid.

    This is the tile-ready kernel: summing the partial histograms of disjoint sets of
    centers, each run against its points plus a halo of ``radius``, gives the full H.

    Parameters
    ----------
    centers : (c, 3) float
    center_bins : (c,) int
        Bin of each center, in ``[0, bins)``.
    grid : RadiusGrid
        Grid of the neighbor points (see :func:`cchsal.neighbors.build_grid`).
    neighbor_bins : (m,) int
        Bin of each neighbor point, in the grid's input order.
    bins : int
    radius : float, optional
        Defaults to the grid's radius.

    Returns
    -------
    H : (bins, bins) int64
    """
    centers = as_points(centers, "centers", min_count=0)
    radius = grid.radius if radius is None else check_radius(radius)
    cb = _as_bins(center_bins, centers.shape[0], bins, "center_bins")
    nb = _as_bins(neighbor_bins, grid.n_points, bins, "neighbor_bins")[grid.order]
    order = locality_order(grid, centers)
    cx, cy, cz = _split(centers[order])
    # One private histogram per thread. No count can exceed centers x neighbors, so when
    # that fits in int32 the private copies take half the memory (k = 10**4: 400 MB each).
    small = centers.shape[0] * grid.n_points < _INT32_PAIR_LIMIT
    bounds, workers = task_bounds(centers.shape[0])
    partial = np.zeros((workers, bins, bins), dtype=np.int32 if small else np.int64)
    arguments = (cx, cy, cz, cb[order], radius, grid.kernel, nb, grid.max_chunks())
    run_tasks(_histogram_kernel, bounds, workers, arguments, per_worker=(partial,))
    return partial.sum(axis=0, dtype=np.int64)


def partial_saliency_sums(centers, center_bins, grid: RadiusGrid, neighbor_bins, histogram, *, radius=None):
    """The integer sums of eq. 5 (see :func:`self_saliency_sums`) for some centers against
    the neighbor points of ``grid``, every ordered pair visited from its center.

    Parameters
    ----------
    centers : (c, 3) float
    center_bins : (c,) int
    grid : RadiusGrid
    neighbor_bins : (m,) int
        In the grid's input order.
    histogram : (k, k) int
        The *global* histogram H of eq. 1.
    radius : float, optional
        Defaults to the grid's radius.

    Returns
    -------
    kept : (c,) int64
    hsum : (c,) int64
        In the order of ``centers``.

    Raises
    ------
    ValueError
        Bad shapes, bins outside ``[0, k)``, an empty or non-square histogram, ``radius <= 0``.
    TypeError
        Non-integer bins or histogram.
    """
    kept, hsum, _, _ = _partial_sums(centers, center_bins, grid, neighbor_bins, histogram, radius)
    return kept, hsum


def _partial_sums(centers, center_bins, grid, neighbor_bins, histogram, radius):
    kept = kept_counts(histogram)
    total, nnz = histogram_totals(histogram)
    center_kept, center_hsum, _, _ = kept_saliency_sums(centers, center_bins, grid, neighbor_bins, kept, radius=radius)
    return center_kept, center_hsum, total, nnz


def kept_saliency_sums(centers, center_bins, grid: RadiusGrid, neighbor_bins, kept, *, radius=None,
                       both_ends: bool = False):
    """The integer sums of eq. 5 over the pairs from ``centers`` to the grid's points, given
    :func:`kept_counts` of the global H; with ``both_ends`` also for the grid's end of each pair.

    Each ordered pair (center, grid point) within the radius is visited once, from its
    center. ``both_ends`` credits its term to the grid point too: the pairs across a tile
    boundary, visited by one of the two tiles only (:mod:`cchsal.tiling.cross`).

    Parameters
    ----------
    centers, center_bins, grid, neighbor_bins, radius
        As in :func:`partial_saliency_sums`.
    kept : (k, k) int
        :func:`kept_counts` of the global H.
    both_ends : bool

    Returns
    -------
    center_kept, center_hsum : (c,) int64
        In the order of ``centers``.
    neighbor_kept, neighbor_hsum : (m,) int64 or None
        The same per grid point, in the grid's input order (None without ``both_ends``).

    Raises
    ------
    ValueError, TypeError
        Bad shapes, bins outside ``[0, k)``, a non-square ``kept``, ``radius <= 0``.
    """
    centers = as_points(centers, "centers", min_count=0)
    radius = grid.radius if radius is None else check_radius(radius)
    kept = _as_histogram(kept)
    k = kept.shape[0]
    cb = _as_bins(center_bins, centers.shape[0], k, "center_bins")
    nb = _as_bins(neighbor_bins, grid.n_points, k, "neighbor_bins")[grid.order]
    order = locality_order(grid, centers)
    cx, cy, cz = _split(centers[order])
    ck, ch, nk, nh = _saliency_sums(cx, cy, cz, cb[order], radius, kept, grid, nb, both_ends=both_ends)
    center_kept = np.empty_like(ck)
    center_hsum = np.empty_like(ch)
    center_kept[order] = ck
    center_hsum[order] = ch
    if not both_ends:
        return center_kept, center_hsum, None, None
    neighbor_kept = np.empty_like(nk)
    neighbor_hsum = np.empty_like(nh)
    neighbor_kept[grid.order] = nk
    neighbor_hsum[grid.order] = nh
    return center_kept, center_hsum, neighbor_kept, neighbor_hsum


def partial_saliency(centers, center_bins, grid: RadiusGrid, neighbor_bins, histogram, *, radius=None):
    """Eq. 5 for some centers against the neighbor points of ``grid``.

    Parameters
    ----------
    centers, center_bins, grid, neighbor_bins, radius
        As in :func:`partial_saliency_sums`.
    histogram : (k, k) int
        The *global* histogram H of eq. 1 (the sum of all tiles' partial histograms);
        eqs. 2–4 are applied to it here, exactly.

    Returns
    -------
    saliency : (c,) float64

    Raises
    ------
    ValueError, TypeError
        As :func:`partial_saliency_sums`.
    """
    kept, hsum, total, nnz = _partial_sums(centers, center_bins, grid, neighbor_bins, histogram, radius)
    return saliency_from_sums(kept, hsum, total, nnz)


def _as_bins(values, n, k, name):
    arr = np.asarray(values)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},); got {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer bin indices; got dtype {arr.dtype}")
    if n and (arr.min() < 0 or arr.max() >= k):
        raise ValueError(f"{name} must lie in [0, {k}); got {arr.min()}..{arr.max()}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def inverted_pmf(histogram) -> np.ndarray:
    """Eqs. 2–4: ``P = H / ΣH``, ``T = 1 / nnz(P)``, ``Pbar = T − P`` where ``0 < P <= T``.

    Parameters
    ----------
    histogram : (k, k) array
        A co-occurrence histogram with non-negative counts and a positive sum.

    Returns
    -------
    pbar : (k, k) float64

    Raises
    ------
    ValueError
        ``histogram`` not a square (k, k) array, or empty (its sum is 0).
    """
    h = np.asarray(histogram)
    if h.ndim != 2 or h.shape[0] != h.shape[1]:
        raise ValueError(f"histogram must be a square (k, k) array; got {h.shape}")
    total = h.sum()
    if not total > 0:
        raise ValueError("histogram is empty (its sum is 0): no neighbor pairs were counted")
    p = h / float(total)
    threshold = 1.0 / np.count_nonzero(p)
    return np.where((p > 0) & (p <= threshold), threshold - p, 0.0)


def _prepare(points, curvature, settings, radius, bins, quantization, clip_percentiles):
    points = as_points(points)
    curvature = as_values(curvature, points.shape[0], "curvature")
    settings = settings_or_options(settings, points, radius=radius, bins=bins, quantization=quantization,
                                   clip_percentiles=clip_percentiles, spread=None)  # fmt: skip
    point_bins = quantize(curvature, settings.bins, quantization=settings.quantization,
                          clip_percentiles=settings.clip_percentiles)  # fmt: skip
    return points, settings.radius, settings.bins, point_bins


def cch_histogram(
    points,
    curvature,
    *,
    radius=None,
    bins=None,
    quantization: str = "uniform",
    clip_percentiles=CLIP_PERCENTILES,
    settings: CCHSettings | None = None,
):
    """The curvature co-occurrence histogram H of eq. 1 and the bin of every point.

    Parameters
    ----------
    points : (n, 3) float
    curvature : (n,) float
        Gaussian curvature per point (see :func:`cchsal.curvature.gaussian_curvature`).
    radius : float, optional
        Ball radius r; default 4 % of the bounding-box diagonal.
    bins : int, optional
        Number of bins k; default :func:`bins_for` ``(n)``.
    quantization : {"uniform", "clipped"}
        See :func:`quantize`. ``"uniform"`` is the paper's.
    clip_percentiles : (2,) float
        Percentiles bounding the ``"clipped"`` quantization.
    settings : CCHSettings, optional
        All of the above at once, from :func:`cchsal.settings.resolve_cch_settings` (then
        leave them out).

    Returns
    -------
    histogram : (k, k) int64
        Symmetric; ``histogram.sum()`` is the number of ordered neighbor pairs, self
        pairs included.
    point_bins : (n,) int64

    Raises
    ------
    ValueError
        ``points`` not (n, 3) or not finite, ``curvature`` not one finite value per point,
        ``radius`` <= 0, ``bins`` < 1, an unknown ``quantization``, bad
        ``clip_percentiles``, or all points equal with ``radius`` not given (the default
        radius would be 0).
    TypeError
        Non-numeric arguments, ``bins`` not an integer.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    >>> h, b = cch_histogram(pts, [0.0, 1.0, 1.0], radius=1.5, bins=2)
    >>> h.tolist(), b.tolist()
    ([[1, 1], [1, 2]], [0, 1, 1])
    """
    points, radius, bins, point_bins = _prepare(points, curvature, settings, radius, bins, quantization, clip_percentiles)
    grid = build_grid(points, radius)
    # centers = neighbors: each unordered pair once (N = 100k bunny samples, one thread:
    # 0.16 s CPU against 0.33 s for partial_histogram)
    return self_histogram(grid, point_bins, bins), point_bins


def cch_paper_saliency(points, curvature, *, radius=None, bins=None, quantization: str = "uniform",
                       clip_percentiles=CLIP_PERCENTILES, settings: CCHSettings | None = None):  # fmt: skip
    """CCH saliency of every point (eqs. 1–5): method ``"cch-paper"``.

    Parameters
    ----------
    points, curvature, radius, bins, quantization, clip_percentiles, settings
        As in :func:`cch_histogram`: (n, 3) points, (n,) Gaussian curvature, the ball
        radius (default 4 % of the bounding-box diagonal), the bins (default
        :func:`bins_for` ``(n)``), the quantization and its percentiles, or all of those as
        one :class:`cchsal.settings.CCHSettings`.

    Returns
    -------
    saliency : (n,) float64
        Non-negative, in input order. Large where a point's curvature and its
        neighbors' form rare pairs.

    Raises
    ------
    ValueError, TypeError
        As :func:`cch_histogram`: bad points, curvature, radius, bins, quantization or
        clip percentiles; all points equal with ``radius`` not given.

    Notes
    -----
    Time O(neighbor pairs), memory O(n + T k²) for T threads; the result does not
    depend on the number of threads.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    >>> cch_paper_saliency(pts, [0.0, 1.0, 1.0], radius=1.5, bins=2).round(3).tolist()
    [0.1, 0.05, 0.0]
    """
    points, radius, bins, point_bins = _prepare(points, curvature, settings, radius, bins, quantization, clip_percentiles)
    grid = build_grid(points, radius)
    # centers = neighbors: each unordered pair once in both passes (N = 100k, one thread:
    # 0.42 s CPU against 0.67 s for partial_histogram + partial_saliency)
    histogram = self_histogram(grid, point_bins, bins)
    totals = histogram_totals(histogram)
    kept, hsum = self_saliency_sums(grid, point_bins, histogram, totals=totals)
    return saliency_from_sums(kept, hsum, *totals)


# cch_saliency was the paper's CCH before the regional CCH became method "cch": the name
# now says which method it computes (docs/design.md, "Names"); the old one warns.
__getattr__ = module_getattr(__name__, {"cch_saliency": f"{__name__}.cch_paper_saliency"})
