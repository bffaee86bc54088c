"""Tile layout of the tiled engine: slabs along the longest axis, tiles across them.

A :class:`TileLayout` cuts space into ``nx`` slabs along the cloud's longest axis and
each slab into ``ny`` tiles along the second longest; :meth:`TileLayout.assign` sends
every point to its own (core) tile and to the halo of every other tile within the halo
width. :func:`plan_layout` places the cuts: at weighted quantiles of a sample
(``"balanced"``: each sample point weighs its neighbor count, :func:`pair_weights`, so
that tiles hold about equal numbers of pairs, which is what their tasks cost) or evenly
over the bounding box (``"grid"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cchsal.neighbors import neighbor_counts

#: With ``tiles="auto"``, at most about this many core points per tile. A task then holds
#: some 250 bytes per tile point (coordinates, grid, bins, kernel buffers) plus the k x k
#: histograms: about 0.6-0.8 GB with its halo, well inside 2 GB per worker.
TILE_TARGET_POINTS = 2_000_000
#: How :func:`plan_layout` places the cuts.
SPLITS = ("balanced", "grid")
#: Points of the sample whose neighbor counts weigh the "balanced" cuts.
WEIGHT_SAMPLE_POINTS = 50_000
#: Relative margin added to every halo and band width: a superset of the needed points is
#: harmless (only core points are centers), a missing one is not.
MARGIN = 1e-6


@dataclass(frozen=True)
class TileLayout:
    """Tiles as ``nx`` slabs along axis ``axes[0]``, each cut into ``ny`` along ``axes[1]``.

    Slab ``i`` covers ``[X_i, X_{i+1})`` with ``X_0 = -inf``, ``X_nx = +inf`` and the inner
    boundaries ``x_cuts``; tile ``(i, j)`` of it covers ``[Y_ij, Y_i,j+1)`` with the inner
    boundaries ``y_cuts[i]``. Tile number ``t = i * ny + j``.
    """

    axes: tuple
    x_cuts: np.ndarray
    y_cuts: np.ndarray
    halo: float

    @property
    def nx(self) -> int:
        return self.x_cuts.shape[0] + 1

    @property
    def ny(self) -> int:
        return self.y_cuts.shape[1] + 1

    @property
    def n_tiles(self) -> int:
        return self.nx * self.ny

    def rectangle(self, tile: int) -> tuple:
        """``(u_lo, u_hi, v_lo, v_hi)`` of the tile's core, infinite on the outer sides."""
        i, j = divmod(tile, self.ny)
        xs = np.concatenate(([-np.inf], self.x_cuts, [np.inf]))
        ys = np.concatenate(([-np.inf], self.y_cuts[i], [np.inf]))
        return float(xs[i]), float(xs[i + 1]), float(ys[j]), float(ys[j + 1])

    def core_tiles(self, block) -> np.ndarray:
        """The tile whose core holds each point of ``block``, ``(m,)`` int64."""
        u = block[:, self.axes[0]]
        v = block[:, self.axes[1]]
        slab = np.searchsorted(self.x_cuts, u, side="right")
        within = np.empty(len(block), dtype=np.int64)
        for i in np.unique(slab):
            rows = slab == i
            within[rows] = np.searchsorted(self.y_cuts[i], v[rows], side="right")
        return slab.astype(np.int64) * self.ny + within

    def assign(self, block):
        """Yield ``(tile, core_rows, halo_rows)`` for the tiles that a block touches."""
        u = block[:, self.axes[0]]
        v = block[:, self.axes[1]]
        h = self.halo
        core_i = np.searchsorted(self.x_cuts, u, side="right")
        i_min = np.searchsorted(self.x_cuts, u - h, side="left")
        i_max = np.searchsorted(self.x_cuts, u + h, side="right")
        for i in range(self.nx):
            rows = np.flatnonzero((i_min <= i) & (i_max >= i))
            if rows.size == 0:
                continue
            cuts = self.y_cuts[i]
            vi = v[rows]
            core_j = np.searchsorted(cuts, vi, side="right")
            j_min = np.searchsorted(cuts, vi - h, side="left")
            j_max = np.searchsorted(cuts, vi + h, side="right")
            in_core_slab = core_i[rows] == i
            for j in range(self.ny):
                reach = (j_min <= j) & (j_max >= j)
                if not reach.any():
                    continue
                is_core = reach & in_core_slab & (core_j == j)
                yield i * self.ny + j, rows[is_core], rows[reach & ~is_core]


def _factor_pair(n_tiles, extent_u, extent_v):
    """``(nx, ny)`` with ``nx * ny == n_tiles`` and tiles closest to square."""
    best = None
    for nx in range(1, n_tiles + 1):
        if n_tiles % nx:
            continue
        ny = n_tiles // nx
        aspect = abs(math.log(max(extent_u, 1e-300) / nx) - math.log(max(extent_v, 1e-300) / ny))
        if best is None or aspect < best[0]:
            best = (aspect, nx, ny)
    return best[1], best[2]


