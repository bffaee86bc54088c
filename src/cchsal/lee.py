"""Mesh saliency of Lee, Varshney and Jacobs (2005), the paper's baseline [1].

Exactly docs/method.rst, section 'Lee mesh saliency':

* ``eps = 0.003 x`` bounding-box diagonal (:data:`cchsal.defaults.LEE_EPS_FRACTION`),
  scales ``sigma_s = s * eps`` for ``s`` in ``(2, 3, 4, 5, 6)``;
* Gaussian-weighted mean curvature ``G(v, sigma) = sum C(x) w / sum w`` over the points
  with ``|x - v| < 2 sigma`` (strict, ``v`` itself included), ``w = exp(-|x - v|^2 / (2 sigma^2))``;
* ``S_s(v) = |G(v, sigma_s) - G(v, 2 sigma_s)|``;
* non-linear suppression per scale: ``S_s`` min-max normalized to ``[0, 1]``, ``M = 1``,
  ``m`` the mean of ``S_s`` over the local maxima (``S_s(v) >=`` every ``S_s`` within
  distance ``sigma_s``, closed ball, ties within :data:`TIE_TOLERANCE`) other than the
  global-maximum vertex (the first by index if several share it), ``S_s <- S_s (M - m)^2``;
  a constant ``S_s`` contributes 0;
* saliency ``= sum_s S_s``.

Lee et al. work on mesh vertices with Euclidean balls, so nothing here needs faces: the
same code serves point clouds.

How it is computed. Every ball query goes through :mod:`cchsal.neighbors` (one grid,
built once for the largest radius ``4 sigma_max``; a smaller radius is passed to the same
grid). One traversal at radius ``4 sigma`` accumulates both Gaussian averages of a scale
(the ``2 sigma`` ball is a subset), and ``exp`` is evaluated once per pair and scale: the
inner weight is the fourth power of the outer one, ``exp(-d^2 / (2 sigma^2)) =
exp(-d^2 / (8 sigma^2))^4``. All scales share one traversal at the largest radius: the
neighbors of the largest ball are gathered once per center and compacted to each smaller
ball in turn (on the 60k-triangle bunny 2x faster than one traversal per scale, with one
grid or one grid per scale: benchmarks/log/table1.md). The local-maximum test is a second traversal
at ``sigma_max``. Time O(neighbor pairs within ``4 sigma``, summed over the scales),
memory O(n) per scale; no pair is stored.

References
----------
C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM Transactions on Graphics 24(3)
(SIGGRAPH 2005), 659-666.
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access (Lee's method is its baseline [1]).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numba import njit

from cchsal._threads import run_tasks, task_bounds
from cchsal._validate import as_points, as_values, bbox_diagonal, positive
from cchsal.defaults import LEE_EPS_FRACTION, LEE_SCALES
from cchsal.neighbors import RadiusGrid, build_grid, check_pairs
from cchsal.walk import ball_ranges, point, range_buffers, squared_distance

__all__ = ["lee_saliency", "lee_default_eps", "gaussian_difference", "local_maxima", "suppress", "TIE_TOLERANCE"]

#: Two values of a normalized map (range [0, 1]) closer than this are a tie in the
#: local-maximum test. Exact ties are common (coincident points, the two points of an
#: isolated pair, rows of a regular grid along a straight feature) and rounding, which
#: is near 1e-15 here, must not decide them; any real contrast is far larger.
TIE_TOLERANCE = 1e-12


# --------------------------------------------------------------------------- kernels


#: Taylor coefficients of exp about -1: exp(x) = sum_k e^-1 (x + 1)^k / k!. Degree 17 puts
#: the truncation error below 2e-16 on [-2, 0]; measured against numpy.exp: 6e-16 relative.
_EXP_COEFFICIENTS = tuple(math.exp(-1.0) / math.factorial(k) for k in range(18))
(_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13, _E14, _E15, _E16,
 _E17) = _EXP_COEFFICIENTS


@njit(cache=True, inline="always")
def _exp_unit(x):
    # exp(x) for x in [-2, 0] (every Gaussian weight here: |x - v| < 4 sigma at scale
    # 2 sigma). A polynomial, unlike a call into libm, vectorizes: the weighted sums below
    # run 4 lanes wide, 2.5x less CPU than numpy's exp per pair on the bunny.
    z = x + 1.0
    p = _E17
    p = p * z + _E16
    p = p * z + _E15
    p = p * z + _E14
    p = p * z + _E13
    p = p * z + _E12
    p = p * z + _E11
    p = p * z + _E10
    p = p * z + _E9
    p = p * z + _E8
    p = p * z + _E7
    p = p * z + _E6
    p = p * z + _E5
    p = p * z + _E4
    p = p * z + _E3
    p = p * z + _E2
    p = p * z + _E1
    p = p * z + _E0
    return p


@njit(cache=True, fastmath={"reassoc", "contract"})
def _weighted_sums(d2s, offsets, m, neg_inv8, inner2):
    # The four sums of one center at one scale over its m gathered neighbors (all inside
    # the outer ball). reassoc lets LLVM split the sums into vector lanes; each center is
    # still summed by one thread in a fixed order, so results do not depend on threads.
    num_out = 0.0
    den_out = 0.0
    num_in = 0.0
    den_in = 0.0
    for q in range(m):
        d2 = d2s[q]
        c = offsets[q]
        w_out = _exp_unit(d2 * neg_inv8)
        num_out += w_out * c
        den_out += w_out
        # exp(-d2 / (2 s^2)) == exp(-d2 / (8 s^2)) ** 4
        w_in = w_out * w_out
        w_in = w_in * w_in
        w_in = w_in if d2 < inner2 else 0.0
        num_in += w_in * c
        den_in += w_in
    return num_in, den_in, num_out, den_out


@njit(cache=True, nogil=True)
def _gaussian_difference_kernel(start, stop, out, sigmas, curvature, radius, grid, max_ranges):
    # Centers start:stop are the grid's own points in sorted order, so center s is
    # neighbor s and the output is in sorted order too. ``sigmas`` is sorted in decreasing
    # order: the neighbors of the largest outer ball are gathered once, then compacted to
    # each smaller ball in turn, so exp runs once per (pair, scale) that needs it. Each
    # center is summed in one fixed order, so the result does not depend on the tasks.
    n_scales = sigmas.shape[0]
    outer2 = np.empty(n_scales, dtype=np.float64)
    inner2 = np.empty(n_scales, dtype=np.float64)
    neg_inv8 = np.empty(n_scales, dtype=np.float64)
    for k in range(n_scales):
        # |x - v| < 2 sigma'  with sigma' = 2 sigma (outer) or sigma (inner)
        outer = 2.0 * (2.0 * sigmas[k])
        inner = 2.0 * sigmas[k]
        outer2[k] = outer * outer
        inner2[k] = inner * inner
        neg_inv8[k] = -1.0 / (2.0 * (2.0 * sigmas[k]) ** 2)
    lo_buf, hi_buf = range_buffers(max_ranges)
    capacity = 1024
    d2s = np.empty(capacity, dtype=np.float64)
    offsets = np.empty(capacity, dtype=np.float64)
    for i in range(start, stop):
        px, py, pz = point(grid, i)
        center_c = curvature[i]
        n_ranges = ball_ranges(grid, px, py, pz, radius, lo_buf, hi_buf)
        n_candidates = 0
        for t in range(n_ranges):
            n_candidates += hi_buf[t] - lo_buf[t]
        if n_candidates > capacity:
            capacity = 2 * n_candidates
            d2s = np.empty(capacity, dtype=np.float64)
            offsets = np.empty(capacity, dtype=np.float64)
        limit = outer2[0]
        m = 0
        for t in range(n_ranges):
            for j in range(lo_buf[t], hi_buf[t]):
                d2 = squared_distance(grid, j, px, py, pz)
                # branch-free append; G - C(v) is summed rather than G: the common
                # offset C(v) cancels in S exactly, so a constant C gives S = 0
                # exactly (not rounding noise that min-max normalization blows up)
                d2s[m] = d2
                offsets[m] = curvature[j] - center_c
                m += 1 if d2 < limit else 0
        for k in range(n_scales):
            if k > 0:
                limit = outer2[k]
                kept = 0
                for q in range(m):
                    d2 = d2s[q]
                    d2s[kept] = d2
                    offsets[kept] = offsets[q]
                    kept += 1 if d2 < limit else 0
                m = kept
            num_in, den_in, num_out, den_out = _weighted_sums(d2s, offsets, m, neg_inv8[k], inner2[k])
            # den_in >= 1: the center is in its own ball with weight 1
            out[k, i] = abs(num_in / den_in - num_out / den_out)


@njit(cache=True, nogil=True)
def _local_maxima_kernel(start, stop, is_max, sigmas, values, tolerance, radius, grid, max_ranges):
    # values[k, s] in sorted order; sigmas decreasing. A center stays a maximum of scale k
    # until a point within sigma_k (closed ball) exceeds it by more than the tolerance; the walk
    # over the neighbors stops as soon as it is no maximum at any scale.
    n_scales = sigmas.shape[0]
    reach2 = np.empty(n_scales, dtype=np.float64)
    for k in range(n_scales):
        reach2[k] = sigmas[k] * sigmas[k]
    lo_buf, hi_buf = range_buffers(max_ranges)
    alive = np.empty(n_scales, dtype=np.bool_)
    ceiling = np.empty(n_scales, dtype=np.float64)
    for i in range(start, stop):
        px, py, pz = point(grid, i)
        for k in range(n_scales):
            alive[k] = True
            ceiling[k] = values[k, i] + tolerance
        remaining = n_scales
        n_ranges = ball_ranges(grid, px, py, pz, radius, lo_buf, hi_buf)
        largest = reach2[0]
        t = 0
        while t < n_ranges and remaining > 0:
            j = lo_buf[t]
            end = hi_buf[t]
            while j < end and remaining > 0:
                d2 = squared_distance(grid, j, px, py, pz)
                if d2 <= largest:
                    for k in range(n_scales):
                        if d2 > reach2[k]:
                            break
                        if alive[k] and values[k, j] > ceiling[k]:
                            alive[k] = False
                            remaining -= 1
                j += 1
            t += 1
        for k in range(n_scales):
            is_max[k, i] = alive[k]


# --------------------------------------------------------------------------- checks


def _as_scales(scales) -> np.ndarray:
    if isinstance(scales, numbers.Real) and not isinstance(scales, bool):
        scales = (scales,)
    try:
        arr = np.asarray(scales, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"scales must be a sequence of positive numbers; got {type(scales).__name__}") from exc
    if arr.ndim != 1 or arr.shape[0] == 0:
        raise ValueError(f"scales must be a non-empty 1-D sequence of positive numbers; got shape {arr.shape}")
    if not (np.isfinite(arr).all() and (arr > 0).all()):
        raise ValueError(f"scales must be finite and > 0; got {arr.tolist()}")
    return arr


def _as_sigmas(sigmas) -> np.ndarray:
    arr = np.asarray(sigmas, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] == 0 or not (np.isfinite(arr).all() and (arr > 0).all()):
        raise ValueError(f"sigmas must be a non-empty 1-D sequence of finite numbers > 0; got {arr.tolist()}")
    return arr


def _check_grid(grid: RadiusGrid, n: int, needed: float):
    if not isinstance(grid, RadiusGrid):
        raise TypeError(f"grid must be a cchsal.neighbors.RadiusGrid; got {type(grid).__name__}")
    if grid.n_points != n:
        raise ValueError(f"grid holds {grid.n_points} points; expected the {n} points given")
    if grid.radius < needed:
        raise ValueError(f"grid was built for radius {grid.radius}; this needs radius >= {needed}")


# --------------------------------------------------------------------------- public API


def lee_default_eps(points) -> float:
    """Lee et al.'s ``eps``: 0.3 % of the bounding-box diagonal (docs/method.rst, section 'Lee mesh saliency').

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    eps : float
    """
    return LEE_EPS_FRACTION * bbox_diagonal(as_points(points))


def gaussian_difference(points, mean_curvature, sigmas, *, grid: RadiusGrid | None = None) -> np.ndarray:
    """Center-surround difference ``S(v) = |G(v, sigma) - G(v, 2 sigma)|`` for each sigma.

    Parameters
    ----------
    points : (n, 3) float
    mean_curvature : (n,) float
        Per-point mean curvature ``C``.
    sigmas : (m,) float
        Scales, > 0 (model units).
    grid : RadiusGrid, optional
        A grid of ``points`` built (:func:`cchsal.neighbors.build_grid`) for a radius of at
        least ``4 * max(sigmas)``, to reuse.

    Returns
    -------
    differences : (m, n) float64
        Row ``k`` is the difference at ``sigmas[k]``, in input order; non-negative.

    Notes
    -----
    ``G(v, sigma) = sum C(x) w / sum w`` over ``|x - v| < 2 sigma`` (strict, ``v`` included),
    ``w = exp(-|x - v|^2 / (2 sigma^2))``. Both averages of a scale come from one traversal
    at radius ``4 sigma``.
    """
    points = as_points(points)
    curvature = as_values(mean_curvature, points.shape[0], "mean_curvature")
    sigmas = _as_sigmas(sigmas)
    radius = 4.0 * float(sigmas.max())
    if grid is None:
        grid = build_grid(points, radius)
    else:
        _check_grid(grid, points.shape[0], radius)
    descending = np.argsort(-sigmas, kind="stable")
    sorted_out = np.empty((sigmas.shape[0], grid.n_points), dtype=np.float64)
    arguments = (sorted_out, np.ascontiguousarray(sigmas[descending]), np.ascontiguousarray(curvature[grid.order]),
                 radius, grid.kernel, grid.max_ranges())
    run_tasks(_gaussian_difference_kernel, *task_bounds(grid.n_points), arguments)
    out = np.empty((sigmas.shape[0], points.shape[0]), dtype=np.float64)
    out[np.ix_(descending, grid.order)] = sorted_out
    return out


def local_maxima(points, values, sigmas, *, tolerance: float = 0.0, grid: RadiusGrid | None = None) -> np.ndarray:
    """Which points are local maxima of ``values[k]`` within distance ``sigmas[k]``.

    Parameters
    ----------
    points : (n, 3) float
    values : (m, n) float
        One row of per-point values per scale.
    sigmas : (m,) float
        Neighborhood radius of each row, > 0.
    tolerance : float
        ``>= 0``; values closer than this count as equal (see :data:`TIE_TOLERANCE`).
    grid : RadiusGrid, optional
        A grid of ``points`` built for a radius of at least ``max(sigmas)``.

    Returns
    -------
    is_max : (m, n) bool
        ``values[k, i] + tolerance >= values[k, j]`` for every ``j`` with
        ``|x_i - x_j| <= sigmas[k]`` (closed ball: docs/method.rst, section 'Lee mesh saliency' says "within distance sigma").
        Ties are all maxima.
    """
    points = as_points(points)
    sigmas = _as_sigmas(sigmas)
    vals = np.asarray(values, dtype=np.float64)
    if vals.shape != (sigmas.shape[0], points.shape[0]):
        raise ValueError(f"values must have shape ({sigmas.shape[0]}, {points.shape[0]}); got {vals.shape}")
    if not np.isfinite(vals).all():
        raise ValueError(f"values has {int((~np.isfinite(vals)).sum())} NaN or infinite value(s)")
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real):
        raise TypeError(f"tolerance must be a number >= 0; got {type(tolerance).__name__}")
    tolerance = float(tolerance)
    if not (np.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance must be a finite number >= 0; got {tolerance}")
    radius = float(sigmas.max())
    if grid is None:
        grid = build_grid(points, radius)
    else:
        _check_grid(grid, points.shape[0], radius)
    descending = np.argsort(-sigmas, kind="stable")
    sorted_vals = np.ascontiguousarray(vals[np.ix_(descending, grid.order)])
    sorted_max = np.zeros(sorted_vals.shape, dtype=np.bool_)
    arguments = (sorted_max, np.ascontiguousarray(sigmas[descending]), sorted_vals, tolerance, radius, grid.kernel,
                 grid.max_ranges())
    run_tasks(_local_maxima_kernel, *task_bounds(grid.n_points), arguments)
    out = np.empty(vals.shape, dtype=np.bool_)
    out[np.ix_(descending, grid.order)] = sorted_max
    return out


def suppress(values, is_max) -> np.ndarray:
    """Lee et al.'s non-linear suppression of one scale's map.

    Parameters
    ----------
    values : (n,) float
        The raw map ``S_s`` (non-negative differences).
    is_max : (n,) bool
        Local maxima of the *normalized* map (normalization is monotone, so those of the
        raw map are the same except where rounding merges near-equal values).

    Returns
    -------
    suppressed : (n,) float64
        ``S (1 - m)^2`` with ``S`` min-max normalized to ``[0, 1]`` and ``m`` the mean of
        ``S`` over the local maxima except the global-maximum vertex.

    Notes
    -----
    A constant map normalizes to all zeros (there is no contrast to keep). If several
    vertices share the global maximum, only the first by index is left out of ``m``; the
    others count as local maxima with value 1, so two equal peaks cancel each other, as
    Lee et al. intend for a map without one dominant peak. ``m = 0`` when no other local
    maximum exists.
    """
    s = np.asarray(values, dtype=np.float64)
    mask = np.asarray(is_max, dtype=bool)
    if s.ndim != 1 or mask.shape != s.shape:
        raise ValueError(f"values and is_max must both have shape (n,); got {s.shape} and {mask.shape}")
    if s.size == 0:
        return np.zeros(0, dtype=np.float64)
    lo = float(s.min())
    hi = float(s.max())
    if not hi > lo:
        return np.zeros(s.shape[0], dtype=np.float64)
    normalized = (s - lo) / (hi - lo)
    others = mask.copy()
    others[int(np.argmax(normalized))] = False
    mean_others = float(normalized[others].mean()) if others.any() else 0.0
    return normalized * (1.0 - mean_others) ** 2


def lee_saliency(points, mean_curvature, *, eps=None, scales=LEE_SCALES) -> np.ndarray:
    """Mesh saliency of Lee et al. (2005) at every point.

    Parameters
    ----------
    points : (n, 3) float
        Mesh vertices or point cloud.
    mean_curvature : (n,) float
        Per-point mean curvature ``C`` (e.g. :func:`cchsal.curvature.mean_curvature`).
    eps : float, optional
        Base scale in model units; default 0.3 % of the bounding-box diagonal
        (:data:`cchsal.defaults.LEE_EPS_FRACTION`).
    scales : sequence of float
        Multipliers ``s`` of ``eps``, ``sigma_s = s * eps``; default ``(2, 3, 4, 5, 6)``.

    Returns
    -------
    saliency : (n,) float64
        ``sum_s S_s`` in input order, each suppressed ``S_s`` in ``[0, 1]``.

    Raises
    ------
    ValueError
        Bad shapes, non-finite values, ``eps <= 0``, empty or non-positive ``scales``, or
        all points equal with ``eps`` not given (the default ``eps`` would be 0).
    TypeError
        Non-numeric arguments.

    Notes
    -----
    docs/method.rst, section 'Lee mesh saliency', with the points it leaves open fixed as follows: the Gaussian balls are open
    (``|x - v| < 2 sigma``), the local-maximum ball is closed (``<= sigma``), a constant
    ``S_s`` contributes 0, and of several vertices sharing the global maximum only the
    first by index is left out of the mean of the local maxima (see :func:`suppress`).
    In the local-maximum test, normalized values within :data:`TIE_TOLERANCE` (1e-12) of
    each other are ties, so that rounding does not decide exact ties (coincident points,
    symmetric pairs, regular grids). ``S`` is summed as ``|(G(v, s) - C(v)) - (G(v, 2s) -
    C(v))|``, which is the same number but gives exactly 0 for a constant ``C``.
    The Gaussian weights use a degree-17 polynomial for ``exp`` on ``[-2, 0]``
    (6e-16 relative to ``numpy.exp``).
    Time O(neighbor pairs within ``4 sigma_s``, summed over the scales), memory O(n) per
    scale.

    References
    ----------
    C. H. Lee, A. Varshney, D. W. Jacobs, "Mesh saliency", ACM TOG 24(3), 2005.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> pts = rng.random((500, 3))
    >>> s = lee_saliency(pts, pts[:, 0] ** 2, eps=0.02)
    >>> s.shape, bool(s.min() >= 0.0)
    ((500,), True)
    """
    points = as_points(points)
    curvature = as_values(mean_curvature, points.shape[0], "mean_curvature")
    multipliers = _as_scales(scales)
    if eps is None:
        eps = LEE_EPS_FRACTION * bbox_diagonal(points)
        if eps == 0.0:
            raise ValueError(
                "all points are equal, so the default eps (0.3 % of the bounding-box diagonal) is 0; "
                "give eps explicitly"
            )
    eps = positive(eps, "eps")
    sigmas = multipliers * eps
    ball = 4.0 * float(sigmas.max())
    check_pairs(points, ball, "eps", label=f"eps {eps:.4g} (the largest scale's ball: 4 x {multipliers.max():g} x eps = {ball:.4g})")
    grid = build_grid(points, ball)
    differences = gaussian_difference(points, curvature, sigmas, grid=grid)
    # local maxima of the normalized maps: normalize first so that both tests see the
    # same values (rounding can merge near-equal raw values into a tie)
    normalized = np.zeros_like(differences)
    for k in range(sigmas.shape[0]):
        lo, hi = differences[k].min(), differences[k].max()
        if hi > lo:
            normalized[k] = (differences[k] - lo) / (hi - lo)
    is_max = local_maxima(points, normalized, sigmas, tolerance=TIE_TOLERANCE, grid=grid)
    saliency = np.zeros(points.shape[0], dtype=np.float64)
    for k in range(sigmas.shape[0]):
        saliency += suppress(normalized[k], is_max[k])
    return saliency
