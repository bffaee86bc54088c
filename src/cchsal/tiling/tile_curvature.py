"""Per-tile curvature for ``curvature="auto"``: the untiled default fit, tile by tile.

What :func:`cchsal.curvature.gaussian_curvature` computes by default, per tile. Its
ball radius (:func:`cchsal.curvature.auto_radius`) comes from the whole cloud
(:func:`default_neighborhood`: the same strided sample, its exact neighbor distances
found by one streaming pass, and :func:`cchsal.curvature.radius_from_spacing`). Each
task (:func:`curvature_task`) fits its core points over the core plus a band of that
radius of its halo, which holds every ball; the band's row grid is put on the whole
cloud's origin and its points in input order, so each ball is summed in the untiled
order. Points whose ball is too sparse are refitted, as untiled, over the ball out to
their k-th nearest point: found in the tile file when it is closer than the halo width,
else (isolated outliers) in the whole cloud by two more streaming passes
(:func:`streaming_neighborhoods`). When the spacing is 0 the default is a k-nearest
fit; then the band is widened until every core point has k points within its width.
"""

from __future__ import annotations

import math

import numpy as np

from cchsal.curvature import (
    MIN_BALL_POINTS,
    MIN_FIT_POINTS,
    auto_neighbors,
    gaussian_curvature,
    radius_from_spacing,
    spacing_sampling,
)
from cchsal.neighbors import neighbor_counts
from cchsal.tiling.executors import set_threads
from cchsal.tiling.layout import MARGIN, gap_to_outside
from cchsal.tiling.tasks import TileTask, tile_paths


def fit_at(neighborhood, centroid, k) -> float:
    """Curvature at ``neighborhood[0]`` from its k-nearest fit, over these points alone.

    The k-nearest fit of :func:`gaussian_curvature` at a point uses every point within
    its k-th nearest distance (ties included). ``neighborhood`` holds those and maybe a
    few more just beyond; run on it, the fit at its first point finds the same k-th
    distance and the same ball, so the value is the untiled one (to rounding: the sums
    run in another order).
    """
    return float(gaussian_curvature(neighborhood, neighbors=k, normals=neighborhood - centroid)[0])


def _band_rows(points, index, task, width):
    """Rows of the core plus the halo points within ``width`` of the core, in input order.

    Input order matters: the grid sorts points by (row, x) with ties in input order, and
    the ball fit walks them in that order, as the untiled run does.
    """
    n = task.n_core
    keep = np.ones(len(points), dtype=bool)
    keep[n:] = gap_to_outside(points[n:], task.rectangle, task.axes, width * (1.0 + MARGIN)) >= 0.0
    rows = np.flatnonzero(keep)
    return rows[np.argsort(index[rows], kind="stable")]


def _fit_band(points, rows, n, fit):
    """Run ``fit(band)`` on the band and return the values of the core rows 0..n-1."""
    position = np.empty(len(points), dtype=np.int64)
    position[rows] = np.arange(len(rows))
    return fit(points[rows])[position[:n]]


def curvature_task(task: TileTask) -> dict:
    """Default curvature of a tile's core points, equal to the untiled one (module notes, step 3)."""
    from scipy.spatial import cKDTree

    set_threads(task.threads)
    plan = task.curvature
    points, index = task.load()
    n = task.n_core
    core = points[:n]
    centroid = np.asarray(plan.centroid)
    values = np.zeros(n)
    if plan.mode == "radius":
        # Ball fit: the band of width rho holds every ball. A ball with fewer than
        # MIN_BALL_POINTS points is refitted over its nearest points, as untiled.
        rho = plan.size
        rows = _band_rows(points, index, task, rho)
        refit = np.flatnonzero(neighbor_counts(core, rho, points[rows]) < MIN_BALL_POINTS)
        if refit.size < n and len(rows) + 1 >= MIN_FIT_POINTS:
            anchor = np.asarray(plan.anchor)[None, :]

            def fit(band):
                # The anchor (far off in x, at the cloud's minimum y and z) puts the tile's
                # row grid on the whole cloud's origin, so every ball is summed in the
                # untiled order and the values agree to the last bit, not just to rounding.
                anchored = np.concatenate([band, anchor])
                return gaussian_curvature(anchored, radius=rho, normals=anchored - centroid)[:-1]

            values = _fit_band(points, rows, n, fit)
        else:
            refit = np.arange(n)
    else:
        # k nearest: widen a band until (nearly) every core point has k points within the
        # band width, which the band reaches beyond the core; refit the others.
        k = plan.size
        width = min(plan.band, task.halo_width)
        while True:
            rows = _band_rows(points, index, task, width)
            if len(rows) >= k:
                refit = np.flatnonzero(neighbor_counts(core, width, points[rows]) < k)
            else:
                refit = np.arange(n)
            if refit.size <= 1e-3 * n or width >= task.halo_width:
                break
            width = min(2.0 * width, task.halo_width)
        if refit.size < n:
            values = _fit_band(points, rows, n, lambda band: gaussian_curvature(band, neighbors=k, normals=band - centroid))
    uncertain = np.zeros(0, dtype=np.int64)
    if refit.size:
        # Their neighborhood is the ball out to the k-th nearest distance (ties included),
        # found in the tile file; right when it is closer than anything the halo could have
        # missed (the halo holds every point within halo_width of the core).
        k = plan.refit_neighbors
        kk = min(k, len(points))
        tree = cKDTree(points)
        distance, _ = tree.query(core[refit], k=kk)
        reach = _refit_reach(np.asarray(distance).reshape(len(refit), kk)[:, -1])
        gap = gap_to_outside(core[refit], task.rectangle, task.axes, task.halo_width)
        certain = (kk == k) & (reach < gap * (1.0 - 1e-9))
        for row in np.flatnonzero(certain):
            center = refit[row]
            members = [j for j in tree.query_ball_point(points[center], reach[row]) if j != center]
            values[center] = fit_at(points[[center] + members], centroid, k)
        uncertain = refit[~certain]
    values.tofile(tile_paths(task.work, task.tile)["curvature"])
    return dict(refits=int(refit.size), uncertain_index=index[uncertain], uncertain_points=core[uncertain])


