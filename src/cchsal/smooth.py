"""Gaussian spreading of a per-point field over Euclidean balls (Lee et al.'s filter).

:func:`gaussian_smooth` replaces each value by its Gaussian-weighted mean over the closed
ball of ``cutoff x sigma``: ``G(v) = sum f(x) w / sum w``, ``w = exp(-|x - v|^2 / (2
sigma^2))``, ``v`` itself included. It is the filter Lee, Varshney and Jacobs (2005) apply
to mean curvature, applied here to a saliency field to turn isolated specks into regions
(docs/saliency-default.md measures why). Like every kernel of cchsal it walks the one
neighbor grid of :mod:`cchsal.neighbors`: time O(neighbor pairs), memory O(n), no pair
stored. The sums are fixed-point integers (:func:`fixed_point_bits`), exact in any order,
so each unordered pair is visited once and credited to both ends, and the result does not
depend on the number of threads, on ``centers=`` or on the tile a center falls in.

References
----------
C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM Transactions on Graphics 24(3)
(SIGGRAPH 2005), 659-666.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from cchsal._threads import run_tasks, task_bounds
from cchsal._validate import as_points, as_values, positive
from cchsal.neighbors import RadiusGrid, build_grid, candidate_ranges, forward_candidate_ranges

__all__ = ["SMOOTH_CUTOFF", "center_positions", "count_bound_of", "fixed_point_bits", "gaussian_smooth"]

#: Ball radius of :func:`gaussian_smooth` in units of sigma: the weight at 2 sigma is
#: exp(-2) = 0.135, so the ball keeps the bulk of the Gaussian at a quarter of the pairs
#: a 4-sigma ball would visit.
SMOOTH_CUTOFF = 2.0


#: exp(y) - 1 = y q(y) on [-1/4, 0] with q the degree-7 polynomial of these coefficients (a
#: near-minimax least-squares fit at 400 Chebyshev nodes, in long double, of the relative
#: error): exp(x) = (1 + y q(y)) ** 8 with y = x / 8 covers [-2, 0], every weight of a ball
#: of 2 sigma (SMOOTH_CUTOFF) within 1.9e-15 of the exact exp, relative (the Taylor
#: polynomial of degree 11 of 97e8fbe: 2.5e-15), and is exactly 1 at x = 0.
_EXP_FIT = (
    0.9999999999999641, 0.499999999995494, 0.16666666647128514, 0.04166666254411418,
    0.008333284978031685, 0.0013885568044851102, 0.00019708139840969685, 2.1896081218521734e-05,
)
#: The coefficients of x**k, k = 1..8, of 1 + y q(y): times 8**-k (exact, powers of two), so
#: that the polynomial is evaluated at x itself without the division.
(_E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8) = (c * 0.125 ** (k + 1) for k, c in enumerate(_EXP_FIT))


@intrinsic
def _fma(typing_context, a, b, c):
    # a * b + c rounded once (LLVM's llvm.fma: one vfmadd per lane): the same IEEE result in
    # a SIMD lane and in the scalar tail of a loop, so a pair's weight does not depend on
    # where a kernel computes it
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, arguments):
        double = ir.DoubleType()
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(double, [double, double, double]), "llvm.fma.f64"
        )
        return builder.call(function, arguments)

    return signature, codegen


@njit(cache=True, inline="always")
def _exp_small(x):
    # exp(x) for x in [-2, 0] without a call into libm, so that the loops below vectorize:
    # Horner in fused multiply-adds, 8 of them, then three squarings (the Taylor polynomial
    # of degree 11 in separate products and sums of 97e8fbe took 25 operations; the
    # smoothing walk is 0.71x at 300k points, one thread). Finite for any x <= 0 (+inf far
    # below -2, where the caller's ball test gives the weight 0 anyway)
    p = _E8
    p = _fma(p, x, _E7)
    p = _fma(p, x, _E6)
    p = _fma(p, x, _E5)
    p = _fma(p, x, _E4)
    p = _fma(p, x, _E3)
    p = _fma(p, x, _E2)
    p = _fma(p, x, _E1)
    p = _fma(p, x, 1.0)
    p = p * p
    p = p * p
    return p * p


#: Highest fixed-point exponent: 2**1000 and 2**-1000 are both normal doubles.
_MAX_BITS = 1000


def fixed_point_bits(value_bound, count_bound) -> int:
    """Exponent ``s`` such that ``count_bound`` terms of ``|x| <= value_bound``, each rounded to
    an integer multiple of ``2**-s``, sum without overflow in int64.

    The accumulation in integers is what makes a sum exact, so that it does not depend on
    the order of its terms: on the number of threads, on which end of a pair is visited
    first, or on the tile a center falls in. A term is off by at most ``2**-(s + 1)``.

    Parameters
    ----------
    value_bound : float
        Upper bound of ``|x|`` over the terms, >= 0.
    count_bound : int
        Upper bound of the number of terms in one sum, >= 1.

    Returns
    -------
    s : int
        ``count_bound * (value_bound * 2**s + 1) <= 2**62``; at most 1000.

    Raises
    ------
    ValueError
        A negative or non-finite ``value_bound``, or ``count_bound < 1``.

    Examples
    --------
    >>> fixed_point_bits(1.0, 1), fixed_point_bits(22.0, 10**6)
    (60, 36)
    """
    value_bound = float(value_bound)
    if not (np.isfinite(value_bound) and value_bound >= 0.0):
        raise ValueError(f"value_bound must be a finite number >= 0; got {value_bound!r}")
    count_bound = int(count_bound)
    if count_bound < 1:
        raise ValueError(f"count_bound must be >= 1; got {count_bound}")
    if value_bound == 0.0:
        return _MAX_BITS
    # value_bound < 2**exponent and count_bound <= 2**count_bits, so each rounded term is at
    # most 2**(61 - count_bits) and count_bound of them at most 2**61
    exponent = math.frexp(value_bound)[1]
    count_bits = (count_bound - 1).bit_length()
    return min(_MAX_BITS, 61 - count_bits - exponent)


@njit(cache=True, inline="always")
def _weight(d2, neg_inv2, r2, polynomial):
    # ``polynomial`` (cutoff <= 2 and a finite -1 / (2 sigma^2)): every exponent inside the
    # ball is in [-2, 0], where _exp_small is exact to rounding; outside it the weight is 0
    # whatever the polynomial gives there (branch-free, so the loops vectorize). Else
    # numpy's exp, with d2 = 0 giving weight 1 even when sigma^2 underflows (neg_inv2 = -inf)
    if polynomial:
        w = _exp_small(d2 * neg_inv2)
    else:
        w = np.exp(d2 * neg_inv2 if d2 > 0.0 else 0.0)
    return w if d2 <= r2 else 0.0


#: Candidates per chunk of the two-step inner loop (the weight buffer stays in L1).
_CHUNK = 512


@njit(cache=True)
def _smooth_both_ends(
    scaled, own_scaled, weight_scale, side_num, side_den, weights, lo_buf, hi_buf, n_ranges,
    xs, ys, zs, px, py, pz, r2, neg_inv2, polynomial,
):
    # One center against the points after it: each pair's fixed-point terms go to the
    # center (returned) and to the neighbor (side_num, side_den). Two steps per chunk: the
    # weights into a buffer, then the rounding and the sums (both loops vectorize). No
    # fastmath: every term is rounded from the same IEEE operations whichever end, lane or
    # walk computes it.
    num = 0
    den = 0
    for t in range(n_ranges):
        start = lo_buf[t]
        stop = hi_buf[t]
        while start < stop:
            m = min(stop - start, _CHUNK)
            x = xs[start:start + m]
            y = ys[start:start + m]
            z = zs[start:start + m]
            for q in range(m):
                dx = x[q] - px
                dy = y[q] - py
                dz = z[q] - pz
                weights[q] = _weight(dx * dx + dy * dy + dz * dz, neg_inv2, r2, polynomial)
            v = scaled[start:start + m]
            sn = side_num[start:start + m]
            sd = side_den[start:start + m]
            for q in range(m):
                w = weights[q]
                d = np.int64(np.rint(w * weight_scale))
                num += np.int64(np.rint(w * v[q]))
                den += d
                sn[q] += np.int64(np.rint(w * own_scaled))
                sd[q] += d
            start += m
    return num, den


@njit(cache=True)
def _smooth_one_end(
    scaled, weight_scale, weights, lo_buf, hi_buf, n_ranges, xs, ys, zs, px, py, pz, r2, neg_inv2, polynomial,
):
    # One center against its whole ball (``centers=``), in the same two steps per chunk
    num = 0
    den = 0
    for t in range(n_ranges):
        start = lo_buf[t]
        stop = hi_buf[t]
        while start < stop:
            m = min(stop - start, _CHUNK)
            x = xs[start:start + m]
            y = ys[start:start + m]
            z = zs[start:start + m]
            for q in range(m):
                dx = x[q] - px
                dy = y[q] - py
                dz = z[q] - pz
                weights[q] = _weight(dx * dx + dy * dy + dz * dz, neg_inv2, r2, polynomial)
            v = scaled[start:start + m]
            for q in range(m):
                w = weights[q]
                num += np.int64(np.rint(w * v[q]))
                den += np.int64(np.rint(w * weight_scale))
            start += m
    return num, den


@njit(cache=True, nogil=True)
def _smooth_kernel(
    start, stop, side_num, side_den, num, den, positions, forward, neg_inv2, radius, scaled, weight_scale,
    polynomial, xs, ys, zs, row_keys, row_start, dense_rows, origin_y, origin_z, cell, ny, nz, max_ranges,
):
    # Fixed-point sums over every neighbor but the center itself, for the centers at
    # positions[start:stop]: num = sum round(w x scaled[j]), den = sum round(w x
    # weight_scale). ``forward`` (positions = every sorted position): each unordered pair
    # once, credited to both ends, the far end's terms in this worker's side arrays; else
    # each center walks its whole ball and its own terms (w = 1) are taken out again.
    # Integer sums, so both give the same integers whatever the tasks and threads.
    own_den = np.int64(np.rint(weight_scale))
    r2 = radius * radius
    lo_buf = np.empty(max_ranges, dtype=np.int64)
    hi_buf = np.empty(max_ranges, dtype=np.int64)
    weights = np.empty(_CHUNK, dtype=np.float64)
    for c in range(start, stop):
        i = positions[c]
        px = xs[i]
        py = ys[i]
        pz = zs[i]
        if forward:
            n_ranges = forward_candidate_ranges(
                i, px, py, pz, radius, xs, ys, zs, row_keys, row_start, dense_rows,
                origin_y, origin_z, cell, ny, nz, lo_buf, hi_buf,
            )
            a, d = _smooth_both_ends(
                scaled, scaled[i], weight_scale, side_num, side_den, weights, lo_buf, hi_buf,
                n_ranges, xs, ys, zs, px, py, pz, r2, neg_inv2, polynomial,
            )
        else:
            n_ranges = candidate_ranges(
                px, py, pz, radius, xs, ys, zs, row_keys, row_start, dense_rows,
                origin_y, origin_z, cell, ny, nz, lo_buf, hi_buf,
            )
            a, d = _smooth_one_end(
                scaled, weight_scale, weights, lo_buf, hi_buf, n_ranges, xs, ys, zs, px, py, pz, r2, neg_inv2,
                polynomial,
            )
            a -= np.int64(np.rint(scaled[i]))
            d -= own_den
        num[c] = a
        den[c] = d
    return 0


def center_positions(grid: RadiusGrid, centers):
    """Sorted grid positions of the rows ``centers`` of the grid's points, and their order.

    Parameters
    ----------
    grid : RadiusGrid
    centers : (c,) int or None
        Rows of the points the grid was built from; None for all of them.

    Returns
    -------
    positions : (c,) int64
        Ascending positions in the grid's sorted order (the walk a kernel makes).
    rows : (c,) int64
        ``rows[t]`` is the index into ``centers`` (or the point row) of ``positions[t]``.

    Raises
    ------
    ValueError
        ``centers`` not 1-D, or rows outside ``[0, n)``.
    TypeError
        Non-integer ``centers``.
    """
    n = grid.n_points
    if centers is None:
        return np.arange(n, dtype=np.int64), grid.order
    rows = np.asarray(centers)
    if rows.ndim != 1:
        raise ValueError(f"centers must have shape (c,); got {rows.shape}")
    if rows.dtype.kind not in "iu":
        raise TypeError(f"centers must hold integer point rows; got dtype {rows.dtype}")
    if rows.size and (rows.min() < 0 or rows.max() >= n):
        raise ValueError(f"centers must lie in [0, {n}); got {rows.min()}..{rows.max()}")
    inverse = np.empty(n, dtype=np.int64)
    inverse[grid.order] = np.arange(n, dtype=np.int64)
    unsorted = inverse[rows.astype(np.int64)]
    order = np.argsort(unsorted, kind="stable")
    return np.ascontiguousarray(unsorted[order]), order


def count_bound_of(count_bound, n: int) -> int:
    """``count_bound`` checked against the ``n`` points a ball can hold at most (default ``n``)."""
    if count_bound is None:
        return max(1, n)
    if isinstance(count_bound, bool) or not isinstance(count_bound, (int, np.integer)):
        raise TypeError(f"count_bound must be an integer; got {count_bound!r}")
    if int(count_bound) < max(1, n):
        raise ValueError(f"count_bound must be at least the number of points ({n}); got {count_bound}")
    return int(count_bound)


def gaussian_smooth(
    points,
    values,
    sigma,
    *,
    cutoff: float = SMOOTH_CUTOFF,
    grid: RadiusGrid | None = None,
    centers=None,
    value_bound=None,
    count_bound=None,
):
    """Gaussian-weighted mean of ``values`` over the ball of ``cutoff x sigma`` around each point.

    Parameters
    ----------
    points : (n, 3) float
    values : (n,) float
        One finite value per point.
    sigma : float
        Gaussian standard deviation in model units, > 0.
    cutoff : float
        The ball radius is ``cutoff x sigma`` (closed ball, the point itself included);
        default :data:`SMOOTH_CUTOFF`.
    grid : RadiusGrid, optional
        A grid of ``points`` built for a radius of at least ``cutoff x sigma``, to reuse.
    centers : (c,) int, optional
        Smooth only at these rows of ``points`` (every point's value still enters the
        means): e.g. a tile's own points against the tile plus its halo. Each center's
        value is the one it gets with all centers.
    value_bound : float, optional
        Bound of ``|values|`` that sets the fixed-point resolution (Notes); default
        ``max |values|``. Must be at least that.
    count_bound : int, optional
        Bound of the number of points in a ball that sets the fixed-point resolution;
        default ``n``. Must be at least ``n``.

    Returns
    -------
    smoothed : (n,) float64, or (c,) with ``centers``
        In input order (the order of ``centers``). A constant field is returned unchanged
        (up to rounding), and every value lies between ``values.min()`` and
        ``values.max()`` (up to rounding).

    Raises
    ------
    ValueError
        Bad shapes, non-finite points or values, ``sigma <= 0``, ``cutoff <= 0``, a
        ``grid`` that is built for other points or a smaller radius, ``centers`` outside
        ``[0, n)``, or a ``value_bound`` / ``count_bound`` below the data's.
    TypeError
        Non-integer ``centers`` or ``count_bound``.

    Notes
    -----
    ``G_i = (f_i + A_i 2^-s) / (1 + D_i 2^-t)`` where ``A_i`` and ``D_i`` sum, over the
    other points of the ball, ``w f_j`` and ``w`` rounded to integers at the scales
    ``2^s = 2^fixed_point_bits(value_bound, count_bound)`` and
    ``2^t = 2^fixed_point_bits(1, count_bound)``: each term is off by at most half a unit
    (``2^-37`` for values up to 22 and a million points), and integer sums do not depend
    on the order of their terms. So each unordered pair is visited once and credited to
    both ends, and the result is the same bit for bit whatever the number of threads,
    with or without ``centers``, and on any subset of the points that holds every
    center's ball (a tile and its halo) when ``value_bound`` and ``count_bound`` are the
    whole cloud's.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    >>> gaussian_smooth(pts, [0.0, 1.0, 2.0], 1.0).round(3).tolist()
    [0.378, 0.622, 2.0]
    """
    points = as_points(points)
    n = points.shape[0]
    values = as_values(values, n, "values")
    sigma = positive(sigma, "sigma")
    radius = positive(cutoff, "cutoff") * sigma
    if grid is None:
        grid = build_grid(points, radius)
    elif grid.n_points != n:
        raise ValueError(f"grid holds {grid.n_points} points; points has {n}")
    elif grid.radius < radius:
        raise ValueError(f"grid was built for radius {grid.radius}; gaussian_smooth needs {radius}")
    largest = float(np.abs(values).max())
    if value_bound is None:
        value_bound = largest
    elif not float(value_bound) >= largest:
        raise ValueError(f"value_bound must be at least max |values| = {largest}; got {value_bound!r}")
    count_bound = count_bound_of(count_bound, n)
    value_bits = fixed_point_bits(value_bound, count_bound)
    weight_bits = fixed_point_bits(1.0, count_bound)
    # -1 / (2 sigma^2); -inf when sigma^2 underflows (each ball is then its own point)
    neg_inv2 = -0.5 / (sigma * sigma) if sigma * sigma > 0.0 else -np.inf
    positions, rows = center_positions(grid, centers)
    sorted_values = np.ascontiguousarray(values[grid.order])
    forward = centers is None
    c_n = positions.shape[0]
    num = np.empty(c_n, dtype=np.int64)
    den = np.empty(c_n, dtype=np.int64)
    bounds, workers = task_bounds(c_n)
    # the far ends' terms, one row per worker (forward walk only)
    side_num = np.zeros((workers, n if forward else 0), dtype=np.int64)
    side_den = np.zeros_like(side_num)
    arguments = (
        num, den, positions, forward, neg_inv2, radius, np.ldexp(sorted_values, value_bits),
        math.ldexp(1.0, weight_bits), bool(float(cutoff) <= SMOOTH_CUTOFF and np.isfinite(neg_inv2)), *grid.arrays(), grid.max_ranges(),
    )
    run_tasks(_smooth_kernel, bounds, workers, arguments, per_worker=(side_num, side_den))
    if forward:
        num += side_num.sum(axis=0)
        den += side_den.sum(axis=0)
    smoothed = (sorted_values[positions] + np.ldexp(num.astype(np.float64), -value_bits)) / (
        1.0 + np.ldexp(den.astype(np.float64), -weight_bits)
    )
    out = np.empty(positions.shape[0], dtype=np.float64)
    out[rows] = smoothed
    return out
