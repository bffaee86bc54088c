"""Fixed-point integer sums over the closed balls of a row grid: the one pair walk under the
exact regional CCH's information (:func:`cchsal.regional.cooccurrence_sum`) and the
Gaussian spread (:func:`cchsal.smooth.gaussian_smooth`).

Both sum, for every center, one integer term per neighbor in its ball: a fixed-point
table entry ``W[b_i, b_j]`` (and the count of the ball), or the rounded Gaussian weight
times a fixed-point value (and the rounded weight). The terms are integers, so a sum does
not depend on the order of its terms: each unordered pair is visited once by the forward
walk and credited to both ends, and the result is the same bit for bit whatever the
number of threads and the tile a center falls in. One kernel walks the pairs for both
sums (``gaussian`` picks the term), so that the walk, the chunking and the crediting of
the far end are written once; each caller keeps its own fixed point and its own
normalisation.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cchsal._threads import run_tasks, task_bounds
from cchsal.neighbors import RadiusGrid
from cchsal.walk import CHUNK, ball_chunks, chunk_buffers, fixed_point_round, forward_chunks, inside_chunk, point, weights_chunk

__all__ = ["gaussian_ball_sums", "table_ball_sums"]


@njit(cache=True, nogil=True)
def _forward_sums_kernel(
    start, stop, side_a, side_b, out_a, out_b, gaussian, table, transposed, symmetric, sorted_bins, neg_inv2, scaled,
    weight_scale, polynomial, radius, grid, max_chunks,
):
    # The sums over the closed ball of the grid's points at sorted positions start:stop, each
    # unordered pair once (the points after the center), credited to both ends (the far
    # end's terms in this worker's side arrays). Two steps per chunk: the 0/1s of the ball
    # test (walk.inside_chunk) or the Gaussian weights (walk.weights_chunk) into a buffer,
    # then the integer terms (both loops vectorize).
    # Table (gaussian False): a = sum of row[b_j] = W[b_i, b_j], b = the ball's size; the far
    # end gets column[b_j] = W[b_j, b_i]; the bins index the table unsigned (no
    # negative-index wraparound): 0.88x at 300k points, one thread.
    # Gaussian: a = sum round(w x scaled[j]), b = sum round(w x weight_scale); no fastmath,
    # so every term is rounded from the same IEEE operations whichever end, lane or walk
    # computes it.
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int64)
    weights = np.empty(CHUNK, dtype=np.float64)
    r2 = radius * radius
    for i in range(start, stop):
        px, py, pz = point(grid, i)
        own_bin = 0 if gaussian else sorted_bins[i]
        own_value = scaled[i] if gaussian else 0.0
        row = table[own_bin]
        column = transposed[own_bin]
        a = 0 if gaussian else row[own_bin]  # a table center is in its own closed ball
        b = 0 if gaussian else 1
        n_chunks = forward_chunks(grid, i, radius, lo_buf, hi_buf)
        if gaussian:
            for t in range(n_chunks):
                first, end = lo_buf[t], hi_buf[t]
                m = weights_chunk(grid, first, end, px, py, pz, r2, neg_inv2, polynomial, weights)
                v = scaled[first:end]
                sa = side_a[first:end]
                sb = side_b[first:end]
                for q in range(m):
                    e = fixed_point_round(weights[q] * weight_scale)
                    a += fixed_point_round(weights[q] * v[q])
                    b += e
                    sa[q] += fixed_point_round(weights[q] * own_value)
                    sb[q] += e
        else:
            for t in range(n_chunks):
                first, end = lo_buf[t], hi_buf[t]
                m = inside_chunk(grid, first, end, px, py, pz, r2, inside)
                sa = side_a[first:end]
                sb = side_b[first:end]
                for q in range(m):
                    b += inside[q]
                    sb[q] += inside[q]
                bins = sorted_bins[first:end]
                if symmetric:  # W[b_i, b_j] = W[b_j, b_i]: one gather
                    for q in range(m):
                        value = row[np.uint32(bins[q])] * inside[q]
                        a += value
                        sa[q] += value
                else:
                    for q in range(m):
                        a += row[np.uint32(bins[q])] * inside[q]
                        sa[q] += column[np.uint32(bins[q])] * inside[q]
        out_a[i] = a
        out_b[i] = b
    return 0


@njit(cache=True, nogil=True)
def _centers_sums_kernel(
    start, stop, out_a, out_b, positions, gaussian, table, sorted_bins, neg_inv2, scaled, weight_scale, polynomial,
    radius, grid, max_chunks,
):
    # The centers at positions[start:stop] (``centers=``), each against its whole ball,
    # chunk by chunk: the integers of the forward walk (a Gaussian center's own terms, w = 1,
    # taken out again: the forward walk has none; a table center's are its walk's own)
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int64)
    weights = np.empty(CHUNK, dtype=np.float64)
    r2 = radius * radius
    for c in range(start, stop):
        i = positions[c]
        px, py, pz = point(grid, i)
        own_bin = 0 if gaussian else sorted_bins[i]
        row = table[own_bin]
        a = -np.int64(np.rint(scaled[i])) if gaussian else 0
        b = -np.int64(np.rint(weight_scale)) if gaussian else 0
        n_chunks = ball_chunks(grid, px, py, pz, radius, lo_buf, hi_buf)
        if gaussian:
            for t in range(n_chunks):
                m = weights_chunk(grid, lo_buf[t], hi_buf[t], px, py, pz, r2, neg_inv2, polynomial, weights)
                v = scaled[lo_buf[t]:hi_buf[t]]
                for q in range(m):
                    a += fixed_point_round(weights[q] * v[q])
                    b += fixed_point_round(weights[q] * weight_scale)
        else:
            for t in range(n_chunks):
                m = inside_chunk(grid, lo_buf[t], hi_buf[t], px, py, pz, r2, inside)
                bins = sorted_bins[lo_buf[t]:hi_buf[t]]
                for q in range(m):
                    a += row[np.uint32(bins[q])] * inside[q]
                    b += inside[q]
        out_a[c] = a
        out_b[c] = b
    return 0


_NO_TABLE = np.zeros((1, 1), dtype=np.int64)
_NO_BINS = np.zeros(0, dtype=np.int32)
_NO_VALUES = np.zeros(0, dtype=np.float64)


def _ball_sums(grid: RadiusGrid, positions, every_point: bool, radius: float, term: tuple):
    # term: (gaussian, table, transposed, symmetric, sorted_bins, neg_inv2, scaled, weight_scale, polynomial)
    c_n = positions.shape[0]
    out_a = np.empty(c_n, dtype=np.int64)
    out_b = np.empty(c_n, dtype=np.int64)
    bounds, workers = task_bounds(c_n)
    walk = (radius, grid.kernel, grid.max_chunks())
    if every_point:
        # the far ends' shares, one row per worker
        side_a = np.zeros((workers, grid.n_points), dtype=np.int64)
        side_b = np.zeros_like(side_a)
        run_tasks(_forward_sums_kernel, bounds, workers, (out_a, out_b, *term, *walk), per_worker=(side_a, side_b))
        out_a += side_a.sum(axis=0)
        out_b += side_b.sum(axis=0)
    else:
        gaussian, table, _, _, sorted_bins, neg_inv2, scaled, weight_scale, polynomial = term
        arguments = (out_a, out_b, positions, gaussian, table, sorted_bins, neg_inv2, scaled, weight_scale, polynomial)
        run_tasks(_centers_sums_kernel, bounds, workers, (*arguments, *walk))
    return out_a, out_b


def table_ball_sums(grid: RadiusGrid, sorted_bins, fixed_table, positions, *, every_point: bool, radius: float):
    """Per center: the sum of ``fixed_table[b_i, b_j]`` over its closed ball (itself included), and the ball's size.

    Parameters
    ----------
    grid : RadiusGrid
        Built for a radius >= ``radius``.
    sorted_bins : (n,) int32
        The bins of the grid's points, in its sorted order, in ``[0, k)``.
    fixed_table : (k, k) int64
        The fixed-point table; its sums must fit int64 (the caller's fixed point).
    positions : (c,) int64
        Ascending sorted positions of the centers (:func:`cchsal.smooth.center_positions`).
    every_point : bool
        The centers are every point (``positions = arange(n)``): each pair is visited once.
    radius : float

    Returns
    -------
    sums, counts : (c,) int64
        In the order of ``positions``; the same integers whatever the threads.
    """
    fixed_table = np.ascontiguousarray(fixed_table, dtype=np.int64)
    transposed = np.ascontiguousarray(fixed_table.T)
    term = (False, fixed_table, transposed, bool(np.array_equal(fixed_table, transposed)),
            np.ascontiguousarray(sorted_bins, dtype=np.int32), 0.0, _NO_VALUES, 0.0, False)  # fmt: skip
    return _ball_sums(grid, positions, every_point, radius, term)


def gaussian_ball_sums(grid: RadiusGrid, sorted_scaled, neg_inv2: float, weight_scale: float, polynomial: bool,
                       positions, *, every_point: bool, radius: float):  # fmt: skip
    """Per center: ``sum round(w x scaled[j])`` and ``sum round(w x weight_scale)`` over its
    closed ball, itself left out, ``w = exp(-|p_i - p_j|^2 x -neg_inv2)`` (:func:`cchsal.walk.gaussian_weight`).

    Parameters
    ----------
    grid : RadiusGrid
        Built for a radius >= ``radius``.
    sorted_scaled : (n,) float64
        The fixed-point values (already times ``2^s``) in the grid's sorted order.
    neg_inv2 : float
        ``-1 / (2 sigma^2)`` (``-inf``: every ball is its own point).
    weight_scale : float
        ``2^t``, the weights' fixed point.
    polynomial : bool
        Every exponent in the ball lies in ``[-2, 0]`` (``radius <= 2 sigma``): the
        vectorizing exp of :mod:`cchsal.walk`.
    positions : (c,) int64
        Ascending sorted positions of the centers.
    every_point : bool
        The centers are every point: each pair is visited once.
    radius : float

    Returns
    -------
    num, den : (c,) int64
        In the order of ``positions``; the same integers whatever the threads.
    """
    term = (True, _NO_TABLE, _NO_TABLE, True, _NO_BINS, float(neg_inv2),
            np.ascontiguousarray(sorted_scaled, dtype=np.float64), float(weight_scale), bool(polynomial))  # fmt: skip
    return _ball_sums(grid, positions, every_point, radius, term)
