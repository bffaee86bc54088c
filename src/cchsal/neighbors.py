"""Fixed-radius neighbor traversal: the one grid that every kernel in cchsal walks.

The CCH histogram (eq. 1), the CCH saliency (eq. 5), Lee's Gaussian averages and the
neighbor statistics all need, for each *center* point, every *neighbor* point in the
closed ball ``|c - q| <= r``. None of them needs the list of pairs, so nothing here stores
it: this module builds the grid (:func:`build_grid`), and a kernel asks the walk layer
(:mod:`cchsal.walk`) for a handful of contiguous index ranges that hold every neighbor of
one center (and a few non-neighbors), tests the exact distance and accumulates what it
needs. Memory stays O(N).

Layout. The neighbor points are binned into square *rows* of side ``h = r / 2`` in the
(y, z) plane and sorted by (row, x). For one center, the rows whose (y, z) square comes
within ``r`` of it are looked up, and inside each row the x-interval that the ball allows,
given the row's (y, z) distance, is found by binary search. The candidates a kernel then
visits are the points of those x-slabs: on a scanned surface about half of them are real
neighbors, and they are contiguous in memory, which is what makes the inner loop fast.

Centers and neighbors are separate arrays so that a tile of centers can be run against
its own points plus a halo of width ``r`` (the out-of-core path) with the same kernels.

The same grid also answers the one k-nearest question of the default pipeline, the
spacing of :func:`cchsal.curvature.auto_radius` (:func:`kth_nearest_distances`, cKDTree's
values to the bit; clouds of up to 20,000 points ask cKDTree itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from cchsal._threads import run_tasks, task_bounds
from cchsal._validate import MAX_COORDINATE, as_points, largest_extent, positive, positive_int
from cchsal.walk import CHUNK, SLACK, Grid, GridFields, ball_chunks, ball_ranges, chunk_buffers, inside_chunk, squared_distance
from cchsal.defaults import MAX_PAIRS

#: Rows per radius along y and z. 2 (h = r/2) measured fastest on bunny samples: 1 visits
#: ~1.6x more candidates, 3 spends more time on row lookups than it saves.
ROWS_PER_RADIUS = 2
#: Upper bound on rows per axis, so that row keys fit comfortably in int64 even when the
#: radius is tiny next to the cloud; coarser rows only add candidates, never lose any.
_MAX_ROWS_PER_AXIS = 1 << 20
#: Use a dense key -> row table when it costs at most this many entries per point.
_DENSE_TABLE_FACTOR = 4


@dataclass(frozen=True)
class RadiusGrid(GridFields):
    """Neighbor points sorted into (y, z) rows, walked by :mod:`cchsal.walk`.

    Attributes
    ----------
    radius : float
        The ball radius the grid was built for (a grid serves any radius <= this one).
    order : (m,) int64
        ``order[s]`` is the input index of the point at sorted position ``s``.
    kernel : cchsal.walk.Grid
        What the kernels read, as their one argument: the fields below, which the grid
        also gives as its own attributes (``grid.xs`` is ``grid.kernel.xs``).
    xs, ys, zs : (m,) float64
        Coordinates in sorted order (structure of arrays for contiguous loads).
    row_keys : (R,) int64
        Sorted keys ``iz * ny + iy`` of the non-empty rows.
    row_start : (R + 1,) int64
        Points of row ``t`` are at sorted positions ``row_start[t]:row_start[t + 1]``.
    dense_rows : (ny * nz,) int64 or (0,) int64
        Row index of every key (-1 for empty rows) when that table is small, else empty
        and the row is found by binary search in ``row_keys``.
    origin_y, origin_z, cell : float
        Row ``(iy, iz)`` covers ``[origin_y + iy*cell, origin_y + (iy+1)*cell)`` and the
        same in z.
    ny, nz : int
        Rows per axis.
    """

    radius: float
    order: np.ndarray
    kernel: Grid

    GRID_ATTRIBUTE = "kernel"

    @property
    def n_points(self) -> int:
        return int(self.order.shape[0])

    def max_chunks(self) -> int:
        """Upper bound of the chunks that :func:`cchsal.walk.ball_chunks` returns for one center."""
        return self.max_ranges() + self.n_points // CHUNK + 1

    def max_ranges(self) -> int:
        """Upper bound of the ranges that :func:`cchsal.walk.ball_ranges` returns for one center."""
        span = int(np.ceil(2.0 * self.radius / self.cell * (1.0 + SLACK))) + 2
        return span * span


def _row_geometry(points: np.ndarray, radius: float):
    # column by column: a reduction over axis 0 of the (n, 2) view is 10x slower
    lo = (points[:, 1].min(), points[:, 2].min())
    hi = (points[:, 1].max(), points[:, 2].max())
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    cell = radius / ROWS_PER_RADIUS
    cell = max(cell, extent / (_MAX_ROWS_PER_AXIS - 1))
    ny = int(np.floor((hi[0] - lo[0]) / cell)) + 1
    nz = int(np.floor((hi[1] - lo[1]) / cell)) + 1
    return float(lo[0]), float(lo[1]), float(cell), ny, nz


def _row_keys_of(points, origin_y, origin_z, cell, ny, nz):
    iy = np.clip(np.floor((points[:, 1] - origin_y) / cell), 0, ny - 1).astype(np.int64)
    iz = np.clip(np.floor((points[:, 2] - origin_z) / cell), 0, nz - 1).astype(np.int64)
    return iz * ny + iy


def _row_order(x, keys, n_keys):
    """``np.lexsort((x, keys))``: by key, then x, then input position; the same order, faster.

    A (SIMD) quicksort of x, its runs of equal x put back in input order, then a stable
    sort of the keys (a radix sort when they fit in 16 bits): 3x faster than the lexsort
    on 140k points.
    """
    order = np.argsort(x)
    xs = x[order]
    tied = xs[1:] == xs[:-1]
    if tied.any():
        # members of runs of equal x, each run sorted by input position
        member = np.zeros(len(x), dtype=bool)
        member[1:] |= tied
        member[:-1] |= tied
        positions = np.flatnonzero(member)
        run = np.cumsum(np.concatenate(([True], ~tied)))[positions]
        within = order[positions]
        # (run, input position) as one unique int64 key: a quicksort suffices
        order[positions] = within[np.argsort(run * np.int64(len(x)) + within)]
    sorted_keys = keys[order]
    if n_keys <= 1 << 16:
        sorted_keys = sorted_keys.astype(np.uint16)
    return order[np.argsort(sorted_keys, kind="stable")].astype(np.int64)


def check_radius(radius, name: str = "radius") -> float:
    """``radius`` as a float that is finite, > 0 and small enough to square in float64.

    Raises
    ------
    ValueError, TypeError
        Not a finite number > 0, or above :data:`cchsal._validate.MAX_COORDINATE`
        (``2 r`` and ``r**2`` would overflow to infinity in the grid's arithmetic).
    """
    radius = positive(radius, name)
    if radius > MAX_COORDINATE:
        raise ValueError(
            f"{name} must be at most {MAX_COORDINATE:g} (its square overflows float64); got {radius:g}: "
            "a radius beyond the cloud's diameter already holds every point"
        )
    return radius


# --------------------------------------------------------------------------- the pair budget

#: Centers and neighbors drawn for :func:`estimate_pairs`: 4e6 distances in NumPy, 0.14 s (median
#: of 7, 1M points, this 2-core machine at load 6.7).
_ESTIMATE_CENTERS = 1000
_ESTIMATE_NEIGHBORS = 4000
#: The environment variable that overrides :data:`cchsal.defaults.MAX_PAIRS`.
MAX_PAIRS_VARIABLE = "CCHSAL_MAX_PAIRS"


def estimate_ball_sizes(points, radius, *, n_total: int | None = None) -> np.ndarray:
    """Estimated number of points in the closed ball of ``radius`` (the center included) of sampled centers.

    The sample of :func:`estimate_pairs`: every point when there are at most 4000, else 1000
    random centers (deterministic), each counted against 4000 random points and scaled to
    the cloud (``n_total`` points when ``points`` is a sample of them).

    Returns
    -------
    (c,) float64
        One estimate per sampled center; their mean times ``n`` is :func:`estimate_pairs`.

    Raises
    ------
    ValueError, TypeError
        As :func:`estimate_pairs`.
    """
    points = as_points(points)
    radius = check_radius(radius)
    m = len(points)
    n = m if n_total is None else positive_int(n_total, "n_total")
    if m <= _ESTIMATE_NEIGHBORS:
        centers = neighbors = points
    else:
        rng = np.random.default_rng(0)
        centers = points[rng.choice(m, _ESTIMATE_CENTERS, replace=False)]
        neighbors = points[rng.choice(m, _ESTIMATE_NEIGHBORS, replace=False)]
    r2 = radius * radius
    hits = np.empty(len(centers), dtype=np.int64)
    for start in range(0, len(centers), 250):
        block = centers[start : start + 250]
        d2 = np.zeros((len(block), len(neighbors)))
        for axis in range(3):
            d2 += np.subtract.outer(block[:, axis], neighbors[:, axis]) ** 2
        hits[start : start + len(block)] = np.count_nonzero(d2 <= r2, axis=1)
    return hits * (n / len(neighbors))


def estimate_pairs(points, radius, *, n_total: int | None = None, neighbors: int | None = None) -> float:
    """Estimated number of ordered pairs ``(i, j)`` with ``|p_i - p_j| <= radius``, i = j included.

    What one pass over every ball (a histogram, a co-occurrence sum, a Gaussian filter, a
    neighbor count) visits. Exact for up to 4000 points; above, the fraction of close
    pairs between 1000 random centers and 4000 random neighbors, times ``n**2`` (about 0.1
    s, deterministic). The relative error is about ``1 / sqrt(hits)``: at a budget of 2e11
    pairs, 0.1 % for 1M points, 1 % for 10M, 11 % for 100M.

    Parameters
    ----------
    points : (m, 3) float
        The cloud, or a uniform sample of it when ``n_total`` is given.
    radius : float
        > 0.
    n_total : int, optional
        The size of the whole cloud ``points`` is a sample of (the tiled engine's scan).
    neighbors : int, optional
        A pass that reads at most this many neighbors of each ball besides its center
        (sampled balls, :mod:`cchsal.ball_sampling`): the pairs it reads, an upper bound,
        ``n x mean(min(|B|, neighbors + 1))``.

    Returns
    -------
    float

    Raises
    ------
    ValueError, TypeError
        Points not (m, 3) finite numbers, a radius that :func:`check_radius` refuses.
    """
    sizes = estimate_ball_sizes(points, radius, n_total=n_total)
    n = len(as_points(points)) if n_total is None else positive_int(n_total, "n_total")
    if neighbors is not None:
        sizes = np.minimum(sizes, positive_int(neighbors, "neighbors") + 1.0)
    return float(sizes.sum()) * (n / len(sizes))


def max_pairs() -> float:
    """The pair budget: ``CCHSAL_MAX_PAIRS`` if set, else :data:`cchsal.defaults.MAX_PAIRS`.

    Raises
    ------
    ValueError
        ``CCHSAL_MAX_PAIRS`` is not a number > 0 (``inf`` turns the check off).
    """
    import os


    text = os.environ.get(MAX_PAIRS_VARIABLE)
    if text is None or not text.strip():
        return float(MAX_PAIRS)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise ValueError(f"{MAX_PAIRS_VARIABLE} must be a number > 0 (or inf); got {text!r}")
    return value


#: Pairs per second of one pass, for the time the refusal quotes: the CCH kernel's ~0.9e9 on
#: this project's 2-core machine (README, 1M points at r = 4 %), rounded.
_PAIRS_PER_SECOND = 1e9


def _duration(seconds: float) -> str:
    """``"about 3 min"``, ``"about 40 s"``, ``"under a second"``: never "about 0 min"."""
    if seconds < 1.0:
        return "under a second"
    if seconds < 90.0:
        return f"about {seconds:.0f} s"
    if seconds < 90.0 * 60.0:
        return f"about {seconds / 60.0:.0f} min"
    return f"about {seconds / 3600.0:,.1f} h"


def check_pairs(
    points, radius, name: str = "radius", *, n_total: int | None = None, label: str | None = None,
    neighbors: int | None = None, way_out: str | None = None,
) -> None:
    """Refuse a ball radius whose passes would visit more than :func:`max_pairs` pairs.

    Called before the slow work: a radius far beyond the point spacing (``--radius-frac
    10`` on a million points: 1e12 pairs, hours, in a numba kernel that holds the process
    so that even Ctrl-C waits for it) ends in a fraction of a second, with the estimate.

    Parameters
    ----------
    points : (m, 3) float
        As in :func:`estimate_pairs`.
    radius : float
    name : str
        The argument at fault; the message starts with it (and with ``label``, default
        ``"<name> <radius>"``).
    n_total : int, optional
        As in :func:`estimate_pairs`.
    label : str, optional
        How the radius came about, e.g. ``"spread 8 (a ball of 2 x 8 x r = 5.5)"``.
    neighbors : int, optional
        The passes read at most this many neighbors per ball (sampled balls): the
        estimate is of the pairs they read (:func:`estimate_pairs`).
    way_out : str, optional
        Another way out the message offers, e.g. ``"sample the balls (neighbors=256)"``.

    Raises
    ------
    ValueError
        The estimate exceeds the budget (the message gives it, the neighbors per point, the
        time a pass would take and how to lift the limit); what :func:`estimate_pairs` and
        :func:`max_pairs` raise.
    """
    points = as_points(points)
    n = len(points) if n_total is None else positive_int(n_total, "n_total")
    limit = max_pairs()
    if float(n) * (n if neighbors is None else min(n, neighbors + 1)) <= limit:
        return
    estimate = estimate_pairs(points, radius, n_total=n_total, neighbors=neighbors)
    if estimate <= limit:
        return
    lo, hi = points.min(axis=0), points.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))
    relative = f" ({radius / diagonal:.3g} x the bounding-box diagonal)" if diagonal > 0 else ""
    label = f"{name} {radius:.4g}{relative}" if label is None else label
    sampled = "" if neighbors is None else f" (at most {neighbors:,} neighbors read per ball)"
    other = "" if way_out is None else f", {way_out}"
    raise ValueError(
        f"{label} puts about {estimate:.2g} neighbor pairs in the balls of {n:,} points{sampled} "
        f"({estimate / n:,.0f} per point), more than the limit of {limit:.2g}: a pass over them would "
        f"take {_duration(estimate / _PAIRS_PER_SECOND)} at {_PAIRS_PER_SECOND:.0g} pairs/s; give a smaller {name}{other}, or set "
        f"{MAX_PAIRS_VARIABLE}={estimate:.2g} to run it anyway"
    )


def build_grid(points, radius) -> RadiusGrid:
    """Sort ``points`` into the row grid for balls of radius ``radius``.

    Parameters
    ----------
    points : (m, 3) float
        The neighbor points.
    radius : float
        Ball radius, > 0.

    Returns
    -------
    RadiusGrid
    """
    points = as_points(points)
    radius = check_radius(radius)
    origin_y, origin_z, cell, ny, nz = _row_geometry(points, radius)
    keys = _row_keys_of(points, origin_y, origin_z, cell, ny, nz)
    order = _row_order(points[:, 0], keys, ny * nz)
    sorted_keys = keys[order]
    boundaries = np.flatnonzero(np.diff(sorted_keys)) + 1
    row_start = np.concatenate(([0], boundaries, [len(order)])).astype(np.int64)
    row_keys = sorted_keys[row_start[:-1]].copy()
    if ny * nz <= _DENSE_TABLE_FACTOR * len(points) + 1024:
        dense_rows = np.full(ny * nz, -1, dtype=np.int64)
        dense_rows[row_keys] = np.arange(len(row_keys), dtype=np.int64)
    else:
        dense_rows = np.empty(0, dtype=np.int64)
    # column by column: points[order] on the (n, 3) array is 20x slower than 3 takes
    xs, ys, zs = (points[:, axis][order] for axis in range(3))
    kernel = Grid(xs, ys, zs, row_keys, row_start, dense_rows, origin_y, origin_z, cell, ny, nz)
    return RadiusGrid(radius=radius, order=order, kernel=kernel)


def locality_order(grid: RadiusGrid, centers: np.ndarray) -> np.ndarray:
    """An order of ``centers`` that walks the grid row by row (cache-friendly for kernels)."""
    keys = _row_keys_of(centers, grid.origin_y, grid.origin_z, grid.cell, grid.ny, grid.nz)
    return _row_order(centers[:, 0], keys, grid.ny * grid.nz)


@njit(cache=True, nogil=True)
def _neighbor_counts_kernel(start, stop, counts, cx, cy, cz, radius, grid, max_chunks):
    # the grid points in the closed ball of each center start:stop
    lo_buf, hi_buf, inside = chunk_buffers(max_chunks, np.int64)
    for i in range(start, stop):
        c = 0
        for t in range(ball_chunks(grid, cx[i], cy[i], cz[i], radius, lo_buf, hi_buf)):
            m = inside_chunk(grid, lo_buf[t], hi_buf[t], cx[i], cy[i], cz[i], radius * radius, inside)
            for q in range(m):
                c += inside[q]
        counts[i] = c


def neighbor_counts(centers, radius, neighbors=None, *, grid: RadiusGrid | None = None) -> np.ndarray:
    """Number of points of ``neighbors`` in the closed ball of ``radius`` around each center.

    Parameters
    ----------
    centers : (n, 3) float
    radius : float
        > 0.
    neighbors : (m, 3) float, optional
        Defaults to ``centers`` (then each count includes the center itself).
    grid : RadiusGrid, optional
        A grid of ``neighbors`` built for a radius >= ``radius``, to reuse.

    Returns
    -------
    counts : (n,) int64
    """
    centers = as_points(centers, "centers")
    radius = check_radius(radius)
    if grid is None:
        grid = build_grid(centers if neighbors is None else neighbors, radius)
    elif grid.radius < radius:
        raise ValueError(f"grid was built for radius {grid.radius}; cannot serve radius {radius}")
    order = locality_order(grid, centers)
    c = centers[order]
    counts = np.empty(len(c), dtype=np.int64)
    arguments = (counts, *(np.ascontiguousarray(c[:, axis]) for axis in range(3)), radius, grid.kernel, grid.max_chunks())
    run_tasks(_neighbor_counts_kernel, *task_bounds(len(c), TASK_CENTERS), arguments)
    out = np.empty_like(counts)
    out[order] = counts
    return out


# --------------------------------------------------------------------------- k-th nearest distance

#: Fewest centers per thread task of the serial kernels (:mod:`cchsal._threads`) that
#: walk the grid once per center: a task's start-up then does not count.
TASK_CENTERS = 4096
#: How far :func:`kth_nearest_distances` widens a search on the grid (x its radius)
#: before it hands the center to a tree (isolated outliers).
_MAX_SEARCH_GROWTH = 8.0
#: The grid of :func:`kth_nearest_distances` is built for this many times its search
#: radius (rows of side 2 x radius; build_grid cuts rows of side radius / 2).
_SEARCH_ROW_FACTOR = 4.0
#: Centers of the strided sample that calibrates the search radius of
#: :func:`kth_nearest_distances` (their k-th distance in a subsample of the points).
_CALIBRATION_POINTS = 4096
#: Up to this many neighbor points :func:`kth_nearest_distances` asks scipy's cKDTree
#: (the same distances to the bit): as fast as the grid there (2,903 points 4.6 against
#: 5.8 ms CPU, 20,000 points 34 against 31 ms), and a first run on a model of that size
#: does not compile the grid's k-NN kernel (benchmarks/log/benchmarks.md, "First run").
_TREE_POINTS = 20_000


@njit(cache=True, nogil=True)
def _kth_nearest_kernel(start, stop, cx, cy, cz, k, radius, grid, out):
    # Squared distance to the k-th nearest grid point of every center: the k smallest |d|^2
    # within the ball of `radius` kept in an insertion-sorted buffer; a ball with fewer
    # than k points is searched again at twice the radius (the grid serves any radius),
    # up to 8 times the radius: beyond, the row walk grows with the square of the
    # radius, and the center gets -1 (the caller asks a tree). |d|^2 is summed as scipy's
    # cKDTree sums it, (dx^2 + dy^2) + dz^2, so the distances agree with cKDTree's to the
    # bit.
    cell = grid.cell
    best = np.empty(k)
    capacity = 64
    lo_buf = np.empty(capacity, dtype=np.int64)
    hi_buf = np.empty(capacity, dtype=np.int64)
    for i in range(start, stop):
        px, py, pz = cx[i], cy[i], cz[i]
        r = radius
        while True:
            span = int(np.ceil(2.0 * r / cell * (1.0 + SLACK))) + 3
            if span * span > capacity:
                capacity = span * span
                lo_buf = np.empty(capacity, dtype=np.int64)
                hi_buf = np.empty(capacity, dtype=np.int64)
            n_ranges = ball_ranges(grid, px, py, pz, r, lo_buf, hi_buf)
            r2 = r * r
            found = 0
            for t in range(n_ranges):
                # unsigned positions: no negative-index wraparound on the loads
                for j in range(np.uint64(lo_buf[t]), np.uint64(hi_buf[t])):
                    d2 = squared_distance(grid, j, px, py, pz)
                    if d2 > r2:
                        continue
                    if found < k:
                        slot = found
                        found += 1
                    elif d2 < best[k - 1]:
                        slot = k - 1
                    else:
                        continue
                    while slot > 0 and best[slot - 1] > d2:
                        best[slot] = best[slot - 1]
                        slot -= 1
                    best[slot] = d2
            if found >= k:
                out[i] = best[k - 1]
                break
            if r >= _MAX_SEARCH_GROWTH * radius:
                out[i] = -1.0
                break
            r *= 2.0


def _kth_nearest_squared(centers, grid, k, radius):
    # centers in grid order: neighboring centers share rows (cache)
    order = locality_order(grid, centers)
    squared = np.empty(len(centers))
    arguments = (*(centers[:, axis][order] for axis in range(3)), k, radius, grid.kernel, squared)
    run_tasks(_kth_nearest_kernel, *task_bounds(len(centers), TASK_CENTERS), arguments)
    out = np.empty_like(squared)
    out[order] = squared
    return out  # -1 where the grid search gave up


def kth_nearest_distances(centers, neighbors, k: int) -> np.ndarray:
    """Distance from every center to its ``k``-th nearest point of ``neighbors``.

    The same values as ``scipy.spatial.cKDTree(neighbors).query(centers, k)[0][:, -1]``,
    bit for bit (a center that is one of the points is its own first nearest, at 0), found
    on a row grid instead of a tree. The search radius is calibrated on a strided sample:
    its k-th distances within an equally strided subsample of the points, scaled to the
    whole density as on a surface (``sqrt(subsample / points)``); a ball holding fewer
    than ``k`` points is searched again at twice the radius, so the result is exact
    whatever the calibration gives; a center that still finds fewer than ``k`` points at
    8 times the radius (an isolated outlier) is handed to ``cKDTree``. Up to 20,000
    neighbors the tree answers all of them (as fast there, and nothing to compile).

    Parameters
    ----------
    centers : (n, 3) float
    neighbors : (m, 3) float
    k : int
        1 <= k <= m.

    Returns
    -------
    (n,) float64

    Raises
    ------
    ValueError
        Bad shapes, non-finite coordinates, or ``k`` outside ``1..m``.
    TypeError
        ``k`` not an integer.

    Examples
    --------
    >>> points = np.array([[0.0, 0, 0], [1, 0, 0], [0, 3, 0]])
    >>> kth_nearest_distances(points, points, 2)
    array([1., 1., 3.])
    """
    centers = as_points(centers, "centers")
    neighbors = as_points(neighbors, "neighbors")
    m = len(neighbors)
    k = positive_int(k, "k")
    if k > m:
        raise ValueError(f"k must be at most the number of neighbors ({m}); got {k}")
    extent = largest_extent(neighbors)
    if extent == 0.0:
        return np.zeros(len(centers))  # every neighbor is the same point
    if m <= _TREE_POINTS:
        from scipy.spatial import cKDTree

        return np.ascontiguousarray(cKDTree(neighbors).query(centers, k=[k])[0][:, 0])
    # Calibration: a strided subsample of about _CALIBRATION_POINTS points and a strided
    # sample of as many centers; their k-th distance scaled to the whole density.
    stride = max(1, m // _CALIBRATION_POINTS)
    subsample = neighbors[::stride]
    radius = extent / 64.0
    if len(subsample) >= k:
        probe = centers[:: max(1, len(centers) // 512)]
        sub_grid = build_grid(subsample, 2.0 * radius)
        squared = _kth_nearest_squared(probe, sub_grid, k, radius)
        squared = squared[squared >= 0.0]
        typical = float(np.sqrt(np.median(squared))) * np.sqrt(len(subsample) / m) if len(squared) else 0.0
        if typical > 0.0:
            radius = 1.5 * typical
    # rows of side 2 x radius: a ball spans 1-2 rows per axis, so fewer row lookups for
    # more candidates; 0.91x the CPU of rows of side radius (140k bunny, 70k centers, k = 9)
    grid = build_grid(neighbors, _SEARCH_ROW_FACTOR * radius)
    squared = _kth_nearest_squared(centers, grid, k, radius)
    distances = np.sqrt(np.maximum(squared, 0.0))
    far = np.flatnonzero(squared < 0.0)
    if len(far):
        from scipy.spatial import cKDTree

        distances[far] = cKDTree(neighbors).query(centers[far], k=[k])[0][:, 0]
    return distances
