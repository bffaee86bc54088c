"""Distances between surfaces: the Metro error of two triangle meshes (Cignoni, Rocchini, Scopigno 1998).

One surface is sampled, on its vertices, along its edges and over its faces, and each
sample's exact distance to the other surface is measured; this is done in both
directions. The paper's Fig. 11 reports the maximum (Hausdorff) and the mean distance
between the original and the simplified mesh as a fraction of the original's bounding-box
diagonal (docs/method.rst, section 'Metro error').
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cchsal._resources import check_allocation
from cchsal._optional import require
from cchsal._validate import as_faces, as_points, as_rng, bbox_diagonal, local_frame, positive_int

__all__ = ["MetroResult", "metro"]

#: Memory one sample takes while the distances are computed (measured order of magnitude).
BYTES_PER_SAMPLE = 200

#: Default number of face samples per face of the sampled mesh (Metro samples about ten
#: points per face by default).
SAMPLES_PER_FACE = 10
#: Edge samples, as a fraction of the face samples, spread over the edges by length.
EDGE_SAMPLE_FRACTION = 0.5


@dataclass(frozen=True)
class MetroResult:
    """Metro distances between mesh A and mesh B, in the units of the points.

    Attributes
    ----------
    max_ab, mean_ab, rms_ab : float
        Distances of the samples on A to surface B (max over all samples; mean and RMS
        over the face samples, i.e. area-weighted).
    max_ba, mean_ba, rms_ba : float
        The same from B to A.
    hausdorff : float
        ``max(max_ab, max_ba)``.
    diagonal : float
        Bounding-box diagonal of A's vertices that faces use, to turn any of them into a
        fraction (:meth:`relative`).
    """

    max_ab: float
    mean_ab: float
    rms_ab: float
    max_ba: float
    mean_ba: float
    rms_ba: float
    hausdorff: float
    diagonal: float

    def relative(self) -> dict:
        """Every distance divided by :attr:`diagonal` (NaN for a zero diagonal)."""
        scale = self.diagonal if self.diagonal > 0 else float("nan")
        return {key: value / scale for key, value in asdict(self).items() if key != "diagonal"}

    def __getitem__(self, key: str) -> float:
        """``result["max_ab"]``, the dict access of the time :func:`metro` returned a dict."""
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)


def _surface(points, faces, name):
    points = as_points(points, f"points_{name}")
    faces = as_faces(faces, len(points), f"faces_{name}")
    if len(faces) == 0:
        raise ValueError(f"faces_{name} must hold at least one triangle; got 0")
    return points, faces


def _allocate(total, weights, rng):
    """Integer counts summing to about ``total``, proportional to ``weights``, unbiased.

    Each item gets ``floor(total * w / W)`` samples plus one more with probability equal
    to the fractional part (stratified sampling: no item is starved, none over-served).
    """
    share = total * weights / weights.sum()
    counts = np.floor(share).astype(np.int64)
    counts += rng.random(len(share)) < (share - counts)
    return counts


def _samples(points, faces, total, rng):
    """Vertex, edge and face samples of one mesh.

    Returns ``(vertex_samples, edge_samples, face_samples)``, each ``(k, 3)``.
    """
    vertex_samples = points[np.unique(faces)]

    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges = np.unique(edges, axis=0)
    start, end = points[edges[:, 0]], points[edges[:, 1]]
    length = np.linalg.norm(end - start, axis=1)
    if length.sum() > 0:
        per_edge = _allocate(EDGE_SAMPLE_FRACTION * total, length, rng)
        owner = np.repeat(np.arange(len(edges)), per_edge)
        t = rng.random(len(owner))[:, None]
        edge_samples = start[owner] + t * (end[owner] - start[owner])
    else:
        edge_samples = np.empty((0, 3))

    p0, p1, p2 = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    if area.sum() > 0:
        per_face = _allocate(total, area, rng)
    else:
        # a mesh with no area at all: one sample per face keeps the measure defined
        per_face = np.ones(len(faces), np.int64)
    owner = np.repeat(np.arange(len(faces)), per_face)
    # uniform point in a triangle: fold the unit square onto the lower triangle
    r1 = rng.random(len(owner))
    r2 = rng.random(len(owner))
    fold = r1 + r2 > 1.0
    r1[fold] = 1.0 - r1[fold]
    r2[fold] = 1.0 - r2[fold]
    face_samples = p0[owner] + r1[:, None] * (p1[owner] - p0[owner]) + r2[:, None] * (p2[owner] - p0[owner])
    return vertex_samples, edge_samples, face_samples


def _one_way(points_from, faces_from, points_to, faces_to, total, rng, igl):
    vertex_samples, edge_samples, face_samples = _samples(points_from, faces_from, total, rng)
    queries = np.concatenate([vertex_samples, edge_samples, face_samples])
    squared, _, _ = igl.point_mesh_squared_distance(queries, points_to, faces_to)
    distance = np.sqrt(np.maximum(squared, 0.0))
    on_faces = distance[len(vertex_samples) + len(edge_samples):]
    return float(distance.max()), float(on_faces.mean()), float(np.sqrt(np.mean(on_faces**2)))


def metro(points_a, faces_a, points_b, faces_b, *, samples=None, rng=None):
    """Metro distances between mesh A (e.g. the original) and mesh B (e.g. simplified).

    Parameters
    ----------
    points_a : (n, 3) float
    faces_a : (f, 3) int
        Mesh A. Vertices no face uses are ignored.
    points_b : (m, 3) float
    faces_b : (g, 3) int
        Mesh B.
    samples : int, optional
        Face samples per direction (on A for the A -> B distances, on B for B -> A).
        Default: 10 per face of the sampled mesh. Half as many edge samples are added,
        and every vertex is a sample.
    rng : int, numpy.random.Generator or None
        Seed or generator for the sample positions.

    Returns
    -------
    MetroResult
        ``max_ab``, ``mean_ab``, ``rms_ab``: distances of samples on A to surface B;
        ``max_ba``, ``mean_ba``, ``rms_ba``: samples on B to surface A; ``hausdorff``:
        the larger maximum; ``diagonal``: the bounding-box diagonal of A's vertices that
        faces use, to turn any of them into a fraction. All in the units of the points.

    Raises
    ------
    ValueError, TypeError
        Bad shapes, indices out of range, a mesh without faces, ``samples`` < 1, or
        more samples than memory can hold.
    ImportError
        If libigl is not installed (``pip install 'cchsal[metro]'``).

    Notes
    -----
    *Samples.* Face samples are spread over the faces in proportion to their area
    (stratified: each face gets ``floor(k)`` or ``floor(k) + 1`` uniform random points
    for an expected share ``k``); edge samples over the distinct edges in proportion to
    their length; and every vertex that a face uses is a sample.

    *Weights.* The maximum is taken over all samples, vertex and edge samples included,
    since the largest deviation often sits on a crease or a corner. The mean and the
    RMS are over the face samples only: with area-proportional sampling their plain
    average estimates the area-weighted mean ``(1 / area) * integral of d dA`` that Metro
    defines. (MeshLab's ``get_hausdorff_distance`` averages vertex, edge and face samples
    alike, so its mean is an area-weighted mean only when it samples faces alone.)

    *Distances.* Exact point-to-triangle distances from libigl's AABB tree
    (``igl.point_mesh_squared_distance``).

    References
    ----------
    Cignoni, Rocchini, Scopigno, "Metro: measuring error on simplified surfaces",
    Computer Graphics Forum 17(2), 1998.

    Examples
    --------
    A unit square against the same square lifted by 0.25:

    >>> import numpy as np
    >>> points = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> faces = np.array([[0, 1, 2], [0, 2, 3]])
    >>> result = metro(points, faces, points + [0, 0, 0.25], faces, rng=0)
    >>> round(result.hausdorff, 12), round(result.mean_ab, 12), round(result.diagonal, 6)
    (0.25, 0.25, 1.414214)
    """
    points_a, faces_a = _surface(points_a, faces_a, "a")
    points_b, faces_b = _surface(points_b, faces_b, "b")
    total_a = SAMPLES_PER_FACE * len(faces_a) if samples is None else positive_int(samples, "samples")
    total_b = SAMPLES_PER_FACE * len(faces_b) if samples is None else total_a
    # samples, their edge share, owners, barycentric draws, queries and distances: about
    # 200 bytes per sample, all alive at once in libigl's query
    check_allocation(BYTES_PER_SAMPLE * max(total_a, total_b), f"samples={max(total_a, total_b):,}")
    rng = as_rng(rng)
    igl = require("igl", "Metro")

    # both meshes in A's local frame: the samples' barycentric sums lose no digits far from the origin
    used = np.unique(faces_a)
    diagonal = bbox_diagonal(points_a[used])
    points_a, origin = local_frame(points_a, used)
    points_b = points_b - origin
    max_ab, mean_ab, rms_ab = _one_way(points_a, faces_a, points_b, faces_b, total_a, rng, igl)
    max_ba, mean_ba, rms_ba = _one_way(points_b, faces_b, points_a, faces_a, total_b, rng, igl)
    return MetroResult(
        max_ab=max_ab,
        mean_ab=mean_ab,
        rms_ab=rms_ab,
        max_ba=max_ba,
        mean_ba=mean_ba,
        rms_ba=rms_ba,
        hausdorff=max(max_ab, max_ba),
        diagonal=diagonal,
    )
