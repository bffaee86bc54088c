"""The tile tasks: tile files, and eqs. 1 and 5 (or the regional CCH) for one tile.

A tile's ordered pairs with a core center are the pairs within the core plus the pairs
from core points near the tile's edge to its halo points. :func:`tile_histogram` and
:func:`tile_saliency` count them with the kernel layer of :mod:`cchsal.cch` (the
self-join of :func:`cchsal.cch.self_histogram` / :func:`cchsal.cch.self_saliency_sums`
within the core, :func:`cchsal.cch.partial_histogram` /
:func:`cchsal.cch.partial_saliency_sums` from the border to the halo) and
:func:`cchsal.cch.saliency_from_sums` rounds S once, as :func:`cchsal.cch.cch_paper_saliency`
does for the whole cloud.

The engine's tasks visit every pair across a tile boundary once (:mod:`cchsal.tiling.cross`):
a tile takes only the halo points of tiles with a higher number ("upper" halo) and credits
both ends there (``symmetric=True``, :func:`tile_saliency_sums`). The regional CCH's two
steps after H (:func:`information_task`, :func:`spread_task`) are means over each core
point's ball of core + halo points (:func:`cchsal.regional.cooccurrence_sum` and
:func:`cchsal.smooth.gaussian_smooth` with ``centers=`` the core): fixed-point integer
sums with the whole cloud's bounds, so bit for bit the untiled values.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from cchsal.ball_sampling import SampledBalls
from cchsal.cch import (
    histogram_totals,
    partial_histogram,
    partial_saliency_sums,
    quantize_with_bounds,
    saliency_from_sums,
    self_histogram,
    self_saliency_sums,
)
from cchsal.neighbors import build_grid
from cchsal.settings import CCHSettings
from cchsal.regional import cooccurrence_sum
from cchsal.smooth import gaussian_smooth
from cchsal.tiling.cross import cross_histogram, cross_saliency_sums
from cchsal.tiling.executors import set_threads
from cchsal.tiling.layout import MARGIN, gap_to_outside


def tile_paths(work, tile: int) -> dict:
    """The files of one tile in the work directory, by role (core/halo coordinates and
    input indices, and the curvature and saliency that its tasks write)."""
    base = os.path.join(work, f"tile{tile:05d}")
    return {
        "core_xyz": base + ".core.xyz",
        "core_idx": base + ".core.idx",
        "halo_xyz": base + ".halo.xyz",
        "halo_idx": base + ".halo.idx",
        "halo_owner": base + ".halo.owner",
        "curvature": base + ".core.curvature",
        "saliency": base + ".core.saliency",
        "information": base + ".core.information",
        "kept": base + ".core.kept",
        "hsum": base + ".core.hsum",
        "side_idx": base + ".side.idx",
        "side_kept": base + ".side.kept",
        "side_hsum": base + ".side.hsum",
        "levels": base + ".core.levels",
    }


def _append(path, array):
    with open(path, "ab") as handle:
        np.ascontiguousarray(array).tofile(handle)


def write_tiles(source, layout, work, chunk_size) -> np.ndarray:
    """Stream ``source`` into the tile files of ``layout``: each point to its core tile and
    to the halo of every other tile within reach (with the tile that owns it). Returns the
    ``(n_tiles, 2)`` core and halo point counts."""
    counts = np.zeros((layout.n_tiles, 2), dtype=np.int64)
    for start, block in source.chunks(chunk_size):
        index = np.arange(start, start + len(block), dtype=np.int64)
        owners = layout.core_tiles(block)
        for tile, core_rows, halo_rows in layout.assign(block):
            paths = tile_paths(work, tile)
            if core_rows.size:
                _append(paths["core_xyz"], block[core_rows])
                _append(paths["core_idx"], index[core_rows])
                counts[tile, 0] += core_rows.size
            if halo_rows.size:
                _append(paths["halo_xyz"], block[halo_rows])
                _append(paths["halo_idx"], index[halo_rows])
                _append(paths["halo_owner"], owners[halo_rows])
                counts[tile, 1] += halo_rows.size
    return counts


def read_raw(path, dtype, columns=None) -> np.ndarray:
    """A raw array file written by :func:`write_tiles` or a task (empty if it is missing)."""
    if not os.path.exists(path):
        return np.zeros((0, columns) if columns else 0, dtype=dtype)
    data = np.fromfile(path, dtype=dtype)
    return data.reshape(-1, columns) if columns else data


#: Values per read of :func:`read_at` (8 MB of float64).
READ_VALUES = 1 << 20


def read_at(path, index, *, chunk: int = READ_VALUES) -> np.ndarray:
    """``values[index]`` of a float64 ``.npy`` of per-point values, read chunk by chunk.

    A tile's points are spread over the whole input order, so its indices reach nearly
    every page of the file: through a memory map, all of it (0.8 GB at 10^8 points) would
    become resident in this process, once per task running. Read in index order, a chunk
    at a time, only ``chunk`` values are held besides the result.
    """
    index = np.asarray(index, dtype=np.int64)
    order = np.argsort(index, kind="stable")
    wanted = index[order]
    out = np.empty(len(index))
    with open(path, "rb") as handle:
        version = np.lib.format.read_magic(handle)
        shape, fortran, dtype = (
            np.lib.format.read_array_header_1_0(handle) if version == (1, 0) else np.lib.format.read_array_header_2_0(handle)
        )
        if dtype != np.float64 or len(shape) != 1 or (len(wanted) and not 0 <= wanted[0] <= wanted[-1] < shape[0]):
            raise ValueError(f"{path}: not a float64 array of per-point values covering indices {wanted[:1]}..{wanted[-1:]}")
        offset = handle.tell()
        at = 0
        while at < len(wanted):
            start = int(wanted[at])
            stop = min(shape[0], start + chunk)
            end = int(np.searchsorted(wanted, stop, side="left"))
            handle.seek(offset + 8 * start)
            block = np.fromfile(handle, dtype=np.float64, count=stop - start)
            out[order[at:end]] = block[wanted[at:end] - start]
            at = end
    return out


@dataclass(frozen=True)
class TileCurvature:
    """How a tile fits ``curvature="auto"`` (:func:`cchsal.tiling.tile_curvature.curvature_task`).

    Attributes
    ----------
    mode : {"radius", "knn"}
        The untiled default's neighborhood: a ball of radius ``size`` or the ``size`` nearest.
    size : float
    refit_neighbors : int
        Nearest points of a refit (a ball too sparse for the fit, or a neighborhood not
        certified inside the tile's band).
    band : float
        First band width of the ``"knn"`` mode.
    centroid, anchor : (3,) float
        The cloud's centroid (the normals' orientation) and the point far off in x that puts
        a tile's row grid on the whole cloud's origin.
    """

    mode: str
    size: float
    refit_neighbors: int
    band: float = 0.0
    centroid: tuple = (0.0, 0.0, 0.0)
    anchor: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TileTask:
    """Everything a task needs to process one tile (small, picklable).

    ``settings`` are the run's CCH settings (:class:`cchsal.settings.CCHSettings`: radius,
    bins, quantization, spread), the same for every tile; ``curvature`` is set for the
    ``curvature="auto"`` pass only; ``bounds`` once the curvature range is known.
    """

    tile: int
    work: str
    rectangle: tuple
    axes: tuple
    n_core: int
    n_halo: int
    settings: CCHSettings
    curvature_path: str
    threads: object  # int, None, or dict worker address -> int
    bounds: tuple = (0.0, 0.0)
    halo_width: float = 0.0
    curvature: TileCurvature | None = None
    values_path: str = ""
    count_bound: int = 1
    value_bound: float = 0.0
    level_sizes: tuple = ()

    @property
    def radius(self) -> float:
        """The CCH ball radius r (``settings.radius``)."""
        return self.settings.radius

    @property
    def bins(self) -> int:
        """The number of bins k (``settings.bins``)."""
        return self.settings.bins

    def load(self, *, with_halo=True):
        """The tile's core points and input indices, followed by its halo's unless not ``with_halo``."""
        paths = tile_paths(self.work, self.tile)
        core = read_raw(paths["core_xyz"], np.float64, 3)
        core_index = read_raw(paths["core_idx"], np.int64)
        if not with_halo:
            return core, core_index
        halo, halo_index = self.load_halo()
        return np.concatenate([core, halo]), np.concatenate([core_index, halo_index])

    def load_halo(self):
        """The halo's points and input indices."""
        paths = tile_paths(self.work, self.tile)
        return read_raw(paths["halo_xyz"], np.float64, 3), read_raw(paths["halo_idx"], np.int64)

    def upper_halo(self):
        """Rows of the halo owned by tiles with a higher number (this tile visits their pairs)."""
        owners = read_raw(tile_paths(self.work, self.tile)["halo_owner"], np.int64)
        return np.flatnonzero(owners > self.tile)

    def point_values(self, path, index):
        """Values of a per-point ``.npy`` at these input indices (:func:`read_at`)."""
        return read_at(path, index)

    def point_bins(self, index):
        """Bins of the points of these input indices, with the task's global bounds."""
        return quantize_with_bounds(self.point_values(self.curvature_path, index), self.bins, *self.bounds)


