"""Cluster-based point set saliency of Tasse, Kosinka and Dodgson (2015).

Saliency by contrast between clusters rather than between points, on bare point clouds
(faces, if given, only supply the normals):

1. **Descriptors**: a Fast Point Feature Histogram (FPFH, Rusu et al. 2009; 3 x 11 bins of
   the Darboux-frame angles ``alpha, phi, theta`` between each point and its neighbors) at
   every point, from oriented normals.
2. **Clusters**: a SLIC-like k-means over positions and normals: seeds by farthest-point
   sampling, each point joins, among its 8 nearest cluster centers, the one minimizing
   ``|p - c|^2 / S^2 + m |n_p - n_c|^2`` (``S`` the mean seed spacing, ``m = 1``), centers
   move to their members' means; 5 rounds. Each cluster has a centroid ``c_j``, a weight
   ``w_j`` (its share of the points) and a descriptor ``f_j`` (its members' mean FPFH).
3. **Cluster uniqueness** (rare descriptors nearby are salient):
   ``U_j = sum_k w_k a_jk chi2(f_j, f_k) / sum_k w_k a_jk``, ``a_jk = exp(-|c_j - c_k|^2 / (2 sigma_p^2))``,
   ``sigma_p`` = 0.5 x the RMS distance of the points from their centroid.
   **Cluster spatial distribution** (descriptors found all over the object are not):
   ``D_j = sum_k w_k e_jk |c_k - mu_j|^2 / sum_k w_k e_jk``, ``e_jk = exp(-chi2(f_j, f_k) / sigma_f^2)``,
   ``mu_j = sum_k w_k e_jk c_k / sum_k w_k e_jk`` (size-weighted means over the clusters), ``sigma_f^2`` the mean chi-squared distance of the
   descriptors from their mean, floored at 0.05.
4. **Cluster saliency** ``S_j = 0.5 exp(-D_j / V) + 0.5 (1 - exp(-U_j / sigma_f^2))``, with
   ``V`` the spatial variance of the centroids: the equal-weight combination of the
   authors' released implementation, with each term divided by its spread over the object
   (so that a surface with no distinct part, such as a sphere, gets a near-uniform field,
   where a min-max rescaling would magnify noise).
   **Sizes are areas.** Every share and mean over points (``w_j``, ``c_j``, ``f_j``, the
   k-means updates, ``sigma_p``) weighs each point by the surface area it stands for (a
   third of its triangles' areas on a mesh, ``pi d_16^2 / 16`` on a cloud). The paper's
   range scans are sampled about uniformly, where this changes nothing; a mesh with big
   triangles on its smooth parts (the cow's flank) would otherwise have those parts count
   as rare, and the flank came out as the most salient region (top 10 % on the torso: 52 %
   of the vertices against 13 % of them lying there; 19 % against 29 % on a uniform
   resampling of the same cow, where the two agree once areas are used).
5. **Point saliency** by the probabilities of the points belonging to the clusters:
   ``s_p = sum_j P(j | p) S_j`` over the 8 nearest clusters, with
   ``P(j | p) ∝ exp(-|p - c_j|^2 / (2 S^2) - 2.5 chi2(f_p, f_j) / sigma_f^2)``.

References
----------
F. P. Tasse, J. Kosinka, N. Dodgson, "Cluster-based point set saliency", IEEE ICCV 2015.

R. B. Rusu, N. Blodow, M. Beetz, "Fast point feature histograms (FPFH) for 3D
registration", IEEE ICRA 2009.

F. Perazzi, P. Krähenbühl, Y. Pritch, A. Hornung, "Saliency filters: contrast based
filtering for salient region detection", CVPR 2012 (uniqueness and distribution).
"""

from __future__ import annotations

import numpy as np

from cchsal._validate import as_faces, as_points, as_rng, bbox_diagonal, length_unit, local_frame, positive_int
from cchsal.baselines._geometry import chunks, pca_normals, point_areas, vertex_normals

__all__ = ["DEFAULT_NEIGHBORS", "default_clusters", "cluster_saliency", "fpfh"]

#: Neighbors of the normals and the FPFH.
DEFAULT_NEIGHBORS = 16
#: Bins per FPFH angle.
FPFH_BINS = 11
#: Candidate clusters of a point (assignment and probabilities).
CANDIDATES = 8
#: k-means rounds.
ROUNDS = 5
#: Farthest-point seeding runs on at most this many random points.
SEED_SAMPLE = 20000
#: sigma_p of the uniqueness as a multiple of the RMS distance of the points from their centroid.
SPATIAL_SIGMA = 0.5
#: Floor of the descriptor spread sigma_f^2 (chi-squared units): keeps noise-level
#: differences on a surface without distinct parts (a noisy sphere: about 0.02) from
#: being magnified into contrast (the bumpy sphere: 0.12).
DESCRIPTOR_SPREAD_FLOOR = 0.05
#: chi-squared guard for empty bins.
_TINY = 1e-12