def _refit_reach(kth_distance):
    """A radius holding the k-nearest ball of the curvature fit (k-th distance x (1 + 1e-9))
    with room to spare; the fit recomputes the exact ball from the coordinates."""
    return (kth_distance * (1.0 + 1e-9) + 1e-300) * (1.0 + MARGIN)


def streaming_neighborhoods(source, queries, k, chunk_size) -> list:
    """For each query point (a point of the source): itself, then every other source point
    within :func:`_refit_reach` of its k-th nearest distance. Two streaming passes."""
    from scipy.spatial import cKDTree

    distance, _ = _streaming_knn(source, queries, k, chunk_size)
    reach = _refit_reach(distance[:, -1])
    found = [[] for _ in range(len(queries))]
    for _, block in source.chunks(chunk_size):
        tree = cKDTree(block)
        for row, members in enumerate(tree.query_ball_point(queries, reach)):
            if members:
                found[row].append(block[members])
    out = []
    for row, center in enumerate(queries):
        ball = np.concatenate(found[row])
        itself = np.flatnonzero((ball == center).all(axis=1))[0]  # duplicates are equal anyway
        out.append(np.concatenate([center[None, :], np.delete(ball, itself, axis=0)]))
    return out


def _streaming_knn(source, queries, k, chunk_size):
    """Exact ``k`` nearest points of the whole source to each query: (distances, points)."""
    from scipy.spatial import cKDTree

    best_distance = np.full((len(queries), k), np.inf)
    best_points = np.zeros((len(queries), k, 3))
    for _, block in source.chunks(chunk_size):
        kk = min(k, len(block))
        distance, rows = cKDTree(block).query(queries, k=kk)
        distance = distance.reshape(len(queries), kk)
        rows = rows.reshape(len(queries), kk)
        all_distance = np.concatenate([best_distance, distance], axis=1)
        all_points = np.concatenate([best_points, block[rows]], axis=1)
        keep = np.argsort(all_distance, axis=1, kind="stable")[:, :k]
        best_distance = np.take_along_axis(all_distance, keep, axis=1)
        best_points = np.take_along_axis(all_points, keep[:, :, None], axis=1)
    return best_distance, best_points


def default_neighborhood(source, n, spacing_sample, chunk_size) -> tuple:
    """What ``gaussian_curvature(points)`` (method "auto") fits over, for the whole cloud.

    :func:`cchsal.curvature.auto_radius` out of core: the same evenly strided sample, its
    exact 8th-neighbor distances in the whole cloud (one streaming pass), the same formula.
    Returns ``("radius", rho)`` or, when the spacing is 0, ``("knn", auto_neighbors(n))``.
    """
    _, rank = spacing_sampling(n)
    distance, _ = _streaming_knn(source, spacing_sample, rank + 1, chunk_size)
    rho = radius_from_spacing(distance[:, rank], n)
    return ("knn", auto_neighbors(n)) if rho is None else ("radius", rho)


def band_guess(sample, n, k) -> float:
    """Starting band width for the curvature fit: twice the median k-NN distance, from the sample.

    On a surface the k-NN distance scales as 1 / sqrt(density), so the sample's (a fraction
    f of the cloud) is scaled by sqrt(f). Too narrow only costs a widening step.
    """
    from scipy.spatial import cKDTree

    m = len(sample)
    if m <= k:
        return np.inf
    queries = sample[:: max(1, m // 4096)]
    distance, _ = cKDTree(sample).query(queries, k=min(k, m))
    guess = 2.0 * float(np.median(distance[:, -1])) * math.sqrt(m / n)
    return guess if guess > 0 else np.inf