# The tile kernels. A tile's ordered pairs with a core center are the pairs within the core
# (a self-join: each unordered pair visited once and credited to both ends, as
# cch_paper_saliency does for the whole cloud) plus the pairs from core points near the border
# to halo points (the general kernels, halo points as neighbors only). Halo-halo pairs
# are never visited. Measured at 1M bunny points, r = 4 %, one thread: 33 CPU s through
# partial_histogram + partial_saliency on the whole tile (every ordered pair visited from
# its center), 11 s for cch_paper_saliency's self-join.


def _border(core, rectangle, axes, radius):
    """Core points within ``radius`` of the tile's edge: the only ones with halo neighbors."""
    inner = -gap_to_outside(core, rectangle, axes, -radius * (1.0 + MARGIN))
    return np.flatnonzero(inner >= 0.0)


def tile_histogram(core, core_bins, halo, halo_bins, radius, bins: int, *, border=None, symmetric=False) -> np.ndarray:
    """Eq. 1 over the centers ``core`` against ``core`` and ``halo``.

    Parameters
    ----------
    core : (c, 3) float
        The tile's own points.
    core_bins : (c,) int
        Their bins, in ``[0, bins)``.
    halo : (h, 3) float
        Every other point within ``radius`` of a core point (more do no harm); with
        ``symmetric``, those of the tiles with a higher number only.
    halo_bins : (h,) int
    radius : float
    bins : int
    border : (b,) int, optional
        Rows of ``core`` that may have halo neighbors (default: all).
    symmetric : bool
        Count each core-halo pair in both orders (:func:`cchsal.tiling.cross.cross_histogram`):
        the tile then stands for the halo's ends of its pairs too.

    Returns
    -------
    H : (bins, bins) int64
        ``H[m, c]`` = ordered pairs ``(i, j)`` with ``i`` a core point of bin m and ``j``
        a core or halo point of bin c within ``radius`` (``j = i`` included), plus with
        ``symmetric`` the reversed core-halo pairs. Summed over tiles whose cores
        partition a cloud (each with its full halo, or each with its upper halo and
        ``symmetric``), it is the H of eq. 1.

    Raises
    ------
    ValueError, TypeError
        As :func:`cchsal.cch.self_histogram` and :func:`cchsal.cch.partial_histogram`.
    """
    core_bins = np.asarray(core_bins, dtype=np.int64)
    histogram = self_histogram(build_grid(core, radius), core_bins, bins)
    if len(halo):
        rows = np.arange(len(core)) if border is None else border
        if len(rows):
            count = cross_histogram if symmetric else partial_histogram
            histogram += count(core[rows], core_bins[rows], build_grid(halo, radius), halo_bins, bins)
    return histogram