def default_clusters(n_points: int) -> int:
    """Cluster count for ``n_points`` points: ``clip(n // 100, 16, 1000)``.

    Examples
    --------
    >>> default_clusters(2903), default_clusters(35947), default_clusters(10**6)
    (29, 359, 1000)
    """
    n_points = positive_int(n_points, "n_points")
    return int(min(max(n_points // 100, 16), 1000, n_points))


#: Below this difference of ``|n_s . d|`` and ``|n_t . d|`` (unit vectors) the two ends of a
#: pair are a tie for the choice of the source; ties are broken by point index.
_SOURCE_TIE = 1e-9

#: Length units (powers of two, :func:`cchsal._validate.length_unit`) within which a cloud is
#: taken in its own units: extents from about 2^-100 to 2^100.
_SAFE_UNITS = (2.0**-100, 2.0**100)


def _darboux(ps, ns, pt, nt, source_index, target_index):
    """FPFH angle features of source/target pairs (rows), the source chosen as PCL does.

    PCL takes as source the end whose normal is closer to the line between them, and that
    choice flips the sign of ``phi``. Two points with the same neighborhood have the same
    PCA normal: an exact tie, which rounding would break one way for a scan and the other way
    for the same scan moved (``phi`` then changed bin at random); a tie within
    :data:`_SOURCE_TIE` takes the end of smaller index as source instead.
    """
    d = pt - ps
    length = np.linalg.norm(d, axis=1)
    length = np.where(length > 0, length, 1.0)
    d = d / length[:, None]
    gap = np.abs(np.einsum("ij,ij->i", ns, d)) - np.abs(np.einsum("ij,ij->i", nt, d))
    swap = np.where(np.abs(gap) <= _SOURCE_TIE, target_index < source_index, gap < 0)
    ps, pt = np.where(swap[:, None], pt, ps), np.where(swap[:, None], ps, pt)
    ns, nt = np.where(swap[:, None], nt, ns), np.where(swap[:, None], ns, nt)
    d = np.where(swap[:, None], -d, d)
    u = ns
    v = np.cross(u, d)
    v_length = np.linalg.norm(v, axis=1)
    v = v / np.where(v_length > 0, v_length, 1.0)[:, None]
    w = np.cross(u, v)
    alpha = np.einsum("ij,ij->i", v, nt)
    phi = np.einsum("ij,ij->i", u, d)
    theta = np.arctan2(np.einsum("ij,ij->i", w, nt), np.einsum("ij,ij->i", u, nt))
    return alpha, phi, theta


def _bin(values, lo, hi):
    return np.clip(((values - lo) / (hi - lo) * FPFH_BINS).astype(np.int64), 0, FPFH_BINS - 1)


def fpfh(points, normals, *, neighbors: int = DEFAULT_NEIGHBORS, tree=None) -> np.ndarray:
    """Fast Point Feature Histograms (Rusu et al. 2009) of every point.

    ``FPFH(p) = SPFH(p) + (1/k) sum_q SPFH(q) / |p - q|`` over the ``k`` nearest neighbors,
    where ``SPFH(p)`` histograms the Darboux-frame angles ``alpha, phi`` (in [-1, 1]) and
    ``theta`` (in [-pi, pi]) of ``p`` with each neighbor into 11 bins each; each 11-bin
    part of the result sums to 1.

    Parameters
    ----------
    points : (n, 3) float
    normals : (n, 3) float
        Unit normals, consistently oriented.
    neighbors : int
        ``k``.
    tree : scipy.spatial.cKDTree, optional
        A tree of ``points`` to reuse.

    Returns
    -------
    (n, 33) float64

    Raises
    ------
    ValueError
        Shapes that differ; fewer than 2 points.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> plane = np.column_stack([rng.random(100), rng.random(100), np.zeros(100)])
    >>> h = fpfh(plane, np.tile([0.0, 0.0, 1.0], (100, 1)), neighbors=8)
    >>> h.shape, bool(np.allclose(h.reshape(100, 3, 11).sum(axis=2), 1.0))
    ((100, 33), True)
    """
    from scipy.spatial import cKDTree


    points = as_points(points, min_count=2)
    normals = as_points(normals, "normals")
    if normals.shape != points.shape:
        raise ValueError(f"normals must have shape {points.shape}, one per point; got {normals.shape}")
    n = len(points)
    k = min(positive_int(neighbors, "neighbors"), n - 1)
    tree = cKDTree(points) if tree is None else tree
    spfh = np.zeros((n, 3 * FPFH_BINS))
    neighbor_index = np.empty((n, k), dtype=np.int64)
    neighbor_distance = np.empty((n, k))
    for rows in chunks(n, k + 1):
        distance, index = tree.query(points[rows], k=k + 1)
        neighbor_index[rows], neighbor_distance[rows] = index[:, 1:], distance[:, 1:]
        count = len(index)
        source = np.repeat(np.arange(rows.start, rows.start + count), k)
        target = index[:, 1:].reshape(-1)
        alpha, phi, theta = _darboux(points[source], normals[source], points[target], normals[target], source, target)
        local = source - rows.start
        block = np.zeros((count, 3 * FPFH_BINS))
        for part, (values, lo, hi) in enumerate(((alpha, -1.0, 1.0), (phi, -1.0, 1.0), (theta, -np.pi, np.pi))):
            np.add.at(block, (local, part * FPFH_BINS + _bin(values, lo, hi)), 1.0)
        spfh[rows] = block / k
    weight = 1.0 / np.maximum(neighbor_distance, 1e-12 * max(bbox_diagonal(points), 1e-300))
    out = spfh + np.einsum("nk,nkb->nb", weight, spfh[neighbor_index]) / k
    out = out.reshape(n, 3, FPFH_BINS)
    out /= np.maximum(out.sum(axis=2, keepdims=True), _TINY)
    return out.reshape(n, 3 * FPFH_BINS)


def _chi2(a, b):
    """Chi-squared distances ``sum (a - b)^2 / (a + b)`` between rows (broadcasting)."""
    return np.sum((a - b) ** 2 / (a + b + _TINY), axis=-1)


def _farthest_seeds(points, count, rng):
    sample = points if len(points) <= SEED_SAMPLE else points[rng.choice(len(points), SEED_SAMPLE, replace=False)]
    chosen = [int(rng.integers(len(sample)))]
    distance = np.sum((sample - sample[chosen[0]]) ** 2, axis=1)
    for _ in range(count - 1):
        nxt = int(np.argmax(distance))
        chosen.append(nxt)
        distance = np.minimum(distance, np.sum((sample - sample[nxt]) ** 2, axis=1))
    return sample[chosen].copy()


def _clusters(points, normals, area, count, rng):
    from scipy.spatial import cKDTree

    centers = _farthest_seeds(points, count, rng)
    spacing2 = float(np.mean(cKDTree(centers).query(centers, k=2)[0][:, 1] ** 2)) if count > 1 else 1.0
    spacing2 = spacing2 if spacing2 > 0 else 1.0
    center_normals = normals[cKDTree(points).query(centers)[1]]
    k = min(CANDIDATES, count)
    labels = np.zeros(len(points), dtype=np.int64)
    for _ in range(ROUNDS):
        _, candidates = cKDTree(centers).query(points, k=k)
        candidates = candidates.reshape(len(points), k)
        cost = np.sum((points[:, None] - centers[candidates]) ** 2, axis=2) / spacing2
        cost += np.sum((normals[:, None] - center_normals[candidates]) ** 2, axis=2)
        labels = candidates[np.arange(len(points)), np.argmin(cost, axis=1)]
        sizes = np.bincount(labels, weights=area, minlength=count)
        alive = np.bincount(labels, minlength=count) > 0
        for c in range(3):
            centers[alive, c] = np.bincount(labels, weights=area * points[:, c], minlength=count)[alive] / sizes[alive]
            center_normals[alive, c] = np.bincount(labels, weights=area * normals[:, c], minlength=count)[alive]
        length = np.linalg.norm(center_normals, axis=1, keepdims=True)
        center_normals = np.divide(center_normals, length, out=center_normals.copy(), where=length > 0)
    sizes = np.bincount(labels, minlength=count)
    keep = sizes > 0
    remap = np.cumsum(keep) - 1
    return remap[labels], int(keep.sum()), spacing2


def cluster_saliency(points, faces=None, *, clusters: int | None = None, neighbors: int = DEFAULT_NEIGHBORS,
                     rng=0) -> np.ndarray:  # fmt: skip
    """Cluster-based point set saliency (Tasse et al. 2015) at every point.

    Parameters
    ----------
    points : (n, 3) float
    faces : (f, 3) int, optional
        If given, area-weighted vertex normals are used; otherwise PCA normals of the
        ``neighbors`` nearest points, oriented away from the centroid (outward for
        star-shaped objects).
    clusters : int, optional
        Number of clusters; default :func:`default_clusters` ``(n)``.
    neighbors : int
        Neighbors of the normals and the FPFH.
    rng : int | numpy.random.Generator | None
        Seeds of the clustering (the same seed gives the same result).

    Returns
    -------
    (n,) float64
        In [0, 1]; near-uniform on a surface with no distinct part.

    Raises
    ------
    ValueError
        Fewer than 4 points; ``clusters`` < 2 or > n; bad shapes.

    Examples
    --------
    >>> from cchsal.synthetic import bumpy_sphere_cloud
    >>> points, on_bump = bumpy_sphere_cloud(3000, rng=0)
    >>> s = cluster_saliency(points)
    >>> bool(s[on_bump].mean() > s[~on_bump].mean())
    True
    """
    from scipy.spatial import cKDTree


    points, _ = local_frame(as_points(points, min_count=4))  # the k-means sums, exact for exact shifts
    unit = length_unit(points)
    if not _SAFE_UNITS[0] <= unit <= _SAFE_UNITS[1]:
        # FPFH weighs each neighbor by 1 / its distance (Rusu et al. 2009, as PCL does), so the
        # method depends on the unit of length; only a cloud whose extent float64 could not
        # square and cube (the k-means sums: area x position) is brought to an extent of about
        # 1, by a power of two (cchsal._validate.length_unit)
        points = points * unit
    n = len(points)
    rng = as_rng(rng)
    count = default_clusters(n) if clusters is None else positive_int(clusters, "clusters", minimum=2)
    if count > n:
        raise ValueError(f"clusters must not exceed the number of points ({n}); got {count}")
    neighbors = positive_int(neighbors, "neighbors", minimum=3)
    tree = cKDTree(points)
    normals = None
    if faces is not None:
        faces = as_faces(faces, n)
        if len(faces):
            normals = vertex_normals(points, faces)
            missing = np.linalg.norm(normals, axis=1) == 0
            if missing.any():
                normals[missing] = pca_normals(points, tree, neighbors)[missing]
    if normals is None:
        normals = pca_normals(points, tree, neighbors)
    descriptors = fpfh(points, normals, neighbors=neighbors, tree=tree)
    area = point_areas(points, faces, tree, neighbors)
    labels, count, spacing2 = _clusters(points, normals, area, count, rng)

    sizes = np.bincount(labels, weights=area, minlength=count)
    weight = sizes / sizes.sum()
    centroid = np.column_stack([np.bincount(labels, weights=area * points[:, c], minlength=count) for c in range(3)])
    centroid /= sizes[:, None]
    descriptor = np.zeros((count, descriptors.shape[1]))
    np.add.at(descriptor, labels, area[:, None] * descriptors)
    descriptor /= sizes[:, None]

    chi2 = _chi2(descriptor[:, None, :], descriptor[None, :, :])
    sigma_f2 = float(np.mean(_chi2(descriptor, descriptor.mean(axis=0))))
    sigma_f2 = max(sigma_f2, DESCRIPTOR_SPREAD_FLOOR)
    spatial = np.sum((centroid[:, None, :] - centroid[None, :, :]) ** 2, axis=2)
    # a rotation-invariant size (the axis-aligned bounding box is not)
    area_center = area @ points / area.sum()
    sigma_p = SPATIAL_SIGMA * float(np.sqrt(area @ np.sum((points - area_center) ** 2, axis=1) / area.sum()))
    sigma_p = sigma_p if sigma_p > 0 else 1.0
    # means over the other clusters weighted by their size w_k and by a_jk (e_jk)
    closeness = np.exp(-spatial / (2.0 * sigma_p**2)) * weight[None, :]
    uniqueness = np.sum(closeness * chi2, axis=1) / closeness.sum(axis=1)
    likeness = np.exp(-chi2 / sigma_f2) * weight[None, :]
    mu = likeness @ centroid / likeness.sum(axis=1, keepdims=True)
    spread = np.sum((centroid[None, :, :] - mu[:, None, :]) ** 2, axis=2)
    distribution = np.sum(likeness * spread, axis=1) / likeness.sum(axis=1)
    variance = float(weight @ np.sum((centroid - weight @ centroid) ** 2, axis=1))
    variance = variance if variance > 0 else 1.0
    cluster_value = 0.5 * np.exp(-distribution / variance) + 0.5 * (1.0 - np.exp(-uniqueness / sigma_f2))

    k = min(CANDIDATES, count)
    _, candidates = cKDTree(centroid).query(points, k=k)
    candidates = candidates.reshape(n, k)
    log_p = -np.sum((points[:, None] - centroid[candidates]) ** 2, axis=2) / (2.0 * spacing2)
    log_p -= 2.5 * _chi2(descriptors[:, None, :], descriptor[candidates]) / sigma_f2
    log_p -= log_p.max(axis=1, keepdims=True)
    probability = np.exp(log_p)
    probability /= probability.sum(axis=1, keepdims=True)
    return np.sum(probability * cluster_value[candidates], axis=1)
