"""The tiled engine's driver: :func:`tiled_cch`, the passes from scan to assembly.

Data flow (the driver streams, the tasks hold one tile):

1. **Scan** the source once in chunks (:mod:`cchsal.tiling.sources`): point count,
   bounding box, centroid, a strided sample for the tile boundaries, and the curvature
   if it is given.
2. **Tile** (:mod:`cchsal.tiling.layout`, :func:`cchsal.tiling.tasks.write_tiles`): a
   second streaming pass writes every point to its core tile and to the halo of every
   other tile within reach, as raw ``float64`` coordinates and ``int64`` input indices in
   a work directory (one set of files per tile, read only by its own tasks; the
   curvature of all points sits in one ``.npy`` that tasks memory-map and gather from).
3. **Curvature** (``curvature="auto"``, :mod:`cchsal.tiling.tile_curvature`): the
   untiled default fit, per tile.
4. **Quantize** with the global range (:mod:`cchsal.tiling.selection`); **histogram**
   pass (partial H per tile, each pair across tiles counted once, by the lower tile;
   summed in a tree on the cluster).
5. ``method="cch-paper"``: **saliency** pass (eq. 5's integer sums per core point, and per
   upper-halo point over its pairs into the tile), added up per point and rounded once in
   the assembly. ``method="cch"`` (the regional default): **information** pass (the mean
   of ``-log P`` over each core point's ball), gathered into one per-point file, then the
   **spread** pass (the Gaussian mean of that field around each core point);
   :mod:`cchsal.tiling.tasks`.
6. **Assemble** S in input order (an array, a memory map, or a ``sink`` that streams it
   into a file, :func:`cchsal.tiling.saliency_file`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from cchsal._leftovers import remove_stale_tile_folders, write_owner
from cchsal._validate import one_of, positive_int
from cchsal.cch import histogram_totals, kept_counts, saliency_from_sums
from cchsal.curvature import MIN_BALL_POINTS, MIN_FIT_POINTS, spacing_sampling
from cchsal.defaults import CLIP_PERCENTILES, SPREAD_FRACTION
from cchsal.regional import pair_information
from cchsal.ball_sampling import check_neighbors, level_sizes
from cchsal.settings import CCHSettings, check_cch_options, resolve_cch_settings, settings_or_options
from cchsal.errors import InputError
from cchsal.tiling.executors import DaskExecutor, StartingExecutor
from cchsal.tiling.layout import MARGIN, SPLITS, pair_weights, plan_layout
from cchsal.tiling.selection import ValueReader, chunk_ranges, percentiles_by_selection
from cchsal.tiling.sources import CHUNK_POINTS, CurvatureValues, open_source
from cchsal.tiling.tasks import (
    TileCurvature,
    TileTask,
    histogram_task,
    information_task,
    read_raw,
    saliency_task,
    spread_task,
    tile_paths,
    write_tiles,
)
from cchsal.tiling.tile_curvature import (
    band_guess,
    curvature_task,
    default_neighborhood,
    fit_at,
    streaming_neighborhoods,
)

#: Size of the strided sample that places the "balanced" tile boundaries.
_SAMPLE_POINTS = 200_000
#: The methods the engine runs: the regional CCH (cchsal's default) and the paper's.
TILED_METHODS = ("cch", "cch-paper")


@dataclass
class TiledResult:
    """What a tiled run computed and how.

    Attributes
    ----------
    saliency : (n,) float64 or None
        Eq. 5 per point in input order (None when :func:`saliency_file` wrote it to a file).
    curvature : (n,) float64 or None
        The curvature that was quantized, in input order, when ``saliency`` is returned in
        memory and ``out`` was not given; else None.
    histogram : (k, k) int64
        The global H of eq. 1, the sum of the tiles' partial histograms.
    method : str
        ``"cch"`` (the regional CCH) or ``"cch-paper"`` (eq. 5).
    n_points : int
    radius : float
        Ball radius r used.
    bins : int
        Number of bins k.
    bounds : (float, float)
        Curvature range of the quantization (min/max, or the clip percentiles).
    n_tiles : int
        Tiles of the layout (empty ones included).
    tile_points : (n_tiles, 2) int64
        Core and halo point count of every tile.
    curvature_refits : int
        Points refitted over their exact nearest points (``curvature="auto"``): a ball
        too sparse for the fit, as untiled, or a k-nearest neighborhood not certified
        inside the tile's band.
    curvature_global_refits : int
        Of those, the points whose neighbors reached beyond the tile's halo.
    timings : dict of str to float
        Wall seconds per phase: scan, tile, curvature, quantize, histogram, saliency,
        assemble (and cluster start-up when this call started one).
    n_workers : int
        Workers that ran the tasks (1 for ``scheduler="sync"``).
    """

    saliency: np.ndarray | None
    curvature: np.ndarray | None
    histogram: np.ndarray
    method: str
    n_points: int
    radius: float
    bins: int
    bounds: tuple
    n_tiles: int
    tile_points: np.ndarray
    curvature_refits: int = 0
    curvature_global_refits: int = 0
    timings: dict = field(default_factory=dict)
    n_workers: int = 1


#: Fewest points a tile of an explicit ``tiles`` count may hold, and the most tiles a run takes:
#: each tile writes a few files and carries a halo, so tiny tiles only multiply that cost.
MIN_TILE_POINTS = 500
MAX_TILES = 10_000


def _check_options(curvature, cch_options, tiles, split, chunk_size, method):
    """Every option alone, before the source is opened."""
    one_of(method, "method", TILED_METHODS)
    check_cch_options(**cch_options)
    one_of(split, "split", SPLITS)
    if not (isinstance(tiles, str) and tiles == "auto"):
        if isinstance(tiles, str) or not isinstance(tiles, numbers.Integral):
            raise TypeError(f"tiles must be 'auto' or a positive integer; got {tiles!r}")
        positive_int(tiles, "tiles")
        if tiles > MAX_TILES:
            raise ValueError(f"tiles={tiles:,} is more than the {MAX_TILES:,} tiles the engine runs")
    positive_int(chunk_size, "chunk_size")
    if isinstance(curvature, str) and curvature != "auto" and not os.path.splitext(curvature)[1]:
        raise ValueError(f"curvature must be 'auto', an (n,) array or a path to a .npy file; got {curvature!r}")


def _method_settings(settings: CCHSettings, method: str) -> CCHSettings:
    """``settings`` as ``method`` reads them: the paper's CCH has no spread step."""
    if method == "cch-paper":
        return dataclasses.replace(settings, spread=None)
    if settings.spread is None:
        raise ValueError("settings.spread is None (the paper's CCH settings); method 'cch' needs a spread >= 0")
    return settings