def tile_saliency(core, core_bins, halo, halo_bins, radius, histogram, *, border=None, totals=None) -> np.ndarray:
    """Eq. 5 for the points ``core`` against ``core`` and ``halo``, from the global H.

    Parameters
    ----------
    core, core_bins, halo, halo_bins, radius, border
        As in :func:`tile_histogram` (``halo``: every point within ``radius`` of the core).
    histogram : (k, k) int64
        The global H (the sum of all tiles' :func:`tile_histogram`).
    totals : (int, int), optional
        ``(H.sum(), count_nonzero(H))``, so that each tile need not recompute them.

    Returns
    -------
    saliency : (c,) float64
        Bit-identical to :func:`cchsal.cch.cch_paper_saliency` at these points: the kept counts
        and H sums of eq. 5 are integers, added up exactly, and rounded once.

    Raises
    ------
    ValueError, TypeError
        As :func:`cchsal.cch.self_saliency_sums`.
    """
    core_bins = np.asarray(core_bins, dtype=np.int64)
    totals = histogram_totals(histogram) if totals is None else totals
    # the self-join within the core, then the core points near the edge against the halo:
    # disjoint neighbor sets, so their integer sums add up to the untiled ones
    kept, hsum = self_saliency_sums(build_grid(core, radius), core_bins, histogram, totals=totals, halo=len(halo))
    rows = np.arange(len(core)) if border is None else border
    if len(halo) and len(rows):
        k_halo, h_halo = partial_saliency_sums(core[rows], core_bins[rows], build_grid(halo, radius), halo_bins, histogram)
        kept[rows] += k_halo
        hsum[rows] += h_halo
    return saliency_from_sums(kept, hsum, *totals)