def pair_weights(sample, radius):
    """An even sub-sample of ``sample`` and each of its points' neighbor count within ``radius`` in it.

    The count is proportional to the point's neighbor count in the cloud (the density of the
    sub-sample times the ball), and a tile's tasks cost about the sum of its points'
    counts: the pairs they visit.

    Parameters
    ----------
    sample : (m, 3) float
        An even sample of the cloud.
    radius : float
        Ball radius of the pairs.

    Returns
    -------
    points : (s, 3) float
        At most about :data:`WEIGHT_SAMPLE_POINTS` of the sample, evenly strided.
    weights : (s,) float64
        Their neighbor counts within the sub-sample (each point counts itself: >= 1).
    """
    stride = max(1, math.ceil(len(sample) / WEIGHT_SAMPLE_POINTS))
    points = np.ascontiguousarray(sample[::stride])
    if len(points) == 0:
        return points, np.zeros(0)
    return points, neighbor_counts(points, radius).astype(np.float64)


def _cuts(values, weights, parts):
    """``parts - 1`` cuts of ``values`` into parts of equal weight (equal counts without weights)."""
    fractions = np.arange(1, parts) / parts
    if weights is None:
        return np.quantile(values, fractions)
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(weights[order])
    at = np.searchsorted(cumulative, fractions * cumulative[-1], side="left")
    return values[order][np.minimum(at, len(values) - 1)]


def plan_layout(tiles, n, n_workers, lo, hi, sample, halo, split, weights=None) -> TileLayout:
    """Cut the bounding box ``[lo, hi]`` into tiles along its two longest axes.

    Parameters
    ----------
    tiles : "auto" or int
        Number of tiles; ``"auto"``: at most about :data:`TILE_TARGET_POINTS` core points
        per tile, at least one tile per worker, a multiple of ``n_workers``.
    n : int
        Points in the cloud.
    n_workers : int
    lo, hi : (3,) float
        The cloud's bounding box.
    sample : (m, 3) float
        An even sample of the points ("balanced" places the cuts at its quantiles).
    halo : float
        Width of every tile's halo.
    split : {"balanced", "grid"}
    weights : (m,) float, optional
        Weight of each sample point for the "balanced" cuts (:func:`pair_weights`);
        default equal weights (equal point counts).

    Returns
    -------
    TileLayout
    """
    extent = hi - lo
    order = np.argsort(-extent, kind="stable")
    a0, a1 = int(order[0]), int(order[1])
    if tiles == "auto":
        # One tile per worker at least, and no more than memory asks for: each cut costs
        # the pairs across it twice (once from each side, outside the self-join), about
        # 15 % of the pair work per cut through a 1M bunny at r = 4 %.
        wanted = max(math.ceil(n / TILE_TARGET_POINTS), n_workers)
        wanted = math.ceil(wanted / n_workers) * n_workers
        ratio = max(extent[a0], 1e-300) / max(extent[a1], 1e-300)
        nx = int(min(wanted, max(1, round(math.sqrt(wanted * ratio)))))
        ny = math.ceil(wanted / nx)
    else:
        nx, ny = _factor_pair(tiles, extent[a0], extent[a1])
    u, v = sample[:, a0], sample[:, a1]
    if split == "grid":
        x_cuts = lo[a0] + extent[a0] * np.arange(1, nx) / nx
    else:
        x_cuts = _cuts(u, weights, nx) if len(u) else np.zeros(nx - 1)
    x_cuts = np.asarray(x_cuts, dtype=np.float64)
    y_cuts = np.empty((nx, ny - 1))
    slab = np.searchsorted(x_cuts, u, side="right")
    for i in range(nx):
        rows = slab == i
        vi = v[rows]
        if split == "grid" or vi.size == 0:
            y_cuts[i] = lo[a1] + extent[a1] * np.arange(1, ny) / ny
        else:
            y_cuts[i] = _cuts(vi, None if weights is None else weights[rows], ny)
    return TileLayout(axes=(a0, a1), x_cuts=x_cuts, y_cuts=y_cuts, halo=halo)


def gap_to_outside(points, rectangle, axes, width) -> np.ndarray:
    """Distance from each point to the outside of the tile rectangle grown by ``width``."""
    u_lo, u_hi, v_lo, v_hi = rectangle
    u = points[:, axes[0]]
    v = points[:, axes[1]]
    return np.minimum.reduce([u - (u_lo - width), (u_hi + width) - u, v - (v_lo - width), (v_hi + width) - v])
