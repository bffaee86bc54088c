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
4. **Histogram (eq. 1)** on the CCH ball ``|p_j - p_i| <= r`` with ``m = ceil(M / 2)``:
   ``U[m', n'] = sum_i ([b_i = m' = n'] + 2^{L_i} #{j in A(i) : b_i = m', b_j = n'})`` (a
   Horvitz-Thompson estimate of H, in integers), then ``H~ = U + U^T`` (both orders of a
   pair estimate the same count) and ``P = H~ / sum H~``.
5. **Information**, on the same samples: ``S0_i = (W[b_i, b_i] + 2^{L_i} sum_{j in A(i)}
   W[b_i, b_j]) / (1 + 2^{L_i} |A(i)|)`` with ``W = -log P``: the ball mean of the exact
   walk with the ball replaced by its sample, a ratio of two estimates at one level.
6. **Spread** on the spread's ball ``|p_j - p_i| <= 2 sigma`` with ``m = M`` (its own
   levels ``L'_i`` and samples ``A'(i)``): ``G_i = (S0_i + 2^{L'_i} sum_{j in A'(i)} w_ij
   S0_j) / (1 + 2^{L'_i} sum_{j in A'(i)} w_ij)``, ``w_ij = exp(-|p_i - p_j|^2 / (2 sigma^2))``.

So a ball reads at most ``M`` neighbors besides its center (the histogram and the
information at most ``M / 2``): the spread is the step whose output varies least from
point to point, so its sampling noise weighs most in the result (docs/neighbors.md:
``(M/2, M)`` agrees with the exact result nearly as well as ``(M, M)`` at 3/4 of the reads).
The sums are the fixed-point integer sums of the exact walks (each term rounded once, then
times ``2^{L_i}``, a shift), so they do not depend on the order of the terms: the result is
the same bit for bit whatever the number of threads and on any tile whose halo holds every
center's ball. ``M / 2`` at least the largest ball (every ``L_i = 0``) reads every pair, and
the estimate is the exact regional CCH up to the rounding of ``W`` (``U + U^T = 2H``).

Why this design. The sample cannot be drawn by enumerating the ball and keeping a hashed
share of its pairs: that still visits every pair. Nested levels, each with its own row
grid (about 2N points in all), let a center walk only its level's share of the ball, about
``M`` to ``2M`` candidates, at a cost independent of the ball's size. The level is chosen
from the exact counts at the levels (not from a density estimate): a pure function of the
point set, the indices and the seed, so tiles and threads agree, and the bound ``M`` holds
for every ball, not on average.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from cchsal._validate import as_points
from cchsal.neighbors import build_grid, check_radius

__all__ = ["LEVEL_ROW_RADII", "LevelStack", "MAX_LEVEL", "build_levels", "check_neighbors", "check_seed", "count_bound", "level_sizes", "point_hashes", "point_levels", "top_level"]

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


#: Rows of the level grids, in radii: rows of side ``r`` (the exact walks' are ``r / 2``). A
#: sampled ball holds a few hundred points, so a row lookup (two binary searches) costs
#: more than the candidates a finer row would spare.
LEVEL_ROW_RADII = 1.0


@dataclass(frozen=True)
class LevelStack:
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
    xs, ys, zs : (T,) float64
    rows : (T,) int64
        The row, in the points the stack was built from, of every stacked point.
    levels : (T,) int64
        The level ``l_j`` of every stacked point.
    point_start, key_start, row_start_start, dense_start : (top + 2,) int64
    row_keys, row_start, dense_rows : int64
    origin_y, origin_z, cell : float
    ny, nz : int
        The row geometry, shared by every level.
    max_ranges : int
        Range buffer size of a walk of radius ``radius`` on any level.
    """

    radius: float
    top: int
    xs: np.ndarray
    ys: np.ndarray
    zs: np.ndarray
    rows: np.ndarray
    levels: np.ndarray
    point_start: np.ndarray
    key_start: np.ndarray
    row_start_start: np.ndarray
    dense_start: np.ndarray
    row_keys: np.ndarray
    row_start: np.ndarray
    dense_rows: np.ndarray
    origin_y: float
    origin_z: float
    cell: float
    ny: int
    nz: int
    max_ranges: int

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
    return LevelStack(
        radius=radius, top=top, **stacked,
        **{f"{name}_start" if name != "row_start" else "row_start_start": np.array(value, dtype=np.int64)
           for name, value in starts.items()},
        origin_y=grid.origin_y, origin_z=grid.origin_z, cell=grid.cell, ny=grid.ny, nz=grid.nz,
        max_ranges=grid.max_ranges(),
    )  # fmt: skip