@dataclass
class _Scan:
    lo: np.ndarray
    hi: np.ndarray
    centroid: np.ndarray
    sample: np.ndarray
    spacing_sample: np.ndarray | None
    curvature_range: tuple

    @property
    def diagonal(self) -> float:
        """The bounding-box diagonal of the whole cloud."""
        return float(np.linalg.norm(self.hi - self.lo))


def _scan(source, given, chunk_size, curvature_out, spacing_stride=None) -> _Scan:
    """Pass 1: count, bounding box, centroid, samples; copy given curvature to the work file."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    total = np.zeros(3)
    stride = max(1, math.ceil(source.n / _SAMPLE_POINTS))
    sample, spacing = [], []
    g_lo, g_hi = np.inf, -np.inf
    bad_curvature = 0
    bad_points = 0
    for start, block in source.chunks(chunk_size):
        bad_points += int((~np.isfinite(block)).any(axis=1).sum())
        lo = np.minimum(lo, block.min(axis=0))
        hi = np.maximum(hi, block.max(axis=0))
        total += block.sum(axis=0)
        # copies: a strided view would keep its whole chunk alive (2.4 GB of chunks at 10^8 points)
        sample.append(block[(-start) % stride :: stride].copy())
        if spacing_stride is not None:
            spacing.append(block[(-start) % spacing_stride :: spacing_stride].copy())
        if given is not None:
            values = given.block(start, start + len(block))
            finite = np.isfinite(values)
            bad_curvature += int((~finite).sum())
            if finite.any():
                g_lo = min(g_lo, float(values[finite].min()))
                g_hi = max(g_hi, float(values[finite].max()))
            curvature_out[start : start + len(block)] = values
    if bad_points:
        raise source.nonfinite_error(bad_points)
    if bad_curvature:
        raise ValueError(f"curvature has {bad_curvature} NaN or infinite value(s)")
    return _Scan(
        lo=lo, hi=hi, centroid=total / source.n, sample=np.concatenate(sample),
        spacing_sample=np.concatenate(spacing) if spacing_stride is not None else None,
        curvature_range=(g_lo, g_hi),
    )


def tiled_cch(
    source,
    curvature="auto",
    *,
    method: str = "cch",
    radius=None,
    radius_fraction=None,
    bins=None,
    quantization: str = "uniform",
    clip_percentiles=CLIP_PERCENTILES,
    spread: float = SPREAD_FRACTION,
    tiles="auto",
    split: str = "balanced",
    scheduler=None,
    n_workers=None,
    work_dir=None,
    chunk_size: int = CHUNK_POINTS,
    out=None,
    progress: bool = False,
    sink=None,
    neighbors=None,
    settings: CCHSettings | None = None,
) -> TiledResult:
    """CCH saliency computed tile by tile, out of core, optionally on a Dask cluster.

    ``method="cch"``: the same result as ``regional_cch_saliency(points, curvature, ...)``
    (:mod:`cchsal.regional`, cchsal's default): H and S bit for bit (its ball sums are
    fixed-point integers, given the whole cloud's bounds here).
    ``method="cch-paper"``: as ``cch_paper_saliency(points, curvature, ...)``: H bit for bit, S
    bit for bit (eq. 5 is summed in integers per point and rounded once).

    Parameters
    ----------
    source : (n, 3) float array or path
        Points, or a file: ``.las``/``.laz`` (read in chunks through laspy), ``.npy`` or a
        binary PLY with the vertices first (memory-mapped); other formats of
        :func:`cchsal.io.read` are read whole.
    curvature : "auto", (n,) float array or path to a .npy file
        ``"auto"``: :func:`cchsal.curvature.gaussian_curvature` ``(points)`` with its
        default quadric fit, neighborhood chosen for the whole cloud, computed per tile
        (the source treated as a point cloud, faces ignored). Otherwise one Gaussian curvature value per point in input order.
    method : {"cch", "cch-paper"}
        The regional CCH (:func:`cchsal.regional.regional_cch_saliency`) or the paper's
        eq. 5 (:func:`cchsal.cch.cch_paper_saliency`).
    radius : float, optional
        Ball radius r; default ``radius_fraction`` of the bounding-box diagonal.
    radius_fraction : float, optional
        Ball radius as a fraction of the bounding-box diagonal, found in the scan; default
        0.04 (paper III-A). Not with ``radius``.
    bins : int, optional
        Number of bins k; default :func:`cchsal.cch.bins_for` ``(n)``.
    quantization : {"uniform", "clipped"}
        As in :func:`cchsal.cch.quantize`; the range comes from the whole cloud
        (:func:`exact_percentiles` for "clipped").
    clip_percentiles : (2,) float
    spread : float
        ``method="cch"`` only: the Gaussian spread ``sigma = spread x r`` (0 skips it), as in
        :func:`cchsal.regional.regional_cch_saliency`.
    tiles : "auto" or int
        Number of tiles. ``"auto"``: at most about :data:`TILE_TARGET_POINTS` core points
        per tile, at least one tile per worker, and a multiple of the number of workers.
    split : {"balanced", "grid"}
        ``"balanced"``: slabs and tiles at weighted quantiles of a sample, each point
        weighing its neighbor count (about equal pair counts, the tasks' cost);
        ``"grid"``: equal extents over the bounding box. Both along the two longest axes.
    scheduler : None, "threads", "processes", "sync", str or distributed.Client
        None or ``"threads"``: run ``n_workers`` tasks at once in threads of this process
        (default: one per core; no Dask, nothing to start, the kernels release the GIL).
        ``"processes"``: start a Dask ``LocalCluster`` of ``n_workers`` single-threaded
        worker processes (started while the driver scans) and close it at the end.
        ``"sync"``: run the tasks one after the other in this process. An address such as
        ``"tcp://host:8786"`` or a ``Client``: use that cluster; then ``work_dir`` must be
        on a file system that every worker and this process see.
    n_workers : int, optional
        Tasks at once locally (``scheduler`` None, ``"threads"`` or ``"processes"``).
    work_dir : path, optional
        Where the temporary tile files go (a fresh sub-directory, removed at the end);
        default the system's temporary directory. Needs about 40 bytes per point plus
        the halos.
    chunk_size : int
        Points per streaming chunk of the driver.
    out : (n,) float64 array, optional
        Filled with S and returned as ``result.saliency`` (e.g. a ``numpy.memmap`` for
        clouds whose S does not fit in memory).
    progress : bool
        Show Dask's progress bar for every pass (Dask schedulers only).
    sink : callable, optional
        ``sink(source, saliency, chunk_size, lo, hi)`` receives S (a memory map in input
        order) with the :class:`PointSource` and its bounding box, to stream it into a
        file; the result's ``saliency`` is then None (:func:`saliency_file` uses it).
    neighbors : "all", "auto", int or None
        ``method="cch"``: sampled balls (:mod:`cchsal.ball_sampling`), the same bits as
        :func:`cchsal.regional.sampled_regional_cch_saliency` with the same
        ``neighbors``; default (None) ``"auto"``, as the ``cch`` method of
        :func:`cchsal.saliency` and ``cchsal saliency --tiles``
        (:data:`cchsal.ball_sampling.AUTO_NEIGHBORS`); ``"all"`` reads every pair, as
        :func:`cchsal.regional.regional_cch_saliency`. ``method="cch-paper"`` takes none.
    settings : CCHSettings, optional
        ``radius`` ... ``spread`` at once (:func:`cchsal.settings.resolve_cch_settings`;
        then leave them out). Default: resolved from them on the scan's sample of the
        cloud, with the whole cloud's size and bounding box.

    Returns
    -------
    TiledResult
        ``saliency`` (n,) float64 in input order, the global ``histogram`` and details.

    Raises
    ------
    ValueError, TypeError
        Bad options or shapes, NaN or infinite coordinates or curvature.
    InputError
        For an unreadable input file.
    ImportError
        When Dask is needed (``"processes"``, an address or a Client) and not installed.

    Notes
    -----
    Memory: the driver holds one chunk, the tile layout, the sample and the k x k
    histogram (plus S when returned in memory); a task holds one tile with its halo and
    the histograms. The halo width is r (and the spread's ``2 sigma``, and the curvature
    ball, if larger); the work directory holds every point once per tile it reaches.

    Examples
    --------
    >>> import numpy as np
    >>> from cchsal.cch import cch_paper_saliency
    >>> from cchsal.regional import regional_cch_saliency
    >>> rng = np.random.default_rng(0)
    >>> points, curvature = rng.random((3000, 3)), rng.normal(size=3000)
    >>> result = tiled_cch(points, curvature, radius=0.1, tiles=4, scheduler="sync", neighbors="all")
    >>> bool(np.array_equal(result.saliency, regional_cch_saliency(points, curvature, radius=0.1)))
    True
    >>> paper = tiled_cch(points, curvature, method="cch-paper", radius=0.1, tiles=4, scheduler="sync")
    >>> bool(np.array_equal(paper.saliency, cch_paper_saliency(points, curvature, radius=0.1)))
    True
    """
    cch_options = dict(radius=radius, radius_fraction=radius_fraction, bins=bins, quantization=quantization,
                       clip_percentiles=clip_percentiles, spread=spread if method == "cch" else None)  # fmt: skip
    _check_options(curvature, cch_options, tiles, split, chunk_size, method)
    if neighbors is None:  # the method's own: sampled balls for "cch", as cchsal.saliency and the CLI
        neighbors = "auto" if method == "cch" else "all"
    if check_neighbors(neighbors) != "all":
        cch_options["neighbors"] = neighbors
    if settings is not None:
        settings = _method_settings(settings_or_options(settings, None, **cch_options), method)
    timings = {}
    started = time.perf_counter()
    src = open_source(source)
    n = src.n
    if tiles != "auto" and tiles > max(1, n // MIN_TILE_POINTS):
        raise ValueError(
            f"tiles={tiles:,} for {n:,} points: at most {max(1, n // MIN_TILE_POINTS):,} tiles (a tile holds at "
            f"least {MIN_TILE_POINTS:,} points; smaller ones cost more in halos and files than they save)"
        )
    auto = isinstance(curvature, str) and curvature == "auto"
    given = None if auto else CurvatureValues(curvature, n)
    if auto and n < MIN_FIT_POINTS:
        raise ValueError(f"the quadric fit needs at least {MIN_FIT_POINTS} points; got {n}")
    if out is not None:
        if not isinstance(out, np.ndarray) or out.shape != (n,) or out.dtype != np.float64:
            raise ValueError(f"out must be a float64 array of shape ({n},); got {getattr(out, 'shape', type(out).__name__)}")
    work = _work_folder(work_dir)
    starting = None
    try:
        # a local Dask cluster ("processes") starts in the background while the driver scans and tiles
        starting = StartingExecutor(scheduler, n_workers, progress)
        run = _Run(work=work, n=n, curvature_path=os.path.join(work, "curvature.npy"),
                   information_path=os.path.join(work, "information.npy"))  # fmt: skip
        curvature_all = np.lib.format.open_memmap(run.curvature_path, mode="w+", dtype=np.float64, shape=(n,))
        scan = _scan(src, given, chunk_size, curvature_all, spacing_sampling(n)[0] if auto else None)
        if settings is None:
            # the pair budget from the scan's sample, before any tile is written
            settings = resolve_cch_settings(scan.sample, **cch_options, n_points=n, diagonal=scan.diagonal)
        run.settings = settings
        if settings.neighbors is not None:  # the whole cloud's level sizes: every tile's fixed point
            run.level_sizes = tuple(int(v) for v in level_sizes(n, settings.seed))
        plan = _plan_curvature(src, n, scan, chunk_size, settings.grid_radius) if auto else None
        run.halo_width = settings.grid_radius if plan is None else max(settings.grid_radius, plan.halo_width)
        timings["scan"] = time.perf_counter() - started

        t0 = time.perf_counter()
        _tile(run, src, scan, split, tiles, starting.n_workers, chunk_size)
        timings["tile"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        executor = run.executor = starting.get()
        if isinstance(executor, DaskExecutor) and executor.startup:
            timings["cluster_start"] = executor.startup  # overlapped with scan and tile
            timings["cluster_wait"] = time.perf_counter() - t0

        refits = global_refits = 0
        curvature_range = scan.curvature_range
        if plan is not None:
            t0 = time.perf_counter()
            refits, global_refits, curvature_range = _curvature_pass(run, src, scan, plan, curvature_all, chunk_size)
            timings["curvature"] = time.perf_counter() - t0
        curvature_all.flush()
        # the tasks read the file; its pages, all touched by the scatter, leave this process's RSS
        del curvature_all

        t0 = time.perf_counter()
        bounds = _quantization_bounds(run, curvature_range, chunk_size)
        timings["quantize"] = time.perf_counter() - t0

        tasks = [run.task(t, bounds=bounds) for t in run.busy]
        t0 = time.perf_counter()
        histogram = executor.sum(histogram_task, tasks)
        if settings.neighbors is not None:  # the tiles' U of step 4 added up, then H~ = U + U^T
            histogram = histogram + histogram.T
        timings["histogram"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if sink is not None:
            target = np.lib.format.open_memmap(os.path.join(work, "saliency.npy"), mode="w+", dtype=np.float64, shape=(n,))
        else:
            target = np.empty(n) if out is None else out
        if method == "cch-paper":
            _paper_saliency_pass(run, tasks, histogram, timings, target, chunk_size)
        else:
            _regional_saliency_pass(run, tasks, histogram, timings, target, chunk_size)
        if sink is not None:
            sink(src, target, chunk_size, scan.lo, scan.hi)
            target = None
        timings["assemble"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - started
        kept_curvature = np.load(run.curvature_path) if (out is None and target is not None) else None
        return TiledResult(
            saliency=target, curvature=kept_curvature, histogram=histogram, method=method, n_points=n,
            radius=settings.radius, bins=settings.bins, bounds=(float(bounds[0]), float(bounds[1])),
            n_tiles=run.layout.n_tiles, tile_points=run.tile_points, curvature_refits=refits,
            curvature_global_refits=global_refits, timings=timings, n_workers=executor.n_workers,
        )  # fmt: skip
    finally:
        if starting is not None:
            starting.close()
        shutil.rmtree(work, ignore_errors=True)


# --------------------------------------------------------------------------- the steps of tiled_cch


def _work_folder(work_dir) -> str:
    """A fresh folder for the tile files, in ``work_dir`` or the system's temporary folder."""
    if work_dir is not None and not os.path.isdir(work_dir):
        problem = "is not a folder" if os.path.lexists(work_dir) else "the work directory does not exist"
        raise InputError(f"{os.fspath(work_dir)}: {problem}")
    parent = tempfile.gettempdir() if work_dir is None else os.fspath(work_dir)
    remove_stale_tile_folders(parent)  # what a run killed hard (SIGKILL) left there, with a warning
    try:
        work = tempfile.mkdtemp(prefix="cchsal-tiles-", dir=parent)
    except OSError as exc:
        raise InputError(f"{parent}: cannot create the tile folder ({exc.strerror})") from exc
    try:
        write_owner(work)  # so that a later run can tell this folder's owner is gone
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise InputError(f"{parent}: cannot write in the tile folder ({exc.strerror})") from exc
    return work


@dataclass
class _Run:
    """What the steps of one :func:`tiled_cch` run share: the folder, the settings, the tiles, the executor."""

    work: str
    n: int
    curvature_path: str
    information_path: str
    settings: CCHSettings | None = None
    halo_width: float = 0.0
    level_sizes: tuple = ()
    layout: object = None
    tile_points: np.ndarray | None = None
    busy: list = field(default_factory=list)
    executor: object = None

    def task(self, tile, **extra) -> TileTask:
        """The :class:`TileTask` of ``tile`` (``extra``: ``bounds``, ``curvature``, ``value_bound``)."""
        return TileTask(
            tile=tile, work=self.work, rectangle=self.layout.rectangle(tile), axes=self.layout.axes,
            n_core=int(self.tile_points[tile, 0]), n_halo=int(self.tile_points[tile, 1]), settings=self.settings,
            curvature_path=self.curvature_path, threads=self.executor.threads, halo_width=self.halo_width,
            values_path=self.information_path, count_bound=max(1, self.n), level_sizes=self.level_sizes, **extra,
        )  # fmt: skip


@dataclass(frozen=True)
class _CurvaturePlan:
    """The untiled default neighborhood of the cloud, and the halo it needs."""

    mode: str
    size: float
    refit_neighbors: int
    halo_width: float


def _plan_curvature(src, n, scan, chunk_size, halo_width) -> _CurvaturePlan:
    """``curvature="auto"``: the default neighborhood of the whole cloud (a ball or the k nearest)."""
    mode, size = default_neighborhood(src, n, scan.spacing_sample, chunk_size)
    if mode == "radius":
        return _CurvaturePlan(mode, size, min(MIN_BALL_POINTS, n), max(halo_width, size))
    return _CurvaturePlan(mode, size, size, halo_width)


def _tile(run, src, scan, split, tiles, n_workers, chunk_size) -> None:
    """Pass 2: plan the tiles (core and halo) and write every point to the tiles it belongs to."""
    scale = float(np.max(np.abs(np.concatenate([scan.lo, scan.hi]))))
    halo = run.halo_width * (1.0 + MARGIN) + 8.0 * np.spacing(max(scale, 1.0))
    sample, weights = scan.sample, None
    if split == "balanced":  # equal pair counts (what a tile's tasks cost), from a sample
        sample, weights = pair_weights(scan.sample, run.settings.radius)
    run.layout = plan_layout(tiles, run.n, n_workers, scan.lo, scan.hi, sample, halo, split, weights)
    run.tile_points = write_tiles(src, run.layout, run.work, chunk_size)
    run.busy = [t for t in range(run.layout.n_tiles) if run.tile_points[t, 0] > 0]


def _curvature_pass(run, src, scan, plan, curvature_all, chunk_size):
    """``curvature="auto"`` tile by tile, then the refits no tile could certify; returns
    (refits, global refits, the curvature's range)."""
    n, halo_width = run.n, run.halo_width
    band = band_guess(scan.sample, n, int(plan.size)) if plan.mode == "knn" else 0.0
    # far beyond every ball in x, at the cloud's minimum y and z (see curvature_task); in the
    # cloud's own units (an absolute + 1 made a cloud of extent 1e-60 look 1 wide to the
    # fit's power-of-two unit, whose frame then underflowed)
    reach = 4.0 * (scan.diagonal + halo_width)
    anchor = (float(scan.hi[0] + (reach if reach > 0.0 else 1.0)), float(scan.lo[1]), float(scan.lo[2]))
    fit = TileCurvature(
        mode=plan.mode, size=plan.size, refit_neighbors=plan.refit_neighbors, band=float(min(band, halo_width)),
        centroid=tuple(map(float, scan.centroid)), anchor=anchor,
    )  # fmt: skip
    reports = run.executor.map(curvature_task, [run.task(t, curvature=fit) for t in run.busy])
    refits = 0
    for t, report in zip(run.busy, reports):
        paths = tile_paths(run.work, t)
        curvature_all[read_raw(paths["core_idx"], np.int64)] = read_raw(paths["curvature"], np.float64)
        refits += report["refits"]
    uncertain_index = np.concatenate([r["uncertain_index"] for r in reports])
    uncertain_points = np.concatenate([r["uncertain_points"] for r in reports])
    if len(uncertain_index):
        neighborhoods = streaming_neighborhoods(src, uncertain_points, plan.refit_neighbors, chunk_size)
        for row, i in enumerate(uncertain_index):
            curvature_all[i] = fit_at(neighborhoods[row], scan.centroid, plan.refit_neighbors)
    g_lo, g_hi = np.inf, -np.inf
    for start in range(0, n, chunk_size):
        block = curvature_all[start : start + chunk_size]
        g_lo, g_hi = min(g_lo, float(block.min())), max(g_hi, float(block.max()))
    return refits, len(uncertain_index), (g_lo, g_hi)


def _quantization_bounds(run, curvature_range, chunk_size) -> tuple:
    """The curvature range of the quantization: min and max, or the clip percentiles by selection."""
    g_lo, g_hi = curvature_range
    settings = run.settings
    if settings.quantization == "uniform":
        return (g_lo, g_hi)
    p_lo, p_hi = settings.clip_percentiles
    return tuple(percentiles_by_selection(
        ValueReader(path=run.curvature_path), run.n, np.array([p_lo, p_hi]), g_lo, g_hi, chunk_ranges(run.n, chunk_size),
        run.executor.map,
    ))  # fmt: skip


def _paper_saliency_pass(run, tasks, histogram, timings, target, chunk_size) -> None:
    """Eq. 5: each tile's integer sums, then S per point, rounded once in the assembly."""
    executor = run.executor
    t0 = time.perf_counter()
    totals = histogram_totals(histogram)
    executor.map(
        saliency_task, tasks, histogram=executor.broadcast(histogram), totals=totals,
        kept=executor.broadcast(kept_counts(histogram)),
    )  # fmt: skip
    timings["saliency"] = time.perf_counter() - t0
    _assemble_sums(run.work, run.busy, run.n, totals, target, chunk_size)


def _regional_saliency_pass(run, tasks, histogram, timings, target, chunk_size) -> None:
    """The regional CCH: the information pass, gathered into one per-point file, then the spread pass."""
    executor, n = run.executor, run.n
    t0 = time.perf_counter()
    executor.map(information_task, tasks, table=executor.broadcast(pair_information(histogram)))
    timings["information"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    name = "information"
    if run.settings.sigma > 0.0:
        values = np.lib.format.open_memmap(run.information_path, mode="w+", dtype=np.float64, shape=(n,))
        _gather(run.work, run.busy, "information", values)
        values.flush()
        # the fixed point of the untiled spread: max |value| over the whole cloud
        bound = max(float(np.abs(values[s : s + chunk_size]).max()) for s in range(0, n, chunk_size))
        del values
        executor.map(spread_task, [dataclasses.replace(t, value_bound=bound) for t in tasks])
        name = "saliency"
    timings["saliency"] = time.perf_counter() - t0
    _gather(run.work, run.busy, name, target)


def _gather(work, busy, name, target):
    """``target[core indices] = the tiles' files of per-core-point values`` ``name``."""
    for t in busy:
        paths = tile_paths(work, t)
        target[read_raw(paths["core_idx"], np.int64)] = read_raw(paths[name], np.float64)


def _assemble_sums(work, busy, n, totals, target, chunk_size):
    """Eq. 5 per point from the tiles' integer sums: each core point's own, plus what the
    lower tiles credited to it as their halo point; rounded once, chunk by chunk."""
    kept = np.lib.format.open_memmap(os.path.join(work, "kept.npy"), mode="w+", dtype=np.int64, shape=(n,))
    hsum = np.lib.format.open_memmap(os.path.join(work, "hsum.npy"), mode="w+", dtype=np.int64, shape=(n,))
    for t in busy:
        paths = tile_paths(work, t)
        index = read_raw(paths["core_idx"], np.int64)
        kept[index] = read_raw(paths["kept"], np.int64)
        hsum[index] = read_raw(paths["hsum"], np.int64)
    for t in busy:
        paths = tile_paths(work, t)
        index = read_raw(paths["side_idx"], np.int64)  # distinct within a tile
        kept[index] += read_raw(paths["side_kept"], np.int64)
        hsum[index] += read_raw(paths["side_hsum"], np.int64)
    for start in range(0, n, chunk_size):
        stop = min(n, start + chunk_size)
        target[start:stop] = saliency_from_sums(kept[start:stop], hsum[start:stop], *totals)


def tiled_cch_saliency(source, curvature="auto", **options) -> np.ndarray:
    """CCH saliency of every point, tile by tile: :func:`tiled_cch` ``(...).saliency``.

    Parameters
    ----------
    source : (n, 3) float array or path
    curvature : "auto", (n,) float array or path to a .npy file
    **options
        Keyword options of :func:`tiled_cch` (radius, bins, quantization, tiles,
        scheduler, n_workers, work_dir, progress ...).

    Returns
    -------
    saliency : (n,) float64
        In input order; equal to :func:`cchsal.cch.cch_paper_saliency` on the same input.

    Raises
    ------
    ValueError, TypeError, cchsal.InputError, ImportError
        As :func:`tiled_cch`.
    """
    return tiled_cch(source, curvature, **options).saliency