def tile_saliency_sums(core, core_bins, halo, halo_bins, radius, histogram, *, border=None, totals=None, kept=None):
    """The integer sums of eq. 5 for a tile, each core-halo pair credited to both ends.

    Parameters
    ----------
    core, core_bins, halo, halo_bins, radius, border, histogram, totals
        As in :func:`tile_saliency`; ``halo`` the upper halo (the points of the tiles
        with a higher number within ``radius`` of the core).
    kept : (k, k) int64, optional
        :func:`cchsal.cch.kept_counts` of ``histogram``, to reuse.

    Returns
    -------
    core_kept, core_hsum : (c,) int64
        Per core point, over its core neighbors and its upper-halo neighbors.
    halo_kept, halo_hsum : (h,) int64
        Per halo point, over its neighbors in this core. Summed with the halo point's own
        tile's ``core_*`` and the other tiles' ``halo_*`` for it, they are the sums of
        :func:`cchsal.cch.self_saliency_sums` on the whole cloud.

    Raises ValueError or TypeError as :func:`cchsal.cch.self_saliency_sums` does.
    """
    core_bins = np.asarray(core_bins, dtype=np.int64)
    totals = histogram_totals(histogram) if totals is None else totals
    core_kept, core_hsum = self_saliency_sums(
        build_grid(core, radius), core_bins, histogram, totals=totals, halo=len(halo)
    )
    halo_kept = np.zeros(len(halo), dtype=np.int64)
    halo_hsum = np.zeros(len(halo), dtype=np.int64)
    rows = np.arange(len(core)) if border is None else border
    if len(halo) and len(rows):
        kept = kept_counts(histogram) if kept is None else kept
        ck, ch, halo_kept, halo_hsum = cross_saliency_sums(
            core[rows], core_bins[rows], build_grid(halo, radius), np.asarray(halo_bins, dtype=np.int64), kept
        )
        core_kept[rows] += ck
        core_hsum[rows] += ch
    return core_kept, core_hsum, halo_kept, halo_hsum


def _tile_inputs(task, *, upper=False):
    core, core_index = task.load(with_halo=False)
    halo, halo_index = task.load_halo()
    if upper:
        rows = task.upper_halo()
        halo, halo_index = halo[rows], halo_index[rows]
    bins = task.point_bins(np.concatenate([core_index, halo_index]))
    border = _border(core, task.rectangle, task.axes, task.radius)
    return core, bins[: len(core)], halo, bins[len(core) :], border, halo_index


def _sampled_balls(task, points, index, n_core, *, levels: bool):
    """The sampled balls (:class:`cchsal.ball_sampling.SampledBalls`) of the tile's core points,
    their levels read from the tile's file once the histogram pass has written them."""
    settings = task.settings
    given = None
    if levels:
        both = read_raw(tile_paths(task.work, task.tile)["levels"], np.int8).astype(np.int64)
        given = (both[:n_core], both[n_core:])
    return SampledBalls(
        points, index, settings.radius, settings.spread_radius, settings.neighbors, np.asarray(task.level_sizes),
        centers=np.arange(n_core), seed=settings.seed, levels=given,
    )  # fmt: skip


