"""Regional CCH saliency: cchsal's default, measured against the paper's eqs. 3-5.

The paper (docs/method.rst, section 'CCH saliency') scores a point by ``S_i = sum_{j in B(i)} Pbar[b_i, b_j]`` with
``Pbar = T - P`` on the bin pairs rarer than ``T = 1 / nnz(P)`` and 0 elsewhere (eq. 3).
That zeroes every point whose pairs are all common (55 % of the bunny), and what remains
is speckled. :func:`regional_cch_saliency` keeps the paper's histogram (eqs. 1-2: the same
curvature, bins, radius and quantization) and changes the two steps after it:

1. **Information instead of the thresholded inverted PMF.** Each bin pair weighs its
   self-information ``W[m, n] = -log P[m, n]`` (:func:`pair_information`), and a point
   scores the *mean* over its ball, ``S_i = mean_{j in B(i)} W[b_i, b_j]``: the average
   rarity of its pairs. No pair is cut off, so there is no floor of exact zeros, and the
   mean does not grow with the local sampling density as the sum of eq. 5 does.
2. **Spread over the ball (Lee et al.'s Gaussian filter).** ``S`` is Gaussian-averaged
   (:func:`cchsal.smooth.gaussian_smooth`) with ``sigma = spread x r`` (default
   ``r / 2``, so the filter's ball is the CCH ball itself). Isolated specks, most of them
   noise, become regions.

benchmarks/log/saliency-default.md holds the measurements behind each choice (bump precision
under noise, stability under resampling and noise, share of zeros, renders, time) and the
candidates that lost. The paper's pipeline stays available unchanged:
``cchsal.saliency(..., method="cch-paper")`` is :func:`cchsal.cch.cch_paper_saliency`.

:func:`cooccurrence_sum` evaluates ``S_i = sum_{j in B(i)} W[b_i, b_j]`` (or the mean
over the ball) for any table ``W``; eq. 5 is the case ``W = Pbar``. It walks the one
neighbor grid of :mod:`cchsal.neighbors`: time O(neighbor pairs), memory O(n + k^2), no
pair stored. ``W`` is rounded once to a fixed point (:func:`cchsal.smooth.fixed_point_bits`:
``2^-37`` for ``-log P`` at a million points) and summed in integers, which are exact in
any order: so each unordered pair is visited once and credited to both ends, and the
result does not depend on the number of threads, on ``centers=``, or on the tile.
:func:`regional_cch_saliency` builds one row grid and runs the three walks on it (the
histogram, the ball means, the spread).

References
----------
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access.
C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM TOG 24(3), 2005 (the
Gaussian filter of the spread step).
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_points, as_values
from cchsal.ball_sums import table_ball_sums
from cchsal.ball_sampling import AUTO_NEIGHBORS, MAX_LEVEL, SampledBalls, check_neighbors, check_seed, point_levels
from cchsal.cch import quantize, self_histogram
from cchsal.defaults import CLIP_PERCENTILES, SPREAD_FRACTION
from cchsal.neighbors import RadiusGrid, build_grid, check_radius
from cchsal.settings import CCHSettings, settings_or_options
from cchsal.smooth import center_positions, count_bound_of, fixed_point_bits, gaussian_smooth

__all__ = ["cooccurrence_sum", "pair_information", "regional_cch_saliency", "sampled_regional_cch_saliency"]


def cooccurrence_sum(
    points,
    point_bins,
    table,
    radius,
    *,
    mean: bool = False,
    grid: RadiusGrid | None = None,
    centers=None,
    count_bound=None,
):
    """``S_i = sum_{j: |v_i - v_j| <= r} W[b_i, b_j]`` (or the mean over the ball) at every point.

    Parameters
    ----------
    points : (n, 3) float
    point_bins : (n,) int
        Bin of every point, in ``[0, k)``.
    table : (k, k) float
        The weight ``W[m, n]`` of a pair of bins. With ``W`` the inverted PMF of eq. 3
        (:func:`cchsal.cch.inverted_pmf`) and ``mean=False`` this is eq. 5.
    radius : float
        Ball radius r (closed ball, the point itself included), > 0.
    mean : bool
        Divide by the number of points in the ball.
    grid : RadiusGrid, optional
        A grid of ``points`` built for a radius of at least ``radius``, to reuse.
    centers : (c,) int, optional
        Evaluate only at these rows of ``points`` (every point stays a neighbor): e.g. a
        tile's own points against the tile plus its halo. Each center's value is the one
        it gets with all centers.
    count_bound : int, optional
        Bound of the number of points in a ball that sets the fixed-point resolution
        (Notes); default ``n``. Must be at least ``n``.

    Returns
    -------
    (n,) float64, or (c,) with ``centers``
        In input order (the order of ``centers``).

    Raises
    ------
    ValueError
        Bad shapes, non-finite points or table entries, bins outside ``[0, k)``,
        ``radius <= 0``, a ``grid`` built for other points or a smaller radius,
        ``centers`` outside ``[0, n)``, or ``count_bound < n``.
    TypeError
        Non-integer bins, centers or ``count_bound``.

    Notes
    -----
    The table is rounded once to integer multiples of ``2^-s``, ``s =``
    :func:`cchsal.smooth.fixed_point_bits` ``(max |W|, count_bound)`` (each entry off by
    at most ``2^-(s + 1)``: ``2^-37`` for ``-log P`` at a million points), and the sums are
    integers, exact whatever their order. So each unordered pair is visited once and
    credited to both ends, and the result is the same bit for bit whatever the number of
    threads, with or without ``centers``, and on any subset of the points that holds
    every center's ball (a tile and its halo) given the same ``table`` and
    ``count_bound``.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[0.0, 0, 0], [1, 0, 0], [5, 0, 0]])
    >>> cooccurrence_sum(pts, [0, 1, 1], [[1.0, 2.0], [2.0, 4.0]], 1.5).tolist()
    [3.0, 6.0, 4.0]
    """
    points = as_points(points)
    n = points.shape[0]
    table = np.ascontiguousarray(table, dtype=np.float64)
    if table.ndim != 2 or table.shape[0] != table.shape[1]:
        raise ValueError(f"table must be a square (k, k) array; got shape {table.shape}")
    if not np.isfinite(table).all():
        raise ValueError(f"table has {int((~np.isfinite(table)).sum())} NaN or infinite value(s)")
    bins = np.asarray(point_bins)
    if bins.shape != (n,):
        raise ValueError(f"point_bins must have shape ({n},); got {bins.shape}")
    if bins.dtype.kind not in "iu":
        raise TypeError(f"point_bins must hold integer bin indices; got dtype {bins.dtype}")
    k = table.shape[0]
    if bins.min() < 0 or bins.max() >= k:
        raise ValueError(f"point_bins must lie in [0, {k}); got {bins.min()}..{bins.max()}")
    radius = check_radius(radius)
    if grid is None:
        grid = build_grid(points, radius)
    elif grid.n_points != n:
        raise ValueError(f"grid holds {grid.n_points} points; points has {n}")
    elif grid.radius < radius:
        raise ValueError(f"grid was built for radius {grid.radius}; cannot serve radius {radius}")
    count_bound = count_bound_of(count_bound, n)
    bits = fixed_point_bits(float(np.abs(table).max()), count_bound)
    fixed = np.rint(np.ldexp(table, bits)).astype(np.int64)
    positions, rows = center_positions(grid, centers)
    sorted_bins = np.ascontiguousarray(bins[grid.order], dtype=np.int32)
    sums, counts = table_ball_sums(grid, sorted_bins, fixed, positions, every_point=centers is None, radius=radius)
    values = np.ldexp(sums.astype(np.float64), -bits)
    if mean:
        # every count >= 1: the center is in its own closed ball
        values /= counts
    out = np.empty(positions.shape[0], dtype=np.float64)
    out[rows] = values
    return out


def pair_information(histogram) -> np.ndarray:
    """Self-information of every bin pair: ``W = -log P`` with ``P = H / sum H`` (eq. 2).

    Parameters
    ----------
    histogram : (k, k) array
        A co-occurrence histogram (eq. 1) with non-negative counts and a positive sum.

    Returns
    -------
    information : (k, k) float64
        ``-log P[m, n]`` where ``H[m, n] > 0``, else 0 (a pair that never occurs is never
        looked up). Non-negative; 0 only for a pair that holds every count.

    Raises
    ------
    ValueError
        A non-square histogram, a negative count, or an empty one.

    Examples
    --------
    >>> pair_information([[2, 0], [0, 2]]).round(4).tolist()
    [[0.6931, 0.0], [0.0, 0.6931]]
    """
    h = np.asarray(histogram, dtype=np.float64)
    if h.ndim != 2 or h.shape[0] != h.shape[1]:
        raise ValueError(f"histogram must be a square (k, k) array; got shape {h.shape}")
    if (h < 0).any():
        raise ValueError(f"histogram must hold counts >= 0; got {int((h < 0).sum())} negative value(s)")
    total = h.sum()
    if not total > 0:
        raise ValueError("histogram is empty (its sum is 0): no neighbor pairs were counted")
    occupied = h > 0
    out = np.zeros_like(h)
    # log(total) - log(h): exact 0 for a pair that holds every count
    out[occupied] = np.log(total) - np.log(h[occupied])
    return out


def regional_cch_saliency(points, curvature, *, radius=None, bins=None, quantization: str = "uniform",
                          clip_percentiles=CLIP_PERCENTILES, spread: float = SPREAD_FRACTION,
                          settings: CCHSettings | None = None):  # fmt: skip
    """Regional CCH saliency: the mean self-information of a point's bin pairs, spread over its ball.

    Parameters
    ----------
    points, curvature, radius, bins, quantization, clip_percentiles
        As in :func:`cchsal.cch.cch_histogram` (the paper's defaults: r = 4 % of the
        bounding-box diagonal, :func:`cchsal.cch.bins_for` ``(n)`` bins, uniform bins).
    spread : float
        Gaussian spread ``sigma = spread x radius`` (>= 0; the filter's ball is
        ``2 sigma``). Default :data:`cchsal.defaults.SPREAD_FRACTION` (0.5: the filter's
        ball is the CCH ball). 0 skips the spread step.
    settings : CCHSettings, optional
        All of the above at once, from :func:`cchsal.settings.resolve_cch_settings` (then
        leave them out).

    Returns
    -------
    saliency : (n,) float64
        In input order, non-negative.

    Raises
    ------
    ValueError
        Anything :func:`cchsal.cch.cch_histogram` refuses (shapes, non-finite values,
        ``radius <= 0``, a default radius of 0), or ``spread < 0``.

    Notes
    -----
    ``H`` and the bins are those of :func:`cchsal.cch.cch_histogram` (eqs. 1-2), then
    ``W = -log P`` (:func:`pair_information`), ``S0_i = mean_{j in B(i)} W[b_i, b_j]``
    (:func:`cooccurrence_sum`) and ``S = G_sigma * S0`` (:func:`cchsal.smooth.gaussian_smooth`).
    Three walks over the unordered neighbor pairs within r, each pair once, on one row
    grid (a second grid only when ``spread > 0.5`` makes the spread's ball larger than r);
    memory O(n + k^2). The two sums after H are fixed-point integers (see
    :func:`cooccurrence_sum`), so S is the same bit for bit whatever the number of threads.

    Examples
    --------
    >>> from cchsal.synthetic import bumpy_sphere
    >>> from cchsal.curvature import gaussian_curvature
    >>> points, faces, on_bump = bumpy_sphere(subdivisions=4, rng=0)
    >>> s = regional_cch_saliency(points, gaussian_curvature(points, faces))
    >>> top = s.argsort()[-len(s) // 10:]
    >>> bool(on_bump[top].mean() > 0.9), bool(s.min() > 0)
    (True, True)
    """
    points = as_points(points)
    curvature = as_values(curvature, points.shape[0], "curvature")
    settings = settings_or_options(settings, points, radius=radius, bins=bins, quantization=quantization,
                                   clip_percentiles=clip_percentiles, spread=spread)  # fmt: skip
    if settings.spread is None:
        raise ValueError("settings.spread is None (the paper's CCH settings); the regional CCH needs a spread >= 0")
    radius, bins = settings.radius, settings.bins
    point_bins = quantize(curvature, bins, quantization=settings.quantization, clip_percentiles=settings.clip_percentiles)
    # one row grid for the three walks (the histogram of eq. 1, the ball means, the
    # spread) when the spread's ball fits in the CCH ball, as with the default spread
    grid = build_grid(points, radius)
    histogram = self_histogram(grid, point_bins, bins)
    information = cooccurrence_sum(points, point_bins, pair_information(histogram), radius, mean=True, grid=grid)
    if settings.spread == 0.0:
        return information
    spread_grid = grid if settings.spread_radius <= radius else None
    return gaussian_smooth(points, information, settings.sigma, grid=spread_grid)


def sampled_regional_cch_saliency(points, curvature, *, settings, neighbors: int = AUTO_NEIGHBORS, seed: int = 0,
                                  details: bool = False):
    """The regional CCH saliency on sampled balls (the module's definition, ``neighbors = M``).

    Parameters
    ----------
    points : (n, 3) float
    curvature : (n,) float
    settings : cchsal.settings.CCHSettings
        Radius, bins, quantization and spread (:func:`cchsal.settings.resolve_cch_settings`).
    neighbors : int
        M, >= 1: the spread reads at most M neighbors per ball, the histogram and the
        information at most ``ceil(M / 4)``.
    seed : int
        The levels' draw.
    details : bool
        Also return ``{"sampled_share": ...}``: the share of the points whose CCH ball or
        spread ball was sampled (level above 0); 0 means every ball was read whole, the
        exact regional CCH up to the last bits of ``-log P``.

    Returns
    -------
    (n,) float64
        In input order, non-negative; the same bits whatever the number of threads, and as
        :func:`cchsal.tiling.tiled_cch` with the same ``neighbors`` and ``seed``. With
        ``details``, the pair ``(saliency, dict)``.

    Raises
    ------
    ValueError, TypeError
        Bad shapes or values, ``neighbors < 1``, a bad ``seed``.
    """
    points = as_points(points)
    n = len(points)
    curvature = as_values(curvature, n, "curvature")
    neighbors = check_neighbors(neighbors)
    if isinstance(neighbors, str):
        raise ValueError(f"neighbors must be an integer >= 1 here; got {neighbors!r}")
    seed = check_seed(seed)
    if settings.spread is None:
        raise ValueError("settings.spread is None (the paper's CCH settings); the regional CCH needs a spread >= 0")
    index = np.arange(n, dtype=np.int64)
    sizes = np.bincount(point_levels(index, seed), minlength=MAX_LEVEL + 1)[::-1].cumsum()[::-1]
    balls = SampledBalls(points, index, settings.radius, settings.spread_radius, neighbors, sizes, seed=seed)
    point_bins = quantize(curvature, settings.bins, quantization=settings.quantization,
                          clip_percentiles=settings.clip_percentiles)  # fmt: skip
    u = balls.histogram(point_bins, settings.bins)
    information = balls.information(point_bins, pair_information(u + u.T))
    if settings.spread == 0.0:
        out, sampled = information, balls.levels > 0
    else:
        out = balls.spread(information, settings.sigma)
        sampled = (balls.levels > 0) | (balls.spread_levels > 0)
    if details:
        return out, {"sampled_share": float(sampled.mean()) if n else 0.0}
    return out
