"""Out-of-core, tiled CCH saliency: the same numbers as :func:`cchsal.cch.cch_paper_saliency`, for clouds that do not fit.

The CCH (eq. 1) is a sum over center points, and every term of a center only involves
the points within the ball radius ``r`` of it. So space is cut into tiles; a tile's task
reads its own (*core*) points plus a *halo* of every point within ``r`` of the tile,
counts the partial histogram of its core points against core + halo, and the partial
histograms are summed into the global H — bit for bit the H of the single-machine
kernel, because the counts are integers. A second pass over the tiles computes eq. 5
for every core point from that global H. Between the two passes, the quantization needs
the curvature range of the whole cloud: its minimum and maximum (``"uniform"``) or two
percentiles (``"clipped"``), found exactly by a streaming selection
(:func:`exact_percentiles`), so that the bins, and therefore H and S, are those of
``np.percentile`` on the whole array. Both passes run the kernel layer of
:mod:`cchsal.cch` that :func:`cchsal.cch.cch_paper_saliency` runs.

Modules, each importing only those before it (:mod:`cchsal.tiling.engine` describes
the passes):

* :mod:`~cchsal.tiling.sources`: :class:`PointSource` (points read in chunks: LAS/LAZ,
  memory-mapped ``.npy``/binary PLY, arrays), :func:`open_source`, :func:`bounding_box`;
* :mod:`~cchsal.tiling.layout`: the tiles and their halos;
* :mod:`~cchsal.tiling.cross`: the pairs across a tile boundary, visited once (both ends
  credited by the lower tile);
* :mod:`~cchsal.tiling.executors`: a loop here (``scheduler="sync"``) or a Dask cluster
  (the ``[dask]`` extra): by default a ``LocalCluster`` of single-threaded worker
  processes, each task running the numba kernels on ``cores // workers`` threads;
* :mod:`~cchsal.tiling.selection`: exact percentiles and the quantization with a
  global range;
* :mod:`~cchsal.tiling.tasks`: the tile files and the per-tile kernels
  (:func:`tile_histogram`, :func:`tile_saliency`, :func:`tile_saliency_sums`) and tasks
  (eq. 5, or the regional CCH's information and spread passes);
* :mod:`~cchsal.tiling.tile_curvature`: the default curvature fit, per tile;
* :mod:`~cchsal.tiling.engine`: :func:`tiled_cch`, the driver;
* :mod:`~cchsal.tiling.files`: :func:`saliency_file`, file to file (the CLI's ``--tiles``).

References
----------
N. Wei, K. Gao, R. Ji, P. Chen, "Surface Saliency Detection Based on Curvature
Co-Occurrence Histograms", IEEE Access (section II, eqs. 1-5).
"""

from cchsal.tiling.engine import TILED_METHODS, TiledResult, tiled_cch, tiled_cch_saliency
from cchsal.tiling.executors import check_scheduler, local_cluster
from cchsal.tiling.files import OUTPUT_SUFFIXES, saliency_file
from cchsal.tiling.layout import TILE_TARGET_POINTS
from cchsal.cch import quantize_with_bounds
from cchsal.tiling.selection import exact_percentiles
from cchsal.tiling.sources import CHUNK_POINTS, PointSource, bounding_box, open_source
from cchsal.tiling.tasks import tile_histogram, tile_saliency, tile_saliency_sums

__all__ = [
    "TiledResult",
    "tiled_cch",
    "tiled_cch_saliency",
    "saliency_file",
    "exact_percentiles",
    "quantize_with_bounds",
    "tile_histogram",
    "tile_saliency",
    "tile_saliency_sums",
    "TILED_METHODS",
    "PointSource",
    "open_source",
    "bounding_box",
    "check_scheduler",
    "local_cluster",
    "TILE_TARGET_POINTS",
    "CHUNK_POINTS",
    "OUTPUT_SUFFIXES",
]