def histogram_task(task: TileTask) -> np.ndarray:
    """Pass 1 on one tile: its partial H, each pair across tiles counted by the lower tile; with
    sampled balls, ``U`` of its core points' balls (the driver adds ``U + U^T`` up)."""
    set_threads(task.threads)
    if task.settings.neighbors is not None:
        points, index, n_core = _tile_points(task)
        balls = _sampled_balls(task, points, index, n_core, levels=False)
        np.concatenate([balls.levels_in_center_order(), balls.spread_starts_in_center_order()]).astype(np.int8).tofile(
            tile_paths(task.work, task.tile)["levels"]
        )
        return balls.histogram(task.point_bins(index), task.bins)
    core, core_bins, halo, halo_bins, border, _ = _tile_inputs(task, upper=True)
    return tile_histogram(core, core_bins, halo, halo_bins, task.radius, task.bins, border=border, symmetric=True)


def saliency_task(task: TileTask, histogram, totals=None, kept=None) -> int:
    """Pass 2 on one tile (the paper's eq. 5): the integer sums of its core points, and of the
    upper-halo points over their pairs into this core, written to the tile's files."""
    set_threads(task.threads)
    core, core_bins, halo, halo_bins, border, halo_index = _tile_inputs(task, upper=True)
    core_kept, core_hsum, halo_kept, halo_hsum = tile_saliency_sums(
        core, core_bins, halo, halo_bins, task.radius, histogram, border=border, totals=totals, kept=kept
    )
    paths = tile_paths(task.work, task.tile)
    core_kept.tofile(paths["kept"])
    core_hsum.tofile(paths["hsum"])
    touched = np.flatnonzero(halo_kept)  # a pair that is not kept adds 0 to both sums
    halo_index[touched].tofile(paths["side_idx"])
    halo_kept[touched].tofile(paths["side_kept"])
    halo_hsum[touched].tofile(paths["side_hsum"])
    return task.n_core


def _centers(n_core, n_points):
    """The centers of a tile's ball walk, its core being the first ``n_core`` of ``n_points``.

    None (every point, each pair once and credited to both ends: about ``(core + halo) / 2``
    balls) while the halo is smaller than the core; else the core points alone, each walking
    its whole ball (``core`` balls). Either way the core's integer sums, hence its values,
    are the same bits (their balls lie within the tile and its halo); the halo's values of
    a walk over every point are partial and dropped.
    """
    return None if n_points - n_core < n_core else np.arange(n_core)


def _tile_points(task):
    core, core_index = task.load(with_halo=False)
    halo, halo_index = task.load_halo()
    return np.concatenate([core, halo]), np.concatenate([core_index, halo_index]), len(core)


def information_task(task: TileTask, table) -> int:
    """The regional CCH's first step on one tile: the mean of ``table[b_i, b_j]`` over the ball
    of every core point (core + halo neighbors), written to the tile's file."""
    set_threads(task.threads)
    points, index, n_core = _tile_points(task)
    if task.settings.neighbors is not None:
        values = _sampled_balls(task, points, index, n_core, levels=True).information(task.point_bins(index), table)
        values.tofile(tile_paths(task.work, task.tile)["information"])
        return task.n_core
    grid = build_grid(points, task.settings.grid_radius)
    # the whole cloud's count bound: the same fixed point as untiled, hence the same bits
    values = cooccurrence_sum(
        points, task.point_bins(index), table, task.radius, mean=True, grid=grid, centers=_centers(n_core, len(points)),
        count_bound=task.count_bound,
    )[:n_core]
    values.tofile(tile_paths(task.work, task.tile)["information"])
    return task.n_core


def spread_task(task: TileTask) -> int:
    """The regional CCH's spread on one tile: the Gaussian mean (sigma ``task.settings.sigma``) of the
    per-point values of ``task.values_path`` around every core point, written as its saliency."""
    set_threads(task.threads)
    points, index, n_core = _tile_points(task)
    values = task.point_values(task.values_path, index)
    if task.settings.neighbors is not None:
        balls = _sampled_balls(task, points, index, n_core, levels=True)
        balls.spread(values, task.settings.sigma, task.value_bound).tofile(tile_paths(task.work, task.tile)["saliency"])
        return task.n_core
    grid = build_grid(points, task.settings.grid_radius)
    saliency = gaussian_smooth(
        points, values, task.settings.sigma, grid=grid, centers=_centers(n_core, len(points)), value_bound=task.value_bound,
        count_bound=task.count_bound,
    )[:n_core]
    saliency.tofile(tile_paths(task.work, task.tile)["saliency"])
    return task.n_core
