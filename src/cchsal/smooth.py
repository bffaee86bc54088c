"""Gaussian spreading of a per-point field over Euclidean balls (Lee et al.'s filter).

:func:`gaussian_smooth` replaces each value by its Gaussian-weighted mean over the closed
ball of ``cutoff x sigma``: ``G(v) = sum f(x) w / sum w``, ``w = exp(-|x - v|^2 / (2
sigma^2))``, ``v`` itself included. It is the filter Lee, Varshney and Jacobs (2005) apply
to mean curvature, applied here to a saliency field to turn isolated specks into regions
(benchmarks/log/saliency-default.md measures why). Like every kernel of cchsal it walks the one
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

from cchsal._validate import as_points, as_values, positive
from cchsal.ball_sums import gaussian_ball_sums
from cchsal.neighbors import RadiusGrid, build_grid

__all__ = ["SMOOTH_CUTOFF", "center_positions", "count_bound_of", "fixed_point_bits", "fixed_point_mean", "gaussian_smooth"]

#: Ball radius of :func:`gaussian_smooth` in units of sigma: the weight at 2 sigma is
#: exp(-2) = 0.135, so the ball keeps the bulk of the Gaussian at a quarter of the pairs
#: a 4-sigma ball would visit.
SMOOTH_CUTOFF = 2.0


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


def fixed_point_mean(own, num, den, value_bits: int, weight_bits: int) -> np.ndarray:
    """``(own + num 2^-s) / (1 + den 2^-t)``: a center's value at weight 1 and its ball's
    fixed-point Gaussian sums (``num`` at ``2^s``, ``den`` at ``2^t``), as one weighted mean.

    Evaluated as ``((own 2^s + num) / (1 + den 2^-t)) 2^-s``: the same bits (a power of two
    commutes with rounding), but the sum stays in the fixed point's range, so values near
    float64's largest give their mean instead of overflowing on the way.
    """
    scaled = np.ldexp(own, value_bits) + num.astype(np.float64)
    return np.ldexp(scaled / (1.0 + np.ldexp(den.astype(np.float64), -weight_bits)), -value_bits)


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
    polynomial = bool(float(cutoff) <= SMOOTH_CUTOFF and np.isfinite(neg_inv2))
    num, den = gaussian_ball_sums(grid, np.ldexp(sorted_values, value_bits), neg_inv2, math.ldexp(1.0, weight_bits),
                                  polynomial, positions, every_point=centers is None, radius=radius)  # fmt: skip
    smoothed = fixed_point_mean(sorted_values[positions], num, den, value_bits, weight_bits)
    out = np.empty(positions.shape[0], dtype=np.float64)
    out[rows] = smoothed
    return out
