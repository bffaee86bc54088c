"""Sampled balls for the regional CCH: nested random subsamples of the points.

At the paper's radius (4 % of the bounding-box diagonal) a ball holds a fixed share of the
cloud, so the pairs of the three walks of :func:`cchsal.regional.regional_cch_saliency`
grow as N². Every step after the curvature is a mean over a ball (the histogram is a mean
over all balls), and a mean over thousands of neighbors is estimated closely from a few
hundred of them. This module defines which few hundred, so that the cost of a walk grows
with the points, not with the ball, and the result is the same bit for bit whatever the
number of threads or the tiling. docs/neighbors.md holds the measurements.

Definition (``neighbors = M``, ``seed``)
----------------------------------------
1. **Levels.** Point ``j`` (its position in the input, 0-based) gets the 64-bit hash
   ``h_j = splitmix64(j XOR splitmix64(seed))`` (:func:`point_hashes`) and the level
   ``l_j`` = the number of leading zero bits of its top 32 bits, 0..32
   (:func:`point_levels`): ``P(l_j >= L) = 2^-L``. Level ``L`` is the set
   ``V_L = {j : l_j >= L}``: ``V_0`` is every point, each level holds about half of the
   one below, and the levels are nested. A hash of the index, not a random stream: any
   subset of the points (a tile and its halo) gets the same levels from the indices alone.
2. **A center's level for a bound m.** For center ``i`` and a ball ``B(i)``,
   ``L_i(m)`` is the smallest ``L >= 0`` with ``|B(i) ∩ V_L - {i}| <= m``: the finest
   level whose share of the ball, the center left out, holds at most ``m`` points. A ball
   of at most ``m`` other points has ``L_i = 0``: the whole ball, exactly.
3. **The sample.** ``A(i) = B(i) ∩ V_{L_i} - {i}``, each member standing for ``2^{L_i}``
   points of the ball; the center itself is always in its ball, at weight 1 (it is in
   its own ball with probability 1).
4. **Histogram (eq. 1)** on the CCH ball ``|p_j - p_i| <= r`` with ``m = ceil(M / 4)``:
   ``U[m', n'] = sum_i ([b_i = m' = n'] + 2^{L_i} #{j in A(i) : b_i = m', b_j = n'})`` (a
   Horvitz-Thompson estimate of H, in integers), then ``H~ = U + U^T`` (both orders of a
   pair estimate the same count) and ``P = H~ / sum H~``.
5. **Information**, on the same samples: ``S0_i = (W[b_i, b_i] + 2^{L_i} sum_{j in A(i)}
   W[b_i, b_j]) / (1 + 2^{L_i} |A(i)|)`` with ``W = -log P``: the ball mean of the exact
   walk with the ball replaced by its sample, a ratio of two estimates at one level.
6. **Spread** on the spread's ball ``B'(i)``: ``|p_j - p_i| <= 2 sigma``. Its level ``L'_i``
   is the smallest ``L >= max(λ_i - 2, 0)`` with ``|B'(i) ∩ V_L - {i}| <= M``, where
   ``λ_i`` is the center's level for ``m = ceil(M / 4)`` on ``B'`` (step 2; ``λ_i = L_i``
   when ``B' = B``, the default spread 0.5): a share of the ball about four times the
   histogram's, found from the histogram's level instead of by its own search. The sample
   is ``A'(i) = B'(i) ∩ V_{L'_i} - {i}`` and ``G_i = (S0_i + 2^{L'_i} sum_{j in A'(i)} w_ij
   S0_j) / (1 + 2^{L'_i} sum_{j in A'(i)} w_ij)``, ``w_ij = exp(-|p_i - p_j|^2 / (2 sigma^2))``.

So a ball reads at most ``M`` neighbors besides its center (the histogram and the
information at most ``M / 4``): the spread is the step whose output varies least from
point to point, so its sampling noise weighs most in the result (docs/neighbors.md:
at 1M points, ``(M/4, M) = (256, 1024)`` agrees with the exact result better than
``(512, 512)`` would at the same reads; the histogram and the information gain little beyond 256).
The sums are the fixed-point integer sums of the exact walks (each term rounded once, then
times ``2^{L_i}``, a shift), so they do not depend on the order of the terms: the result is
the same bit for bit whatever the number of threads and on any tile whose halo holds every
center's ball. ``M / 4`` at least the largest ball (every ``L_i = 0``) reads every pair, and
the estimate is the exact regional CCH up to the rounding of ``W`` (``U + U^T = 2H``).

Why this design. The sample cannot be drawn by enumerating the ball and keeping a hashed
share of its pairs: that still visits every pair. Nested levels, each with its own row
grid (about 2N points in all), let a center walk only its level's share of the ball, about
``M`` to ``2M`` candidates, at a cost independent of the ball's size. The level is chosen
from the exact counts at the levels (not from a density estimate): a pure function of the
point set, the indices and the seed, so tiles and threads agree, and the bound ``M`` holds
for every ball, not on average. The spread's level starts two levels below the
histogram's, not at level 0: the search for the finest level that holds at most ``M``
points walked about ``2M`` points per center, the largest cost of the whole computation
at 1M points; from ``λ_i - 2`` the spread's own walk settles the level (a second, coarser
walk only where that share holds more than ``M``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from cchsal._threads import run_tasks, task_bounds
from cchsal._validate import as_points
from cchsal.neighbors import build_grid, check_radius
from cchsal.smooth import SMOOTH_CUTOFF, fixed_point_bits, fixed_point_mean
from cchsal.walk import CHUNK, Grid, GridFields, ball_chunks, chunk_buffers, fixed_point_round, inside_chunk, weights_chunk

__all__ = [
    "AUTO_NEIGHBORS", "LEVEL_ROW_RADII", "LevelStack", "MAX_LEVEL", "SPREAD_LEVEL_OFFSET", "SampledBalls", "Stack",
    "build_levels", "check_neighbors", "check_seed", "count_bound", "information_neighbors", "level_sizes",
    "point_hashes", "point_levels", "resolve_neighbors", "spread_count_bound", "top_level",
]

#: Deepest level: the leading zeros of 32 hash bits.
MAX_LEVEL = 32

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def _splitmix64(x):
    # Steele, Lea and Flood's SplittableRandom finalizer: a bijection of 64-bit integers whose
    # output bits each depend on every input bit (uint64 arithmetic wraps modulo 2^64)
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _MIX1
        z = (z ^ (z >> np.uint64(27))) * _MIX2
        return z ^ (z >> np.uint64(31))


def check_seed(seed) -> int:
    """``seed`` as an int in ``[0, 2^64)``.

    Raises
    ------
    TypeError
        Not an integer (a bool is refused).
    ValueError
        Negative or ``>= 2^64``.
    """
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be an integer; got {seed!r}")
    if not 0 <= int(seed) < 2**64:
        raise ValueError(f"seed must lie in [0, 2**64); got {seed}")
    return int(seed)


def point_hashes(index, seed: int = 0) -> np.ndarray:
    """``splitmix64(j XOR splitmix64(seed))`` of every point index ``j``: the draw behind the levels.

    Parameters
    ----------
    index : (n,) int
        Positions of the points in the input (non-negative).
    seed : int
        In ``[0, 2^64)``.

    Returns
    -------
    (n,) uint64

    Examples
    --------
    >>> int(point_hashes([0])[0])
    12035550249420947055
    """
    seed = check_seed(seed)
    index = np.asarray(index)
    if index.dtype.kind not in "iu":
        raise TypeError(f"index must hold integer point positions; got dtype {index.dtype}")
    if index.size and int(index.min()) < 0:
        raise ValueError(f"index must be >= 0; got {int(index.min())}")
    key = _splitmix64(np.array([seed], dtype=np.uint64))[0]
    return _splitmix64(index.astype(np.uint64) ^ key)


def point_levels(index, seed: int = 0) -> np.ndarray:
    """The level ``l_j`` of every point index: leading zero bits of the top 32 bits of its hash.

    ``P(l_j >= L) = 2^-L`` for ``L = 0..32``; point ``j`` belongs to the levels ``0..l_j``.

    Parameters
    ----------
    index : (n,) int
        Positions of the points in the input.
    seed : int

    Returns
    -------
    (n,) uint8
        In ``[0, 32]``.

    Examples
    --------
    >>> levels = point_levels(np.arange(1 << 16))
    >>> [round(float((levels >= L).mean()), 3) for L in range(4)]
    [1.0, 0.5, 0.253, 0.127]
    """
    top = (point_hashes(index, seed) >> np.uint64(32)).astype(np.float64)  # < 2^32: exact
    # frexp: top = m 2^e with m in [0.5, 1), so e is the bit length of top (0 for top = 0)
    return (MAX_LEVEL - np.frexp(top)[1]).astype(np.uint8)


def check_neighbors(neighbors, name: str = "neighbors"):
    """``neighbors`` as ``"auto"``, ``"all"`` or an int >= 1.

    Raises
    ------
    ValueError
        A string other than ``"auto"`` / ``"all"``, or an integer < 1.
    TypeError
        Neither a string nor an integer (a bool, a float).
    """
    if isinstance(neighbors, str):
        if neighbors in ("auto", "all"):
            return neighbors
        raise ValueError(f"{name} must be 'auto', 'all' or an integer >= 1; got {neighbors!r}")
    if isinstance(neighbors, bool) or not isinstance(neighbors, numbers.Integral):
        raise TypeError(f"{name} must be 'auto', 'all' or an integer >= 1; got {neighbors!r}")
    if int(neighbors) < 1:
        raise ValueError(f"{name} must be 'auto', 'all' or an integer >= 1; got {neighbors}")
    return int(neighbors)


def level_sizes(n: int, seed: int = 0, *, block: int = 1 << 22) -> np.ndarray:
    """``|V_L|`` for ``L = 0..32`` of the points ``0..n-1``: how many points each level holds.

    Hashes every index once, ``block`` at a time (the tiled engine's clouds do not fit).

    Returns
    -------
    (33,) int64
        Non-increasing, ``sizes[0] = n``.
    """
    counts = np.zeros(MAX_LEVEL + 1, dtype=np.int64)
    for start in range(0, int(n), block):
        stop = min(int(n), start + block)
        counts += np.bincount(point_levels(np.arange(start, stop, dtype=np.int64), seed), minlength=MAX_LEVEL + 1)
    return counts[::-1].cumsum()[::-1]


def top_level(sizes, neighbors: int) -> int:
    """The coarsest level a center can take: the smallest ``L`` with ``|V_L| <= neighbors``.

    Every ball at that level holds at most ``neighbors`` points besides its center, so no
    center's level is above it; a grid per level up to it serves every center.
    """
    sizes = np.asarray(sizes)
    return int(np.argmax(np.append(sizes, 0) <= int(neighbors)))


def count_bound(sizes, neighbors: int) -> int:
    """Bound of a sampled ball's total weight ``1 + 2^{L_i} |A(i)|``, for the fixed point.

    ``|A(i)| <= neighbors`` and ``L_i <=`` :func:`top_level`, so ``1 + neighbors x
    2^top_level`` bounds it (about 2 to 4 n); it depends on the whole cloud's level sizes,
    so every tile rounds to the same fixed point.
    """
    return 1 + int(neighbors) * (1 << top_level(sizes, neighbors))


#: The spread's level search starts this many levels below the histogram's level: ``M`` is
#: four times ``ceil(M / 4)``, and each level holds about half of the one below.
SPREAD_LEVEL_OFFSET = 2


def spread_count_bound(sizes, neighbors: int) -> int:
    """Bound of a spread sample's total weight ``1 + 2^{L'_i} |A'(i)|``, for the fixed point.

    ``|A'(i)| <= neighbors`` and ``L'_i <= max(top_level(M), top_level(ceil(M / 4)) - 2)``:
    the search stops at the first level from its start that holds at most ``M`` points,
    and every level from :func:`top_level` of ``M`` on holds at most ``M`` in all.
    """
    top = max(top_level(sizes, neighbors), top_level(sizes, information_neighbors(neighbors)) - SPREAD_LEVEL_OFFSET)
    return 1 + int(neighbors) * (1 << top)


#: Rows of the level grids, in radii: rows of side ``r`` (the exact walks' are ``r / 2``). A
#: sampled ball holds a few hundred points, so a row lookup (two binary searches) costs
#: more than the candidates a finer row would spare.
LEVEL_ROW_RADII = 1.0


@dataclass(frozen=True)
class LevelStack(GridFields):
    """The row grids of the levels ``0..top`` of a set of points, stacked into one set of arrays.

    Level ``L``'s grid (the points with ``l_j >= L``, in the row order of the whole grid)
    occupies ``point_start[L]:point_start[L + 1]`` of the coordinate arrays, its row table
    the slices ``key_start``, ``row_start_start`` and ``dense_start`` of the others (no
    dense table when the levels' tables would be large: then the rows are found by binary
    search); its ``row_start`` entries are positions in the stacked arrays.

    Attributes
    ----------
    radius : float
        The ball radius the grids serve.
    top : int
        The coarsest level (:func:`top_level`).
    stacked : cchsal.walk.Grid
        Every level's points (``xs``, ``ys``, ``zs``) and row tables (``row_keys``,
        ``row_start``, ``dense_rows``) one after the other, and the row geometry
        (``origin_y``, ``origin_z``, ``cell``, ``ny``, ``nz``) that every level shares; its
        fields are also attributes of the stack.
    rows : (T,) int64
        The row, in the points the stack was built from, of every stacked point.
    levels : (T,) int64
        The level ``l_j`` of every stacked point.
    point_start, key_start, row_start_start, dense_start : (top + 2,) int64
    max_ranges : int
        Range buffer size of a walk of radius ``radius`` on any level.
    """

    radius: float
    top: int
    stacked: Grid
    rows: np.ndarray
    levels: np.ndarray
    point_start: np.ndarray
    key_start: np.ndarray
    row_start_start: np.ndarray
    dense_start: np.ndarray
    max_ranges: int

    GRID_ATTRIBUTE = "stacked"

    @property
    def n_stacked(self) -> int:
        return int(self.xs.shape[0])


def build_levels(points, levels, radius, top: int) -> LevelStack:
    """Stack the row grids of the levels ``0..top`` of ``points`` (levels from :func:`point_levels`).

    One grid of every point is built (:func:`cchsal.neighbors.build_grid`, rows of side
    :data:`LEVEL_ROW_RADII` x ``radius``); level ``L``'s grid is its subsequence of the
    points with ``l_j >= L``, which keeps the grid's (row, x) order, so no level is sorted
    again. All levels share the row geometry.

    Parameters
    ----------
    points : (n, 3) float
    levels : (n,) int
        ``l_j`` of every point (from its index in the whole cloud).
    radius : float
        The ball radius of the walks, > 0.
    top : int
        The coarsest level to build, >= 0.

    Returns
    -------
    LevelStack
        About ``2 n`` stacked points.
    """

    points = as_points(points)
    radius = check_radius(radius)
    top = int(top)
    grid = build_grid(points, radius * 2.0 * LEVEL_ROW_RADII)
    sorted_levels = np.asarray(levels)[grid.order].astype(np.int64)
    keys = np.repeat(grid.row_keys, np.diff(grid.row_start))
    n_keys = grid.ny * grid.nz
    dense = n_keys * (top + 1) <= 4 * len(points) + 1024 * (top + 1)
    sizes = np.bincount(sorted_levels, minlength=MAX_LEVEL + 1)[::-1].cumsum()[::-1][: top + 1]
    point_start = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    total = int(point_start[-1])
    stacked = {name: np.empty(total, dtype=np.float64) for name in ("xs", "ys", "zs")}
    stacked.update({name: np.empty(total, dtype=np.int64) for name in ("rows", "levels")})
    stacked_keys = np.empty(total, dtype=np.int64)
    sources = (grid.xs, grid.ys, grid.zs, grid.order, sorted_levels, keys)
    targets = (stacked["xs"], stacked["ys"], stacked["zs"], stacked["rows"], stacked["levels"], stacked_keys)
    row_keys_parts, row_start_parts, dense_parts = [], [], []
    starts = {name: [0] for name in ("key", "row_start", "dense")}
    for level in range(top + 1):
        lo, hi = point_start[level], point_start[level + 1]
        if level == 0:
            for source, target in zip(sources, targets):
                target[lo:hi] = source
        else:
            # each level from the one below (nested): 2n elements filtered in all
            below = slice(point_start[level - 1], lo)
            keep = stacked["levels"][below] >= level
            for target in targets:
                np.compress(keep, target[below], out=target[lo:hi])
        level_keys = stacked_keys[lo:hi]
        m = hi - lo
        boundaries = np.flatnonzero(np.diff(level_keys)) + 1
        row_start = np.concatenate(([0], boundaries, [m])).astype(np.int64) if m else np.zeros(1, dtype=np.int64)
        row_keys = level_keys[row_start[:-1]] if m else np.zeros(0, dtype=np.int64)
        row_keys_parts.append(row_keys)
        row_start_parts.append(row_start + lo)
        if dense:
            table = np.full(n_keys, -1, dtype=np.int64)
            table[row_keys] = np.arange(len(row_keys), dtype=np.int64)
            dense_parts.append(table)
        starts["key"].append(starts["key"][-1] + len(row_keys))
        starts["row_start"].append(starts["row_start"][-1] + len(row_start))
        starts["dense"].append(starts["dense"][-1] + (n_keys if dense else 0))
    stacked["row_keys"] = np.concatenate(row_keys_parts)
    stacked["row_start"] = np.concatenate(row_start_parts)
    stacked["dense_rows"] = np.concatenate(dense_parts) if dense_parts else np.zeros(0, dtype=np.int64)
    starts["point"] = point_start
    arrays = Grid(stacked["xs"], stacked["ys"], stacked["zs"], stacked["row_keys"], stacked["row_start"],
                  stacked["dense_rows"], grid.origin_y, grid.origin_z, grid.cell, grid.ny, grid.nz)  # fmt: skip
    return LevelStack(
        radius=radius, top=top, stacked=arrays, rows=stacked["rows"], levels=stacked["levels"],
        **{f"{name}_start" if name != "row_start" else "row_start_start": np.array(value, dtype=np.int64)
           for name, value in starts.items()},
        max_ranges=grid.max_ranges(),
    )  # fmt: skip


# --------------------------------------------------------------------------- the sampled regional CCH

#: ``neighbors="auto"``: the spread reads at most this many neighbors per ball, the histogram
#: and the information a quarter as many (docs/neighbors.md: Pearson r 0.9967 and 91.5 % of
#: the exact top 10 % on a 1M-point bunny cloud).
AUTO_NEIGHBORS = 1024


def information_neighbors(neighbors: int) -> int:
    """The histogram's and the information's bound for ``neighbors = M``: ``ceil(M / 4)``."""
    return (int(neighbors) + 3) // 4


def resolve_neighbors(neighbors):
    """``neighbors`` as the bound M of a sampled run, or None for every pair (``"all"``).

    Raises
    ------
    ValueError, TypeError
        As :func:`check_neighbors`.
    """
    neighbors = check_neighbors(neighbors)
    if neighbors == "all":
        return None
    return AUTO_NEIGHBORS if neighbors == "auto" else neighbors


class Stack(NamedTuple):
    """What the kernels read of a :class:`LevelStack`, as one argument (numba types it by its fields).

    ``stacked`` is a :class:`cchsal.walk.Grid` of every level's arrays one after the other;
    level ``L``'s row tables are the slices ``key_start``, ``row_start_start`` and
    ``dense_start`` give, and ``levels`` the level ``l_j`` of every stacked point.
    """

    stacked: Grid
    levels: np.ndarray
    key_start: np.ndarray
    row_start_start: np.ndarray
    dense_start: np.ndarray


@njit(cache=True, inline="always")
def _level_grid(stack, level):
    # level ``level``'s grid as a cchsal.walk.Grid: views of the stacked arrays
    return Grid(
        stack.stacked.xs, stack.stacked.ys, stack.stacked.zs,
        stack.stacked.row_keys[stack.key_start[level]:stack.key_start[level + 1]],
        stack.stacked.row_start[stack.row_start_start[level]:stack.row_start_start[level + 1]],
        stack.stacked.dense_rows[stack.dense_start[level]:stack.dense_start[level + 1]],
        stack.stacked.origin_y, stack.stacked.origin_z, stack.stacked.cell, stack.stacked.ny, stack.stacked.nz,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _first_fitting(counts, level, own, bound):
    # the first level >= ``level`` whose share of the ball, besides the center, holds at
    # most ``bound`` points (``counts``: the per-level counts of a walk at a level <= ``level``)
    while True:
        total = 0
        for l in range(level, counts.shape[0]):
            total += counts[l]
        if total - (1 if own >= level else 0) <= bound:
            return level
        level += 1


#: The modes of :func:`_sampled_kernel`.
_HISTOGRAM, _INFORMATION, _SPREAD, _LEVELS = 0, 1, 2, 3


@njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _sampled_kernel(
    start, stop, hist, mode, num, den, chosen, cx, cy, cz, own, levels, own_bins, stacked_bins, table, scaled,
    own_scaled, neg_inv2, weight_scale, polynomial, bound, radius, stack, capacity,
):
    # Every walk of the definition over a center's level share of its ball, one center at
    # a time, in one kernel with one call of each walk helper (a first run compiles each
    # once). Every sum an integer, times 2^L (a shift), so the result does not depend on
    # the tasks or threads. The modes:
    # _HISTOGRAM (step 4): the histogram's row hist[b_i] (this worker's own);
    # _INFORMATION (step 5): the fixed-point table's sum and the count into num, den;
    # _SPREAD (step 6): the fixed-point Gaussian sums into num, den; ``levels`` holds where
    #   each center's spread level search starts, the walk counts the points it reads, and
    #   a share holding more than ``bound`` besides the center is counted by level and the
    #   first coarser level that fits walked instead; the level found goes to ``chosen``;
    # _LEVELS (step 2): each center's level for ``bound`` into ``chosen``, the smallest L
    #   with |B ∩ V_L - {i}| <= bound. The search starts one level below the previous
    #   center's (its neighbor in the grid order: about 2 bound points in the ball), so one
    #   walk mostly settles it; the result does not depend on where it starts.
    # The center is left out of the walk and added at weight 1.
    r2 = radius * radius
    lo, hi, inside = chunk_buffers(capacity, np.int64)
    weights = np.empty(CHUNK, dtype=np.float64)
    counts = np.empty(MAX_LEVEL + 1, dtype=np.int64)  # zeroed before each counting walk
    own_den = np.int64(np.rint(weight_scale))
    guess = stack.key_start.shape[0] - 2
    for c in range(start, stop):
        px, py, pz, o = cx[c], cy[c], cz[c], own[c]
        if mode == _LEVELS:
            level = guess - 1 if guess > 0 else 0
        else:
            level = levels[c]
        b_i = own_bins[c] if mode <= _INFORMATION else 0
        counting = mode == _LEVELS  # this walk counts the points of each level
        whole = True  # a levels walk counts every level >= its own; the later ones stop early
        spread_sum = np.int64(0)
        spread_weight = np.int64(0)
        while True:
            self_in = o >= level  # the center is a point of its level: walked, then taken out
            grid = _level_grid(stack, level)
            n_chunks = ball_chunks(grid, px, py, pz, radius, lo, hi)
            if counting:
                for l in range(MAX_LEVEL + 1):  # a loop: counts[:] = 0 compiles numba's slice machinery
                    counts[l] = 0
            limit = bound + (1 if self_in else 0) if mode == _LEVELS and not whole else np.int64(1) << 62
            total = np.int64(0)
            found = np.int64(0)
            stopped = False
            row = hist[b_i] if mode == _HISTOGRAM else table[b_i]
            step = np.int64(1) << level  # a histogram point stands for 2^L
            for t in range(n_chunks):
                if mode == _SPREAD and not counting:
                    m = weights_chunk(grid, lo[t], hi[t], px, py, pz, r2, neg_inv2, polynomial, weights)
                    v = scaled[lo[t]:hi[t]]
                    for q in range(m):
                        w = weights[q]
                        spread_sum += fixed_point_round(w * v[q])
                        spread_weight += fixed_point_round(w * weight_scale)
                        found += w > 0.0
                    continue
                m = inside_chunk(grid, lo[t], hi[t], px, py, pz, r2, inside)
                if counting:
                    lv = stack.levels[lo[t]:hi[t]]
                    for q in range(m):
                        e = inside[q]
                        counts[lv[q]] += e
                        found += e
                    if found > limit:
                        stopped = True
                        break
                    continue
                b = stacked_bins[lo[t]:hi[t]]
                if mode == _HISTOGRAM:
                    for q in range(m):
                        row[np.uint32(b[q])] += inside[q] * step
                else:
                    for q in range(m):
                        e = inside[q]
                        total += row[np.uint32(b[q])] * e
                        found += e
            if mode == _HISTOGRAM:
                if self_in:
                    row[b_i] -= step
                row[b_i] += 1
                break
            if mode == _INFORMATION:
                if self_in:
                    total -= row[b_i]
                    found -= 1
                num[c] = row[b_i] + (total << level)
                den[c] = 1 + (found << level)
                break
            fitting = _first_fitting(counts, level, o, bound) if counting else level
            if mode == _LEVELS:
                if whole and fitting > level:
                    level = fitting
                    break
                if stopped:  # level s holds more than the bound (besides the center): s + 1 is the level
                    level += 1
                    break
                if level == 0:
                    break
                level -= 1  # level s holds at most the bound: the level below decides
                whole = False
                continue
            # _SPREAD
            if not counting:
                if not polynomial or found - self_in > bound:
                    # polynomial: every weight in the ball is at least exp(-2), every other
                    # one 0; numpy's exp may underflow inside the ball: the ball test counts
                    counting = True
                    continue
            else:
                counting = False
                if fitting > level:
                    level = fitting
                    spread_sum = np.int64(0)
                    spread_weight = np.int64(0)
                    continue
            if self_in:  # the center's own terms, at weight 1 (d2 = 0)
                spread_sum -= np.int64(np.rint(own_scaled[c]))
                spread_weight -= own_den
            num[c] = spread_sum << level
            den[c] = spread_weight << level
            break
        if mode >= _SPREAD:
            chosen[c] = level
        guess = level
    return 0


class SampledBalls:
    """The sampled balls of some centers among a set of points: the levels, the grids, each ball's level.

    Parameters
    ----------
    points : (n, 3) float
        The points (a whole cloud, or a tile and its halo).
    index : (n,) int
        Their positions in the whole cloud (the levels' draw).
    radius : float
        The CCH ball's radius r.
    spread_radius : float
        The spread's ball radius ``2 sigma`` (0: no spread step).
    neighbors : int
        M: the spread's sample holds at most M neighbors, the histogram's and the
        information's at most ``ceil(M / 4)``.
    sizes : (33,) int
        :func:`level_sizes` of the *whole* cloud: the fixed point and the coarsest level
        are the whole cloud's, so that every tile rounds alike.
    centers : (c,) int, optional
        Rows of ``points`` whose balls are sampled (default every row).
    seed : int
    levels : ((c,) int, (c,) int), optional
        The centers' levels and spread starts (in the order of ``centers``) from an earlier
        :class:`SampledBalls` of the same points: the level walks are skipped.

    Attributes
    ----------
    stack : LevelStack
    levels : (c,) int64
        Each center's level ``L_i`` for the CCH ball and ``ceil(M / 4)``, in the stack's row order.
    spread_starts : (c,) int64
        Where each center's spread level search starts, ``max(λ_i - 2, 0)`` (empty without a
        spread step).
    spread_levels : (c,) int64 or None
        Each center's spread level ``L'_i`` (M), set by :meth:`spread`.
    """

    def __init__(self, points, index, radius, spread_radius, neighbors, sizes, *, centers=None, seed: int = 0,
                 levels=None):

        self.points = as_points(points)
        n = len(self.points)
        self.index = np.asarray(index, dtype=np.int64)
        self.neighbors = int(neighbors)
        self.half = information_neighbors(neighbors)
        self.sizes = np.asarray(sizes, dtype=np.int64)
        self.radius = float(radius)
        self.spread_radius = float(spread_radius)
        self.centers = np.arange(n, dtype=np.int64) if centers is None else np.asarray(centers, dtype=np.int64)
        self.point_levels = point_levels(self.index, seed).astype(np.int64)
        top = top_level(self.sizes, self.half)
        self.stack = build_levels(self.points, self.point_levels, max(self.radius, self.spread_radius), top)
        # the centers in the stack's row order (neighbors in that order share rows and levels)
        rank = np.empty(n, dtype=np.int64)
        level0 = self.stack.rows[: self.stack.point_start[1]]
        rank[level0] = np.arange(n, dtype=np.int64)
        self._perm = np.argsort(rank[self.centers], kind="stable")
        self.order = self.centers[self._perm]
        c = len(self.order)
        self.levels = np.empty(c, dtype=np.int64)
        self.spread_starts = np.empty(c if spread_radius > 0.0 else 0, dtype=np.int64)
        self.spread_levels = None
        centers_xyz = tuple(np.ascontiguousarray(self.points[self.order, axis]) for axis in range(3))
        own = self.point_levels[self.order]
        self._centers_xyz = centers_xyz
        self._own = own
        if levels is not None:
            self.levels[:] = np.asarray(levels[0])[self._perm]
            self.spread_starts[:] = np.asarray(levels[1])[self._perm] if len(self.spread_starts) else 0
            return
        self._run(_LEVELS, self.radius, self.half, chosen=self.levels)
        if spread_radius > 0.0:
            spread_ball_levels = self.levels
            if spread_radius != radius:
                spread_ball_levels = np.empty(c, dtype=np.int64)
                self._run(_LEVELS, self.spread_radius, self.half, chosen=spread_ball_levels)
            np.maximum(spread_ball_levels - SPREAD_LEVEL_OFFSET, 0, out=self.spread_starts)

    def levels_in_center_order(self) -> np.ndarray:
        """The centers' levels (CCH ball), in the order of ``centers``."""
        return self._in_center_order(self.levels)

    def spread_starts_in_center_order(self) -> np.ndarray:
        """Where the centers' spread level searches start, in the order of ``centers`` (empty
        without a spread step)."""
        return self._in_center_order(self.spread_starts) if len(self.spread_starts) else self.spread_starts

    def spread_levels_in_center_order(self) -> np.ndarray:
        """The centers' spread levels ``L'_i``, in the order of ``centers``, once :meth:`spread` has run.

        Raises
        ------
        RuntimeError
            Before :meth:`spread`.
        """
        if self.spread_levels is None:
            raise RuntimeError("the spread levels are settled by the spread walk: call spread() first")
        return self._in_center_order(self.spread_levels)

    def _capacity(self) -> int:
        # chunk buffers of a walk on any level: its ranges, cut into chunks of CHUNK
        return int(self.stack.max_ranges + self.stack.point_start[1] // CHUNK + 1)

    def _kernel_stack(self):
        s = self.stack
        return Stack(s.stacked, s.levels, s.key_start, s.row_start_start, s.dense_start)

    def _run(self, mode, radius, bound, *, num=None, den=None, chosen=None, levels=None, own_bins=None,
             stacked_bins=None, table=None, scaled=None, own_scaled=None, neg_inv2=0.0, weight_scale=0.0,
             polynomial=False, hist=None):
        # _sampled_kernel over every center in tasks; what a mode does not use is an empty array
        empty_i = np.zeros(0, dtype=np.int64)
        empty_b = np.zeros(0, dtype=np.int32)
        empty_f = np.zeros(0)
        bounds, workers = task_bounds(len(self.order))
        if hist is None:
            hist = np.zeros((workers, 1, 1), dtype=np.int64)
        run_tasks(_sampled_kernel, bounds, workers, (
            mode, empty_i if num is None else num, empty_i if den is None else den,
            empty_i if chosen is None else chosen, *self._centers_xyz, self._own,
            empty_i if levels is None else levels, empty_b if own_bins is None else own_bins,
            empty_b if stacked_bins is None else stacked_bins,
            np.zeros((1, 1), dtype=np.int64) if table is None else table, empty_f if scaled is None else scaled,
            empty_f if own_scaled is None else own_scaled, neg_inv2, weight_scale, polynomial, bound, radius,
            self._kernel_stack(), self._capacity(),
        ), per_worker=(hist,))  # fmt: skip

    def _in_center_order(self, values):
        # values[t] belongs to self.order[t] = self.centers[self._perm[t]]
        out = np.empty(len(self.order), dtype=values.dtype)
        out[self._perm] = values
        return out

    def histogram(self, point_bins, bins: int) -> np.ndarray:
        """``U`` of step 4 over the centers (add ``U + U^T`` up over disjoint centers for H~).

        Parameters
        ----------
        point_bins : (n,) int
            The bin of every point, in ``[0, bins)``.
        bins : int

        Returns
        -------
        (bins, bins) int64
        """

        point_bins = np.asarray(point_bins, dtype=np.int64)
        stacked = np.ascontiguousarray(point_bins[self.stack.rows], dtype=np.int32)
        own_bins = np.ascontiguousarray(point_bins[self.order], dtype=np.int32)
        _, workers = task_bounds(len(self.order))
        partial = np.zeros((workers, bins, bins), dtype=np.int64)
        self._run(_HISTOGRAM, self.radius, 0, levels=self.levels, own_bins=own_bins, stacked_bins=stacked,
                  hist=partial)
        return partial.sum(axis=0)

    def information(self, point_bins, table) -> np.ndarray:
        """``S0`` of step 5 at the centers (in the order of ``centers``).

        Parameters
        ----------
        point_bins : (n,) int
        table : (k, k) float
            ``W = -log P`` of the whole cloud's ``H~`` (:func:`cchsal.regional.pair_information`).

        Returns
        -------
        (c,) float64
        """

        table = np.ascontiguousarray(table, dtype=np.float64)
        bits = fixed_point_bits(float(np.abs(table).max()), count_bound(self.sizes, self.half))
        fixed = np.rint(np.ldexp(table, bits)).astype(np.int64)
        point_bins = np.asarray(point_bins, dtype=np.int64)
        stacked = np.ascontiguousarray(point_bins[self.stack.rows], dtype=np.int32)
        own_bins = np.ascontiguousarray(point_bins[self.order], dtype=np.int32)
        c = len(self.order)
        num = np.empty(c, dtype=np.int64)
        den = np.empty(c, dtype=np.int64)
        self._run(_INFORMATION, self.radius, 0, num=num, den=den, levels=self.levels, own_bins=own_bins,
                  stacked_bins=stacked, table=fixed)
        return self._in_center_order(np.ldexp(num.astype(np.float64), -bits) / den)

    def spread(self, values, sigma, value_bound=None) -> np.ndarray:
        """``G`` of step 6 at the centers (in the order of ``centers``); sets :attr:`spread_levels`.

        Parameters
        ----------
        values : (n,) float
            ``S0`` of every point.
        sigma : float
            The Gaussian's sigma; the ball is ``spread_radius``.
        value_bound : float, optional
            Bound of ``|values|`` over the whole cloud (the fixed point); default theirs.

        Returns
        -------
        (c,) float64
        """

        values = np.asarray(values, dtype=np.float64)
        bound = spread_count_bound(self.sizes, self.neighbors)
        value_bits = fixed_point_bits(float(np.abs(values).max()) if value_bound is None else value_bound, bound)
        weight_bits = fixed_point_bits(1.0, bound)
        sigma = float(sigma)
        neg_inv2 = -0.5 / (sigma * sigma) if sigma * sigma > 0.0 else -np.inf
        polynomial = bool(self.spread_radius <= SMOOTH_CUTOFF * sigma and np.isfinite(neg_inv2))
        scaled = np.ascontiguousarray(np.ldexp(values[self.stack.rows], value_bits))
        own_scaled = np.ascontiguousarray(np.ldexp(values[self.order], value_bits))
        c = len(self.order)
        num = np.empty(c, dtype=np.int64)
        den = np.empty(c, dtype=np.int64)
        chosen = np.empty(c, dtype=np.int64)
        self._run(_SPREAD, self.spread_radius, self.neighbors, num=num, den=den, chosen=chosen,
                  levels=self.spread_starts, scaled=scaled, own_scaled=own_scaled, neg_inv2=neg_inv2,
                  weight_scale=math.ldexp(1.0, weight_bits), polynomial=polynomial)
        self.spread_levels = chosen
        own = values[self.order]
        out = fixed_point_mean(own, num, den, value_bits, weight_bits)
        return self._in_center_order(out)

