"""Compile cchsal's numba kernels ahead, into numba's cache: what ``cchsal compile`` runs.

numba compiles a ``cache=True`` kernel on its first call, once per type signature, and
keeps the machine code in its cache folder (``NUMBA_CACHE_DIR``, else ``__pycache__``
beside the package, else a per-user folder). The first ``cchsal saliency`` after an
install therefore spends most of its time compiling (benchmarks/log/benchmarks/kernels.rst). For a
container or CI image, :func:`compile_kernels` does that work once, at build time: it runs
the pipelines on the shipped cow (2,903 vertices) and on a cloud made from it, each on
inputs small enough to take a fraction of a second once compiled, so that every kernel a
later run calls, in every type signature it calls it with, is already in the cache.

The cache is valid for the machine it was made on (numba keys it by CPU) and for the
package version it was made with; a run on another CPU compiles again, silently.
"""

from __future__ import annotations

import warnings

import numpy as np

import cchsal.data
from cchsal.experiments.table1 import pair_counts
from cchsal.io import read
from cchsal.keypoint_detection import keypoints
from cchsal.neighbors import neighbor_counts
from cchsal.pipeline import saliency
from cchsal.simplification import saliency_weights, simplify
from cchsal.tiling import tiled_cch

__all__ = ["compile_kernels"]

#: Points of the cloud that makes the histograms int64 (more than 2**31 ordered pairs
#: could be counted: cch's per-thread histograms are int32 below that).
_LARGE_CLOUD = 46_500


def _large_cloud(points) -> np.ndarray:
    # the cow's vertices, copied with a small jitter up to _LARGE_CLOUD points
    rng = np.random.default_rng(0)
    copies = -(-_LARGE_CLOUD // len(points))
    scale = 1e-3 * float(np.ptp(points, axis=0).max())
    cloud = np.concatenate([points + scale * rng.standard_normal(points.shape) for _ in range(copies)])
    return cloud[:_LARGE_CLOUD]


def _default_work(cow):
    yield "saliency, mesh (cch, cch-paper)", lambda: [saliency(cow, method=m) for m in ("cch", "cch-paper")]
    yield "saliency, mesh (cch --neighbors all)", lambda: saliency(cow, neighbors="all")
    yield "saliency, point cloud (cch, cch-paper)", lambda: [
        saliency(cow.points, method=m) for m in ("cch", "cch-paper")
    ]
    yield f"saliency, a cloud of {_LARGE_CLOUD:,} points", lambda: saliency(_large_cloud(cow.points))


def _other_work(cow):
    points, faces = cow.points, cow.faces
    yield "saliency, lee", lambda: saliency(cow, method="lee")
    yield "tiled engine (cch sampled and exact, cch-paper)", lambda: [
        tiled_cch(points, method="cch", tiles=4, scheduler="threads", neighbors="auto"),
        tiled_cch(points, method="cch", tiles=4, scheduler="threads", neighbors="all"),  # the centers' sums kernel
        tiled_cch(points, method="cch-paper", tiles=4, scheduler="threads"),
    ]
    yield "keypoints", lambda: keypoints(points, saliency=saliency(cow), faces=faces)
    yield "simplification", lambda: simplify(points, faces, target_faces=len(faces) // 2,
                                             weights=saliency_weights(saliency(cow)))  # fmt: skip
    yield "neighbor counts", lambda: neighbor_counts(points, 0.05 * float(np.ptp(points, axis=0).max()))
    yield "table 1 pair counts", lambda: pair_counts(points)


def compile_kernels(*, everything: bool = False, progress=None) -> list[str]:
    """Run the pipelines once on small inputs, so that numba compiles and caches their kernels.

    Parameters
    ----------
    everything : bool
        Also the other methods and tools (Lee's saliency, the tiled engine, keypoints,
        simplification, the neighbor counts, Table 1's pair counts); default: what
        ``cchsal saliency`` runs with its default options and with ``--method cch-paper``,
        on meshes, clouds and clouds of any size.
    progress : callable, optional
        Called with the name of each step before it runs.

    Returns
    -------
    list of str
        The steps run, in order.
    """
    cow = read(cchsal.data.path("cow"))
    done = []
    steps = list(_default_work(cow))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the diagnostics of these throwaway inputs
        if everything:
            steps += list(_other_work(cow))
        for name, work in steps:
            if progress is not None:
                progress(name)
            work()
            done.append(name)
    return done
